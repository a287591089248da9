//! Property test: arbitrary act and stats payloads (decoded messages of every kind, raw bytes,
//! foreign and forged keys) through the coordinator's intake never panic it, and whatever it
//! accepts came from the robot whose key it arrived on, is in the team and names a valid action.
//! At least 10^5 payloads per run of the test.

use std::sync::atomic::{AtomicU64, Ordering};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRng, TestRunner};

use super::*;
use marlas_shared::protocol::encode;

const CASES: u32 = 1000;
const PAYLOADS: usize = 100;
const RUN: &str = "prop";

#[derive(Debug, Clone)]
enum Payload {
    Msg(AgentMsg),
    Raw(Vec<u8>),
    Stats(AgentStats),
    RawStats(Vec<u8>),
}

fn robot() -> impl Strategy<Value = RobotId> {
    prop_oneof![9 => 0u16..6, 1 => any::<u16>()]
}

fn msg() -> impl Strategy<Value = AgentMsg> {
    prop_oneof![
        1 => (robot(), any::<u64>()).prop_map(|(robot, build)| AgentMsg::Ready { robot, build }),
        4 => (robot(), any::<u32>(), prop_oneof![9 => 0u8..8, 1 => any::<u8>()])
            .prop_map(|(robot, tick, action)| AgentMsg::Act { robot, tick, action }),
    ]
}

fn stats() -> impl Strategy<Value = AgentStats> {
    let reasons = proptest::collection::btree_map("[a-z_]{0,70}", any::<u64>(), 0..70);
    (robot(), any::<u64>(), reasons, proptest::option::of(any::<u64>())).prop_map(|(robot, n, dropped, hwm)| {
        AgentStats { robot, ticks_decided: n, histories_sent: n / 2, dropped, vm_hwm_kib: hwm, ..AgentStats::default() }
    })
}

fn payload() -> impl Strategy<Value = Payload> {
    prop_oneof![
        6 => msg().prop_map(Payload::Msg),
        2 => proptest::collection::vec(any::<u8>(), 0..16).prop_map(Payload::Raw),
        1 => stats().prop_map(Payload::Stats),
        1 => proptest::collection::vec(any::<u8>(), 0..32).prop_map(Payload::RawStats),
    ]
}

/// The key a payload arrives on: a robot's own (often the one it names), or a foreign one.
fn key() -> impl Strategy<Value = (Option<RobotId>, String)> {
    prop_oneof![
        8 => robot().prop_map(|r| (Some(r), String::new())),
        1 => "[a-z0-9/]{0,20}".prop_map(|k: String| (None::<RobotId>, format!("marlas/{RUN}/agent/{k}"))),
        1 => "[a-z0-9/*]{0,30}".prop_map(|k: String| (None::<RobotId>, k)),
    ]
}

fn one(
    agents: usize,
    (robot, foreign): (Option<RobotId>, String),
    p: Payload,
    c: &mut Counts,
) -> Result<(), TestCaseError> {
    let leaf = if matches!(p, Payload::Stats(_) | Payload::RawStats(_)) { "stats" } else { "act" };
    let key = robot.map_or(foreign, |r| format!("marlas/{RUN}/agent/{r}/{leaf}"));
    match p {
        Payload::Msg(m) => check_act(agents, &key, act_payload(RUN, &key, &encode(&m), agents, c))?,
        Payload::Raw(b) => check_act(agents, &key, act_payload(RUN, &key, &b, agents, c))?,
        Payload::Stats(s) => {
            let bytes = serde_json::to_vec(&s).expect("stats serialise");
            check_stats(agents, &key, stats_payload(RUN, &key, &bytes, agents, c))?;
        }
        Payload::RawStats(b) => check_stats(agents, &key, stats_payload(RUN, &key, &b, agents, c))?,
    }
    Ok(())
}

fn check_act(agents: usize, key: &str, got: Option<Intake>) -> Result<(), TestCaseError> {
    let robot = match got {
        None => return Ok(()),
        Some(Intake::Ready { robot, .. } | Intake::Act { robot, .. }) => robot,
    };
    prop_assert_eq!(net::parse_agent_key(RUN, key, "act"), Some(robot));
    prop_assert!(usize::from(robot) < agents);
    Ok(())
}

fn check_stats(agents: usize, key: &str, got: Option<AgentStats>) -> Result<(), TestCaseError> {
    if let Some(s) = got {
        prop_assert_eq!(net::parse_agent_key(RUN, key, "stats"), Some(s.robot));
        prop_assert!(usize::from(s.robot) < agents);
        prop_assert!(s.dropped.len() <= MAX_STATS_REASONS);
    }
    Ok(())
}

#[test]
fn arbitrary_payloads_never_panic_the_intake() {
    let config = Config { cases: CASES, failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config.clone(), TestRng::deterministic_rng(config.rng_algorithm));
    let total = AtomicU64::new(0);
    let case = (1usize..6, proptest::collection::vec((key(), payload()), PAYLOADS));
    let result = runner.run(&case, |(agents, payloads)| {
        let mut counts = Counts::new();
        let n = payloads.len() as u64;
        for (k, p) in payloads {
            one(agents, k, p, &mut counts)?;
        }
        total.fetch_add(n, Ordering::Relaxed);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let n = total.load(Ordering::Relaxed);
    assert!(n >= 100_000, "only {n} payloads");
}
