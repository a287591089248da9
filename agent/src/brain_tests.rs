//! The brain driven by scripted messages: what it accepts, what it refuses and why, and that
//! histories change what it believes.

use marlas_shared::Cell;
use marlas_shared::config::{AvoidRule, ModelConfig, Rules};
use marlas_shared::field::Field;
use marlas_shared::protocol::CompactHistory;
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::coordinator_to_agent::{Detection, Observation, Setup};

use super::*;

fn setup(agents: usize) -> Setup {
    Setup {
        run_seed: 3,
        config: ModelConfig { agents, history_len: 4, ..ModelConfig::default() },
        prior: Field::new(10, 10, vec![1.0; 100]).unwrap(),
        starts: (0..agents).map(|i| Cell::new(0, 2 * i as u16)).collect(),
        controller: "greedy".into(),
        lookahead: Default::default(),
    }
}

fn obs(tick: u32, own: Cell, links: Vec<u16>) -> Observation {
    Observation { tick, own, detections: vec![], links, estimation: true, new_prior: None }
}

#[test]
fn refuses_what_the_world_did_not_grant() {
    let mut b = Brain::new(0, &setup(3), Controller::Greedy, Selection::Argmax).unwrap();
    let h = |sender, tick, cells: &[Cell]| HistoryMsg { sender, tick, history: CompactHistory::encode(cells) };
    assert_eq!(b.receive(&h(1, 0, &[Cell::new(0, 2)])), Err(Reject::NoTick(1)));
    assert!(b.observe(&obs(0, Cell::new(0, 0), vec![1])).is_some());
    assert_eq!(b.receive(&h(2, 0, &[Cell::new(0, 4)])), Err(Reject::NotLinked(2)));
    assert_eq!(b.receive(&h(7, 0, &[Cell::new(0, 4)])), Err(Reject::UnknownSender(7)));
    assert_eq!(b.receive(&h(0, 0, &[Cell::new(0, 4)])), Err(Reject::UnknownSender(0)));
    assert_eq!(b.receive(&h(1, 5, &[Cell::new(0, 2)])), Err(Reject::WrongTick { sender: 1, tick: 5, expected: 0 }));
    assert!(matches!(b.receive(&h(1, 0, &[Cell::new(0, 2), Cell::new(0, 3)])), Err(Reject::TooLong { .. })));
    let forged = HistoryMsg {
        sender: 1,
        tick: 0,
        history: CompactHistory { start: Cell::new(99, 0), moves: 0, codes: vec![], stays: vec![] },
    };
    assert!(matches!(b.receive(&forged), Err(Reject::Malformed { .. })));
    assert_eq!(b.receive(&h(1, 0, &[Cell::new(0, 2)])), Ok(()));
    assert_eq!(b.receive(&h(1, 0, &[Cell::new(0, 2)])), Err(Reject::Duplicate(1)));
    b.decide();
}

#[test]
fn a_history_consumes_the_teammates_path_in_the_belief_map() {
    let s = setup(2);
    let mut b = Brain::new(0, &s, Controller::Greedy, Selection::Argmax).unwrap();
    let grid = s.prior.grid();
    // Four ticks out of range: the teammate's belief spreads around its start (0, 2).
    let mut me = Cell::new(0, 0);
    for t in 0..3 {
        b.observe(&obs(t, me, vec![]));
        let d = b.decide();
        me = grid.step(me, d.action);
    }
    let before = b.belief_map()[grid.index(Cell::new(3, 5))];
    // Tick 3: in range; the teammate went (0,2) (1,3) (2,4) (3,5).
    b.observe(&obs(3, me, vec![1]));
    let path = [Cell::new(0, 2), Cell::new(1, 3), Cell::new(2, 4), Cell::new(3, 5)];
    b.receive(&HistoryMsg { sender: 1, tick: 3, history: CompactHistory::encode(&path) }).unwrap();
    b.decide();
    for c in path {
        assert_eq!(b.belief_map()[grid.index(c)], 0.0, "cell {c} is proved visited");
    }
    assert!(before > 0.5, "before the history the cell looked unvisited: {before}");
}

fn detected(tick: u32, own: Cell, links: Vec<u16>, robot: u16, cell: Cell) -> Observation {
    Observation { detections: vec![Detection { robot, cells: vec![cell] }], ..obs(tick, own, links) }
}

#[test]
fn under_the_paper_rule_one_detection_steers_collision_avoidance() {
    let mut s = setup(2);
    s.config.rules.avoidance = AvoidRule::Paper;
    let mut b = Brain::new(0, &s, Controller::Greedy, Selection::Argmax).unwrap();
    b.observe(&detected(0, Cell::new(5, 5), vec![], 1, Cell::new(5, 6)));
    let d = b.decide();
    assert!(!d.from_policy);
    assert_eq!(d.action, Action::W);
}

#[test]
fn by_default_a_detection_steers_only_when_the_previous_tick_backs_it() {
    let s = setup(3);
    assert_eq!(s.config.rules.avoidance, AvoidRule::Marlas);
    let mut b = Brain::new(0, &s, Controller::Greedy, Selection::Argmax).unwrap();
    // Tick 0: a lone detection east (a false positive as far as the robot can tell): no effect.
    b.observe(&detected(0, Cell::new(5, 5), vec![], 1, Cell::new(5, 6)));
    assert!(b.decide().from_policy, "one unconfirmed detection must not steer");
    // Tick 1: robot 2 detected next to where robot 1 was: another teammate, still unconfirmed.
    b.observe(&detected(1, Cell::new(5, 5), vec![], 2, Cell::new(5, 6)));
    assert!(b.decide().from_policy, "a detection of another teammate does not confirm");
    // Tick 2: robot 2 again, one move from its last detection: confirmed, the robot turns away.
    b.observe(&detected(2, Cell::new(5, 5), vec![], 2, Cell::new(6, 6)));
    let d = b.decide();
    assert!(!d.from_policy);
    assert_eq!(d.action, Action::NW);
}

#[test]
fn a_teammate_heard_from_is_avoided_where_its_history_ends_not_where_it_is_detected() {
    // Robot 1 (start (0, 2)) stays put and says so; the sensor twice puts it two cells south.
    let run = |rule| {
        let mut s = setup(2);
        s.config.rules.avoidance = rule;
        let mut b = Brain::new(0, &s, Controller::Greedy, Selection::Argmax).unwrap();
        let h = |tick, cells: &[Cell]| HistoryMsg { sender: 1, tick, history: CompactHistory::encode(cells) };
        let me = Cell::new(1, 2);
        b.observe(&detected(0, me, vec![1], 1, Cell::new(2, 2)));
        b.receive(&h(0, &[Cell::new(0, 2)])).unwrap();
        b.decide();
        b.observe(&detected(1, me, vec![1], 1, Cell::new(2, 2)));
        b.receive(&h(1, &[Cell::new(0, 2), Cell::new(0, 2)])).unwrap();
        b.decide()
    };
    let known = run(AvoidRule::Marlas);
    assert!(!known.from_policy);
    assert_eq!(known.action, Action::S, "away from the teammate's true cell (0, 2), north");
    let raw = run(AvoidRule::Paper);
    assert_eq!(raw.action, Action::N, "the paper's rule flees the detection at (2, 2), south");
}

#[test]
fn setup_errors_are_named() {
    let mut s = setup(2);
    assert_eq!(
        Brain::new(5, &s, Controller::Greedy, Selection::Argmax).err(),
        Some(SetupError::BadId { id: 5, agents: 2 })
    );
    s.starts.pop();
    assert_eq!(
        Brain::new(0, &s, Controller::Greedy, Selection::Argmax).err(),
        Some(SetupError::Starts { starts: 1, agents: 2 })
    );
}

#[test]
fn controller_names() {
    assert!(Controller::from_name("marlas", None).is_ok());
    assert!(Controller::from_name("independent", None).is_ok());
    let e = Controller::from_name("darp2", None).unwrap_err().to_string();
    assert!(e.contains("darp2"), "{e}");
    let missing =
        Controller::from_name("marlas", Some(std::path::Path::new("/no/such/policy.bin"))).unwrap_err().to_string();
    assert!(missing.contains("/no/such/policy.bin"), "{missing}");
}

/// The first moves of `n` robots sharing `here` at tick 0, each told by the others' histories
/// (and, under `split`, detecting them there), on a 10x10 prior, under `act` (with the paper's
/// avoidance for argmax, which, given no detection, stays out).
fn shared_start_moves(act: ActRule, here: Cell, n: u16) -> Vec<Action> {
    let values: Vec<f64> = (0..100).map(|k| ((k * 37) % 11) as f64 / 10.0).collect();
    let s = Setup {
        run_seed: 1,
        config: ModelConfig {
            agents: usize::from(n),
            rules: match act {
                ActRule::Split => Rules::marlas(),
                ActRule::Argmax => Rules { avoidance: AvoidRule::Paper, act, ..Rules::marlas() },
            },
            ..ModelConfig::default()
        },
        prior: Field::new(10, 10, values).unwrap(),
        starts: vec![here; usize::from(n)],
        controller: "marlas".into(),
        lookahead: Default::default(),
    };
    let net = Arc::new(crate::policy::shipped());
    (0..n)
        .map(|id| {
            let mut b = Brain::new(id, &s, Controller::Marlas(net.clone()), Selection::Argmax).unwrap();
            let others: Vec<u16> = (0..n).filter(|&j| j != id).collect();
            let detections = if act == ActRule::Split {
                others.iter().map(|&r| Detection { robot: r, cells: vec![here] }).collect()
            } else {
                vec![]
            };
            let o = Observation { detections, ..obs(0, here, others.clone()) };
            b.observe(&o);
            for &j in &others {
                let m = HistoryMsg { sender: j, tick: 0, history: CompactHistory::encode(&[here]) };
                b.receive(&m).unwrap();
            }
            b.decide().action
        })
        .collect()
}

/// Three robots on one cell at tick 0, each told by the others' histories: with `split` they take
/// three distinct moves (ranked by the policy, lowest id its best) although each senses the
/// others in its cell (avoidance would move them at random); with argmax, and avoidance on
/// detections with none given, so that it stays out, all three take the same move.
#[test]
fn the_split_rule_sends_robots_on_a_shared_cell_different_ways() {
    let here = Cell::new(5, 5);
    let decide_all = |act: ActRule| shared_start_moves(act, here, 3);
    let split = decide_all(ActRule::Split);
    assert!(split[0] != split[1] && split[1] != split[2] && split[0] != split[2], "{split:?}");
    let argmax = decide_all(ActRule::Argmax);
    assert!(argmax.iter().all(|&a| a == argmax[0]), "{argmax:?}");
}

/// From a corner under `split` with the marlas avoidance's move set, four robots on one cell all leave it:
/// the ranked moves are the three onto the corner's neighbours (the fourth robot wraps onto the
/// first's), never a move off the grid, which would keep a robot in the corner.
#[test]
fn from_a_corner_the_split_rule_ranks_only_moves_that_leave_it() {
    let corner = Cell::new(0, 0);
    let grid = marlas_shared::Grid::new(10, 10);
    let moves = shared_start_moves(ActRule::Split, corner, 4);
    let cells: Vec<Cell> = moves.iter().map(|&a| grid.step(corner, a)).collect();
    assert!(cells.iter().all(|&c| c != corner), "{moves:?}");
    assert!(moves.iter().all(|a| [Action::E, Action::SE, Action::S].contains(a)), "{moves:?}");
    assert!(cells[0] != cells[1] && cells[1] != cells[2] && cells[0] != cells[2], "{cells:?}");
    assert_eq!(cells[3], cells[0], "rank 3 wraps onto rank 0's move");
}

/// The belief-map inputs and the scale as `extract` gives them on the map weighted by hand for a
/// robot at `me` and, if any, one claiming teammate at `mate`.
fn territory_inputs(fhat: &[f32], me: Cell, mate: Option<Cell>, yielded: f32) -> Vec<f32> {
    use crate::features::{FEATURES, FeatureScratch, extract};
    let grid = setup(2).prior.grid();
    // Worked out apart from `features::claim`: the squared straight line.
    let dist = |a: Cell, b: Cell| {
        let (dr, dc) = (u32::from(a.row.abs_diff(b.row)), u32::from(a.col.abs_diff(b.col)));
        dr * dr + dc * dc
    };
    let weighted: Vec<f32> = (0..grid.cells())
        .map(|k| {
            let c = grid.cell_of(k);
            let w = match mate.map(|m| dist(me, c).cmp(&dist(m, c))) {
                None | Some(std::cmp::Ordering::Less) => 1.0,
                Some(std::cmp::Ordering::Equal) => (1.0 + yielded) / 2.0,
                Some(std::cmp::Ordering::Greater) => yielded,
            };
            fhat[k] * w
        })
        .collect();
    let mut out = [0.0; FEATURES];
    extract(grid, &weighted, &vec![0.0; grid.cells()], me, &mut FeatureScratch::default(), &mut out);
    belief_inputs(&out)
}

fn belief_inputs(x: &[f32]) -> Vec<f32> {
    let mut v = x[..crate::features::REGIONS].to_vec();
    v.push(x[crate::features::SCALE]);
    v
}

/// Robot 0 of `setup(2)` under `controller` with `config` changed by `tweak`: out of range for
/// ticks 0-2, at tick 3 a history placing the teammate at (3, 5), out of range again until
/// `last`. Per tick from 3 on: the inputs, the belief map and the robot's cell at the decision.
fn territory_run(
    controller: Controller,
    tweak: impl Fn(&mut ModelConfig),
    last: u32,
) -> Vec<(Vec<f32>, Vec<f32>, Cell)> {
    let mut s = setup(2);
    tweak(&mut s.config);
    let grid = s.prior.grid();
    let mut b = Brain::new(0, &s, controller, Selection::Argmax).unwrap();
    let mut me = Cell::new(0, 0);
    let mut seen = Vec::new();
    for t in 0..=last {
        b.observe(&obs(t, me, if t == 3 { vec![1] } else { vec![] }));
        if t == 3 {
            let path = [Cell::new(0, 2), Cell::new(1, 3), Cell::new(2, 4), Cell::new(3, 5)];
            b.receive(&HistoryMsg { sender: 1, tick: 3, history: CompactHistory::encode(&path) }).unwrap();
        }
        let action = b.decide().action;
        if t >= 3 {
            seen.push((b.features().to_vec(), b.belief_map().to_vec(), me));
        }
        me = grid.step(me, action);
    }
    seen
}

fn basic_net() -> Arc<crate::policy::Mlp> {
    Arc::new(crate::policy::Mlp::init(
        &crate::policy::Mlp::shape_for(crate::features::FEATURES),
        &mut marlas_shared::rng::stream(1, marlas_shared::rng::Stream::Init),
    ))
}

#[test]
fn territory_weights_the_belief_inputs_by_who_reaches_a_cell_first_and_blind_reads_them_whole() {
    let net = basic_net();
    let one = |controller: Controller, territory: f64| {
        territory_run(controller, |c: &mut ModelConfig| c.rules.territory = territory, 3).pop().expect("tick 3")
    };
    let plain_of = |fhat: &[f32], me: Cell| territory_inputs(fhat, me, None, 1.0);
    let mate = Some(Cell::new(3, 5));
    let (off, fhat, me) = one(Controller::Marlas(net.clone()), 1.0);
    assert_eq!(belief_inputs(&off), plain_of(&fhat, me), "territory 1 is the plain map");
    for yielded in [0.5f32, 0.0] {
        let (on, fhat, me) = one(Controller::Marlas(net.clone()), f64::from(yielded));
        assert_eq!(belief_inputs(&on), territory_inputs(&fhat, me, mate, yielded), "territory {yielded}");
        assert_ne!(belief_inputs(&on), plain_of(&fhat, me), "territory {yielded}: the teammate's side counts less");
    }
    let (blind, fhat, me) = one(Controller::Blind(net.clone()), 0.0);
    assert_eq!(belief_inputs(&blind), plain_of(&fhat, me), "blind reads the map as if alone");
    let (independent, fhat, me) = one(Controller::Independent(net), 0.0);
    assert_eq!(belief_inputs(&independent), plain_of(&fhat, me), "independent too");
}

#[test]
fn a_teammate_claims_only_while_its_last_history_is_fresh() {
    // Heard at tick 3 with territory_stale = 2: it claims at ticks 3-5 and not from tick 6 on.
    let seen = territory_run(
        Controller::Marlas(basic_net()),
        |c| {
            c.rules.territory = 0.0;
            c.rules.territory_stale = 2;
        },
        7,
    );
    for (k, (x, fhat, me)) in seen.iter().enumerate() {
        let tick = 3 + k;
        let mate = (tick <= 5).then_some(Cell::new(3, 5));
        assert_eq!(belief_inputs(x), territory_inputs(fhat, *me, mate, 0.0), "tick {tick}");
    }
    // The claim changes the inputs at both ends, so the ticks tell a fresh teammate from a stale one.
    for (x, fhat, me) in [&seen[2], &seen[3]] {
        let (claimed, plain) =
            (territory_inputs(fhat, *me, Some(Cell::new(3, 5)), 0.0), territory_inputs(fhat, *me, None, 0.0));
        assert_ne!(claimed, plain, "robot at {me}");
        assert!(belief_inputs(x) == claimed || belief_inputs(x) == plain);
    }
}

#[test]
fn an_outside_choice_of_the_policys_move_decides_as_the_brain_does() {
    // Robot 0 walks by its own decisions with a teammate detected next to it on some ticks, so
    // that collision avoidance replaces moves; the brain driven by `prepare` and `decide_with`
    // with the policy's argmax decides and sees exactly what `decide` does.
    let mut s = setup(2);
    // The network alone (no decision-time search): the outside chooser takes its argmax.
    s.config.rules = Rules { avoidance: AvoidRule::Paper, act: ActRule::Argmax, search: 0.0, ..Rules::marlas() };
    s.controller = "marlas".into();
    let net = basic_net();
    let mut own = Brain::new(0, &s, Controller::Marlas(net.clone()), Selection::Argmax).unwrap();
    let mut outside = own.clone();
    let grid = s.prior.grid();
    let mut me = Cell::new(0, 0);
    let mut replaced = 0;
    for t in 0..12 {
        let mate = grid.step(me, Action::ALL[t as usize % 8]);
        let o = if t % 3 == 0 { detected(t, me, vec![], 1, mate) } else { obs(t, me, vec![]) };
        own.observe(&o);
        outside.observe(&o);
        let d = own.decide();
        outside.prepare();
        assert_eq!(outside.features(), own.features(), "tick {t}");
        let p = mask_walls(net.probabilities(outside.features()), outside.walls().allowed(me));
        assert_eq!(outside.decide_with(Action::ALL[argmax(&p)]), d, "tick {t}");
        replaced += usize::from(!d.from_policy);
        me = grid.step(me, d.action);
    }
    assert!(replaced > 0, "collision avoidance replaced a move");
    assert!(outside.teammate_beliefs().is_some_and(|b| b.len() == grid.cells()));
}
