//! Property test: arbitrary decoded messages (and raw bytes, liveliness changes and deadlines)
//! fed to [`AgentCore`] never panic it, and what it publishes stays sane: actions for strictly
//! increasing ticks before the horizon, histories only to real teammates. Many inputs are built
//! around what the core expects next (the next tick, a cell near the last one) so that the
//! brain itself is driven, not just the validator. At least 10^5 messages per run of the test.

use std::sync::atomic::{AtomicU64, Ordering};

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRng, TestRunner};

use super::*;
use marlas_shared::config::ModelConfig;
use marlas_shared::field::Field;
use marlas_shared::protocol::CompactHistory;
use marlas_shared::protocol::coordinator_to_agent::Detection;
use marlas_shared::{Cell, Grid};

const CASES: u32 = 2700;
const STEPS: usize = 40;

#[derive(Debug, Clone)]
enum Input {
    Raw {
        world: bool,
        bytes: Vec<u8>,
    },
    World(WorldMsg),
    /// An observation for the tick the core expects, `step` away from its last cell.
    Next {
        step: (i8, i8),
        detections: Vec<Detection>,
        links: Vec<RobotId>,
        estimation: bool,
        prior: Option<Field>,
    },
    History(HistoryMsg),
    /// A history for the tick in progress, of a walk from `start`.
    HistoryNow {
        sender: RobotId,
        start: Cell,
        moves: Vec<u8>,
    },
    Alive(Option<RobotId>, bool),
    Deadline(u16),
}

fn cell() -> impl Strategy<Value = Cell> {
    prop_oneof![9 => (0u16..9, 0u16..9), 1 => any::<(u16, u16)>()].prop_map(|(r, c)| Cell::new(r, c))
}

fn robot() -> impl Strategy<Value = RobotId> {
    prop_oneof![9 => 0u16..5, 1 => any::<u16>()]
}

fn tick() -> impl Strategy<Value = u32> {
    prop_oneof![9 => 0u32..12, 1 => any::<u32>()]
}

fn field() -> impl Strategy<Value = Field> {
    prop_oneof![4 => Just((6usize, 7usize)), 1 => (1usize..9, 1usize..9)].prop_flat_map(|(h, w)| {
        proptest::collection::vec(0.0f64..2.0, h * w).prop_map(move |d| Field::new(h, w, d).expect("valid values"))
    })
}

fn setup() -> impl Strategy<Value = Setup> {
    let controller = prop_oneof![
        Just("greedy"),
        Just("random"),
        Just("marlas"),
        Just("independent"),
        Just("maxima"),
        Just("darp"),
        Just("nope")
    ];
    (
        any::<u64>(),
        0usize..6,
        1u32..16,
        0.0f64..6.0,
        1usize..8,
        field(),
        controller,
        proptest::collection::vec(cell(), 0..6),
    )
        .prop_map(|(seed, agents, horizon, radius, history, prior, controller, mut starts)| {
            let grid = prior.grid();
            // Mostly a setup that fits (one start per robot, on the grid), sometimes not.
            if seed % 4 != 0 {
                starts = (0..agents).map(|i| grid.cell_of(i * 3 % grid.cells())).collect();
            }
            Setup {
                run_seed: seed,
                config: ModelConfig {
                    agents,
                    horizon,
                    comm_radius: radius,
                    sense_radius: Some(radius),
                    history_len: history,
                    ..ModelConfig::default()
                },
                prior,
                starts,
                controller: controller.to_string(),
                lookahead: Default::default(),
            }
        })
}

fn detections() -> impl Strategy<Value = Vec<Detection>> {
    proptest::collection::vec(
        (robot(), proptest::collection::vec(cell(), 0..4)).prop_map(|(robot, cells)| Detection { robot, cells }),
        0..3,
    )
}

fn observation() -> impl Strategy<Value = Observation> {
    let links = proptest::collection::vec(robot(), 0..4);
    (tick(), cell(), detections(), links, any::<bool>(), proptest::option::weighted(0.1, field())).prop_map(
        |(tick, own, detections, links, estimation, new_prior)| Observation {
            tick,
            own,
            detections,
            links,
            estimation,
            new_prior,
        },
    )
}

fn history() -> impl Strategy<Value = HistoryMsg> {
    let compact = (cell(), prop_oneof![0u16..12, any::<u16>()], proptest::collection::vec(any::<u8>(), 0..6))
        .prop_flat_map(|(start, moves, codes)| {
            proptest::collection::vec(any::<u8>(), 0..3).prop_map(move |stays| CompactHistory {
                start,
                moves,
                codes: codes.clone(),
                stays,
            })
        });
    (robot(), tick(), compact).prop_map(|(sender, tick, history)| HistoryMsg { sender, tick, history })
}

fn world_msg() -> impl Strategy<Value = WorldMsg> {
    let stop = prop_oneof![Just(StopReason::Finished), Just(StopReason::Failed), Just(StopReason::Aborted)];
    prop_oneof![
        1 => setup().prop_map(|s| WorldMsg::Setup(Box::new(s))),
        6 => observation().prop_map(WorldMsg::Observe),
        1 => stop.prop_map(WorldMsg::Stop),
        2 => (tick(), proptest::collection::vec(history(), 0..4))
            .prop_map(|(tick, histories)| WorldMsg::Heard(Heard { tick, histories })),
    ]
}

fn input() -> impl Strategy<Value = Input> {
    let links = proptest::collection::vec(prop_oneof![9 => 0u16..5, 1 => any::<u16>()], 0..4).prop_map(|mut l| {
        l.sort_unstable();
        l.dedup();
        l
    });
    prop_oneof![
        1 => (any::<bool>(), proptest::collection::vec(any::<u8>(), 0..24)).prop_map(|(world, bytes)| Input::Raw { world, bytes }),
        3 => world_msg().prop_map(Input::World),
        8 => ((-2i8..=2, -2i8..=2), detections(), links, any::<bool>(), proptest::option::weighted(0.05, field()))
            .prop_map(|(step, detections, links, estimation, prior)| Input::Next { step, detections, links, estimation, prior }),
        2 => history().prop_map(Input::History),
        4 => (robot(), cell(), proptest::collection::vec(0u8..8, 0..10))
            .prop_map(|(sender, start, moves)| Input::HistoryNow { sender, start, moves }),
        1 => (proptest::option::of(robot()), any::<bool>()).prop_map(|(r, up)| Input::Alive(r, up)),
        1 => any::<u16>().prop_map(Input::Deadline),
    ]
}

/// A case: the robot's id, a setup that usually fits it, and the inputs that follow.
fn case() -> impl Strategy<Value = (RobotId, Setup, Vec<Input>)> {
    (0u16..4, setup(), proptest::collection::vec(input(), STEPS)).prop_map(|(id, mut s, inputs)| {
        // Mostly a team the robot belongs to, with a start for everyone.
        if s.run_seed % 5 != 0 && s.config.agents <= usize::from(id) {
            s.config.agents = usize::from(id) + 1;
            let grid = s.prior.grid();
            s.starts = (0..s.config.agents).map(|i| grid.cell_of(i * 5 % grid.cells())).collect();
        }
        (id, s, inputs)
    })
}

fn moved(c: Cell, (dr, dc): (i8, i8)) -> Cell {
    Cell::new(c.row.wrapping_add_signed(i16::from(dr)), c.col.wrapping_add_signed(i16::from(dc)))
}

fn walk(grid: Grid, start: Cell, moves: &[u8]) -> Vec<Cell> {
    let mut cur = start;
    let mut out = vec![cur];
    for &m in moves {
        cur = grid.step(cur, marlas_shared::Action::ALL[usize::from(m % 8)]);
        out.push(cur);
    }
    out
}

/// Feeds one input; returns how many messages it was.
fn feed(core: &mut AgentCore, input: Input, now: &mut Instant, out: &mut Vec<Out>) -> u64 {
    match input {
        Input::Raw { world: true, bytes } => core.on_world(&bytes, *now, out),
        Input::Raw { world: false, bytes } => {
            // Bytes that decode as a world message around a history that does not.
            let mut framed = encode(&WorldMsg::Heard(Heard { tick: core.next_tick, histories: vec![] }));
            framed.pop();
            framed.push(1);
            framed.extend(bytes);
            core.on_world(&framed, *now, out)
        }
        Input::World(m) => core.on_world(&encode(&m), *now, out),
        Input::Next { step, detections, links, estimation, prior } => {
            let obs = Observation {
                tick: core.next_tick,
                own: moved(core.last, step),
                detections,
                links,
                estimation,
                new_prior: prior,
            };
            core.on_world(&encode(&WorldMsg::Observe(obs)), *now, out);
        }
        Input::History(h) => {
            core.on_world(&encode(&WorldMsg::Heard(Heard { tick: h.tick, histories: vec![h] })), *now, out)
        }
        Input::HistoryNow { sender, start, moves } => {
            let grid = core.view.as_ref().map_or(Grid::new(6, 7), |v| v.grid);
            let start = if grid.contains(i64::from(start.row), i64::from(start.col)) { start } else { Cell::new(0, 0) };
            let tick = core.pending.as_ref().map_or(core.next_tick, |p| p.tick);
            let history = CompactHistory::encode(&walk(grid, start, &moves));
            let histories = vec![HistoryMsg { sender, tick, history }];
            core.on_world(&encode(&WorldMsg::Heard(Heard { tick, histories })), *now, out);
        }
        Input::Alive(who, up) => core.on_alive(who.map_or(Member::World, Member::Robot), up, *now, out),
        Input::Deadline(ms) => {
            *now += Duration::from_millis(u64::from(ms));
            core.on_deadline(*now, out);
            return 0;
        }
    }
    1
}

/// What the core published must make sense for the run it accepted.
fn check(core: &AgentCore, out: &[Out], last_act: &mut Option<u32>) -> Result<(), TestCaseError> {
    for o in out {
        match o {
            Out::Act { tick, action } => {
                prop_assert!(last_act.is_none_or(|t| *tick > t), "act for tick {tick} after {last_act:?}");
                prop_assert!(usize::from(*action) < 8);
                let view = core.view.as_ref().expect("acts only after a setup");
                prop_assert!(*tick < view.horizon);
                *last_act = Some(*tick);
            }
            Out::History(bytes) => {
                prop_assert!(core.view.is_some(), "histories only after a setup");
                let h = marlas_shared::protocol::decode::<HistoryMsg>(bytes).expect("its own encoding");
                prop_assert!(
                    h.sender == core.id
                        && Some(h.tick) == core.pending.as_ref().map(|p| p.tick).or(core.next_tick.checked_sub(1))
                );
            }
            Out::Ready | Out::Stop(_) | Out::Fatal(_) => {}
        }
    }
    Ok(())
}

#[test]
fn arbitrary_messages_never_panic_the_core() {
    let config = Config { cases: CASES, failure_persistence: None, ..Config::default() };
    let mut runner = TestRunner::new_with_rng(config.clone(), TestRng::deterministic_rng(config.rng_algorithm));
    let messages = AtomicU64::new(0);
    let result = runner.run(&case(), |(id, setup, inputs)| {
        let mut core = AgentCore::new(id, None, Duration::from_millis(50)).with_max_memory(64 << 20);
        let mut now = Instant::now();
        let mut out = Vec::new();
        core.on_world(&encode(&WorldMsg::Setup(Box::new(setup))), now, &mut out);
        let mut n = 1;
        let mut last_act = None;
        for input in inputs {
            n += feed(&mut core, input, &mut now, &mut out);
            check(&core, &out, &mut last_act)?;
            out.clear();
        }
        messages.fetch_add(n, Ordering::Relaxed);
        Ok(())
    });
    if let Err(e) = result {
        panic!("{e}");
    }
    let n = messages.load(Ordering::Relaxed);
    assert!(n >= 100_000, "only {n} messages");
}
