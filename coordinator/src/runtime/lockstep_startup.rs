//! The coordinator core's startup bookkeeping: which robot was sent the setup on its present
//! connection, how often, when to send it again, and who is ready.

use std::time::Instant;

use marlas_shared::RobotId;

use super::intake::RuntimeReport;
use super::{CoordinatorCore, Fatal, Out, Phase, RESEND_FIRST, SETUP_SENDS};

pub(super) struct Startup {
    pub(super) until: Instant,
    /// Per robot: whether it was sent the setup on its present connection, how many times, and
    /// when to send it again if it is still not ready.
    pub(super) sent: Vec<bool>,
    pub(super) sends: Vec<u32>,
    pub(super) resend_at: Vec<Option<Instant>>,
    pub(super) ready: Vec<bool>,
}

impl Startup {
    /// Robot `i` is sent the setup now (once more on this connection).
    pub(super) fn send(&mut self, i: usize, now: Instant, report: &mut RuntimeReport, out: &mut Vec<Out>) {
        out.push(Out::Setup(i as RobotId));
        report.setups_sent += 1;
        self.sent[i] = true;
        self.sends[i] += 1;
        self.resend_at[i] =
            (self.sends[i] < SETUP_SENDS).then(|| now + RESEND_FIRST * 2u32.pow(self.sends[i].saturating_sub(1)));
    }

    /// Robot `i`'s connection is gone: nothing sent on the next one yet.
    pub(super) fn forget(&mut self, i: usize) {
        self.sent[i] = false;
        self.sends[i] = 0;
        self.resend_at[i] = None;
        self.ready[i] = false;
    }

    pub(super) fn next_resend(&self) -> Option<Instant> {
        (0..self.sent.len()).filter(|&i| !self.ready[i]).filter_map(|i| self.resend_at[i]).min()
    }
}

impl CoordinatorCore {
    pub(super) fn not_ready(&self) -> Fatal {
        let Phase::Startup(st) = &self.phase else { unreachable!("only called in startup") };
        Fatal::NotReady {
            missing: (0..self.n).filter(|&i| !st.ready[i]).collect(),
            agents: self.n,
            millis: self.s.startup_timeout_ms,
            connected: (0..self.n).filter(|&i| self.alive[i]).collect(),
            run: self.s.run.clone(),
        }
    }

    /// The startup deadline passed with robots not ready: with `strict`, or with none ready, the
    /// run aborts; otherwise they fail at tick 0 (as if lost then) and the others start.
    pub(super) fn startup_deadline(&mut self, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        let Phase::Startup(st) = &self.phase else { return Ok(()) };
        let missing: Vec<RobotId> = (0..self.n).filter(|&i| !st.ready[i]).map(|i| i as RobotId).collect();
        if self.s.strict || missing.len() == self.n {
            return Err(self.not_ready());
        }
        let connected: Vec<RobotId> = missing.iter().copied().filter(|&i| self.alive[usize::from(i)]).collect();
        tracing::warn!(
            ?missing,
            ?connected,
            millis = self.s.startup_timeout_ms,
            "robots not ready by the startup deadline fail at tick 0; the others start"
        );
        for &i in &missing {
            let lost = self.faults.not_ready(i);
            self.world.mark_failed(i);
            self.report.robots_lost.push(lost);
        }
        self.start_ticks(now, out)
    }
}
