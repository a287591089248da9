//! One writer per output folder, and no stale results: a second run on a folder in use fails
//! at once, a failed rerun leaves `runtime.json` saying why and none of the old results, and
//! settings over the memory limit are refused before the folder is touched.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::support::*;

/// Runs a command that must fail within `timeout`; returns its standard error.
fn fails(cmd: &mut Command, timeout: Duration) -> String {
    let child = cmd.stdout(Stdio::null()).stderr(Stdio::piped()).spawn().expect("spawn");
    let mut guard = Procs(vec![child]);
    assert!(wait_for(timeout, || matches!(guard.0[0].try_wait(), Ok(Some(_)))), "{cmd:?} still running");
    let out = guard.0.remove(0).wait_with_output().unwrap();
    assert!(!out.status.success(), "{cmd:?} succeeded");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

#[test]
fn a_second_run_on_a_folder_in_use_fails_at_once() {
    let dir = out_dir("twowriters");
    let name = run_name("twowriters");
    let first = bin("marlas")
        .args(["run", "--agents", "2", "--horizon", "1000000", "--name", &name])
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let mut guard = Procs(vec![first]);
    let ticks = dir.join("ticks.jsonl");
    assert!(wait_for(Duration::from_secs(30), || lines(&ticks) >= 5), "the first run did not get going");
    let t0 = Instant::now();
    let sim = fails(bin("marlas").args(["sim", "--horizon", "20"]).arg("--out").arg(&dir), Duration::from_secs(20));
    assert!(sim.contains("is in use by another run"), "{sim}");
    let run = fails(bin("marlas").args(["run", "--horizon", "20"]).arg("--out").arg(&dir), Duration::from_secs(20));
    assert!(run.contains("is in use by another run"), "{run}");
    eprintln!("both refused within {:?}", t0.elapsed());
    // The first run's log was never interleaved with another's.
    let pid = guard.0[0].id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    assert!(wait_for(Duration::from_secs(10), || matches!(guard.0[0].try_wait(), Ok(Some(_)))));
    let text = std::fs::read_to_string(&ticks).unwrap();
    for (k, line) in text.lines().enumerate() {
        let rec: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("line {k}: {e}"));
        assert_eq!(rec["tick"], k as u64);
    }
    assert!(wait_for(Duration::from_secs(5), || procs_with_arg(&name).is_empty()));
}

#[test]
fn a_failed_rerun_leaves_runtime_json_and_no_old_results() {
    let dir = out_dir("rerun");
    sim(&["--agents", "2", "--horizon", "30"], &dir);
    for f in ["summary.json", "run.png", "trajectories.csv", "ticks.jsonl"] {
        assert!(dir.join(f).is_file(), "{f}");
    }
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let err = fails(
        bin("marlas-coordinator")
            .args(["--run", &run_name("rerun"), "--agents", "2", "--startup-timeout-ms", "300", "--listen", &ep])
            .arg("--out")
            .arg(&dir),
        Duration::from_secs(20),
    );
    assert!(err.contains("not ready"), "{err}");
    for f in ["summary.json", "run.png", "trajectories.csv"] {
        assert!(!dir.join(f).exists(), "{f} of the earlier run is still there");
    }
    let rt = json(&dir.join("runtime.json"));
    assert_eq!(rt["completed"], false);
    assert!(rt["aborted"].as_str().unwrap().contains("not ready"), "{rt}");
}

#[test]
fn settings_over_the_memory_limit_are_refused_before_the_folder_is_touched() {
    let dir = out_dir("toobig");
    sim(&["--agents", "2", "--horizon", "10"], &dir);
    let err = fails(
        bin("marlas").args(["sim", "--size", "3000x3000", "--max-memory", "4G"]).arg("--out").arg(&dir),
        Duration::from_secs(20),
    );
    assert!(err.contains("more than --max-memory 4.00 GiB") && err.contains("--size"), "{err}");
    assert!(dir.join("summary.json").is_file(), "a refused run leaves the folder as it was");
}
