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
    assert!(stdout.contains(&format!("(Basic, {method}, network alone")), "{stdout}");
    assert!(stdout.contains("over 2 seeds:"), "{stdout}");
    let csv = std::fs::read_to_string(dir.join("validation.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("seed,score"));
    lines.map(|l| l.split(',').nth(1).unwrap().parse::<f64>().unwrap()).collect()
}

#[test]
fn validation_scores_the_method_it_is_given() {
    let dir = out_dir("validation");
    let marlas = scores("marlas", &dir.join("marlas"));
    let blind = scores("marlas-blind", &dir.join("blind"));
    assert_eq!((marlas.len(), blind.len()), (2, 2));
    assert!(marlas.iter().chain(&blind).all(|s| s.is_finite() && *s > 0.0), "{marlas:?} {blind:?}");
    // The same network without its teammate inputs decides otherwise on these seeds.
    assert_ne!(marlas, blind, "marlas-blind scored as marlas");
    let bad =
        bin("marlas").args(["evaluate", "--validation", "basic", "--validation-method", "nobody"]).output().unwrap();
    assert!(!bad.status.success());
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(err.contains("nobody") && err.contains("--validation-method"), "{err}");
    // A planner has no validation score, and the method means nothing without --validation.
    let greedy =
        bin("marlas").args(["evaluate", "--validation", "basic", "--validation-method", "greedy"]).output().unwrap();
    let err = String::from_utf8_lossy(&greedy.stderr);
    assert!(!greedy.status.success() && err.contains("only the learned methods"), "{err}");
    let alone = bin("marlas").args(["evaluate", "--validation-method", "marlas-blind"]).output().unwrap();
    let err = String::from_utf8_lossy(&alone.stderr);
    assert!(!alone.status.success() && err.contains("--validation"), "{err}");
}
