//! Binaries built from different sources must not run one team: every binary carries a build id
//! (a hash of the sources that decide behaviour, `shared/build.rs`) in `--version`; `marlas run`
//! refuses children of another build before it starts anything, and the coordinator refuses a
//! robot whose Ready names another build.

use std::process::{Command, Stdio};
use std::time::Duration;

use marlas_shared::net::{self, Member};
use marlas_shared::protocol::agent_to_coordinator::AgentMsg;
use marlas_shared::protocol::encode;

use crate::support::*;

fn version(name: &str) -> String {
    let out = bin(name).arg("--version").output().unwrap();
    String::from_utf8(out.stdout).unwrap().trim().to_string()
}

#[test]
fn every_binary_names_the_same_build() {
    let ids: Vec<String> = ["marlas", "marlas-agent", "marlas-coordinator", "marlas-router"]
        .iter()
        .map(|n| {
            let v = version(n);
            assert!(v.starts_with(&format!("{n} ")), "{v}");
            v.split_once("(build ").map(|(_, id)| id.trim_end_matches(')').to_string()).unwrap_or_default()
        })
        .collect();
    assert_eq!(ids[0].len(), 16, "{ids:?}");
    assert!(ids.iter().all(|i| i == &ids[0]), "{ids:?}");
    assert_eq!(ids[0], marlas_shared::BUILD_ID);
}

/// Runs a program this test has just written. Another test's thread may fork while the copy's
/// file is still open for writing, and the child holds it open until it execs: exec then fails
/// with "Text file busy" (ETXTBSY) for a moment. Retried, at most 100 times 20 ms apart.
fn output_of_fresh_executable(cmd: &mut Command) -> std::process::Output {
    for _ in 0..100 {
        match cmd.output() {
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy => {
                std::thread::sleep(std::time::Duration::from_millis(20))
            }
            other => return other.unwrap(),
        }
    }
    panic!("{cmd:?} stayed busy (ETXTBSY) for 2 s");
}

#[test]
fn marlas_run_refuses_a_stale_agent_before_starting_anything() {
    use std::os::unix::fs::PermissionsExt;
    let dir = out_dir("stale");
    let bins = dir.join("bin");
    std::fs::create_dir_all(&bins).unwrap();
    std::fs::copy(bin_dir().join("marlas"), bins.join("marlas")).unwrap();
    let script = |name: &str, line: &str| {
        let p = bins.join(name);
        std::fs::write(&p, format!("#!/bin/sh\necho '{line}'\n")).unwrap();
        std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o755)).unwrap();
    };
    script("marlas-coordinator", &version("marlas-coordinator"));
    script("marlas-agent", "marlas-agent 0.1.0 (build 0123456789abcdef)");
    let out = output_of_fresh_executable(
        Command::new(bins.join("marlas"))
            .args(["run", "--agents", "2", "--horizon", "5"])
            .arg("--out")
            .arg(dir.join("run")),
    );
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("marlas-agent is another build") && err.contains("0123456789abcdef"), "{err}");
    assert!(!dir.join("run").join("summary.json").exists());
}

#[test]
fn the_coordinator_refuses_a_robot_of_another_build() {
    let dir = out_dir("build-ready");
    let name = run_name("build-ready");
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let mut procs = Procs(vec![
        bin("marlas-coordinator")
            .args(["--agents", "1", "--horizon", "5", "--run", &name, "--listen", &ep])
            .arg("--out")
            .arg(&dir)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    ]);
    let rt = tokio::runtime::Builder::new_multi_thread().worker_threads(1).enable_all().build().unwrap();
    rt.block_on(async {
        let session = client_session(&ep).await;
        // Robot 0 as a robot of another build: joins, gets its setup, answers Ready.
        let setup = session.declare_subscriber(net::world_to(&name, 0)).await.unwrap();
        let _token = session.liveliness().declare_token(net::alive(&name, Member::Robot(0))).await.unwrap();
        let got = tokio::time::timeout(Duration::from_secs(20), setup.recv_async()).await;
        assert!(got.is_ok(), "no setup from the coordinator");
        let ready = AgentMsg::Ready { robot: 0, build: marlas_shared::build_id() ^ 1 };
        session.put(net::act(&name, 0), encode(&ready)).await.unwrap();
        let ended = wait_for(Duration::from_secs(20), || matches!(procs.0[0].try_wait(), Ok(Some(_))));
        assert!(ended, "the coordinator went on with a robot of another build");
        let _ = tokio::time::timeout(Duration::from_secs(1), session.close()).await;
        std::mem::forget(session);
    });
    let child = procs.0.remove(0);
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("robot 0 runs marlas-agent build") && err.contains("built from different sources"), "{err}");
}
