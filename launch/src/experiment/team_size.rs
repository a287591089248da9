//! `team-size` (paper Fig. 5 and 6): N = 2, 5, 10, 15, 20 robots on the reef field with its side
//! scaled by sqrt(N) (26, 40, 57, 69, 80), all starting in the upper-left cell (`--start
//! corner`, the paper's; `random` or `row` spread them out), d_cr = 10, H = 200. Standard
//! deviation of discounted reward across robots, and coverage.
//! Every setting runs the full number of trials.

use std::path::Path;

use anyhow::Result;
use marlas_agent::ControllerKind;
use marlas_coordinator::plan::FailurePlan;
use marlas_shared::config::ModelConfig;

use super::report::{self, COVERAGE, FRACTION, REWARD, STD};
use super::{Ctx, Method, Setting, run_all};

/// (N, map side): side = round(18 sqrt(N)), the paper's 26 for 2, 40 for 5 and 80 for 20.
pub const SIZES: [(usize, usize); 5] = [(2, 26), (5, 40), (10, 57), (15, 69), (20, 80)];

/// The methods; DARP only from the corner: from spread-out starts at N = 20 its area division
/// does not always converge (a disconnected region), which would end the experiment.
pub fn methods(ctx: &Ctx) -> Result<Vec<Method>> {
    let mut methods = vec![
        ctx.brain("marlas", ControllerKind::Marlas, None)?,
        ctx.brain("independent", ControllerKind::Independent, None)?,
        ctx.brain("lookahead", ControllerKind::Lookahead, None)?,
        ctx.brain("greedy", ControllerKind::Greedy, None)?,
    ];
    if ctx.args.start == "corner" {
        methods.push(ctx.brain("darp", ControllerKind::Darp, None)?);
    }
    methods.push(ctx.brain("maxima", ControllerKind::Maxima, None)?);
    Ok(methods)
}

pub fn settings(ctx: &Ctx) -> Result<Vec<Setting>> {
    let sizes: &[(usize, usize)] = if ctx.args.quick { &SIZES[..2] } else { &SIZES };
    sizes
        .iter()
        .map(|&(n, side)| {
            let cfg = ModelConfig { agents: n, horizon: ctx.horizon(200), ..ModelConfig::default() };
            Ok(Setting::new(
                format!("N={n} {side}x{side}"),
                n as f64,
                ctx.reef(side),
                cfg,
                &ctx.args.start,
                FailurePlan::default(),
            )
            .trials(ctx.trials()))
        })
        .collect()
}

pub fn run(ctx: &Ctx, dir: &Path, methods: &[Method], settings: &[Setting]) -> Result<()> {
    let rows: Vec<_> = run_all("team-size", methods, settings, false)?.into_iter().map(|(r, _)| r).collect();
    report::write_rows(dir, "team-size", &rows)?;
    let note = format!(
        "Reef field scaled with sqrt(N), robots from {}, d_cr = 10, H = {}; {} trials per setting and method. \
         Coverage = collected / sum of the N*H best cell values.",
        match ctx.args.start.as_str() {
            "corner" => "the upper-left cell",
            "row" => "a row along the top edge",
            _ => "random cells drawn from each trial's seed",
        },
        settings[0].cfg().horizon,
        ctx.trials(),
    );
    report::write_table(
        dir,
        "team-size: scaling the team and the map",
        &note,
        &report::table(&rows, &[STD, COVERAGE, REWARD, FRACTION]),
    )?;
    report::line_plot(dir, "team_size_std.png", "Std of discounted reward across robots", "robots N", &rows, STD)?;
    report::line_plot(dir, "team_size_coverage.png", "Coverage", "robots N", &rows, COVERAGE)?;
    Ok(())
}
