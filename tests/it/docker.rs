//! The team as containers (docker-compose.yml, scripts/docker-build.sh): the image is built from
//! the binaries under test, then one compose episode per case, in sequence so they share the
//! build and do not compete for the two cores: the episode equals `marlas sim`, a plan file
//! mounted into the coordinator takes effect (with a generated compose file for another N), and
//! a robot container killed with `docker kill` or cut off with `docker network disconnect`
//! mid-run leaves the rest to finish. Skipped, with the reason printed, where no Docker engine
//! answers (or MARLAS_SKIP_DOCKER is set), so the suite still runs without Docker.

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use crate::support::*;

/// The image the test builds (not `marlas:dev`, which is the user's).
const IMAGE: &str = "marlas:it";

/// Long enough that a robot can be killed or cut off mid-run, short enough to finish in seconds
/// (a tick takes about 2 ms here).
const LONG_HORIZON: u32 = 2000;

/// A line on the real standard error: the test harness captures `eprintln!` of passing tests,
/// and a skip or the timings must show in CI's log.
fn say(line: &str) {
    use std::io::Write;
    let _ = writeln!(std::io::stderr(), "{line}");
}

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tests/ is in the repository").to_path_buf()
}

/// Output of a command that must succeed within `timeout`; None if it could not even start.
fn try_output(cmd: &mut Command, timeout: Duration) -> Option<Output> {
    let child = cmd.stdin(Stdio::null()).stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().ok()?;
    let mut guard = Procs(vec![child]);
    let done = wait_for(timeout, || matches!(guard.0[0].try_wait(), Ok(Some(_))));
    assert!(done, "{cmd:?} did not finish within {timeout:?}");
    guard.0.remove(0).wait_with_output().ok()
}

fn ok(cmd: &mut Command, timeout: Duration) -> String {
    let out = try_output(cmd, timeout).unwrap_or_else(|| panic!("cannot start {cmd:?}"));
    assert!(
        out.status.success(),
        "{cmd:?} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

fn docker(args: &[&str]) -> String {
    ok(Command::new("docker").args(args), Duration::from_secs(60))
}

/// `docker compose` (the plugin) or `docker-compose` (the standalone tool), or why neither runs.
fn compose_tool() -> Result<Vec<String>, String> {
    if std::env::var_os("MARLAS_SKIP_DOCKER").is_some() {
        return Err("MARLAS_SKIP_DOCKER is set".into());
    }
    let answers = |program: &str, args: &[&str]| {
        try_output(Command::new(program).args(args), Duration::from_secs(30)).is_some_and(|o| o.status.success())
    };
    if !answers("docker", &["info"]) {
        return Err("no Docker engine answers `docker info`".into());
    }
    if answers("docker", &["compose", "version"]) {
        return Ok(vec!["docker".into(), "compose".into()]);
    }
    if answers("docker-compose", &["version"]) {
        return Ok(vec!["docker-compose".into()]);
    }
    Err("a Docker engine answers, but neither `docker compose` nor `docker-compose` is installed".into())
}

/// `uid:gid` of this process, so the files the containers write belong to the test.
fn user() -> String {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next().map(str::to_string))
            .unwrap_or_else(|| "0".into())
    };
    format!("{}:{}", field("Uid:"), field("Gid:"))
}

/// One compose project (unique name, so a leftover never clashes); `down -v` when dropped.
struct Project {
    tool: Vec<String>,
    file: PathBuf,
    name: String,
    env: Vec<(&'static str, String)>,
    out: PathBuf,
}

impl Project {
    fn new(tool: &[String], case: &str, file: PathBuf, plan: &Path, horizon: u32) -> Self {
        let dir = out_dir(&format!("docker-{case}"));
        let out = dir.join("compose");
        std::fs::create_dir_all(&out).expect("output folder");
        let name = format!("marlas-it-{}-{case}", std::process::id());
        // This run's credentials, one file per service (at most five robots here).
        let secrets = dir.join("secrets");
        ok(Command::new(repo().join("scripts/docker-credentials.sh")).arg("5").arg(&secrets), Duration::from_secs(10));
        // The run spec the coordinator mounts: the shipped docker/run.toml with this horizon.
        let shipped = std::fs::read_to_string(repo().join("docker/run.toml")).expect("docker/run.toml");
        assert!(shipped.contains("\nhorizon = 200\n"), "docker/run.toml sets the horizon: {shipped}");
        let spec = dir.join("run.toml");
        std::fs::write(&spec, shipped.replace("\nhorizon = 200\n", &format!("\nhorizon = {horizon}\n"))).expect("spec");
        // Every variable the compose file reads, so nothing leaks in from the caller's shell.
        let env = vec![
            ("MARLAS_IMAGE", IMAGE.to_string()),
            ("MARLAS_RUN", run_name(&format!("dk-{case}"))),
            ("MARLAS_SPEC", spec.display().to_string()),
            ("MARLAS_FLAGS", String::new()),
            ("MARLAS_OUT", out.display().to_string()),
            ("MARLAS_PLAN", plan.display().to_string()),
            ("MARLAS_SECRETS", secrets.display().to_string()),
            ("MARLAS_USER", user()),
            ("MARLAS_LEASE_MS", "1000".into()),
            ("MARLAS_DEADLINE_MS", "2000".into()),
            ("MARLAS_LOG", "info,zenoh=warn".into()),
            ("NO_COLOR", "1".into()),
        ];
        Self { tool: tool.to_vec(), file, name, env, out }
    }

    fn cmd(&self, args: &[&str]) -> Command {
        let mut c = Command::new(&self.tool[0]);
        c.args(&self.tool[1..]).arg("-f").arg(&self.file).args(["-p", &self.name]).args(args);
        c.envs(self.env.iter().map(|(k, v)| (*k, v.as_str())));
        c
    }

    /// The container of `service` (waiting for compose to create it), found by the labels both
    /// compose tools set: one quick `docker ps` instead of a compose start-up.
    fn container(&self, service: &str) -> String {
        let project = format!("label=com.docker.compose.project={}", self.name);
        let service = format!("label=com.docker.compose.service={service}");
        let mut id = String::new();
        let found = wait_for(Duration::from_secs(60), || {
            id = docker(&["ps", "-aq", "--filter", &project, "--filter", &service]);
            !id.is_empty()
        });
        assert!(found, "no container for {service} in project {}", self.name);
        id
    }

    fn logs(&self) -> String {
        try_output(&mut self.cmd(&["logs", "--no-color"]), Duration::from_secs(30))
            .map(|o| String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr))
            .unwrap_or_default()
    }

    /// Starts the episode (attached, so it returns when every container has exited) in the
    /// background; the process is killed when the returned guard drops.
    fn up_background(&self) -> Procs {
        let log = std::fs::File::create(self.out.with_file_name("compose-up.log")).expect("log file");
        let child = self
            .cmd(&["up", "--no-color"])
            .stdin(Stdio::null())
            .stdout(log.try_clone().expect("log file"))
            .stderr(log)
            .spawn()
            .expect("compose up starts");
        Procs(vec![child])
    }

    /// Waits for a container to exit; its exit code.
    fn wait_exit(&self, id: &str, timeout: Duration) -> i64 {
        // `docker wait` returns at once for a container that was created but has not started.
        let started =
            wait_for(Duration::from_secs(60), || docker(&["inspect", "-f", "{{.State.Status}}", id]) != "created");
        assert!(started, "container {id} never started");
        let out = try_output(Command::new("docker").args(["wait", id]), timeout).expect("docker wait starts");
        let code = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap_or(-1);
        assert!(out.status.success(), "docker wait {id}: {}", String::from_utf8_lossy(&out.stderr));
        code
    }

    fn wait_coordinator(&self) {
        let code = self.wait_exit(&self.container("coordinator"), Duration::from_secs(120));
        assert_eq!(code, 0, "the coordinator failed; logs:\n{}", self.logs());
    }

    fn ticks_logged(&self) -> usize {
        lines(&self.out.join("ticks.jsonl"))
    }
}

impl Drop for Project {
    fn drop(&mut self) {
        let _ = self
            .cmd(&["down", "-v", "--remove-orphans", "-t", "2"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status();
    }
}

const FILES: &[&str] = &["trajectories.csv", "summary.json", "ticks.jsonl"];

/// The flags `marlas sim` needs for the run a project's environment describes.
fn sim_flags(agents: usize, horizon: u32) -> Vec<String> {
    ["--agents", &agents.to_string(), "--field", "mog", "--size", "30x30", "--seed", "0"]
        .iter()
        .map(|s| s.to_string())
        .chain(["--horizon".to_string(), horizon.to_string()])
        .collect()
}

fn sim_into(flags: &[String], extra: &[&str], dir: &Path) {
    let mut all: Vec<&str> = flags.iter().map(String::as_str).collect();
    all.extend_from_slice(extra);
    sim(&all, dir);
}

/// `docker compose up --abort-on-container-exit --exit-code-from coordinator`, as documented,
/// equals `marlas sim`; the default plan file (docker/plan.toml) injects nothing.
fn episode_equals_sim(tool: &[String]) {
    let p = Project::new(tool, "eq", repo().join("docker-compose.yml"), &repo().join("docker/plan.toml"), 200);
    let mut child = p
        .cmd(&["up", "--abort-on-container-exit", "--exit-code-from", "coordinator"])
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("compose up starts");
    let done = wait_for(Duration::from_secs(120), || matches!(child.try_wait(), Ok(Some(_))));
    if !done {
        let _ = child.kill();
    }
    let out = child.wait_with_output().expect("compose up output");
    assert!(done && out.status.success(), "compose up: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    let sim_dir = p.out.parent().unwrap().join("sim");
    sim_into(&sim_flags(5, 200), &[], &sim_dir);
    assert_same_files(&sim_dir, &p.out, FILES);
    // The spec the container wrote re-runs the episode on the host.
    let again = p.out.parent().unwrap().join("sim-from-spec");
    sim(&["--spec", p.out.join("spec.toml").to_str().expect("a UTF-8 path")], &again);
    assert_same_files(&sim_dir, &again, FILES);
    let rt = json(&p.out.join("runtime.json"));
    assert_eq!(rt["completed"], true);
    assert_eq!(rt["missed_actions"], 0);
    // Every robot reached the coordinator by the service name `coordinator`.
    assert_eq!(rt["acts_accepted"], 5 * 200);
}

/// A plan stopping robot 1 at tick 10, mounted into the coordinator of a generated 3-robot
/// compose file: the same as `marlas sim --failures` with that plan.
fn plan_file_takes_effect(tool: &[String]) {
    let dir = out_dir("docker-plan-src");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, "[[robot_failure]]\nrobot = 1\ntick = 10\nkind = \"stop\"\n").unwrap();
    let file = dir.join("compose-3.yml");
    let yml = ok(Command::new(repo().join("scripts/docker-compose-gen.sh")).arg("3"), Duration::from_secs(10));
    std::fs::write(&file, yml + "\n").unwrap();
    let p = Project::new(tool, "plan", file, &plan, 60);
    let _up = p.up_background();
    p.wait_coordinator();
    let sim_dir = dir.join("sim");
    sim_into(&sim_flags(3, 60), &["--failures", plan.to_str().unwrap()], &sim_dir);
    assert_same_files(&sim_dir, &p.out, FILES);
    let s = json(&p.out.join("summary.json"));
    assert_eq!(s["failed_robots"], serde_json::json!([1]));
    assert_eq!(s["robots_finished"], 2);
    // The stopped robot's container ended cleanly on the world's order.
    assert_eq!(p.wait_exit(&p.container("agent1"), Duration::from_secs(10)), 0);
}

/// Waits until the run is past tick 20, then injects a failure; the tick it was injected at.
fn mid_run(p: &Project, what: &str, inject: impl FnOnce()) -> u32 {
    assert!(
        wait_for(Duration::from_secs(60), || p.ticks_logged() >= 20),
        "the run did not get to tick 20; logs:\n{}",
        p.logs()
    );
    let at = p.ticks_logged();
    assert!(at < LONG_HORIZON as usize / 2, "the run went too fast to {what} a robot mid-run (tick {at})");
    inject();
    at as u32
}

fn check_lost_one(p: &Project, victim: u64, from_tick: u32) -> serde_json::Value {
    let s = json(&p.out.join("summary.json"));
    assert_eq!(s["robots_finished"], 4, "{s}");
    assert_eq!(s["failed_robots"], serde_json::json!([victim]));
    let rt = json(&p.out.join("runtime.json"));
    assert_eq!(rt["completed"], true);
    assert_eq!(rt["ticks_done"], LONG_HORIZON);
    assert_eq!(rt["robots_lost"][0]["robot"], victim);
    let lost_at = rt["robots_lost"][0]["tick"].as_u64().unwrap();
    assert!(lost_at >= u64::from(from_tick) && lost_at < u64::from(LONG_HORIZON), "lost at tick {lost_at}");
    say(&format!("docker: robot {victim} hit after tick {from_tick}, the world lost it at tick {lost_at}"));
    // The others finished and left on the world's stop.
    for i in (0..5).filter(|&i| i != victim) {
        let code = p.wait_exit(&p.container(&format!("agent{i}")), Duration::from_secs(10));
        assert_eq!(code, 0, "robot {i} exited with {code}");
    }
    rt
}

/// `docker kill` of robot 2's container mid-run: the run completes with the other four.
fn killed_robot(tool: &[String]) {
    let p =
        Project::new(tool, "kill", repo().join("docker-compose.yml"), &repo().join("docker/plan.toml"), LONG_HORIZON);
    let _up = p.up_background();
    let mut victim = String::new();
    let at = mid_run(&p, "kill", || {
        victim = p.container("agent2");
        docker(&["kill", &victim]);
    });
    p.wait_coordinator();
    check_lost_one(&p, 2, at);
    assert_eq!(p.wait_exit(&victim, Duration::from_secs(10)), 137, "SIGKILL");
}

/// `docker network disconnect` of robot 3 mid-run: the world notices within about a second (the
/// 1000 ms lease), stops waiting for it, and the run completes; the robot notices too and exits.
fn disconnected_robot(tool: &[String]) {
    let p =
        Project::new(tool, "disc", repo().join("docker-compose.yml"), &repo().join("docker/plan.toml"), LONG_HORIZON);
    let _up = p.up_background();
    let coordinator = p.container("coordinator");
    let victim = p.container("agent3");
    let mut cut = Instant::now();
    let at = mid_run(&p, "disconnect", || {
        // Read once the robot runs: a container only joins its networks when it starts.
        let format = "{{range $k, $v := .NetworkSettings.Networks}}{{$k}} {{end}}";
        let nets = docker(&["inspect", "-f", format, &victim]);
        let net = nets.split_whitespace().next().expect("the robot is on a network").to_string();
        cut = Instant::now();
        docker(&["network", "disconnect", &net, &victim]);
    });
    let noticed = wait_for(Duration::from_secs(10), || {
        let out = try_output(Command::new("docker").args(["logs", &coordinator]), Duration::from_secs(10));
        out.is_some_and(|o| String::from_utf8_lossy(&o.stderr).contains("robot gone"))
    });
    let silent_after = cut.elapsed();
    assert!(noticed, "the world did not notice the cut-off robot; logs:\n{}", p.logs());
    say(&format!("docker: the world noticed the disconnected robot {silent_after:?} after the cut"));
    assert!(silent_after < Duration::from_millis(3000), "noticed only after {silent_after:?}");
    p.wait_coordinator();
    let rt = check_lost_one(&p, 3, at);
    assert!(rt["missed_actions"].as_u64().unwrap() <= 1, "{rt}");
    assert_ne!(p.wait_exit(&victim, Duration::from_secs(10)), 0, "the cut-off robot reports the loss");
    let logs = docker_logs(&victim);
    assert!(logs.contains("coordinator disappeared"), "{logs}");
}

/// `docker stop` (SIGTERM) of a robot mid-run, then `compose down` of the rest: each process,
/// PID 1 in its container with no init, handles SIGTERM and exits 0 at once, so nothing waits
/// for the SIGKILL that follows the grace period.
fn stopped_quickly(tool: &[String]) {
    let p = Project::new(tool, "stop", repo().join("docker-compose.yml"), &repo().join("docker/plan.toml"), 100_000);
    let _up = p.up_background();
    let mut victim = String::new();
    let mut took = Duration::ZERO;
    mid_run(&p, "stop", || {
        victim = p.container("agent0");
        let t = Instant::now();
        docker(&["stop", "-t", "10", &victim]);
        took = t.elapsed();
    });
    say(&format!("docker: docker stop of a robot took {took:?}"));
    assert!(took < Duration::from_secs(3), "docker stop took {took:?}");
    assert_eq!(p.wait_exit(&victim, Duration::from_secs(10)), 0);
    assert!(docker_logs(&victim).contains("stopped by signal"), "{}", docker_logs(&victim));
    let ids: Vec<String> = (1..5).map(|i| p.container(&format!("agent{i}"))).collect();
    let t = Instant::now();
    // Only the robots: the coordinator's own SIGTERM (an abort) is `marlas run`'s business.
    let mut stop = Command::new("docker");
    stop.args(["stop", "-t", "10"]).args(&ids);
    ok(&mut stop, Duration::from_secs(30));
    let took = t.elapsed();
    say(&format!("docker: docker stop of the other 4 robots took {took:?}"));
    assert!(took < Duration::from_secs(5), "stopping the robots took {took:?}");
    for id in &ids {
        assert_eq!(p.wait_exit(id, Duration::from_secs(10)), 0, "{}", docker_logs(id));
    }
}

fn docker_logs(id: &str) -> String {
    let o = try_output(Command::new("docker").args(["logs", id]), Duration::from_secs(10)).expect("docker logs");
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

#[test]
fn the_compose_file_is_the_generator_output_for_five() {
    let out = Command::new(repo().join("scripts/docker-compose-gen.sh")).arg("5").output().expect("bash runs");
    assert!(out.status.success());
    let checked_in = std::fs::read(repo().join("docker-compose.yml")).unwrap();
    assert!(
        out.stdout == checked_in,
        "docker-compose.yml is stale: scripts/docker-compose-gen.sh 5 > docker-compose.yml"
    );
}

#[test]
fn the_team_in_containers() {
    let tool = match compose_tool() {
        Ok(t) => t,
        Err(why) => {
            say(&format!("docker tests skipped: {why}"));
            return;
        }
    };
    let started = Instant::now();
    let timed = |name: &str, case: &dyn Fn(&[String])| {
        let t = Instant::now();
        case(&tool);
        say(&format!("docker: {name} in {:.1} s", t.elapsed().as_secs_f64()));
    };
    timed("image build", &|_| {
        let out = ok(
            Command::new(repo().join("scripts/docker-build.sh")).arg("--bin-dir").arg(bin_dir()).args(["--tag", IMAGE]),
            Duration::from_secs(180),
        );
        say(&out);
    });
    timed("episode equals marlas sim", &episode_equals_sim);
    timed("plan file (3 robots)", &plan_file_takes_effect);
    timed("docker kill", &killed_robot);
    timed("docker network disconnect", &disconnected_robot);
    timed("docker stop (SIGTERM to PID 1)", &stopped_quickly);
    say(&format!("docker: all cases in {:.1} s", started.elapsed().as_secs_f64()));
}
