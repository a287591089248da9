//! Real process failures: a robot SIGKILLed mid-run by the plan (the run equals `marlas sim`
//! with the same plan), the coordinator killed mid-run, and the launcher stopped by SIGTERM or
//! killed outright; in every case nothing is left running. Unplanned failures: `crashes.rs`.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::*;

#[test]
fn a_robot_killed_at_tick_20_leaves_the_run_to_finish_with_the_rest_as_in_sim() {
    let dir = out_dir("kill");
    let plan = dir.join("plan.toml");
    std::fs::write(&plan, "[[robot_failure]]\nrobot = 1\ntick = 20\nkind = \"kill\"\n").unwrap();
    let name = run_name("kill");
    let out = dir.join("run");
    let flags = ["--agents", "4", "--horizon", "60"];
    run_ok(
        bin("marlas")
            .arg("run")
            .args(flags)
            .args(["--name", &name])
            .arg("--failures")
            .arg(&plan)
            .arg("--out")
            .arg(&out),
        Duration::from_secs(60),
    );
    let sim_out = dir.join("sim");
    run_ok(
        bin("marlas").arg("sim").args(flags).arg("--failures").arg(&plan).arg("--out").arg(&sim_out),
        Duration::from_secs(60),
    );
    assert_same_files(&sim_out, &out, &["trajectories.csv", "summary.json", "ticks.jsonl"]);
    let s = json(&out.join("summary.json"));
    assert_eq!(s["robots_finished"], 3);
    assert_eq!(s["failed_robots"], serde_json::json!([1]));
    let rt = json(&out.join("runtime.json"));
    assert_eq!(rt["robots_lost"][0]["robot"], 1);
    assert_eq!(rt["robots_lost"][0]["cause"], "planned_kill");
    assert!(rt["robots_lost"][0]["tick"].as_u64().unwrap() >= 20);
    assert_eq!(rt["ticks_done"], 60);
    assert!(wait_for(Duration::from_secs(3), || procs_with_arg(&name).is_empty()));
}

#[test]
fn robots_exit_within_3_s_when_the_coordinator_dies() {
    let dir = out_dir("coordkill");
    let name = run_name("coordkill");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs(Vec::new());
    procs.0.push(
        bin("marlas-coordinator")
            .args(["--run", &name, "--agents", "3", "--horizon", "1000000"])
            .args(["--listen", &ep])
            .arg("--out")
            .arg(&dir)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    for i in 0..3 {
        procs.0.push(
            bin("marlas-agent")
                .args(["--id", &i.to_string(), "--run", &name, "--connect", &ep])
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
        );
    }
    let ticks = dir.join("ticks.jsonl");
    assert!(wait_for(Duration::from_secs(30), || lines(&ticks) >= 20), "the run did not get going");
    procs.0[0].kill().unwrap();
    procs.0[0].wait().unwrap();
    let killed = Instant::now();
    let all_gone =
        wait_for(Duration::from_secs(3), || procs.0[1..].iter_mut().all(|a| matches!(a.try_wait(), Ok(Some(_)))));
    assert!(all_gone, "robots still running 3 s after the coordinator died");
    eprintln!("robots gone {:?} after the coordinator", killed.elapsed());
    for a in procs.0.drain(1..) {
        let out = a.wait_with_output().unwrap();
        assert!(!out.status.success(), "a robot must report the loss");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("coordinator disappeared"), "{err}");
    }
    assert!(procs_with_arg(&name).is_empty());
}

fn start_long_run(test: &str) -> (String, std::path::PathBuf, Procs) {
    let dir = out_dir(test);
    let name = run_name(test);
    let child = bin("marlas")
        .args(["run", "--agents", "3", "--horizon", "1000000", "--name", &name])
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let guard = Procs(vec![child]);
    let ticks = dir.join("ticks.jsonl");
    assert!(wait_for(Duration::from_secs(30), || lines(&ticks) >= 20), "the run did not get going");
    let pids = procs_with_arg(&name);
    assert_eq!(pids.len(), 5, "launcher, coordinator and 3 robots: {pids:?}");
    (name, dir, guard)
}

#[test]
fn sigterm_to_marlas_run_stops_every_child() {
    let (name, dir, mut guard) = start_long_run("sigterm");
    let pid = guard.0[0].id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    assert!(
        wait_for(Duration::from_secs(5), || matches!(guard.0[0].try_wait(), Ok(Some(_)))),
        "marlas run did not stop on SIGTERM"
    );
    assert!(!guard.0[0].try_wait().unwrap().unwrap().success());
    assert!(procs_with_arg(&name).is_empty(), "children left: {:?}", procs_with_arg(&name));
    let rt = json(&dir.join("runtime.json"));
    assert_eq!(rt["completed"], false, "the coordinator was told to abort");
}

#[test]
fn a_robot_dying_on_its_own_is_marked_failed_and_the_run_goes_on() {
    let (name, dir, mut guard) = start_long_run("agentdies");
    let agent = procs_with_arg(&name)
        .into_iter()
        .find(|pid| {
            std::fs::read(format!("/proc/{pid}/cmdline"))
                .is_ok_and(|c| String::from_utf8_lossy(&c).contains("marlas-agent"))
        })
        .expect("a robot process");
    let pid = agent.to_string();
    let ticks = dir.join("ticks.jsonl");
    let before = lines(&ticks);
    assert!(Command::new("kill").args(["-KILL", &pid]).status().unwrap().success());
    assert!(wait_for(Duration::from_secs(10), || lines(&ticks) > before + 50), "the others did not go on");
    assert!(matches!(guard.0[0].try_wait(), Ok(None)), "marlas run stopped when a robot died outside the plan");
    assert_eq!(procs_with_arg(&name).len(), 4, "launcher, coordinator and 2 robots");
    let text = std::fs::read_to_string(&ticks).unwrap();
    let last: serde_json::Value = text.lines().rev().find_map(|l| serde_json::from_str(l).ok()).unwrap();
    assert_eq!(last["active"], 2);
}

#[test]
fn a_sigkilled_launcher_leaves_no_orphans() {
    let (name, dir, mut guard) = start_long_run("launcherkill");
    guard.0[0].kill().unwrap();
    guard.0[0].wait().unwrap();
    assert!(
        wait_for(Duration::from_secs(5), || procs_with_arg(&name).is_empty()),
        "orphans left: {:?}",
        procs_with_arg(&name)
    );
    let rt = json(&dir.join("runtime.json"));
    assert_eq!(rt["completed"], false);
    assert!(rt["aborted"].as_str().unwrap().contains("launcher"));
}
