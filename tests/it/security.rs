//! Authentication and access control at the coordinator's router: a client without the run's
//! credentials (or with a wrong password) cannot connect; a client holding robot 2's credentials
//! cannot publish the world's messages, act or declare a token as robot 3, or read what is
//! addressed to others; with such a client attacking throughout, a run still equals `marlas sim`.

use std::process::{Child, Stdio};
use std::time::Duration;

use marlas_shared::auth::{self, Credentials};
use marlas_shared::net::{self, Member};
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::agent_to_coordinator::AgentMsg;
use marlas_shared::protocol::coordinator_to_agent::{StopReason, WorldMsg};
use marlas_shared::protocol::{CompactHistory, encode};
use marlas_shared::{Cell, RobotId};

use crate::support::*;

fn coordinator(name: &str, ep: &str, creds: &Credentials, flags: &[&str], out: &std::path::Path) -> Child {
    bin("marlas-coordinator")
        .args(flags)
        .args(["--run", name, "--listen", ep])
        .arg("--out")
        .arg(out)
        .env(auth::ENV, creds.to_text())
        .stdout(Stdio::null())
        .spawn()
        .unwrap()
}

fn agent(name: &str, ep: &str, creds: &Credentials, id: RobotId) -> Child {
    let own = creds.only(&[&auth::robot_user(id)]).unwrap();
    bin("marlas-agent")
        .args(["--id", &id.to_string(), "--run", name, "--connect", ep])
        .env(auth::ENV, own.to_text())
        .spawn()
        .unwrap()
}

fn login(creds: &Credentials, id: RobotId) -> (String, String) {
    let user = auth::robot_user(id);
    let password = creds.password(&user).unwrap().to_string();
    (user, password)
}

/// Counts the samples a subscription of `session` on `key` receives.
fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap()
}

#[test]
fn the_router_refuses_strangers_and_keeps_each_robot_to_its_own_keys() {
    let creds = Credentials::generate(4).unwrap();
    let dir = out_dir("acl");
    let name = run_name("acl");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let _procs = Procs(vec![coordinator(&name, &ep, &creds, &["--agents", "4", "--horizon", "1000000"], &dir)]);
    runtime().block_on(async {
        let (u3, p3) = login(&creds, 3);
        let (u2, p2) = login(&creds, 2);
        // The legitimate robot 3 first, so the router is known to answer.
        let robot3 = session_as(&ep, Some((&u3, &p3)), 20_000).await.expect("robot 3's credentials are accepted");
        assert!(session_as(&ep, None, 2000).await.is_err(), "a client without credentials connected");
        assert!(session_as(&ep, Some((&u2, "wrong")), 2000).await.is_err(), "a wrong password connected");
        assert!(session_as(&ep, Some(("robot-9", &p2)), 2000).await.is_err(), "an unknown user connected");

        let (to3, _s1) = count(&robot3, net::world_to(&name, 3)).await;
        let (tokens, _alive) = tokens_declared(&robot3, &name).await;

        let attacker = session_as(&ep, Some((&u2, &p2)), 5000).await.expect("robot 2's credentials are accepted");
        // A second session of robot 2 reads (a session's own puts reach its own subscribers
        // without the router, so the reader must not be the writer).
        let spy = session_as(&ep, Some((&u2, &p2)), 5000).await.expect("robot 2's credentials are accepted");
        let (spied, _s2) = count(&spy, format!("{}/world/**", net::run_root(&name))).await;
        let (spied3, _s3) = count(&spy, net::world_to(&name, 3)).await;
        let (metrics, _s4) = count(&spy, net::metrics(&name)).await;
        let (acts, _s5) = count(&spy, format!("{}/agent/*/act", net::run_root(&name))).await;
        let (histories, _s6) = count(&spy, net::all_histories(&name)).await;
        let _fake3 = attacker.liveliness().declare_token(net::alive(&name, Member::Robot(3))).await.unwrap();
        let _fake7 = attacker.liveliness().declare_token(net::alive(&name, Member::Robot(7))).await.unwrap();
        for _ in 0..20 {
            for to in 0..4 {
                attacker.put(net::world_to(&name, to), encode(&WorldMsg::Stop(StopReason::Aborted))).await.unwrap();
            }
            let act = AgentMsg::Act { robot: 3, tick: 0, action: 1 };
            attacker.put(net::act(&name, 3), encode(&act)).await.unwrap();
            attacker.put(net::metrics(&name), br#"{"tick": 5}"#.to_vec()).await.unwrap();
            let h = HistoryMsg { sender: 3, tick: 0, history: CompactHistory::encode(&[Cell::new(0, 0)]) };
            robot3.put(net::history(&name, 3), encode(&h)).await.unwrap();
            tokio::time::sleep(Duration::from_millis(50)).await;
        }
        let seen = tokens.lock().unwrap().clone();
        assert_eq!(seen, vec![net::alive(&name, Member::World)], "only the coordinator's token reaches robot 3");
        assert_eq!(*to3.lock().unwrap(), 0, "robot 2 published on robot 3's world key");

        // Robot 3 joins for real: the coordinator sends it the setup, which robot 2 must not see.
        let _token3 = robot3.liveliness().declare_token(net::alive(&name, Member::Robot(3))).await.unwrap();
        assert!(
            wait_for_async(Duration::from_secs(5), || *to3.lock().unwrap() > 0).await,
            "robot 3 got no setup: the test would prove nothing"
        );
        tokio::time::sleep(Duration::from_millis(300)).await;
        let got = (*spied.lock().unwrap(), *spied3.lock().unwrap(), *metrics.lock().unwrap(), *acts.lock().unwrap());
        assert_eq!(got, (0, 0, 0, 0), "robot 2 read world, metrics or act messages not addressed to it");
        assert_eq!(*histories.lock().unwrap(), 0, "robot 2 read robot 3's history: only the world may");
    });
}

async fn wait_for_async(timeout: Duration, cond: impl Fn() -> bool) -> bool {
    let until = tokio::time::Instant::now() + timeout;
    while !cond() {
        if tokio::time::Instant::now() >= until {
            return false;
        }
        tokio::time::sleep(Duration::from_millis(10)).await;
    }
    true
}

#[test]
fn a_run_with_robot_2s_credentials_attacking_throughout_equals_sim() {
    const N: RobotId = 4;
    let flags = ["--agents", "4", "--horizon", "100", "--seed", "3"];
    let dir = out_dir("aclrun");
    let (s, r) = (dir.join("sim"), dir.join("run"));
    sim(&flags, &s);
    let creds = Credentials::generate(usize::from(N)).unwrap();
    let name = run_name("aclrun");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs(vec![coordinator(&name, &ep, &creds, &flags, &r)]);
    runtime().block_on(async {
        let (u2, p2) = login(&creds, 2);
        let attacker = session_as(&ep, Some((&u2, &p2)), 20_000).await.expect("the router answers");
        let _fake = attacker.liveliness().declare_token(net::alive(&name, Member::Robot(3))).await.unwrap();
        let mut rounds = 0u32;
        loop {
            let tick = rounds % 100;
            for to in 0..N {
                attacker.put(net::world_to(&name, to), encode(&WorldMsg::Stop(StopReason::Finished))).await.unwrap();
                let h = HistoryMsg { sender: 3, tick, history: CompactHistory::encode(&[Cell::new(0, 0)]) };
                // Robot 3's key: refused by the router.
                attacker.put(net::history(&name, 3), encode(&h)).await.unwrap();
                // On its own key, but naming robot 3 as the sender: dropped by the world.
                attacker.put(net::history(&name, 2), encode(&h)).await.unwrap();
            }
            for a in [AgentMsg::Act { robot: 3, tick, action: 0 }, AgentMsg::Ready { robot: 3, build: 0 }] {
                attacker.put(net::act(&name, 3), encode(&a)).await.unwrap();
            }
            rounds += 1;
            if rounds == 10 {
                for i in 0..N {
                    procs.0.push(agent(&name, &ep, &creds, i));
                }
            }
            if matches!(procs.0[0].try_wait(), Ok(Some(_))) {
                break;
            }
            assert!(rounds < 30_000, "the run did not finish");
            tokio::time::sleep(Duration::from_millis(2)).await;
        }
        let _ = tokio::time::timeout(Duration::from_secs(1), attacker.close()).await;
        std::mem::forget(attacker);
    });
    assert!(procs.0[0].wait().unwrap().success(), "the coordinator failed");
    assert_same_files(&s, &r, &["trajectories.csv", "summary.json", "ticks.jsonl"]);
    let report = json(&r.join("runtime.json"));
    for reason in ["forged_robot", "foreign_token", "ready_after_start", "wrong_tick_act", "unexpected_act"] {
        assert!(report["dropped"][reason].is_null(), "{reason} reached the coordinator: {}", report["dropped"]);
    }
    assert!(report["dropped"]["forged_sender"].as_u64().unwrap_or(0) > 0, "{}", report["dropped"]);
    let agents = &report["agents_dropped"];
    for reason in ["wrong_tick_observation", "setup_after_start", "duplicate_history", "not_linked", "wrong_tick_heard"]
    {
        assert!(agents[reason].is_null(), "{reason}: an attack reached a robot: {agents}");
    }
}

/// Robot 2's credentials flood robot 2's history key with off-grid histories for the tick in
/// progress and the next one (68 a tick): the world refuses them before any teammate sees one,
/// robot 2's own history still takes its slot, no robot decides a tick without a history, and
/// the run equals `marlas sim`.
#[test]
fn a_flood_under_robot_2s_key_leaves_its_teammates_robot_2s_history() {
    const N: RobotId = 4;
    let flags = ["--agents", "4", "--horizon", "60", "--seed", "3"];
    let dir = out_dir("earlyflood");
    let (s, r) = (dir.join("sim"), dir.join("run"));
    sim(&flags, &s);
    let creds = Credentials::generate(usize::from(N)).unwrap();
    let name = run_name("earlyflood");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs(vec![coordinator(&name, &ep, &creds, &flags, &r)]);
    let floods = runtime().block_on(async {
        let (u2, p2) = login(&creds, 2);
        let attacker = session_as(&ep, Some((&u2, &p2)), 20_000).await.expect("the router answers");
        // Robot 2's own world key tells the attacker the tick in progress.
        let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel();
        let _ticks = attacker
            .declare_subscriber(net::world_to(&name, 2))
            .callback(move |s| {
                if let Ok(WorldMsg::Observe(o)) = marlas_shared::protocol::decode(&s.payload().to_bytes()) {
                    let _ = tx.send(o.tick);
                }
            })
            .await
            .unwrap();
        for i in 0..N {
            procs.0.push(agent(&name, &ep, &creds, i));
        }
        let mut floods = 0u32;
        while !matches!(procs.0[0].try_wait(), Ok(Some(_))) {
            let Ok(Some(tick)) = tokio::time::timeout(Duration::from_millis(50), rx.recv()).await else { continue };
            for k in 0..68u16 {
                let off = CompactHistory::encode(&[Cell::new(9000 + k, 9000)]);
                let h = HistoryMsg { sender: 2, tick: tick + u32::from(k % 2), history: off };
                attacker.put(net::history(&name, 2), encode(&h)).await.unwrap();
            }
            floods += 1;
            assert!(floods < 1000, "the run did not finish");
        }
        let _ = tokio::time::timeout(Duration::from_secs(1), attacker.close()).await;
        std::mem::forget(attacker);
        floods
    });
    assert!(procs.0[0].wait().unwrap().success(), "the coordinator failed");
    assert!(floods >= 30, "the attacker flooded only {floods} ticks: the test would prove little");
    assert_same_files(&s, &r, &["trajectories.csv", "summary.json", "ticks.jsonl"]);
    let report = json(&r.join("runtime.json"));
    let dropped = &report["dropped"];
    assert!(dropped["malformed_history"].as_u64().unwrap_or(0) > 0, "the flood never arrived: {dropped}");
    assert!(dropped["wrong_tick_history"].as_u64().unwrap_or(0) > 0, "{dropped}");
    let agents = &report["agents_dropped"];
    assert!(agents["malformed_history"].is_null(), "a forged history reached a robot: {agents}");
    for (robot, stats) in report["agent_stats"].as_object().unwrap() {
        assert_eq!(stats["histories_missing"], 0, "robot {robot} decided a tick without a history: {stats}");
    }
}

/// Peer mode would need every robot to hold its teammates' passwords, so it runs only without
/// credentials, asked for by name; in client mode each robot's environment holds its own line
/// and no other secret, and its command line none.
#[test]
fn peer_mode_is_refused_with_credentials_and_each_robot_holds_only_its_own() {
    let dir = out_dir("peerrefused");
    let name = run_name("peerrefused");
    let out = bin("marlas")
        .args(["run", "--agents", "3", "--horizon", "10", "--agent-mode", "peer", "--name", &name])
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success() && err.contains("--agent-mode peer runs only without authentication"), "{err}");
    assert!(procs_with_arg(&name).is_empty(), "nothing was started");
    let creds = Credentials::generate(3).unwrap();
    let own = creds.only(&[&auth::robot_user(0)]).unwrap();
    let agent = bin("marlas-agent")
        .args(["--id", "0", "--run", &name, "--mode", "peer", "--connect", "tcp/127.0.0.1:1"])
        .env(auth::ENV, own.to_text())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&agent.stderr);
    assert!(!agent.status.success() && err.contains("--mode peer runs only without credentials"), "{err}");

    // Client mode: read each robot's environment while the run goes on.
    let name = run_name("ownline");
    let run = spawn_run(&["--agents", "3", "--horizon", "100000", "--name", &name], &dir.join("run"));
    let mut guard = Procs(vec![run]);
    let agents = || -> Vec<u32> {
        procs_with_arg(&name)
            .into_iter()
            .filter(|p| cmdline(*p).first().is_some_and(|a| a.ends_with("marlas-agent")))
            .collect()
    };
    assert!(wait_for(Duration::from_secs(30), || agents().len() == 3), "the robots did not start");
    let secrets: Vec<String> = agents()
        .into_iter()
        .map(|p| {
            let env = std::fs::read(format!("/proc/{p}/environ")).unwrap();
            let var = env.split(|b| *b == 0).find_map(|kv| kv.strip_prefix(format!("{}=", auth::ENV).as_bytes()));
            let text = String::from_utf8(var.expect("a robot has its credentials").to_vec()).unwrap();
            let id = cmdline(p).iter().skip_while(|a| *a != "--id").nth(1).cloned().unwrap();
            assert_eq!(text.lines().count(), 1, "robot {id} holds more than its own line");
            assert!(text.starts_with(&format!("robot-{id}:")), "robot {id} holds {}", text.split(':').next().unwrap());
            assert!(!cmdline(p).iter().any(|a| a.contains(text.trim().split(':').nth(1).unwrap())));
            text
        })
        .collect();
    assert_eq!(secrets.iter().collect::<std::collections::BTreeSet<_>>().len(), 3);
    let pid = guard.0[0].id().to_string();
    assert!(std::process::Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    assert!(wait_for(Duration::from_secs(10), || matches!(guard.0[0].try_wait(), Ok(Some(_)))));
    assert!(wait_for(Duration::from_secs(5), || procs_with_arg(&name).is_empty()), "robots left behind");
}

fn cmdline(pid: u32) -> Vec<String> {
    let raw = std::fs::read(format!("/proc/{pid}/cmdline")).unwrap_or_default();
    raw.split(|b| *b == 0).filter(|a| !a.is_empty()).map(|a| String::from_utf8_lossy(a).into_owned()).collect()
}
