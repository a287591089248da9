//! `marlas train`'s settings: the flags, the spec keys (every field here is one, under its own
//! name, and `train/spec.rs` reads them from a training spec), what they mean for the run (the
//! model configuration, the checkpoint fingerprint) and their checks before any work.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use marlas_coordinator::spec::Typed;
use marlas_shared::config::ModelConfig;
use marlas_shared::field::{self, Field};
use serde::{Deserialize, Serialize};

use super::dagger::DaggerParams;

/// Which reward each robot's return is built from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Credit {
    /// Each robot's own reward (the paper's).
    Individual,
    /// Own reward minus what a teammate would have collected from the same cells without this
    /// robot (a difference reward, `train/credit.rs`).
    Difference,
}

/// What each epoch trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Curriculum {
    /// The `--agents` robots from random starts on a `--field`-sized map every epoch.
    Fixed,
    /// Every epoch draws a team size in [2, max_agents], a square map side in [min_side,
    /// max_side], a start rule (random, corner, row) and a field family (mixture of 1-12
    /// Gaussians, or a Gray-Scott pattern of seed >= 1, never the test fields' seed 0; curved
    /// ridges in a `ridge_share` of epochs).
    Varied,
}

/// The policy update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// The paper's REINFORCE with the per-robot, per-tick mean baseline: one step per epoch.
    Reinforce,
    /// DAgger: imitation of the centralised oracle on the student's own states (`dagger.rs`).
    Dagger,
}

/// Which validation settings pick the shipped checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Validation {
    /// N = 5 on three 30x30 validation mixtures, row and corner starts, seeds 0-3.
    Basic,
    /// Basic plus random starts, and N = 10 from the corner on two 45x45 validation mixtures.
    Extended,
    /// Extended plus N = 15 on 69x69 and N = 20 on 80x80 from the corner (one validation
    /// mixture each): the team-size experiment's largest teams, on fields that are not its reef.
    Large,
    /// Large plus N = 5 on 30x30 from every start on one kind of field per test-field family,
    /// never a test field: three Gray-Scott patterns (seeds 1001-1003; the test field is seed
    /// 0), three ridge fields (`marlas_shared::field::ridges`) and two survey rasters with
    /// nodata walls (`lux_elev_wgs84.tif`, `meuse_rd.tif` in `--data-dir`).
    Families,
    /// Large teams spread out: N = 10 on a 57x57 and N = 20 on two 80x80 validation mixtures
    /// (seeds 1008; 1007 and 1009), from random starts, the settings where a team starts apart.
    Spread,
}

/// Which field each epoch trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FieldMode {
    /// The one training map (the paper's setting).
    Fixed,
    /// A fresh random mixture of Gaussians every epoch.
    Random,
}

/// One training run's settings. The flags users vary are flags; the rest are spec keys only
/// (`arg(skip)`, set in a training spec or with `--set key=value`). Serialised, the settings are
/// a spec table (the keys are the field names; `spec`, `set`, `out`, `resume` and `quiet` are the
/// command line's alone); [`TrainArgs::fingerprint`] is that table less what does not change an
/// epoch.
#[derive(Debug, Clone, Args, Serialize, Deserialize)]
pub struct TrainArgs {
    /// A training spec (TOML: these settings' keys, [rules], [[stage]] tables run in order;
    /// docs/TRAINING.md); flags typed on the command line override it in every stage
    #[arg(long)]
    #[serde(skip)]
    pub spec: Option<PathBuf>,
    /// Set any spec key, e.g. --set ridge_share=0.25 or --set rules.territory=1 (repeatable,
    /// applied after --spec and the other flags)
    #[arg(long = "set", value_name = "KEY=VALUE")]
    #[serde(skip)]
    pub set: Vec<String>,
    /// The flags typed on the command line, which override `--spec` (set by the binary's main)
    #[arg(skip)]
    #[serde(skip)]
    pub typed: Typed,
    /// Epochs to train (a resumed run may extend them)
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u32).range(1..))]
    pub epochs: u32,
    /// Adam learning rate
    #[arg(long, default_value_t = 3e-3)]
    pub lr: f32,
    /// Seed for initial weights and every rollout
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Training field: mog (the 30x30 training map) or a .csv/.npy/.png/GeoTIFF file
    #[arg(long, default_value = "mog")]
    pub field: String,
    /// Fixed field, or a fresh random mixture of Gaussians every epoch
    #[arg(long, value_enum, default_value_t = FieldMode::Random)]
    pub field_mode: FieldMode,
    /// Rollouts per epoch M
    #[arg(long, default_value_t = 40)]
    pub rollouts: u32,
    /// The model numbers of every rollout and validation (`--agents 1` trains the single-robot
    /// policy of the independent baseline); the same flags and keys as `marlas sim`. Rollouts
    /// sample and run without the stall guard and with exact teammate beliefs (deployment rules).
    #[command(flatten)]
    #[serde(flatten)]
    pub model: ModelConfig,
    /// Reward each robot's return is built from
    #[arg(long, value_enum, default_value_t = Credit::Individual)]
    pub credit: Credit,
    /// Training distribution
    #[arg(long, value_enum, default_value_t = Curriculum::Fixed)]
    pub curriculum: Curriculum,
    /// Largest team of the varied curriculum (2-40)
    #[arg(skip = 10usize)]
    pub max_agents: usize,
    /// Smallest map side of the varied curriculum
    #[arg(skip = 20usize)]
    pub min_side: usize,
    /// Largest map side of the varied curriculum (at most 120)
    #[arg(skip = 40usize)]
    pub max_side: usize,
    /// Share of the varied curriculum's epochs on curved ridges (`marlas_shared::field::ridges`,
    /// 1-4 arcs) instead of its mixtures and Gray-Scott patterns; 0 draws nothing for it
    #[arg(skip = 0.0)]
    pub ridge_share: f64,
    /// Validation settings that pick the shipped checkpoint
    #[arg(long, value_enum, default_value_t = Validation::Basic)]
    pub validation: Validation,
    /// Folder holding the survey rasters of `--validation families`
    #[arg(long, default_value = "../shared/data")]
    pub data_dir: PathBuf,
    /// Policy update: the paper's REINFORCE, or DAgger imitation of the centralised oracle
    #[arg(long, value_enum, default_value_t = Algo::Reinforce)]
    pub algo: Algo,
    /// DAgger: probability of executing the teacher's move in epoch 0
    #[arg(skip = 1.0)]
    pub beta: f64,
    /// DAgger: beta of epoch e is beta * beta_decay^e
    #[arg(skip = 0.5)]
    pub beta_decay: f64,
    /// DAgger: Adam steps on the aggregated data set per epoch (1-10000)
    #[arg(skip = 50u32)]
    pub dagger_steps: u32,
    /// DAgger: rows per minibatch
    #[arg(skip = 1024usize)]
    pub dagger_batch: usize,
    /// DAgger: largest aggregated data set in rows (a uniform reservoir sample of all labels)
    #[arg(skip = 200_000usize)]
    pub dagger_buffer: usize,
    /// Start from these weights instead of a random network (fine-tuning)
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Evaluate on the validation fields every this many epochs (the best is shipped)
    #[arg(skip = 5u32)]
    pub eval_every: u32,
    /// Write a checkpoint every this many epochs
    #[arg(skip = 10u32)]
    pub checkpoint_every: u32,
    /// Resume from a checkpoint
    #[arg(long)]
    #[serde(skip)]
    pub resume: Option<PathBuf>,
    /// Output folder
    #[arg(long, default_value = "out/train")]
    #[serde(skip)]
    pub out: PathBuf,
    /// Log lines instead of a progress bar
    #[arg(long)]
    #[serde(skip)]
    pub quiet: bool,
}

/// Spec keys that do not change what an epoch computes, left out of the fingerprint.
const NOT_FINGERPRINTED: [&str; 3] = ["epochs", "data_dir", "checkpoint_every"];

impl TrainArgs {
    /// Every setting at its default (the defaults live once, in the clap attributes).
    pub fn defaults() -> Self {
        use clap::FromArgMatches;
        let m = Self::augment_args(clap::Command::new("defaults")).get_matches_from(["defaults"]);
        // No input: the flags' own defaults always parse (tested).
        Self::from_arg_matches(&m).expect("the flags' defaults parse")
    }

    pub(super) fn config(&self) -> ModelConfig {
        // Rollouts and validation measure the network alone on exact teammate beliefs: the stall
        // guard, bounded tracking (`forget`) and decision-time search are deployment rules,
        // recorded in the files.
        let rules = marlas_shared::config::Rules { stall_guard: 0, forget: 0, search: 0.0, ..self.model.rules.clone() };
        ModelConfig { rules, ..self.model.clone() }.resolved()
    }

    /// What a checkpoint must have been trained with to be resumed: every setting that changes
    /// an epoch (not `epochs`, `out`, `resume`, `checkpoint_every`, `quiet`, `data_dir`), with the
    /// model numbers the rollouts use under `model`, as one JSON object.
    pub(super) fn fingerprint(&self) -> String {
        let mut v = serde_json::to_value(self).expect("train settings serialise");
        let model = serde_json::to_value(ModelConfig::default()).expect("model serialises");
        let map = v.as_object_mut().expect("an object");
        for key in model.as_object().expect("an object").keys().map(String::as_str).chain(NOT_FINGERPRINTED) {
            map.remove(key);
        }
        map.insert("model".into(), serde_json::to_value(self.config()).expect("model serialises"));
        v.to_string()
    }

    pub(super) fn dagger(&self) -> DaggerParams {
        DaggerParams {
            beta: self.beta,
            decay: self.beta_decay,
            steps: self.dagger_steps,
            batch: self.dagger_batch,
            buffer: self.dagger_buffer,
        }
    }

    pub(super) fn base_field(&self) -> Result<Field> {
        if self.field == "mog" {
            return Ok(field::training_field());
        }
        let s = field::TRAINING_SIZE;
        Ok(field::load_resampled(std::path::Path::new(&self.field), s, s)?)
    }
}

/// Refuses settings that cannot train, before any work.
pub(super) fn check_args(args: &TrainArgs) -> Result<()> {
    if args.rollouts < 2 {
        bail!("--rollouts must be at least 2 (the baseline is a mean over rollouts)");
    }
    if args.epochs == 0 {
        bail!("--epochs must be at least 1 (0 would write an untrained policy)");
    }
    if !(0.0..=1.0).contains(&args.ridge_share) {
        bail!("ridge_share must be between 0 and 1, got {}", args.ridge_share);
    }
    if args.curriculum == Curriculum::Varied {
        if args.min_side < 10 || args.min_side > args.max_side || args.max_side > 120 {
            bail!("min_side and max_side must satisfy 10 <= min_side <= max_side <= 120");
        }
        if args.max_agents < 2 || args.max_agents > 40 {
            bail!("max_agents must be between 2 and 40, got {}", args.max_agents);
        }
    }
    if !(0.0..=1.0).contains(&args.beta) || !(0.0..=1.0).contains(&args.beta_decay) {
        bail!("beta and beta_decay must be between 0 and 1, got {} and {}", args.beta, args.beta_decay);
    }
    if !(1..=10_000).contains(&args.dagger_steps) {
        bail!("dagger_steps must be between 1 and 10000, got {}", args.dagger_steps);
    }
    if !(1..=65_536).contains(&args.dagger_batch) {
        bail!("dagger_batch must be between 1 and 65536, got {}", args.dagger_batch);
    }
    if !(1..=5_000_000).contains(&args.dagger_buffer) {
        bail!("dagger_buffer must be between 1 and 5000000 rows, got {}", args.dagger_buffer);
    }
    if args.eval_every == 0 || args.checkpoint_every == 0 {
        bail!("eval_every and checkpoint_every must be at least 1");
    }
    if args.algo == Algo::Dagger && args.resume.is_some() {
        bail!("--resume is not supported with --algo dagger (the aggregated data set is not checkpointed)");
    }
    if !(args.lr.is_finite() && args.lr > 0.0) {
        bail!("--lr must be a positive number, got {}", args.lr);
    }
    Ok(())
}
