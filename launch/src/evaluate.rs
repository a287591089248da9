//! `marlas evaluate`: the quality table of the training issue. Argmax deployment of each
//! controller on the training setting and the four test fields (c-shape, reaction-diffusion,
//! Barbados bathymetry, Andros reef; 30x30), from three start layouts (robot i at row 0, column 2i;
//! all in the upper-left corner; random cells drawn from the trial's seed), over the same seeds
//! for every method. Reports the mean team discounted reward with its 95% confidence interval,
//! stalls, and MARLAS's geometric-mean ratio to every other method over the test-field settings.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use marlas_agent::{Controller, Selection};
use marlas_coordinator::csv_rows::{self, Shown};
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::world::{TickRecord, Truth, World};
use marlas_shared::config::{ActRule, ModelConfig, StartRule};
use marlas_shared::field::{self, Field};
use marlas_shared::rng::{Stream, stream};
use rayon::prelude::*;
use serde::Serialize;

use crate::episode::{self, Observer};
use crate::stats::mean_ci;

/// A robot has stalled when, over the last `STALL_TICKS` ticks, it collected nothing and stayed
/// among at most `STALL_CELLS` distinct cells (parked or oscillating on consumed cells), while at
/// least 10% of the field's starting value was still unconsumed. Crossing a consumed area on the
/// way to value visits a new cell every tick and is not a stall.
pub const STALL_TICKS: usize = 20;
pub const STALL_CELLS: usize = 8;

struct StallWatch {
    recent: Vec<std::collections::VecDeque<(marlas_shared::Cell, bool)>>,
    stalled: Vec<bool>,
    threshold: f64,
}

impl Observer for StallWatch {
    fn tick(&mut self, world: &World, rec: &TickRecord) {
        let open = world.remaining_value() >= self.threshold;
        for (i, d) in rec.data.iter().enumerate() {
            let q = &mut self.recent[i];
            if q.len() == STALL_TICKS {
                q.pop_front();
            }
            q.push_back((world.positions()[i], *d == 0.0));
            if open && world.is_active(i as u16) && q.len() == STALL_TICKS && q.iter().all(|e| e.1) {
                let mut cells: Vec<_> = q.iter().map(|e| e.0).collect();
                cells.sort();
                cells.dedup();
                if cells.len() <= STALL_CELLS {
                    self.stalled[i] = true;
                }
            }
        }
    }
}

#[derive(Debug, Clone, Args)]
pub struct EvalArgs {
    /// Trials (seeds) per method, field and start layout
    #[arg(long, default_value_t = 40, value_parser = clap::value_parser!(u64).range(1..))]
    pub trials: u64,
    /// MARLAS policy (default: the shipped one)
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Independent-baseline policy (default: the shipped one)
    #[arg(long)]
    pub independent_policy: Option<PathBuf>,
    /// Methods to compare (`marlas-noguard`: the shipped network with the stall guard off;
    /// `marlas-blind`: the shipped network with its teammate-belief inputs zeroed)
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "marlas,marlas-blind,independent,greedy,maxima,lookahead,random"
    )]
    pub methods: Vec<String>,
    /// Start layouts to evaluate
    #[arg(long, value_delimiter = ',', default_value = "row,corner,random")]
    pub starts: Vec<String>,
    /// Depth d of the lookahead baseline
    #[arg(long, default_value_t = ModelConfig::default().lookahead_depth)]
    pub lookahead_depth: u32,
    /// Deployment rule of the learned policies (argmax, sample, split; docs/MODEL.md)
    #[arg(long, default_value_t = ModelConfig::default().act)]
    pub act: ActRule,
    /// The first ticks to which --act sample or split applies
    #[arg(long, default_value_t = ModelConfig::default().act_ticks)]
    pub act_ticks: u32,
    /// Folder holding the real fields (etopo1_barbados_depth_60.csv, andros_reef_lum_50.csv)
    #[arg(long, default_value = "../shared/data")]
    pub data_dir: PathBuf,
    /// Evaluate on this field file instead of the built-in ones (repeatable; .csv, .npy, .png or
    /// GeoTIFF, resampled to 30x30, nodata cells are walls)
    #[arg(long = "field")]
    pub fields: Vec<PathBuf>,
    /// Stall-guard window of the learned policies, 0 = off (the network alone)
    #[arg(long, default_value_t = ModelConfig::default().stall_guard)]
    pub stall_guard: u32,
    /// Print only the MARLAS policy's validation score (what selects checkpoints in training, on
    /// seeds 0-3; validation fields only, never a test field) on these validation settings, and
    /// its mean and 95% CI over --trials seeds (per-seed scores in validation.csv)
    #[arg(long, value_enum)]
    pub validation: Option<crate::train::Validation>,
    /// Output folder for results.csv and table.md
    #[arg(long, default_value = "out/evaluate")]
    pub out: PathBuf,
}

/// The fields an evaluation runs on: the user's files (`--field`, each resampled to 30x30 and
/// named by its file stem; nodata cells are walls), or else the training field and the four
/// test fields.
pub fn fields_for(data_dir: &Path, given: &[PathBuf]) -> Result<Vec<(String, Field)>> {
    if given.is_empty() {
        return test_fields(data_dir);
    }
    let s = field::TRAINING_SIZE;
    let mut out: Vec<(String, Field)> = Vec::with_capacity(given.len());
    for p in given {
        let f = field::load_resampled(p, s, s).with_context(|| format!("--field {}", p.display()))?;
        let stem = p.file_stem().map_or_else(|| "field".to_string(), |x| x.to_string_lossy().into_owned());
        let mut name = stem.clone();
        for k in 2.. {
            if !out.iter().any(|(n, _)| *n == name) {
                break;
            }
            name = format!("{stem}-{k}");
        }
        out.push((name, f));
    }
    Ok(out)
}

/// The named evaluation fields, all 30x30, normalised to max 1.
pub fn test_fields(data_dir: &Path) -> Result<Vec<(String, Field)>> {
    let s = field::TRAINING_SIZE;
    let load = |name: &str| -> Result<Field> {
        let p = data_dir.join(name);
        field::load_resampled(&p, s, s).with_context(|| format!("test field {}", p.display()))
    };
    Ok(vec![
        ("training".into(), field::training_field()),
        ("cshape".into(), field::cshape(s, s)),
        ("diffusion".into(), field::reaction_diffusion(s, s, 0)),
        ("bathymetry".into(), load("etopo1_barbados_depth_60.csv")?),
        ("reef".into(), load("andros_reef_lum_50.csv")?),
    ])
}

/// One trial's outcome.
#[derive(Debug, Clone)]
pub struct Trial {
    pub method: String,
    pub field: String,
    pub start: String,
    pub seed: u64,
    pub discounted_reward: f64,
    pub pairwise_overlap: f64,
    pub coverage: f64,
    pub stalled_robots: usize,
}

/// One line of `results.csv`: one trial.
#[derive(Default, Serialize)]
struct TrialRow<'a> {
    method: &'a str,
    field: &'a str,
    start: &'a str,
    seed: u64,
    discounted_reward: Shown<f64>,
    pairwise_overlap: Shown<f64>,
    coverage: Shown<f64>,
    stalled_robots: usize,
}

impl<'a> From<&'a Trial> for TrialRow<'a> {
    fn from(t: &'a Trial) -> Self {
        Self {
            method: &t.method,
            field: &t.field,
            start: &t.start,
            seed: t.seed,
            discounted_reward: Shown(t.discounted_reward),
            pairwise_overlap: Shown(t.pairwise_overlap),
            coverage: Shown(t.coverage),
            stalled_robots: t.stalled_robots,
        }
    }
}

/// One line of `validation.csv`.
#[derive(Default, Serialize)]
struct SeedScore {
    seed: usize,
    score: Shown<f64>,
}

/// Runs one deployment episode of `controller` (argmax, or `cfg.act` in the first ticks).
pub fn trial(
    controller: &Controller,
    field: &Field,
    cfg: &ModelConfig,
    rule: &StartRule,
    seed: u64,
) -> Result<(marlas_coordinator::Summary, usize)> {
    let starts = rule.cells_on(&marlas_shared::Walls::of(field), cfg.agents, &mut stream(seed, Stream::Starts))?;
    let mut world = World::new(Truth::Static(field.clone()), cfg.clone(), starts, seed, FailurePlan::default());
    let n = cfg.agents;
    let mut watch =
        StallWatch { recent: vec![Default::default(); n], stalled: vec![false; n], threshold: 0.1 * field.sum() };
    episode::run(&mut world, controller, Selection::Argmax, false, &mut watch)
        .context("the robots refused the setup")?;
    Ok((world.summary(controller.name(), "eval"), watch.stalled.iter().filter(|s| **s).count()))
}

pub fn run(args: &EvalArgs) -> Result<Vec<Trial>> {
    if let Some(v) = args.validation {
        return validation(args, v).map(|()| Vec::new());
    }
    let fields = fields_for(&args.data_dir, &args.fields)?;
    // (label, controller, configuration): `marlas-noguard` is the shipped network with the stall
    // guard off, so one table shows what the guard changes.
    if args.trials == 0 {
        bail!("--trials must be at least 1");
    }
    let guarded = ModelConfig {
        stall_guard: args.stall_guard,
        lookahead_depth: args.lookahead_depth,
        act: args.act,
        act_ticks: args.act_ticks,
        ..ModelConfig::default()
    };
    guarded.validate(fields[0].1.grid()).context("impossible evaluation settings")?;
    let methods: Vec<(String, Controller, ModelConfig)> = args
        .methods
        .iter()
        .map(|m| {
            let c = match m.as_str() {
                "marlas" | "marlas-noguard" => Controller::from_name("marlas", args.policy.as_deref()),
                "marlas-blind" => Controller::from_name(m, args.policy.as_deref()),
                "independent" => Controller::from_name(m, args.independent_policy.as_deref()),
                other => Controller::from_name(other, None),
            }?;
            let cfg =
                if m == "marlas-noguard" { ModelConfig { stall_guard: 0, ..guarded.clone() } } else { guarded.clone() };
            Ok((m.clone(), c, cfg))
        })
        .collect::<Result<_>>()?;
    let rules: Vec<(&str, StartRule)> = args
        .starts
        .iter()
        .map(|s| match s.as_str() {
            "row" => Ok(("row", StartRule::Row)),
            "corner" => Ok(("corner", StartRule::Corner)),
            "random" => Ok(("random", StartRule::Random)),
            other => bail!("--starts: unknown start layout '{other}': use row, corner or random"),
        })
        .collect::<Result<_>>()?;
    let mut jobs = Vec::new();
    for (label, c, cfg) in &methods {
        for (fname, f) in &fields {
            for (rname, rule) in &rules {
                for seed in 0..args.trials {
                    jobs.push((label, c, cfg, fname, f, *rname, rule, seed));
                }
            }
        }
    }
    let trials: Vec<Trial> = jobs
        .par_iter()
        .map(|(label, c, cfg, fname, f, rname, rule, seed)| {
            let (s, stalled) = trial(c, f, cfg, rule, *seed)?;
            Ok(Trial {
                method: label.to_string(),
                field: fname.to_string(),
                start: rname.to_string(),
                seed: *seed,
                discounted_reward: s.discounted_reward,
                pairwise_overlap: s.pairwise_overlap,
                coverage: s.coverage,
                stalled_robots: stalled,
            })
        })
        .collect::<Result<_>>()?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    csv_rows::write(&args.out.join("results.csv"), trials.iter().map(TrialRow::from))?;
    let starts: Vec<&str> = rules.iter().map(|(n, _)| *n).collect();
    let mut table = table(&trials, &args.methods, &fields, &starts);
    table.push_str(&ratios(&trials, &args.methods, &fields, &starts));
    marlas_coordinator::output::write_atomic(&args.out.join("table.md"), table.as_bytes())?;
    print!("{table}");
    Ok(trials)
}

/// `--validation`: the training score (seeds 0-3) and the mean with its 95% CI over `--trials`
/// seeds of the MARLAS policy with the network alone (stall guard off) and the deployment rule.
fn validation(args: &EvalArgs, v: crate::train::Validation) -> Result<()> {
    let c = Controller::from_name("marlas", args.policy.as_deref())?;
    let cfg = ModelConfig { stall_guard: 0, act: args.act, act_ticks: args.act_ticks, ..ModelConfig::default() };
    cfg.validate(marlas_shared::Grid::new(30, 30)).context("impossible validation settings")?;
    println!("validation ({v:?}, network alone, act {}): {:.4}", args.act, crate::train::validate_with(&c, &cfg, v));
    let per_seed = crate::train::validate_seeds(&c, &cfg, v, args.trials);
    let (mean, ci) = mean_ci(&per_seed);
    println!("over {} seeds: {mean:.4} ± {ci:.4} (95% CI)", args.trials);
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let rows = per_seed.iter().enumerate().map(|(seed, &score)| SeedScore { seed, score: Shown(score) });
    csv_rows::write(&args.out.join("validation.csv"), rows)?;
    Ok(())
}

/// The markdown table: one row per field and start layout, mean +- 95% CI per method, and
/// the number of stalled robot-episodes.
pub fn table(trials: &[Trial], methods: &[String], fields: &[(String, Field)], starts: &[&str]) -> String {
    let mut s = String::from("| field | start |");
    for m in methods {
        s.push_str(&format!(" {m} |"));
    }
    s.push_str(" stalls (");
    s.push_str(&methods.join("/"));
    s.push_str(") |\n|---|---|");
    for _ in methods {
        s.push_str("---|");
    }
    s.push_str("---|\n");
    for (fname, _) in fields {
        for &start in starts {
            s.push_str(&format!("| {fname} | {start} |"));
            let mut stalls = Vec::new();
            for m in methods {
                let sel: Vec<&Trial> =
                    trials.iter().filter(|t| &t.method == m && &t.field == fname && t.start == start).collect();
                let v: Vec<f64> = sel.iter().map(|t| t.discounted_reward).collect();
                let (mean, ci) = mean_ci(&v);
                s.push_str(&format!(" {mean:.3} ± {ci:.3} |"));
                stalls.push(sel.iter().map(|t| t.stalled_robots).sum::<usize>().to_string());
            }
            s.push_str(&format!(" {} |\n", stalls.join("/")));
        }
    }
    s
}

/// The mean of a method's discounted reward in one setting.
fn setting_mean(trials: &[Trial], method: &str, field: &str, start: &str) -> f64 {
    let v: Vec<f64> = trials
        .iter()
        .filter(|t| t.method == method && t.field == field && t.start == start)
        .map(|t| t.discounted_reward)
        .collect();
    mean_ci(&v).0
}

/// Below the table: the first method's geometric-mean ratio to each other method over the test
/// fields (every field but the training map) and start layouts, and its mean pair-wise overlap.
pub fn ratios(trials: &[Trial], methods: &[String], fields: &[(String, Field)], starts: &[&str]) -> String {
    let Some(first) = methods.first() else { return String::new() };
    let settings: Vec<(&str, &str)> = fields
        .iter()
        .filter(|(f, _)| f != "training")
        .flat_map(|(f, _)| starts.iter().map(move |s| (f.as_str(), *s)))
        .collect();
    if settings.is_empty() {
        return String::new();
    }
    let mut out = format!("\nGeometric mean of {first} / method over the {} test-field settings:", settings.len());
    for m in methods.iter().skip(1) {
        let logs: f64 = settings
            .iter()
            .map(|(f, s)| (setting_mean(trials, first, f, s) / setting_mean(trials, m, f, s)).ln())
            .sum();
        out.push_str(&format!(" {m} {:.3};", (logs / settings.len() as f64).exp()));
    }
    out.push_str("\nMean pair-wise overlap over those settings:");
    for m in methods {
        let v: Vec<f64> = trials
            .iter()
            .filter(|t| &t.method == m && settings.contains(&(t.field.as_str(), t.start.as_str())))
            .map(|t| t.pairwise_overlap)
            .collect();
        out.push_str(&format!(" {m} {:.2};", mean_ci(&v).0));
    }
    out.push('\n');
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--field`: the user's files replace the built-in fields, named by stem (made unique); a
    /// bad file is refused naming the flag and the file.
    #[test]
    fn user_fields_replace_the_built_in_ones() {
        let d = std::env::temp_dir().join(format!("marlas-evalf-{}", std::process::id()));
        std::fs::create_dir_all(d.join("b")).unwrap();
        for p in [d.join("x.csv"), d.join("b/x.csv")] {
            std::fs::write(&p, "1,2,3\n4,5,6\n").unwrap();
        }
        let got = fields_for(Path::new("/nowhere"), &[d.join("x.csv"), d.join("b/x.csv")]).unwrap();
        let names: Vec<&str> = got.iter().map(|(n, _)| n.as_str()).collect();
        assert_eq!(names, ["x", "x-2"]);
        assert_eq!(got[0].1.grid(), marlas_shared::Grid::new(30, 30));
        std::fs::write(d.join("bad.csv"), "1,2\n3\n").unwrap();
        let e = format!("{:#}", fields_for(Path::new("/nowhere"), &[d.join("bad.csv")]).unwrap_err());
        assert!(e.contains("--field") && e.contains("bad.csv") && e.contains("ragged"), "{e}");
    }

    /// The shipped network alone loops on consumed cells in this episode (two robots, found by
    /// `marlas evaluate --methods marlas-noguard`); the stall guard takes both out, and changes
    /// nothing in an episode where no robot loops.
    #[test]
    fn the_stall_guard_ends_the_shipped_networks_loops() {
        let marlas = Controller::from_name("marlas", None).unwrap();
        let field = field::training_field();
        // Under the paper's argmax rule (the split rule, default since, changes this episode).
        let on = ModelConfig { act: ActRule::Argmax, ..ModelConfig::default() };
        let off = ModelConfig { stall_guard: 0, ..on.clone() };
        let (_, stalled_off) = trial(&marlas, &field, &off, &StartRule::Row, 8).unwrap();
        let (_, stalled_on) = trial(&marlas, &field, &on, &StartRule::Row, 8).unwrap();
        assert_eq!((stalled_off, stalled_on), (2, 0));
        // Seed 0 has no loop: the guard never acts, so the episode is the same.
        let (a, sa) = trial(&marlas, &field, &off, &StartRule::Row, 0).unwrap();
        let (b, sb) = trial(&marlas, &field, &on, &StartRule::Row, 0).unwrap();
        assert_eq!((sa, sb), (0, 0));
        assert_eq!(a.discounted_reward, b.discounted_reward);
    }
}
