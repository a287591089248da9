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
use std::process::{Child, Command, ExitStatus, Stdio};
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
    /// How long each robot waits for its linked teammates' histories before deciding without
    /// them (a decision without one can differ from `marlas sim`; raise it with --deadline-ms
    /// for large teams on few cores)
    #[arg(long, default_value_t = 1000)]
    pub history_wait_ms: u64,
    /// Every robot publishes its beliefs each tick, for `marlas watch --robot I` (a debug
    /// stream: about 1 KB per robot and tick on a 30x30 field, see docs/RUNTIME.md)
    #[arg(long)]
    pub debug_beliefs: bool,
    #[command(flatten)]
    pub gif: marlas_coordinator::extras::GifArgs,
}

/// The child processes of a run; whatever is still running when this is dropped is killed and
/// reaped, so no exit path (error, `?`, panic unwinding) leaves an orphan.
pub struct Fleet {
    coordinator: Option<Child>,
    /// Keeps the coordinator's standard input open; dropping it tells the coordinator to abort.
    coordinator_stdin: Option<std::process::ChildStdin>,
    agents: Vec<Option<Child>>,
}

impl Fleet {
    /// Closes the coordinator's standard input (it then tells the robots `Stop(Aborted)`, writes
    /// `runtime.json` and exits), gives everyone `grace` to leave, then kills and reaps the rest.
    fn stop_all(&mut self, grace: Duration) {
        self.coordinator_stdin = None;
        let until = Instant::now() + grace;
        let running = |c: &mut Option<Child>| c.as_mut().is_some_and(|c| matches!(c.try_wait(), Ok(None)));
        while Instant::now() < until && (running(&mut self.coordinator) || self.agents.iter_mut().any(running)) {
            std::thread::sleep(Duration::from_millis(10));
        }
        for c in self.agents.iter_mut().chain(std::iter::once(&mut self.coordinator)) {
            if let Some(mut child) = c.take() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        self.stop_all(Duration::ZERO);
    }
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

/// How long the coordinator's token may be gone, mid-run, while its process still runs, before
/// the launcher reports the coordinator as frozen or unreachable.
const COORDINATOR_GRACE: Duration = Duration::from_secs(1);

async fn launch(args: &RunCmdArgs) -> Result<Summary> {
    let spec = RunSpec::resolve(&args.run, args.robots.controller, args.robots.policy.as_deref())?;
    let scenario = Scenario::from_args(&spec.run)?;
    crate::sim::ControllerArgs { controller: spec.controller, policy: spec.policy.clone() }.build()?;
    marlas_coordinator::output::check_free(&args.out)?;
    let n = scenario.config.agents;
    let mut kills: Vec<(RobotId, u32)> =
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
    if args.routers == 0 || args.routers > crate::routers::MAX_ROUTERS {
        bail!("--routers {} is not between 1 and {}", args.routers, crate::routers::MAX_ROUTERS);
    }
    if args.routers > 1 && args.agent_mode != Mode::Client {
        bail!("--routers {} needs --agent-mode client (peers link to each other, not to a tree)", args.routers);
    }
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
    let mut cmd = Command::new(&coordinator_bin);
    cmd.arg("--spec")
        .arg(&spec_file.0)
        .args(["--run", &name])
        .arg("--out")
        .arg(&args.out)
        .args(["--deadline-ms", &args.deadline_ms.to_string()])
        .args(args.gif.flags())
        .args(["--listen", &endpoint, "--exit-on-stdin-eof"])
        .args(args.strict.then_some("--strict"))
        .args(if args.routers > 1 { vec!["--zid", tree.zids[0].as_str()] } else { vec![] })
        .args(["--lease-ms", &args.lease_ms.to_string()])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped());
    pass_credentials(&mut cmd, creds.as_ref());
    let mut child = cmd.spawn().with_context(|| format!("cannot start {}", coordinator_bin.display()))?;
    let stdin = child.stdin.take();
    let stdout = child.stdout.take().expect("stdout is piped");
    let mut fleet = Fleet { coordinator: Some(child), coordinator_stdin: stdin, agents: Vec::with_capacity(n) };
    let (tx, mut rx) = mpsc::unbounded_channel();
    let lines = tx.clone();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines().map_while(Result::ok) {
            if lines.send(Line::Coordinator(line)).is_err() {
                break;
            }
        }
    });
    let mut tail = Vec::new();
    let listening = tokio::time::Instant::now() + Duration::from_secs(20);
    loop {
        tokio::select! {
            l = rx.recv() => match l {
                Some(Line::Coordinator(l)) if l.starts_with("listening on ") => break,
                Some(Line::Coordinator(l)) => tail.push(l),
                Some(Line::Metrics(_) | Line::World(_)) => {}
                None => bail!("the coordinator exited before listening"),
            },
            _ = tokio::time::sleep_until(listening) => bail!("the coordinator did not start listening within 20 s"),
            _ = sigint.recv() => bail!("interrupted"),
            _ = sigterm.recv() => bail!("terminated"),
        }
        if let Some(st) = fleet.coordinator.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
            bail!("the coordinator exited ({st}) before listening");
        }
    }

    drop(spec_file);
    // Only now: the coordinator holds the output folder's lock, so a second run on the same folder
    // (refused) cannot replace this run's watch credentials.
    tell_watchers(&args.out, &name, &endpoint, creds.as_ref())?;
    let mut watcher =
        ConnectArgs { connect: vec![endpoint.clone()], ..ConnectArgs::default() }.zenoh_config(Defaults {
            mode: Mode::Client,
            endpoint: net::DEFAULT_ENDPOINT,
            connect_timeout: Duration::from_secs(10),
        })?;
    if let Some(c) = &creds {
        c.apply_user(&mut watcher, auth::LAUNCHER)?;
    }
    let session = zenoh::open(watcher).await.map_err(|e| anyhow::anyhow!("cannot watch the run: {e}"))?;
    let metrics_tx = tx.clone();
    let sub = session
        .declare_subscriber(net::metrics(&name))
        .callback(move |s| {
            let _ = metrics_tx.send(Line::Metrics(s.payload().to_bytes().into_owned()));
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch the run: {e}"))?;
    let world_tx = tx.clone();
    let world_sub = session
        .liveliness()
        .declare_subscriber(net::alive(&name, Member::World))
        .history(true)
        .callback(move |s| {
            let _ = world_tx.send(Line::World(s.kind() == zenoh::sample::SampleKind::Put));
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch the coordinator: {e}"))?;

    let mut routers = match &router_bin {
        Some(bin) => crate::routers::Routers::start(bin, &tree, &name, n, creds.as_ref(), args.lease_ms)?,
        None => crate::routers::Routers::none(),
    };
    for i in 0..n {
        let mut a = Command::new(&agent_bin);
        a.args(["--id", &i.to_string(), "--run", &name, "--connect", tree.endpoint_of(i)])
            .args(["--lease-ms", &args.lease_ms.to_string()])
            .args(["--history-wait-ms", &args.history_wait_ms.to_string()])
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        if args.agent_mode != Mode::Client {
            a.args(["--mode", agent_mode_name(args.agent_mode)]);
        }
        if let Some(p) = &spec.policy {
            a.arg("--policy").arg(p);
        }
        if args.debug_beliefs {
            a.arg("--debug-beliefs");
        }
        let own = match &creds {
            Some(c) => Some(agent_credentials(c, i, n, args.agent_mode)?),
            None => None,
        };
        pass_credentials(&mut a, own.as_ref());
        let child = a.spawn().with_context(|| format!("cannot start {}", agent_bin.display()))?;
        fleet.agents.push(Some(child));
    }

    let bar = crate::progress::bar(u64::from(scenario.config.horizon), "", "ticks");
    let mut killed = vec![false; n];
    let mut watch = Watch { horizon: scenario.config.horizon, ticks_done: 0, world_gone: None, strict: args.strict };
    let mut poll = tokio::time::interval(Duration::from_millis(25));
    let started = Instant::now();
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
                if let Some(e) = watch.coordinator_lost(&fleet) {
                    break Err(e);
                }
                if let Some(e) = reap_agents(&mut fleet, &killed, &watch) {
                    break Err(e);
                }
            }
            _ = sigint.recv() => break Err(anyhow::anyhow!("interrupted")),
            _ = sigterm.recv() => break Err(anyhow::anyhow!("terminated")),
        }
    };
    bar.finish_and_clear();
    drop((sub, world_sub));
    net::close_bounded(session, Duration::from_millis(500)).await;
    if let Err(e) = result {
        fleet.stop_all(Duration::from_secs(1));
        return Err(e);
    }
    // The coordinator has told every robot to stop and seen them leave; reap them. A robot
    // still frozen (SIGSTOP) will not leave: it goes at once.
    let until = Instant::now() + Duration::from_secs(3);
    let done = Watch { strict: false, ..watch };
    while fleet.agents.iter().any(Option::is_some) && Instant::now() < until {
        reap_agents(&mut fleet, &killed, &done);
        kill_frozen(&mut fleet);
        poll.tick().await;
    }
    fleet.stop_all(Duration::ZERO);
    routers.stop_all();
    tracing::info!(seconds = started.elapsed().as_secs_f64(), "run done");
    let path = args.out.join("summary.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("cannot parse {}", path.display()))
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

/// What robot `i` is given: its own line; in peer mode also its teammates' (it checks the
/// teammates that connect to it), never the launcher's.
fn agent_credentials(c: &auth::Credentials, i: usize, n: usize, mode: Mode) -> Result<auth::Credentials> {
    let me = auth::robot_user(i as RobotId);
    let users: Vec<String> = match mode {
        Mode::Peer => std::iter::once(me.clone())
            .chain((0..n).filter(|&j| j != i).map(|j| auth::robot_user(j as RobotId)))
            .collect(),
        _ => vec![me],
    };
    Ok(c.only(&users.iter().map(String::as_str).collect::<Vec<_>>())?)
}

/// What the launcher knows of the run's progress and of the coordinator, to tell a robot's
/// failure from the coordinator's.
#[derive(Debug, Clone, Copy)]
struct Watch {
    horizon: u32,
    ticks_done: u32,
    /// Since when the coordinator's liveliness token is gone.
    world_gone: Option<Instant>,
    strict: bool,
}

impl Watch {
    fn world(&mut self, alive: bool) {
        self.world_gone = if alive { None } else { self.world_gone.or(Some(Instant::now())) };
    }

    /// The coordinator's token vanished before the last tick and, `COORDINATOR_GRACE` later, its
    /// process still runs: it is frozen (SIGSTOP) or unreachable, and the run cannot go on.
    fn coordinator_lost(&self, fleet: &Fleet) -> Option<anyhow::Error> {
        let gone = self.world_gone?;
        if self.ticks_done >= self.horizon || gone.elapsed() < COORDINATOR_GRACE {
            return None;
        }
        let pid = fleet.coordinator.as_ref()?.id();
        Some(anyhow::anyhow!(
            "the coordinator (pid {pid}) stopped responding at tick {}: its liveliness token vanished {:.1} s ago \
             and the process is {}",
            self.ticks_done,
            gone.elapsed().as_secs_f64(),
            process_state(pid)
        ))
    }
}

/// Reaps robots that exited. A robot that failed on its own (not killed by the plan) is marked
/// failed by the world, which noticed its token vanish, and the run goes on; with `--strict` it
/// is an error, blamed on the coordinator if the coordinator's token is gone too (robots give up
/// when the coordinator disappears).
fn reap_agents(fleet: &mut Fleet, killed: &[bool], watch: &Watch) -> Option<anyhow::Error> {
    for (i, slot) in fleet.agents.iter_mut().enumerate() {
        let Some(st) = slot.as_mut().and_then(|c| c.try_wait().ok().flatten()) else {
            continue;
        };
        *slot = None;
        if st.success() || killed[i] {
            continue;
        }
        if !watch.strict {
            eprintln!(
                "marlas run: robot {i} exited outside the plan ({}) near tick {}; the world marks it failed",
                describe(st),
                watch.ticks_done
            );
            continue;
        }
        if watch.world_gone.is_some() {
            return Some(anyhow::anyhow!(
                "the coordinator disappeared near tick {} (robot {i} then gave up: {})",
                watch.ticks_done,
                describe(st)
            ));
        }
        return Some(anyhow::anyhow!("robot {i} failed ({}) and --strict is set", describe(st)));
    }
    None
}

/// Kills (and reaps) the robots whose process is stopped (SIGSTOP): they cannot leave.
fn kill_frozen(fleet: &mut Fleet) {
    for slot in &mut fleet.agents {
        if slot.as_ref().is_some_and(|c| process_state(c.id()).starts_with("stopped"))
            && let Some(mut c) = slot.take()
        {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A process's state from `/proc/<pid>/stat`, in words.
fn process_state(pid: u32) -> String {
    let stat = std::fs::read_to_string(Path::new("/proc").join(pid.to_string()).join("stat")).unwrap_or_default();
    let state = stat.rsplit_once(')').and_then(|(_, rest)| rest.trim_start().chars().next());
    match state {
        Some('T') => "stopped (SIGSTOP or a debugger)".into(),
        Some('t') => "stopped by a debugger".into(),
        Some('Z') | None => "gone".into(),
        Some('D') => "waiting on the disk".into(),
        Some(c) => format!("running (state {c}) but unreachable"),
    }
}

fn describe(st: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => st.to_string(),
    }
}

fn agent_mode_name(m: Mode) -> &'static str {
    match m {
        Mode::Client => "client",
        Mode::Peer => "peer",
        Mode::Router => "router",
    }
}

/// Whether `path` names a process that is still running (for tests and diagnostics).
pub fn process_alive(pid: u32) -> bool {
    let stat = std::fs::read_to_string(Path::new("/proc").join(pid.to_string()).join("stat"));
    // A zombie ("Z") has exited; it only waits for its parent to reap it.
    stat.is_ok_and(|s| s.rsplit_once(')').is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z')))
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
