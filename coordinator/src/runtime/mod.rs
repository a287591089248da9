//! The world as a process: a Zenoh router session around [`World`]. It waits for every robot's
//! liveliness token, sends each its setup, waits for every Ready, then runs lockstep ticks:
//! publish each robot's message of [`World::messages`], collect the actions of this tick from the
//! live robots until all arrived or the deadline passed (a robot that misses it holds its cell),
//! apply [`World::step`], log the tick to `ticks.jsonl` and the metrics key. A robot whose token
//! disappears is [`World::mark_failed`] and no longer waited for.
//!
//! All subscriptions forward into one channel and one task owns the world, so every decision is
//! taken in one defined order.

pub mod faults;
pub mod intake;

use std::future::Future;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;

use marlas_shared::auth;
use marlas_shared::net::{self, ConnectArgs, Counts, Defaults, Member, Mode, bump};
use marlas_shared::protocol::coordinator_to_agent::{StopReason, WorldMsg};
use marlas_shared::protocol::encode;
use marlas_shared::{Action, RobotId};

use self::faults::{Faults, Verdict};
use self::intake::{Intake, Lost, RuntimeReport, TickTimes};
use crate::Summary;
use crate::output::{self, OutputDir, TickLog};
use crate::plan::FailureKind;
use crate::scenario::{RunArgs, Scenario};
use crate::world::World;

/// `marlas-coordinator`'s flags (and the ones `marlas run` passes on).
#[derive(Debug, Clone, Args)]
pub struct CoordinatorArgs {
    #[command(flatten)]
    pub scenario: RunArgs,
    /// The run's name: every key of the run is under marlas/<run>/
    #[arg(long)]
    pub run: String,
    /// Controller every robot runs
    #[arg(long, value_enum, default_value_t = marlas_shared::controller::ControllerKind::Marlas)]
    pub controller: marlas_shared::controller::ControllerKind,
    /// Output folder
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// How long to wait for the robots' actions each tick; a robot that misses it holds its cell
    #[arg(long, default_value_t = 2000)]
    pub deadline_ms: u64,
    /// How long to wait for every robot to connect and be ready
    #[arg(long, default_value_t = 30_000)]
    pub startup_timeout_ms: u64,
    /// A robot that misses this many deadlines in a row is marked failed (like a lost token)
    #[arg(long, default_value_t = 3)]
    pub max_missed: u32,
    /// Abort the run when a robot is lost outside the plan, instead of marking it failed
    #[arg(long)]
    pub strict: bool,
    #[command(flatten)]
    pub net: ConnectArgs,
    #[command(flatten)]
    pub gif: crate::extras::GifArgs,
}

enum Event {
    Act(String, Vec<u8>),
    Stats(String, Vec<u8>),
    Alive(String, bool),
}

/// How a run ended.
pub struct Finished {
    pub summary: Summary,
    pub report: RuntimeReport,
}

struct Coordinator {
    run: String,
    world: World,
    n: usize,
    rx: mpsc::UnboundedReceiver<Event>,
    alive: Vec<bool>,
    faults: Faults,
    counts: Counts,
    report: RuntimeReport,
}

/// Runs the world to its horizon over Zenoh. `shutdown` resolves (with a reason) when the
/// process is asked to stop: the robots are told `Stop(Aborted)` and the run ends with an error.
pub async fn run(args: CoordinatorArgs, shutdown: impl Future<Output = String>) -> Result<Finished> {
    net::check_run_name(&args.run)?;
    let spec = crate::spec::RunSpec::resolve(&args.scenario, args.controller, None)?;
    let scenario = Scenario::from_args(&spec.run)?;
    let controller = spec.controller.name();
    // SIGKILLing a process is `marlas run`'s job; the world fails the robot at the plan's tick
    // as `marlas sim` does, and `faults` keeps the robot from being told (see faults.rs).
    let kill_entries = scenario.plan.robot_failure.iter().filter(|f| f.kind == FailureKind::Kill).count();
    if kill_entries > 0 {
        tracing::info!(kill_entries, "kill entries of the plan are left to marlas run");
    }
    let world = scenario.world();
    let n = scenario.config.agents;
    let faults = Faults::new(n, &scenario.plan, args.strict, args.max_missed);
    let setup = encode(&WorldMsg::Setup(Box::new(world.setup(controller))));
    let dir = OutputDir::open(&args.out)?;
    let mut log = TickLog::create(dir.path())?;

    let mut config = args.net.zenoh_config(Defaults {
        mode: Mode::Router,
        endpoint: net::DEFAULT_ENDPOINT,
        connect_timeout: Duration::from_millis(args.startup_timeout_ms),
    })?;
    let dictionary = secure_router(&mut config, &args, n)?;
    let opened = Instant::now();
    let session = match zenoh::open(config).await {
        Ok(s) => s,
        Err(e) => {
            let e = anyhow::anyhow!("cannot open the zenoh session: {e}");
            dir.fail(&format!("{e:#}"))?;
            return Err(e);
        }
    };
    drop(dictionary);
    let (tx, rx) = mpsc::unbounded_channel();
    let mut c = Coordinator {
        run: args.run.clone(),
        world,
        n,
        rx,
        alive: vec![false; n],
        faults,
        counts: Counts::new(),
        report: RuntimeReport {
            run: args.run.clone(),
            agents: n,
            horizon: scenario.config.horizon,
            deadline_millis: args.deadline_ms,
            kill_entries,
            ..RuntimeReport::default()
        },
    };
    tokio::pin!(shutdown);
    let result = match Io::declare(&session, &args.run, n, tx).await {
        Ok(io) => {
            let r = c.drive(&io, &setup, &args, &mut log, opened, &mut shutdown).await;
            if r.is_err() {
                c.abort(&io).await;
            }
            r
        }
        Err(e) => Err(e),
    };
    let outcome = result.and_then(|()| {
        let summary = c.world.summary(controller, &scenario.field_name);
        let title = format!("{controller} on {} - N={} seed {}", scenario.field_name, n, scenario.seed);
        spec.write(&dir.path().join("spec.toml"))?;
        output::write_final(dir.path(), &summary, c.world.field(), c.world.trajectories(), &title)?;
        crate::extras::write(dir.path(), &c.world, scenario.geo.as_ref(), &args.gif, &title)?;
        Ok(summary)
    });
    match &outcome {
        Ok(_) => c.report.completed = true,
        Err(e) => c.report.aborted = Some(format!("{e:#}")),
    }
    c.report.dropped = std::mem::take(&mut c.counts);
    c.report.aggregate();
    let json = serde_json::to_string_pretty(&c.report)? + "\n";
    output::write_atomic(&dir.path().join("runtime.json"), json.as_bytes())?;
    match &outcome {
        Ok(_) => dir.commit()?,
        Err(e) => dir.fail(&format!("{e:#}"))?,
    }
    net::close_bounded(session, Duration::from_millis(500)).await;
    outcome.map(|summary| Finished { summary, report: c.report })
}

/// Resolves on SIGTERM, SIGINT or (when `watch_stdin`) the end of standard input.
/// Shared by `marlas-coordinator` and `marlas-router`.
pub async fn stop_signal(watch_stdin: bool) -> String {
    let (tx, mut eof) = tokio::sync::mpsc::channel::<()>(1);
    if watch_stdin {
        std::thread::spawn(move || {
            let mut sink = [0u8; 256];
            let mut stdin = std::io::stdin();
            while matches!(std::io::Read::read(&mut stdin, &mut sink), Ok(n) if n > 0) {}
            let _ = tx.blocking_send(());
        });
    } else {
        std::mem::forget(tx);
    }
    let (Ok(mut term), Ok(mut int)) = (
        tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()),
        tokio::signal::unix::signal(tokio::signal::unix::SignalKind::interrupt()),
    ) else {
        return std::future::pending().await;
    };
    tokio::select! {
        _ = term.recv() => "SIGTERM".into(),
        _ = int.recv() => "SIGINT".into(),
        _ = eof.recv() => "the launcher went away (standard input closed)".into(),
    }
}

/// With credentials (`--credentials` or `$MARLAS_CREDENTIALS`): the router admits only their
/// users and enforces the run's access rules (`marlas_shared::auth`). The dictionary file it
/// returns must live until the session is open. Without: an open router, and a warning.
fn secure_router(config: &mut zenoh::Config, args: &CoordinatorArgs, n: usize) -> Result<Option<auth::PrivateFile>> {
    let Some(creds) = auth::Credentials::from_process(args.net.credentials.as_deref())? else {
        tracing::warn!(run = args.run, "no credentials: anyone who reaches this router can read and steer the run");
        return Ok(None);
    };
    // Child routers of a tree (`marlas run --routers`) carry their robots' traffic: their users
    // may pass every message of the run; the robots behind them are held to their own keys by
    // their router's rules.
    auth::apply_acl_linked(config, &args.run, n, &auth::Links::children_in(&creds))?;
    Ok(Some(creds.apply_dictionary(config)?))
}

fn endpoints(a: &ConnectArgs) -> Option<String> {
    (!a.listen.is_empty()).then(|| a.listen.join(","))
}

/// The session's declarations.
struct Io {
    world: Vec<zenoh::pubsub::Publisher<'static>>,
    metrics: zenoh::pubsub::Publisher<'static>,
    /// The watch stream: dropped under congestion, so no watcher can slow the run.
    view: zenoh::pubsub::Publisher<'static>,
    _subs: Vec<zenoh::pubsub::Subscriber<()>>,
    _alive: zenoh::pubsub::Subscriber<()>,
    _token: zenoh::liveliness::LivelinessToken,
}

impl Io {
    async fn declare(s: &zenoh::Session, run: &str, n: usize, tx: mpsc::UnboundedSender<Event>) -> Result<Self> {
        let z = |e: zenoh::Error| anyhow::anyhow!("zenoh: {e}");
        let mut world = Vec::with_capacity(n);
        for i in 0..n as RobotId {
            world.push(
                s.declare_publisher(net::world_to(run, i))
                    .congestion_control(CongestionControl::Block)
                    .await
                    .map_err(z)?,
            );
        }
        let metrics =
            s.declare_publisher(net::metrics(run)).congestion_control(CongestionControl::Block).await.map_err(z)?;
        let view = s.declare_publisher(net::view(run)).congestion_control(CongestionControl::Drop).await.map_err(z)?;
        let forward = |wrap: fn(String, Vec<u8>) -> Event| {
            let tx = tx.clone();
            move |s: zenoh::sample::Sample| {
                let _ = tx.send(wrap(s.key_expr().to_string(), s.payload().to_bytes().into_owned()));
            }
        };
        let acts = s.declare_subscriber(net::all_acts(run)).callback(forward(Event::Act)).await.map_err(z)?;
        let stats = s.declare_subscriber(net::all_stats(run)).callback(forward(Event::Stats)).await.map_err(z)?;
        let alive_tx = tx.clone();
        let alive = net::watch_alive(s, run, move |key, put| {
            let _ = alive_tx.send(Event::Alive(key, put));
        })
        .await
        .map_err(z)?;
        let token = s.liveliness().declare_token(net::alive(run, Member::World)).await.map_err(z)?;
        Ok(Self { world, metrics, view, _subs: vec![acts, stats], _alive: alive, _token: token })
    }

    async fn send(&self, robot: RobotId, bytes: Vec<u8>) -> Result<()> {
        self.world[usize::from(robot)].put(bytes).await.map_err(|e| anyhow::anyhow!("zenoh put to robot {robot}: {e}"))
    }
}

/// What an event means to the coordinator, after the bookkeeping every phase shares.
enum Seen {
    Nothing,
    Joined(RobotId),
    Left(RobotId),
    Msg(Intake),
}

impl Coordinator {
    async fn drive(
        &mut self,
        io: &Io,
        setup: &[u8],
        args: &CoordinatorArgs,
        log: &mut TickLog,
        opened: Instant,
        shutdown: &mut (impl Future<Output = String> + Unpin),
    ) -> Result<()> {
        use std::io::Write;
        println!("listening on {}", endpoints(&args.net).unwrap_or_else(|| net::DEFAULT_ENDPOINT.into()));
        std::io::stdout().flush()?;
        self.startup(io, setup, args, shutdown).await?;
        self.report.startup_seconds = opened.elapsed().as_secs_f64();
        let deadline = Duration::from_millis(args.deadline_ms);
        self.ticks(io, log, deadline, shutdown).await?;
        self.finish(io).await
    }

    async fn next(&mut self, shutdown: &mut (impl Future<Output = String> + Unpin)) -> Result<Seen> {
        let ev = tokio::select! {
            ev = self.rx.recv() => ev.context("event channel closed")?,
            why = shutdown => bail!("aborted: {why}"),
        };
        Ok(self.digest(ev))
    }

    fn digest(&mut self, ev: Event) -> Seen {
        match ev {
            Event::Alive(key, put) => match net::parse_alive(&self.run, &key) {
                Some(Member::Robot(i)) if usize::from(i) < self.n => {
                    self.alive[usize::from(i)] = put;
                    if put { Seen::Joined(i) } else { Seen::Left(i) }
                }
                Some(Member::World) => Seen::Nothing,
                _ => {
                    bump(&mut self.counts, "foreign_token");
                    Seen::Nothing
                }
            },
            Event::Act(key, bytes) => match intake::act_payload(&self.run, &key, &bytes, self.n, &mut self.counts) {
                Some(m) => Seen::Msg(m),
                None => Seen::Nothing,
            },
            Event::Stats(key, bytes) => {
                if let Some(s) = intake::stats_payload(&self.run, &key, &bytes, self.n, &mut self.counts) {
                    self.report.agent_stats.insert(s.robot, s);
                }
                Seen::Nothing
            }
        }
    }

    async fn startup(
        &mut self,
        io: &Io,
        setup: &[u8],
        args: &CoordinatorArgs,
        shutdown: &mut (impl Future<Output = String> + Unpin),
    ) -> Result<()> {
        let until = tokio::time::Instant::now() + Duration::from_millis(args.startup_timeout_ms);
        let mut sent: Vec<Option<Instant>> = vec![None; self.n];
        let mut ready = vec![false; self.n];
        let mut resend = tokio::time::interval(Duration::from_millis(500));
        while ready.iter().any(|r| !r) {
            let seen = tokio::select! {
                s = self.next(shutdown) => s?,
                _ = resend.tick() => {
                    // A setup can overtake the robot's subscription; repeat it until Ready.
                    for i in 0..self.n {
                        let stale = sent[i].is_some_and(|t| t.elapsed() > Duration::from_millis(500));
                        if stale && !ready[i] && self.alive[i] {
                            io.send(i as RobotId, setup.to_vec()).await?;
                            sent[i] = Some(Instant::now());
                        }
                    }
                    continue;
                }
                _ = tokio::time::sleep_until(until) => {
                    let missing: Vec<usize> = (0..self.n).filter(|&i| !ready[i]).collect();
                    let connected: Vec<usize> = (0..self.n).filter(|&i| self.alive[i]).collect();
                    bail!(
                        "startup: robots {missing:?} of {} were not ready within {} ms \
                         (connected: {connected:?}; run '{}')",
                        self.n, args.startup_timeout_ms, self.run
                    );
                }
            };
            match seen {
                Seen::Joined(i) if sent[usize::from(i)].is_none() => {
                    tracing::info!(robot = i, "robot connected");
                    io.send(i, setup.to_vec()).await?;
                    sent[usize::from(i)] = Some(Instant::now());
                }
                Seen::Left(i) => bail!("startup: robot {i} left before the run started"),
                Seen::Msg(Intake::Ready { robot: i, build }) if sent[usize::from(i)].is_some() => {
                    if build != marlas_shared::build_id() {
                        bail!(
                            "startup: robot {i} runs marlas-agent build {build:016x}, this coordinator is build {}: \
                             they were built from different sources and would not run the same model; rebuild \
                             both (`cargo build --release --workspace --bins`, or the image)",
                            marlas_shared::BUILD_ID
                        );
                    }
                    ready[usize::from(i)] = true;
                }
                Seen::Msg(_) => bump(&mut self.counts, "act_before_start"),
                _ => {}
            }
        }
        tracing::info!(robots = self.n, "every robot ready");
        Ok(())
    }

    async fn ticks(
        &mut self,
        io: &Io,
        log: &mut TickLog,
        deadline: Duration,
        shutdown: &mut (impl Future<Output = String> + Unpin),
    ) -> Result<()> {
        let started = Instant::now();
        let mut times = Vec::new();
        let mut actions: Vec<Option<Action>> = vec![None; self.n];
        while !self.world.done() {
            let t0 = Instant::now();
            let t = self.world.tick();
            // With no robot left to wait for, nothing below polls `shutdown`: check it each tick
            // (and yield, so the signal driver runs) so SIGTERM still ends a long run at once.
            tokio::task::yield_now().await;
            tokio::select! {
                biased;
                why = &mut *shutdown => bail!("aborted: {why}"),
                _ = std::future::ready(()) => {}
            }
            for (i, msg) in self.world.messages() {
                if self.alive[usize::from(i)] && !self.faults.withhold(i, t, &msg) {
                    io.send(i, encode(&msg)).await?;
                }
            }
            self.retell_failed(io).await?;
            actions.iter_mut().for_each(|a| *a = None);
            // Wait for the active robots, except those already known to be gone.
            let mut waiting = vec![false; self.n];
            for (i, w) in waiting.iter_mut().enumerate() {
                let id = i as RobotId;
                *w = self.world.is_active(id);
                if *w && !self.alive[i] {
                    self.lose(id)?;
                    *w = false;
                }
            }
            let until = tokio::time::Instant::now() + deadline;
            while waiting.iter().any(|w| *w) {
                let seen = tokio::select! {
                    s = self.next(shutdown) => s?,
                    _ = tokio::time::sleep_until(until) => {
                        let late: Vec<usize> = (0..self.n).filter(|&i| waiting[i]).collect();
                        tracing::warn!(tick = t, robots = ?late, "robots missed the deadline");
                        self.missed_deadline(io, &late).await?;
                        break;
                    }
                };
                match seen {
                    Seen::Left(i) => {
                        self.lose(i)?;
                        waiting[usize::from(i)] = false;
                    }
                    Seen::Msg(Intake::Act { robot, tick, action }) => {
                        let r = usize::from(robot);
                        if tick != t {
                            bump(&mut self.counts, "wrong_tick_act");
                        } else if !waiting[r] {
                            bump(&mut self.counts, "unexpected_act");
                        } else {
                            actions[r] = Some(action);
                            waiting[r] = false;
                            self.faults.acted(robot);
                            self.report.acts_accepted += 1;
                        }
                    }
                    Seen::Msg(Intake::Ready { .. }) => bump(&mut self.counts, "ready_after_start"),
                    Seen::Joined(i) => self.rejoined(io, i).await?,
                    Seen::Nothing => {}
                }
            }
            let rec = self.world.step(&actions);
            self.report.missed_actions += rec.missed.len() as u64;
            log.write(&rec)?;
            let json = serde_json::to_vec(&rec)?;
            io.metrics.put(json).await.map_err(|e| anyhow::anyhow!("zenoh put metrics: {e}"))?;
            let frame = encode(&crate::view::frame(&self.world));
            io.view.put(frame).await.map_err(|e| anyhow::anyhow!("zenoh put view: {e}"))?;
            self.report.ticks_done = t + 1;
            times.push(t0.elapsed().as_secs_f64() * 1e3);
        }
        self.report.ticks_seconds = started.elapsed().as_secs_f64();
        self.report.ticks_per_second = times.len() as f64 / self.report.ticks_seconds.max(1e-9);
        self.report.tick_millis = TickTimes::of(&times);
        Ok(())
    }

    /// A robot's token vanished: it fails from this tick on (or, `--strict`, the run aborts).
    fn lose(&mut self, robot: RobotId) -> Result<()> {
        let tick = self.world.tick();
        let verdict = self.faults.token_gone(robot, tick, self.world.is_active(robot));
        self.apply(verdict, "its liveliness token disappeared")
    }

    /// Robots still awaited when the deadline passed: beyond `--max-missed` in a row, lost.
    async fn missed_deadline(&mut self, io: &Io, late: &[usize]) -> Result<()> {
        for &r in late {
            let verdict = self.faults.missed(r as RobotId, self.world.tick());
            self.apply(verdict, "it missed too many deadlines in a row")?;
        }
        self.retell_failed(io).await
    }

    fn apply(&mut self, (verdict, lost): (Verdict, Option<Lost>), why: &str) -> Result<()> {
        let tick = self.world.tick();
        match (verdict, lost) {
            (Verdict::Abort, _) => bail!("a robot was lost at tick {tick} ({why}) and --strict is set"),
            (Verdict::Fail, Some(l)) => {
                tracing::warn!(robot = l.robot, tick, "robot gone: {why}; it fails from this tick on");
                self.world.mark_failed(l.robot);
                self.report.robots_lost.push(l);
            }
            (_, Some(l)) => self.report.robots_lost.push(l),
            (_, None) => {}
        }
        Ok(())
    }

    /// A lost robot that is connected (frozen and resumed, or late on every deadline) is told
    /// `Stop(Failed)`, so it leaves cleanly instead of waiting for a world that moved on.
    async fn retell_failed(&mut self, io: &Io) -> Result<()> {
        for i in self.faults.due_for_stop(&self.alive, Instant::now()) {
            io.send(i, encode(&WorldMsg::Stop(StopReason::Failed))).await?;
        }
        Ok(())
    }

    async fn rejoined(&mut self, io: &Io, robot: RobotId) -> Result<()> {
        if self.faults.rejoined(robot) {
            tracing::info!(robot, "a lost robot is back: telling it that it failed");
            self.retell_failed(io).await?;
        }
        Ok(())
    }

    /// Tells the robots still running that the episode is over and waits (briefly) for them
    /// to leave, collecting their stats; a Stop must not be lost in a closing session.
    async fn finish(&mut self, io: &Io) -> Result<()> {
        let mut told = Vec::new();
        for i in 0..self.n as RobotId {
            if !self.alive[usize::from(i)] {
                continue;
            }
            if self.world.is_active(i) {
                io.send(i, encode(&WorldMsg::Stop(StopReason::Finished))).await?;
                told.push(i);
            } else {
                // Failed but still connected (a planned kill not executed, a resumed robot).
                io.send(i, encode(&WorldMsg::Stop(StopReason::Failed))).await?;
            }
        }
        // A token's undeclaration can overtake the stats put just before it, so wait for both.
        let until = tokio::time::Instant::now() + Duration::from_secs(3);
        let mut never = std::pin::pin!(std::future::pending::<String>());
        loop {
            let stats = &self.report.agent_stats;
            let left = told.iter().all(|i| !self.alive[usize::from(*i)] && stats.contains_key(i));
            if left {
                break;
            }
            tokio::select! {
                s = self.next(&mut never) => { s?; }
                _ = tokio::time::sleep_until(until) => {
                    tracing::warn!("some robots did not report and leave within 3 s of the stop");
                    break;
                }
            }
        }
        Ok(())
    }

    /// Tells the robots that the run is aborted (best effort).
    async fn abort(&self, io: &Io) {
        for i in 0..self.n as RobotId {
            if self.alive[usize::from(i)] {
                let _ = io.send(i, encode(&WorldMsg::Stop(StopReason::Aborted))).await;
            }
        }
    }
}
