//! Training specs: the shipped recipes' stages, the overlay order, refusals naming file, stage
//! and key, and a two-stage run end to end.

use std::path::{Path, PathBuf};

use clap::{CommandFactory, FromArgMatches, Parser};
use marlas_shared::config::{AvoidRule, Rules};

use super::*;
use crate::train::{Algo, Credit, Curriculum, Validation};

#[derive(Parser)]
struct Cli {
    #[command(flatten)]
    args: TrainArgs,
}

/// `marlas train ARGS` as the binary parses it (typed flags recorded).
fn parse(args: &[&str]) -> TrainArgs {
    let m = Cli::command().try_get_matches_from(std::iter::once("train").chain(args.iter().copied())).unwrap();
    let mut cli = Cli::from_arg_matches(&m).unwrap();
    cli.args.typed = Typed::from_matches(&m);
    cli.args
}

fn repo(file: &str) -> String {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(file).display().to_string()
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("marlas-trainspec-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn paper_avoidance_plain_map() -> Rules {
    Rules { avoidance: AvoidRule::Paper, territory: 1.0, ..Rules::marlas() }
}

#[test]
fn the_shipped_recipe_is_the_three_stages_that_made_marlas_bin() {
    let stages = resolve(&parse(&["--spec", &repo("agent/policies/marlas.toml"), "--out", "o"])).unwrap();
    assert_eq!(stages.len(), 3);
    let d = TrainArgs::defaults();
    let (s1, s2, s3) = (&stages[0], &stages[1], &stages[2]);
    // Stage 1: DAgger, 40 x 8, seed 3, extended validation, the paper's avoidance, plain map.
    assert_eq!((s1.algo, s1.curriculum, s1.validation), (Algo::Dagger, Curriculum::Varied, Validation::Extended));
    assert_eq!((s1.epochs, s1.rollouts, s1.seed, s1.lr), (40, 8, 3, 1e-3));
    assert_eq!(s1.model.rules, paper_avoidance_plain_map());
    assert_eq!((s1.init.as_deref(), s1.out.as_path()), (None, Path::new("o/stage-1")));
    // Stage 2: REINFORCE from stage 1's best, 20 x 20.
    assert_eq!(
        (s2.algo, s2.curriculum, s2.validation, s2.credit),
        (Algo::Reinforce, Curriculum::Varied, Validation::Extended, Credit::Individual)
    );
    assert_eq!((s2.epochs, s2.rollouts, s2.seed, s2.lr), (20, 20, 3, 1e-3));
    assert_eq!(s2.model.rules, paper_avoidance_plain_map());
    assert_eq!(s2.init.as_deref(), Some(Path::new("o/stage-1/policy.bin")));
    // Stage 3: the marlas rules, larger teams and maps, ridges, difference credit, families.
    assert_eq!(
        (s3.validation, s3.credit, s3.max_agents, s3.max_side, s3.ridge_share),
        (Validation::Families, Credit::Difference, 20, 60, 0.25)
    );
    assert_eq!((s3.epochs, s3.rollouts, s3.seed, s3.lr, s3.min_side), (40, 20, 6, 1e-3, d.min_side));
    assert_eq!(s3.model.rules, Rules::marlas());
    assert_eq!(s3.init.as_deref(), Some(Path::new("o/stage-2/policy.bin")));
    // Everything else at its default, the model numbers included.
    for s in &stages {
        assert_eq!(s.model, marlas_shared::config::ModelConfig { rules: s.model.rules.clone(), ..d.model.clone() });
        assert_eq!((s.field.as_str(), s.field_mode, s.eval_every, s.dagger_steps), ("mog", d.field_mode, 5, 50));
    }
    // Training runs without the two deployment rules (the stall guard, bounded tracking)...
    for s in &stages {
        assert_eq!((s.config().rules.stall_guard, s.config().rules.forget, s.config().rules.search), (0, 0, 0.0));
    }
    assert_eq!((s3.model.rules.stall_guard, s3.model.rules.forget), (8, 25));
    // ...and the shipped file records the last stage's rules, which its runs deploy.
    let recorded = marlas_shared::policy_file::read_rules(Path::new(&repo("agent/policies/marlas.bin"))).unwrap();
    assert_eq!(recorded, Some(s3.model.rules.clone()));
}

#[test]
fn the_independent_recipe_is_one_single_robot_stage() {
    let stages = resolve(&parse(&["--spec", &repo("agent/policies/independent.toml"), "--out", "o"])).unwrap();
    let [s] = &stages[..] else { panic!("{} stages", stages.len()) };
    let d = TrainArgs::defaults();
    assert_eq!((s.model.agents, s.epochs, s.seed, s.out.as_path()), (1, 80, 1, Path::new("o")));
    assert_eq!(
        s.fingerprint(),
        TrainArgs { model: marlas_shared::config::ModelConfig { agents: 1, ..d.model.clone() }, seed: 1, ..d }
            .fingerprint()
    );
    let recorded = marlas_shared::policy_file::read_rules(Path::new(&repo("agent/policies/independent.bin"))).unwrap();
    assert_eq!(recorded, Some(s.model.rules.clone()));
}

#[test]
fn typed_flags_then_set_override_every_stage_and_defaults_do_not() {
    let d = tmp("overlay");
    let spec = d.join("two.toml");
    std::fs::write(&spec, "seed = 4\nlr = 0.01\n[rules]\nterritory = 0.25\n[[stage]]\nepochs = 7\n[[stage]]\nseed = 5\n[stage.rules]\nact = \"argmax\"\n").unwrap();
    let s = spec.display().to_string();
    // --lr at its default value but typed: it overrides the file; --seed not typed: the file's.
    let stages = resolve(&parse(&["--spec", &s, "--lr", "0.003", "--set", "rules.stall_guard=3"])).unwrap();
    assert_eq!(stages.iter().map(|a| (a.seed, a.lr, a.epochs)).collect::<Vec<_>>(), [(4, 3e-3, 7), (5, 3e-3, 120)]);
    // [stage.rules] merges with the file's [rules] key by key; --set comes last.
    assert_eq!(stages[0].model.rules, Rules { territory: 0.25, stall_guard: 3, ..Rules::marlas() });
    assert_eq!(
        stages[1].model.rules,
        Rules { territory: 0.25, stall_guard: 3, act: marlas_shared::config::ActRule::Argmax, ..Rules::marlas() }
    );
    // A typed preset replaces the rules table in every stage.
    let paper = resolve(&parse(&["--spec", &s, "--rules", "paper"])).unwrap();
    assert!(paper.iter().all(|a| a.model.rules == Rules::paper()));
    // Without a spec, --set works on the flags.
    let plain = resolve(&parse(&["--seed", "8", "--set", "ridge_share=0.5", "--set", "max_agents=12"])).unwrap();
    assert_eq!((plain.len(), plain[0].seed, plain[0].ridge_share, plain[0].max_agents), (1, 8, 0.5, 12));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_specs_are_refused_naming_the_file_the_stage_and_the_key() {
    let d = tmp("bad");
    let refusal = |text: &str, extra: &[&str]| {
        let spec = d.join("bad.toml");
        std::fs::write(&spec, text).unwrap();
        let s = spec.display().to_string();
        let mut args = vec!["--spec", s.as_str()];
        args.extend_from_slice(extra);
        resolve(&parse(&args)).unwrap_err().to_string()
    };
    let e = refusal("[[stage]]\nepochs = 2\n[[stage]]\nepoch = 3\n", &[]);
    assert!(e.contains("bad.toml, stage 2") && e.contains("unknown key(s) epoch"), "{e}");
    let e = refusal("[[stage]]\ncredit = \"team\"\n", &[]);
    assert!(e.contains("stage 1") && e.contains("key credit"), "{e}");
    let e = refusal("curriculum = 3\n", &[]);
    assert!(e.contains("bad.toml") && e.contains("key curriculum"), "{e}");
    let e = refusal("stage = 3\n", &[]);
    assert!(e.contains("[[stage]] tables"), "{e}");
    let e = refusal("[[stage]]\n[[stage]]\ninit = \"x.bin\"\n", &[]);
    assert!(e.contains("stage 2") && e.contains("previous stage's policy.bin"), "{e}");
    let e = refusal("[[stage]]\n[[stage]]\n", &["--init", "x.bin"]);
    assert!(e.contains("stage 2") && e.contains("init"), "{e}");
    let e = refusal("[[stage]]\n", &["--set", "stage.seed=3"]);
    assert!(e.contains("--set applies to every stage"), "{e}");
    let e = refusal("[rules]\nterritory = 2.5\n", &["--set", "out=elsewhere"]);
    assert!(e.contains("unknown key(s) out"), "{e}");
    let e = refusal("not = [toml", &[]);
    assert!(e.contains("bad.toml"), "{e}");
    let missing = resolve(&parse(&["--spec", "/no/such/spec.toml"])).unwrap_err().to_string();
    assert!(missing.contains("/no/such/spec.toml"), "{missing}");
    // A setting no stage can train with is refused before any stage trains.
    let out = d.join("out");
    let spec = d.join("late.toml");
    std::fs::write(&spec, "rollouts = 2\nepochs = 1\n[[stage]]\n[[stage]]\nrollouts = 1\n").unwrap();
    let e = format!(
        "{:#}",
        train(&parse(&["--spec", &spec.display().to_string(), "--out", &out.display().to_string(), "--quiet"]))
            .unwrap_err()
    );
    assert!(e.contains("stage 2 of 2") && e.contains("--rollouts"), "{e}");
    assert!(!out.join("stage-1").exists(), "nothing trained");
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn a_two_stage_spec_trains_each_stage_from_the_last_and_records_what_it_ran() {
    let d = tmp("two");
    let spec = d.join("recipe.toml");
    std::fs::write(
        &spec,
        "agents = 2\nhorizon = 12\nhistory_len = 4\nrollouts = 2\nepochs = 1\neval_every = 1\n\
         [[stage]]\nalgo = \"dagger\"\ndagger_steps = 2\ndagger_batch = 16\n[stage.rules]\navoidance = \"paper\"\nterritory = 1.0\n\
         [[stage]]\nseed = 2\n",
    )
    .unwrap();
    let out = d.join("out");
    let cli = parse(&["--spec", &spec.display().to_string(), "--out", &out.display().to_string(), "--quiet"]);
    train(&cli).unwrap();
    let read = |p: &str| std::fs::read(out.join(p)).unwrap();
    assert_eq!(read("policy.bin"), read("stage-2/policy.bin"));
    assert_eq!(read("final.bin"), read("stage-2/final.bin"));
    assert!(out.join("stage-1/learning_curve.csv").exists() && out.join("stage-2/latest.ckpt").exists());
    // Each stage's files record its own rules.
    let rules = |p: &str| marlas_shared::policy_file::read_rules(&out.join(p)).unwrap();
    assert_eq!(rules("stage-1/policy.bin"), Some(paper_avoidance_plain_map()));
    assert_eq!(rules("policy.bin"), Some(Rules::marlas()));
    // Stage 2 started from stage 1's best network: one REINFORCE epoch of lr 3e-3 moves it little.
    let (start, end) = (
        marlas_agent::policy::Mlp::load(&out.join("stage-1/policy.bin")).unwrap(),
        marlas_agent::policy::Mlp::load(&out.join("stage-2/final.bin")).unwrap(),
    );
    let moved = start.layers[0].w.iter().zip(end.layers[0].w.iter()).map(|(a, b)| (a - b).abs()).fold(0.0, f32::max);
    assert!(moved > 0.0 && moved < 0.01, "moved {moved}");
    // OUT/spec.toml resolves to the same stages.
    let again =
        resolve(&parse(&["--spec", &out.join("spec.toml").display().to_string(), "--out", &out.display().to_string()]))
            .unwrap();
    let first = resolve(&cli).unwrap();
    assert_eq!(
        again.iter().map(TrainArgs::fingerprint).collect::<Vec<_>>(),
        first.iter().map(TrainArgs::fingerprint).collect::<Vec<_>>()
    );
    assert_eq!(again.iter().map(|a| a.epochs).collect::<Vec<_>>(), [1, 1]);
    let _ = std::fs::remove_dir_all(&d);
}
