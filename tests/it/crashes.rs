//! Unplanned failures in `marlas run`: robots SIGKILLed or SIGSTOPped at random (seeded) ticks,
//! k of N up to N-1, are marked failed at the tick they were lost and the rest finish (exit 0,
//! `summary.json` lists them); a robot resumed after a freeze is told it failed and exits 0; a
//! frozen coordinator is reported as the coordinator; `--strict` keeps the old abort.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::*;

/// SplitMix64: a tiny seeded generator, so every case is the same on every machine.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Fault {
    Kill,
    /// SIGSTOP, then SIGCONT after this long (None: frozen to the end).
    Freeze(Option<Duration>),
}

/// The pid of robot `id` of run `name`.
fn agent_pid(name: &str, id: usize) -> Option<u32> {
    procs_with_arg(name).into_iter().find(|pid| {
        let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else { return false };
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        let is_agent = args.first().is_some_and(|a| String::from_utf8_lossy(a).ends_with("marlas-agent"));
        is_agent && args.windows(2).any(|w| w[0] == b"--id" && w[1] == id.to_string().as_bytes())
    })
}

fn signal(pid: u32, sig: &str) {
    assert!(Command::new("kill").args([sig, &pid.to_string()]).status().unwrap().success(), "kill {sig} {pid}");
}

/// One `marlas run` with `faults` (robot, tick, fault) injected as the tick log reaches each
/// tick; asserts exit 0 and a summary and report that list exactly the victims.
fn run_with_faults(test: &str, agents: usize, horizon: u32, faults: &[(usize, u32, Fault)]) {
    let dir = out_dir(test);
    let name = run_name(test);
    let (n, h) = (agents.to_string(), horizon.to_string());
    let child = spawn_run(&["--agents", &n, "--horizon", &h, "--name", &name], &dir);
    let mut guard = Procs(vec![child]);
    let ticks = dir.join("ticks.jsonl");
    let mut pending: Vec<(usize, u32, Fault)> = faults.to_vec();
    pending.sort_by_key(|f| f.1);
    let mut resume: Vec<(u32, Instant)> = Vec::new();
    let mut hit_at = vec![None; agents];
    let until = Instant::now() + Duration::from_secs(120);
    while !matches!(guard.0[0].try_wait(), Ok(Some(_))) {
        assert!(Instant::now() < until, "{test}: the run did not finish");
        let done = lines(&ticks) as u32;
        while pending.first().is_some_and(|f| f.1 <= done) {
            let (robot, _, fault) = pending.remove(0);
            let pid = agent_pid(&name, robot).unwrap_or_else(|| panic!("{test}: robot {robot} is not running"));
            hit_at[robot] = Some(lines(&ticks) as u32);
            match fault {
                Fault::Kill => signal(pid, "-KILL"),
                Fault::Freeze(back) => {
                    signal(pid, "-STOP");
                    if let Some(after) = back {
                        resume.push((pid, Instant::now() + after));
                    }
                }
            }
        }
        resume.retain(|&(pid, at)| {
            if Instant::now() < at {
                return true;
            }
            // The launcher kills a robot still frozen when the run ends: then there is no one
            // to resume (and the checks below still need it listed as failed).
            let _ = Command::new("kill").args(["-CONT", &pid.to_string()]).stderr(Stdio::null()).status();
            false
        });
        std::thread::sleep(Duration::from_millis(2));
    }
    let out = guard.0.remove(0).wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{test}: marlas run failed ({}): {stderr}", out.status);
    assert!(pending.is_empty(), "{test}: the run ended before faults {pending:?}");
    let mut victims: Vec<usize> = faults.iter().map(|f| f.0).collect();
    victims.sort();
    let s = json(&dir.join("summary.json"));
    assert_eq!(s["failed_robots"], serde_json::json!(victims), "{test}");
    assert_eq!(s["robots_finished"], agents - victims.len(), "{test}");
    let rt = json(&dir.join("runtime.json"));
    assert_eq!((rt["completed"].as_bool(), rt["ticks_done"].as_u64()), (Some(true), Some(u64::from(horizon))));
    for &(robot, _, fault) in faults {
        let lost = rt["robots_lost"].as_array().unwrap().iter().find(|l| l["robot"] == robot);
        let lost = lost.unwrap_or_else(|| panic!("{test}: robot {robot} not in robots_lost: {}", rt["robots_lost"]));
        let tick = lost["tick"].as_u64().unwrap() as u32;
        assert!(tick >= hit_at[robot].unwrap(), "{test}: robot {robot} lost at {tick}, hit at {:?}", hit_at[robot]);
        if let Fault::Freeze(Some(_)) = fault {
            // Resumed: told it failed, it left cleanly (the launcher reports any other exit).
            assert!(!stderr.contains(&format!("robot {robot} exited")), "{test}: {stderr}");
        }
    }
    assert!(wait_for(Duration::from_secs(3), || procs_with_arg(&name).is_empty()), "{test}: processes left");
}

fn random_faults(rng: &mut Rng, agents: usize, k: usize, first: u32, last: u32) -> Vec<(usize, u32, Fault)> {
    let mut robots: Vec<usize> = (0..agents).collect();
    let mut out = Vec::new();
    for _ in 0..k {
        let robot = robots.remove(rng.below(robots.len() as u64) as usize);
        let tick = first + rng.below(u64::from(last - first)) as u32;
        let fault = match rng.below(3) {
            0 => Fault::Kill,
            1 => Fault::Freeze(None),
            _ => Fault::Freeze(Some(Duration::from_millis(2500))),
        };
        out.push((robot, tick, fault));
    }
    out
}

#[test]
fn robots_killed_or_frozen_at_random_ticks_fail_and_the_rest_finish() {
    let mut rng = Rng(12);
    for (case, k) in [1, 2, 3].into_iter().enumerate() {
        let faults = random_faults(&mut rng, 4, k, 10, 150);
        eprintln!("case {case}: {faults:?}");
        run_with_faults(&format!("crash{case}"), 4, 300, &faults);
    }
}

#[test]
fn every_kind_of_fault_at_once_two_kills_and_a_freeze_of_five() {
    let mut rng = Rng(7);
    let mut faults = random_faults(&mut rng, 5, 3, 10, 150);
    faults[0].2 = Fault::Kill;
    faults[1].2 = Fault::Kill;
    faults[2].2 = Fault::Freeze(Some(Duration::from_millis(3000)));
    eprintln!("{faults:?}");
    run_with_faults("crashmix", 5, 300, &faults);
}

fn long_run(test: &str, extra: &[&str]) -> (String, std::path::PathBuf, Procs) {
    let dir = out_dir(test);
    let name = run_name(test);
    let mut args = vec!["--agents", "3", "--horizon", "1000000", "--name", &name];
    args.extend_from_slice(extra);
    let child = spawn_run(&args, &dir);
    let guard = Procs(vec![child]);
    assert!(wait_for(Duration::from_secs(30), || lines(&dir.join("ticks.jsonl")) >= 20), "the run did not get going");
    (name, dir, guard)
}

fn ends_with_error(guard: &mut Procs, within: Duration) -> String {
    assert!(wait_for(within, || matches!(guard.0[0].try_wait(), Ok(Some(_)))), "marlas run did not stop");
    let out = guard.0.remove(0).wait_with_output().unwrap();
    assert!(!out.status.success());
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn strict_keeps_the_abort_on_an_unplanned_death() {
    let (name, _dir, mut guard) = long_run("strict", &["--strict"]);
    signal(agent_pid(&name, 1).expect("robot 1"), "-KILL");
    let err = ends_with_error(&mut guard, Duration::from_secs(5));
    assert!(err.contains("--strict"), "{err}");
    assert!(wait_for(Duration::from_secs(3), || procs_with_arg(&name).is_empty()), "children left");
}

#[test]
fn a_frozen_coordinator_is_reported_as_the_coordinator() {
    let (name, _dir, mut guard) = long_run("coordfreeze", &[]);
    let coordinator = procs_with_arg(&name)
        .into_iter()
        .find(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| String::from_utf8_lossy(&c).contains("marlas-coordinator"))
        })
        .expect("the coordinator");
    signal(coordinator, "-STOP");
    let err = ends_with_error(&mut guard, Duration::from_secs(10));
    assert!(err.contains("the coordinator") && err.contains("stopped"), "{err}");
    // The robots print their own loss of the coordinator; the launcher must not blame one.
    assert!(!err.contains("robot 0 failed") && !err.contains("marlas: error: robot"), "{err}");
    assert!(wait_for(Duration::from_secs(3), || procs_with_arg(&name).is_empty()), "children left");
}

#[test]
fn a_robot_resumed_after_a_freeze_is_told_it_failed_and_exits_cleanly() {
    let dir = out_dir("resume");
    let name = run_name("resume");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs(Vec::new());
    procs.0.push(
        bin("marlas-coordinator")
            .args(["--run", &name, "--agents", "3", "--horizon", "1000000", "--listen", &ep])
            .arg("--out")
            .arg(&dir)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    for i in 0..3 {
        procs.0.push(
            bin("marlas-agent").args(["--id", &i.to_string(), "--run", &name, "--connect", &ep]).spawn().unwrap(),
        );
    }
    let ticks = dir.join("ticks.jsonl");
    assert!(wait_for(Duration::from_secs(30), || lines(&ticks) >= 20), "the run did not get going");
    let robot = procs.0[2].id();
    signal(robot, "-STOP");
    std::thread::sleep(Duration::from_millis(2500));
    let during = lines(&ticks);
    signal(robot, "-CONT");
    let left = wait_for(Duration::from_secs(5), || matches!(procs.0[2].try_wait(), Ok(Some(_))));
    assert!(left, "the resumed robot did not leave");
    assert!(procs.0[2].try_wait().unwrap().unwrap().success(), "the resumed robot must exit 0");
    let more = lines(&ticks);
    assert!(more > during, "the others go on ({during} -> {more} ticks)");
    assert!(matches!(procs.0[0].try_wait(), Ok(None)), "the coordinator goes on");
    signal(procs.0[0].id(), "-TERM");
    assert!(wait_for(Duration::from_secs(5), || matches!(procs.0[0].try_wait(), Ok(Some(_)))));
    let rt = json(&dir.join("runtime.json"));
    let lost = &rt["robots_lost"][0];
    assert_eq!((lost["robot"].as_u64(), lost["cause"].as_str()), (Some(1), Some("token")), "{rt}");
    assert!(lost["tick"].as_u64().unwrap() as usize <= during);
}
