//! `comm-failure` (paper Fig. 8 a, b): MARLAS in the paper's four scenarios on the radius
//! experiment's setup (reef 30x30, N = 5 from the upper-left cell, d_cr = 20% of D_max, H = 200):
//! all working; communication fails at t = 20 (estimation on); communication and estimation fail
//! at t = 20; global communication. Discounted reward and average overlap percentage over time.

use std::path::Path;

use anyhow::Result;
use marlas_agent::ControllerKind;
use marlas_coordinator::plan::{FailurePlan, Outage};
use marlas_shared::Grid;
use marlas_shared::config::ModelConfig;

use super::report::{self, FRACTION, OVERLAP_PCT, REWARD};
use super::{Ctx, Method, Setting, run_all};

pub const FAIL_AT: u32 = 20;

pub fn settings(ctx: &Ctx) -> Result<Vec<Setting>> {
    let r = 0.2 * Grid::new(30, 30).max_distance();
    let cfg =
        ModelConfig { horizon: ctx.horizon(200), comm_radius: r, sense_radius: Some(r), ..ModelConfig::default() };
    let outage = || Some(Outage { from_tick: FAIL_AT, robots: None });
    let plans = [
        ("all working", FailurePlan::default()),
        ("comm fails", FailurePlan { comm_failure: outage(), ..FailurePlan::default() }),
        (
            "comm+estimation fail",
            FailurePlan { comm_failure: outage(), estimation_failure: outage(), ..FailurePlan::default() },
        ),
        ("global comm", FailurePlan { global_comm: true, ..FailurePlan::default() }),
    ];
    let reef = ctx.reef(30);
    Ok(plans
        .into_iter()
        .enumerate()
        .map(|(i, (label, plan))| {
            Setting::new(label, i as f64, reef.clone(), cfg.clone(), "corner", plan).trials(ctx.trials())
        })
        .collect())
}

pub fn methods(ctx: &Ctx) -> Result<Vec<Method>> {
    Ok(vec![ctx.brain("marlas", ControllerKind::Marlas, None)?])
}

pub fn run(ctx: &Ctx, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let out = run_all("comm-failure", methods, settings, true)?;
    let rows: Vec<_> = out.iter().map(|(r, _)| r.clone()).collect();
    report::write_rows(dir, "comm-failure", &rows)?;
    let groups = report::curves_by_method(&out, methods, settings);
    let reward = report::curve_series(&groups, |c| &c.discounted);
    let overlap = report::curve_series(&groups, |c| &c.overlap_pct);
    report::write_curves(dir, &[("discounted_reward", &reward), ("overlap_percentage", &overlap)])?;
    let x = format!("tick (failures at t = {FAIL_AT})");
    crate::chart::line_chart(
        "Discounted reward over time",
        &x,
        "discounted reward",
        &reward,
        &dir.join("comm_failure_reward.png"),
    )?;
    crate::chart::line_chart(
        "Average overlap percentage over time",
        &x,
        "overlap %",
        &overlap,
        &dir.join("comm_failure_overlap.png"),
    )?;
    let note = format!(
        "MARLAS, reef 30x30, N = 5 from the upper-left cell, d_cr = 20% of D_max, H = {}; failures from t = {FAIL_AT}; \
         {} trials per scenario. Final values; the curves are in curves.csv and the plots.",
        settings[0].cfg().horizon,
        ctx.trials()
    );
    report::write_table(
        dir,
        "comm-failure: communication and estimation failures",
        &note,
        &report::table(&rows, &[REWARD, FRACTION, OVERLAP_PCT]),
    )?;
    Ok(())
}
