//! Smoke test of the experiment command: a quick run of a cheap experiment writes every file, with
//! one row per trial, and `all`'s report links what exists.

use super::*;

fn args(name: &str, out: &Path) -> ExperimentArgs {
    ExperimentArgs {
        name: name.to_string(),
        trials: 2,
        out: out.to_path_buf(),
        quick: true,
        data_dir: PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data")),
        policy: None,
        independent_policy: None,
        distributed: false,
    }
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marlas-exp-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

#[test]
fn quick_robot_failure_writes_every_file() {
    let out = tmp("rf");
    run(&args("robot-failure", &out)).unwrap();
    for f in ["results.csv", "table.md", "curves.csv", "robot_failure_team.png", "robot_failure_survivor.png"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap();
    // 3 methods x 2 settings x 2 trials, plus the header.
    assert_eq!(csv.lines().count(), 1 + 3 * 2 * 2);
    let table = std::fs::read_to_string(out.join("table.md")).unwrap();
    assert!(table.contains("| robots 1+2 fail | darp | 2 |"), "{table}");
    // Failed robots show in every failure row, and no trial beats its bound.
    for line in csv.lines().skip(1) {
        let f: Vec<&str> = line.split(',').collect();
        assert_eq!(f[16], if f[1] == "no failure" { "0" } else { "2" }, "{line}");
        assert!(f[7].parse::<f64>().unwrap() <= 1.0, "{line}");
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn unknown_names_and_distributed_are_refused_clearly() {
    let out = tmp("bad");
    let e = run(&args("nope", &out)).unwrap_err().to_string();
    assert!(e.contains("unknown experiment 'nope'"), "{e}");
    let mut a = args("radius", &out);
    a.distributed = true;
    assert!(run(&a).unwrap_err().to_string().contains("not available yet"));
}
