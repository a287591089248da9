//! `--distributed` for `compare`: a few trials of each brain method through `marlas run` (one
//! coordinator and N agent processes over Zenoh), each checked against the same trial run
//! in-process. Both drive the same deterministic brains and world, so every metric must agree;
//! `distributed.csv` and `distributed.md` say whether it did. The oracle has no processes (it sees
//! the truth) and is left out.

use std::path::Path;

use anyhow::{Context, Result, bail};
use clap::Parser;

use super::{Ctx, Method, Setting, trial};
use crate::run::RunCmdArgs;

/// At most this many seeds per method and field: each trial starts N + 1 processes.
pub const MAX_TRIALS: u64 = 3;

#[derive(Parser)]
struct Wrap {
    #[command(flatten)]
    cmd: RunCmdArgs,
}

/// The `marlas run` flags of one compare trial (field names as `compare::settings` builds them).
fn flags(ctx: &Ctx, s: &Setting, method: &Method, seed: u64, out: &Path) -> Result<Vec<String>> {
    let Method::Brain { controller, history, .. } = method else { bail!("the oracle cannot run as processes") };
    let field = match s.label.as_str() {
        "cshape" | "diffusion" => s.label.clone(),
        "bathymetry" => ctx.args.data_dir.join("etopo1_barbados_depth_60.csv").display().to_string(),
        "reef" => ctx.args.data_dir.join("andros_reef_lum_50.csv").display().to_string(),
        other => bail!("no `marlas run` field for setting {other}"),
    };
    let c = &s.cfg;
    let mut v: Vec<String> = [
        "marlas-run",
        "--field",
        &field,
        "--field-seed",
        "0",
        "--size",
        "30x30",
        "--agents",
        &c.agents.to_string(),
        "--horizon",
        &c.horizon.to_string(),
        "--radius",
        &c.comm_radius.to_string(),
        "--history",
        &history.unwrap_or(c.history_len).to_string(),
        "--start",
        "0,0",
        "--seed",
        &seed.to_string(),
        "--controller",
        controller.name(),
        "--out",
        &out.display().to_string(),
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    let policy = match controller.name() {
        "marlas" => ctx.args.policy.as_ref(),
        "independent" => ctx.args.independent_policy.as_ref(),
        _ => None,
    };
    if let Some(p) = policy {
        v.extend(["--policy".to_string(), p.display().to_string()]);
    }
    Ok(v)
}

pub fn run(ctx: &Ctx, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let trials = ctx.trials().min(MAX_TRIALS);
    let mut csv = String::from("setting,method,seed,in_process,distributed,agree\n");
    let (mut total, mut agree) = (0, 0);
    for s in settings {
        for m in methods.iter().filter(|m| matches!(m, Method::Brain { .. })) {
            for seed in 0..trials {
                let out = dir.join("runs").join(format!("{}-{}-{seed}", s.label, m.label()));
                let args = Wrap::try_parse_from(flags(ctx, s, m, seed, &out)?)?.cmd;
                let remote = crate::run::run(&args)
                    .with_context(|| format!("marlas run for {} {} seed {seed}", s.label, m.label()))?;
                let (local, _) = trial(m, s, seed, false)?;
                let l = &local.summary;
                // Last-bit differences come from the summary's trip through JSON text.
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-9 * a.abs().max(1.0);
                let same = close(l.discounted_reward, remote.discounted_reward)
                    && close(l.pairwise_overlap, remote.pairwise_overlap)
                    && close(l.collected, remote.collected)
                    && l.failed_robots == remote.failed_robots;
                total += 1;
                agree += usize::from(same);
                csv.push_str(&format!(
                    "{},{},{seed},{},{},{same}\n",
                    s.label,
                    m.label(),
                    l.discounted_reward,
                    remote.discounted_reward
                ));
            }
        }
    }
    marlas_coordinator::output::write_atomic(&dir.join("distributed.csv"), csv.as_bytes())?;
    let md = format!(
        "# compare --distributed\n\n{agree} of {total} trials through `marlas run` agree with the in-process run \
         ({trials} seeds per method and field; details in distributed.csv).\n"
    );
    marlas_coordinator::output::write_atomic(&dir.join("distributed.md"), md.as_bytes())?;
    print!("{md}");
    if agree != total {
        bail!("{} of {total} distributed trials differ from in-process (see distributed.csv)", total - agree);
    }
    Ok(())
}
