//! What every integration test needs: the built binaries, a fresh output folder, a free port,
//! waiting on a condition with a timeout, child processes that die with the test, and a look at
//! `/proc` for processes a run left behind.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// The folder holding the workspace's binaries: the test runs from `target/<profile>/deps/`.
pub fn bin_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the test knows its own path");
    let dir = exe.ancestors().skip(1).find(|d| d.join("marlas").is_file()).map(Path::to_path_buf);
    let dir = dir.unwrap_or_else(|| {
        panic!(
            "no marlas binary in any parent folder of {}: run `cargo build --workspace --bins` \
             before the integration tests",
            exe.display()
        )
    });
    for name in ["marlas-coordinator", "marlas-agent", "marlas-router"] {
        assert!(
            dir.join(name).is_file(),
            "{} is missing: run `cargo build --workspace --bins` before the integration tests",
            dir.join(name).display()
        );
    }
    dir
}

pub fn bin(name: &str) -> Command {
    Command::new(bin_dir().join(name))
}

/// A fresh, empty folder for one test's outputs.
pub fn out_dir(test: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marlas-it-{}-{test}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp folder");
    d
}

/// A run name no other test (or other test process) uses.
pub fn run_name(test: &str) -> String {
    format!("it-{}-{test}", std::process::id())
}

pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0").and_then(|l| l.local_addr()).expect("a free port").port()
}

/// Polls `cond` until it holds or `timeout` passes; returns whether it held.
pub fn wait_for(timeout: Duration, mut cond: impl FnMut() -> bool) -> bool {
    let until = Instant::now() + timeout;
    loop {
        if cond() {
            return true;
        }
        if Instant::now() >= until {
            return false;
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Runs a command to completion (with a timeout), asserting success; returns its output.
/// Starts `marlas run ARGS --out DIR` in the background: stdout discarded, stderr piped for the
/// test to read.
pub fn spawn_run(args: &[&str], dir: &Path) -> Child {
    bin("marlas")
        .arg("run")
        .args(args)
        .arg("--out")
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("marlas run starts")
}

pub fn run_ok(cmd: &mut Command, timeout: Duration) -> Output {
    let child = cmd.stdout(Stdio::piped()).stderr(Stdio::piped()).spawn().expect("spawn");
    let mut guard = Procs(vec![child]);
    let done = wait_for(timeout, || matches!(guard.0[0].try_wait(), Ok(Some(_))));
    assert!(done, "{cmd:?} did not finish within {timeout:?}");
    let out = guard.0.remove(0).wait_with_output().expect("output");
    assert!(out.status.success(), "{cmd:?} failed: {}\n{}", out.status, String::from_utf8_lossy(&out.stderr));
    out
}

/// Child processes killed (and reaped) when the test ends, pass or fail.
pub struct Procs(pub Vec<Child>);

impl Drop for Procs {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// Pids of live (not zombie) processes whose command line contains `needle` as one argument.
pub fn procs_with_arg(needle: &str) -> Vec<u32> {
    let mut out = Vec::new();
    let Ok(dir) = std::fs::read_dir("/proc") else {
        return out;
    };
    for e in dir.flatten() {
        let Some(pid) = e.file_name().to_str().and_then(|s| s.parse::<u32>().ok()) else {
            continue;
        };
        let Ok(cmd) = std::fs::read(e.path().join("cmdline")) else {
            continue;
        };
        if !cmd.split(|b| *b == 0).any(|a| a == needle.as_bytes()) {
            continue;
        }
        let zombie = std::fs::read_to_string(e.path().join("stat"))
            .is_ok_and(|s| s.rsplit_once(')').is_some_and(|(_, r)| r.trim_start().starts_with('Z')));
        if !zombie {
            out.push(pid);
        }
    }
    out
}

/// Asserts two output folders hold byte-identical files.
pub fn assert_same_files(a: &Path, b: &Path, files: &[&str]) {
    for f in files {
        let x = std::fs::read(a.join(f)).unwrap_or_else(|e| panic!("{}: {e}", a.join(f).display()));
        let y = std::fs::read(b.join(f)).unwrap_or_else(|e| panic!("{}: {e}", b.join(f).display()));
        assert!(x == y, "{f} differs between {} and {}", a.display(), b.display());
    }
}

pub fn json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// `marlas sim` with `flags` into `dir`.
pub fn sim(flags: &[&str], dir: &Path) {
    run_ok(bin("marlas").arg("sim").args(flags).arg("--out").arg(dir), Duration::from_secs(60));
}

/// Lines in a file so far (0 if it does not exist yet).
pub fn lines(path: &Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |s| s.lines().count())
}

/// A Zenoh client of the coordinator's router at `ep`, as a stranger (or a fake robot) on the
/// network would open one.
pub async fn client_session(ep: &str) -> zenoh::Session {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", r#""client""#).unwrap();
    c.insert_json5("connect/endpoints", &format!(r#"["{ep}"]"#)).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("connect/timeout_ms", "20000").unwrap();
    zenoh::open(c).await.expect("the coordinator's router answers")
}

/// A Zenoh client of the router at `ep` as `user` with `password` (none: no credentials), or
/// the error `open` gives within `timeout_ms`.
pub async fn session_as(ep: &str, login: Option<(&str, &str)>, timeout_ms: u64) -> zenoh::Result<zenoh::Session> {
    let mut c = zenoh::Config::default();
    c.insert_json5("mode", r#""client""#).unwrap();
    c.insert_json5("connect/endpoints", &format!(r#"["{ep}"]"#)).unwrap();
    c.insert_json5("scouting/multicast/enabled", "false").unwrap();
    c.insert_json5("connect/timeout_ms", &timeout_ms.to_string()).unwrap();
    if let Some((user, password)) = login {
        c.insert_json5("transport/auth/usrpwd/user", &format!("{user:?}")).unwrap();
        c.insert_json5("transport/auth/usrpwd/password", &format!("{password:?}")).unwrap();
    }
    zenoh::open(c).await
}

/// Counts what `session` receives on `key` (keep the subscriber alive).
pub async fn count(
    session: &zenoh::Session,
    key: String,
) -> (std::sync::Arc<std::sync::Mutex<usize>>, zenoh::pubsub::Subscriber<()>) {
    let n = std::sync::Arc::new(std::sync::Mutex::new(0));
    let c = n.clone();
    let sub = session.declare_subscriber(key).callback(move |_| *c.lock().unwrap() += 1).await.unwrap();
    (n, sub)
}

/// The liveliness tokens of run `run` that `session` sees declared (keep the subscriber alive).
pub async fn tokens_declared(
    session: &zenoh::Session,
    run: &str,
) -> (std::sync::Arc<std::sync::Mutex<Vec<String>>>, zenoh::pubsub::Subscriber<()>) {
    let tokens = std::sync::Arc::new(std::sync::Mutex::new(Vec::<String>::new()));
    let t = tokens.clone();
    let sub = marlas_shared::net::watch_alive(session, marlas_shared::net::all_alive(run), move |key, put| {
        if put {
            t.lock().unwrap().push(key);
        }
    })
    .await
    .unwrap();
    (tokens, sub)
}
