//! The coordinator core's startup: setups, readiness, robots that leave or never come.

use super::*;

#[test]
fn every_robot_alive_gets_its_setup_and_ticks_start_when_all_are_ready() {
    let t0 = Instant::now();
    let mut core = core_with(3, 5, &FailurePlan::default(), false);
    let mut out = Vec::new();
    core.on_alive(&token(2), true, t0, &mut out);
    assert!(out.is_empty(), "nothing before the start");
    core.start(t0, t0, &mut out);
    assert!(matches!(out[..], [Out::Setup(2)]), "a robot seen before the start gets its setup: {out:?}");
    out.clear();
    core.on_alive(&token(0), true, t0, &mut out);
    core.on_alive(&token(1), true, t0, &mut out);
    core.on_alive(&token(1), true, t0, &mut out);
    assert!(matches!(out[..], [Out::Setup(0), Out::Setup(1)]), "one setup per robot: {out:?}");
    let setup: WorldMsg = decode(core.setup_bytes()).expect("the setup decodes");
    assert!(matches!(setup, WorldMsg::Setup(s) if s.config.agents == 3 && s.controller == "greedy"));
    out.clear();
    core.on_act(&net::act(RUN, 0), &act(0, 0), t0, &mut out);
    assert_eq!(count(&core, "act_before_start"), 1);
    for i in [0, 2] {
        core.on_act(&net::act(RUN, i), &ready(i), t0, &mut out);
    }
    assert!(out.is_empty(), "robot 1 is not ready yet: {out:?}");
    core.on_act(&net::act(RUN, 1), &ready(1), t0 + Duration::from_millis(20), &mut out);
    assert_eq!(observed(&out), vec![(0, 0), (1, 0), (2, 0)]);
    assert!((core.report().startup_seconds - 0.02).abs() < 1e-9);
    core.on_act(&net::act(RUN, 1), &ready(1), t0, &mut out);
    assert_eq!(count(&core, "ready_after_start"), 1);
}

#[test]
fn a_ready_before_the_setup_was_sent_does_not_count() {
    let t0 = Instant::now();
    let mut core = core_with(1, 5, &FailurePlan::default(), false);
    let mut out = Vec::new();
    core.start(t0, t0, &mut out);
    core.on_act(&net::act(RUN, 0), &ready(0), t0, &mut out);
    assert!(out.is_empty());
    assert_eq!(count(&core, "act_before_start"), 1);
}

#[test]
fn the_setup_is_sent_once_and_again_only_to_a_robot_slow_to_answer_with_a_growing_wait() {
    let t0 = Instant::now();
    let long = Settings { startup_timeout_ms: 60_000, ..settings(true) };
    let mut core = CoordinatorCore::new(world(2, 5, &FailurePlan::default()), &FailurePlan::default(), long);
    let mut out = Vec::new();
    core.start(t0, t0, &mut out);
    core.on_alive(&token(0), true, t0, &mut out);
    core.on_alive(&token(1), true, t0, &mut out);
    core.on_act(&net::act(RUN, 0), &ready(0), t0, &mut out);
    assert_eq!(core.report().setups_sent, 2);
    assert_eq!(core.report().setup_bytes, core.setup_bytes().len() as u64);
    out.clear();
    assert_eq!(core.deadline(), Some(t0 + RESEND_FIRST));
    core.on_deadline(t0 + RESEND_FIRST / 2, &mut out);
    assert!(out.is_empty(), "not yet: {out:?}");
    let mut at = t0;
    let mut wait = RESEND_FIRST;
    for _ in 1..SETUP_SENDS {
        at += wait;
        assert_eq!(core.deadline(), Some(at));
        core.on_deadline(at, &mut out);
        assert!(matches!(out[..], [Out::Setup(1)]), "only the robot not ready: {out:?}");
        out.clear();
        wait *= 2;
    }
    assert_eq!(core.report().setups_sent, 1 + u64::from(SETUP_SENDS));
    assert_eq!(core.deadline(), Some(t0 + Duration::from_millis(60_000)), "no more sends on this connection");
    core.on_alive(&token(1), false, at, &mut out);
    assert_eq!(fatal(&out), Some(&Fatal::LeftBeforeStart(1)), "--strict: leaving before the start aborts");
    assert_eq!(stops(&out), vec![(0, StopReason::Aborted)], "the robots connected are told");
    assert!(core.is_over());
    assert_eq!(core.deadline(), None);
}

#[test]
fn a_ready_from_another_build_is_refused_with_a_clear_error() {
    let t0 = Instant::now();
    let mut core = core_with(2, 5, &FailurePlan::default(), false);
    let mut out = Vec::new();
    core.start(t0, t0, &mut out);
    core.on_alive(&token(0), true, t0, &mut out);
    core.on_alive(&token(1), true, t0, &mut out);
    out.clear();
    let other = marlas_shared::build_id() ^ 1;
    core.on_act(&net::act(RUN, 1), &encode(&AgentMsg::Ready { robot: 1, build: other }), t0, &mut out);
    let f = fatal(&out).expect("refused");
    assert_eq!(f, &Fatal::WrongBuild { robot: 1, build: other });
    let text = f.to_string();
    assert!(
        text.contains("robot 1 runs marlas-agent build") && text.contains("built from different sources"),
        "{text}"
    );
    assert_eq!(stops(&out), vec![(0, StopReason::Aborted), (1, StopReason::Aborted)]);
}

#[test]
fn a_ready_of_another_protocol_is_counted_and_the_startup_times_out_naming_the_robot() {
    let t0 = Instant::now();
    let mut core = core_with(2, 5, &FailurePlan::default(), true);
    let mut out = Vec::new();
    core.start(t0, t0, &mut out);
    core.on_alive(&token(0), true, t0, &mut out);
    core.on_alive(&token(1), true, t0, &mut out);
    core.on_act(&net::act(RUN, 0), &ready(0), t0, &mut out);
    let mut old = ready(1);
    old[0] = old[0].wrapping_add(1);
    core.on_act(&net::act(RUN, 1), &old, t0, &mut out);
    assert_eq!(count(&core, "wrong_version"), 1);
    out.clear();
    core.on_deadline(t0 + Duration::from_millis(4999), &mut out);
    assert!(fatal(&out).is_none());
    core.on_deadline(t0 + Duration::from_millis(5000), &mut out);
    let f = fatal(&out).expect("timed out");
    assert_eq!(f.to_string(), "startup: robots [1] of 2 were not ready within 5000 ms (connected: [0, 1]; run 'core')");
}

#[test]
fn a_robot_that_leaves_before_the_start_is_waited_for_and_set_up_again() {
    let t0 = Instant::now();
    let mut core = core_with(2, 5, &FailurePlan::default(), false);
    let mut out = Vec::new();
    core.start(t0, t0, &mut out);
    core.on_alive(&token(0), true, t0, &mut out);
    core.on_alive(&token(1), true, t0, &mut out);
    core.on_act(&net::act(RUN, 1), &ready(1), t0, &mut out);
    out.clear();
    core.on_alive(&token(1), false, t0, &mut out);
    core.on_act(&net::act(RUN, 0), &ready(0), t0, &mut out);
    assert!(fatal(&out).is_none() && observed(&out).is_empty(), "robot 1 is gone, so not ready: {out:?}");
    assert_eq!(core.deadline(), Some(t0 + Duration::from_millis(5000)), "no setup for a robot that is gone");
    core.on_alive(&token(1), true, t0 + RESEND_FIRST, &mut out);
    assert!(matches!(out[..], [Out::Setup(1)]), "back: it gets the setup again: {out:?}");
    core.on_act(&net::act(RUN, 1), &ready(1), t0 + RESEND_FIRST, &mut out);
    assert_eq!(observed(&out), vec![(0, 0), (1, 0)]);
    assert!(core.report().robots_lost.is_empty());
    assert_eq!((core.report().setups_sent, core.report().left_before_start), (3, 1));
}

#[test]
fn robots_not_ready_by_the_startup_deadline_fail_and_the_others_start() {
    let t0 = Instant::now();
    let until = t0 + Duration::from_millis(5000);
    let mut core = core_with(4, 5, &FailurePlan::default(), false);
    let mut out = Vec::new();
    core.start(t0, t0, &mut out);
    for i in 0..3 {
        core.on_alive(&token(i), true, t0, &mut out);
    }
    for i in [0, 1] {
        core.on_act(&net::act(RUN, i), &ready(i), t0, &mut out);
    }
    out.clear();
    core.on_deadline(until - Duration::from_millis(1), &mut out);
    assert!(observed(&out).is_empty());
    core.on_deadline(until, &mut out);
    assert!(fatal(&out).is_none(), "{out:?}");
    assert_eq!(observed(&out), vec![(0, 0), (1, 0)]);
    assert_eq!(stops(&out), vec![(2, StopReason::Failed)], "the one connected is told it failed");
    let lost: Vec<_> = core.report().robots_lost.iter().map(|l| (l.robot, l.tick, l.cause)).collect();
    assert_eq!(lost, vec![(2, 0, "startup"), (3, 0, "startup")]);
    assert!(!core.world().is_active(2) && !core.world().is_active(3));
    let out = all_act(&mut core, &[0, 1], 0, until);
    assert_eq!(ticks(&out).len(), 1, "tick 0 waits only for the robots that joined");
    let mut out = Vec::new();
    core.on_alive(&token(3), true, until, &mut out);
    assert_eq!(stops(&out), vec![(3, StopReason::Failed)], "a robot that comes too late is told it failed");

    // Nobody ready: nothing to run.
    let mut core = core_with(2, 5, &FailurePlan::default(), false);
    let mut out = Vec::new();
    core.start(t0, t0, &mut out);
    core.on_deadline(until, &mut out);
    assert!(matches!(fatal(&out), Some(Fatal::NotReady { .. })), "{out:?}");
}
