//! `--distributed`: the first few seeds of every brain method and setting of an experiment, run
//! again through `marlas run` (one coordinator and N agent processes over Zenoh), each checked
//! against the same trial in-process. Both drive the same deterministic brains and world, so every
//! metric must agree; `distributed.csv` and `distributed.md` say whether it did, and the command
//! fails if any trial differs. The oracle has no processes (it is centralised and sees the truth)
//! and is left out.
//!
//! A trial here and its `marlas run` are one description: both take the setting's run spec
//! with the trial's seed ([`Setting::trial_run`]); `marlas run` hands it to the coordinator as a
//! spec file (kept as `spec.toml` in the run's folder), so nothing is turned into flags and back.

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::Parser;
use marlas_agent::ControllerKind;
use marlas_coordinator::csv_rows::Shown;

use super::{Ctx, Method, Setting, trial};
use crate::run::RunCmdArgs;

/// `marlas run`'s flags at their defaults (the run itself is set from the setting, not parsed).
#[derive(Parser)]
struct Wrap {
    #[command(flatten)]
    cmd: RunCmdArgs,
}

/// A setting label as a file name: letters and digits kept, anything else `_`.
fn slug(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' { c } else { '_' }).collect()
}

/// The `marlas run` arguments of one trial: the setting's run with the trial's seed, the
/// method's controller and policy, and an output folder under `dir/runs/`.
pub(super) fn run_args(ctx: &Ctx, s: &Setting, method: &Method, seed: u64, dir: &Path) -> Result<RunCmdArgs> {
    let Method::Brain { label, controller, .. } = method else { bail!("the oracle cannot run as processes") };
    let mut cmd = Wrap::try_parse_from(["marlas-run"]).context("`marlas run`'s defaults")?.cmd;
    cmd.run = s.trial_run(method, seed);
    cmd.robots.controller = controller.kind();
    cmd.robots.policy = match controller.kind() {
        ControllerKind::Marlas => ctx.args.policy.clone(),
        ControllerKind::Independent => ctx.args.independent_policy.clone(),
        _ => None,
    };
    cmd.out = dir.join("runs").join(format!("{}-{label}-{seed}", slug(&s.label)));
    Ok(cmd)
}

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

/// Runs the first `ctx.args.distributed_trials` seeds of every brain method and setting through
/// `marlas run` and compares each with the in-process trial.
pub fn run(ctx: &Ctx, name: &str, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let mut jobs: Vec<(&Setting, &Method, u64)> = Vec::new();
    for s in settings {
        for m in methods.iter().filter(|m| matches!(m, Method::Brain { .. })) {
            jobs.extend((0..s.trials.min(ctx.args.distributed_trials)).map(|seed| (s, m, seed)));
        }
    }
    // Every job's arguments before any process starts.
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
    marlas_shared::write_atomic(&dir.join("distributed.md"), md.as_bytes())?;
    eprint!("{md}");
    if agree != total {
        bail!("{name}: {} of {total} distributed trials differ from in-process (see distributed.csv)", total - agree);
    }
    Ok(())
}
