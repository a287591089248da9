//! `radius` (paper Fig. 7): d_cr from 0% to 100% of D_max in steps of 10% on the reef field at
//! 30x30, N = 5 from the upper-left cell, H = 200. Discounted reward, pair-wise overlap and
//! average communication volume against the radius.

use std::path::Path;

use anyhow::Result;
use marlas_agent::ControllerKind;
use marlas_coordinator::plan::FailurePlan;
use marlas_shared::Grid;
use marlas_shared::config::ModelConfig;

use super::report::{self, COMM, FRACTION, OVERLAP, REWARD};
use super::{Ctx, Method, Setting, run_all};

pub fn methods(ctx: &Ctx) -> Result<Vec<Method>> {
    Ok(vec![
        ctx.brain("marlas", ControllerKind::Marlas, None)?,
        ctx.brain("independent", ControllerKind::Independent, None)?,
    ])
}

pub fn settings(ctx: &Ctx) -> Result<Vec<Setting>> {
    let d_max = Grid::new(30, 30).max_distance();
    let percents: Vec<u32> = if ctx.args.quick { vec![0, 50, 100] } else { (0..=10).map(|k| 10 * k).collect() };
    let reef = ctx.reef(30);
    Ok(percents
        .into_iter()
        .map(|p| {
            let r = f64::from(p) / 100.0 * d_max;
            let cfg = ModelConfig {
                horizon: ctx.horizon(200),
                comm_radius: r,
                sense_radius: Some(r),
                ..ModelConfig::default()
            };
            Setting::new(format!("{p}%"), f64::from(p), reef.clone(), cfg, "corner", FailurePlan::default())
                .trials(ctx.trials())
        })
        .collect())
}

pub fn run(ctx: &Ctx, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let rows: Vec<_> = run_all("radius", methods, settings, false)?.into_iter().map(|(r, _)| r).collect();
    report::write_rows(dir, "radius", &rows)?;
    let note = format!(
        "Reef 30x30, N = 5 from the upper-left cell, H = {}, d_cr (= sensing radius) as % of D_max = {:.1} \
         cells; {} trials per setting and method.",
        settings[0].cfg().horizon,
        Grid::new(30, 30).max_distance(),
        ctx.trials()
    );
    report::write_table(
        dir,
        "radius: communication and sensing radius",
        &note,
        &report::table(&rows, &[REWARD, FRACTION, OVERLAP, COMM]),
    )?;
    report::line_plot(dir, "radius_reward.png", "Discounted reward vs radius", "d_cr, % of D_max", &rows, REWARD)?;
    report::line_plot(dir, "radius_overlap.png", "Pair-wise overlap vs radius", "d_cr, % of D_max", &rows, OVERLAP)?;
    report::line_plot(dir, "radius_comm.png", "Communication volume vs radius", "d_cr, % of D_max", &rows, COMM)?;
    Ok(())
}
