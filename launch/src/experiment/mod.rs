//! `marlas experiment NAME`: the paper's experiments, each one command writing `results.csv` (one
//! row per trial), `table.md` (mean and 95% CI per method and setting, with each method's
//! fraction of the upper bound) and its plots. Trials run in-process and in parallel (rayon);
//! every method of a setting runs on the same seeds, hence the same start cells and noise.
//!
//! This file holds what all experiments share: the flags, methods, settings, one trial, and the
//! parallel runner. Each experiment is one file; `report` writes tables, plots and REPORT.md.

mod comm_failure;
mod compare;
mod distributed;
mod online;
mod radius;
pub mod report;
mod robot_failure;
mod team_size;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use marlas_agent::{Controller, Selection};
use marlas_coordinator::metrics;
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::world::{TickRecord, Truth, World};
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::TimeVaryingMog;
use marlas_shared::rng::{Stream, stream};
use rayon::prelude::*;

use crate::episode::{self, Observer};
use crate::oracle;

/// Every experiment's name, in the order `all` runs them.
pub const NAMES: [&str; 6] = ["compare", "team-size", "radius", "comm-failure", "robot-failure", "online"];

#[derive(Debug, Clone, Args)]
pub struct ExperimentArgs {
    /// compare | team-size | radius | comm-failure | robot-failure | online | all
    pub name: String,
    /// Trials (seeds) per method and setting
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u64).range(1..))]
    pub trials: u64,
    /// Output folder (`all` writes one sub-folder per experiment and REPORT.md)
    #[arg(long, default_value = "out/experiment")]
    pub out: PathBuf,
    /// Small settings for CI: at most 3 trials, short horizons, fewer settings
    #[arg(long)]
    pub quick: bool,
    /// Folder holding the real fields (etopo1_barbados_depth_60.csv, andros_reef_lum_50.csv)
    #[arg(long, default_value = "../shared/data")]
    pub data_dir: PathBuf,
    /// `compare` on this field file instead of the four test fields (repeatable; .csv, .npy,
    /// .png or GeoTIFF, resampled to 30x30, nodata cells are walls)
    #[arg(long = "field")]
    pub fields: Vec<PathBuf>,
    /// MARLAS policy (default: the shipped one)
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Independent-baseline policy (default: the shipped one)
    #[arg(long)]
    pub independent_policy: Option<PathBuf>,
    /// Also run the first seeds of every brain method and setting through `marlas run` (a
    /// coordinator and N agent processes over Zenoh) and fail unless they agree with in-process
    #[arg(long)]
    pub distributed: bool,
    /// Seeds per brain method and setting that --distributed runs as processes
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u64).range(1..))]
    pub distributed_trials: u64,
}

/// A method as the experiments run it.
#[derive(Debug, Clone)]
pub enum Method {
    /// Every robot runs `controller`; `history` overrides l.
    Brain { label: String, controller: Controller, history: Option<usize> },
    /// The centralised planner that sees the truth.
    Oracle,
}

impl Method {
    pub fn label(&self) -> &str {
        match self {
            Method::Brain { label, .. } => label,
            Method::Oracle => "oracle",
        }
    }
}

/// Where the true field of a trial comes from.
#[derive(Debug, Clone)]
pub enum Source {
    Fixed(Truth),
    /// A changing mixture of Gaussians with the trial's seed (`online`).
    Moving {
        side: usize,
        components: usize,
    },
}

impl Source {
    fn truth(&self, seed: u64) -> Truth {
        match self {
            Source::Fixed(t) => t.clone(),
            Source::Moving { side, components } => Truth::Varying(TimeVaryingMog::new(*side, *side, *components, seed)),
        }
    }
}

/// One setting of an experiment (a field, a team size, a radius, a failure scenario...).
#[derive(Debug, Clone)]
pub struct Setting {
    pub label: String,
    /// The setting's position on a line plot's x axis.
    pub x: f64,
    pub source: Source,
    pub cfg: ModelConfig,
    pub start: StartRule,
    pub plan: FailurePlan,
    /// Trials of this setting (the biggest team-size settings run fewer).
    pub trials: u64,
}

/// One trial's outcome: a row of `results.csv`.
#[derive(Debug, Clone)]
pub struct Row {
    pub setting: String,
    pub x: f64,
    pub method: String,
    pub seed: u64,
    pub summary: marlas_coordinator::Summary,
    pub bound: f64,
    /// Robot 0's collected data and its share of the best a single robot could collect in H
    /// moves (the survivor of `robot-failure`).
    pub robot0_collected: f64,
    pub robot0_coverage: f64,
}

impl Row {
    pub fn fraction(&self) -> f64 {
        if self.bound > 0.0 { self.summary.discounted_reward / self.bound } else { 0.0 }
    }
}

/// Per-tick curves of one trial (index t = after move t+1).
#[derive(Debug, Clone, Default)]
pub struct Curves {
    pub discounted: Vec<f64>,
    pub collected: Vec<f64>,
    pub overlap_pct: Vec<f64>,
    pub robot0: Vec<f64>,
}

/// Records robot 0's data always, and the curves when asked.
struct Recorder {
    curves: Option<Curves>,
    robot0: f64,
}

impl Observer for Recorder {
    fn tick(&mut self, world: &World, rec: &TickRecord) {
        self.robot0 += rec.data.first().copied().unwrap_or(0.0);
        if let Some(c) = &mut self.curves {
            c.discounted.push(rec.discounted_total);
            c.collected.push(rec.collected_total);
            let overlap = metrics::pairwise_overlap(world.grid(), world.trajectories());
            c.overlap_pct.push(100.0 * overlap / f64::from(rec.tick + 1));
            c.robot0.push(self.robot0);
        }
    }
}

/// Runs one trial of `method` in `setting` with `seed`.
pub fn trial(method: &Method, setting: &Setting, seed: u64, want_curves: bool) -> Result<(Row, Option<Curves>)> {
    let truth = setting.source.truth(seed);
    let grid = truth.at(0).grid();
    let walls = marlas_shared::Walls::of(&truth.at(0));
    debug_assert_eq!(walls.grid(), grid);
    let starts = setting.start.cells_on(&walls, setting.cfg.agents, &mut stream(seed, Stream::Starts))?;
    let mut cfg = setting.cfg.clone();
    if let Method::Brain { history: Some(l), .. } = method {
        cfg.history_len = *l;
    }
    let mut world = World::new(truth.clone(), cfg.clone(), starts.clone(), seed, setting.plan.clone());
    let mut rec = Recorder { curves: want_curves.then(Curves::default), robot0: 0.0 };
    match method {
        Method::Brain { controller, .. } => {
            episode::run(&mut world, controller, Selection::Argmax, false, &mut rec)
                .with_context(|| format!("{} in setting {}", method.label(), setting.label))?;
        }
        Method::Oracle => oracle::run(&mut world, cfg.gamma, oracle::DEPTH, &mut rec),
    }
    let summary = world.summary(method.label(), &setting.label);
    let bound = oracle::upper_bound(&truth, &setting.cfg, &starts);
    let single = metrics::coverage_bound(truth.at(0).data(), grid, &starts, cfg.horizon as usize);
    let row = Row {
        setting: setting.label.clone(),
        x: setting.x,
        method: method.label().to_string(),
        seed,
        summary,
        bound,
        robot0_collected: rec.robot0,
        robot0_coverage: if single > 0.0 { rec.robot0 / single } else { 0.0 },
    };
    Ok((row, rec.curves))
}

/// Every (method, setting, seed) trial, in parallel, with a progress bar; results in job order.
pub fn run_all(
    name: &str,
    methods: &[Method],
    settings: &[Setting],
    want_curves: bool,
) -> Result<Vec<(Row, Option<Curves>)>> {
    let jobs: Vec<(&Method, &Setting, u64)> = settings
        .iter()
        .flat_map(|s| methods.iter().flat_map(move |m| (0..s.trials).map(move |seed| (m, s, seed))))
        .collect();
    let bar = crate::progress::bar(jobs.len() as u64, name, "trials");
    let out: Result<Vec<_>> = jobs
        .par_iter()
        .map(|(m, s, seed)| {
            let r = trial(m, s, *seed, want_curves);
            bar.inc(1);
            r
        })
        .collect();
    bar.finish_and_clear();
    out
}

/// What the experiments share: flags, the shipped (or given) policies, the fields folder.
pub struct Ctx<'a> {
    pub args: &'a ExperimentArgs,
    pub marlas: Controller,
    pub independent: Controller,
}

impl Ctx<'_> {
    pub fn trials(&self) -> u64 {
        if self.args.quick { self.args.trials.min(3) } else { self.args.trials }
    }
    pub fn horizon(&self, full: u32) -> u32 {
        if self.args.quick { full.min(50) } else { full }
    }
    pub fn brain(&self, label: &str, name: &str, history: Option<usize>) -> Result<Method> {
        let controller = match name {
            "marlas" => self.marlas.clone(),
            "independent" => self.independent.clone(),
            other => Controller::from_name(other, None)?,
        };
        Ok(Method::Brain { label: label.to_string(), controller, history })
    }
    /// The reef field at `side`x`side`, as the paper's scaling experiments use.
    pub fn reef(&self, side: usize) -> Result<Truth> {
        let p = self.args.data_dir.join("andros_reef_lum_50.csv");
        Ok(Truth::Static(
            marlas_shared::field::load_resampled(&p, side, side).with_context(|| format!("field {}", p.display()))?,
        ))
    }
}

/// Runs experiment `args.name` (or all of them); returns the folders written.
pub fn run(args: &ExperimentArgs) -> Result<Vec<PathBuf>> {
    let ctx = Ctx {
        args,
        marlas: Controller::from_name("marlas", args.policy.as_deref())?,
        independent: Controller::from_name("independent", args.independent_policy.as_deref())?,
    };
    let names: Vec<&str> = match args.name.as_str() {
        "all" => NAMES.to_vec(),
        n if NAMES.contains(&n) => vec![n],
        other => bail!("unknown experiment '{other}': use {} or all", NAMES.join(", ")),
    };
    if !args.fields.is_empty() && !names.contains(&"compare") {
        bail!("--field applies to the compare experiment (and `marlas evaluate`), not to {}", args.name);
    }
    let mut done = Vec::new();
    for name in &names {
        let dir = if args.name == "all" { args.out.join(name) } else { args.out.clone() };
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let started = std::time::Instant::now();
        run_one(&ctx, name, &dir)?;
        eprintln!("{name}: done in {:.1} s, outputs in {}", started.elapsed().as_secs_f64(), dir.display());
        done.push(dir);
    }
    if args.name == "all" {
        report::write_report(&args.out, &names)?;
    }
    Ok(done)
}

/// The methods and settings of experiment `name`.
fn plan(ctx: &Ctx, name: &str) -> Result<(Vec<Method>, Vec<Setting>)> {
    Ok(match name {
        "compare" => (compare::methods(ctx)?, compare::settings(ctx)?),
        "team-size" => (team_size::methods(ctx)?, team_size::settings(ctx)?),
        "radius" => (radius::methods(ctx)?, radius::settings(ctx)?),
        "comm-failure" => (comm_failure::methods(ctx)?, comm_failure::settings(ctx)?),
        "robot-failure" => (robot_failure::methods(ctx)?, robot_failure::settings(ctx)?),
        "online" => (online::methods(ctx)?, online::settings(ctx)?),
        other => bail!("unknown experiment '{other}'"),
    })
}

fn run_one(ctx: &Ctx, name: &str, dir: &Path) -> Result<()> {
    let (methods, settings) = plan(ctx, name)?;
    match name {
        "compare" => compare::run(ctx, dir, &methods, &settings)?,
        "team-size" => team_size::run(ctx, dir, &methods, &settings)?,
        "radius" => radius::run(ctx, dir, &methods, &settings)?,
        "comm-failure" => comm_failure::run(ctx, dir, &methods, &settings)?,
        "robot-failure" => robot_failure::run(ctx, dir, &methods, &settings)?,
        _ => online::run(ctx, dir, &methods, &settings)?,
    }
    if ctx.args.distributed {
        distributed::run(ctx, name, dir, &methods, &settings)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
