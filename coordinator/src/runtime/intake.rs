//! What the coordinator accepts from the network, with no IO: every payload on a robot's act key
//! is checked against the key it came on and the team (`marlas_shared::validate::agent_msg`),
//! the caller checks the tick in progress and the robot's standing, and anything else is counted
//! by reason and dropped. A robot's stats are bounded in size. Also the `runtime.json` report.

use std::collections::BTreeMap;

use serde::Serialize;

use marlas_shared::net::{self, AgentStats, Counts, bump, decode_reason};
use marlas_shared::protocol::agent_to_coordinator::AgentMsg;
use marlas_shared::protocol::decode;
use marlas_shared::validate;
use marlas_shared::{Action, RobotId};

/// A payload the coordinator will use.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Intake {
    /// A robot is ready; `build` is its build id.
    Ready {
        robot: RobotId,
        build: u64,
    },
    Act {
        robot: RobotId,
        tick: u32,
        action: Action,
    },
}

/// Decodes a payload from key `key` and checks that the robot it names is the robot whose key
/// it came on and is in the team; the tick and standing are the caller's to check.
pub fn act_payload(run: &str, key: &str, bytes: &[u8], agents: usize, counts: &mut Counts) -> Option<Intake> {
    let Some(key_robot) = net::parse_agent_key(run, key, "act") else {
        bump(counts, "foreign_key");
        return None;
    };
    let msg = match decode::<AgentMsg>(bytes) {
        Ok(m) => m,
        Err(e) => {
            tracing::debug!(key, error = %e, "act payload dropped");
            bump(counts, decode_reason(&e));
            return None;
        }
    };
    let robot = match msg {
        AgentMsg::Ready { robot, .. } | AgentMsg::Act { robot, .. } => robot,
    };
    if robot != key_robot {
        bump(counts, "forged_robot");
        return None;
    }
    if let Err(e) = validate::agent_msg(&msg, agents) {
        tracing::debug!(key, error = %e, "act payload dropped");
        bump(counts, e.reason());
        return None;
    }
    match msg {
        AgentMsg::Ready { robot, build } => Some(Intake::Ready { robot, build }),
        AgentMsg::Act { robot, tick, action } => {
            Some(Intake::Act { robot, tick, action: Action::ALL[usize::from(action)] })
        }
    }
}

/// The most refusal reasons a robot's stats may list, and the longest name of one.
pub const MAX_STATS_REASONS: usize = 64;
pub const MAX_REASON_LEN: usize = 64;

/// A robot's diagnostics from its stats key, or None (counted) if the payload is not that.
pub fn stats_payload(run: &str, key: &str, bytes: &[u8], agents: usize, counts: &mut Counts) -> Option<AgentStats> {
    let robot = net::parse_agent_key(run, key, "stats");
    match (robot, serde_json::from_slice::<AgentStats>(bytes)) {
        (Some(_), Ok(s))
            if s.dropped.len() > MAX_STATS_REASONS || s.dropped.keys().any(|k| k.len() > MAX_REASON_LEN) =>
        {
            bump(counts, "oversized_stats");
            None
        }
        (Some(r), Ok(s)) if s.robot == r && usize::from(r) < agents => Some(s),
        (Some(_), Ok(_)) => {
            bump(counts, "forged_stats");
            None
        }
        _ => {
            bump(counts, "undecodable_stats");
            None
        }
    }
}

/// A robot lost while the run went on: `tick` is the world's tick when it was noticed, `cause`
/// one of `token` (its liveliness token vanished), `missed_deadlines` (see
/// [`super::faults`]) or `planned_kill` (the plan's SIGKILL, noticed through the token).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Lost {
    pub robot: RobotId,
    pub tick: u32,
    pub cause: &'static str,
}

/// Tick durations (publish observations to step applied), in milliseconds.
#[derive(Debug, Clone, Default, Serialize)]
pub struct TickTimes {
    pub mean: f64,
    pub p50: f64,
    pub p99: f64,
    pub max: f64,
}

impl TickTimes {
    pub fn of(millis: &[f64]) -> Self {
        if millis.is_empty() {
            return Self::default();
        }
        let mut v = millis.to_vec();
        v.sort_by(f64::total_cmp);
        let at = |q: f64| v[((v.len() - 1) as f64 * q).round() as usize];
        Self { mean: v.iter().sum::<f64>() / v.len() as f64, p50: at(0.5), p99: at(0.99), max: v[v.len() - 1] }
    }
}

/// `runtime.json`: how the distributed run went (summary.json stays identical to `marlas sim`).
#[derive(Debug, Clone, Default, Serialize)]
pub struct RuntimeReport {
    pub run: String,
    pub agents: usize,
    pub horizon: u32,
    pub ticks_done: u32,
    pub completed: bool,
    pub aborted: Option<String>,
    pub deadline_millis: u64,
    /// From opening the session to every robot ready.
    pub startup_seconds: f64,
    /// Setups sent during the startup (one per robot and connection unless a robot was slow to
    /// answer), and the size of one.
    pub setups_sent: u64,
    pub setup_bytes: u64,
    /// Robots' tokens that vanished before the start (a session dropped and reconnecting).
    pub left_before_start: u64,
    /// From the first observation to the last step.
    pub ticks_seconds: f64,
    pub ticks_per_second: f64,
    pub tick_millis: TickTimes,
    pub acts_accepted: u64,
    pub missed_actions: u64,
    pub robots_lost: Vec<Lost>,
    /// Kill entries of the failure plan, left to `marlas run` to execute.
    pub kill_entries: usize,
    /// Payloads the coordinator refused, by reason.
    pub dropped: Counts,
    /// Sum over robots of the payloads they refused, by reason.
    pub agents_dropped: Counts,
    /// Histories the robots put (one per robot and tick with a link) and their mean size.
    pub history_messages: u64,
    pub history_bytes_mean: Option<f64>,
    /// Histories handed to receivers in their `Heard` messages (one per link and tick).
    pub histories_relayed: u64,
    pub agent_vm_hwm_kib_max: Option<u64>,
    pub coordinator_vm_hwm_kib: Option<u64>,
    /// CPU time (user + system) of the coordinator process so far, in seconds (Linux `/proc`).
    pub coordinator_cpu_seconds: Option<f64>,
    pub agent_stats: BTreeMap<RobotId, AgentStats>,
}

impl RuntimeReport {
    /// Fills the fields that sum over the robots' stats.
    pub fn aggregate(&mut self) {
        self.agents_dropped.clear();
        let (mut msgs, mut bytes) = (0, 0);
        for s in self.agent_stats.values() {
            for (k, v) in &s.dropped {
                *self.agents_dropped.entry(k.clone()).or_default() += v;
            }
            msgs += s.histories_sent;
            bytes += s.history_bytes_sent;
        }
        self.history_messages = msgs;
        self.history_bytes_mean = (msgs > 0).then(|| bytes as f64 / msgs as f64);
        self.agent_vm_hwm_kib_max = self.agent_stats.values().filter_map(|s| s.vm_hwm_kib).max();
        self.coordinator_vm_hwm_kib = net::resident_kib("self").1;
        self.coordinator_cpu_seconds = net::cpu_seconds("self");
    }
}

#[cfg(test)]
#[path = "intake_props.rs"]
mod props;

#[cfg(test)]
mod tests {
    use super::*;
    use marlas_shared::protocol::encode;

    #[test]
    fn forged_garbage_and_foreign_payloads_are_counted() {
        let mut c = Counts::new();
        let key = net::act("r", 1);
        let act = |robot, action| encode(&AgentMsg::Act { robot, tick: 3, action });
        assert_eq!(
            act_payload("r", &key, &act(1, 2), 3, &mut c),
            Some(Intake::Act { robot: 1, tick: 3, action: Action::E })
        );
        assert_eq!(act_payload("r", &key, &act(2, 2), 3, &mut c), None);
        assert_eq!(act_payload("r", &key, &act(1, 9), 3, &mut c), None);
        assert_eq!(act_payload("r", &key, &[0xff, 0xff], 3, &mut c), None);
        let mut v = act(1, 2);
        v[0] = marlas_shared::protocol::PROTOCOL_VERSION as u8 + 1;
        assert_eq!(act_payload("r", &key, &v, 3, &mut c), None);
        let k9 = net::act("r", 9);
        assert_eq!(act_payload("r", &k9, &act(9, 2), 3, &mut c), None);
        assert_eq!(act_payload("r", "marlas/r/agent/x/act", &act(1, 2), 3, &mut c), None);
        for reason in ["forged_robot", "bad_action", "undecodable", "wrong_version", "unknown_robot", "foreign_key"] {
            assert_eq!(c.get(reason), Some(&1), "{reason}: {c:?}");
        }
        let s = serde_json::to_vec(&AgentStats { robot: 2, ..AgentStats::default() }).unwrap();
        assert!(stats_payload("r", &net::stats("r", 2), &s, 3, &mut c).is_some());
        assert!(stats_payload("r", &net::stats("r", 1), &s, 3, &mut c).is_none());
        assert!(stats_payload("r", &net::stats("r", 1), b"{", 3, &mut c).is_none());
    }

    #[test]
    fn oversized_stats_are_dropped() {
        let mut c = Counts::new();
        let mut s = AgentStats { robot: 1, ..AgentStats::default() };
        s.dropped = (0..100).map(|i| (format!("r{i}"), 1)).collect();
        let json = serde_json::to_vec(&s).unwrap();
        assert!(stats_payload("r", &net::stats("r", 1), &json, 3, &mut c).is_none());
        assert_eq!(c.get("oversized_stats"), Some(&1));
    }

    #[test]
    fn tick_times() {
        let t = TickTimes::of(&[3.0, 1.0, 2.0]);
        assert_eq!((t.mean, t.p50, t.max), (2.0, 2.0, 3.0));
    }
}
