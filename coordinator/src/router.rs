//! `marlas-router`: one more Zenoh router of a run's tree (`marlas run --routers K`, or one per
//! host in a real deployment). It holds no model state; it routes. Router 0 is the coordinator's
//! own session; every other router connects to its parent (`--connect`) and accepts its robots
//! and child routers (`--listen`).
//!
//! With credentials (`--credentials PATH` or `$MARLAS_CREDENTIALS`) it authenticates to its parent
//! as `--user` (a `router-<k>` line), admits only the users of its dictionary (its robots and its
//! child routers), and enforces the run's access rules for its own clients exactly as the
//! coordinator's router does ([`marlas_shared::auth::acl_json_linked`]): robot i only on its own
//! keys. Its child routers (by user) and its parent (by Zenoh id, `--parent-zid`: `usrpwd` names
//! only the side that connects) may carry every message of the run.

use std::future::Future;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};
use clap::Args;

use marlas_shared::auth;
use marlas_shared::net::{self, ConnectArgs, Defaults, Mode};

/// `marlas-router`'s flags.
#[derive(Debug, Clone, Args)]
pub struct RouterArgs {
    /// The run's name: the access rules are for the keys under marlas/<run>/
    #[arg(long)]
    pub run: String,
    /// Robots in the run (the access rules name each one)
    #[arg(long)]
    pub agents: usize,
    /// This router's user towards its parent (a line of the credentials, e.g. router-1)
    #[arg(long)]
    pub user: Option<String>,
    /// The parent router's Zenoh id: the link to it may carry every message of the run
    #[arg(long, value_name = "HEX")]
    pub parent_zid: Option<String>,
    /// How long to wait for the parent router (given by --connect) before giving up
    #[arg(long, default_value_t = 30_000)]
    pub startup_timeout_ms: u64,
    /// Exit when standard input closes (the launcher holds the other end)
    #[arg(long, hide = true)]
    pub exit_on_stdin_eof: bool,
    #[command(flatten)]
    pub net: ConnectArgs,
}

/// The router's Zenoh configuration: router mode, gossip off (the tree is given by the
/// endpoints, a router must not link to others it hears of), credentials and access rules.
/// The returned dictionary file must live until the session is open.
pub fn config(args: &RouterArgs) -> Result<(zenoh::Config, Option<auth::PrivateFile>)> {
    net::check_run_name(&args.run)?;
    if args.net.mode.is_some_and(|m| m != Mode::Router) {
        bail!("marlas-router runs in router mode only (drop --mode)");
    }
    let mut c = args.net.zenoh_config(Defaults {
        mode: Mode::Router,
        endpoint: net::DEFAULT_ENDPOINT,
        connect_timeout: Duration::from_millis(args.startup_timeout_ms),
    })?;
    c.insert_json5("scouting/gossip/enabled", "false").map_err(|e| anyhow::anyhow!("zenoh configuration: {e}"))?;
    if let Some(zid) = &args.parent_zid {
        net::check_zid(zid)?;
    }
    let Some(creds) = auth::Credentials::from_process(args.net.credentials.as_deref())? else {
        tracing::warn!(run = args.run, "no credentials: this router admits anyone and forwards everything");
        return Ok((c, None));
    };
    if let Some(user) = &args.user {
        creds.apply_user(&mut c, user)?;
    }
    let mut links = auth::Links::children_in(&creds);
    links.child_users.retain(|u| Some(u) != args.user.as_ref());
    links.parent_zid = args.parent_zid.clone();
    auth::apply_acl_linked(&mut c, &args.run, args.agents, &links)?;
    let dictionary = creds.apply_dictionary(&mut c)?;
    Ok((c, Some(dictionary)))
}

/// Opens the router, waits until its parent (if any) is linked, prints `listening on ...` and
/// routes until `shutdown` resolves; returns the reason.
pub async fn serve(args: RouterArgs, shutdown: impl Future<Output = String>) -> Result<String> {
    let (config, dictionary) = config(&args)?;
    let session = zenoh::open(config).await.map_err(|e| anyhow::anyhow!("cannot open the zenoh router: {e}"))?;
    drop(dictionary);
    tokio::pin!(shutdown);
    if !args.net.connect.is_empty() {
        let until = Instant::now() + Duration::from_millis(args.startup_timeout_ms);
        loop {
            if session.info().routers_zid().await.next().is_some() {
                break;
            }
            if Instant::now() >= until {
                net::close_bounded(session, Duration::from_millis(500)).await;
                bail!(
                    "no parent router reachable at {} within {} ms (wrong endpoint, or credentials it refuses)",
                    args.net.connect.join(","),
                    args.startup_timeout_ms
                );
            }
            tokio::select! {
                why = &mut shutdown => return Ok(why),
                _ = tokio::time::sleep(Duration::from_millis(20)) => {}
            }
        }
    }
    let listen = if args.net.listen.is_empty() { net::DEFAULT_ENDPOINT.to_string() } else { args.net.listen.join(",") };
    {
        use std::io::Write;
        println!("listening on {listen}");
        std::io::stdout().flush().context("stdout")?;
    }
    let why = shutdown.await;
    net::close_bounded(session, Duration::from_millis(500)).await;
    Ok(why)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        r: RouterArgs,
    }

    #[test]
    fn a_router_is_a_router_without_gossip() {
        let a = Cli::parse_from(["x", "--run", "r", "--agents", "3", "--connect", "tcp/127.0.0.1:1", "--zid", "ab"]).r;
        // The case without credentials: skipped if the test runs with some in its environment.
        if std::env::var_os(auth::ENV).is_some() {
            return;
        }
        let (c, dict) = config(&a).unwrap();
        assert!(dict.is_none());
        assert_eq!(c.get_json("mode").unwrap(), r#""router""#);
        assert_eq!(c.get_json("scouting/gossip/enabled").unwrap(), "false");
        let bad = Cli::parse_from(["x", "--run", "r", "--agents", "3", "--mode", "client"]).r;
        assert!(config(&bad).is_err());
        let bad = Cli::parse_from(["x", "--run", "r", "--agents", "3", "--parent-zid", "zz"]).r;
        assert!(config(&bad).is_err());
    }
}
