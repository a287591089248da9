//! `compare` (paper Fig. 4): every method on the four test fields (c-shape, reaction-diffusion,
//! Barbados bathymetry, Andros reef; 30x30), N = 5 robots all starting in the upper-left cell
//! (the paper's robots "are initialized in the same grid"), d_cr = 20% of D_max, H = 200, MARLAS
//! with l = 50 and with l = 2. Discounted accumulated reward and average pair-wise overlap.

use std::path::Path;

use anyhow::Result;
use marlas_agent::ControllerKind;
use marlas_coordinator::plan::FailurePlan;
use marlas_shared::Grid;
use marlas_shared::config::ModelConfig;

use super::report::{self, FRACTION, OVERLAP, REWARD};
use super::{Ctx, Method, Setting, run_all};
use crate::evaluate::fields_for;

/// The methods of the comparison, in table order.
pub fn methods(ctx: &Ctx) -> Result<Vec<Method>> {
    Ok(vec![
        ctx.brain("marlas", ControllerKind::Marlas, None)?,
        ctx.brain("marlas-l2", ControllerKind::Marlas, Some(2))?,
        ctx.brain("independent", ControllerKind::Independent, None)?,
        ctx.brain("darp", ControllerKind::Darp, None)?,
        ctx.brain("maxima", ControllerKind::Maxima, None)?,
        ctx.brain("lookahead", ControllerKind::Lookahead, None)?,
        ctx.brain("greedy", ControllerKind::Greedy, None)?,
        ctx.brain("random", ControllerKind::Random, None)?,
        Method::Oracle,
    ])
}

pub fn settings(ctx: &Ctx) -> Result<Vec<Setting>> {
    let fields = fields_for(&ctx.args.data_dir, &ctx.args.fields)?;
    let d_max = Grid::new(30, 30).max_distance();
    let radius = 0.2 * d_max;
    let cfg = ModelConfig {
        horizon: ctx.horizon(200),
        comm_radius: radius,
        sense_radius: Some(radius),
        ..ModelConfig::default()
    };
    Ok(fields
        .into_iter()
        .filter(|(name, _)| name != "training")
        .enumerate()
        .map(|(i, (name, f))| {
            Setting::new(name, i as f64, f, cfg.clone(), "corner", FailurePlan::default()).trials(ctx.trials())
        })
        .collect())
}

pub fn run(ctx: &Ctx, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let rows: Vec<_> = run_all("compare", methods, settings, false)?.into_iter().map(|(r, _)| r).collect();
    report::write_rows(dir, "compare", &rows)?;
    let note = format!(
        "N = 5 robots from the upper-left cell, 30x30 fields, H = {}, d_cr = 20% of D_max ({:.1} cells), \
         learned policies split a shared start cell by id for the first ticks (the default deployment rule, docs/MODEL.md), {} trials (seeds 0..) per method and field; mean ± 95% CI. `% of bound` is the \
         discounted reward as a percentage of the upper bound (docs/EXPERIMENTS.md).",
        settings[0].cfg().horizon,
        settings[0].cfg().comm_radius,
        ctx.trials()
    );
    let title = if ctx.args.fields.is_empty() {
        "compare: every method on the four test fields".to_string()
    } else {
        format!("compare: every method on {}", settings.iter().map(|s| s.label.as_str()).collect::<Vec<_>>().join(", "))
    };
    report::write_table(dir, &title, &note, &report::table(&rows, &[REWARD, FRACTION, OVERLAP]))?;
    report::bar_plot(dir, "compare_reward.png", "Discounted accumulated reward", &rows, REWARD)?;
    report::bar_plot(dir, "compare_overlap.png", "Average pair-wise overlap", &rows, OVERLAP)?;
    report::bar_plot(dir, "compare_fraction.png", "Discounted reward, % of the upper bound", &rows, FRACTION)?;
    Ok(())
}
