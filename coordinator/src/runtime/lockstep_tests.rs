//! The coordinator core driven by scripted events, without processes: the handshake, deadlines,
//! what it counts and drops, lost and resumed robots, planned kills and the end of the run.

use super::*;
use crate::plan::RobotFailure;
use crate::runtime::faults::RETELL;
use crate::world::{Status, Truth};
use marlas_shared::Cell;
use marlas_shared::config::ModelConfig;
use marlas_shared::field;
use marlas_shared::protocol::agent_to_coordinator::AgentMsg;
use marlas_shared::protocol::decode;

const RUN: &str = "core";

fn world(n: usize, horizon: u32, plan: &FailurePlan) -> World {
    let cfg = ModelConfig { agents: n, horizon, ..ModelConfig::default() };
    let starts = (0..n).map(|i| Cell::new(1, 3 * i as u16)).collect();
    let truth = Truth::Static(field::by_name("mog", 12, 12, 7).expect("a generator"));
    World::new(truth, cfg, starts, 5, plan.clone())
}

fn settings(strict: bool) -> Settings {
    Settings {
        run: RUN.into(),
        controller: "greedy".into(),
        deadline_ms: 100,
        history_wait_ms: 100,
        startup_timeout_ms: 5000,
        max_missed: 3,
        strict,
    }
}

fn core_with(n: usize, horizon: u32, plan: &FailurePlan, strict: bool) -> CoordinatorCore {
    CoordinatorCore::new(world(n, horizon, plan), plan, settings(strict))
}

fn token(i: RobotId) -> String {
    net::alive(RUN, Member::Robot(i))
}

fn ready(i: RobotId) -> Vec<u8> {
    encode(&AgentMsg::Ready { robot: i, build: marlas_shared::build_id() })
}

fn act(i: RobotId, tick: u32) -> Vec<u8> {
    encode(&AgentMsg::Act { robot: i, tick, action: 0 })
}

/// A core whose robots are all connected and ready: the outputs hold tick 0's observations.
fn running(n: usize, horizon: u32, plan: &FailurePlan, strict: bool, t0: Instant) -> (CoordinatorCore, Vec<Out>) {
    let mut core = core_with(n, horizon, plan, strict);
    let mut out = Vec::new();
    core.start(t0, t0, &mut out);
    for i in 0..n as RobotId {
        core.on_alive(&token(i), true, t0, &mut out);
    }
    out.clear();
    for i in 0..n as RobotId {
        core.on_act(&net::act(RUN, i), &ready(i), t0, &mut out);
    }
    (core, out)
}

/// Every robot in `robots` acts for `tick`.
fn all_act(core: &mut CoordinatorCore, robots: &[RobotId], tick: u32, now: Instant) -> Vec<Out> {
    let mut out = Vec::new();
    for &i in robots {
        core.on_act(&net::act(RUN, i), &act(i, tick), now, &mut out);
    }
    out
}

fn sent(out: &[Out]) -> Vec<(RobotId, WorldMsg)> {
    out.iter().filter_map(|o| if let Out::Send(i, m) = o { Some((*i, m.clone())) } else { None }).collect()
}

fn observed(out: &[Out]) -> Vec<(RobotId, u32)> {
    sent(out)
        .into_iter()
        .filter_map(|(i, m)| if let WorldMsg::Observe(o) = m { Some((i, o.tick)) } else { None })
        .collect()
}

fn stops(out: &[Out]) -> Vec<(RobotId, StopReason)> {
    sent(out).into_iter().filter_map(|(i, m)| if let WorldMsg::Stop(r) = m { Some((i, r)) } else { None }).collect()
}

fn ticks(out: &[Out]) -> Vec<&TickRecord> {
    out.iter().filter_map(|o| if let Out::Tick { record, .. } = o { Some(record) } else { None }).collect()
}

fn fatal(out: &[Out]) -> Option<&Fatal> {
    out.iter().find_map(|o| if let Out::Abort(f) = o { Some(f) } else { None })
}

fn count(core: &CoordinatorCore, reason: &str) -> u64 {
    core.counts().get(reason).copied().unwrap_or(0)
}

#[test]
fn a_missing_robot_holds_its_cell_and_max_missed_in_a_row_fails_it() {
    let t0 = Instant::now();
    let (mut core, out) = running(2, 10, &FailurePlan::default(), false, t0);
    assert_eq!(observed(&out), vec![(0, 0), (1, 0)]);
    let start = core.world().positions()[1];
    let mut now = t0;
    for tick in 0..3 {
        let mut out = all_act(&mut core, &[0], tick, now);
        assert!(ticks(&out).is_empty(), "robot 1 is awaited");
        assert_eq!(core.deadline(), Some(now + Duration::from_millis(100)));
        core.on_deadline(now + Duration::from_millis(99), &mut out);
        assert!(ticks(&out).is_empty(), "too early");
        now += Duration::from_millis(100);
        core.on_deadline(now, &mut out);
        assert_eq!(core.world().positions()[1], start, "a robot that missed holds its cell");
        let missed: Vec<_> = ticks(&out).iter().map(|r| r.missed.clone()).collect();
        if tick < 2 {
            assert_eq!(missed, vec![vec![1]], "a miss is logged");
            assert!(core.report().robots_lost.is_empty());
        } else {
            assert_eq!(missed, vec![Vec::<RobotId>::new()], "failed before the step, as a planned failure");
            assert_eq!(stops(&out), vec![(1, StopReason::Failed)], "connected: told it failed");
        }
    }
    assert_eq!(core.report().missed_actions, 2);
    let lost = &core.report().robots_lost;
    assert_eq!(lost.iter().map(|l| (l.robot, l.tick, l.cause)).collect::<Vec<_>>(), vec![(1, 2, "missed_deadlines")]);
    assert_eq!(core.world().status()[1], Status::Failed(2));
    let out = all_act(&mut core, &[0], 3, now);
    assert_eq!(ticks(&out).len(), 1, "the failed robot is no longer awaited");
}

#[test]
fn acting_in_time_starts_the_count_of_missed_deadlines_again() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 10, &FailurePlan::default(), false, t0);
    let mut now = t0;
    for tick in 0..6 {
        let robots: &[RobotId] = if tick == 2 || tick == 5 { &[0, 1] } else { &[0] };
        let mut out = all_act(&mut core, robots, tick, now);
        if robots.len() == 1 {
            now += Duration::from_millis(100);
            core.on_deadline(now, &mut out);
        }
        assert_eq!(ticks(&out).len(), 1);
    }
    assert!(core.report().robots_lost.is_empty(), "never three in a row");
    assert_eq!(core.report().missed_actions, 4);
}

#[test]
fn stale_and_future_acts_are_dropped_and_counted() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 10, &FailurePlan::default(), false, t0);
    let out = all_act(&mut core, &[0, 1], 0, t0);
    assert_eq!(ticks(&out).len(), 1);
    let out = all_act(&mut core, &[0, 1], 0, t0);
    assert!(ticks(&out).is_empty());
    let out = all_act(&mut core, &[1], 2, t0);
    assert!(ticks(&out).is_empty());
    assert_eq!(count(&core, "wrong_tick_act"), 3);
    let out = all_act(&mut core, &[0, 1], 1, t0);
    assert_eq!(ticks(&out).len(), 1, "tick 1 still takes the right acts");
    assert_eq!(core.report().acts_accepted, 4);
}

#[test]
fn unknown_robots_foreign_keys_and_forged_senders_are_counted_and_dropped() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 10, &FailurePlan::default(), false, t0);
    let mut out = Vec::new();
    core.on_act(&net::act(RUN, 7), &act(7, 0), t0, &mut out);
    core.on_act(&net::act(RUN, 0), &act(1, 0), t0, &mut out);
    core.on_act(&net::act("other", 0), &act(0, 0), t0, &mut out);
    core.on_act(&net::act(RUN, 0), &[0xff, 0x01], t0, &mut out);
    core.on_alive(&format!("marlas/{RUN}/alive/intruder"), true, t0, &mut out);
    core.on_alive(&token(9), true, t0, &mut out);
    core.on_stats(&net::stats(RUN, 1), br#"{"robot": 0}"#, &mut out);
    assert!(out.is_empty(), "nothing acted on: {out:?}");
    for reason in ["unknown_robot", "forged_robot", "foreign_key", "foreign_token"] {
        assert!(count(&core, reason) >= 1, "{reason}: {:?}", core.counts());
    }
    assert_eq!(count(&core, "foreign_token"), 2);
    assert!(count(&core, "forged_stats") + count(&core, "undecodable_stats") == 1);
    assert!(core.report().agent_stats.is_empty());
    assert_eq!(core.report().acts_accepted, 0);
}

#[test]
fn a_second_act_of_a_tick_is_dropped_and_the_first_stands() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 10, &FailurePlan::default(), false, t0);
    let mut out = Vec::new();
    core.on_act(&net::act(RUN, 0), &encode(&AgentMsg::Act { robot: 0, tick: 0, action: 4 }), t0, &mut out);
    core.on_act(&net::act(RUN, 0), &encode(&AgentMsg::Act { robot: 0, tick: 0, action: 6 }), t0, &mut out);
    assert_eq!(count(&core, "unexpected_act"), 1);
    let mut reference = world(2, 10, &FailurePlan::default());
    reference.messages();
    reference.step(&[Some(Action::ALL[4]), Some(Action::ALL[0])]);
    core.on_act(&net::act(RUN, 1), &act(1, 0), t0, &mut out);
    assert_eq!(ticks(&out).len(), 1);
    assert_eq!(core.world().positions(), reference.positions(), "the first act moved robot 0");
    assert_eq!(core.report().acts_accepted, 2);
}

#[test]
fn a_robot_whose_token_goes_is_failed_and_the_run_goes_on() {
    let t0 = Instant::now();
    let (mut core, _) = running(3, 10, &FailurePlan::default(), false, t0);
    let mut out = all_act(&mut core, &[0, 1], 0, t0);
    assert!(ticks(&out).is_empty());
    core.on_alive(&token(2), false, t0, &mut out);
    assert_eq!(ticks(&out).len(), 1, "robot 2 is no longer awaited");
    assert_eq!(core.world().status()[2], Status::Failed(0));
    let lost = &core.report().robots_lost;
    assert_eq!(lost.iter().map(|l| (l.robot, l.tick, l.cause)).collect::<Vec<_>>(), vec![(2, 0, "token")]);
    assert_eq!(observed(&out), vec![(0, 1), (1, 1)], "a failed robot gets no observation");
    let out = all_act(&mut core, &[0, 1], 1, t0);
    assert_eq!(ticks(&out).len(), 1);
    assert_eq!(core.report().ticks_done, 2);
}

#[test]
fn strict_aborts_on_an_unplanned_death() {
    let t0 = Instant::now();
    let (mut core, _) = running(3, 10, &FailurePlan::default(), true, t0);
    let mut out = Vec::new();
    core.on_alive(&token(1), false, t0, &mut out);
    let f = fatal(&out).expect("aborted");
    assert_eq!(f, &Fatal::Strict { tick: 0, why: "its liveliness token disappeared" });
    assert!(f.to_string().contains("--strict"));
    assert_eq!(stops(&out), vec![(0, StopReason::Aborted), (2, StopReason::Aborted)]);
    assert!(core.is_over());
}

#[test]
fn strict_aborts_on_too_many_missed_deadlines() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 10, &FailurePlan::default(), true, t0);
    let mut now = t0;
    for tick in 0..3 {
        let mut out = all_act(&mut core, &[0], tick, now);
        now += Duration::from_millis(100);
        core.on_deadline(now, &mut out);
        assert_eq!(fatal(&out).is_some(), tick == 2, "tick {tick}");
    }
}

#[test]
fn a_resumed_robot_is_told_it_failed_at_once_and_again_at_most_every_retell() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 20, &FailurePlan::default(), false, t0);
    let mut out = Vec::new();
    core.on_alive(&token(1), false, t0, &mut out);
    out.clear();
    core.on_alive(&token(1), true, t0, &mut out);
    assert_eq!(stops(&out), vec![(1, StopReason::Failed)], "told at once");
    let out = all_act(&mut core, &[0], 0, t0 + RETELL / 2);
    assert_eq!(ticks(&out).len(), 1);
    assert_eq!(stops(&out), vec![], "not again so soon");
    let later = t0 + RETELL;
    let out = all_act(&mut core, &[0], 1, later);
    assert_eq!(stops(&out), vec![(1, StopReason::Failed)], "again with the next tick");
    assert_eq!(count(&core, "unexpected_act"), 0);
    let out = all_act(&mut core, &[1], 2, later);
    assert!(ticks(&out).is_empty());
    assert_eq!(count(&core, "unexpected_act"), 1, "a failed robot's act is not taken");
}

#[test]
fn a_planned_kill_fails_the_robot_at_the_plans_tick_without_telling_it() {
    let plan = FailurePlan {
        robot_failure: vec![
            RobotFailure { robot: 1, tick: 2, kind: FailureKind::Kill },
            RobotFailure { robot: 2, tick: 2, kind: FailureKind::Stop },
        ],
        ..FailurePlan::default()
    };
    let t0 = Instant::now();
    let (mut core, _) = running(3, 10, &plan, false, t0);
    assert_eq!(core.report().kill_entries, 1);
    all_act(&mut core, &[0, 1, 2], 0, t0);
    let out = all_act(&mut core, &[0, 1, 2], 1, t0);
    assert_eq!(stops(&out), vec![(2, StopReason::Failed)], "a stop is told, a kill is left to its SIGKILL");
    assert_eq!(observed(&out), vec![(0, 2)]);
    assert_eq!(core.world().status()[1], Status::Failed(2));
    let mut out = all_act(&mut core, &[0], 2, t0);
    assert_eq!(ticks(&out).len(), 1, "neither failed robot is awaited");
    core.on_alive(&token(1), false, t0, &mut out);
    let lost = &core.report().robots_lost;
    assert_eq!(lost.iter().map(|l| (l.robot, l.tick, l.cause)).collect::<Vec<_>>(), vec![(1, 3, "planned_kill")]);
    assert!(fatal(&out).is_none());
}

#[test]
fn the_reference_world_and_the_core_give_the_same_trajectories() {
    let plan = FailurePlan {
        robot_failure: vec![RobotFailure { robot: 0, tick: 3, kind: FailureKind::Stop }],
        ..FailurePlan::default()
    };
    let t0 = Instant::now();
    let (mut core, _) = running(3, 8, &plan, false, t0);
    let mut reference = world(3, 8, &plan);
    let choose = |i: usize, t: u32| ((i as u32 * 3 + t * 5) % 8) as u8;
    for t in 0..8 {
        reference.messages();
        let acts: Vec<_> =
            (0..3).map(|i| reference.is_active(i as RobotId).then(|| Action::ALL[usize::from(choose(i, t))])).collect();
        let rec = reference.step(&acts);
        let mut out = Vec::new();
        for i in 0..3 as RobotId {
            let msg = AgentMsg::Act { robot: i, tick: t, action: choose(usize::from(i), t) };
            core.on_act(&net::act(RUN, i), &encode(&msg), t0, &mut out);
        }
        let got = ticks(&out);
        assert_eq!(got.len(), 1, "tick {t}");
        assert_eq!(serde_json::to_string(got[0]).unwrap(), serde_json::to_string(&rec).unwrap(), "tick {t}");
    }
    assert_eq!(core.world().trajectories(), reference.trajectories());
}

#[test]
fn at_the_horizon_the_robots_are_told_and_the_run_waits_for_their_stats_and_exit() {
    let t0 = Instant::now();
    let (mut core, _) = running(3, 1, &FailurePlan::default(), false, t0);
    let mut out = Vec::new();
    core.on_alive(&token(2), false, t0, &mut out);
    core.on_alive(&token(2), true, t0, &mut out);
    out.clear();
    let later = t0 + Duration::from_millis(40);
    out.extend(all_act(&mut core, &[0, 1], 0, later));
    assert_eq!(stops(&out), vec![(0, StopReason::Finished), (1, StopReason::Finished), (2, StopReason::Failed)]);
    assert!(!out.iter().any(|o| matches!(o, Out::Finished)));
    assert!((core.report().ticks_seconds - 0.04).abs() < 1e-9);
    assert_eq!(core.deadline(), Some(later + RETELL), "the failed robot is told again while it stays");
    let stats = |i: RobotId| serde_json::to_vec(&net::AgentStats { robot: i, ..Default::default() }).unwrap();
    let mut out = Vec::new();
    core.on_stats(&net::stats(RUN, 0), &stats(0), &mut out);
    core.on_alive(&token(0), false, later, &mut out);
    core.on_alive(&token(1), false, later, &mut out);
    assert!(out.is_empty(), "robot 1 has not reported: {out:?}");
    core.on_shutdown("SIGTERM".into(), &mut out);
    assert!(out.is_empty(), "a stop while finishing is ignored");
    core.on_stats(&net::stats(RUN, 1), &stats(1), &mut out);
    assert!(out.is_empty(), "the failed robot 2 is still connected: {out:?}");
    assert_eq!(core.deadline(), Some(later + RETELL), "it is told again");
    core.on_deadline(later + RETELL, &mut out);
    assert_eq!(stops(&out), vec![(2, StopReason::Failed)]);
    out.clear();
    core.on_alive(&token(2), false, later + RETELL, &mut out);
    assert!(matches!(out[..], [Out::Finished]), "{out:?}");
    assert!(core.is_over());
    assert_eq!(core.report().agent_stats.len(), 2);
}

#[test]
fn a_lost_robot_resumed_while_the_run_finishes_is_told_it_failed_before_the_run_ends() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 1, &FailurePlan::default(), false, t0);
    let mut out = Vec::new();
    core.on_alive(&token(1), false, t0, &mut out);
    assert_eq!(ticks(&out).len(), 0, "robot 0 has not acted yet");
    out.extend(all_act(&mut core, &[0], 0, t0));
    assert_eq!(stops(&out), vec![(0, StopReason::Finished)], "robot 1 is frozen: nobody to tell");
    let stats = serde_json::to_vec(&net::AgentStats { robot: 0, ..Default::default() }).unwrap();
    let mut out = Vec::new();
    core.on_stats(&net::stats(RUN, 0), &stats, &mut out);
    // Robot 1 resumes (its session reconnects) before robot 0 has left.
    let back = t0 + Duration::from_millis(30);
    core.on_alive(&token(1), true, back, &mut out);
    assert_eq!(stops(&out), vec![(1, StopReason::Failed)], "told at once");
    out.clear();
    core.on_alive(&token(0), false, back, &mut out);
    assert!(out.is_empty(), "the run waits for robot 1 to leave: {out:?}");
    assert_eq!(core.deadline(), Some(back + RETELL));
    core.on_deadline(back + RETELL / 2, &mut out);
    assert!(out.is_empty(), "not again so soon: {out:?}");
    core.on_deadline(back + RETELL, &mut out);
    assert_eq!(stops(&out), vec![(1, StopReason::Failed)], "told again");
    out.clear();
    core.on_alive(&token(1), false, back + RETELL, &mut out);
    assert!(matches!(out[..], [Out::Finished]), "{out:?}");
    let lost = &core.report().robots_lost;
    assert_eq!(lost.iter().map(|l| (l.robot, l.tick, l.cause)).collect::<Vec<_>>(), vec![(1, 0, "token")]);

    // One that never leaves holds the end no longer than the wait.
    let (mut core, _) = running(2, 1, &FailurePlan::default(), false, t0);
    let mut out = Vec::new();
    core.on_alive(&token(1), false, t0, &mut out);
    out.extend(all_act(&mut core, &[0], 0, t0));
    core.on_stats(&net::stats(RUN, 0), &stats, &mut out);
    core.on_alive(&token(1), true, t0, &mut out);
    core.on_alive(&token(0), false, t0, &mut out);
    let mut now = t0;
    while !core.is_over() {
        now = core.deadline().expect("due");
        assert!(now <= t0 + FINISH_WAIT, "bounded by the wait");
        core.on_deadline(now, &mut out);
    }
    assert_eq!(now, t0 + FINISH_WAIT);
}

#[test]
fn robots_that_never_report_end_the_run_after_the_wait() {
    let t0 = Instant::now();
    let (mut core, _) = running(1, 1, &FailurePlan::default(), false, t0);
    let mut out = all_act(&mut core, &[0], 0, t0);
    out.clear();
    core.on_deadline(t0 + FINISH_WAIT - Duration::from_millis(1), &mut out);
    assert!(out.is_empty());
    core.on_deadline(t0 + FINISH_WAIT, &mut out);
    assert!(matches!(out[..], [Out::Finished]), "{out:?}");
    let report = core.into_report();
    assert_eq!(report.ticks_done, 1);
}

#[test]
fn a_stop_signal_aborts_and_tells_the_robots() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 10, &FailurePlan::default(), false, t0);
    let mut out = Vec::new();
    core.on_shutdown("SIGTERM".into(), &mut out);
    assert_eq!(stops(&out), vec![(0, StopReason::Aborted), (1, StopReason::Aborted)]);
    assert_eq!(fatal(&out).map(ToString::to_string).as_deref(), Some("aborted: SIGTERM"));
}

#[test]
fn with_every_robot_gone_the_core_applies_one_tick_per_call() {
    let t0 = Instant::now();
    let (mut core, _) = running(2, 4, &FailurePlan::default(), false, t0);
    let mut out = Vec::new();
    core.on_alive(&token(0), false, t0, &mut out);
    core.on_alive(&token(1), false, t0, &mut out);
    assert_eq!(ticks(&out).len(), 1);
    let mut calls = 0;
    while !core.is_over() {
        let due = core.deadline().expect("something is due");
        assert!(due <= t0 + FINISH_WAIT);
        let mut out = Vec::new();
        core.on_deadline(t0 + FINISH_WAIT, &mut out);
        assert!(ticks(&out).len() <= 1, "one tick per call, so the adapter can look at its stop signal");
        calls += 1;
    }
    assert_eq!(calls, 3, "three empty ticks, the last of which ends the run (nobody to wait for)");
    assert_eq!(core.report().ticks_done, 4);
}

#[path = "lockstep_startup_tests.rs"]
mod startup;

fn heard(out: &[Out]) -> Vec<(RobotId, u32, Vec<RobotId>)> {
    sent(out)
        .into_iter()
        .filter_map(|(i, m)| match m {
            WorldMsg::Heard(h) => Some((i, h.tick, h.histories.iter().map(|x| x.sender).collect())),
            _ => None,
        })
        .collect()
}

fn own_history(core: &CoordinatorCore, i: RobotId, tick: u32) -> Vec<u8> {
    let at = core.world().positions()[usize::from(i)];
    let history = marlas_shared::protocol::CompactHistory::encode(&[at]);
    encode(&marlas_shared::protocol::agent_to_agent::HistoryMsg { sender: i, tick, history })
}

#[test]
fn histories_reach_the_linked_teammates_in_one_message_each_after_the_observation() {
    let t0 = Instant::now();
    let (mut core, out) = running(3, 10, &FailurePlan::default(), false, t0);
    assert_eq!(core.world().links()[0], vec![1, 2], "the test needs a team in range");
    assert!(heard(&out).is_empty(), "nothing heard before the histories");
    let mut out = Vec::new();
    core.on_history(&net::history(RUN, 1), &own_history(&core, 1, 0), &mut out);
    core.on_history(&net::history(RUN, 2), &own_history(&core, 2, 0), &mut out);
    assert_eq!(heard(&out), vec![(0, 0, vec![1, 2])], "robot 0 heard both; 1 and 2 wait for 0");
    out.clear();
    // Robot 0 is lost before it sends: its teammates are handed what they have.
    core.on_alive(&token(0), false, t0, &mut out);
    assert_eq!(heard(&out), vec![(1, 0, vec![2]), (2, 0, vec![1])]);
    assert_eq!(core.report().histories_relayed, 4);
    core.on_history(&net::history(RUN, 0), &own_history(&core, 0, 0), &mut out);
    assert_eq!(count(&core, "unlinked_history"), 1, "a lost robot's history goes nowhere");
    // Tick 1: robot 2 never sends; at the history wait robot 1 is handed nothing.
    let mut out = all_act(&mut core, &[1, 2], 0, t0);
    assert_eq!(ticks(&out).len(), 1);
    out.clear();
    core.on_history(&net::history(RUN, 1), &own_history(&core, 1, 1), &mut out);
    assert_eq!(heard(&out), vec![(2, 1, vec![1])], "robot 2 hears its one teammate at once");
    out.clear();
    let wait = t0 + Duration::from_millis(100);
    assert_eq!(core.deadline(), Some(wait));
    core.on_deadline(wait, &mut out);
    assert_eq!(heard(&out), vec![(1, 1, vec![])], "at the wait robot 1 is handed what arrived");
}
