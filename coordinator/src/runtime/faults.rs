//! How the coordinator treats robots that fail without being told to, with no IO: the rules
//! live here so the tick loop in [`super`] only asks.
//!
//! - A robot whose liveliness token vanishes (its process died, or froze for longer than the
//!   lease), or that misses `max_missed` deadlines in a row, is lost: the world marks it failed
//!   at the tick in progress, exactly as a planned failure, and the rest go on. With `strict`
//!   the run aborts instead (the old behaviour).
//! - A lost robot whose token comes back (it was frozen and resumed, its session reconnected)
//!   is told `Stop(Failed)` again and again, at most every [`RETELL`], until it leaves.
//! - A robot not ready by the startup deadline is lost at tick 0 (without `strict`).
//! - A planned `kill` fails the robot in the world at its tick, the same tick `marlas sim` fails
//!   it, so the two runs stay equal; the coordinator only withholds the `Stop` the world would
//!   send, leaving the robot silent until `marlas run` SIGKILLs it. Its vanishing token is then
//!   recorded, not a loss.

use std::collections::BTreeSet;
use std::time::{Duration, Instant};

use marlas_shared::RobotId;
use marlas_shared::protocol::coordinator_to_agent::{StopReason, WorldMsg};

use super::intake::Lost;
use crate::plan::{FailureKind, FailurePlan};

/// How often a lost robot that is still connected is told again that it has failed.
pub const RETELL: Duration = Duration::from_millis(250);

/// What the coordinator must do about a robot after an event.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Nothing (the robot is fine, or already dealt with).
    Nothing,
    /// Mark it failed in the world now, and record `Lost`.
    Fail,
    /// `strict`: abort the run.
    Abort,
}

/// The robots' standing as far as unplanned failures go.
#[derive(Debug)]
pub struct Faults {
    strict: bool,
    max_missed: u32,
    /// (robot, tick) of the plan's kill entries.
    kills: BTreeSet<(RobotId, u32)>,
    /// Robots failed by a planned kill (the world has failed them; the process may still run).
    killed: Vec<bool>,
    /// Robots lost (unplanned, or a planned kill whose token went): told `Stop(Failed)` if seen.
    lost: Vec<bool>,
    missed_in_a_row: Vec<u32>,
    told: Vec<Option<Instant>>,
}

impl Faults {
    pub fn new(n: usize, plan: &FailurePlan, strict: bool, max_missed: u32) -> Self {
        let kills =
            plan.robot_failure.iter().filter(|f| f.kind == FailureKind::Kill).map(|f| (f.robot, f.tick)).collect();
        Self {
            strict,
            max_missed: max_missed.max(1),
            kills,
            killed: vec![false; n],
            lost: vec![false; n],
            missed_in_a_row: vec![0; n],
            told: vec![None; n],
        }
    }

    /// Whether the world's message for robot `i` at tick `t` is the `Stop(Failed)` of a planned
    /// kill: it is not sent (the robot just falls silent until SIGKILLed).
    pub fn withhold(&mut self, i: RobotId, t: u32, msg: &WorldMsg) -> bool {
        let kill = matches!(msg, WorldMsg::Stop(StopReason::Failed)) && self.kills.contains(&(i, t));
        if kill {
            self.killed[usize::from(i)] = true;
        }
        kill
    }

    /// Robot `i`'s token vanished at tick `tick`; `active` says whether the world still counts
    /// on it. Returns what to do and the `Lost` record to keep, if any.
    pub fn token_gone(&mut self, i: RobotId, tick: u32, active: bool) -> (Verdict, Option<Lost>) {
        let r = usize::from(i);
        if active {
            return self.lose(i, tick, "token");
        }
        if self.killed[r] && !self.lost[r] {
            self.lost[r] = true;
            return (Verdict::Nothing, Some(Lost { robot: i, tick, cause: "planned_kill" }));
        }
        (Verdict::Nothing, None)
    }

    /// Robot `i` was not ready by the startup deadline: it is lost at tick 0 (and told
    /// `Stop(Failed)` whenever it is connected).
    pub fn not_ready(&mut self, i: RobotId) -> Lost {
        self.lost[usize::from(i)] = true;
        Lost { robot: i, tick: 0, cause: "startup" }
    }

    /// Robot `i` acted in time: its count of missed deadlines starts again.
    pub fn acted(&mut self, i: RobotId) {
        self.missed_in_a_row[usize::from(i)] = 0;
    }

    /// Robot `i` (active, token alive) missed the deadline of tick `tick`.
    pub fn missed(&mut self, i: RobotId, tick: u32) -> (Verdict, Option<Lost>) {
        let r = usize::from(i);
        self.missed_in_a_row[r] += 1;
        if self.missed_in_a_row[r] < self.max_missed {
            return (Verdict::Nothing, None);
        }
        self.lose(i, tick, "missed_deadlines")
    }

    fn lose(&mut self, i: RobotId, tick: u32, cause: &'static str) -> (Verdict, Option<Lost>) {
        if self.strict {
            return (Verdict::Abort, None);
        }
        self.lost[usize::from(i)] = true;
        (Verdict::Fail, Some(Lost { robot: i, tick, cause }))
    }

    /// The lost robots that are connected (`alive`) and due to be told again that they failed;
    /// each returned robot counts as told now.
    pub fn due_for_stop(&mut self, alive: &[bool], now: Instant) -> Vec<RobotId> {
        let mut out = Vec::new();
        for (i, told) in self.told.iter_mut().enumerate() {
            let due = told.is_none_or(|t| now.duration_since(t) >= RETELL);
            if self.lost[i] && !self.killed[i] && alive.get(i) == Some(&true) && due {
                *told = Some(now);
                out.push(i as RobotId);
            }
        }
        out
    }

    /// Whether a lost robot (not a planned kill) is connected (`alive`): the end of the run waits
    /// for it to leave, telling it again, so a robot resumed near the end hears it has failed.
    pub fn lost_connected(&self, alive: &[bool]) -> bool {
        (0..self.lost.len()).any(|i| self.lost[i] && !self.killed[i] && alive.get(i) == Some(&true))
    }

    /// When [`Self::due_for_stop`] next has a robot to tell again: [`RETELL`] after the earliest
    /// last telling of a lost robot that is connected (a robot is told at once when it is lost
    /// connected or comes back, so each of them has one).
    pub fn next_retell(&self, alive: &[bool]) -> Option<Instant> {
        (0..self.lost.len())
            .filter(|&i| self.lost[i] && !self.killed[i] && alive.get(i) == Some(&true))
            .filter_map(|i| self.told[i].map(|t| t + RETELL))
            .min()
    }

    /// Robot `i` was told `Stop(Failed)` at `now` (by the end of the run).
    pub fn told(&mut self, i: RobotId, now: Instant) {
        if let Some(t) = self.told.get_mut(usize::from(i)) {
            *t = Some(now);
        }
    }

    /// A lost robot's token came back: tell it at once.
    pub fn rejoined(&mut self, i: RobotId) -> bool {
        let r = usize::from(i);
        let tell = self.lost[r] && !self.killed[r];
        if tell {
            self.told[r] = None;
        }
        tell
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plan::RobotFailure;

    fn plan() -> FailurePlan {
        FailurePlan {
            robot_failure: vec![RobotFailure { robot: 1, tick: 5, kind: FailureKind::Kill }],
            ..FailurePlan::default()
        }
    }

    #[test]
    fn a_planned_kill_is_withheld_and_recorded_when_its_token_goes() {
        let mut f = Faults::new(3, &plan(), false, 3);
        let stop = WorldMsg::Stop(StopReason::Failed);
        assert!(!f.withhold(1, 4, &stop));
        assert!(!f.withhold(0, 5, &stop));
        assert!(f.withhold(1, 5, &stop));
        let (v, lost) = f.token_gone(1, 6, false);
        assert_eq!(v, Verdict::Nothing);
        assert_eq!(lost.map(|l| (l.robot, l.tick, l.cause)), Some((1, 6, "planned_kill")));
        assert!(f.token_gone(1, 7, false).1.is_none(), "recorded once");
        assert!(f.due_for_stop(&[true; 3], Instant::now()).is_empty(), "a killed robot is left to its SIGKILL");
    }

    #[test]
    fn unplanned_losses_fail_the_robot_or_abort_when_strict() {
        let mut f = Faults::new(3, &plan(), false, 3);
        let (v, lost) = f.token_gone(2, 9, true);
        assert_eq!((v, lost.map(|l| l.cause)), (Verdict::Fail, Some("token")));
        assert_eq!(f.token_gone(0, 9, false), (Verdict::Nothing, None), "a stopped robot leaving is no loss");
        let mut s = Faults::new(3, &plan(), true, 3);
        assert_eq!(s.token_gone(2, 9, true).0, Verdict::Abort);
    }

    #[test]
    fn missed_deadlines_in_a_row_beyond_the_threshold_fail_the_robot() {
        let mut f = Faults::new(2, &FailurePlan::default(), false, 3);
        assert_eq!(f.missed(0, 1).0, Verdict::Nothing);
        assert_eq!(f.missed(0, 2).0, Verdict::Nothing);
        f.acted(0);
        assert_eq!(f.missed(0, 4).0, Verdict::Nothing);
        assert_eq!(f.missed(0, 5).0, Verdict::Nothing);
        let (v, lost) = f.missed(0, 6);
        assert_eq!((v, lost.map(|l| (l.tick, l.cause))), (Verdict::Fail, Some((6, "missed_deadlines"))));
    }

    #[test]
    fn a_lost_robot_that_is_still_connected_is_told_again_at_most_every_retell() {
        let mut f = Faults::new(2, &FailurePlan::default(), false, 3);
        let t0 = Instant::now();
        assert!(f.due_for_stop(&[true, true], t0).is_empty());
        f.token_gone(1, 3, true);
        assert!(f.due_for_stop(&[true, false], t0).is_empty(), "not connected");
        assert_eq!(f.due_for_stop(&[true, true], t0), vec![1]);
        assert!(f.due_for_stop(&[true, true], t0 + RETELL / 2).is_empty());
        assert_eq!(f.due_for_stop(&[true, true], t0 + RETELL), vec![1]);
        assert!(f.rejoined(1));
        assert_eq!(f.due_for_stop(&[true, true], t0 + RETELL), vec![1], "a rejoin is told at once");
        assert!(!f.rejoined(0));
    }

    #[test]
    fn the_next_retell_is_due_for_the_lost_robots_that_are_connected() {
        let mut f = Faults::new(3, &plan(), false, 3);
        let t0 = Instant::now();
        assert!(!f.lost_connected(&[true; 3]));
        assert_eq!(f.next_retell(&[true; 3]), None);
        f.token_gone(2, 4, true);
        assert!(!f.lost_connected(&[true, true, false]), "robot 2 is not connected");
        assert!(f.lost_connected(&[true; 3]));
        f.told(2, t0);
        assert_eq!(f.next_retell(&[true; 3]), Some(t0 + RETELL));
        assert_eq!(f.next_retell(&[true, true, false]), None, "not connected: nobody to tell");
        assert_eq!(f.due_for_stop(&[true; 3], t0 + RETELL), vec![2]);
        assert_eq!(f.next_retell(&[true; 3]), Some(t0 + 2 * RETELL));
        assert!(f.withhold(1, 5, &WorldMsg::Stop(StopReason::Failed)));
        f.token_gone(1, 6, false);
        f.told(1, t0);
        assert_eq!(f.next_retell(&[false, true, false]), None, "a planned kill is not told again");
    }
}
