//! The session half of [`super`]: the connection flags every binary flattens, their conversion
//! into one `zenoh::Config`, logging and the tokio runtime, and bounded close.

use std::path::PathBuf;
use std::time::Duration;

use clap::{Args, ValueEnum};

use super::{NetError, PEER_LISTEN, check_zid};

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

/// How long a link to a listener (the coordinator's router, a `marlas-router`, a peer) may take to
/// finish its handshake before it is closed (zenoh's default is 10 s). A handshake on a loaded
/// host takes milliseconds; an idle connection that never sends one is dropped after this.
pub const ACCEPT_TIMEOUT_MS: u64 = 2000;

/// How many links may be in their handshake at once on a listener before new ones are closed at
/// once (zenoh's default is 100, which 100 idle connections fill): an outsider must hold this
/// many idle connections, and open them again every [`ACCEPT_TIMEOUT_MS`], to keep robots out.
pub const ACCEPT_PENDING: usize = 4096;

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
        // A session whose handshake is refused or whose link drops is opened again by zenoh, up
        // to `connect/timeout_ms` for the first open and for as long as the process runs after
        // that: 250 ms, then doubling to at most 1 s between tries (zenoh's own: 1 s to 4 s).
        set("connect/retry", "{ period_init_ms: 250, period_max_ms: 1000, period_increase_factor: 2 }".into())?;
        if mode != Mode::Client {
            // What a listener gives a link that has not finished its handshake (docs/RUNTIME.md,
            // "Connection floods"): one of ACCEPT_PENDING slots, for at most ACCEPT_TIMEOUT_MS.
            set("transport/unicast/accept_timeout", ACCEPT_TIMEOUT_MS.to_string())?;
            set("transport/unicast/accept_pending", ACCEPT_PENDING.to_string())?;
        }
        Ok(c)
    }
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

/// Watches the liveliness tokens under `key` (with the ones already alive): `on(key, alive)`.
/// The run's tokens are [`crate::net::all_alive`]; one member's, [`crate::net::alive`].
pub async fn watch_alive(
    session: &zenoh::Session,
    key: String,
    on: impl Fn(String, bool) + Send + Sync + 'static,
) -> zenoh::Result<zenoh::pubsub::Subscriber<()>> {
    session
        .liveliness()
        .declare_subscriber(key)
        .history(true)
        .callback(move |s| on(s.key_expr().to_string(), s.kind() == zenoh::sample::SampleKind::Put))
        .await
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::net::DEFAULT_ENDPOINT;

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
        assert_eq!(r.get_json("transport/unicast/accept_timeout").unwrap(), ACCEPT_TIMEOUT_MS.to_string());
        assert_eq!(r.get_json("transport/unicast/accept_pending").unwrap(), ACCEPT_PENDING.to_string());
        assert!(c.get_json("connect/retry").unwrap().contains("\"period_max_ms\":1000"), "clients retry within 1 s");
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
}
