//! `robot-failure` (paper Fig. 8 c): three robots on the reef field (30x30, upper-left start,
//! d_cr = 20% of D_max, H = 200); robots 1 and 2 stop at t = 20. Robot 0's (the survivor's)
//! collected data and coverage, and the team's collected reward, against a run with no failures.
//! DARP and maxima search run too: DARP's survivor keeps to its own third of the map.

use std::path::Path;

use anyhow::Result;
use marlas_agent::ControllerKind;
use marlas_coordinator::plan::{FailureKind, FailurePlan, RobotFailure};
use marlas_shared::Grid;
use marlas_shared::config::ModelConfig;

use super::report::{self, COLLECTED, FRACTION, REWARD, SURVIVOR, SURVIVOR_COVERAGE};
use super::{Ctx, Method, Setting, run_all};

pub const FAIL_AT: u32 = 20;

pub fn settings(ctx: &Ctx) -> Result<Vec<Setting>> {
    let r = 0.2 * Grid::new(30, 30).max_distance();
    let cfg = ModelConfig {
        agents: 3,
        horizon: ctx.horizon(200),
        comm_radius: r,
        sense_radius: Some(r),
        ..ModelConfig::default()
    };
    let fail = |robot| RobotFailure { robot, tick: FAIL_AT, kind: FailureKind::Stop };
    let reef = ctx.reef(30);
    let plans = [
        ("no failure", FailurePlan::default()),
        ("robots 1+2 fail", FailurePlan { robot_failure: vec![fail(1), fail(2)], ..FailurePlan::default() }),
    ];
    Ok(plans
        .into_iter()
        .enumerate()
        .map(|(i, (label, plan))| {
            Setting::new(label, i as f64, reef.clone(), cfg.clone(), "corner", plan).trials(ctx.trials())
        })
        .collect())
}

pub fn methods(ctx: &Ctx) -> Result<Vec<Method>> {
    Ok(vec![
        ctx.brain("marlas", ControllerKind::Marlas, None)?,
        ctx.brain("darp", ControllerKind::Darp, None)?,
        ctx.brain("maxima", ControllerKind::Maxima, None)?,
    ])
}

pub fn run(ctx: &Ctx, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let out = run_all("robot-failure", methods, settings, true)?;
    let rows: Vec<_> = out.iter().map(|(r, _)| r.clone()).collect();
    report::write_rows(dir, "robot-failure", &rows)?;
    let groups = report::curves_by_method(&out, methods, settings);
    let team = report::curve_series(&groups, |c| &c.collected);
    let survivor = report::curve_series(&groups, |c| &c.robot0);
    report::write_curves(dir, &[("team_collected", &team), ("robot0_collected", &survivor)])?;
    let x = format!("tick (failures at t = {FAIL_AT})");
    crate::chart::line_chart("Team's collected reward", &x, "collected", &team, &dir.join("robot_failure_team.png"))?;
    crate::chart::line_chart(
        "Robot 0's collected reward",
        &x,
        "collected",
        &survivor,
        &dir.join("robot_failure_survivor.png"),
    )?;
    let note = format!(
        "N = 3 on reef 30x30 from the upper-left cell, d_cr = 20% of D_max, H = {}; robots 1 and 2 stop at t = {FAIL_AT}. \
         Robot 0 coverage = its collected data / the sum of the H best cell values. {} trials.",
        settings[0].cfg().horizon,
        ctx.trials()
    );
    report::write_table(
        dir,
        "robot-failure: two of three robots fail",
        &note,
        &report::table(&rows, &[COLLECTED, SURVIVOR, SURVIVOR_COVERAGE, REWARD, FRACTION]),
    )?;
    Ok(())
}
