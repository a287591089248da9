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

#[test]
fn planted_symlinks_in_the_output_folder_leave_their_targets_untouched() {
    let dir = out_dir("links");
    let (out, targets) = (dir.join("out"), dir.join("targets"));
    std::fs::create_dir_all(&out).unwrap();
    std::fs::create_dir_all(&targets).unwrap();
    let names = [".marlas.lock", ".outputs", "ticks.jsonl", "summary.json", "runtime.json", "trajectories.csv"];
    let names = [&names[..], &["run.png", "spec.toml", "watch.credentials"]].concat();
    for n in &names {
        std::fs::write(targets.join(n), "mine").unwrap();
        std::os::unix::fs::symlink(targets.join(n), out.join(n)).unwrap();
    }
    let ep = format!("tcp/127.0.0.1:{}", free_port());
    let name = run_name("links");
    let coordinator = ["--run", &name, "--agents", "2", "--horizon", "10", "--listen", &ep];
    let attempts: [(&str, Vec<&str>); 3] = [
        ("marlas", vec!["run", "--agents", "2", "--horizon", "10"]),
        ("marlas", vec!["sim", "--agents", "2", "--horizon", "10"]),
        ("marlas-coordinator", coordinator.to_vec()),
    ];
    for (binary, args) in attempts {
        let err = fails(bin(binary).args(&args).arg("--out").arg(&out), Duration::from_secs(30));
        assert!(err.contains("holds a symbolic link"), "{binary} {args:?}: {err}");
    }
    for n in &names {
        assert_eq!(std::fs::read_to_string(targets.join(n)).unwrap(), "mine", "{n} was written through");
        assert!(std::fs::symlink_metadata(out.join(n)).unwrap().file_type().is_symlink(), "{n} stays as it was");
    }
    assert!(procs_with_arg(&name).is_empty());
}

#[test]
fn the_launcher_exits_within_2_s_of_a_coordinator_that_dies_before_it_listens() {
    let dir = out_dir("busyport");
    let busy = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let port = busy.local_addr().unwrap().port().to_string();
    let name = run_name("busyport");
    let child = bin("marlas")
        .args(["run", "--agents", "2", "--horizon", "10", "--port", &port, "--name", &name])
        .arg("--out")
        .arg(&dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut guard = Procs(vec![child]);
    let launcher = guard.0[0].id();
    let coordinator = || procs_with_arg(&name).into_iter().find(|&p| p != launcher);
    let mut seen = false;
    // Until the coordinator has come and gone (or the launcher is gone too: then it took no time).
    let died = wait_for(Duration::from_secs(30), || {
        seen |= coordinator().is_some();
        (seen && coordinator().is_none()) || matches!(guard.0[0].try_wait(), Ok(Some(_)))
    });
    assert!(died, "the coordinator did not start and die");
    let t = Instant::now();
    assert!(wait_for(Duration::from_secs(10), || matches!(guard.0[0].try_wait(), Ok(Some(_)))));
    let after = t.elapsed();
    let out = guard.0.remove(0).wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("before listening"), "{err}");
    eprintln!("the launcher exited {after:?} after its coordinator");
    assert!(after < Duration::from_secs(2), "{after:?}: {err}");
    drop(busy);
}
