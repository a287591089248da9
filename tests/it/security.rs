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
        let _fake3 = attacker.liveliness().declare_token(net::alive(&name, Member::Robot(3))).await.unwrap();
        let _fake7 = attacker.liveliness().declare_token(net::alive(&name, Member::Robot(7))).await.unwrap();
        for _ in 0..20 {
            for to in 0..4 {
                attacker.put(net::world_to(&name, to), encode(&WorldMsg::Stop(StopReason::Aborted))).await.unwrap();
            }
            let act = AgentMsg::Act { robot: 3, tick: 0, action: 1 };
            attacker.put(net::act(&name, 3), encode(&act)).await.unwrap();
            attacker.put(net::metrics(&name), br#"{"tick": 5}"#.to_vec()).await.unwrap();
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
                attacker.put(net::history(&name, to, 3), encode(&h)).await.unwrap();
                // On its own key, but naming robot 3 as the sender: dropped by the receiver.
                attacker.put(net::history(&name, to, 2), encode(&h)).await.unwrap();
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
    let agents = &report["agents_dropped"];
    assert!(agents["forged_sender"].as_u64().unwrap_or(0) > 0, "{agents}");
    for reason in ["wrong_tick_observation", "setup_after_start", "duplicate_history", "not_linked"] {
        assert!(agents[reason].is_null(), "{reason}: an attack reached a robot: {agents}");
    }
}
