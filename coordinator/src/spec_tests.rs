use clap::{CommandFactory, FromArgMatches, Parser};

use super::*;
use crate::scenario::Scenario;

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    run: RunArgs,
    #[arg(long, value_enum, default_value_t = ControllerKind::Marlas)]
    controller: ControllerKind,
    #[arg(long)]
    policy: Option<PathBuf>,
}

/// Parses a command line and resolves its spec as `marlas sim` does.
fn resolve(argv: &[&str]) -> Result<RunSpec, SpecError> {
    let m = Cli::command().get_matches_from(std::iter::once("x").chain(argv.iter().copied()));
    let mut cli = Cli::from_arg_matches(&m).unwrap();
    cli.run.typed = Typed::from_matches(&m);
    RunSpec::resolve(&cli.run, cli.controller, cli.policy.as_deref())
}

fn dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marlas-spec-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn every_flag_survives_a_round_trip_through_toml() {
    let d = dir("round");
    let plan = d.join("plan.toml");
    std::fs::write(&plan, "[[robot_failure]]\nrobot = 1\ntick = 9\nkind = \"kill\"\n").unwrap();
    let spec = resolve(&[
        "--field=cshape",
        "--field-seed=11",
        "--size=17x23",
        "--agents=4",
        "--horizon=77",
        "--radius=6.5",
        "--set=sense_radius=0.1",
        "--history=12",
        "--start=corner",
        "--seed=9",
        "--set=false_positive=0.0001",
        "--set=false_negative=0.3",
        "--set=avoid_radius=1.5",
        "--set=beta_col=-3.25",
        "--set=gamma=0.95",
        "--set=revisit_penalty=-0.5",
        "--rules=paper",
        "--set=rules.stall_guard=3",
        "--set=lookahead.depth=2",
        "--comm-fail-at=20",
        "--estimation-fail-at=30",
        "--global-comm",
        "--fail=2@6",
        "--fail=3@7",
        "--prior-every=50",
        "--prior-resolution=6",
        "--cell-size=12.5",
        "--origin=-61.25,13.5",
        "--max-memory=3G",
        "--max-output=1M",
        "--controller=greedy",
        "--policy=p.bin",
        &format!("--failures={}", plan.display()),
    ])
    .unwrap();
    assert!(spec.run.failures.is_none() && spec.run.plan.as_ref().is_some_and(|p| p.robot_failure.len() == 1));
    let file = d.join("spec.toml");
    spec.write(&file).unwrap();
    let back = RunSpec::load(&file).unwrap();
    assert_eq!(back, spec, "{}", std::fs::read_to_string(&file).unwrap());
    let text = std::fs::read_to_string(&file).unwrap();
    assert!(text.contains("size = \"17x23\"") && text.contains("fail = [\"2@6\", \"3@7\"]"), "{text}");
    assert!(text.contains("[rules]\nact = \"argmax\"") && text.contains("avoidance = \"paper\""), "{text}");
    assert!(text.contains("[lookahead]\ndepth = 2"), "{text}");
    let m = &spec.run.model;
    assert_eq!((m.sense_radius, m.gamma, m.beta_col, m.revisit_penalty), (Some(0.1), 0.95, -3.25, -0.5));
    assert_eq!(m.rules, marlas_shared::config::Rules { stall_guard: 3, ..marlas_shared::config::Rules::paper() });
    // And it resolves to the same scenario as the flags.
    let (a, b) = (Scenario::from_args(&spec.run).unwrap(), Scenario::from_args(&back.run).unwrap());
    assert_eq!((a.config, a.starts, a.plan), (b.config, b.starts, b.plan));
}

#[test]
fn flags_typed_on_the_command_line_override_the_spec_and_the_rest_keeps_it() {
    let d = dir("overlay");
    let file = d.join("a.toml");
    std::fs::write(&file, "field = \"diffusion\"\nagents = 7\nseed = 3\ncontroller = \"lookahead\"\n").unwrap();
    let f = file.display().to_string();
    let s = resolve(&["--spec", &f]).unwrap();
    assert_eq!(
        (s.run.field.as_str(), s.run.model.agents, s.run.seed, s.controller.name()),
        ("diffusion", 7, 3, "lookahead")
    );
    assert_eq!(s.run.model.horizon, 200, "a key left out takes the flag's default");
    let s = resolve(&["--spec", &f, "--seed", "4", "--controller", "greedy"]).unwrap();
    assert_eq!((s.run.model.agents, s.run.seed, s.controller.name()), (7, 4, "greedy"));
    // A typed flag equal to its default still wins over the file.
    assert_eq!(resolve(&["--spec", &f, "--agents", "5"]).unwrap().run.model.agents, 5);
    assert!(s.run.spec.is_none());
}

#[test]
fn bad_specs_name_the_file_and_the_problem() {
    let d = dir("bad");
    let e = |text: &str| {
        let file = d.join("bad.toml");
        std::fs::write(&file, text).unwrap();
        resolve(&["--spec", &file.display().to_string()]).unwrap_err().to_string()
    };
    let typo = e("agnets = 3\n");
    assert!(typo.contains("bad.toml") && typo.contains("unknown key(s) agnets"), "{typo}");
    let ty = e("agents = \"three\"\n");
    assert!(ty.contains("bad.toml") && ty.contains("key agents = \"three\""), "{ty}");
    let size = e("size = \"30by30\"\n");
    assert!(size.contains("not HxW"), "{size}");
    let fail = e("fail = [\"x@3\"]\n");
    assert!(fail.contains("bad robot id"), "{fail}");
    let syntax = e("agents = \n");
    assert!(syntax.contains("bad.toml"), "{syntax}");
    let missing = resolve(&["--spec", "/no/such/spec.toml"]).unwrap_err().to_string();
    assert!(missing.contains("/no/such/spec.toml"), "{missing}");
}

#[test]
fn spec_and_plan_files_over_the_size_limit_are_refused_before_parsing() {
    let d = dir("huge");
    for name in ["huge.toml", "huge.json"] {
        let file = d.join(name);
        // Valid TOML and JSON line after line: only the size refuses it.
        let line: &[u8] = if name.ends_with("json") { b"                \n" } else { b"# padding line\n" };
        let mut text = line.repeat((marlas_shared::limits::MAX_SETTINGS_FILE as usize) / line.len() + 1);
        if name.ends_with("json") {
            text.extend_from_slice(b"{}");
        }
        std::fs::write(&file, text).unwrap();
        let t = std::time::Instant::now();
        let e = resolve(&["--spec", &file.display().to_string()]).unwrap_err().to_string();
        assert!(e.contains(name) && e.contains("more than 4.00 MiB"), "{e}");
        assert!(t.elapsed() < std::time::Duration::from_secs(2), "{:?}", t.elapsed());
    }
    let plan = d.join("huge.toml");
    let e = crate::plan::FailurePlan::load(&plan).unwrap_err().to_string();
    assert!(e.contains("huge.toml") && e.contains("more than 4.00 MiB"), "{e}");
}

#[test]
fn a_summary_json_is_a_spec_and_bad_json_is_named() {
    let d = dir("json");
    let spec = resolve(&["--agents", "4", "--seed", "9", "--comm-fail-at", "7"]).unwrap();
    let summary = serde_json::json!({ "discounted_reward": 1.0, "spec": spec });
    let file = d.join("summary.json");
    std::fs::write(&file, serde_json::to_string_pretty(&summary).unwrap()).unwrap();
    assert_eq!(resolve(&["--spec", &file.display().to_string()]).unwrap(), spec);
    let e = |text: &str| {
        let file = d.join("bad.json");
        std::fs::write(&file, text).unwrap();
        resolve(&["--spec", &file.display().to_string()]).unwrap_err().to_string()
    };
    let old = e(r#"{"discounted_reward": 1.0, "seed": 3}"#);
    assert!(old.contains("bad.json") && old.contains("holds no spec"), "{old}");
    let array = e("[1, 2]");
    assert!(array.contains("bad.json") && array.contains("an object"), "{array}");
    let garbled = e("{\"agents\": ");
    assert!(garbled.contains("bad.json") && garbled.contains("EOF"), "{garbled}");
    let typo = e(r#"{"agnets": 3}"#);
    assert!(typo.contains("unknown key(s) agnets"), "{typo}");
}

#[test]
fn a_plan_that_injects_nothing_is_no_plan() {
    let d = dir("empty-plan");
    let plan = d.join("plan.toml");
    std::fs::write(&plan, "# no failures\n").unwrap();
    let with = resolve(&["--failures", &plan.display().to_string()]).unwrap();
    assert_eq!(with, resolve(&[]).unwrap());
    assert!(with.run.plan.is_none() && with.run.failures.is_none());
}

#[test]
fn set_overrides_any_key_after_the_spec_and_names_what_it_cannot_set() {
    let d = dir("set");
    let file = d.join("a.toml");
    std::fs::write(&file, "agents = 7\ngamma = 0.8\n[rules]\nact = \"argmax\"\n").unwrap();
    let f = file.display().to_string();
    let s =
        resolve(&["--spec", &f, "--controller", "greedy", "--set", "gamma=0.5", "--set", "rules.territory=1"]).unwrap();
    assert_eq!((s.run.model.agents, s.run.model.gamma), (7, 0.5));
    let want = marlas_shared::config::Rules {
        act: marlas_shared::config::ActRule::Argmax,
        territory: 1.0,
        ..Default::default()
    };
    assert_eq!(s.run.model.rules, want, "a [rules] table keeps the keys it does not name at their defaults");
    let e = |argv: &[&str]| resolve(argv).unwrap_err().to_string();
    assert!(e(&["--set", "gamma"]).contains("--set gamma: expected key=value"));
    let unknown = e(&["--set", "gamm=0.5"]);
    assert!(unknown.contains("the command line: unknown key(s) gamm"), "{unknown}");
    let bad = e(&["--set", "rules.avoid_on=known"]);
    assert!(bad.contains("key rules") && bad.contains("unknown field `avoid_on`"), "{bad}");
    let depth = resolve(&["--set", "lookahead.depth=9", "--controller", "lookahead"]).unwrap();
    let e = Scenario::from_args(&depth.run).unwrap_err().to_string();
    assert_eq!(e, "lookahead.depth = 9 is out of range: between 1 and 5 moves");
}

#[test]
fn a_policy_runs_under_the_rules_its_file_records() {
    use marlas_shared::config::Rules;
    use marlas_shared::policy_file;
    let d = dir("rules");
    let paper = d.join("paper.bin");
    std::fs::write(&paper, policy_file::join(Some(&Rules::paper()), &[])).unwrap();
    let old = d.join("old.bin");
    let mut v1 = policy_file::MAGIC.to_vec();
    v1.extend_from_slice(&1u16.to_le_bytes());
    std::fs::write(&old, v1).unwrap();
    let p = paper.display().to_string();
    // Nothing asked: the file's rules.
    assert_eq!(resolve(&["--policy", &p]).unwrap().run.model.rules, Rules::paper());
    // Asked for the same rules: fine; for others, by a flag, --set or a spec: refused naming both.
    assert_eq!(resolve(&["--policy", &p, "--rules", "paper"]).unwrap().run.model.rules, Rules::paper());
    let e = resolve(&["--policy", &p, "--rules", "marlas"]).unwrap_err().to_string();
    assert!(e.starts_with(&format!("policy {p} was trained under rules avoidance = \"paper\"")), "{e}");
    assert!(e.contains("; --rules asks for avoidance = \"marlas\""), "{e}");
    let e = resolve(&["--policy", &p, "--set", "rules.stall_guard=4"]).unwrap_err().to_string();
    assert!(e.contains("--set asks for") && e.contains("stall_guard = 4"), "{e}");
    let spec = d.join("s.toml");
    std::fs::write(&spec, "[rules]\nterritory = 0.5\n").unwrap();
    let e = resolve(&["--spec", &spec.display().to_string(), "--policy", &p]).unwrap_err().to_string();
    assert!(e.contains(&format!("run spec {} asks for", spec.display())), "{e}");
    // The shipped policy's rules are the default ones; asking it for others is refused too.
    assert_eq!(resolve(&[]).unwrap().run.model.rules, Rules::marlas());
    let e = resolve(&["--rules", "paper"]).unwrap_err().to_string();
    assert!(e.starts_with("the shipped policy was trained under rules"), "{e}");
    // A baseline, and a file that records no rules, run under the rules asked for.
    assert_eq!(resolve(&["--controller", "greedy", "--rules", "paper"]).unwrap().run.model.rules, Rules::paper());
    let o = old.display().to_string();
    assert_eq!(resolve(&["--policy", &o, "--rules", "paper"]).unwrap().run.model.rules, Rules::paper());
    assert_eq!(resolve(&["--policy", &o]).unwrap().run.model.rules, Rules::marlas());
    // A policy file that does not load is named.
    let e = resolve(&["--policy", "/no/such.bin"]).unwrap_err().to_string();
    assert!(e.contains("/no/such.bin"), "{e}");
}
