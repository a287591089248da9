//! `marlas experiment all --quick --distributed`: every experiment runs in-process, then its first
//! seed of every brain method and setting runs again as real processes over Zenoh through
//! `marlas run`, and each must agree with the in-process trial.

use std::time::Duration;

use crate::support::*;

#[test]
fn every_experiment_agrees_when_run_as_processes() {
    let dir = out_dir("expdist");
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data");
    run_ok(
        bin("marlas")
            .args(["experiment", "all", "--quick", "--trials", "1", "--distributed", "--distributed-trials", "1"])
            .args(["--data-dir", data])
            .arg("--out")
            .arg(&dir),
        Duration::from_secs(600),
    );
    // Brain methods x settings of each quick experiment (the oracle has no processes).
    let expected = [
        ("compare", 8 * 4),
        ("team-size", 6 * 2),
        ("radius", 2 * 3),
        ("comm-failure", 4),
        ("robot-failure", 3 * 2),
        ("online", 2 * 2),
    ];
    let report = std::fs::read_to_string(dir.join("REPORT.md")).unwrap();
    for (name, n) in expected {
        let csv = std::fs::read_to_string(dir.join(name).join("distributed.csv")).unwrap();
        let rows: Vec<&str> = csv.lines().skip(1).collect();
        assert_eq!(rows.len(), n, "{name}: {csv}");
        for r in &rows {
            assert!(r.ends_with(",true"), "{name}: {r}");
            // The distributed run wrote its own outputs, and its reward is a real number.
            let f: Vec<&str> = r.split(',').collect();
            assert!(f[4].parse::<f64>().unwrap().is_finite(), "{r}");
        }
        let md = std::fs::read_to_string(dir.join(name).join("distributed.md")).unwrap();
        assert!(md.contains(&format!("{n} of {n} trials")), "{name}: {md}");
        assert!(report.contains(&format!("# {name} --distributed")), "REPORT.md lacks {name}");
        let runs = std::fs::read_dir(dir.join(name).join("runs")).unwrap().count();
        assert!(runs >= n, "{name}: {runs} run folders for {n} runs");
    }
}
