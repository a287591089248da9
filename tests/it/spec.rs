//! Run specs: every run writes `spec.toml`, and `marlas sim --spec` of it re-runs the result
//! exactly; flags typed after `--spec` override it.

use crate::support::*;

const FILES: &[&str] = &["trajectories.csv", "summary.json", "ticks.jsonl", "spec.toml"];

#[test]
fn a_runs_spec_toml_re_runs_it_exactly() {
    let dir = out_dir("spec-rerun");
    let plan = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/plans/robot-failure.toml");
    let flags = [
        "--field",
        "cshape",
        "--agents",
        "3",
        "--horizon",
        "60",
        "--start",
        "corner",
        "--seed",
        "5",
        "--controller",
        "lookahead",
        "--set",
        "lookahead.depth=2",
        "--comm-fail-at",
        "30",
    ];
    let (a, b, c) = (dir.join("a"), dir.join("b"), dir.join("c"));
    let mut with_plan: Vec<&str> = flags.to_vec();
    let plan_arg = plan.display().to_string();
    with_plan.extend(["--failures", &plan_arg]);
    sim(&with_plan, &a);
    let spec = std::fs::read_to_string(a.join("spec.toml")).unwrap();
    assert!(spec.contains("controller = \"lookahead\"") && spec.contains("[plan]"), "{spec}");
    assert!(!spec.contains("failures ="), "the plan file is inlined: {spec}");
    let spec_path = a.join("spec.toml").display().to_string();
    sim(&["--spec", &spec_path], &b);
    assert_same_files(&a, &b, FILES);
    // A flag typed after the spec wins; the rest of the spec stays.
    sim(&["--spec", &spec_path, "--seed", "6"], &c);
    let s = json(&c.join("summary.json"));
    assert_eq!(s["controller"], "lookahead");
    let spec_c = std::fs::read_to_string(c.join("spec.toml")).unwrap();
    assert!(spec_c.contains("seed = 6") && spec_c.contains("agents = 3"), "{spec_c}");
    assert_ne!(std::fs::read(a.join("trajectories.csv")).unwrap(), std::fs::read(c.join("trajectories.csv")).unwrap());
    // summary.json embeds the same resolved spec, and re-runs the result on its own.
    let embedded = &json(&a.join("summary.json"))["spec"];
    assert_eq!(embedded["controller"], "lookahead");
    assert_eq!(embedded["seed"], 5);
    assert_eq!(embedded["plan"]["robot_failure"].as_array().map(Vec::len), Some(2), "{embedded}");
    let d = dir.join("d");
    sim(&["--spec", &a.join("summary.json").display().to_string()], &d);
    assert_same_files(&a, &d, FILES);
}
