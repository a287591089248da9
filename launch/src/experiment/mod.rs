//! `marlas experiment NAME`: the paper's experiments, each one command writing `results.csv` (one
//! row per trial), `table.md` (mean and 95% CI per method and setting, with each method's
//! fraction of the upper bound) and its plots. Trials run in-process and in parallel (rayon);
//! every method of a setting runs on the same seeds, hence the same start cells and noise.
//!
//! This file holds what all experiments share: the flags, methods, settings, one trial, and the
//! parallel runner. Each experiment is one file; `report` writes tables, plots and REPORT.md.

mod comm_failure;
mod compare;
#[cfg(feature = "net")]
mod distributed;
mod online;
mod radius;
pub mod report;
mod robot_failure;
mod team_size;

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use marlas_agent::{Controller, ControllerKind, Selection};
use marlas_coordinator::metrics;
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::scenario::{self, RunArgs, Scenario, ScenarioError};
use marlas_coordinator::world::{TickRecord, Truth, World};
use marlas_shared::Grid;
use marlas_shared::config::ModelConfig;
use marlas_shared::geo::GeoRef;
use rayon::prelude::*;

use crate::episode::{self, Observer};
use crate::oracle;
use crate::stall::StallWatch;

/// Every experiment's name, in the order `all` runs them.
pub const NAMES: [&str; 6] = ["compare", "team-size", "radius", "comm-failure", "robot-failure", "online"];

/// Which experiment `marlas experiment` runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Experiment {
    /// Every method on the four test fields (paper Fig. 4)
    Compare,
    /// Team size N with map side growing as sqrt(N) (paper Fig. 6)
    TeamSize,
    /// The communication radius (paper Fig. 7)
    Radius,
    /// Communication and estimation failures (paper Fig. 8 a, b)
    CommFailure,
    /// Robots that stop (paper Fig. 8 c)
    RobotFailure,
    /// A changing field with fresh priors (paper Fig. 9)
    Online,
    /// All of them, and REPORT.md
    All,
}

impl Experiment {
    /// The experiments this one runs, by name (`all`: every one, in order).
    pub fn names(self) -> Vec<&'static str> {
        match self {
            Experiment::All => NAMES.to_vec(),
            one => vec![NAMES[one as usize]],
        }
    }
}

#[derive(Debug, Clone, Args)]
pub struct ExperimentArgs {
    /// The experiment
    #[arg(value_enum)]
    pub name: Experiment,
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
    /// Where the robots of `team-size` start: corner (all in the upper-left cell, the paper's),
    /// random (cells drawn from the trial's seed) or row
    #[arg(long, default_value = "corner", value_parser = ["corner", "random", "row"])]
    pub start: String,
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
    /// Every robot runs `controller` (under the rules its policy records); `history` overrides l,
    /// `stall_guard` the guard's window and `search` the decision-time search's weight.
    Brain {
        label: String,
        controller: Controller,
        history: Option<usize>,
        stall_guard: Option<u32>,
        search: Option<f64>,
    },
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

/// Where a setting's true field comes from, in a run spec's words: a generator (`mog`, `cshape`,
/// `diffusion`, `tvmog`) or a file, with its seed and grid size.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldRef {
    pub name: String,
    pub seed: u64,
    pub size: (usize, usize),
    /// The field seed is each trial's seed (a changing field drawn anew per trial, `online`).
    pub per_trial: bool,
}

impl FieldRef {
    /// A generated field.
    pub fn generated(name: &str, seed: u64, size: (usize, usize)) -> Self {
        Self { name: name.to_string(), seed, size, per_trial: false }
    }

    /// A field file, resampled to `size`.
    pub fn file(path: &Path, size: (usize, usize)) -> Self {
        Self { name: path.display().to_string(), seed: 0, size, per_trial: false }
    }

    /// The changing mixture of Gaussians, drawn from each trial's seed.
    pub fn moving(side: usize) -> Self {
        Self { name: "tvmog".to_string(), seed: 0, size: (side, side), per_trial: true }
    }
}

/// One setting of an experiment (a field, a team size, a radius, a failure scenario...): a run
/// spec without its seed. Every trial is `run` with the trial's seed (and method), resolved by
/// `Scenario::from_args` exactly as `marlas sim --spec` and `marlas run` resolve it, so the
/// in-process trial and its `--distributed` run are one description.
#[derive(Debug, Clone)]
pub struct Setting {
    pub label: String,
    /// The setting's position on a line plot's x axis.
    pub x: f64,
    /// The run of every trial but for the seed (and the controller, which the method sets).
    pub run: RunArgs,
    /// The field seed is each trial's seed.
    pub field_per_trial: bool,
    /// Trials of this setting.
    pub trials: u64,
    /// The true field, built once for all trials (unless it changes with the trial's seed).
    truth: std::sync::OnceLock<(Truth, Option<GeoRef>)>,
}

impl Setting {
    /// A setting on `field` with the model numbers `cfg`, start rule `start` (a `--start` value)
    /// and failure plan `plan`; every other flag at its default.
    pub fn new(
        label: impl Into<String>,
        x: f64,
        field: FieldRef,
        cfg: ModelConfig,
        start: &str,
        plan: FailurePlan,
    ) -> Self {
        let mut run = RunArgs::defaults();
        run.field = field.name;
        run.field_seed = field.seed;
        run.size = field.size;
        run.model = cfg;
        run.start = start.to_string();
        run.plan = (plan != FailurePlan::default()).then_some(plan);
        Self { label: label.into(), x, run, field_per_trial: field.per_trial, trials: 1, truth: Default::default() }
    }

    /// With `trials` trials.
    pub fn trials(mut self, trials: u64) -> Self {
        self.trials = trials;
        self
    }

    /// The model numbers of the setting.
    pub fn cfg(&self) -> &ModelConfig {
        &self.run.model
    }

    /// The trial's true field (`Scenario::from_args_with`): the setting's, built on first use,
    /// or the trial's own when the field seed follows the trial.
    fn truth(&self, a: &RunArgs, grid: Grid) -> Result<(Truth, Option<GeoRef>), ScenarioError> {
        if self.field_per_trial {
            return scenario::truth_of(a, grid);
        }
        if let Some(t) = self.truth.get() {
            return Ok(t.clone());
        }
        let t = scenario::truth_of(a, grid)?;
        Ok(self.truth.get_or_init(|| t).clone())
    }

    /// The run of one trial of `method`: the setting with the trial's seed and the method's
    /// overrides of the model numbers.
    pub fn trial_run(&self, method: &Method, seed: u64) -> RunArgs {
        let mut run = self.run.clone();
        run.seed = seed;
        if self.field_per_trial {
            run.field_seed = seed;
        }
        if let Method::Brain { controller, history, stall_guard, search, .. } = method {
            // A policy runs under the rules its file records.
            if let Some(rules) = controller.rules() {
                run.model.rules = rules.clone();
            }
            run.model.history_len = history.unwrap_or(run.model.history_len);
            run.model.rules.stall_guard = stall_guard.unwrap_or(run.model.rules.stall_guard);
            run.model.rules.search = search.unwrap_or(run.model.rules.search);
        }
        run
    }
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
    /// Robots that stalled (`stall::StallWatch`).
    pub stalled_robots: usize,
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
    stalls: StallWatch,
}

impl Observer for Recorder {
    fn tick(&mut self, world: &World, rec: &TickRecord) {
        self.robot0 += rec.data.first().copied().unwrap_or(0.0);
        self.stalls.tick(world, rec);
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
    let sc = Scenario::from_args_with(&setting.trial_run(method, seed), |a, grid| setting.truth(a, grid))
        .with_context(|| format!("setting {} of {}", setting.label, method.label()))?;
    let mut world = sc.world();
    let mut rec = Recorder { curves: want_curves.then(Curves::default), robot0: 0.0, stalls: StallWatch::new(&world) };
    match method {
        Method::Brain { controller, .. } => {
            episode::run(&mut world, controller, Selection::Argmax, false, &mut rec)
                .with_context(|| format!("{} in setting {}", method.label(), setting.label))?;
        }
        Method::Oracle => oracle::run(&mut world, sc.config.gamma, oracle::DEPTH, &mut rec),
    }
    let summary = world.summary(method.label(), &setting.label);
    let bound = oracle::upper_bound(&sc.truth, &sc.config, &sc.starts);
    let grid = world.grid();
    let single = metrics::coverage_bound(sc.truth.at(0).data(), grid, &sc.starts, sc.config.horizon as usize);
    let row = Row {
        setting: setting.label.clone(),
        x: setting.x,
        method: method.label().to_string(),
        seed,
        summary,
        bound,
        robot0_collected: rec.robot0,
        robot0_coverage: if single > 0.0 { rec.robot0 / single } else { 0.0 },
        stalled_robots: rec.stalls.count(),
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
    pub fn brain(&self, label: &str, kind: ControllerKind, history: Option<usize>) -> Result<Method> {
        let controller = match kind {
            ControllerKind::Marlas => self.marlas.clone(),
            ControllerKind::Independent => self.independent.clone(),
            other => Controller::of(other, None)?,
        };
        Ok(Method::Brain { label: label.to_string(), controller, history, stall_guard: None, search: None })
    }
    /// The reef field at `side`x`side`, as the paper's scaling experiments use.
    pub fn reef(&self, side: usize) -> FieldRef {
        FieldRef::file(&self.args.data_dir.join("andros_reef_lum_50.csv"), (side, side))
    }
}

/// Runs experiment `args.name` (or all of them); returns the folders written.
pub fn run(args: &ExperimentArgs) -> Result<Vec<PathBuf>> {
    let ctx = Ctx {
        args,
        marlas: Controller::of(ControllerKind::Marlas, args.policy.as_deref())?,
        independent: Controller::of(ControllerKind::Independent, args.independent_policy.as_deref())?,
    };
    let names = args.name.names();
    let all = args.name == Experiment::All;
    if !args.fields.is_empty() && !names.contains(&"compare") {
        bail!("--field applies to the compare experiment (and `marlas evaluate`), not to {}", names[0]);
    }
    if args.start != "corner" && !names.contains(&"team-size") {
        bail!("--start applies to the team-size experiment, not to {}", names[0]);
    }
    if args.distributed && !cfg!(feature = "net") {
        bail!("--distributed runs trials through `marlas run`, and this marlas was built without it (feature `net`)");
    }
    let mut done = Vec::new();
    for name in &names {
        let dir = if all { args.out.join(name) } else { args.out.clone() };
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let started = std::time::Instant::now();
        run_one(&ctx, name, &dir)?;
        eprintln!("{name}: done in {:.1} s, outputs in {}", started.elapsed().as_secs_f64(), dir.display());
        done.push(dir);
    }
    if all {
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
    #[cfg(feature = "net")]
    if ctx.args.distributed {
        distributed::run(ctx, name, dir, &methods, &settings)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests;
