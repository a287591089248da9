//! A foreign Zenoh client floods every key the runtime listens on with garbage, a wrong
//! protocol version and forged robot ids, from before the robots join until the run ends: the
//! result equals `marlas sim`'s and the drops are counted in `runtime.json`.

use std::process::Stdio;
use std::time::Duration;

use marlas_shared::net::{self, Member};
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::agent_to_coordinator::AgentMsg;
use marlas_shared::protocol::coordinator_to_agent::{Heard, Observation, WorldMsg};
use marlas_shared::protocol::{CompactHistory, PROTOCOL_VERSION, encode};
use marlas_shared::{Cell, RobotId};

use crate::support::*;

const N: RobotId = 3;

fn wrong_version(mut bytes: Vec<u8>) -> Vec<u8> {
    // The version is the first varint: one byte while it is below 128.
    let next = PROTOCOL_VERSION + 1;
    assert!(next < 128 && bytes[0] == PROTOCOL_VERSION as u8);
    bytes[0] = next as u8;
    bytes
}

/// Payloads that no correct runtime may use, by key.
fn flood(run: &str) -> Vec<(String, Vec<u8>)> {
    let garbage = vec![0xde, 0xad, 0xbe, 0xef, 0x00, 0xff];
    let mut out = Vec::new();
    for id in 0..N + 2 {
        let other = (id + 1) % N;
        let act = AgentMsg::Act { robot: other, tick: 5, action: 1 };
        let hist = HistoryMsg { sender: 40 + id, tick: 5, history: CompactHistory::encode(&[Cell::new(0, 0)]) };
        // Its own sender, for a tick the run never reaches (with access control off, any
        // client may put on any key: what it puts for the tick in progress is that robot's).
        let own = HistoryMsg { sender: id, tick: 1_000_000, ..hist.clone() };
        let heard = WorldMsg::Heard(Heard { tick: 1_000_000, histories: vec![own.clone()] });
        let obs = WorldMsg::Observe(Observation {
            tick: 1_000_000,
            own: Cell::new(0, 0),
            detections: vec![],
            links: vec![],
            estimation: true,
            new_prior: None,
        });
        let stats = br#"{"robot": 99}"#.to_vec();
        out.extend([
            (net::act(run, id), garbage.clone()),
            (net::act(run, id), wrong_version(encode(&act))),
            (net::act(run, id), encode(&act)),
            (net::act(run, id), encode(&AgentMsg::Ready { robot: other, build: marlas_shared::build_id() })),
            (net::history(run, id), garbage.clone()),
            (net::history(run, id), wrong_version(encode(&hist))),
            (net::history(run, id), encode(&hist)),
            (net::history(run, id), encode(&own)),
            (net::world_to(run, id), encode(&heard)),
            (net::world_to(run, id), garbage.clone()),
            (net::world_to(run, id), wrong_version(encode(&obs))),
            (net::world_to(run, id), encode(&obs)),
            (net::stats(run, id), stats),
        ]);
        if id >= N {
            // Names itself consistently, but is no robot of the team.
            let stranger = AgentMsg::Act { robot: id, tick: 5, action: 1 };
            out.push((net::act(run, id), encode(&stranger)));
        }
    }
    out
}

#[test]
fn garbage_wrong_versions_and_forged_ids_change_nothing() {
    let flags = ["--agents", "3", "--horizon", "120", "--seed", "2"];
    let dir = out_dir("foreign");
    let (s, r) = (dir.join("sim"), dir.join("run"));
    sim(&flags, &s);
    let name = run_name("foreign");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs(vec![
        bin("marlas-coordinator")
            .args(flags)
            .args(["--run", &name, "--listen", &ep])
            .arg("--out")
            .arg(&r)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    ]);
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    rt.block_on(async {
        let session = client_session(&ep).await;
        let _token = session.liveliness().declare_token(net::alive(&name, Member::Robot(77))).await.unwrap();
        let payloads = flood(&name);
        let mut rounds = 0u64;
        loop {
            for (key, bytes) in &payloads {
                session.put(key, bytes.clone()).await.unwrap();
            }
            rounds += 1;
            // The robots join once the flood is under way, so it covers the whole run.
            if rounds == 20 {
                for i in 0..N {
                    procs.0.push(
                        bin("marlas-agent")
                            .args(["--id", &i.to_string(), "--run", &name, "--connect", &ep])
                            .spawn()
                            .unwrap(),
                    );
                }
            }
            if matches!(procs.0[0].try_wait(), Ok(Some(_))) {
                break;
            }
            assert!(rounds < 60_000, "the run did not finish");
            tokio::time::sleep(Duration::from_millis(3)).await;
        }
        let _ = tokio::time::timeout(Duration::from_secs(1), session.close()).await;
        std::mem::forget(session);
    });
    assert!(procs.0[0].wait().unwrap().success(), "the coordinator failed");
    assert_same_files(&s, &r, &["trajectories.csv", "summary.json", "ticks.jsonl"]);
    let report = json(&r.join("runtime.json"));
    let dropped = &report["dropped"];
    for reason in [
        "undecodable",
        "wrong_version",
        "forged_robot",
        "unknown_robot",
        "foreign_token",
        "forged_sender",
        "wrong_tick_history",
        "foreign_key",
    ] {
        assert!(dropped[reason].as_u64().unwrap_or(0) > 0, "{reason}: {dropped}");
    }
    let agents = &report["agents_dropped"];
    for reason in ["undecodable", "wrong_version", "wrong_tick_heard"] {
        assert!(agents[reason].as_u64().unwrap_or(0) > 0, "{reason}: {agents}");
    }
    assert!(
        agents["wrong_tick_observation"].as_u64().unwrap_or(0)
            + agents["observation_before_setup"].as_u64().unwrap_or(0)
            > 0,
        "{agents}"
    );
}

/// Observations a stranger forges for every tick of the run, each wrong in one way the
/// validator checks: the first made robots panic (index out of bounds) before it.
fn forged_observations(run: &str, horizon: u32) -> Vec<(String, Vec<u8>)> {
    use marlas_shared::protocol::coordinator_to_agent::Detection;
    let mut out = Vec::new();
    for id in 0..N {
        for tick in 0..horizon {
            let obs = |own, detections, links| {
                encode(&WorldMsg::Observe(Observation {
                    tick,
                    own,
                    detections,
                    links,
                    estimation: true,
                    new_prior: None,
                }))
            };
            let far = Detection { robot: (id + 1) % N, cells: vec![Cell::new(900, 900)] };
            out.push((net::world_to(run, id), obs(Cell::new(500, 3), vec![], vec![])));
            out.push((net::world_to(run, id), obs(Cell::new(0, 0), vec![far], vec![])));
            out.push((net::world_to(run, id), obs(Cell::new(0, 0), vec![], vec![id, 40])));
        }
    }
    out
}

#[test]
fn forged_observations_for_the_next_tick_are_dropped_and_counted() {
    let flags = ["--agents", "3", "--horizon", "40", "--seed", "4"];
    let dir = out_dir("forgedobs");
    let (s, r) = (dir.join("sim"), dir.join("run"));
    sim(&flags, &s);
    let name = run_name("forgedobs");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs(vec![
        bin("marlas-coordinator")
            .args(flags)
            .args(["--run", &name, "--listen", &ep])
            .arg("--out")
            .arg(&r)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    ]);
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    rt.block_on(async {
        let session = client_session(&ep).await;
        let payloads = forged_observations(&name, 40);
        for i in 0..N {
            procs.0.push(
                bin("marlas-agent").args(["--id", &i.to_string(), "--run", &name, "--connect", &ep]).spawn().unwrap(),
            );
        }
        let mut rounds = 0u64;
        while !matches!(procs.0[0].try_wait(), Ok(Some(_))) {
            for (key, bytes) in &payloads {
                session.put(key, bytes.clone()).await.unwrap();
            }
            rounds += 1;
            assert!(rounds < 20_000, "the run did not finish");
            tokio::time::sleep(Duration::from_millis(5)).await;
        }
        let _ = tokio::time::timeout(Duration::from_secs(1), session.close()).await;
        std::mem::forget(session);
    });
    assert!(procs.0[0].wait().unwrap().success(), "the coordinator failed");
    for a in &mut procs.0[1..] {
        assert!(a.wait().unwrap().success(), "a robot did not survive the forged observations");
    }
    assert_same_files(&s, &r, &["trajectories.csv", "summary.json", "ticks.jsonl"]);
    let agents = &json(&r.join("runtime.json"))["agents_dropped"];
    for reason in ["own_cell_off_grid", "bad_detection_cells", "bad_links"] {
        assert!(agents[reason].as_u64().unwrap_or(0) > 0, "{reason}: {agents}");
    }
}
