//! `marlas evaluate --validation`: a policy's score on the validation fields only, per seed in
//! `validation.csv`, for the method `--validation-method` names; and a bad method is refused.

use std::time::Duration;

use crate::support::*;

/// The per-seed scores `marlas evaluate --validation basic --trials 2` writes for `method`.
fn scores(method: &str, dir: &std::path::Path) -> Vec<f64> {
    let out = run_ok(
        bin("marlas")
            .args(["evaluate", "--validation", "basic", "--trials", "2", "--validation-method", method])
            .arg("--out")
            .arg(dir),
        Duration::from_secs(300),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains(&format!("(Basic, {method}, stall guard off, act ")), "{stdout}");
    assert!(stdout.contains("over 2 seeds:"), "{stdout}");
    assert!(stdout.contains("geometric mean over the settings:"), "{stdout}");
    let csv = std::fs::read_to_string(dir.join("validation.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("seed,score,geometric"));
    let rows: Vec<(f64, f64)> = lines
        .map(|l| {
            let v: Vec<f64> = l.split(',').skip(1).map(|x| x.parse::<f64>().unwrap()).collect();
            (v[0], v[1])
        })
        .collect();
    // A geometric mean of positive scores is positive and at most their arithmetic mean.
    assert!(rows.iter().all(|&(a, g)| g > 0.0 && g <= a + 1e-9), "{rows:?}");
    // Basic is one group (the N = 5 mixtures), so its per-seed mean is the overall one.
    let groups = std::fs::read_to_string(dir.join("validation_groups.csv")).unwrap();
    let mut lines = groups.lines();
    assert_eq!(lines.next(), Some("group,seed,score"));
    let group: Vec<f64> = lines.map(|l| l.rsplit(',').next().unwrap().parse::<f64>().unwrap()).collect();
    assert_eq!(group, rows.iter().map(|r| r.0).collect::<Vec<_>>());
    rows.into_iter().map(|r| r.0).collect()
}

#[test]
fn validation_scores_the_method_it_is_given() {
    let dir = out_dir("validation");
    let marlas = scores("marlas", &dir.join("marlas"));
    // --against: the shipped network against a copy of itself differs by nothing on any seed.
    let copy = dir.join("copy.bin");
    std::fs::copy(concat!(env!("CARGO_MANIFEST_DIR"), "/../agent/policies/marlas.bin"), &copy).unwrap();
    let out = run_ok(
        bin("marlas")
            .args(["evaluate", "--validation", "basic", "--trials", "2", "--against"])
            .arg(&copy)
            .arg("--out")
            .arg(dir.join("against")),
        Duration::from_secs(300),
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("score: +0.0000 ± 0.0000 (better on 0/2)"), "{stdout}");
    assert!(stdout.contains("geometric mean ratio 1.0000"), "{stdout}");
    let blind = scores("marlas-blind", &dir.join("blind"));
    assert_eq!((marlas.len(), blind.len()), (2, 2));
    assert!(marlas.iter().chain(&blind).all(|s| s.is_finite() && *s > 0.0), "{marlas:?} {blind:?}");
    // The same network without its teammate inputs decides otherwise on these seeds.
    assert_ne!(marlas, blind, "marlas-blind scored as marlas");
    // Without the decision-time search: the network alone, another score.
    let alone = scores("marlas-nosearch", &dir.join("nosearch"));
    assert_ne!(marlas, alone, "marlas-nosearch scored as marlas");
    let bad =
        bin("marlas").args(["evaluate", "--validation", "basic", "--validation-method", "nobody"]).output().unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("nobody") && err.contains("--validation-method"), "{err}");
    // A planner is scored on the same settings but has no policy file to compare, and the
    // method means nothing without --validation.
    let greedy = bin("marlas")
        .args(["evaluate", "--validation", "basic", "--validation-method", "greedy", "--against", "x.bin"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&greedy.stderr);
    assert!(!greedy.status.success() && err.contains("--against compares two policy files"), "{err}");
    let alone = bin("marlas").args(["evaluate", "--validation-method", "marlas-blind"]).output().unwrap();
    let err = String::from_utf8_lossy(&alone.stderr);
    assert!(!alone.status.success() && err.contains("--validation"), "{err}");
}
