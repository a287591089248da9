//! `marlas evaluate`: the quality table of the training issue, as an experiment: every method on
//! the training setting and the four test fields (c-shape, reaction-diffusion, Barbados
//! bathymetry, Andros reef; 30x30), or on the user's `--field` files, from three start layouts
//! (robot i at row 0, column 2i; all in the upper-left corner; random cells drawn from the trial's
//! seed), over the same seeds for every method. Each (field, start layout) is an experiment
//! [`Setting`] run by [`experiment::run_all`]; this file adds the table: the mean team
//! discounted reward with its 95% confidence interval, stalls, and MARLAS's geometric-mean ratio
//! to every other method over the test-field settings.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use marlas_agent::{Controller, ControllerKind};
use marlas_coordinator::csv_rows::{self, Shown};
use marlas_coordinator::plan::FailurePlan;
use marlas_shared::config::ModelConfig;
use marlas_shared::field;

use serde::Serialize;

use crate::experiment::{self, FieldRef, Method, Setting};
use crate::stats::mean_ci;

/// A method `marlas evaluate` compares: a controller, or the MARLAS policy without one of its
/// deployment rules. Its names on the command line are the controllers' own, plus
/// `marlas-noguard` and `marlas-nosearch`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EvalMethod {
    /// A controller as deployed.
    Controller(ControllerKind),
    /// The MARLAS policy with the stall guard off.
    MarlasNoguard,
    /// The MARLAS policy without its decision-time search: the network alone.
    MarlasNosearch,
}

/// Every method, in the order `--help` lists them: the controllers, `marlas-noguard` and
/// `marlas-nosearch` after `marlas`.
static METHODS: std::sync::LazyLock<Vec<EvalMethod>> = std::sync::LazyLock::new(|| {
    let mut all: Vec<EvalMethod> = ControllerKind::ALL.into_iter().map(EvalMethod::Controller).collect();
    all.insert(1, EvalMethod::MarlasNoguard);
    all.insert(2, EvalMethod::MarlasNosearch);
    all
});

impl ValueEnum for EvalMethod {
    fn value_variants<'a>() -> &'a [Self] {
        &METHODS
    }

    fn to_possible_value(&self) -> Option<clap::builder::PossibleValue> {
        match self {
            EvalMethod::Controller(k) => k.to_possible_value(),
            EvalMethod::MarlasNoguard => Some(
                clap::builder::PossibleValue::new("marlas-noguard").help("The MARLAS policy with the stall guard off"),
            ),
            EvalMethod::MarlasNosearch => Some(
                clap::builder::PossibleValue::new("marlas-nosearch")
                    .help("The MARLAS policy without its decision-time search (rules.search = 0): the network alone"),
            ),
        }
    }
}

impl EvalMethod {
    /// The controller the method runs.
    pub fn kind(self) -> ControllerKind {
        match self {
            EvalMethod::Controller(k) => k,
            EvalMethod::MarlasNoguard | EvalMethod::MarlasNosearch => ControllerKind::Marlas,
        }
    }

    /// The method's name in tables.
    pub fn label(self) -> &'static str {
        match self {
            EvalMethod::Controller(k) => k.name(),
            EvalMethod::MarlasNoguard => "marlas-noguard",
            EvalMethod::MarlasNosearch => "marlas-nosearch",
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
    /// Methods to compare (`marlas-noguard`: the MARLAS policy with the stall guard off;
    /// `marlas-nosearch`: without its decision-time search; `marlas-blind`: the network with its
    /// teammate-belief inputs zeroed)
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "marlas,marlas-blind,independent,greedy,maxima,lookahead,random"
    )]
    pub methods: Vec<EvalMethod>,
    /// Start layouts to evaluate
    #[arg(long, value_delimiter = ',', default_value = "row,corner,random", value_parser = ["row", "corner", "random"])]
    pub starts: Vec<String>,
    /// Folder holding the real fields (etopo1_barbados_depth_60.csv, andros_reef_lum_50.csv; and
    /// the rasters of --validation families)
    #[arg(long, default_value = "../shared/data")]
    pub data_dir: PathBuf,
    /// Evaluate on this field file instead of the built-in ones (repeatable; .csv, .npy, .png or
    /// GeoTIFF, resampled to 30x30, nodata cells are walls)
    #[arg(long = "field")]
    pub fields: Vec<PathBuf>,
    /// The model numbers of every setting (N, H, d_cr, ..., the deployment rule and the stall
    /// guard); the defaults are the paper's training setting
    #[command(flatten)]
    pub model: ModelConfig,
    /// Print only the validation score of --validation-method (the MARLAS policy by default;
    /// what selects checkpoints in training, on seeds 0-3; validation fields only, never a test
    /// field) on these validation settings, and its mean and 95% CI over --trials seeds (per-seed
    /// scores in validation.csv, and per group of settings, one kind of field or one large team,
    /// in validation_groups.csv)
    #[arg(long, value_enum)]
    pub validation: Option<crate::train::Validation>,
    /// The method `--validation` scores (`marlas-blind` or `independent` show, on validation
    /// fields, what the teammate channel is worth; a planner such as `lookahead` is scored on the
    /// same settings and seeds)
    #[arg(long, value_enum, default_value = "marlas", requires = "validation")]
    pub validation_method: EvalMethod,
    /// With --validation: also score this policy file as the same method on the same seeds and
    /// print the paired differences (mean ± 95% CI, seeds better), overall, as a geometric-mean
    /// ratio and per group: the comparison that selects a network
    #[arg(long, requires = "validation")]
    pub against: Option<PathBuf>,
    /// Output folder for results.csv and table.md
    #[arg(long, default_value = "out/evaluate")]
    pub out: PathBuf,
}

/// The fields an evaluation runs on: the user's files (`--field`, each resampled to 30x30 and
/// named by its file stem; nodata cells are walls), or else the training field and the four
/// test fields. Every file is read once here, so a bad one is refused before any trial runs.
pub fn fields_for(data_dir: &Path, given: &[PathBuf]) -> Result<Vec<(String, FieldRef)>> {
    if given.is_empty() {
        return test_fields(data_dir);
    }
    let s = field::TRAINING_SIZE;
    let mut out: Vec<(String, FieldRef)> = Vec::with_capacity(given.len());
    for p in given {
        field::load_resampled(p, s, s).with_context(|| format!("--field {}", p.display()))?;
        let stem = p.file_stem().map_or_else(|| "field".to_string(), |x| x.to_string_lossy().into_owned());
        let mut name = stem.clone();
        for k in 2.. {
            if !out.iter().any(|(n, _)| *n == name) {
                break;
            }
            name = format!("{stem}-{k}");
        }
        out.push((name, FieldRef::file(p, (s, s))));
    }
    Ok(out)
}

/// The named evaluation fields, all 30x30, normalised to max 1.
pub fn test_fields(data_dir: &Path) -> Result<Vec<(String, FieldRef)>> {
    let s = field::TRAINING_SIZE;
    let file = |name: &str| -> Result<FieldRef> {
        let p = data_dir.join(name);
        field::load_resampled(&p, s, s).with_context(|| format!("test field {}", p.display()))?;
        Ok(FieldRef::file(&p, (s, s)))
    };
    Ok(vec![
        ("training".into(), FieldRef::generated("mog", field::TRAINING_SEED, (s, s))),
        ("cshape".into(), FieldRef::generated("cshape", 0, (s, s))),
        ("diffusion".into(), FieldRef::generated("diffusion", 0, (s, s))),
        ("bathymetry".into(), file("etopo1_barbados_depth_60.csv")?),
        ("reef".into(), file("andros_reef_lum_50.csv")?),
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
    /// The geometric mean over the settings on this seed.
    geometric: Shown<f64>,
}

/// One line of `validation_groups.csv`: a group's mean score on one seed.
#[derive(Default, Serialize)]
struct GroupScore<'a> {
    group: &'a str,
    seed: usize,
    score: Shown<f64>,
}

/// The methods of an evaluation, by name: `marlas-noguard` and `marlas-nosearch` are the MARLAS
/// policy with its stall guard or its decision-time search off, so one table shows what each
/// changes.
fn methods(args: &EvalArgs) -> Result<Vec<Method>> {
    args.methods
        .iter()
        .map(|&m| {
            let controller = Controller::of(m.kind(), policy_of(args, m.kind()))?;
            let stall_guard = (m == EvalMethod::MarlasNoguard).then_some(0);
            let search = (m == EvalMethod::MarlasNosearch).then_some(0.0);
            Ok(Method::Brain { label: m.label().to_string(), controller, history: None, stall_guard, search })
        })
        .collect()
}

/// The weights file a learned method of `args` runs (none: the shipped one).
fn policy_of(args: &EvalArgs, kind: ControllerKind) -> Option<&Path> {
    match kind {
        ControllerKind::Marlas | ControllerKind::MarlasBlind => args.policy.as_deref(),
        ControllerKind::Independent => args.independent_policy.as_deref(),
        _ => None,
    }
}

pub fn run(args: &EvalArgs) -> Result<Vec<Trial>> {
    if let Some(v) = args.validation {
        return validation(args, v).map(|()| Vec::new());
    }
    let fields = fields_for(&args.data_dir, &args.fields)?;
    let s = field::TRAINING_SIZE;
    args.model.validate(marlas_shared::Grid::new(s, s)).context("impossible evaluation settings")?;
    let methods = methods(args)?;
    // One setting per (field, start layout), labelled "field start".
    let mut settings = Vec::new();
    for (fname, f) in &fields {
        for start in &args.starts {
            let label = format!("{fname} {start}");
            let setting = Setting::new(label, 0.0, f.clone(), args.model.clone(), start, FailurePlan::default());
            settings.push(setting.trials(args.trials));
        }
    }
    let rows = experiment::run_all("evaluate", &methods, &settings, false)?;
    let place = |setting: &str| {
        let k = settings.iter().position(|x| x.label == setting).unwrap_or(0);
        (k / args.starts.len(), k % args.starts.len())
    };
    // Method, field, start and seed order, as the table reads.
    let mut keyed: Vec<((usize, usize, usize, u64), Trial)> = rows
        .into_iter()
        .map(|(r, _)| {
            let (fi, si) = place(&r.setting);
            let mi = args.methods.iter().position(|m| m.label() == r.method).unwrap_or(0);
            let t = Trial {
                method: r.method,
                field: fields[fi].0.clone(),
                start: args.starts[si].clone(),
                seed: r.seed,
                discounted_reward: r.summary.discounted_reward,
                pairwise_overlap: r.summary.pairwise_overlap,
                coverage: r.summary.coverage,
                stalled_robots: r.stalled_robots,
            };
            ((mi, fi, si, r.seed), t)
        })
        .collect();
    keyed.sort_by_key(|(k, _)| *k);
    let trials: Vec<Trial> = keyed.into_iter().map(|(_, t)| t).collect();
    write(args, &trials, &fields)?;
    Ok(trials)
}

/// `results.csv` and `table.md` in `--out`; the table is printed too.
fn write(args: &EvalArgs, trials: &[Trial], fields: &[(String, FieldRef)]) -> Result<()> {
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    csv_rows::write(&args.out.join("results.csv"), trials.iter().map(TrialRow::from))?;
    let names: Vec<&str> = fields.iter().map(|(n, _)| n.as_str()).collect();
    let starts: Vec<&str> = args.starts.iter().map(String::as_str).collect();
    let methods: Vec<String> = args.methods.iter().map(|m| m.label().to_string()).collect();
    let mut table = table(trials, &methods, &names, &starts);
    table.push_str(&ratios(trials, &methods, &names, &starts));
    marlas_shared::write_atomic(&args.out.join("table.md"), table.as_bytes())?;
    print!("{table}");
    Ok(())
}

/// `--validation`: the training score (seeds 0-3) and the mean with its 95% CI over `--trials`
/// seeds of `--validation-method` (the MARLAS policy by default) with the stall guard off and
/// the other rules as deployed (`marlas-nosearch`: the search off too).
fn validation(args: &EvalArgs, v: crate::train::Validation) -> Result<()> {
    let m = args.validation_method;
    let learned =
        matches!(m.kind(), ControllerKind::Marlas | ControllerKind::MarlasBlind | ControllerKind::Independent);
    if args.against.is_some() && !learned {
        bail!("--against compares two policy files: --validation-method {} has none", m.label());
    }
    let c = Controller::of(m.kind(), policy_of(args, m.kind()))?;
    let cfg = validation_model(&c, &args.model, m);
    cfg.validate(marlas_shared::Grid::new(30, 30)).context("impossible validation settings")?;
    let set = crate::train::ValidationSet::new(v, &args.data_dir, cfg.agents)?;
    // One pass over the seeds: the training score is seeds 0-3 of it.
    let all = crate::train::validate_detail(&c, &cfg, &set, args.trials.max(4));
    let score = all.training_score();
    let (act, search) = (cfg.rules.act, cfg.rules.search);
    println!("validation ({v:?}, {}, stall guard off, act {act}, search {search}): {score:.4}", m.label());
    let detail = all.first(args.trials as usize);
    let (mean, ci) = mean_ci(&detail.per_seed);
    println!("over {} seeds: {mean:.4} ± {ci:.4} (95% CI)", args.trials);
    let (geo, geo_ci) = mean_ci(&detail.geometric);
    println!("  geometric mean over the settings: {geo:.4} ± {geo_ci:.4}");
    for (group, scores) in &detail.groups {
        let (group_mean, group_ci) = mean_ci(scores);
        println!("  {group}: {group_mean:.4} ± {group_ci:.4}");
    }
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let rows = detail
        .per_seed
        .iter()
        .zip(&detail.geometric)
        .enumerate()
        .map(|(seed, (&score, &geometric))| SeedScore { seed, score: Shown(score), geometric: Shown(geometric) });
    csv_rows::write(&args.out.join("validation.csv"), rows)?;
    let rows = detail.groups.iter().flat_map(|(group, scores)| {
        scores.iter().enumerate().map(move |(seed, &score)| GroupScore { group, seed, score: Shown(score) })
    });
    csv_rows::write(&args.out.join("validation_groups.csv"), rows)?;
    if let Some(other) = &args.against {
        let b = Controller::of(m.kind(), Some(other.as_path()))?;
        let base = crate::train::validate_detail(&b, &validation_model(&b, &args.model, m), &set, args.trials);
        print!("{}", paired(&detail, &base, &other.display().to_string()));
    }
    Ok(())
}

/// The model numbers `c` is validated under as method `m`: the rules its policy file records
/// (else those of `model`), without the stall guard (as training selects), and without the
/// decision-time search for `marlas-nosearch`.
fn validation_model(c: &Controller, model: &ModelConfig, m: EvalMethod) -> ModelConfig {
    let rules = c.rules().cloned().unwrap_or_else(|| model.rules.clone());
    let search = if m == EvalMethod::MarlasNosearch { 0.0 } else { rules.search };
    ModelConfig { rules: marlas_shared::config::Rules { stall_guard: 0, search, ..rules }, ..model.clone() }
}

/// `--against`: the paired per-seed differences of `a` minus `b` (same seeds, same settings),
/// overall, as a ratio of geometric means, and per group.
pub fn paired(a: &crate::train::Detail, b: &crate::train::Detail, b_name: &str) -> String {
    let line = |d: Vec<f64>| {
        let (m, ci) = mean_ci(&d);
        format!("{m:+.4} ± {ci:.4} (better on {}/{})", d.iter().filter(|&&x| x > 0.0).count(), d.len())
    };
    let diff = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(p, q)| p - q).collect::<Vec<f64>>();
    let logs: Vec<f64> = a.geometric.iter().zip(&b.geometric).map(|(p, q)| (p / q).ln()).collect();
    let ratio = mean_ci(&logs).0.exp();
    let mut s = format!("paired against {b_name} (this minus that, per seed):\n");
    s.push_str(&format!("  score: {}\n", line(diff(&a.per_seed, &b.per_seed))));
    s.push_str(&format!("  geometric mean ratio {ratio:.4}, log {}\n", line(logs)));
    for ((group, x), (_, y)) in a.groups.iter().zip(&b.groups) {
        s.push_str(&format!("  {group}: {}\n", line(diff(x, y))));
    }
    s
}

/// The markdown table: one row per field and start layout, mean +- 95% CI per method, and
/// the number of stalled robot-episodes.
pub fn table(trials: &[Trial], methods: &[String], fields: &[&str], starts: &[&str]) -> String {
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
    for &fname in fields {
        for &start in starts {
            s.push_str(&format!("| {fname} | {start} |"));
            let mut stalls = Vec::new();
            for m in methods {
                let sel: Vec<&Trial> =
                    trials.iter().filter(|t| &t.method == m && t.field == fname && t.start == start).collect();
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
pub fn ratios(trials: &[Trial], methods: &[String], fields: &[&str], starts: &[&str]) -> String {
    let Some(first) = methods.first() else { return String::new() };
    let settings: Vec<(&str, &str)> =
        fields.iter().filter(|f| **f != "training").flat_map(|&f| starts.iter().map(move |s| (f, *s))).collect();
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
        assert_eq!(got[0].1, FieldRef::file(&d.join("x.csv"), (30, 30)));
        std::fs::write(d.join("bad.csv"), "1,2\n3\n").unwrap();
        let e = format!("{:#}", fields_for(Path::new("/nowhere"), &[d.join("bad.csv")]).unwrap_err());
        assert!(e.contains("--field") && e.contains("bad.csv") && e.contains("ragged"), "{e}");
    }

    /// `--validation --validation-method marlas-nosearch` validates the network alone; `marlas`
    /// with its search; both without the stall guard, as training selects.
    #[test]
    fn validation_runs_the_method_it_names() {
        let c = Controller::of(ControllerKind::Marlas, None).unwrap();
        let shipped = c.rules().cloned().expect("the shipped file records its rules");
        let model = ModelConfig::default();
        let with = validation_model(&c, &model, EvalMethod::Controller(ControllerKind::Marlas)).rules;
        let alone = validation_model(&c, &model, EvalMethod::MarlasNosearch).rules;
        assert_eq!(with, marlas_shared::config::Rules { stall_guard: 0, ..shipped.clone() });
        assert_eq!(alone, marlas_shared::config::Rules { stall_guard: 0, search: 0.0, ..shipped });
        assert!(with.search > 0.0);
    }

    /// `marlas-nosearch` runs the MARLAS policy as a file recording `search = 0` runs (the network
    /// alone), and `marlas-noguard` with the guard off; every other rule as the file records.
    #[test]
    fn the_nosearch_method_is_the_network_alone() {
        use std::sync::Arc;
        let argv = ["evaluate", "--methods", "marlas,marlas-nosearch,marlas-noguard"];
        let args = <EvalArgs as clap::FromArgMatches>::from_arg_matches(
            &<EvalArgs as clap::Args>::augment_args(clap::Command::new("x")).get_matches_from(argv),
        )
        .unwrap();
        let mut alone = marlas_agent::policy::shipped();
        let shipped_rules = alone.rules.clone().expect("the shipped file records its rules");
        assert!(shipped_rules.search > 0.0, "the shipped rules search");
        alone.rules = Some(marlas_shared::config::Rules { search: 0.0, ..shipped_rules.clone() });
        let mut all = methods(&args).unwrap();
        all.push(Method::Brain {
            label: "file".into(),
            controller: Controller::with_policy(ControllerKind::Marlas, Some(Arc::new(alone))),
            history: None,
            stall_guard: None,
            search: None,
        });
        let cfg = ModelConfig { agents: 4, horizon: 40, ..ModelConfig::default() };
        let setting =
            Setting::new("c", 0.0, FieldRef::generated("cshape", 0, (30, 30)), cfg, "random", FailurePlan::default());
        let rules: Vec<_> = all.iter().map(|m| setting.trial_run(m, 3).model.rules).collect();
        assert_eq!(rules[0], shipped_rules);
        assert_eq!(rules[1], marlas_shared::config::Rules { search: 0.0, ..shipped_rules.clone() });
        assert_eq!(rules[2], marlas_shared::config::Rules { stall_guard: 0, ..shipped_rules.clone() });
        assert_eq!(rules[3], rules[1]);
        let rows = experiment::run_all("t", &all, &[setting.trials(2)], false).unwrap();
        let reward = |label: &str| -> Vec<f64> {
            rows.iter().filter(|(r, _)| r.method == label).map(|(r, _)| r.summary.discounted_reward).collect()
        };
        assert_eq!(reward("marlas-nosearch"), reward("file"));
        assert_ne!(reward("marlas-nosearch"), reward("marlas"), "the search changes these episodes");
    }

    /// `--against`: differences worked by hand, the ratio of geometric means, every group.
    #[test]
    fn paired_differences_are_this_minus_that_per_seed() {
        use crate::train::Detail;
        let a = Detail { per_seed: vec![2.0, 3.0], geometric: vec![2.0, 4.0], groups: vec![("g", vec![2.0, 1.0])] };
        let b = Detail { per_seed: vec![1.0, 1.0], geometric: vec![1.0, 2.0], groups: vec![("g", vec![1.0, 2.0])] };
        let s = paired(&a, &b, "old.bin");
        assert!(s.starts_with("paired against old.bin"), "{s}");
        // Differences 1 and 2: mean 1.5, t(1) = 12.706 times the standard error 0.5.
        assert!(s.contains("score: +1.5000 ± 6.3530 (better on 2/2)"), "{s}");
        // Both seeds' geometric means are twice the other's.
        assert!(s.contains("geometric mean ratio 2.0000, log +0.6931 ± 0.0000 (better on 2/2)"), "{s}");
        assert!(s.contains("g: +0.0000 ± 12.7060 (better on 1/2)"), "{s}");
    }
}
