//! `marlas run --routers K`: a router killed mid-run takes its robots off the run (the world
//! marks them failed), the others finish, the launcher exits 0, and nothing is left running; a
//! child router admits only its robots and holds each to its own keys, as router 0 does. (A run
//! over three routers equals `marlas sim`: `equivalence::robots_spread_over_three_routers`.)

use std::io::BufRead;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use marlas_shared::RobotId;
use marlas_shared::auth::{self, Credentials};
use marlas_shared::net::{self, Member};
use marlas_shared::protocol::coordinator_to_agent::{StopReason, WorldMsg};
use marlas_shared::protocol::encode;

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
    let started =
        wait_for(Duration::from_secs(90), || lines(&ticks) >= 20 || matches!(guard.0[0].try_wait(), Ok(Some(_))));
    if !started || lines(&ticks) < 20 {
        let _ = guard.0[0].kill();
        let out = guard.0.remove(0).wait_with_output().unwrap();
        panic!("{test}: the run did not reach tick 20 ({}): {}", out.status, String::from_utf8_lossy(&out.stderr));
    }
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

/// Starts `marlas-router` as router 1 under the coordinator at `parent` and waits until it is
/// linked and listening.
fn child_router(name: &str, listen: &str, parent: &str, creds: &Credentials) -> Child {
    let mut r = bin("marlas-router")
        .args(["--run", name, "--agents", "4", "--listen", listen, "--connect", parent])
        .args(["--zid", "a1", "--parent-zid", "a0", "--user", "router-1"])
        .env(auth::ENV, creds.to_text())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let stdout = r.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stdout).lines().map_while(Result::ok) {
            let _ = tx.send(line);
        }
    });
    let line = rx.recv_timeout(Duration::from_secs(30)).expect("router 1 prints a line");
    assert!(line.starts_with("listening on "), "router 1: {line}");
    r
}

#[test]
fn a_child_router_admits_only_its_robots_and_keeps_each_to_its_own_keys() {
    let creds = Credentials::generate(4).unwrap().with_routers(2).unwrap();
    let (dir, name) = (out_dir("routeracl"), run_name("routeracl"));
    let (ep0, ep1) = (format!("tcp/127.0.0.1:{}", free_port()), format!("tcp/127.0.0.1:{}", free_port()));
    let coordinator = bin("marlas-coordinator")
        .args(["--agents", "4", "--horizon", "1000000", "--run", &name, "--listen", &ep0, "--zid", "a0"])
        .arg("--out")
        .arg(&dir)
        .env(auth::ENV, creds.to_text())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut procs = Procs(vec![coordinator]);
    let mine = creds.only(&["router-1", "robot-1", "robot-3"]).unwrap();
    procs.0.push(child_router(&name, &ep1, &ep0, &mine));
    let login = |id: RobotId| {
        let user = auth::robot_user(id);
        let password = creds.password(&user).unwrap().to_string();
        (user, password)
    };
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    rt.block_on(async {
        let ((u3, p3), (u1, p1), (u0, p0)) = (login(3), login(1), login(0));
        let robot3 = session_as(&ep1, Some((&u3, &p3)), 20_000).await.expect("robot 3 is admitted by router 1");
        assert!(session_as(&ep1, Some((&u0, &p0)), 2000).await.is_err(), "robot 0 belongs to router 0");
        assert!(session_as(&ep1, None, 2000).await.is_err(), "a stranger connected to router 1");
        let (to3, _s3) = count(&robot3, net::world_to(&name, 3)).await;
        let (tokens, _alive) = tokens_declared(&robot3, &name).await;
        let attacker = session_as(&ep1, Some((&u1, &p1)), 5000).await.expect("robot 1 is admitted by router 1");
        let spy = session_as(&ep1, Some((&u1, &p1)), 5000).await.expect("robot 1 is admitted by router 1");
        let (spied, _s1) = count(&spy, format!("{}/world/**", net::run_root(&name))).await;
        let _fake3 = attacker.liveliness().declare_token(net::alive(&name, Member::Robot(3))).await.unwrap();
        for _ in 0..10 {
            attacker.put(net::world_to(&name, 3), encode(&WorldMsg::Stop(StopReason::Aborted))).await.unwrap();
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        assert_eq!(*to3.lock().unwrap(), 0, "robot 1 published on robot 3's world key through router 1");
        let seen = tokens.lock().unwrap().clone();
        assert_eq!(
            seen,
            vec![net::alive(&name, Member::World)],
            "the coordinator's token crosses, robot 1's fake does not"
        );
        // Robot 3 joins: the coordinator's setup crosses router 1 to it, and to no one else.
        let _token3 = robot3.liveliness().declare_token(net::alive(&name, Member::Robot(3))).await.unwrap();
        assert!(wait_for(Duration::from_secs(10), || *to3.lock().unwrap() > 0), "no setup reached robot 3");
        tokio::time::sleep(Duration::from_millis(300)).await;
        assert_eq!(*spied.lock().unwrap(), 0, "robot 1 read world messages not addressed to it");
        std::mem::forget((robot3, attacker, spy));
    });
}
