//! The world as a process: a Zenoh router session around [`CoordinatorCore`], which
//! holds the [`crate::world::World`] and every rule of the run (handshake, deadlines, what is
//! accepted from the network, lost robots, the stop). This file only moves bytes: every
//! subscription's callback forwards the key and payload into one channel, and one task feeds
//! them, the core's deadlines and the stop signal into the core in one defined order, and
//! carries out what it returns (puts on the robots' world keys, `ticks.jsonl`, the metrics key,
//! the watch stream), then writes the outputs and `runtime.json`.

use std::future::Future;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::Args;
use tokio::sync::mpsc;
use zenoh::qos::CongestionControl;

use marlas_shared::RobotId;
use marlas_shared::auth;
use marlas_shared::net::{self, ConnectArgs, Defaults, Member, Mode};
use marlas_shared::protocol::encode;

use super::intake::RuntimeReport;
use super::lockstep::{CoordinatorCore, Fatal, Out, Settings};
use crate::Summary;
use crate::output::{self, OutputDir, TickLog};
use crate::scenario::{RunArgs, Scenario};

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
    /// How long after a tick starts the robots' histories are waited for; then each robot is
    /// handed the ones that arrived (a teammate that is lost is not waited for)
    #[arg(long, default_value_t = 1000)]
    pub history_wait_ms: u64,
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
    History(String, Vec<u8>),
    Stats(String, Vec<u8>),
    Alive(String, bool),
}

/// How a run ended.
pub struct Finished {
    pub summary: Summary,
    pub report: RuntimeReport,
}

/// Runs the world to its horizon over Zenoh. `shutdown` resolves (with a reason) when the
/// process is asked to stop: the robots are told `Stop(Aborted)` and the run ends with an error.
pub async fn run(args: CoordinatorArgs, shutdown: impl Future<Output = String>) -> Result<Finished> {
    net::check_run_name(&args.run)?;
    let spec = crate::spec::RunSpec::resolve(&args.scenario, args.controller, None)?;
    let scenario = Scenario::from_args(&spec.run)?;
    let controller = spec.controller.name();
    let n = scenario.config.agents;
    let mut core = CoordinatorCore::new(scenario.world(), &scenario.plan, settings(&args, controller));
    // SIGKILLing a process is `marlas run`'s job; the world fails the robot at the plan's tick
    // as `marlas sim` does, and the core keeps the robot from being told (see faults.rs).
    let kill_entries = core.report().kill_entries;
    if kill_entries > 0 {
        tracing::info!(kill_entries, "kill entries of the plan are left to marlas run");
    }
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
    tokio::pin!(shutdown);
    let result = match Io::declare(&session, &args.run, n, tx).await {
        Ok(io) => {
            let r = drive(&mut core, &io, rx, &args, &mut log, opened, &mut shutdown).await;
            if r.as_ref().is_err_and(|e| e.downcast_ref::<Fatal>().is_none()) {
                // The adapter's own failure (a put, a file): tell the robots, best effort.
                let mut stops = Vec::new();
                core.abort(&mut stops);
                let _ = carry_out(&core, &io, &mut log, &mut stops).await;
            }
            r
        }
        Err(e) => Err(e),
    };
    let outcome = result.and_then(|()| {
        let world = core.world();
        let mut summary = world.summary(controller, &scenario.field_name);
        summary.spec = Some(spec.clone());
        let title = format!("{controller} on {} - N={} seed {}", scenario.field_name, n, scenario.seed);
        spec.write(&dir.path().join("spec.toml"))?;
        output::write_final(dir.path(), &summary, world.field(), world.trajectories(), &title)?;
        crate::extras::write(dir.path(), world, &scenario, &args.gif, &title)?;
        Ok(summary)
    });
    let mut report = core.into_report();
    match &outcome {
        Ok(_) => report.completed = true,
        Err(e) => report.aborted = Some(format!("{e:#}")),
    }
    report.aggregate();
    let json = serde_json::to_string_pretty(&report)? + "\n";
    marlas_shared::write_atomic(&dir.path().join("runtime.json"), json.as_bytes())?;
    match &outcome {
        Ok(_) => dir.commit()?,
        Err(e) => dir.fail(&format!("{e:#}"))?,
    }
    net::close_bounded(session, Duration::from_millis(500)).await;
    outcome.map(|summary| Finished { summary, report })
}

fn settings(args: &CoordinatorArgs, controller: &str) -> Settings {
    Settings {
        run: args.run.clone(),
        controller: controller.to_owned(),
        deadline_ms: args.deadline_ms,
        history_wait_ms: args.history_wait_ms,
        startup_timeout_ms: args.startup_timeout_ms,
        max_missed: args.max_missed,
        strict: args.strict,
    }
}

/// Forwards events, deadlines and the stop signal into the core and carries out what it says,
/// until the run is over.
async fn drive(
    core: &mut CoordinatorCore,
    io: &Io,
    mut rx: mpsc::UnboundedReceiver<Event>,
    args: &CoordinatorArgs,
    log: &mut TickLog,
    opened: Instant,
    shutdown: &mut (impl Future<Output = String> + Unpin),
) -> Result<()> {
    use std::io::Write;
    println!("listening on {}", endpoints(&args.net).unwrap_or_else(|| net::DEFAULT_ENDPOINT.into()));
    std::io::stdout().flush()?;
    let mut out = Vec::new();
    core.start(opened, Instant::now(), &mut out);
    let mut stop_seen = false;
    loop {
        if carry_out(core, io, log, &mut out).await? {
            return Ok(());
        }
        let due = core.deadline();
        if due.is_some_and(|d| d <= Instant::now()) {
            // A tick with no robot to wait for is due at once: yield, so the signal driver runs
            // and SIGTERM still ends a long run between ticks.
            tokio::task::yield_now().await;
        }
        let sleep = async move {
            match due {
                Some(d) => tokio::time::sleep_until(tokio::time::Instant::from_std(d)).await,
                None => std::future::pending().await,
            }
        };
        tokio::select! {
            biased;
            why = &mut *shutdown, if !stop_seen => {
                stop_seen = true;
                core.on_shutdown(why, &mut out);
            }
            () = sleep => core.on_deadline(Instant::now(), &mut out),
            ev = rx.recv() => match ev.context("event channel closed")? {
                Event::Alive(key, put) => core.on_alive(&key, put, Instant::now(), &mut out),
                Event::Act(key, bytes) => core.on_act(&key, &bytes, Instant::now(), &mut out),
                Event::History(key, bytes) => core.on_history(&key, &bytes, &mut out),
                Event::Stats(key, bytes) => core.on_stats(&key, &bytes, &mut out),
            },
        }
    }
}

/// Carries out the core's outputs in order; true once the run finished. An abort returns its
/// error after the robots were told (best effort: a failed put does not hide the reason).
async fn carry_out(core: &CoordinatorCore, io: &Io, log: &mut TickLog, out: &mut Vec<Out>) -> Result<bool> {
    let aborting = out.iter().any(|o| matches!(o, Out::Abort(_)));
    for o in std::mem::take(out) {
        match o {
            Out::Setup(i) => io.send(i, core.setup_bytes().to_vec()).await?,
            Out::Send(i, msg) => {
                let sent = io.send(i, encode(&msg)).await;
                if !aborting {
                    sent?;
                }
            }
            Out::Tick { record, frame } => {
                log.write(&record)?;
                let json = serde_json::to_vec(&record)?;
                io.metrics.put(json).await.map_err(|e| anyhow::anyhow!("zenoh put metrics: {e}"))?;
                io.view.put(encode(&frame)).await.map_err(|e| anyhow::anyhow!("zenoh put view: {e}"))?;
            }
            Out::Finished => return Ok(true),
            Out::Abort(f) => return Err(f.into()),
        }
    }
    Ok(false)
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
        let histories =
            s.declare_subscriber(net::all_histories(run)).callback(forward(Event::History)).await.map_err(z)?;
        let stats = s.declare_subscriber(net::all_stats(run)).callback(forward(Event::Stats)).await.map_err(z)?;
        let alive_tx = tx.clone();
        let alive = net::watch_alive(s, net::all_alive(run), move |key, put| {
            let _ = alive_tx.send(Event::Alive(key, put));
        })
        .await
        .map_err(z)?;
        let token = s.liveliness().declare_token(net::alive(run, Member::World)).await.map_err(z)?;
        Ok(Self { world, metrics, view, _subs: vec![acts, histories, stats], _alive: alive, _token: token })
    }

    async fn send(&self, robot: RobotId, bytes: Vec<u8>) -> Result<()> {
        self.world[usize::from(robot)].put(bytes).await.map_err(|e| anyhow::anyhow!("zenoh put to robot {robot}: {e}"))
    }
}
