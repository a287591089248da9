//! The robot as a process: a Zenoh session around [`AgentCore`]. Every subscription's
//! callback forwards raw bytes into one channel, and one task owns the core, so the brain is
//! driven in a single defined order and never shared between threads.
//!
//! Startup: load the policy file (`--policy`), subscribe to this robot's world key (which also
//! carries the teammates' histories the world hands it) and the coordinator's liveliness token, then declare this robot's own token (the
//! coordinator sends the setup when it sees the token, so the subscriptions already exist when
//! it arrives). A session that has seen neither the coordinator's token nor the setup
//! [`JOIN_WAIT`] after it opened (then twice that, ...) is closed and a new one joins, within
//! the startup deadline.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use clap::Args;
use thiserror::Error;
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;

use marlas_shared::net::{self, ConnectArgs, Defaults, Member, Mode};
use marlas_shared::protocol::agent_to_coordinator::AgentMsg;
use marlas_shared::protocol::coordinator_to_agent::StopReason;
use marlas_shared::protocol::encode;
use marlas_shared::{RobotId, auth};

use super::lockstep::{AgentCore, Out};
use crate::policy::{Mlp, PolicyError};

/// `marlas-agent`'s flags.
#[derive(Debug, Clone, Args)]
pub struct AgentArgs {
    /// This robot's id (0-based)
    #[arg(long)]
    pub id: RobotId,
    /// The run's name: every key of the run is under marlas/<run>/
    #[arg(long)]
    pub run: String,
    /// Policy weights for the marlas controller (default: the shipped policy)
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// How long after its observation to wait for the world's delivery of the linked teammates'
    /// histories before deciding without them (the world hands them out by its own
    /// --history-wait-ms, 1000 by default; this covers a delivery lost with a dropped
    /// connection)
    #[arg(long, default_value_t = 1500)]
    pub history_wait_ms: u64,
    /// How long to wait for the router and then for the setup before giving up
    #[arg(long, default_value_t = 30_000)]
    pub startup_timeout_ms: u64,
    /// How long the coordinator may be gone (its token vanished) before this robot gives up; a
    /// robot resumed after a freeze reconnects within it and is told whether it still counts
    #[arg(long, default_value_t = 1500)]
    pub coordinator_grace_ms: u64,
    /// Publish this robot's beliefs every tick on marlas/<run>/agent/<id>/belief (for
    /// `marlas watch --robot`; costs bytes and time, see docs/RUNTIME.md)
    #[arg(long)]
    pub debug_beliefs: bool,
    /// Refuse a setup whose memory estimate for this robot exceeds this, e.g. 2G (default: half
    /// the physical memory)
    #[arg(long, value_parser = marlas_shared::limits::parse_bytes)]
    pub max_memory: Option<u64>,
    #[command(flatten)]
    pub net: ConnectArgs,
}

/// Why a robot stopped without being told to.
#[derive(Debug, Error)]
pub enum AgentError {
    #[error("robot {id}: {source}")]
    Net { id: RobotId, source: net::NetError },
    #[error("robot {id}: cannot open a zenoh session: {message}")]
    Open { id: RobotId, message: String },
    #[error("robot {id}: zenoh: {message}")]
    Zenoh { id: RobotId, message: String },
    #[error("robot {id}: {source}")]
    Auth { id: RobotId, source: auth::AuthError },
    #[error("robot {id}: {source}")]
    Policy { id: RobotId, source: PolicyError },
    #[error("robot {id}: no setup from the coordinator of run '{run}' within {secs} s")]
    StartupTimeout { id: RobotId, run: String, secs: u64 },
    #[error("robot {id} of run '{run}': {reason}")]
    Fatal { id: RobotId, run: String, reason: String },
}

/// How a robot ended without error.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    Stopped(StopReason),
    Signal(&'static str),
}

enum Event {
    World(Vec<u8>),
    Alive(String, bool),
}

/// Runs one robot until the world stops it, a signal arrives, or it cannot go on.
pub async fn run(args: AgentArgs) -> Result<Outcome, AgentError> {
    let id = args.id;
    let run = args.run.clone();
    let zerr = |e: zenoh::Error| AgentError::Zenoh { id, message: e.to_string() };
    net::check_run_name(&run).map_err(|source| AgentError::Net { id, source })?;
    let policy = match &args.policy {
        Some(p) => Some(Arc::new(Mlp::load(p).map_err(|source| AgentError::Policy { id, source })?)),
        None => None,
    };
    let startup = Duration::from_millis(args.startup_timeout_ms);
    let mut config = args
        .net
        .zenoh_config(Defaults { mode: Mode::Client, endpoint: net::DEFAULT_ENDPOINT, connect_timeout: startup })
        .map_err(|source| AgentError::Net { id, source })?;
    authenticate(&mut config, &args)?;
    let mut first_open = None;
    for attempt in 0..MAX_JOINS {
        let session = zenoh::open(config.clone()).await.map_err(|e| AgentError::Open { id, message: e.to_string() })?;
        // The startup deadline counts from the first session: joining again does not extend it.
        let until = *first_open.get_or_insert_with(|| tokio::time::Instant::now() + startup);
        let rejoin = Some(tokio::time::Instant::now() + JOIN_WAIT * 2u32.pow(attempt))
            .filter(|t| *t < until && attempt + 1 < MAX_JOINS);
        let result = drive(&session, &args, policy.clone(), Startup { until, limit: startup, rejoin }).await;
        net::close_bounded(session, Duration::from_millis(500)).await;
        match result {
            Ok(outcome) => return Ok(outcome),
            Err(DriveError::Zenoh(e)) => return Err(zerr(e)),
            Err(DriveError::Agent(a)) => return Err(a),
            Err(DriveError::Rejoin) => tracing::warn!(
                robot = id,
                attempt,
                "no word from the coordinator {} s after joining: joining again with a new session",
                (JOIN_WAIT * 2u32.pow(attempt)).as_secs()
            ),
        }
    }
    Err(AgentError::StartupTimeout { id, run, secs: startup.as_secs() })
}

/// How long a robot waits, after its session opened, to see the coordinator's token or get its
/// setup before it closes the session and joins again with a new one; the wait doubles each
/// time, within the startup deadline. On a loaded machine the router sometimes never answers a
/// new session's declarations (its token never reaches the coordinator); a new session is a new
/// face there.
pub const JOIN_WAIT: Duration = Duration::from_secs(5);
/// At most this many sessions per robot before the run starts.
const MAX_JOINS: u32 = 4;

/// The startup's bounds for one session: the deadline for the setup, its length (for the
/// message), and when to give up on this session and join again.
struct Startup {
    until: tokio::time::Instant,
    limit: Duration,
    rejoin: Option<tokio::time::Instant>,
}

/// With credentials (`--credentials` or `$MARLAS_CREDENTIALS`): this robot connects as
/// `robot-<id>` with its own password, the only one it holds. Peer mode is refused with
/// credentials: checking the teammates that connect to it would take their passwords.
fn authenticate(config: &mut zenoh::Config, args: &AgentArgs) -> Result<(), AgentError> {
    let id = args.id;
    let creds = auth::Credentials::from_process(args.net.credentials.as_deref())
        .map_err(|source| AgentError::Auth { id, source })?;
    let Some(creds) = creds else { return Ok(()) };
    if args.net.mode == Some(Mode::Peer) {
        return Err(AgentError::Fatal {
            id,
            run: args.run.clone(),
            reason: "--mode peer runs only without credentials, on a network you trust: a robot that checked the \
                     teammates connecting to it would need their passwords (docs/RUNTIME.md, \"Security\")"
                .into(),
        });
    }
    creds.apply_user(config, &auth::robot_user(id)).map_err(|source| AgentError::Auth { id, source })
}

enum DriveError {
    Zenoh(zenoh::Error),
    Agent(AgentError),
    /// Nothing from the coordinator in time on this session: join again with a new one.
    Rejoin,
}

impl From<zenoh::Error> for DriveError {
    fn from(e: zenoh::Error) -> Self {
        DriveError::Zenoh(e)
    }
}

/// What the loop publishes with: the act, history and (opt-in) belief publishers and the robot's
/// liveliness token.
struct Outlets<'a> {
    session: &'a zenoh::Session,
    run: &'a str,
    id: RobotId,
    act: zenoh::pubsub::Publisher<'static>,
    history: zenoh::pubsub::Publisher<'static>,
    beliefs: Option<zenoh::pubsub::Publisher<'static>>,
    token: Option<zenoh::liveliness::LivelinessToken>,
}

impl<'a> Outlets<'a> {
    /// The robot's publishers and its liveliness token on `session`.
    async fn declare(session: &'a zenoh::Session, args: &'a AgentArgs) -> Result<Self, DriveError> {
        let (run, id) = (args.run.as_str(), args.id);
        let beliefs = match args.debug_beliefs {
            true => {
                Some(session.declare_publisher(net::belief(run, id)).congestion_control(CongestionControl::Drop).await?)
            }
            false => None,
        };
        Ok(Self {
            session,
            run,
            id,
            act: session.declare_publisher(net::act(run, id)).congestion_control(CongestionControl::Block).await?,
            history: session
                .declare_publisher(net::history(run, id))
                .congestion_control(CongestionControl::Block)
                .await?,
            beliefs,
            token: Some(session.liveliness().declare_token(net::alive(run, Member::Robot(id))).await?),
        })
    }

    /// Carries out one output of the core; `Some` ends the run.
    async fn carry(&mut self, o: Out, core: &AgentCore) -> Result<Option<Outcome>, DriveError> {
        let (run, id) = (self.run, self.id);
        match o {
            Out::Ready => {
                self.act.put(encode(&AgentMsg::Ready { robot: id, build: marlas_shared::build_id() })).await?
            }
            Out::Act { tick, action } => {
                self.act.put(encode(&AgentMsg::Act { robot: id, tick, action })).await?;
                // The belief frame (a pass over the grid) only when the debug stream is on.
                if let Some(p) = &self.beliefs
                    && let Some(frame) = core.belief_frame(tick)
                {
                    p.put(encode(&frame)).await?;
                }
            }
            Out::History(bytes) => self.history.put(bytes).await?,
            Out::Stop(reason) => {
                if reason != StopReason::Failed {
                    send_stats(self.session, run, id, core.stats()).await?;
                }
                // A failed robot falls silent at once: its token goes before anything else.
                if let Some(t) = self.token.take() {
                    t.undeclare().await?;
                }
                return Ok(Some(Outcome::Stopped(reason)));
            }
            Out::Fatal(reason) => {
                return Err(DriveError::Agent(AgentError::Fatal { id, run: run.to_string(), reason }));
            }
        }
        Ok(None)
    }
}

async fn drive(
    session: &zenoh::Session,
    args: &AgentArgs,
    policy: Option<Arc<Mlp>>,
    startup: Startup,
) -> Result<Outcome, DriveError> {
    let (id, run) = (args.id, args.run.as_str());
    let (tx, mut rx) = mpsc::unbounded_channel();
    let forward = |wrap: fn(Vec<u8>) -> Event| {
        let tx = tx.clone();
        move |s: zenoh::sample::Sample| {
            let _ = tx.send(wrap(s.payload().to_bytes().into_owned()));
        }
    };
    let _world = session.declare_subscriber(net::world_to(run, id)).callback(forward(Event::World)).await?;
    let alive_tx = tx.clone();
    let _alive = net::watch_alive(session, net::alive(run, Member::World), move |key, put| {
        let _ = alive_tx.send(Event::Alive(key, put));
    })
    .await?;
    let mut outlets = Outlets::declare(session, args).await?;
    let startup_deadline = startup.until;
    let mut core = AgentCore::new(id, policy, Duration::from_millis(args.history_wait_ms))
        .with_coordinator_grace(Duration::from_millis(args.coordinator_grace_ms))
        .with_startup_deadline(startup_deadline.into_std())
        .with_max_memory(args.max_memory.unwrap_or_else(marlas_shared::limits::default_max_memory));
    let mut sigterm = signal(tokio::signal::unix::SignalKind::terminate())?;
    let mut sigint = signal(tokio::signal::unix::SignalKind::interrupt())?;
    let mut out = Vec::new();
    loop {
        let deadline = core.deadline().map(tokio::time::Instant::from_std);
        let coordinator = core.coordinator_deadline().map(tokio::time::Instant::from_std);
        tokio::select! {
            ev = rx.recv() => {
                let now = Instant::now();
                match ev.expect("the subscriptions hold a sender") {
                    Event::World(b) => core.on_world(&b, now, &mut out),
                    Event::Alive(key, put) => match net::parse_alive(run, &key) {
                        Some(m) => core.on_alive(m, put, now, &mut out),
                        None => tracing::debug!(robot = id, key, "foreign liveliness token"),
                    },
                }
            }
            _ = tokio::time::sleep_until(deadline.unwrap_or(startup_deadline)), if deadline.is_some() => {
                core.on_deadline(Instant::now(), &mut out);
            }
            _ = tokio::time::sleep_until(coordinator.unwrap_or(startup_deadline)), if coordinator.is_some() => {
                core.on_coordinator_timeout(Instant::now(), &mut out);
            }
            _ = tokio::time::sleep_until(startup.rejoin.unwrap_or(startup_deadline)),
                if startup.rejoin.is_some() && !core.has_setup() && !core.world_seen() => return Err(DriveError::Rejoin),
            _ = tokio::time::sleep_until(startup_deadline), if !core.has_setup() => {
                let secs = startup.limit.as_secs();
                return Err(DriveError::Agent(AgentError::StartupTimeout { id, run: run.to_string(), secs }));
            }
            _ = sigterm.recv() => return Ok(Outcome::Signal("SIGTERM")),
            _ = sigint.recv() => return Ok(Outcome::Signal("SIGINT")),
        }
        for o in out.drain(..) {
            if let Some(done) = outlets.carry(o, &core).await? {
                return Ok(done);
            }
        }
    }
}

async fn send_stats(
    session: &zenoh::Session,
    run: &str,
    id: RobotId,
    stats: &net::AgentStats,
) -> Result<(), zenoh::Error> {
    let mut stats = stats.clone();
    (stats.vm_rss_kib, stats.vm_hwm_kib) = net::resident_kib("self");
    let json = serde_json::to_vec(&stats).expect("stats serialise");
    session.put(net::stats(run, id), json).congestion_control(CongestionControl::Block).await
}

fn signal(kind: tokio::signal::unix::SignalKind) -> Result<tokio::signal::unix::Signal, DriveError> {
    tokio::signal::unix::signal(kind).map_err(|e| DriveError::Zenoh(Box::new(e)))
}
