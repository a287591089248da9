//! The runtime's network vocabulary: every Zenoh key expression (one named function each, all
//! under `marlas/<run>/`, so two runs on one host never hear each other) and the diagnostic
//! counters the processes report; with the `net` feature also the connection flags every binary
//! flattens, their conversion into one `zenoh::Config` and the session helpers (module `session`).
//! The lockstep messages themselves live in [`crate::protocol`]. Everything outside `session`
//! is plain data, so the sans-IO cores of the robot and the world use it without a network stack.
//!
//! Key layout (`<run>` is a single key chunk, checked by [`check_run_name`]):
//!
//! | key                               | payload                 | from -> to              |
//! |-----------------------------------|-------------------------|-------------------------|
//! | `marlas/<run>/world/<id>`         | `WorldMsg` (postcard)   | coordinator -> robot id |
//! | `marlas/<run>/agent/<id>/act`     | `AgentMsg` (postcard)   | robot id -> coordinator |
//! | `marlas/<run>/agent/<id>/history` | `HistoryMsg` (postcard) | robot id -> coordinator, which delivers it to the linked teammates in their `WorldMsg::Heard` |
//! | `marlas/<run>/agent/<id>/stats`   | [`AgentStats`] (JSON)   | robot id -> coordinator |
//! | `marlas/<run>/alive/<id>`         | liveliness token        | robot id                |
//! | `marlas/<run>/alive/world`        | liveliness token        | coordinator             |
//! | `marlas/<run>/metrics`            | `TickRecord` (JSON)     | coordinator -> anyone   |
//! | `marlas/<run>/view`               | `ViewFrame` (postcard)  | coordinator -> watchers |
//! | `marlas/<run>/agent/<id>/belief`  | `BeliefFrame` (postcard), with `--debug-beliefs` | robot id -> watchers |

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::RobotId;

#[cfg(feature = "net")]
pub mod session;
#[cfg(feature = "net")]
pub use session::{ConnectArgs, Defaults, Mode, close_bounded, init_tracing, watch_alive, zenoh_runtime};

/// The first chunk of every key.
pub const ROOT: &str = "marlas";

/// The chunk that names the coordinator in liveliness keys (robots are named by their id).
pub const WORLD: &str = "world";

/// The endpoint the coordinator listens on, and robots connect to, when none is given.
pub const DEFAULT_ENDPOINT: &str = "tcp/127.0.0.1:7447";

/// Where a peer-mode robot listens when `--listen` is not given.
pub const PEER_LISTEN: &str = "tcp/127.0.0.1:0";

/// Why the network layer cannot start.
#[derive(Debug, Error)]
pub enum NetError {
    #[error("run name '{0}' is not usable in a key: use 1 to 64 characters from A-Z a-z 0-9 _ - .")]
    RunName(String),
    #[error("zenoh configuration {key} = {value}: {message}")]
    Config { key: String, value: String, message: String },
    #[error("cannot read zenoh configuration {path}: {message}")]
    ConfigFile { path: String, message: String },
}

/// Refuses run names that would change the key layout (`/`, wildcards, `$`, `?`, `#`, spaces).
pub fn check_run_name(run: &str) -> Result<(), NetError> {
    let ok = !run.is_empty()
        && run.len() <= 64
        && run.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
        && run != "."
        && run != "..";
    if ok { Ok(()) } else { Err(NetError::RunName(run.to_string())) }
}

/// `marlas/<run>`: the namespace of one run.
pub fn run_root(run: &str) -> String {
    format!("{ROOT}/{run}")
}

/// `marlas/<run>/world/<id>`: the coordinator's `WorldMsg`s (setup, observations, stop) for
/// robot `id`.
pub fn world_to(run: &str, id: RobotId) -> String {
    format!("{ROOT}/{run}/world/{id}")
}

/// `marlas/<run>/agent/<id>/act`: robot `id`'s `AgentMsg`s (ready, actions) to the coordinator.
pub fn act(run: &str, id: RobotId) -> String {
    format!("{ROOT}/{run}/agent/{id}/act")
}

/// `marlas/<run>/agent/*/act`: what the coordinator subscribes to.
pub fn all_acts(run: &str) -> String {
    format!("{ROOT}/{run}/agent/*/act")
}

/// `marlas/<run>/agent/<id>/history`: robot `id`'s history, put once a tick for the world,
/// which hands it to the teammates it links the robot with (`WorldMsg::Heard` on their world
/// keys). Only robot `id` may publish there and only the coordinator may subscribe (see
/// [`crate::auth`]); the coordinator drops a payload naming another sender.
pub fn history(run: &str, from: RobotId) -> String {
    format!("{ROOT}/{run}/agent/{from}/history")
}

/// `marlas/<run>/agent/*/history`: what the coordinator subscribes to.
pub fn all_histories(run: &str) -> String {
    format!("{ROOT}/{run}/agent/*/history")
}

/// `marlas/<run>/agent/<id>/stats`: robot `id`'s [`AgentStats`], sent once as it stops.
pub fn stats(run: &str, id: RobotId) -> String {
    format!("{ROOT}/{run}/agent/{id}/stats")
}

/// `marlas/<run>/agent/*/stats`: what the coordinator subscribes to for diagnostics.
pub fn all_stats(run: &str) -> String {
    format!("{ROOT}/{run}/agent/*/stats")
}

/// `marlas/<run>/alive/<member>`: a liveliness token; `<member>` is a robot id or `world`.
pub fn alive(run: &str, member: Member) -> String {
    match member {
        Member::World => format!("{ROOT}/{run}/alive/{WORLD}"),
        Member::Robot(id) => format!("{ROOT}/{run}/alive/{id}"),
    }
}

/// `marlas/<run>/alive/*`: every member's liveliness token.
pub fn all_alive(run: &str) -> String {
    format!("{ROOT}/{run}/alive/*")
}

/// `marlas/<run>/metrics`: each tick's `TickRecord` as JSON, for any Zenoh client to watch.
pub fn metrics(run: &str) -> String {
    format!("{ROOT}/{run}/metrics")
}

/// `marlas/<run>/view`: each tick's [`crate::view::ViewFrame`], for `marlas watch`.
pub fn view(run: &str) -> String {
    format!("{ROOT}/{run}/view")
}

/// `marlas/<run>/agent/<id>/belief`: robot `id`'s [`crate::view::BeliefFrame`]s (opt-in).
pub fn belief(run: &str, id: RobotId) -> String {
    format!("{ROOT}/{run}/agent/{id}/belief")
}

/// `marlas/<run>/agent/*/belief`: every robot's beliefs.
pub fn all_beliefs(run: &str) -> String {
    format!("{ROOT}/{run}/agent/*/belief")
}

/// A participant of a run, as named in liveliness keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Member {
    World,
    Robot(RobotId),
}

/// The member named by a key `marlas/<run>/alive/<member>` (None for any other key).
pub fn parse_alive(run: &str, key: &str) -> Option<Member> {
    let rest = key.strip_prefix(&run_root(run))?.strip_prefix("/alive/")?;
    if rest == WORLD {
        return Some(Member::World);
    }
    parse_id(rest).map(Member::Robot)
}

/// The robot id of a key `marlas/<run>/agent/<id>/<leaf>` (None for any other key).
pub fn parse_agent_key(run: &str, key: &str, leaf: &str) -> Option<RobotId> {
    let rest = key.strip_prefix(&run_root(run))?.strip_prefix("/agent/")?;
    let (id, tail) = rest.split_once('/')?;
    if tail != leaf {
        return None;
    }
    parse_id(id)
}

/// Only canonical decimal ids: `007` or `+7` would be a second key for the same robot.
fn parse_id(s: &str) -> Option<RobotId> {
    let id: RobotId = s.parse().ok()?;
    (id.to_string() == s).then_some(id)
}

/// A Zenoh id as the configuration takes it: 1 to 32 lower-case hex digits, no leading zero
/// (zenoh 1.10 refuses "Leading 0s", which also rules out all zeros).
pub fn check_zid(zid: &str) -> Result<(), NetError> {
    let hex =
        !zid.is_empty() && zid.len() <= 32 && zid.bytes().all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b));
    if hex && !zid.starts_with('0') {
        return Ok(());
    }
    Err(NetError::Config {
        key: "id".into(),
        value: zid.into(),
        message: "a zenoh id is 1 to 32 lower-case hex digits, not starting with 0".into(),
    })
}

/// Counters by reason, in a defined order (they go into `runtime.json`).
pub type Counts = BTreeMap<String, u64>;

/// Adds one to `counts[reason]`.
pub fn bump(counts: &mut Counts, reason: &str) {
    *counts.entry(reason.to_string()).or_default() += 1;
}

/// The counter name of a payload that did not decode.
pub fn decode_reason(e: &crate::protocol::DecodeError) -> &'static str {
    match e {
        crate::protocol::DecodeError::Version { .. } => "wrong_version",
        _ => "undecodable",
    }
}

/// What a robot process reports about itself as it stops (diagnostics, not lockstep protocol).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct AgentStats {
    pub robot: RobotId,
    pub ticks_decided: u64,
    pub histories_sent: u64,
    pub history_bytes_sent: u64,
    pub histories_accepted: u64,
    /// Ticks decided without every linked teammate's history (one lost or late).
    pub histories_missing: u64,
    /// Payloads refused, by reason.
    pub dropped: Counts,
    /// Resident memory now and at its peak, in KiB (Linux `/proc/self/status`).
    pub vm_rss_kib: Option<u64>,
    pub vm_hwm_kib: Option<u64>,
}

/// `VmRSS` and `VmHWM` of process `pid` (`self` for this one), in KiB, where `/proc` has them.
pub fn resident_kib(pid: &str) -> (Option<u64>, Option<u64>) {
    let Ok(text) = std::fs::read_to_string(format!("/proc/{pid}/status")) else {
        return (None, None);
    };
    let field = |name: &str| {
        text.lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
    };
    (field("VmRSS:"), field("VmHWM:"))
}

/// User + system CPU time of process `pid` (`self` for this one), in seconds, from
/// `/proc/<pid>/stat` (fields 14 and 15, in clock ticks of 1/100 s, Linux's USER_HZ).
pub fn cpu_seconds(pid: &str) -> Option<f64> {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    let rest = stat.rsplit_once(')')?.1;
    let fields: Vec<&str> = rest.split_whitespace().collect();
    // `rest` starts at field 3 (state): utime is field 14, stime field 15.
    let utime: u64 = fields.get(11)?.parse().ok()?;
    let stime: u64 = fields.get(12)?.parse().ok()?;
    Some((utime + stime) as f64 / 100.0)
}

#[cfg(test)]
mod tests {
    use super::check_zid;

    /// zenoh 1.10 parses an id as a number and refuses a leading zero (a random id starts with
    /// one 1 time in 16: that made the router-kill test fail now and then).
    #[test]
    fn zenoh_ids_with_a_leading_zero_are_refused_before_zenoh_sees_them() {
        assert!(check_zid("1f").is_ok() && check_zid("abc0").is_ok());
        for bad in ["032032edfba23dacc0e74f085d4132cc", "0", "", "ABC", "xyz"] {
            assert!(check_zid(bad).is_err(), "{bad}");
        }
    }

    use super::*;

    #[test]
    fn keys_are_namespaced_and_parse_back() {
        assert_eq!(world_to("r1", 3), "marlas/r1/world/3");
        assert_eq!(act("r1", 3), "marlas/r1/agent/3/act");
        assert_eq!(history("r1", 2), "marlas/r1/agent/2/history");
        assert_eq!(parse_agent_key("r1", &history("r1", 2), "history"), Some(2));
        assert_eq!(parse_agent_key("r1", "marlas/r1/agent/0/history/1", "history"), None);
        assert_eq!(parse_agent_key("r1", "marlas/r1/agent/02/history", "history"), None);
        assert_eq!(alive("r1", Member::World), "marlas/r1/alive/world");
        assert_eq!(metrics("r1"), "marlas/r1/metrics");
        assert_eq!(parse_alive("r1", &alive("r1", Member::Robot(7))), Some(Member::Robot(7)));
        assert_eq!(parse_alive("r1", "marlas/r1/alive/world"), Some(Member::World));
        assert_eq!(parse_alive("r2", "marlas/r1/alive/7"), None);
        assert_eq!(parse_alive("r1", "marlas/r1/alive/07"), None);
        assert_eq!(parse_agent_key("r1", &act("r1", 12), "act"), Some(12));
        assert_eq!(parse_agent_key("r1", &act("r1", 12), "stats"), None);
        assert_eq!(parse_agent_key("r", &act("r1", 12), "act"), None);
    }

    #[test]
    fn run_names_that_change_the_layout_are_refused() {
        check_run_name("exp-3_a.b").unwrap();
        for bad in ["", "a/b", "*", "a**", "x$y", "a b", "..", &"x".repeat(65)] {
            assert!(check_run_name(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn proc_status_is_read() {
        let (rss, hwm) = resident_kib("self");
        if std::path::Path::new("/proc/self/status").exists() {
            assert!(rss.unwrap() > 0 && hwm.unwrap() >= rss.unwrap());
            assert!(cpu_seconds("self").unwrap() >= 0.0);
        }
    }
}
