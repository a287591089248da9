//! The coordinator core's startup bookkeeping: which robot was sent the setup on its present
//! connection, how often, when to send it again, and who is ready.

use std::time::Instant;

use marlas_shared::RobotId;

use super::intake::RuntimeReport;
use super::{Out, RESEND_FIRST, SETUP_SENDS};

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
