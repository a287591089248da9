//! `marlas run`: the same run as `marlas sim`, as N + 1 processes over Zenoh. Starts
//! `marlas-coordinator` and N `marlas-agent`s (found next to this executable), shows progress
//! from the metrics key, executes the plan's `kill` entries (SIGKILL of that robot's process when
//! the run reaches the tick), and prints the summary. On Ctrl-C, SIGTERM, or any child failing,
//! it stops all of them; a [`Fleet`] kills and reaps whatever is left on every exit path, and the
//! coordinator watches its standard input, so even a SIGKILLed launcher leaves no process behind
//! (the coordinator aborts, and robots exit when the coordinator's token disappears).

use std::io::BufRead;
use std::net::TcpListener;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;
use tokio::signal::unix::{SignalKind, signal};
use tokio::sync::mpsc;

use marlas_coordinator::Summary;
use marlas_coordinator::plan::FailureKind;
use marlas_coordinator::scenario::{RunArgs, Scenario};
use marlas_coordinator::spec::RunSpec;
use marlas_shared::net::{self, ConnectArgs, Defaults, Member, Mode};
use marlas_shared::{RobotId, auth};

pub use self::fleet::{Fleet, process_alive};
use self::fleet::{LEAVE_AFTER_END, Watch, describe, kill_frozen, reap_agents};

mod fleet;

/// A robot waits this much longer than the world's history wait before it decides without the
/// world's delivery of its teammates' histories (the world hands them out by its own wait; this
/// only covers a delivery lost with a dropped connection).
const ROBOT_WAIT_MARGIN_MS: u64 = 500;

#[derive(Debug, Clone, Args)]
pub struct RunCmdArgs {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub robots: crate::sim::ControllerArgs,
    /// Output folder
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
    /// The run's Zenoh namespace (default: unique to this launch)
    #[arg(long)]
    pub name: Option<String>,
    /// Port the coordinator listens on, on 127.0.0.1 (default: a free one)
    #[arg(long)]
    pub port: Option<u16>,
    /// How long the coordinator waits for actions each tick
    #[arg(long, default_value_t = 2000)]
    pub deadline_ms: u64,
    /// How the robots join: client (through the coordinator's router) or peer
    #[arg(long, value_enum, default_value = "client")]
    pub agent_mode: Mode,
    /// Abort the whole run when a robot dies or freezes outside the plan (by default it is
    /// marked failed at the tick it was lost and the others finish)
    #[arg(long)]
    pub strict: bool,
    /// No authentication or access control (by default each run gets fresh credentials and
    /// the coordinator's router admits only its own members, each to its own keys)
    #[arg(long)]
    pub insecure: bool,
    /// Zenoh routers in a tree (router 0 is the coordinator's; robot i joins router i mod K;
    /// docs/RUNTIME.md, "Several routers"); client mode only
    #[arg(long, default_value_t = 1)]
    pub routers: usize,
    /// Zenoh link lease of every process, in ms: a frozen process is declared gone after about
    /// this long (raise it for large teams on few cores, where a busy process can miss it)
    #[arg(long, default_value_t = 1000)]
    pub lease_ms: u64,
    /// How long after a tick starts the world waits for the robots' histories before handing
    /// each robot the ones that arrived (a decision without one can differ from `marlas sim`;
    /// raise it with --deadline-ms for large teams on few cores)
    #[arg(long, default_value_t = 1000)]
    pub history_wait_ms: u64,
    /// Every robot publishes its beliefs each tick, for `marlas watch --robot I` (a debug
    /// stream: about 1 KB per robot and tick on a 30x30 field, see docs/RUNTIME.md)
    #[arg(long)]
    pub debug_beliefs: bool,
    #[command(flatten)]
    pub gif: marlas_coordinator::extras::GifArgs,
}

/// Runs the episode as separate processes and returns the coordinator's summary.
pub fn run(args: &RunCmdArgs) -> Result<Summary> {
    let rt = net::zenoh_runtime().context("cannot start the tokio runtime")?;
    rt.block_on(launch(args))
}

/// Where `marlas run` finds its children: next to this executable (a `target/` folder, or
/// `~/.cargo/bin` after `cargo install --path agent` and `--path coordinator`), else on `PATH`.
pub fn find_binary(name: &str, exe: &Path, path_var: Option<&std::ffi::OsStr>) -> Option<PathBuf> {
    let beside = exe.parent().map(|d| d.join(name)).filter(|p| p.is_file());
    beside.or_else(|| path_var.and_then(|v| std::env::split_paths(v).map(|d| d.join(name)).find(|p| p.is_file())))
}

fn binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the current executable")?;
    let Some(path) = find_binary(name, &exe, std::env::var_os("PATH").as_deref()) else {
        bail!(
            "{name} not found next to {} nor on PATH: build it with `cargo build --workspace --bins`, or \
             install all three with `cargo install --path launch && cargo install --path agent && \
             cargo install --path coordinator`",
            exe.display()
        );
    };
    // A child built from other sources (say, after `cargo build -p marlas-launch` alone) would run
    // another model without a word: its `--version` carries the build id, which must be ours.
    // Checked once per binary and process (`experiment --distributed` launches hundreds of runs).
    static CHECKED: std::sync::Mutex<Vec<PathBuf>> = std::sync::Mutex::new(Vec::new());
    if CHECKED.lock().is_ok_and(|c| c.contains(&path)) {
        return Ok(path);
    }
    let out = Command::new(&path)
        .arg("--version")
        .stdin(Stdio::null())
        .output()
        .with_context(|| format!("cannot run {} --version", path.display()))?;
    let version = String::from_utf8_lossy(&out.stdout);
    let want = format!("{name} {}", marlas_shared::VERSION);
    if version.trim() != want {
        bail!(
            "{} is another build than this marlas ({:?}, expected {want:?}): rebuild every binary with \
             `cargo build --workspace --bins` (add --release for target/release)",
            path.display(),
            version.trim()
        );
    }
    if let Ok(mut c) = CHECKED.lock() {
        c.push(path.clone());
    }
    Ok(path)
}

fn free_port() -> Result<u16> {
    let l = TcpListener::bind("127.0.0.1:0").context("cannot find a free port")?;
    Ok(l.local_addr()?.port())
}

enum Line {
    Coordinator(String),
    Metrics(Vec<u8>),
    /// The coordinator's liveliness token appeared (true) or vanished.
    World(bool),
}

async fn launch(args: &RunCmdArgs) -> Result<Summary> {
    let spec = RunSpec::resolve(&args.run, args.robots.controller, args.robots.policy.as_deref())?;
    let scenario = Scenario::from_args(&spec.run)?;
    crate::sim::ControllerArgs { controller: spec.controller, policy: spec.policy.clone() }.build()?;
    marlas_coordinator::output::check_free(&args.out)?;
    let n = scenario.config.agents;
    let kills: Vec<(RobotId, u32)> =
        scenario.plan.robot_failure.iter().filter(|f| f.kind == FailureKind::Kill).map(|f| (f.robot, f.tick)).collect();
    let (coordinator_bin, agent_bin) = (binary("marlas-coordinator")?, binary("marlas-agent")?);
    let port = match args.port {
        Some(p) => p,
        None => free_port()?,
    };
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let name = match &args.name {
        Some(n) => n.clone(),
        None => format!("run-{}-{port}-{}", std::process::id(), auth::random_hex(4)?),
    };
    net::check_run_name(&name)?;
    check_topology(args)?;
    let router_bin = if args.routers > 1 { Some(binary("marlas-router")?) } else { None };
    let tree = crate::routers::Tree::new(endpoint.clone(), args.routers, free_port)?;
    let creds = match args.insecure {
        true => None,
        false => Some(auth::Credentials::generate(n)?.with_routers(args.routers)?),
    };
    let mut sigint = signal(SignalKind::interrupt())?;
    let mut sigterm = signal(SignalKind::terminate())?;

    // The coordinator gets the run as a spec file (removed once it has started), not as flags.
    let spec_file = SpecFile::write(&spec, &name)?;
    let (tx, mut rx) = mpsc::unbounded_channel();
    let coordinator = Coordinator { bin: &coordinator_bin, spec: &spec_file.0, name: &name, endpoint: &endpoint };
    let mut fleet = start_coordinator(args, &coordinator, &tree, creds.as_ref(), &tx)?;
    let mut tail = Vec::new();
    wait_listening(&mut fleet, &mut rx, &mut tail, (&mut sigint, &mut sigterm)).await?;

    drop(spec_file);
    // Only now: the coordinator holds the output folder's lock, so a second run on the same folder
    // (refused) cannot replace this run's watch credentials.
    tell_watchers(&args.out, &name, &endpoint, creds.as_ref())?;
    let watcher = Watcher::open(&endpoint, &name, creds.as_ref(), &tx).await?;

    let mut routers = match &router_bin {
        Some(bin) => crate::routers::Routers::start(bin, &tree, &name, n, creds.as_ref(), args.lease_ms)?,
        None => crate::routers::Routers::none(),
    };
    start_agents(args, spec.policy.as_deref(), &agent_bin, &name, &tree, creds.as_ref(), &mut fleet)?;
    let mut watch = Watch { horizon: scenario.config.horizon, ticks_done: 0, world_gone: None, strict: args.strict };
    let started = Instant::now();
    let signals = (&mut sigint, &mut sigterm);
    let (result, killed) = supervise(&mut fleet, &mut routers, &mut rx, signals, kills, &mut watch, &mut tail).await;
    watcher.close().await;
    if let Err(e) = result {
        fleet.stop_all(Duration::from_secs(1));
        return Err(e);
    }
    reap_remaining(&mut fleet, &killed, &watch).await;
    fleet.stop_all(Duration::ZERO);
    routers.stop_all();
    tracing::info!(seconds = started.elapsed().as_secs_f64(), "run done");
    let path = args.out.join("summary.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("cannot parse {}", path.display()))
}

/// The coordinator process of a run: its binary, the spec file it reads, the run's name and the
/// endpoint it listens on.
struct Coordinator<'a> {
    bin: &'a Path,
    spec: &'a Path,
    name: &'a str,
    endpoint: &'a str,
}

/// Starts the coordinator (the run as a spec file, not as flags); its standard output goes to
/// `tx` line by line.
fn start_coordinator(
    args: &RunCmdArgs,
    c: &Coordinator,
    tree: &crate::routers::Tree,
    creds: Option<&auth::Credentials>,
    tx: &mpsc::UnboundedSender<Line>,
) -> Result<Fleet> {
    let mut cmd = Command::new(c.bin);
    cmd.arg("--spec")
        .arg(c.spec)
        .args(["--run", c.name])
        .arg("--out")
        .arg(&args.out)
        .args(["--deadline-ms", &args.deadline_ms.to_string()])
        .args(["--history-wait-ms", &args.history_wait_ms.to_string()])
        .args(args.gif.flags())
        .args(["--listen", c.endpoint, "--exit-on-stdin-eof"])
        .args(args.strict.then_some("--strict"))
        .args(if args.routers > 1 { vec!["--zid", tree.zids[0].as_str()] } else { vec![] })
        .args(["--lease-ms", &args.lease_ms.to_string()])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped());
    pass_credentials(&mut cmd, creds);
    let mut child = cmd.spawn().with_context(|| format!("cannot start {}", c.bin.display()))?;
    let stdin = child.stdin.take();
    let stdout = child.stdout.take().context("the coordinator's standard output")?;
    let fleet =
        Fleet { coordinator: Some(child), coordinator_stdin: stdin, agents: Vec::with_capacity(args.run.model.agents) };
    let lines = tx.clone();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines().map_while(Result::ok) {
            if lines.send(Line::Coordinator(line)).is_err() {
                break;
            }
        }
    });
    Ok(fleet)
}

/// `--routers` and `--agent-mode` that can work together.
fn check_topology(args: &RunCmdArgs) -> Result<()> {
    if args.routers == 0 || args.routers > crate::routers::MAX_ROUTERS {
        bail!("--routers {} is not between 1 and {}", args.routers, crate::routers::MAX_ROUTERS);
    }
    if args.routers > 1 && args.agent_mode != Mode::Client {
        bail!("--routers {} needs --agent-mode client (peers link to each other, not to a tree)", args.routers);
    }
    if args.agent_mode == Mode::Peer && !args.insecure {
        bail!(
            "--agent-mode peer runs only without authentication (add --insecure, on a network you trust): zenoh's \
             usrpwd checks a peer that connects against its password, so every robot would have to hold every \
             teammate's password and could act as any of them. Client mode (the default) keeps each robot to its own \
             credentials and keys"
        );
    }
    Ok(())
}

/// Waits (at most 20 s) for the coordinator to print that it listens; keeps its other lines.
/// A coordinator that exits first is noticed within 25 ms.
async fn wait_listening(
    fleet: &mut Fleet,
    rx: &mut mpsc::UnboundedReceiver<Line>,
    tail: &mut Vec<String>,
    signals: (&mut tokio::signal::unix::Signal, &mut tokio::signal::unix::Signal),
) -> Result<()> {
    let listening = tokio::time::Instant::now() + Duration::from_secs(20);
    // Polled too: the coordinator can die (a busy port, a folder it cannot take) without a line.
    let mut poll = tokio::time::interval(Duration::from_millis(25));
    loop {
        tokio::select! {
            l = rx.recv() => match l {
                Some(Line::Coordinator(l)) if l.starts_with("listening on ") => break,
                Some(Line::Coordinator(l)) => tail.push(l),
                Some(Line::Metrics(_) | Line::World(_)) => {}
                None => bail!("the coordinator exited before listening"),
            },
            _ = poll.tick() => {}
            _ = tokio::time::sleep_until(listening) => bail!("the coordinator did not start listening within 20 s"),
            _ = signals.0.recv() => bail!("interrupted"),
            _ = signals.1.recv() => bail!("terminated"),
        }
        if let Some(st) = fleet.coordinator.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
            bail!("the coordinator exited ({st}) before listening");
        }
    }
    Ok(())
}

/// The launcher's own session: the run's metrics and the coordinator's liveliness token,
/// forwarded as [`Line`]s.
struct Watcher {
    session: zenoh::Session,
    subscribers: (zenoh::pubsub::Subscriber<()>, zenoh::pubsub::Subscriber<()>),
}

impl Watcher {
    async fn open(
        endpoint: &str,
        name: &str,
        creds: Option<&auth::Credentials>,
        tx: &mpsc::UnboundedSender<Line>,
    ) -> Result<Self> {
        let mut watcher =
            ConnectArgs { connect: vec![endpoint.to_string()], ..ConnectArgs::default() }.zenoh_config(Defaults {
                mode: Mode::Client,
                endpoint: net::DEFAULT_ENDPOINT,
                connect_timeout: Duration::from_secs(10),
            })?;
        if let Some(c) = creds {
            c.apply_user(&mut watcher, auth::LAUNCHER)?;
        }
        let session = zenoh::open(watcher).await.map_err(|e| anyhow::anyhow!("cannot watch the run: {e}"))?;
        let metrics_tx = tx.clone();
        let sub = session
            .declare_subscriber(net::metrics(name))
            .callback(move |s| {
                let _ = metrics_tx.send(Line::Metrics(s.payload().to_bytes().into_owned()));
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot watch the run: {e}"))?;
        let world_tx = tx.clone();
        let world_sub = session
            .liveliness()
            .declare_subscriber(net::alive(name, Member::World))
            .history(true)
            .callback(move |s| {
                let _ = world_tx.send(Line::World(s.kind() == zenoh::sample::SampleKind::Put));
            })
            .await
            .map_err(|e| anyhow::anyhow!("cannot watch the coordinator: {e}"))?;
        Ok(Self { session, subscribers: (sub, world_sub) })
    }

    async fn close(self) {
        drop(self.subscribers);
        net::close_bounded(self.session, Duration::from_millis(500)).await;
    }
}

/// After a run that ended well: the coordinator has told every robot to stop and seen them
/// leave; reap them. A robot still frozen (SIGSTOP) will not leave: it goes at once. One still
/// running [`LEAVE_AFTER_END`] later is killed (by the caller): no world is left to tell it
/// anything, and one resumed from a freeze just as the run ended would otherwise wait out its
/// grace for the vanished coordinator and exit with an error.
async fn reap_remaining(fleet: &mut Fleet, killed: &[bool], watch: &Watch) {
    let mut poll = tokio::time::interval(Duration::from_millis(25));
    let until = Instant::now() + LEAVE_AFTER_END;
    let done = Watch { strict: false, ..*watch };
    while fleet.agents.iter().any(Option::is_some) && Instant::now() < until {
        reap_agents(fleet, killed, &done);
        kill_frozen(fleet);
        poll.tick().await;
    }
}

/// Starts robot i of the run for every i, each with its own credentials.
fn start_agents(
    args: &RunCmdArgs,
    policy: Option<&Path>,
    agent_bin: &Path,
    name: &str,
    tree: &crate::routers::Tree,
    creds: Option<&auth::Credentials>,
    fleet: &mut Fleet,
) -> Result<()> {
    let n = args.run.model.agents;
    for i in 0..n {
        let mut a = Command::new(agent_bin);
        a.args(["--id", &i.to_string(), "--run", name, "--connect", tree.endpoint_of(i)])
            .args(["--lease-ms", &args.lease_ms.to_string()])
            .args(["--history-wait-ms", &(args.history_wait_ms + ROBOT_WAIT_MARGIN_MS).to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        if args.agent_mode != Mode::Client {
            a.args(["--mode", agent_mode_name(args.agent_mode)]);
        }
        if let Some(p) = policy {
            a.arg("--policy").arg(p);
        }
        if args.debug_beliefs {
            a.arg("--debug-beliefs");
        }
        let own = match creds {
            Some(c) => Some(c.only(&[&auth::robot_user(i as RobotId)])?),
            None => None,
        };
        pass_credentials(&mut a, own.as_ref());
        let child = a.spawn().with_context(|| format!("cannot start {}", agent_bin.display()))?;
        fleet.agents.push(Some(child));
    }

    Ok(())
}

/// Follows the run until the coordinator exits: progress from the metrics key, the plan's kills
/// (SIGKILL of the robot's process at its tick), routers, the coordinator's health and robots
/// that exit. Returns how it ended and which robots the plan killed.
async fn supervise(
    fleet: &mut Fleet,
    routers: &mut crate::routers::Routers,
    rx: &mut mpsc::UnboundedReceiver<Line>,
    signals: (&mut tokio::signal::unix::Signal, &mut tokio::signal::unix::Signal),
    mut kills: Vec<(RobotId, u32)>,
    watch: &mut Watch,
    tail: &mut Vec<String>,
) -> (Result<()>, Vec<bool>) {
    let bar = crate::progress::bar(u64::from(watch.horizon), "", "ticks");
    let mut killed = vec![false; fleet.agents.len()];
    let mut poll = tokio::time::interval(Duration::from_millis(25));
    let result: Result<()> = loop {
        tokio::select! {
            l = rx.recv() => match l {
                Some(Line::Metrics(bytes)) => {
                    let Ok(rec) = serde_json::from_slice::<serde_json::Value>(&bytes) else { continue };
                    let tick = rec["tick"].as_u64().unwrap_or(0) as u32;
                    watch.ticks_done = watch.ticks_done.max(tick + 1);
                    bar.set_position(u64::from(tick) + 1);
                    bar.set_message(format!(
                        "collected {:.2}, {} active",
                        rec["collected_total"].as_f64().unwrap_or(0.0),
                        rec["active"].as_u64().unwrap_or(0)
                    ));
                    // The world is now at tick + 1: execute the kills due by then.
                    kills.retain(|&(robot, at)| {
                        if tick + 1 < at {
                            return true;
                        }
                        if let Some(Some(c)) = fleet.agents.get_mut(usize::from(robot)) {
                            tracing::info!(robot, tick = tick + 1, "SIGKILL as the plan says");
                            let _ = c.kill();
                            killed[usize::from(robot)] = true;
                        }
                        false
                    });
                }
                Some(Line::Coordinator(l)) => tail.push(l),
                Some(Line::World(put)) => watch.world(put),
                None => {}
            },
            _ = poll.tick() => {
                if let Some(st) = fleet.coordinator.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
                    fleet.coordinator = None;
                    break if st.success() { Ok(()) } else {
                        Err(anyhow::anyhow!("the coordinator failed ({})", describe(st)))
                    };
                }
                routers.reap(watch.ticks_done);
                if let Some(e) = watch.coordinator_lost(fleet) {
                    break Err(e);
                }
                if let Some(e) = reap_agents(fleet, &killed, watch) {
                    break Err(e);
                }
            }
            _ = signals.0.recv() => break Err(anyhow::anyhow!("interrupted")),
            _ = signals.1.recv() => break Err(anyhow::anyhow!("terminated")),
        }
    };
    bar.finish_and_clear();
    (result, killed)
}

/// Writes the read-only `watch` user's line to `<out>/watch.credentials` (mode 0600; one of an
/// earlier run in the same folder is replaced) and prints how to watch the run.
fn tell_watchers(out: &Path, name: &str, endpoint: &str, creds: Option<&auth::Credentials>) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let path = out.join("watch.credentials");
    match std::fs::remove_file(&path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            return Err(e).with_context(|| format!("cannot replace {}", path.display()));
        }
        _ => {}
    }
    let mut cmd = format!("marlas watch --run {name} --connect {endpoint}");
    if let Some(c) = creds {
        c.only(&[auth::WATCH])?.write_private(&path)?;
        cmd += &format!(" --credentials {}", path.display());
    }
    eprintln!("watch this run: {cmd}");
    Ok(())
}

/// A child's credentials go in its environment, which only its owner can read
/// (`/proc/<pid>/environ` is private, its command line is not); none: the variable is cleared,
/// so a child never inherits the caller's.
/// The resolved spec handed to the coordinator, in the temporary folder (0600, the run's name
/// in it); removed when dropped.
struct SpecFile(PathBuf);

impl SpecFile {
    fn write(spec: &RunSpec, run: &str) -> Result<Self> {
        use std::io::Write;
        use std::os::unix::fs::OpenOptionsExt;
        let path = std::env::temp_dir().join(format!("marlas-{run}.spec.toml"));
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .mode(0o600)
            .open(&path)
            .with_context(|| format!("cannot write the run spec {}", path.display()))?;
        f.write_all(spec.to_toml()?.as_bytes()).with_context(|| format!("cannot write {}", path.display()))?;
        Ok(Self(path))
    }
}

impl Drop for SpecFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.0);
    }
}

fn pass_credentials(cmd: &mut Command, creds: Option<&auth::Credentials>) {
    match creds {
        Some(c) => cmd.env(auth::ENV, c.to_text()),
        None => cmd.env_remove(auth::ENV),
    };
}

fn agent_mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Client => "client",
        Mode::Peer => "peer",
        Mode::Router => "router",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn children_are_found_beside_the_executable_then_on_path() {
        let base = std::env::temp_dir().join(format!("marlas-find-{}", std::process::id()));
        let (bin, other) = (base.join("bin"), base.join("other"));
        std::fs::create_dir_all(&bin).unwrap();
        std::fs::create_dir_all(&other).unwrap();
        let exe = bin.join("marlas");
        std::fs::write(other.join("marlas-agent"), "").unwrap();
        let path = std::env::join_paths([base.join("nowhere"), other.clone()]).unwrap();
        assert_eq!(find_binary("marlas-agent", &exe, Some(&path)), Some(other.join("marlas-agent")));
        std::fs::write(bin.join("marlas-agent"), "").unwrap();
        assert_eq!(find_binary("marlas-agent", &exe, Some(&path)), Some(bin.join("marlas-agent")));
        assert_eq!(find_binary("marlas-coordinator", &exe, Some(&path)), None);
        assert_eq!(find_binary("marlas-coordinator", &exe, None), None);
        std::fs::remove_dir_all(&base).ok();
    }

    #[test]
    fn this_process_is_alive() {
        assert!(process_alive(std::process::id()));
        assert!(!process_alive(u32::MAX));
    }
}
