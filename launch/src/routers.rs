//! `marlas run --routers K`: the run's Zenoh network as a tree of K routers on loopback. Router 0
//! is the coordinator's own session; router k (1 <= k < K) is a `marlas-router` process that
//! connects to its parent, router (k-1)/2, and listens on a port of its own. Robot i connects
//! to router i mod K, so robots are spread round-robin and the coordinator shares router 0 with
//! robots 0, K, 2K, ...
//!
//! Every router gets the run's access rules and only the credentials it needs: its own line (to
//! authenticate to its parent) and the lines of the robots and child routers that connect to it.
//! Routers know their parent by Zenoh id (`--parent-zid`), which this module draws at random per
//! run. A router that dies takes its robots (and its subtree) off the run: the coordinator sees
//! their tokens vanish and marks them failed; this launcher reports it and the others finish.

use std::io::BufRead;
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, bail};

use marlas_shared::{RobotId, auth};

/// The most routers a run may have.
pub const MAX_ROUTERS: usize = 64;

/// The parent of router `k` (k >= 1) in the tree.
pub fn parent(k: usize) -> usize {
    (k - 1) / 2
}

/// The router robot `robot` connects to, of `routers`.
pub fn router_of(robot: usize, routers: usize) -> usize {
    robot % routers.max(1)
}

/// The robots behind router `k` of `routers` (its own and its subtree's).
pub fn robots_behind(k: usize, routers: usize, agents: usize) -> Vec<usize> {
    let under = |mut r: usize| loop {
        if r == k {
            return true;
        }
        if r == 0 {
            return false;
        }
        r = parent(r);
    };
    (0..agents).filter(|&i| under(router_of(i, routers))).collect()
}

/// Where each router listens and who it is.
#[derive(Debug, Clone)]
pub struct Tree {
    /// `tcp/127.0.0.1:<port>` of router k; entry 0 is the coordinator's.
    pub endpoints: Vec<String>,
    /// Zenoh id of router k (hex).
    pub zids: Vec<String>,
}

impl Tree {
    /// A tree of `routers` routers whose root listens on `root`; the others get free ports.
    pub fn new(root: String, routers: usize, free_port: impl Fn() -> Result<u16>) -> Result<Self> {
        let mut endpoints = vec![root];
        let mut zids = Vec::with_capacity(routers);
        for k in 0..routers {
            if k > 0 {
                endpoints.push(format!("tcp/127.0.0.1:{}", free_port()?));
            }
            // Zenoh refuses an id with a leading zero digit (it parses the id as a number).
            let mut zid = auth::random_hex(16)?;
            if zid.starts_with('0') {
                zid.replace_range(0..1, "1");
            }
            zids.push(zid);
        }
        Ok(Self { endpoints, zids })
    }

    pub fn len(&self) -> usize {
        self.endpoints.len()
    }

    pub fn is_empty(&self) -> bool {
        self.endpoints.is_empty()
    }

    /// The endpoint robot `robot` connects to.
    pub fn endpoint_of(&self, robot: usize) -> &str {
        &self.endpoints[router_of(robot, self.len())]
    }
}

/// The credentials router `k` needs: its own line, its robots' and its child routers'.
fn router_credentials(c: &auth::Credentials, k: usize, routers: usize, agents: usize) -> Result<auth::Credentials> {
    let mut users = vec![auth::router_user(k)];
    users.extend((0..agents).filter(|&i| router_of(i, routers) == k).map(|i| auth::robot_user(i as RobotId)));
    users.extend((1..routers).filter(|&c| parent(c) == k).map(auth::router_user));
    Ok(c.only(&users.iter().map(String::as_str).collect::<Vec<_>>())?)
}

/// The router processes of a run; whatever still runs when this is dropped is killed and reaped.
pub struct Routers {
    procs: Vec<Option<Child>>,
    /// Keeps each router's standard input open: it exits when this closes.
    stdins: Vec<Option<ChildStdin>>,
    agents: usize,
}

impl Routers {
    /// No routers besides the coordinator's.
    pub fn none() -> Self {
        Self { procs: Vec::new(), stdins: Vec::new(), agents: 0 }
    }

    /// Starts routers 1..K of `tree` in order (a parent before its children) and waits for each
    /// to be linked to its parent and listening.
    pub fn start(
        bin: &Path,
        tree: &Tree,
        run: &str,
        agents: usize,
        creds: Option<&auth::Credentials>,
        lease_ms: u64,
    ) -> Result<Self> {
        let mut me = Self { procs: vec![None], stdins: vec![None], agents };
        for k in 1..tree.len() {
            let mut cmd = Command::new(bin);
            cmd.args(["--run", run, "--agents", &agents.to_string(), "--listen", &tree.endpoints[k]])
                .args(["--connect", &tree.endpoints[parent(k)], "--zid", &tree.zids[k]])
                .args(["--parent-zid", &tree.zids[parent(k)], "--exit-on-stdin-eof"])
                .args(["--lease-ms", &lease_ms.to_string()])
                .stdin(Stdio::piped())
                .stdout(Stdio::piped());
            match creds {
                Some(c) => {
                    cmd.args(["--user", &auth::router_user(k)]);
                    cmd.env(auth::ENV, router_credentials(c, k, tree.len(), agents)?.to_text());
                }
                None => {
                    cmd.env_remove(auth::ENV);
                }
            }
            let mut child = cmd.spawn().with_context(|| format!("cannot start {}", bin.display()))?;
            me.stdins.push(child.stdin.take());
            let stdout = child.stdout.take().context("router stdout")?;
            me.procs.push(Some(child));
            me.wait_listening(k, stdout)?;
        }
        Ok(me)
    }

    fn wait_listening(&mut self, k: usize, stdout: std::process::ChildStdout) -> Result<()> {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::BufReader::new(stdout).lines().map_while(Result::ok) {
                if line.starts_with("listening on ") && tx.send(()).is_err() {
                    break;
                }
            }
        });
        let until = Instant::now() + Duration::from_secs(40);
        loop {
            if rx.recv_timeout(Duration::from_millis(50)).is_ok() {
                return Ok(());
            }
            if let Some(st) = self.procs[k].as_mut().and_then(|c| c.try_wait().ok().flatten()) {
                bail!("router {k} exited ({st}) before listening");
            }
            if Instant::now() >= until {
                bail!("router {k} was not linked to its parent and listening within 40 s");
            }
        }
    }

    /// Reaps routers that exited and reports each once: the robots behind it are lost (the
    /// world marks them failed as their tokens vanish); the run goes on.
    pub fn reap(&mut self, ticks_done: u32) {
        let n = self.procs.len();
        for k in 1..n {
            let Some(st) = self.procs[k].as_mut().and_then(|c| c.try_wait().ok().flatten()) else {
                continue;
            };
            self.procs[k] = None;
            eprintln!(
                "marlas run: router {k} exited ({st}) near tick {ticks_done}; robots {:?} behind it are lost",
                robots_behind(k, n, self.agents)
            );
        }
    }

    /// Closes the routers' standard input and kills and reaps whatever is left.
    pub fn stop_all(&mut self) {
        self.stdins.iter_mut().for_each(|s| *s = None);
        for c in self.procs.iter_mut().rev() {
            if let Some(mut child) = c.take() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

impl Drop for Routers {
    fn drop(&mut self) {
        self.stop_all();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tree_spreads_robots_round_robin() {
        assert_eq!((1..7).map(parent).collect::<Vec<_>>(), [0, 0, 1, 1, 2, 2]);
        assert_eq!((0..7).map(|i| router_of(i, 3)).collect::<Vec<_>>(), [0, 1, 2, 0, 1, 2, 0]);
        assert_eq!(robots_behind(2, 3, 7), [2, 5]);
        // Router 1's subtree of 5 routers holds routers 1, 3 and 4.
        assert_eq!(robots_behind(1, 5, 10), [1, 3, 4, 6, 8, 9]);
        assert_eq!(router_of(4, 1), 0);
    }

    #[test]
    fn each_router_holds_only_the_lines_it_needs() {
        let c = auth::Credentials::generate(6).unwrap().with_routers(4).unwrap();
        let r1 = router_credentials(&c, 1, 4, 6).unwrap();
        assert_eq!(r1.users().collect::<Vec<_>>(), ["router-1", "robot-1", "robot-5", "router-3"]);
        let r3 = router_credentials(&c, 3, 4, 6).unwrap();
        assert_eq!(r3.users().collect::<Vec<_>>(), ["router-3", "robot-3"]);
    }
}
