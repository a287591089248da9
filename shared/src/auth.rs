//! Who may join a run and what each member may do: per-run credentials (Zenoh `usrpwd`) and the
//! access-control rules the coordinator's router enforces.
//!
//! Credentials are `user:password` lines, the format of Zenoh's dictionary file. The users of a
//! run are `robot-<i>` (one per robot), `launcher` (`marlas run`'s own session, which reads
//! the metrics) and `watch` (`marlas watch`: read-only; `marlas run` writes its line to
//! `<out>/watch.credentials`). They reach a process through `--credentials PATH` (a file only its owner may
//! read) or the `MARLAS_CREDENTIALS` variable (its text); never on a command line, which every
//! user of the host can read in `/proc`. The coordinator holds them all (its router checks every
//! connection against them); a robot needs only its own line.
//!
//! The router's rules ([`acl_json`]) deny by default. Robot i may publish only on its own keys
//! (`agent/i/act`, `agent/i/stats`, its history `agent/i/history`), declare only its own token
//! `alive/i`, and receive only what is addressed to it (`world/i`, which carries the teammates'
//! histories the world delivers) and the run's tokens. The launcher may only receive the metrics and the
//! coordinator's token; the watcher only the metrics, the view, the robots' beliefs and the
//! coordinator's token: it may publish nothing and declare no token. The coordinator's own messages (setup, observations, stop, metrics) come
//! from the router's session, which no client can impersonate.

use std::io::Write;
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::RobotId;
use crate::net::{self, Member};

/// The variable that may carry the credentials' text instead of a file.
pub const ENV: &str = "MARLAS_CREDENTIALS";

/// The user of `marlas run`'s own session.
pub const LAUNCHER: &str = "launcher";

/// The user of `marlas watch` (read-only).
pub const WATCH: &str = "watch";

/// The user of robot `id`.
pub fn robot_user(id: RobotId) -> String {
    format!("robot-{id}")
}

/// The user of router `k` (`marlas run --routers`; router 0 is the coordinator's own, which
/// connects to nothing and so has no user).
pub fn router_user(k: usize) -> String {
    format!("router-{k}")
}

/// Whether `user` names a router of the run (`router-<k>`).
pub fn is_router_user(user: &str) -> bool {
    user.strip_prefix("router-").is_some_and(|k| !k.is_empty() && k.bytes().all(|b| b.is_ascii_digit()))
}

#[derive(Debug, Error)]
pub enum AuthError {
    #[error("credentials {origin}, line {line}: {message}")]
    Parse { origin: String, line: usize, message: String },
    #[error("cannot read credentials {path}: {source}")]
    Read { path: String, source: std::io::Error },
    #[error(
        "credentials {path} can be read by other users (mode {mode:o}): `chmod 600 {path}`, the passwords are \
         the run's only protection"
    )]
    Exposed { path: String, mode: u32 },
    #[error("credentials {origin} have no line for user '{user}'")]
    NoUser { origin: String, user: String },
    #[error("cannot write credentials {path}: {source}")]
    Write { path: String, source: std::io::Error },
    #[error("no randomness for the run's passwords: {0}")]
    Random(std::io::Error),
}

/// A run's `user:password` lines, in order.
#[derive(Clone, PartialEq, Eq)]
pub struct Credentials {
    entries: Vec<(String, String)>,
}

impl std::fmt::Debug for Credentials {
    /// Never prints a password.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_list().entries(self.entries.iter().map(|(u, _)| u)).finish()
    }
}

/// `len` random bytes from the operating system, as hex.
pub fn random_hex(len: usize) -> Result<String, AuthError> {
    use std::io::Read;
    let mut bytes = vec![0u8; len];
    std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut bytes)).map_err(AuthError::Random)?;
    Ok(bytes.iter().map(|b| format!("{b:02x}")).collect())
}

impl Credentials {
    /// Fresh credentials for a run of `agents` robots: 128 random bits per password.
    pub fn generate(agents: usize) -> Result<Self, AuthError> {
        let mut entries = vec![(LAUNCHER.to_string(), random_hex(16)?), (WATCH.to_string(), random_hex(16)?)];
        for i in 0..agents {
            entries.push((robot_user(i as RobotId), random_hex(16)?));
        }
        Ok(Self { entries })
    }

    /// These credentials plus a fresh password for routers 1..`routers` (router 0 is the
    /// coordinator's and needs none).
    pub fn with_routers(mut self, routers: usize) -> Result<Self, AuthError> {
        for k in 1..routers {
            self.entries.push((router_user(k), random_hex(16)?));
        }
        Ok(self)
    }

    /// Parses `user:password` lines (blank lines and `#` comments skipped); `origin` names the
    /// source in errors.
    pub fn parse(text: &str, origin: &str) -> Result<Self, AuthError> {
        let mut entries: Vec<(String, String)> = Vec::new();
        for (n, raw) in text.lines().enumerate() {
            let line = raw.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let err = |message: &str| AuthError::Parse { origin: origin.into(), line: n + 1, message: message.into() };
            let (user, password) = line.split_once(':').ok_or_else(|| err("expected user:password"))?;
            let (user, password) = (user.trim(), password.trim());
            if user.is_empty() || password.is_empty() {
                return Err(err("empty user or password"));
            }
            if !user.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '-' | '_' | '.')) {
                return Err(err("a user name is made of A-Z a-z 0-9 - _ ."));
            }
            if entries.iter().any(|(u, _)| u == user) {
                return Err(err(&format!("user '{user}' appears twice")));
            }
            entries.push((user.to_string(), password.to_string()));
        }
        if entries.is_empty() {
            return Err(AuthError::Parse { origin: origin.into(), line: 0, message: "no user:password line".into() });
        }
        Ok(Self { entries })
    }

    /// Reads a credentials file, refusing one that other users can read.
    pub fn load(path: &Path) -> Result<Self, AuthError> {
        use std::os::unix::fs::PermissionsExt;
        let shown = path.display().to_string();
        let meta = std::fs::metadata(path).map_err(|source| AuthError::Read { path: shown.clone(), source })?;
        let mode = meta.permissions().mode() & 0o777;
        if mode & 0o077 != 0 {
            return Err(AuthError::Exposed { path: shown, mode });
        }
        let text = std::fs::read_to_string(path).map_err(|source| AuthError::Read { path: shown.clone(), source })?;
        Self::parse(&text, &shown)
    }

    /// The credentials given to this process: `--credentials PATH`, else `$MARLAS_CREDENTIALS`,
    /// else none.
    pub fn from_process(path: Option<&Path>) -> Result<Option<Self>, AuthError> {
        if let Some(p) = path {
            return Self::load(p).map(Some);
        }
        match std::env::var(ENV) {
            Ok(text) if !text.trim().is_empty() => Self::parse(&text, &format!("${ENV}")).map(Some),
            _ => Ok(None),
        }
    }

    /// The lines of the listed users only (what one process needs).
    pub fn only(&self, users: &[&str]) -> Result<Self, AuthError> {
        let mut entries = Vec::new();
        for u in users {
            let e = self.entries.iter().find(|(x, _)| x == u);
            let e = e.ok_or_else(|| AuthError::NoUser { origin: "of this run".into(), user: u.to_string() })?;
            entries.push(e.clone());
        }
        Ok(Self { entries })
    }

    /// `user`'s password.
    pub fn password(&self, user: &str) -> Option<&str> {
        self.entries.iter().find(|(u, _)| u == user).map(|(_, p)| p.as_str())
    }

    pub fn users(&self) -> impl Iterator<Item = &str> {
        self.entries.iter().map(|(u, _)| u.as_str())
    }

    /// The text, one `user:password` line each (the Zenoh dictionary format).
    pub fn to_text(&self) -> String {
        self.entries.iter().map(|(u, p)| format!("{u}:{p}\n")).collect()
    }

    /// Writes the text to a new file only its owner can read or write (refuses to overwrite).
    pub fn write_private(&self, path: &Path) -> Result<(), AuthError> {
        use std::os::unix::fs::OpenOptionsExt;
        let err = |source| AuthError::Write { path: path.display().to_string(), source };
        let mut f = std::fs::OpenOptions::new().write(true).create_new(true).mode(0o600).open(path).map_err(err)?;
        f.write_all(self.to_text().as_bytes()).map_err(err)?;
        f.sync_all().map_err(err)
    }

    /// Sets this process's own user and password (`user` must have a line) in `config`.
    pub fn apply_user(&self, config: &mut zenoh::Config, user: &str) -> Result<(), AuthError> {
        let password =
            self.password(user).ok_or_else(|| AuthError::NoUser { origin: "given".into(), user: user.into() })?;
        set(config, "transport/auth/usrpwd/user", user)?;
        set(config, "transport/auth/usrpwd/password", password)
    }

    /// Makes `config` check every incoming connection against these credentials; the dictionary
    /// file Zenoh reads at `open` is returned and must be kept until the session is open.
    pub fn apply_dictionary(&self, config: &mut zenoh::Config) -> Result<PrivateFile, AuthError> {
        let file = PrivateFile::new(self)?;
        set(config, "transport/auth/usrpwd/dictionary_file", &file.path.display().to_string())?;
        Ok(file)
    }
}

fn set(config: &mut zenoh::Config, key: &str, value: &str) -> Result<(), AuthError> {
    let json = serde_json::to_string(value).expect("a string serialises");
    config.insert_json5(key, &json).map_err(|e| AuthError::Parse {
        origin: format!("zenoh configuration {key}"),
        line: 0,
        message: e.to_string(),
    })
}

/// A dictionary file in a fresh folder only this user can enter, removed when dropped.
pub struct PrivateFile {
    dir: PathBuf,
    path: PathBuf,
}

impl PrivateFile {
    fn new(c: &Credentials) -> Result<Self, AuthError> {
        use std::os::unix::fs::DirBuilderExt;
        let dir = std::env::temp_dir().join(format!("marlas-auth-{}-{}", std::process::id(), random_hex(8)?));
        let err = |source| AuthError::Write { path: dir.display().to_string(), source };
        std::fs::DirBuilder::new().mode(0o700).create(&dir).map_err(err)?;
        let path = dir.join("users");
        let file = Self { dir, path };
        c.write_private(&file.path)?;
        Ok(file)
    }
}

impl Drop for PrivateFile {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
        let _ = std::fs::remove_dir(&self.dir);
    }
}

/// The other routers a router of a tree trusts with the whole run (`marlas run --routers`): its
/// child routers by user name (they connect to it and authenticate), its parent by Zenoh id (it
/// connects to the parent, and `usrpwd` names only the side that connects, so the parent's link
/// carries no user here). Both may carry every message of the run, nothing outside it.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Links {
    pub child_users: Vec<String>,
    pub parent_zid: Option<String>,
}

impl Links {
    /// The child routers named in `creds` (their `router-<k>` lines) and no parent: router 0.
    pub fn children_in(creds: &Credentials) -> Self {
        let child_users = creds.users().filter(|u| is_router_user(u)).map(str::to_string).collect();
        Self { child_users, parent_zid: None }
    }
}

/// The access-control rules of run `run` with `agents` robots, as the JSON5 value of Zenoh's
/// `access_control` key (see the module documentation).
pub fn acl_json(run: &str, agents: usize) -> String {
    acl_json_linked(run, agents, &Links::default())
}

/// [`acl_json`] for a router of a tree: plus one rule letting the routers of `links` carry
/// every message of the run, both ways.
pub fn acl_json_linked(run: &str, agents: usize, links: &Links) -> String {
    let r = net::run_root(run);
    let mut rules = Vec::new();
    let mut subjects = Vec::new();
    let mut policies = Vec::new();
    let rule = |id: String, flow: &str, messages: &[&str], keys: Vec<String>| serde_json::json!({ "id": id, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": keys });
    for i in 0..agents as RobotId {
        let user = robot_user(i);
        let ids = [format!("{user}-in"), format!("{user}-out"), format!("{user}-token"), format!("{user}-watch")];
        rules.push(rule(
            ids[0].clone(),
            "ingress",
            &["put", "delete"],
            vec![net::act(run, i), net::stats(run, i), net::belief(run, i), net::history(run, i)],
        ));
        rules.push(rule(ids[1].clone(), "ingress", &["declare_subscriber"], vec![net::world_to(run, i)]));
        rules.push(rule(ids[2].clone(), "ingress", &["liveliness_token"], vec![net::alive(run, Member::Robot(i))]));
        rules.push(rule(ids[3].clone(), "egress", &["put", "delete"], vec![net::world_to(run, i)]));
        rules.push(rule(format!("{user}-see"), "egress", &["declare_subscriber"], vec![format!("{r}/agent/**")]));
        subjects.push(serde_json::json!({ "id": user, "usernames": [user] }));
        let mut all: Vec<String> = ids.to_vec();
        all.extend([format!("{user}-see"), "tokens-in".into(), "tokens-out".into()]);
        policies.push(serde_json::json!({ "rules": all, "subjects": [user] }));
    }
    let tokens = vec![net::all_alive(run)];
    rules.push(rule(
        "tokens-in".into(),
        "ingress",
        &["declare_liveliness_subscriber", "liveliness_query"],
        tokens.clone(),
    ));
    rules.push(rule("tokens-out".into(), "egress", &["liveliness_token"], tokens));
    rules.push(rule("launcher-in".into(), "ingress", &["declare_subscriber"], vec![net::metrics(run)]));
    rules.push(rule(
        "launcher-watch".into(),
        "ingress",
        &["declare_liveliness_subscriber", "liveliness_query"],
        vec![net::alive(run, Member::World)],
    ));
    rules.push(rule("launcher-out".into(), "egress", &["put"], vec![net::metrics(run)]));
    rules.push(rule("launcher-token".into(), "egress", &["liveliness_token"], vec![net::alive(run, Member::World)]));
    subjects.push(serde_json::json!({ "id": LAUNCHER, "usernames": [LAUNCHER] }));
    policies.push(serde_json::json!({
        "rules": ["launcher-in", "launcher-watch", "launcher-out", "launcher-token"],
        "subjects": [LAUNCHER],
    }));
    watch_rules(run, &mut rules, &mut subjects, &mut policies);
    link_rules(&r, links, &mut rules, &mut subjects, &mut policies);
    serde_json::json!({
        "enabled": true,
        "default_permission": "deny",
        "rules": rules,
        "subjects": subjects,
        "policies": policies,
    })
    .to_string()
}

/// The routers of `links` may carry every message under the run's root, ingress and egress.
fn link_rules(
    root: &str,
    links: &Links,
    rules: &mut Vec<serde_json::Value>,
    subjects: &mut Vec<serde_json::Value>,
    policies: &mut Vec<serde_json::Value>,
) {
    let mut ids = Vec::new();
    if !links.child_users.is_empty() {
        subjects.push(serde_json::json!({ "id": "child-routers", "usernames": links.child_users }));
        ids.push("child-routers");
    }
    if let Some(zid) = &links.parent_zid {
        subjects.push(serde_json::json!({ "id": "parent-router", "zids": [zid] }));
        ids.push("parent-router");
    }
    if ids.is_empty() {
        return;
    }
    let every = [
        "put",
        "delete",
        "declare_subscriber",
        "query",
        "declare_queryable",
        "reply",
        "liveliness_token",
        "declare_liveliness_subscriber",
        "liveliness_query",
    ];
    rules.push(serde_json::json!({
        "id": "routers-carry-the-run",
        "permission": "allow",
        "flows": ["ingress", "egress"],
        "messages": every,
        "key_exprs": [format!("{root}/**")],
    }));
    policies.push(serde_json::json!({ "rules": ["routers-carry-the-run"], "subjects": ids }));
}

/// The watcher's rules: subscribe to the metrics, the view and the beliefs, and to the
/// coordinator's token; no put, delete, token or query of its own is allowed (deny by default).
fn watch_rules(
    run: &str,
    rules: &mut Vec<serde_json::Value>,
    subjects: &mut Vec<serde_json::Value>,
    policies: &mut Vec<serde_json::Value>,
) {
    let streams = vec![net::metrics(run), net::view(run), net::all_beliefs(run)];
    let world = vec![net::alive(run, Member::World)];
    let rule = |id: &str, flow: &str, messages: &[&str], keys: &[String]| serde_json::json!({ "id": id, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": keys });
    rules.push(rule("watch-in", "ingress", &["declare_subscriber"], &streams));
    rules.push(rule("watch-alive", "ingress", &["declare_liveliness_subscriber", "liveliness_query"], &world));
    rules.push(rule("watch-out", "egress", &["put"], &streams));
    rules.push(rule("watch-token", "egress", &["liveliness_token"], &world));
    subjects.push(serde_json::json!({ "id": WATCH, "usernames": [WATCH] }));
    policies.push(serde_json::json!({
        "rules": ["watch-in", "watch-alive", "watch-out", "watch-token"],
        "subjects": [WATCH],
    }));
}

/// Turns on the router's access control for run `run` of `agents` robots.
pub fn apply_acl(config: &mut zenoh::Config, run: &str, agents: usize) -> Result<(), AuthError> {
    apply_acl_linked(config, run, agents, &Links::default())
}

/// [`apply_acl`] for a router of a tree ([`acl_json_linked`]).
pub fn apply_acl_linked(config: &mut zenoh::Config, run: &str, agents: usize, links: &Links) -> Result<(), AuthError> {
    config.insert_json5("access_control", &acl_json_linked(run, agents, links)).map_err(|e| AuthError::Parse {
        origin: "zenoh configuration access_control".into(),
        line: 0,
        message: e.to_string(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn generated_credentials_round_trip_and_hide_passwords() {
        let c = Credentials::generate(3).unwrap();
        assert_eq!(c.users().collect::<Vec<_>>(), ["launcher", "watch", "robot-0", "robot-1", "robot-2"]);
        assert_eq!(c.password("robot-1").unwrap().len(), 32);
        assert_ne!(c.password("robot-1"), c.password("robot-2"));
        assert_eq!(Credentials::parse(&c.to_text(), "t").unwrap(), c);
        assert!(!format!("{c:?}").contains(c.password("robot-0").unwrap()));
        let one = c.only(&["robot-2"]).unwrap();
        assert_eq!(one.users().collect::<Vec<_>>(), ["robot-2"]);
        assert!(c.only(&["robot-9"]).is_err());
    }

    #[test]
    fn bad_lines_are_refused_with_their_line_number() {
        for (text, line) in [("a:b\nnocolon\n", 2), ("a:\n", 1), (":b\n", 1), ("a:b\na:c\n", 2), ("a b:c\n", 1)] {
            match Credentials::parse(text, "f") {
                Err(AuthError::Parse { line: l, .. }) => assert_eq!(l, line, "{text:?}"),
                other => panic!("{text:?}: {other:?}"),
            }
        }
        assert!(Credentials::parse("# only a comment\n", "f").is_err());
    }

    #[test]
    fn a_file_others_can_read_is_refused_and_a_private_one_is_read() {
        use std::os::unix::fs::PermissionsExt;
        let dir = std::env::temp_dir().join(format!("marlas-auth-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let c = Credentials::generate(1).unwrap();
        let p = dir.join("users");
        c.write_private(&p).unwrap();
        assert_eq!(std::fs::metadata(&p).unwrap().permissions().mode() & 0o777, 0o600);
        assert_eq!(Credentials::load(&p).unwrap(), c);
        assert!(c.write_private(&p).is_err(), "never overwrites");
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o644)).unwrap();
        assert!(matches!(Credentials::load(&p), Err(AuthError::Exposed { .. })));
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn the_rules_are_a_valid_zenoh_configuration() {
        let mut config = zenoh::Config::default();
        apply_acl(&mut config, "r1", 3).unwrap();
        let acl = config.get_json("access_control").unwrap();
        assert!(acl.contains("marlas/r1/agent/2/act") && acl.contains("robot-2"), "{acl}");
        let c = Credentials::generate(2).unwrap();
        let file = c.apply_dictionary(&mut config).unwrap();
        assert!(file.path.is_file());
        c.apply_user(&mut config, "robot-1").unwrap();
        let path = file.path.clone();
        drop(file);
        assert!(!path.exists(), "removed when dropped");
    }

    #[test]
    fn routers_of_a_tree_get_the_run_and_nothing_else() {
        let c = Credentials::generate(2).unwrap().with_routers(3).unwrap();
        assert_eq!(c.users().filter(|u| is_router_user(u)).collect::<Vec<_>>(), ["router-1", "router-2"]);
        assert!(!is_router_user("router-") && !is_router_user("robot-1") && !is_router_user("router-x"));
        let links = Links { parent_zid: Some("a1b2".into()), ..Links::children_in(&c) };
        let mut config = zenoh::Config::default();
        apply_acl_linked(&mut config, "r1", 2, &links).unwrap();
        let acl = config.get_json("access_control").unwrap();
        assert!(acl.contains("routers-carry-the-run") && acl.contains("marlas/r1/**"), "{acl}");
        assert!(acl.contains("router-2") && acl.contains("a1b2"), "{acl}");
        assert!(!acl_json("r1", 2).contains("routers-carry-the-run"), "no routers, no rule");
    }
}
