//! The world as the radio channel, with no IO: each robot puts its history once a tick on its
//! own key (`agent/<i>/history`), and the coordinator hands it to the teammates it linked the
//! robot with that tick, in one [`Heard`] per receiver on the receiver's world key. A receiver's
//! `Heard` goes out once every teammate it hears has put its history, or is lost, or when the
//! history wait of the tick passes (with what arrived). So a tick costs one history message per
//! sender and one `Heard` per receiver, however many links the team has, and a robot can reach
//! no teammate the world did not link it with.
//!
//! A history is kept only if it is for the tick in progress, from a robot some teammate hears,
//! the first of its sender, and well formed (an exact encoding, every position on the grid, no
//! longer than l or the ticks elapsed); anything else is counted by reason and dropped, before
//! any robot sees it. The receiving robot checks it again against its own links.

use std::time::Instant;

use marlas_shared::net::{Counts, bump, decode_reason};
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::coordinator_to_agent::Heard;
use marlas_shared::protocol::decode;
use marlas_shared::{Grid, RobotId, net, validate};

/// The histories of one tick on their way to their receivers.
pub struct Relay {
    tick: u32,
    grid: Grid,
    history_len: usize,
    /// `links[j]`: the teammates robot j hears this tick (sorted).
    links: Vec<Vec<RobotId>>,
    /// `hearers[i]`: the robots that hear robot i this tick.
    hearers: Vec<Vec<RobotId>>,
    /// The history each sender put for this tick.
    got: Vec<Option<HistoryMsg>>,
    /// Senders no longer waited for (lost this tick).
    silent: Vec<bool>,
    /// How many of robot j's teammates are still awaited; None once its `Heard` is out (or it
    /// needs none).
    missing: Vec<Option<usize>>,
    until: Instant,
}

impl Relay {
    /// Tick `tick` with the world's links; `receives(j)`: whether robot j is sent its
    /// observation this tick (and so waits for a `Heard`). Histories are delivered by `until`.
    pub fn new(
        tick: u32,
        grid: Grid,
        history_len: usize,
        links: &[Vec<RobotId>],
        receives: impl Fn(RobotId) -> bool,
        until: Instant,
    ) -> Self {
        let n = links.len();
        let mut hearers = vec![Vec::new(); n];
        let mut missing = vec![None; n];
        for (j, l) in links.iter().enumerate() {
            if !l.is_empty() && receives(j as RobotId) {
                missing[j] = Some(l.len());
                for &i in l {
                    hearers[usize::from(i)].push(j as RobotId);
                }
            }
        }
        Self {
            tick,
            grid,
            history_len,
            links: links.to_vec(),
            hearers,
            got: vec![None; n],
            silent: vec![false; n],
            missing,
            until,
        }
    }

    /// When the histories still awaited are given up on, if any are.
    pub fn deadline(&self) -> Option<Instant> {
        self.missing.iter().any(Option::is_some).then_some(self.until)
    }

    /// A payload on key `key` of run `run`: kept if it is a history of this tick that a
    /// teammate waits for; the receivers it completes are pushed to `out`.
    pub fn on_payload(
        &mut self,
        run: &str,
        key: &str,
        bytes: &[u8],
        counts: &mut Counts,
        out: &mut Vec<(RobotId, Heard)>,
    ) {
        let Some(from) = net::parse_agent_key(run, key, "history").filter(|&i| usize::from(i) < self.got.len()) else {
            return bump(counts, "foreign_key");
        };
        let msg = match decode::<HistoryMsg>(bytes) {
            Ok(m) => m,
            Err(e) => return bump(counts, decode_reason(&e)),
        };
        if let Err(reason) = self.check(from, &msg) {
            return bump(counts, reason);
        }
        let i = usize::from(from);
        self.got[i] = Some(msg);
        for k in 0..self.hearers[i].len() {
            self.heard_one(self.hearers[i][k], out);
        }
    }

    fn check(&self, from: RobotId, msg: &HistoryMsg) -> Result<(), &'static str> {
        let i = usize::from(from);
        if msg.sender != from {
            return Err("forged_sender");
        }
        if msg.tick != self.tick {
            return Err("wrong_tick_history");
        }
        if self.hearers[i].is_empty() || self.silent[i] {
            return Err("unlinked_history");
        }
        if self.got[i].is_some() {
            return Err("duplicate_history");
        }
        validate::history_size(&msg.history).map_err(|e| e.reason())?;
        match msg.history.decode(self.grid) {
            Err(_) => Err("malformed_history"),
            Ok(p) if p.len() > self.history_len || p.len() > self.tick as usize + 1 => Err("history_too_long"),
            Ok(_) => Ok(()),
        }
    }

    /// Robot `k` is lost this tick: its teammates stop waiting for it, and it gets no `Heard`.
    pub fn lost(&mut self, k: RobotId, out: &mut Vec<(RobotId, Heard)>) {
        let i = usize::from(k);
        if i >= self.got.len() || self.silent[i] {
            return;
        }
        self.silent[i] = true;
        self.missing[i] = None;
        if self.got[i].is_none() {
            for x in 0..self.hearers[i].len() {
                self.heard_one(self.hearers[i][x], out);
            }
        }
    }

    /// The history wait passed: every receiver still waiting gets what arrived.
    pub fn give_up(&mut self, out: &mut Vec<(RobotId, Heard)>) {
        for j in 0..self.missing.len() {
            if self.missing[j].is_some() {
                self.deliver(j as RobotId, out);
            }
        }
    }

    /// One of robot j's teammates has put its history or is lost.
    fn heard_one(&mut self, j: RobotId, out: &mut Vec<(RobotId, Heard)>) {
        let Some(m) = self.missing[usize::from(j)].as_mut() else { return };
        *m -= 1;
        if *m == 0 {
            self.deliver(j, out);
        }
    }

    fn deliver(&mut self, j: RobotId, out: &mut Vec<(RobotId, Heard)>) {
        self.missing[usize::from(j)] = None;
        let histories = self.links[usize::from(j)].iter().filter_map(|&i| self.got[usize::from(i)].clone()).collect();
        out.push((j, Heard { tick: self.tick, histories }));
    }
}

#[cfg(test)]
#[path = "relay_tests.rs"]
mod tests;
