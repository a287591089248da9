//! Property test: arbitrary sequences of events (tokens coming and going, foreign tokens, acts
//! of every tick and robot, forged and raw payloads, stats, deadlines at any time) through the
//! coordinator core never panic it, and what it puts out keeps the run's rules: at most one tick
//! applied per call, ticks applied in order and never past the horizon, every robot observed
//! at most once per tick and only while its token is present, nothing sent to a robot outside
//! the team, and no act taken beyond one per active robot per tick. At least 10^5 events per
//! run of the test.

use std::sync::atomic::{AtomicU64, Ordering};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRng, TestRunner};

use super::*;
use crate::world::Truth;
use marlas_shared::Cell;
use marlas_shared::config::ModelConfig;
use marlas_shared::field;
use marlas_shared::protocol::agent_to_coordinator::AgentMsg;

const CASES: u32 = 500;
const EVENTS: usize = 200;
const RUN: &str = "prop";
const HORIZON: u32 = 12;

#[derive(Debug, Clone)]
enum Ev {
    Alive(RobotId, bool),
    ForeignToken(String),
    Act {
        key: RobotId,
        robot: RobotId,
        tick: u32,
        action: u8,
    },
    Ready {
        key: RobotId,
        robot: RobotId,
        wrong_build: bool,
    },
    Raw(RobotId, Vec<u8>),
    Stats(RobotId, RobotId),
    /// Time passes by this many milliseconds, then the core's deadline is looked at.
    Wait(u64),
}

fn robot() -> impl Strategy<Value = RobotId> {
    prop_oneof![9 => 0u16..5, 1 => any::<u16>()]
}

fn event() -> impl Strategy<Value = Ev> {
    prop_oneof![
        3 => (robot(), prop_oneof![4 => Just(true), 1 => Just(false)]).prop_map(|(r, p)| Ev::Alive(r, p)),
        1 => "[a-z0-9/]{0,12}".prop_map(Ev::ForeignToken),
        8 => (0u16..5, robot(), prop_oneof![9 => 0u32..HORIZON, 1 => any::<u32>()], prop_oneof![9 => 0u8..8, 1 => any::<u8>()])
            .prop_map(|(key, robot, tick, action)| Ev::Act { key, robot, tick, action }),
        3 => (0u16..5, robot(), prop_oneof![19 => Just(false), 1 => Just(true)])
            .prop_map(|(key, robot, wrong_build)| Ev::Ready { key, robot, wrong_build }),
        1 => (0u16..5, proptest::collection::vec(any::<u8>(), 0..12)).prop_map(|(k, b)| Ev::Raw(k, b)),
        1 => (0u16..5, robot()).prop_map(|(k, r)| Ev::Stats(k, r)),
        3 => prop_oneof![0u64..50, 50u64..400, 400u64..4000].prop_map(Ev::Wait),
    ]
}

fn core(n: usize, strict: bool) -> CoordinatorCore {
    let plan = FailurePlan::default();
    let cfg = ModelConfig { agents: n, horizon: HORIZON, ..ModelConfig::default() };
    let starts = (0..n).map(|i| Cell::new(0, 2 * i as u16)).collect();
    let truth = Truth::Static(field::by_name("mog", 10, 10, 1).expect("a generator"));
    let world = World::new(truth, cfg, starts, 9, plan.clone());
    let settings = Settings {
        run: RUN.into(),
        controller: "greedy".into(),
        deadline_ms: 100,
        history_wait_ms: 100,
        startup_timeout_ms: 2000,
        max_missed: 2,
        strict,
    };
    CoordinatorCore::new(world, &plan, settings)
}

/// What the outputs have shown so far.
#[derive(Default)]
struct Seen {
    ticks: u32,
    observed: Vec<Option<u32>>,
}

fn feed(core: &mut CoordinatorCore, ev: Ev, now: &mut Instant, out: &mut Vec<Out>) {
    match ev {
        Ev::Alive(r, put) => core.on_alive(&net::alive(RUN, Member::Robot(r)), put, *now, out),
        Ev::ForeignToken(k) => core.on_alive(&format!("marlas/{RUN}/alive/{k}"), true, *now, out),
        Ev::Act { key, robot, tick, action } => {
            core.on_act(&net::act(RUN, key), &encode(&AgentMsg::Act { robot, tick, action }), *now, out);
        }
        Ev::Ready { key, robot, wrong_build } => {
            let build = marlas_shared::build_id() ^ u64::from(wrong_build);
            core.on_act(&net::act(RUN, key), &encode(&AgentMsg::Ready { robot, build }), *now, out);
        }
        Ev::Raw(key, bytes) => core.on_act(&net::act(RUN, key), &bytes, *now, out),
        Ev::Stats(key, robot) => {
            let s = serde_json::to_vec(&net::AgentStats { robot, ..Default::default() }).expect("serialises");
            core.on_stats(&net::stats(RUN, key), &s, out);
        }
        Ev::Wait(ms) => {
            *now += Duration::from_millis(ms);
            if core.deadline().is_some_and(|d| d <= *now) {
                core.on_deadline(*now, out);
            }
        }
    }
}

fn check(core: &CoordinatorCore, n: usize, out: &[Out], seen: &mut Seen) -> Result<(), TestCaseError> {
    let applied: Vec<u32> =
        out.iter().filter_map(|o| if let Out::Tick { record, .. } = o { Some(record.tick) } else { None }).collect();
    prop_assert!(applied.len() <= 1, "{} ticks in one call", applied.len());
    for t in applied {
        prop_assert_eq!(t, seen.ticks);
        seen.ticks += 1;
    }
    prop_assert!(seen.ticks <= HORIZON);
    prop_assert_eq!(core.report().ticks_done, seen.ticks);
    prop_assert!(core.report().acts_accepted <= u64::from(seen.ticks + 1) * n as u64);
    for o in out {
        let (Out::Setup(i) | Out::Send(i, _)) = o else { continue };
        prop_assert!(usize::from(*i) < n, "sent to robot {}", i);
        if let Out::Send(i, WorldMsg::Observe(obs)) = o {
            prop_assert!(core.is_alive(*i) || core.is_over(), "observation to a robot without a token");
            let last = &mut seen.observed[usize::from(*i)];
            prop_assert!(last.is_none_or(|l| obs.tick > l), "robot {} observed tick {} twice", i, obs.tick);
            *last = Some(obs.tick);
        }
    }
    Ok(())
}

#[test]
fn arbitrary_events_never_panic_the_core_and_keep_its_rules() {
    let config = Config { cases: CASES, failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config.clone(), TestRng::deterministic_rng(config.rng_algorithm));
    let total = AtomicU64::new(0);
    let finished = AtomicU64::new(0);
    let ticked = AtomicU64::new(0);
    // Most cases start with a clean handshake, so the events hit every phase of the run.
    let handshake = prop_oneof![4 => Just(true), 1 => Just(false)];
    let case = (1usize..5, any::<bool>(), handshake, proptest::collection::vec(event(), EVENTS));
    let result = runner.run(&case, |(n, strict, handshake, mut events)| {
        if handshake {
            let hello = (0..n as RobotId)
                .flat_map(|i| [Ev::Alive(i, true), Ev::Ready { key: i, robot: i, wrong_build: false }]);
            events.splice(0..0, hello);
        }
        let mut core = core(n, strict);
        let t0 = Instant::now();
        let mut now = t0;
        let mut out = Vec::new();
        core.start(t0, t0, &mut out);
        let mut seen = Seen { observed: vec![None; n], ..Seen::default() };
        let count = events.len() as u64;
        for ev in events {
            feed(&mut core, ev, &mut now, &mut out);
            check(&core, n, &out, &mut seen)?;
            if out.iter().any(|o| matches!(o, Out::Finished)) {
                finished.fetch_add(1, Ordering::Relaxed);
            }
            out.clear();
        }
        total.fetch_add(count, Ordering::Relaxed);
        if seen.ticks > 0 {
            ticked.fetch_add(1, Ordering::Relaxed);
        }
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let n = total.load(Ordering::Relaxed);
    assert!(n >= 100_000, "only {n} events");
    let (ticked, finished) = (ticked.load(Ordering::Relaxed), finished.load(Ordering::Relaxed));
    eprintln!("{n} events; {ticked} of {CASES} cases applied a tick, {finished} reached the end of the run");
    assert!(ticked >= u64::from(CASES) / 2, "only {ticked} cases got past the startup");
    assert!(finished >= u64::from(CASES) / 10, "only {finished} cases reached the end of a run");
}
