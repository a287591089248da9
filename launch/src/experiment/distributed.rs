//! `--distributed`: the first few seeds of every brain method and setting of an experiment, run
//! again through `marlas run` (one coordinator and N agent processes over Zenoh), each checked
//! against the same trial in-process. Both drive the same deterministic brains and world, so every
//! metric must agree; `distributed.csv` and `distributed.md` say whether it did, and the command
//! fails if any trial differs. The oracle has no processes (it is centralised and sees the truth)
//! and is left out.
//!
//! Any setting is turned into `marlas run` flags: a fixed field is written to
//! `runs/fields/<setting>.csv` (Rust prints every f64 so that it parses back to the same bits),
//! a changing field becomes `--field tvmog --field-seed <trial seed>`, and the failure plan is
//! written as a TOML plan file. Before any process starts, the flags are resolved exactly as
//! `marlas run` resolves them and compared with the setting (truth, model numbers, starts, plan):
//! a setting the flags cannot express is refused by name instead of silently running something
//! else.

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::Parser;
use marlas_coordinator::csv_rows::Shown;
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::scenario::Scenario;
use marlas_coordinator::world::Truth;
use marlas_shared::config::StartRule;
use marlas_shared::rng::{Stream, stream};

use super::{Ctx, Method, Setting, Source, trial};
use crate::run::RunCmdArgs;

#[derive(Parser)]
struct Wrap {
    #[command(flatten)]
    cmd: RunCmdArgs,
}

/// A setting label as a file name: letters and digits kept, anything else `_`.
fn slug(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect()
}

/// The field flags of a setting, writing its fixed field to `fields/` when it has one.
fn field_flags(s: &Setting, seed: u64, fields: &Path) -> Result<Vec<String>> {
    let (field, field_seed, (h, w)) = match &s.source {
        Source::Fixed(Truth::Static(f)) => {
            let path = fields.join(format!("{}.csv", slug(&s.label)));
            if !path.is_file() {
                let mut text = String::with_capacity(f.data().len() * 20);
                for row in f.data().chunks(f.w()) {
                    let cells: Vec<String> = row.iter().map(|v| v.to_string()).collect();
                    text.push_str(&cells.join(","));
                    text.push('\n');
                }
                std::fs::create_dir_all(fields).with_context(|| format!("cannot create {}", fields.display()))?;
                marlas_coordinator::output::write_atomic(&path, text.as_bytes())?;
            }
            (path.display().to_string(), 0, (f.h(), f.w()))
        }
        Source::Fixed(Truth::Varying(_)) => {
            bail!("setting {}: a fixed changing field has no `marlas run` flag", s.label)
        }
        Source::Moving { side, components } => {
            if *components != marlas_shared::field::TRAINING_COMPONENTS {
                bail!(
                    "setting {}: `marlas run --field tvmog` has {} components, the setting {components}",
                    s.label,
                    marlas_shared::field::TRAINING_COMPONENTS
                );
            }
            ("tvmog".to_string(), seed, (*side, *side))
        }
    };
    Ok(vec![
        "--field".into(),
        field,
        "--field-seed".into(),
        field_seed.to_string(),
        "--size".into(),
        format!("{h}x{w}"),
    ])
}

fn start_flag(rule: &StartRule) -> String {
    match rule {
        StartRule::Random => "random".into(),
        StartRule::Corner => "corner".into(),
        StartRule::Row => "row".into(),
        StartRule::Given(cells) => {
            let v: Vec<String> = cells.iter().map(|c| format!("{},{}", c.row, c.col)).collect();
            // One cell alone would mean "every robot here"; `;` always makes it a per-robot list.
            if v.len() == 1 { format!("{};", v[0]) } else { v.join(";") }
        }
    }
}

/// The `marlas run` arguments of one trial, checked to resolve to exactly the in-process trial.
pub(super) fn run_args(ctx: &Ctx, s: &Setting, method: &Method, seed: u64, dir: &Path) -> Result<RunCmdArgs> {
    let Method::Brain { label, controller, history } = method else { bail!("the oracle cannot run as processes") };
    let c = &s.cfg;
    let out = dir.join("runs").join(format!("{}-{label}-{seed}", slug(&s.label)));
    let mut v: Vec<String> = vec!["marlas-run".into()];
    v.extend(field_flags(s, seed, &dir.join("runs").join("fields"))?);
    let history = history.unwrap_or(c.history_len);
    for (flag, value) in [
        ("--agents", c.agents.to_string()),
        ("--horizon", c.horizon.to_string()),
        ("--radius", c.comm_radius.to_string()),
        ("--sense-radius", c.sense_radius.to_string()),
        ("--history", history.to_string()),
        ("--false-positive", c.false_positive.to_string()),
        ("--false-negative", c.false_negative.to_string()),
        ("--avoid-radius", c.avoid_radius.to_string()),
        ("--beta-col", c.beta_col.to_string()),
        ("--gamma", c.gamma.to_string()),
        ("--stall-guard", c.stall_guard.to_string()),
        ("--lookahead-depth", c.lookahead_depth.to_string()),
        ("--act", c.act.to_string()),
        ("--act-ticks", c.act_ticks.to_string()),
        ("--start", start_flag(&s.start)),
        ("--seed", seed.to_string()),
        ("--controller", controller.name().to_string()),
        ("--out", out.display().to_string()),
    ] {
        v.extend([flag.to_string(), value]);
    }
    if s.plan != FailurePlan::default() {
        let text = toml::to_string(&s.plan).with_context(|| format!("setting {}: plan as TOML", s.label))?;
        let path = dir.join("runs").join(format!("{}.plan.toml", slug(&s.label)));
        std::fs::create_dir_all(dir.join("runs"))?;
        marlas_coordinator::output::write_atomic(&path, text.as_bytes())?;
        v.extend(["--failures".to_string(), path.display().to_string()]);
    }
    let policy = match controller.name() {
        "marlas" => ctx.args.policy.as_ref(),
        "independent" => ctx.args.independent_policy.as_ref(),
        _ => None,
    };
    if let Some(p) = policy {
        v.extend(["--policy".to_string(), p.display().to_string()]);
    }
    let args = Wrap::try_parse_from(&v).with_context(|| format!("setting {}: `marlas run` flags {v:?}", s.label))?.cmd;

    // The flags must mean exactly this trial.
    let sc = Scenario::from_args(&args.run).with_context(|| format!("setting {}: resolving the flags", s.label))?;
    let mut cfg = s.cfg.clone();
    cfg.history_len = history;
    let truth = s.source.truth(seed);
    let starts = s.start.cells(truth.at(0).grid(), cfg.agents, &mut stream(seed, Stream::Starts))?;
    let differs = |what: &str| bail!("setting {}: `marlas run` flags cannot express its {what}", s.label);
    if sc.truth != truth {
        return differs("field");
    }
    if sc.config != cfg {
        return differs("model configuration");
    }
    if sc.starts != starts {
        return differs("start cells");
    }
    if sc.plan != s.plan {
        return differs("failure plan");
    }
    Ok(args)
}

/// Runs the first `ctx.args.distributed_trials` seeds of every brain method and setting through
/// `marlas run` and compares each with the in-process trial.
/// One line of `distributed.csv`: a trial in-process and over Zenoh.
#[derive(Default, serde::Serialize)]
struct Agreement {
    setting: String,
    method: String,
    seed: u64,
    in_process_reward: Shown<f64>,
    distributed_reward: Shown<f64>,
    in_process_overlap: Shown<f64>,
    distributed_overlap: Shown<f64>,
    agree: bool,
}

pub fn run(ctx: &Ctx, name: &str, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let mut jobs: Vec<(&Setting, &Method, u64)> = Vec::new();
    for s in settings {
        for m in methods.iter().filter(|m| matches!(m, Method::Brain { .. })) {
            jobs.extend((0..s.trials.min(ctx.args.distributed_trials)).map(|seed| (s, m, seed)));
        }
    }
    // Field files of an earlier invocation may hold other data: write them afresh (once each).
    let _ = std::fs::remove_dir_all(dir.join("runs").join("fields"));
    // Resolve every job's flags before any process starts.
    let prepared: Vec<RunCmdArgs> =
        jobs.iter().map(|(s, m, seed)| run_args(ctx, s, m, *seed, dir)).collect::<Result<_>>()?;
    let bar = crate::progress::bar(jobs.len() as u64, &format!("{name} (dist)"), "runs over Zenoh");
    let mut csv: Vec<Agreement> = Vec::new();
    let mut agree = 0;
    for ((s, m, seed), args) in jobs.iter().zip(&prepared) {
        let remote = bar.suspend(|| crate::run::run(args)).with_context(|| {
            format!("marlas run for {} / {} / seed {seed} (outputs in {})", s.label, m.label(), args.out.display())
        })?;
        let (local, _) = trial(m, s, *seed, false)?;
        let l = &local.summary;
        // Last-bit differences come from the summary's trip through JSON text.
        let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
        let per_robot = l.per_robot_discounted.len() == remote.per_robot_discounted.len()
            && l.per_robot_discounted.iter().zip(&remote.per_robot_discounted).all(|(a, b)| close(*a, *b));
        let same = close(l.discounted_reward, remote.discounted_reward)
            && close(l.pairwise_overlap, remote.pairwise_overlap)
            && close(l.collected, remote.collected)
            && close(l.coverage, remote.coverage)
            && close(l.comm_volume, remote.comm_volume)
            && per_robot
            && l.failed_robots == remote.failed_robots;
        agree += usize::from(same);
        csv.push(Agreement {
            setting: s.label.clone(),
            method: m.label().to_string(),
            seed: *seed,
            in_process_reward: Shown(l.discounted_reward),
            distributed_reward: Shown(remote.discounted_reward),
            in_process_overlap: Shown(l.pairwise_overlap),
            distributed_overlap: Shown(remote.pairwise_overlap),
            agree: same,
        });
        bar.inc(1);
    }
    bar.finish_and_clear();
    let total = jobs.len();
    marlas_coordinator::csv_rows::write(&dir.join("distributed.csv"), csv)?;
    let md = format!(
        "# {name} --distributed\n\n{agree} of {total} trials run through `marlas run` (a coordinator and N agent \
         processes over Zenoh) agree with the same trials in-process: discounted reward, per-robot discounted \
         reward, overlap, coverage, collected reward, communication volume and failed robots, to 1e-9 \
         (up to {} seeds per brain method and setting; details in distributed.csv, run outputs in runs/).\n",
        ctx.args.distributed_trials
    );
    marlas_coordinator::output::write_atomic(&dir.join("distributed.md"), md.as_bytes())?;
    eprint!("{md}");
    if agree != total {
        bail!("{name}: {} of {total} distributed trials differ from in-process (see distributed.csv)", total - agree);
    }
    Ok(())
}
