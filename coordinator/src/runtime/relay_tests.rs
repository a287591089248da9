use std::time::{Duration, Instant};

use marlas_shared::protocol::CompactHistory;
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::encode;
use marlas_shared::{Cell, Grid, RobotId, net};

use super::*;

const RUN: &str = "r";

fn msg(sender: RobotId, tick: u32) -> HistoryMsg {
    let at = Cell::new(1, sender);
    HistoryMsg { sender, tick, history: CompactHistory::encode(&[at, Cell::new(2, sender)]) }
}

/// Robots 0-1-2 all linked, robot 3 alone; tick 1, l = 5.
fn relay(now: Instant) -> Relay {
    let links = vec![vec![1, 2], vec![0, 2], vec![0, 1], vec![]];
    Relay::new(1, Grid::new(6, 6), 5, &links, |_| true, now + Duration::from_millis(100))
}

fn put(r: &mut Relay, from: RobotId, m: &HistoryMsg, counts: &mut Counts) -> Vec<(RobotId, Heard)> {
    let mut out = Vec::new();
    r.on_payload(RUN, &net::history(RUN, from), &encode(m), counts, &mut out);
    out
}

fn senders(h: &Heard) -> Vec<RobotId> {
    h.histories.iter().map(|m| m.sender).collect()
}

/// Each receiver with the senders of its `Heard`.
fn heard_by(out: &[(RobotId, Heard)]) -> Vec<(RobotId, Vec<RobotId>)> {
    out.iter().map(|(j, h)| (*j, senders(h))).collect()
}

#[test]
fn a_receiver_hears_every_linked_teammate_in_one_message_once_all_are_in() {
    let now = Instant::now();
    let mut r = relay(now);
    let mut counts = Counts::new();
    assert_eq!(r.deadline(), Some(now + Duration::from_millis(100)));
    assert!(put(&mut r, 2, &msg(2, 1), &mut counts).is_empty());
    let out = put(&mut r, 0, &msg(0, 1), &mut counts);
    assert_eq!(out.len(), 1, "robot 1 heard both of its teammates");
    assert_eq!((out[0].0, senders(&out[0].1), out[0].1.tick), (1, vec![0, 2], 1));
    assert_eq!(out[0].1.histories[0], msg(0, 1));
    let out = put(&mut r, 1, &msg(1, 1), &mut counts);
    assert_eq!(heard_by(&out), vec![(0, vec![1, 2]), (2, vec![0, 1])]);
    assert_eq!(r.deadline(), None, "robot 3 has no link and waits for nothing");
    assert!(counts.is_empty(), "{counts:?}");
}

#[test]
fn a_lost_teammate_is_not_waited_for_and_a_lost_receiver_gets_nothing() {
    let mut r = relay(Instant::now());
    let mut counts = Counts::new();
    put(&mut r, 0, &msg(0, 1), &mut counts);
    let mut out = Vec::new();
    r.lost(1, &mut out);
    assert_eq!(heard_by(&out), vec![(2, vec![0])], "robot 2 waited for 1 and 0 only; 0 still waits for 2");
    assert!(put(&mut r, 1, &msg(1, 1), &mut counts).is_empty());
    assert_eq!(counts.get("unlinked_history"), Some(&1), "a lost robot's late history goes nowhere");
    let out = put(&mut r, 2, &msg(2, 1), &mut counts);
    assert_eq!(heard_by(&out), vec![(0, vec![2])]);
}

#[test]
fn at_the_history_wait_every_waiting_receiver_gets_what_arrived() {
    let mut r = relay(Instant::now());
    let mut counts = Counts::new();
    put(&mut r, 0, &msg(0, 1), &mut counts);
    let mut out = Vec::new();
    r.give_up(&mut out);
    assert_eq!(heard_by(&out), vec![(0, vec![]), (1, vec![0]), (2, vec![0])]);
    assert_eq!(r.deadline(), None);
    assert!(put(&mut r, 1, &msg(1, 1), &mut counts).is_empty(), "nobody waits any more");
}

#[test]
fn histories_that_do_not_fit_the_tick_are_counted_and_go_nowhere() {
    let mut r = relay(Instant::now());
    let mut counts = Counts::new();
    let long = HistoryMsg {
        history: CompactHistory::encode(&[Cell::new(0, 0), Cell::new(0, 1), Cell::new(0, 2)]),
        ..msg(0, 1)
    };
    let off_grid = HistoryMsg {
        history: CompactHistory { start: Cell::new(0, 0), moves: 2, codes: vec![0], stays: vec![] },
        ..msg(0, 1)
    };
    let padded = HistoryMsg { history: CompactHistory { codes: vec![0; 9], ..msg(0, 1).history }, ..msg(0, 1) };
    for (from, m) in [(0, msg(2, 1)), (0, msg(0, 2)), (3, msg(3, 1)), (0, long), (0, off_grid), (0, padded)] {
        assert!(put(&mut r, from, &m, &mut counts).is_empty());
    }
    let mut out = Vec::new();
    r.on_payload(RUN, "marlas/r/agent/9/history", &encode(&msg(0, 1)), &mut counts, &mut out);
    r.on_payload(RUN, "marlas/other/agent/0/history", &encode(&msg(0, 1)), &mut counts, &mut out);
    r.on_payload(RUN, &net::history(RUN, 0), &[1, 2, 3], &mut counts, &mut out);
    put(&mut r, 0, &msg(0, 1), &mut counts);
    put(&mut r, 0, &msg(0, 1), &mut counts);
    assert!(out.is_empty());
    let want = [
        ("forged_sender", 1),
        ("wrong_tick_history", 1),
        ("unlinked_history", 1),
        ("history_too_long", 1),
        ("malformed_history", 2),
        ("foreign_key", 2),
        ("duplicate_history", 1),
    ];
    for (reason, n) in want {
        assert_eq!(counts.get(reason), Some(&n), "{reason}: {counts:?}");
    }
    assert_eq!(counts.values().sum::<u64>(), 10, "and one undecodable: {counts:?}");
}
