//! `online` (paper Fig. 9): a time-varying mixture of Gaussians (30x30, 6 components, the trial's
//! seed), N = 5 from the upper-left cell, d_cr = 10, H = 300. The robots' prior is the field
//! area-averaged to 6x6 (the "low-resolution prior"); one team gets a fresh one every 100 steps,
//! the other keeps the first. Collected reward over time.

use std::path::Path;

use anyhow::Result;
use marlas_agent::ControllerKind;
use marlas_coordinator::plan::{FailurePlan, PriorSchedule};
use marlas_shared::config::ModelConfig;

use super::report::{self, COLLECTED, FRACTION, REWARD};
use super::{Ctx, FieldRef, Method, Setting, run_all};

pub const EVERY: u32 = 100;
pub const RESOLUTION: usize = 6;

pub fn settings(ctx: &Ctx) -> Result<Vec<Setting>> {
    let (horizon, every) = if ctx.args.quick { (60, 20) } else { (300, EVERY) };
    let cfg = ModelConfig { horizon, ..ModelConfig::default() };
    let plans = [(format!("fresh prior every {every}"), Some(every)), ("first prior only".to_string(), None)];
    Ok(plans
        .into_iter()
        .enumerate()
        .map(|(i, (label, every))| {
            let plan = FailurePlan {
                priors: Some(PriorSchedule { every, at: Vec::new(), resolution: Some(RESOLUTION) }),
                ..FailurePlan::default()
            };
            Setting::new(label, i as f64, FieldRef::moving(30), cfg.clone(), "corner", plan).trials(ctx.trials())
        })
        .collect())
}

pub fn methods(ctx: &Ctx) -> Result<Vec<Method>> {
    Ok(vec![ctx.brain("marlas", ControllerKind::Marlas, None)?, ctx.brain("greedy", ControllerKind::Greedy, None)?])
}

pub fn run(ctx: &Ctx, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let out = run_all("online", methods, settings, true)?;
    let rows: Vec<_> = out.iter().map(|(r, _)| r.clone()).collect();
    report::write_rows(dir, "online", &rows)?;
    let groups = report::curves_by_method(&out, methods, settings);
    let collected = report::curve_series(&groups, |c| &c.collected);
    report::write_curves(dir, &[("collected", &collected)])?;
    crate::chart::line_chart(
        "Collected reward on a changing field",
        "tick",
        "collected",
        &collected,
        &dir.join("online_collected.png"),
    )?;
    let note = format!(
        "Moving mixture of Gaussians 30x30 (field seed = trial seed), N = 5 from the upper-left cell, d_cr = 10, \
         H = {}; priors area-averaged to {RESOLUTION}x{RESOLUTION}. `collected` is undiscounted (the refreshes \
         come late, where discounting leaves little). {} trials.",
        settings[0].cfg().horizon,
        ctx.trials()
    );
    report::write_table(
        dir,
        "online: fresh low-resolution priors on a changing field",
        &note,
        &report::table(&rows, &[COLLECTED, REWARD, FRACTION]),
    )?;
    Ok(())
}
