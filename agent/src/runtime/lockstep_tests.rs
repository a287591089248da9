//! The agent core driven by scripted payloads: what it publishes, what it waits for, and what it
//! counts and drops.

use super::*;
use marlas_shared::Cell;
use marlas_shared::config::ModelConfig;
use marlas_shared::field;
use marlas_shared::protocol::CompactHistory;
use marlas_shared::protocol::coordinator_to_agent::Detection;

fn setup(agents: usize) -> Setup {
    Setup {
        run_seed: 3,
        config: ModelConfig { agents, horizon: 10, ..ModelConfig::default() },
        prior: field::by_name("mog", 12, 12, 7).unwrap(),
        starts: (0..agents).map(|i| Cell::new(0, 2 * i as u16)).collect(),
        controller: "greedy".into(),
        lookahead: Default::default(),
    }
}

fn obs(tick: u32, own: Cell, links: Vec<RobotId>) -> Vec<u8> {
    encode(&WorldMsg::Observe(Observation { tick, own, detections: vec![], links, estimation: true, new_prior: None }))
}

fn history_msg(sender: RobotId, tick: u32, at: Cell) -> HistoryMsg {
    HistoryMsg { sender, tick, history: CompactHistory::encode(&[at]) }
}

/// The world's delivery for `tick` of one-cell histories from `(sender, cell)`.
fn heard(tick: u32, from: &[(RobotId, Cell)]) -> Vec<u8> {
    let histories = from.iter().map(|&(s, at)| history_msg(s, tick, at)).collect();
    encode(&WorldMsg::Heard(Heard { tick, histories }))
}

fn ready_core(agents: usize) -> AgentCore {
    let mut core = AgentCore::new(0, None, Duration::from_secs(1));
    let mut out = Vec::new();
    core.on_world(&encode(&WorldMsg::Setup(Box::new(setup(agents)))), Instant::now(), &mut out);
    assert_eq!(out, vec![Out::Ready]);
    core
}

fn acts(out: &[Out]) -> Vec<u32> {
    out.iter()
        .filter_map(|o| match o {
            Out::Act { tick, .. } => Some(*tick),
            _ => None,
        })
        .collect()
}

#[test]
fn puts_its_history_once_and_decides_when_the_worlds_delivery_arrives() {
    let mut core = ready_core(3);
    let mut out = Vec::new();
    core.on_world(&heard(0, &[(1, Cell::new(0, 2))]), Instant::now(), &mut out);
    assert_eq!(core.stats().dropped["wrong_tick_heard"], 1, "before its observation");
    core.on_world(&obs(0, Cell::new(0, 0), vec![1, 2]), Instant::now(), &mut out);
    assert!(matches!(&out[..], [Out::History(_)]), "{out:?}");
    assert!(acts(&out).is_empty());
    core.on_world(&heard(0, &[(1, Cell::new(0, 2)), (2, Cell::new(0, 4))]), Instant::now(), &mut out);
    assert_eq!(acts(&out), vec![0]);
    assert_eq!((core.stats().histories_sent, core.stats().histories_accepted), (1, 2));
    core.on_world(&heard(0, &[(1, Cell::new(0, 2))]), Instant::now(), &mut out);
    assert_eq!(core.stats().dropped["wrong_tick_heard"], 2, "tick 0 is over");
    out.clear();
    core.on_world(&obs(1, Cell::new(0, 0), vec![]), Instant::now(), &mut out);
    assert!(matches!(&out[..], [Out::Act { tick: 1, .. }]), "no link: nothing to put, nothing to wait for: {out:?}");
}

#[test]
fn not_linked_duplicated_garbage_and_wrong_versions_are_counted() {
    let mut core = ready_core(3);
    let mut out = Vec::new();
    core.on_world(&[marlas_shared::protocol::PROTOCOL_VERSION as u8, 200, 200], Instant::now(), &mut out);
    let mut v = obs(0, Cell::new(0, 0), vec![1]);
    v[0] = marlas_shared::protocol::PROTOCOL_VERSION as u8 + 1; // a version this build does not speak
    core.on_world(&v, Instant::now(), &mut out);
    core.on_world(&[0xff; 3], Instant::now(), &mut out);
    core.on_world(&obs(0, Cell::new(0, 0), vec![1]), Instant::now(), &mut out);
    core.on_world(
        &heard(0, &[(1, Cell::new(0, 2)), (1, Cell::new(0, 2)), (2, Cell::new(0, 4))]),
        Instant::now(),
        &mut out,
    );
    assert_eq!(acts(&out), vec![0], "the linked teammate's history is used");
    core.on_world(&obs(4, Cell::new(0, 0), vec![]), Instant::now(), &mut out);
    let d = &core.stats().dropped;
    assert_eq!((d["not_linked"], d["duplicate_history"]), (1, 1));
    assert_eq!(d["undecodable"], 2);
    assert_eq!(d["wrong_version"], 1);
    assert_eq!(d["wrong_tick_observation"], 1);
    assert_eq!(core.stats().histories_accepted, 1);
}

#[test]
fn the_deadline_ends_the_wait_and_a_partial_delivery_is_used() {
    let mut core = ready_core(3);
    let mut out = Vec::new();
    let t0 = Instant::now();
    core.on_world(&obs(0, Cell::new(0, 0), vec![1, 2]), t0, &mut out);
    core.on_alive(Member::Robot(1), false, t0, &mut out);
    assert!(acts(&out).is_empty(), "a teammate's token going is the world's to handle");
    core.on_deadline(t0, &mut out);
    assert!(acts(&out).is_empty(), "not yet due");
    core.on_deadline(t0 + Duration::from_secs(2), &mut out);
    assert_eq!(acts(&out), vec![0]);
    assert_eq!(core.stats().histories_missing, 1);
    out.clear();
    core.on_world(&obs(1, Cell::new(0, 0), vec![1, 2]), t0, &mut out);
    core.on_world(&heard(1, &[(2, Cell::new(0, 4))]), t0, &mut out);
    assert_eq!(acts(&out), vec![1]);
    assert_eq!(core.stats().histories_missing, 2);
}

#[test]
fn a_new_tick_forces_the_old_decision_and_the_world_leaving_is_fatal() {
    let mut core = ready_core(2);
    let mut out = Vec::new();
    core.on_world(&obs(0, Cell::new(0, 0), vec![1]), Instant::now(), &mut out);
    core.on_world(&obs(1, Cell::new(0, 0), vec![]), Instant::now(), &mut out);
    assert_eq!(acts(&out), vec![0, 1]);
    let now = Instant::now();
    core.on_alive(Member::World, true, now, &mut out);
    assert!(core.world_seen());
    out.clear();
    core.on_alive(Member::World, false, now, &mut out);
    assert!(matches!(&out[..], [Out::Fatal(_)]));
}

#[test]
fn a_repeated_setup_is_answered_before_the_start_only() {
    let mut core = ready_core(2);
    let s = encode(&WorldMsg::Setup(Box::new(setup(2))));
    let mut out = Vec::new();
    core.on_world(&s, Instant::now(), &mut out);
    assert_eq!(out, vec![Out::Ready]);
    core.on_world(&obs(0, Cell::new(0, 0), vec![]), Instant::now(), &mut out);
    out.clear();
    core.on_world(&s, Instant::now(), &mut out);
    assert!(out.is_empty());
    let mut bad = AgentCore::new(5, None, Duration::from_secs(1));
    bad.on_world(&s, Instant::now(), &mut out);
    assert!(matches!(&out[..], [Out::Fatal(m)] if m.contains("setup refused")));
}

#[test]
fn with_a_grace_the_coordinator_may_come_back_before_it_is_fatal() {
    let mut core = ready_core(2).with_coordinator_grace(Duration::from_millis(500));
    let mut out = Vec::new();
    let t0 = Instant::now();
    core.on_alive(Member::World, true, t0, &mut out);
    core.on_alive(Member::World, false, t0, &mut out);
    assert!(out.is_empty(), "{out:?}");
    assert_eq!(core.coordinator_deadline(), Some(t0 + Duration::from_millis(500)), "the grace runs from the loss");
    core.on_alive(Member::World, false, t0 + Duration::from_millis(200), &mut out);
    assert_eq!(
        core.coordinator_deadline(),
        Some(t0 + Duration::from_millis(500)),
        "a repeated loss does not extend it"
    );
    core.on_coordinator_timeout(t0 + Duration::from_millis(499), &mut out);
    assert!(out.is_empty());
    core.on_alive(Member::World, true, t0 + Duration::from_millis(499), &mut out);
    assert_eq!(core.coordinator_deadline(), None, "back in time: disarmed");
    let t1 = t0 + Duration::from_secs(2);
    core.on_alive(Member::World, false, t1, &mut out);
    let d = core.coordinator_deadline().expect("armed again");
    assert_eq!(d, t1 + Duration::from_millis(500));
    core.on_coordinator_timeout(d, &mut out);
    assert!(matches!(&out[..], [Out::Fatal(m)] if m.contains("coordinator disappeared")), "{out:?}");
}

#[test]
fn before_the_first_tick_the_coordinator_is_waited_for_until_the_startup_deadline() {
    let t0 = Instant::now();
    let until = t0 + Duration::from_secs(20);
    let grace = Duration::from_millis(500);
    let mut core = ready_core(2).with_coordinator_grace(grace).with_startup_deadline(until);
    let mut out = Vec::new();
    core.on_alive(Member::World, true, t0, &mut out);
    core.on_alive(Member::World, false, t0, &mut out);
    let d = core.coordinator_deadline().expect("armed");
    assert!(d >= until, "its own session may be reconnecting: wait until the startup deadline");
    core.on_coordinator_timeout(until - Duration::from_millis(1), &mut out);
    assert!(out.is_empty(), "{out:?}");
    core.on_alive(Member::World, true, t0, &mut out);
    core.on_world(&obs(0, Cell::new(0, 0), vec![]), t0, &mut out);
    core.on_alive(Member::World, false, t0, &mut out);
    let d = core.coordinator_deadline().expect("armed");
    assert!(d < until, "once running, only the grace");
    core.on_coordinator_timeout(d, &mut out);
    assert!(matches!(out.last(), Some(Out::Fatal(m)) if m.contains("coordinator disappeared")), "{out:?}");
}

#[test]
fn the_belief_frame_has_the_map_and_every_teammate() {
    let mut core = AgentCore::new(0, None, Duration::from_secs(1));
    assert!(core.belief_frame(0).is_none(), "no brain before the setup");
    core = ready_core(3);
    let mut out = Vec::new();
    core.on_world(&obs(0, Cell::new(0, 0), vec![]), Instant::now(), &mut out);
    assert_eq!(acts(&out), vec![0]);
    let f = core.belief_frame(0).unwrap();
    assert_eq!((f.robot, f.tick, f.h, f.w, f.levels.len()), (0, 0, 12, 12, 144));
    assert!(f.levels.contains(&254), "scaled to the map's maximum");
    let mates: Vec<RobotId> = f.teammates.iter().map(|t| t.0).collect();
    assert_eq!(mates, vec![1, 2]);
    // Nobody moved yet: each teammate is most likely still at its start.
    assert_eq!(f.teammates[0].1.row, 0);
    assert!(f.teammates.iter().all(|t| t.2 > 0.0 && t.2 <= 1.0));
    let bytes = encode(&f);
    assert!(bytes.len() < 144 + 40, "{} bytes", bytes.len());
}

fn observe(tick: u32, own: Cell, detections: Vec<Detection>, links: Vec<RobotId>) -> Vec<u8> {
    encode(&WorldMsg::Observe(Observation { tick, own, detections, links, estimation: true, new_prior: None }))
}

/// Each of these forged observations arrives for the tick the robot expects. Before validation,
/// the first panicked the robot (index out of bounds in the brain) and the others were obeyed.
#[test]
fn forged_observations_are_counted_and_dropped() {
    let mut core = ready_core(3);
    let mut out = Vec::new();
    let now = Instant::now();
    let det = |robot, cell| vec![Detection { robot, cells: vec![cell] }];
    let forged = [
        (observe(0, Cell::new(40, 3), vec![], vec![]), "own_cell_off_grid"),
        (observe(0, Cell::new(0, 0), det(1, Cell::new(500, 500)), vec![]), "bad_detection_cells"),
        (observe(0, Cell::new(0, 0), det(9, Cell::new(0, 1)), vec![]), "bad_detections"),
        (observe(0, Cell::new(0, 0), vec![], vec![7]), "bad_links"),
        (observe(0, Cell::new(0, 0), vec![], vec![0]), "bad_links"),
        (observe(0, Cell::new(9, 9), vec![], vec![]), "own_cell_teleport"),
        (observe(3, Cell::new(0, 0), vec![], vec![]), "wrong_tick_observation"),
    ];
    for (bytes, reason) in &forged {
        core.on_world(bytes, now, &mut out);
        assert!(out.is_empty(), "{reason}: {out:?}");
        assert!(core.stats().dropped.get(*reason).copied().unwrap_or(0) > 0, "{reason}");
    }
    assert_eq!(core.stats().dropped.values().sum::<u64>(), forged.len() as u64);
    // The world's own observation still gets through, and the next must be one move away.
    core.on_world(&observe(0, Cell::new(0, 0), det(1, Cell::new(0, 2)), vec![1]), now, &mut out);
    assert!(matches!(&out[..], [Out::History(_)]), "{out:?}");
    core.on_world(&heard(0, &[(1, Cell::new(0, 2))]), now, &mut out);
    assert_eq!(acts(&out), vec![0]);
    core.on_world(&observe(1, Cell::new(2, 0), vec![], vec![]), now, &mut out);
    assert_eq!(core.stats().dropped["own_cell_teleport"], 2);
    core.on_world(&observe(1, Cell::new(1, 1), vec![], vec![]), now, &mut out);
    assert_eq!(acts(&out), vec![0, 1]);
}

#[test]
fn forged_histories_are_counted_and_dropped() {
    let mut core = ready_core(3);
    let mut out = Vec::new();
    core.on_world(&observe(0, Cell::new(0, 0), vec![], vec![1, 2]), Instant::now(), &mut out);
    let padded = HistoryMsg {
        sender: 1,
        tick: 0,
        history: CompactHistory { start: Cell::new(0, 2), moves: 0, codes: vec![0; 4096], stays: vec![] },
    };
    let forged = vec![padded, history_msg(3, 0, Cell::new(0, 2)), history_msg(0, 0, Cell::new(0, 2))];
    core.on_world(&encode(&WorldMsg::Heard(Heard { tick: 0, histories: forged })), Instant::now(), &mut out);
    assert_eq!(acts(&out), vec![0], "the world's delivery ends the wait, with nothing usable in it");
    let d = &core.stats().dropped;
    assert_eq!((d["malformed_history"], d["unknown_sender"]), (1, 2));
    assert_eq!(core.stats().histories_accepted, 0);
}

#[test]
fn a_setup_over_the_memory_limit_is_refused_before_allocating() {
    let mut core = AgentCore::new(0, None, Duration::from_secs(1)).with_max_memory(1 << 20);
    let mut big = setup(3);
    big.prior = field::by_name("mog", 300, 300, 7).unwrap();
    let mut out = Vec::new();
    core.on_world(&encode(&WorldMsg::Setup(Box::new(big))), Instant::now(), &mut out);
    assert!(
        matches!(&out[..], [Out::Fatal(m)] if m.contains("--max-memory") && m.contains("this robot needs about")),
        "{out:?}"
    );
    assert!(!core.has_setup());
}

/// The learned controllers run the network the core is handed (the core reads no file): the
/// shipped network handed in decides as `None` (the shipped one) does, and a network that always
/// prefers one move makes it.
#[test]
fn the_core_runs_the_network_it_is_handed() {
    let actions = |policy: Option<Arc<Mlp>>| {
        let recorded = policy.as_ref().and_then(|p| p.rules.clone());
        let mut core = AgentCore::new(0, policy, Duration::from_secs(1));
        let mut out = Vec::new();
        let mut s = Setup { controller: "marlas".into(), starts: vec![Cell::new(6, 6)], ..setup(1) };
        // The run's rules are the ones the handed network records (the core refuses others).
        s.config.rules = recorded.unwrap_or_default();
        let grid = s.prior.grid();
        let t0 = Instant::now();
        core.on_world(&encode(&WorldMsg::Setup(Box::new(s))), t0, &mut out);
        let (mut own, mut acts) = (Cell::new(6, 6), Vec::new());
        for tick in 0..10 {
            core.on_world(&obs(tick, own, vec![]), t0, &mut out);
            for o in out.drain(..) {
                if let Out::Act { action, .. } = o {
                    acts.push(action);
                    own = grid.step(own, marlas_shared::Action::ALL[usize::from(action)]);
                }
            }
        }
        acts
    };
    let shipped = actions(None);
    assert_eq!(shipped.len(), 10);
    assert_eq!(actions(Some(Arc::new(crate::policy::shipped()))), shipped);
    for preferred in [0u8, 5] {
        // The network alone: the decision-time search would weigh the planner in.
        let alone = marlas_shared::config::Rules { search: 0.0, ..Default::default() };
        let mut net = crate::policy::shipped().with_rules(alone);
        let last = net.layers.last_mut().unwrap();
        last.w.fill(0.0);
        last.b.fill(0.0);
        last.b[usize::from(preferred)] = 10.0;
        assert_eq!(actions(Some(Arc::new(net)))[0], preferred, "the handed network decides");
    }
}
