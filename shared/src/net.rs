//! The runtime's network vocabulary: every Zenoh key expression (one named function each, all
//! under `marlas/<run>/`, so two runs on one host never hear each other), the connection flags
//! every binary flattens, their conversion into one `zenoh::Config`, and the diagnostic counters
//! the processes report. The lockstep messages themselves live in [`crate::protocol`].
//!
//! Key layout (`<run>` is a single key chunk, checked by [`check_run_name`]):
//!
//! | key                               | payload                 | from -> to              |
//! |-----------------------------------|-------------------------|-------------------------|
//! | `marlas/<run>/world/<id>`         | `WorldMsg` (postcard)   | coordinator -> robot id |
//! | `marlas/<run>/agent/<id>/act`     | `AgentMsg` (postcard)   | robot id -> coordinator |
//! | `marlas/<run>/agent/<to>/history/<from>` | `HistoryMsg` (postcard) | teammate `from` -> `to` |
//! | `marlas/<run>/agent/<id>/stats`   | [`AgentStats`] (JSON)   | robot id -> coordinator |
//! | `marlas/<run>/alive/<id>`         | liveliness token        | robot id                |
//! | `marlas/<run>/alive/world`        | liveliness token        | coordinator             |
//! | `marlas/<run>/metrics`            | `TickRecord` (JSON)     | coordinator -> anyone   |
//! | `marlas/<run>/view`               | `ViewFrame` (postcard)  | coordinator -> watchers |
//! | `marlas/<run>/agent/<id>/belief`  | `BeliefFrame` (postcard), with `--debug-beliefs` | robot id -> watchers |

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, ValueEnum};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::RobotId;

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

/// `marlas/<run>/agent/<to>/history/<from>`: robot `from`'s history for robot `to`; a sender
/// puts its history on such a key for each teammate the world linked it with this tick. The
/// sender's id in the key lets the router's access control keep robot `from` the only one to
/// publish there (see [`crate::auth`]), and the receiver drops a payload naming another sender.
pub fn history(run: &str, to: RobotId, from: RobotId) -> String {
    format!("{ROOT}/{run}/agent/{to}/history/{from}")
}

/// `marlas/<run>/agent/<to>/history/*`: every history addressed to robot `to`.
pub fn history_to_me(run: &str, to: RobotId) -> String {
    format!("{ROOT}/{run}/agent/{to}/history/*")
}

/// `(to, from)` of a key `marlas/<run>/agent/<to>/history/<from>` (None for any other key).
pub fn parse_history_key(run: &str, key: &str) -> Option<(RobotId, RobotId)> {
    let rest = key.strip_prefix(&run_root(run))?.strip_prefix("/agent/")?;
    let (to, rest) = rest.split_once('/')?;
    let from = rest.strip_prefix("history/")?;
    Some((parse_id(to)?, parse_id(from)?))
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

/// How a process joins the Zenoh network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Connects to a router (or a peer) and routes nothing itself.
    Client,
    /// Talks to other peers directly and to routers.
    Peer,
    /// Routes for clients and peers; the coordinator's default.
    Router,
}

impl Mode {
    fn as_str(self) -> &'static str {
        match self {
            Mode::Client => "client",
            Mode::Peer => "peer",
            Mode::Router => "router",
        }
    }
}

/// The connection flags, flattened into every binary that opens a session.
#[derive(Debug, Clone, Args)]
pub struct ConnectArgs {
    /// Session mode (default: router for the coordinator, client for robots)
    #[arg(long, value_enum)]
    pub mode: Option<Mode>,
    /// Endpoint to connect to, repeatable (robots default to tcp/127.0.0.1:7447)
    #[arg(long = "connect", value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Endpoint to listen on, repeatable (the coordinator defaults to tcp/127.0.0.1:7447)
    #[arg(long = "listen", value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// Turn multicast scouting on (it is off: endpoints are given explicitly)
    #[arg(long, conflicts_with = "no_multicast_scouting")]
    pub multicast_scouting: bool,
    /// Accepted for familiarity with the zenoh examples; multicast scouting is off already
    #[arg(long, hide = true)]
    pub no_multicast_scouting: bool,
    /// A zenoh JSON5 configuration file applied first; the flags above override it
    #[arg(long, value_name = "PATH")]
    pub zenoh_config: Option<PathBuf>,
    /// Link lease in milliseconds: a frozen process is declared gone after about this long
    #[arg(long, default_value_t = 1000)]
    pub lease_ms: u64,
    /// The run's credentials, `user:password` lines, in a file only its owner can read (default:
    /// the MARLAS_CREDENTIALS variable's text; none: no authentication). See docs/RUNTIME.md
    #[arg(long, value_name = "PATH")]
    pub credentials: Option<PathBuf>,
    /// This process's Zenoh id, 1 to 32 hex digits (default: random). A router of a tree
    /// (`marlas run --routers`) recognises its parent by it
    #[arg(long, value_name = "HEX")]
    pub zid: Option<String>,
}

impl Default for ConnectArgs {
    /// The same values as the flags' defaults.
    fn default() -> Self {
        Self {
            mode: None,
            connect: Vec::new(),
            listen: Vec::new(),
            multicast_scouting: false,
            no_multicast_scouting: false,
            zenoh_config: None,
            lease_ms: 1000,
            credentials: None,
            zid: None,
        }
    }
}

/// What a binary supplies when the flags leave something out.
#[derive(Debug, Clone, Copy)]
pub struct Defaults {
    pub mode: Mode,
    /// Used for `connect` in client and peer mode, for `listen` in router mode, when the
    /// corresponding list is empty.
    pub endpoint: &'static str,
    /// How long a client keeps trying to reach its router before `open` fails.
    pub connect_timeout: Duration,
}

impl ConnectArgs {
    /// The one place flags become a `zenoh::Config`.
    pub fn zenoh_config(&self, defaults: Defaults) -> Result<zenoh::Config, NetError> {
        let mut c = match &self.zenoh_config {
            Some(p) => zenoh::Config::from_file(p)
                .map_err(|e| NetError::ConfigFile { path: p.display().to_string(), message: e.to_string() })?,
            None => zenoh::Config::default(),
        };
        let mode = self.mode.unwrap_or(defaults.mode);
        let mut set = |key: &str, value: String| {
            c.insert_json5(key, &value).map_err(|e| NetError::Config {
                key: key.to_string(),
                value: value.clone(),
                message: e.to_string(),
            })
        };
        set("mode", json_str(mode.as_str()))?;
        if let Some(zid) = &self.zid {
            check_zid(zid)?;
            set("id", json_str(zid))?;
        }
        let mut connect = self.connect.clone();
        let mut listen = self.listen.clone();
        match mode {
            Mode::Router if listen.is_empty() => listen.push(defaults.endpoint.into()),
            Mode::Client | Mode::Peer if connect.is_empty() => connect.push(defaults.endpoint.into()),
            _ => {}
        }
        // A peer accepts its teammates' connections: on loopback only, unless told otherwise
        // (zenoh's default is every interface).
        if mode == Mode::Peer && listen.is_empty() {
            listen.push(PEER_LISTEN.into());
        }
        if mode == Mode::Peer {
            // Two peers that learn of each other by gossip both dial by default ("always"); the
            // crossing handshakes can each be refused (`close (reason INVALID)` on the OpenSyn) and
            // leave the pair unlinked until the startup deadline (seen in 2 of 4 runs of
            // tests/it/equivalence.rs on an idle machine). Only the peer with the greater id dials.
            set(
                "scouting/gossip/autoconnect_strategy",
                r#"{ peer: { to_router: "always", to_peer: "greater-zid" } }"#.into(),
            )?;
        }
        if !connect.is_empty() {
            set("connect/endpoints", json_list(&connect))?;
        }
        if !listen.is_empty() {
            set("listen/endpoints", json_list(&listen))?;
        }
        set("scouting/multicast/enabled", self.multicast_scouting.to_string())?;
        // A router waits `scouting/delay` (500 ms) before `open` returns unless this is 0.
        set("scouting/delay", "0".into())?;
        // Four keep-alives per lease: a frozen peer is noticed after about one lease.
        set("transport/link/tx/lease", self.lease_ms.max(100).to_string())?;
        set("transport/link/tx/keep_alive", "4".into())?;
        if mode != Mode::Router {
            let ms = defaults.connect_timeout.as_millis().min(i64::MAX as u128);
            set("connect/timeout_ms", ms.to_string())?;
        }
        Ok(c)
    }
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

fn json_str(s: &str) -> String {
    serde_json::to_string(s).expect("a string serialises")
}

fn json_list(items: &[String]) -> String {
    serde_json::to_string(items).expect("strings serialise")
}

/// Closes a session within `within`, then forgets it: zenoh issue #2675 can make `close` (and
/// dropping the last `Session`, which closes) block for about 10 s, and a process that is asked
/// to stop must stop.
pub async fn close_bounded(session: zenoh::Session, within: Duration) {
    if tokio::time::timeout(within, session.close()).await.is_err() {
        tracing::warn!(millis = within.as_millis() as u64, "zenoh close timed out; exiting anyway");
    }
    std::mem::forget(session);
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
    /// Ticks decided without every linked teammate's history (deadline or a teammate gone).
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

/// The one logging set-up of every binary: `tracing` to standard error, filtered by `RUST_LOG`.
pub fn init_tracing() {
    tracing_subscriber::fmt()
        .with_env_filter(tracing_subscriber::EnvFilter::from_default_env())
        .with_writer(std::io::stderr)
        .init();
}

/// The tokio runtime every process runs Zenoh on. `zenoh::open` panics on a current-thread
/// runtime (docs ZENOH.md); one worker is enough for one robot, the coordinator or the launcher.
pub fn zenoh_runtime() -> std::io::Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build()
}

/// Watches every liveliness token of the run (with the ones already alive): `on(key, alive)`.
pub async fn watch_alive(
    session: &zenoh::Session,
    run: &str,
    on: impl Fn(String, bool) + Send + Sync + 'static,
) -> zenoh::Result<zenoh::pubsub::Subscriber<()>> {
    session
        .liveliness()
        .declare_subscriber(all_alive(run))
        .history(true)
        .callback(move |s| on(s.key_expr().to_string(), s.kind() == zenoh::sample::SampleKind::Put))
        .await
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
        assert_eq!(history("r1", 0, 2), "marlas/r1/agent/0/history/2");
        assert_eq!(parse_history_key("r1", &history("r1", 0, 2)), Some((0, 2)));
        assert_eq!(parse_history_key("r1", "marlas/r1/agent/0/history"), None);
        assert_eq!(parse_history_key("r1", "marlas/r1/agent/0/history/02"), None);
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
    fn flags_become_a_config() {
        let d = Defaults { mode: Mode::Client, endpoint: DEFAULT_ENDPOINT, connect_timeout: Duration::from_secs(5) };
        let c = ConnectArgs::default().zenoh_config(d).unwrap();
        assert_eq!(c.get_json("mode").unwrap(), r#""client""#);
        assert!(c.get_json("connect/endpoints").unwrap().contains("7447"));
        assert_eq!(c.get_json("scouting/multicast/enabled").unwrap(), "false");
        assert_eq!(c.get_json("transport/link/tx/lease").unwrap(), "1000");
        let r = ConnectArgs {
            mode: Some(Mode::Router),
            listen: vec!["tcp/127.0.0.1:9999".into()],
            ..ConnectArgs::default()
        }
        .zenoh_config(d)
        .unwrap();
        assert!(r.get_json("listen/endpoints").unwrap().contains("9999"));
        assert_eq!(r.get_json("scouting/delay").unwrap(), "0");
        let p = ConnectArgs { mode: Some(Mode::Peer), ..ConnectArgs::default() }.zenoh_config(d).unwrap();
        assert_eq!(p.get_json("listen/endpoints").unwrap(), r#"["tcp/127.0.0.1:0"]"#, "peers listen on loopback");
        let strategy = p.get_json("scouting/gossip/autoconnect_strategy").unwrap();
        assert!(
            strategy.contains("greater-zid") && strategy.contains("always"),
            "one peer of a pair dials: {strategy}"
        );
        let z = ConnectArgs { zid: Some("a1b2c3".into()), ..ConnectArgs::default() }.zenoh_config(d).unwrap();
        assert_eq!(z.get_json("id").unwrap(), r#""a1b2c3""#);
        for bad in ["", "0", "xyz", "A1", &"1".repeat(33)] {
            let a = ConnectArgs { zid: Some(bad.into()), ..ConnectArgs::default() };
            assert!(a.zenoh_config(d).is_err(), "{bad}");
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
