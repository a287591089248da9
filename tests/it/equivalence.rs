//! `marlas run` (N robot processes and a coordinator over Zenoh) against `marlas sim` (one
//! process): for the same flags the trajectories, summary and tick log are byte-identical.

use std::time::Duration;

use crate::support::*;

const FILES: &[&str] = &["trajectories.csv", "summary.json", "ticks.jsonl", "spec.toml"];

fn equivalent(test: &str, flags: &[&str], extra_run_flags: &[&str]) {
    let dir = out_dir(test);
    let (s, r) = (dir.join("sim"), dir.join("run"));
    sim(flags, &s);
    let name = run_name(test);
    run_ok(
        bin("marlas").arg("run").args(flags).args(extra_run_flags).args(["--name", &name]).arg("--out").arg(&r),
        Duration::from_secs(120),
    );
    assert_same_files(&s, &r, FILES);
    let rt = json(&r.join("runtime.json"));
    assert_eq!(rt["completed"], true);
    assert_eq!(rt["missed_actions"], 0);
    assert!(
        wait_for(Duration::from_secs(3), || procs_with_arg(&name).is_empty()),
        "processes of run {name} left behind"
    );
}

#[test]
fn two_robots_200_ticks() {
    equivalent("eq2", &["--agents", "2", "--horizon", "200"], &[]);
}

#[test]
fn two_robots_with_comm_failure() {
    equivalent("eq2c", &["--agents", "2", "--horizon", "60", "--comm-fail-at", "20"], &[]);
}

#[test]
fn five_robots() {
    equivalent("eq5", &["--agents", "5", "--horizon", "60", "--seed", "4"], &[]);
}

#[test]
fn five_robots_with_comm_failure() {
    equivalent("eq5c", &["--agents", "5", "--horizon", "60", "--comm-fail-at", "20"], &[]);
}

#[test]
fn robots_in_peer_mode_with_explicit_endpoints() {
    equivalent(
        "eqpeer",
        &["--agents", "3", "--horizon", "40", "--start", "corner"],
        &["--agent-mode", "peer", "--insecure"],
    );
}

#[test]
fn a_plan_stop_is_the_same_in_both() {
    equivalent("eqstop", &["--agents", "3", "--horizon", "40", "--fail", "1@10", "--global-comm"], &[]);
}

#[test]
fn the_lookahead_planner_with_a_non_default_depth() {
    equivalent(
        "eqlook",
        &[
            "--agents",
            "3",
            "--horizon",
            "40",
            "--controller",
            "lookahead",
            "--set",
            "lookahead.depth=2",
            "--start",
            "corner",
        ],
        &[],
    );
}

#[test]
fn robots_spread_over_three_routers() {
    // Robots 0, 3, 6 on the coordinator's router, 1 and 4 on router 1, 2 and 5 on router 2: from
    // the corner every history crosses routers, with every router enforcing the run's rules.
    equivalent("eqrouters", &["--agents", "7", "--horizon", "80", "--start", "corner"], &["--routers", "3"]);
}

#[test]
fn the_split_deployment_rule_from_a_shared_corner() {
    equivalent("eqsplit", &["--agents", "4", "--horizon", "40", "--start", "corner"], &[]);
}

#[test]
fn the_papers_rules_on_a_policy_that_records_none() {
    // A format-1 policy file (no recorded rules) runs under the rules asked for, here the paper's.
    let dir = std::env::temp_dir().join(format!("marlas-eqpaper-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let shipped = std::fs::read(concat!(env!("CARGO_MANIFEST_DIR"), "/../agent/policies/marlas.bin")).unwrap();
    let (_, network) = marlas_shared::policy_file::split(&shipped, "marlas.bin").unwrap();
    let mut v1 = marlas_shared::policy_file::MAGIC.to_vec();
    v1.extend_from_slice(&1u16.to_le_bytes());
    v1.extend_from_slice(network);
    let old = dir.join("v1.bin");
    std::fs::write(&old, v1).unwrap();
    let old = old.display().to_string();
    equivalent("eqpaper", &["--agents", "3", "--horizon", "40", "--rules", "paper", "--policy", &old], &[]);
}
