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
use marlas_shared::RobotId;
use marlas_shared::net::{self, ConnectArgs, Defaults, Mode};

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

fn binary(name: &str) -> Result<PathBuf> {
    let exe = std::env::current_exe().context("cannot find the current executable")?;
    let dir = exe.parent().context("the executable has no folder")?;
    let path = dir.join(name);
    if !path.is_file() {
        bail!(
            "{} not found next to {} (build it with `cargo build --workspace --bins`)",
            path.display(),
            exe.display()
        );
    }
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
}

async fn launch(args: &RunCmdArgs) -> Result<Summary> {
    let scenario = Scenario::from_args(&args.run)?;
    args.robots.build()?;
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
    let name = args.name.clone().unwrap_or_else(|| format!("run-{}-{port}", std::process::id()));
    net::check_run_name(&name)?;
    let mut sigint = signal(SignalKind::interrupt())?;
    let mut sigterm = signal(SignalKind::terminate())?;

    let mut cmd = Command::new(&coordinator_bin);
    cmd.args(scenario_flags(&args.run))
        .args(["--run", &name, "--controller", &args.robots.controller])
        .arg("--out")
        .arg(&args.out)
        .args(["--deadline-ms", &args.deadline_ms.to_string()])
        .args(["--listen", &endpoint, "--exit-on-stdin-eof"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped());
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
                Some(Line::Metrics(_)) => {}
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

    let session = zenoh::open(ConnectArgs { connect: vec![endpoint.clone()], ..ConnectArgs::default() }.zenoh_config(
        Defaults { mode: Mode::Client, endpoint: net::DEFAULT_ENDPOINT, connect_timeout: Duration::from_secs(10) },
    )?)
    .await
    .map_err(|e| anyhow::anyhow!("cannot watch the run: {e}"))?;
    let metrics_tx = tx.clone();
    let sub = session
        .declare_subscriber(net::metrics(&name))
        .callback(move |s| {
            let _ = metrics_tx.send(Line::Metrics(s.payload().to_bytes().into_owned()));
        })
        .await
        .map_err(|e| anyhow::anyhow!("cannot watch the run: {e}"))?;

    for i in 0..n {
        let mut a = Command::new(&agent_bin);
        a.args(["--id", &i.to_string(), "--run", &name, "--connect", &endpoint])
            .stdin(Stdio::null())
            .stdout(Stdio::null());
        if args.agent_mode != Mode::Client {
            a.args(["--mode", agent_mode_name(args.agent_mode)]);
        }
        if let Some(p) = &args.robots.policy {
            a.arg("--policy").arg(p);
        }
        let child = a.spawn().with_context(|| format!("cannot start {}", agent_bin.display()))?;
        fleet.agents.push(Some(child));
    }

    let bar = indicatif::ProgressBar::new(u64::from(scenario.config.horizon));
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} ticks {msg}").expect("a valid template"),
    );
    let mut killed = vec![false; n];
    let mut poll = tokio::time::interval(Duration::from_millis(25));
    let started = Instant::now();
    let result: Result<()> = loop {
        tokio::select! {
            l = rx.recv() => match l {
                Some(Line::Metrics(bytes)) => {
                    let Ok(rec) = serde_json::from_slice::<serde_json::Value>(&bytes) else { continue };
                    let tick = rec["tick"].as_u64().unwrap_or(0) as u32;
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
                None => {}
            },
            _ = poll.tick() => {
                if let Some(st) = fleet.coordinator.as_mut().and_then(|c| c.try_wait().ok().flatten()) {
                    fleet.coordinator = None;
                    break if st.success() { Ok(()) } else {
                        Err(anyhow::anyhow!("the coordinator failed ({st})"))
                    };
                }
                if let Some(e) = reap_agents(&mut fleet, &killed) {
                    break Err(e);
                }
            }
            _ = sigint.recv() => break Err(anyhow::anyhow!("interrupted")),
            _ = sigterm.recv() => break Err(anyhow::anyhow!("terminated")),
        }
    };
    bar.finish_and_clear();
    drop(sub);
    net::close_bounded(session, Duration::from_millis(500)).await;
    if let Err(e) = result {
        fleet.stop_all(Duration::from_secs(1));
        return Err(e);
    }
    // The coordinator has told every robot to stop and seen them leave; reap them.
    let until = Instant::now() + Duration::from_secs(3);
    while fleet.agents.iter().any(Option::is_some) && Instant::now() < until {
        reap_agents(&mut fleet, &killed);
        poll.tick().await;
    }
    fleet.stop_all(Duration::ZERO);
    tracing::info!(seconds = started.elapsed().as_secs_f64(), "run done");
    let path = args.out.join("summary.json");
    let text = std::fs::read_to_string(&path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("cannot parse {}", path.display()))
}

/// Reaps robots that exited; a robot that failed on its own (not killed by the plan) is an error.
fn reap_agents(fleet: &mut Fleet, killed: &[bool]) -> Option<anyhow::Error> {
    for (i, slot) in fleet.agents.iter_mut().enumerate() {
        let Some(st) = slot.as_mut().and_then(|c| c.try_wait().ok().flatten()) else {
            continue;
        };
        *slot = None;
        if !st.success() && !killed[i] {
            return Some(anyhow::anyhow!("robot {i} failed ({})", describe(st)));
        }
    }
    None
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

/// The scenario flags as the coordinator's command line. The pattern names every field, so a
/// flag added to `RunArgs` does not compile until it is passed on here too.
pub fn scenario_flags(a: &RunArgs) -> Vec<String> {
    let RunArgs {
        field,
        field_seed,
        size,
        agents,
        horizon,
        radius,
        sense_radius,
        history,
        start,
        seed,
        false_positive,
        false_negative,
        avoid_radius,
        beta_col,
        gamma,
        stall_guard,
        failures,
        comm_fail_at,
        estimation_fail_at,
        global_comm,
        fail,
        prior_every,
        prior_resolution,
        max_memory,
        max_output,
    } = a;
    // Floats go through `{:?}`, which round-trips every f64 exactly.
    let mut v: Vec<String> = vec![
        format!("--field={field}"),
        format!("--field-seed={field_seed}"),
        format!("--size={}x{}", size.0, size.1),
        format!("--agents={agents}"),
        format!("--horizon={horizon}"),
        format!("--radius={radius:?}"),
        format!("--history={history}"),
        format!("--start={start}"),
        format!("--seed={seed}"),
        format!("--false-positive={false_positive:?}"),
        format!("--false-negative={false_negative:?}"),
        format!("--avoid-radius={avoid_radius:?}"),
        format!("--beta-col={beta_col:?}"),
        format!("--gamma={gamma:?}"),
        format!("--stall-guard={stall_guard}"),
    ];
    let mut opt = |flag: &str, value: Option<String>| {
        if let Some(x) = value {
            v.push(format!("--{flag}={x}"));
        }
    };
    opt("sense-radius", sense_radius.map(|r| format!("{r:?}")));
    opt("failures", failures.as_ref().map(|p| p.display().to_string()));
    opt("comm-fail-at", comm_fail_at.map(|t| t.to_string()));
    opt("estimation-fail-at", estimation_fail_at.map(|t| t.to_string()));
    opt("prior-every", prior_every.map(|t| t.to_string()));
    opt("prior-resolution", prior_resolution.map(|t| t.to_string()));
    opt("max-memory", max_memory.map(|b| b.to_string()));
    opt("max-output", max_output.map(|b| b.to_string()));
    if *global_comm {
        v.push("--global-comm".into());
    }
    for (robot, tick) in fail {
        v.push(format!("--fail={robot}@{tick}"));
    }
    v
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
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        run: RunArgs,
    }

    #[test]
    fn scenario_flags_round_trip() {
        let given = [
            "--field=cshape",
            "--field-seed=3",
            "--size=20x25",
            "--agents=4",
            "--horizon=33",
            "--radius=7.5",
            "--sense-radius=0.1",
            "--history=9",
            "--start=1,2;3,4;5,6;7,8",
            "--seed=11",
            "--false-positive=0.002",
            "--false-negative=0.1",
            "--avoid-radius=1.5",
            "--beta-col=-3.25",
            "--gamma=0.95",
            "--failures=plan.toml",
            "--comm-fail-at=20",
            "--estimation-fail-at=21",
            "--global-comm",
            "--fail=1@5",
            "--fail=2@6",
            "--prior-every=50",
            "--prior-resolution=6",
            "--max-memory=3G",
            "--max-output=1000",
        ];
        let a = Cli::parse_from(std::iter::once("x").chain(given)).run;
        let flags = scenario_flags(&a);
        let b = Cli::parse_from(std::iter::once("x".to_string()).chain(flags)).run;
        assert_eq!(format!("{a:?}"), format!("{b:?}"));
    }

    #[test]
    fn this_process_is_alive() {
        assert!(process_alive(std::process::id()));
        assert!(!process_alive(u32::MAX));
    }
}
