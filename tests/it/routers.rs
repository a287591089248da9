//! `marlas run --routers K`: a router killed mid-run takes its robots off the run (the world
//! marks them failed), the others finish, the launcher exits 0, and nothing is left running.
//! (A run over three routers equals `marlas sim`: `equivalence::robots_spread_over_three_routers`.)

use std::process::Command;
use std::time::{Duration, Instant};

use crate::support::*;

/// The pid of router `k` of run `name` (its `--user router-<k>` names it).
fn router_pid(name: &str, k: usize) -> Option<u32> {
    let user = format!("router-{k}");
    procs_with_arg(name).into_iter().find(|pid| {
        let Ok(cmd) = std::fs::read(format!("/proc/{pid}/cmdline")) else { return false };
        let args: Vec<&[u8]> = cmd.split(|b| *b == 0).collect();
        let is_router = args.first().is_some_and(|a| String::from_utf8_lossy(a).ends_with("marlas-router"));
        is_router && args.windows(2).any(|w| w[0] == b"--user" && w[1] == user.as_bytes())
    })
}

#[test]
fn a_router_killed_mid_run_fails_its_robots_and_the_rest_finish() {
    let test = "routerkill";
    let dir = out_dir(test);
    let name = run_name(test);
    let flags = ["--agents", "7", "--horizon", "400", "--start", "corner", "--routers", "3", "--name", &name];
    let mut guard = Procs(vec![spawn_run(&flags, &dir)]);
    let ticks = dir.join("ticks.jsonl");
    let started = wait_for(Duration::from_secs(60), || lines(&ticks) >= 20);
    assert!(started, "{test}: the run did not reach tick 20");
    let pid = router_pid(&name, 2).expect("router 2 runs");
    let hit = lines(&ticks) as u64;
    assert!(Command::new("kill").args(["-KILL", &pid.to_string()]).status().unwrap().success());
    let until = Instant::now() + Duration::from_secs(120);
    while !matches!(guard.0[0].try_wait(), Ok(Some(_))) {
        assert!(Instant::now() < until, "{test}: the run did not finish");
        std::thread::sleep(Duration::from_millis(20));
    }
    let out = guard.0.remove(0).wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{test}: marlas run failed ({}): {stderr}", out.status);
    assert!(stderr.contains("router 2 exited"), "{test}: {stderr}");
    let s = json(&dir.join("summary.json"));
    assert_eq!(s["failed_robots"], serde_json::json!([2, 5]), "{test}: router 2 held robots 2 and 5");
    assert_eq!(s["robots_finished"], 5);
    let rt = json(&dir.join("runtime.json"));
    assert_eq!((rt["completed"].as_bool(), rt["ticks_done"].as_u64()), (Some(true), Some(400)));
    for robot in [2, 5] {
        let lost = rt["robots_lost"].as_array().unwrap().iter().find(|l| l["robot"] == robot);
        let lost = lost.unwrap_or_else(|| panic!("{test}: robot {robot} not lost: {}", rt["robots_lost"]));
        assert!(lost["tick"].as_u64().unwrap() >= hit, "{test}: lost before the kill: {lost}");
    }
    assert!(wait_for(Duration::from_secs(5), || procs_with_arg(&name).is_empty()), "{test}: processes left");
}
