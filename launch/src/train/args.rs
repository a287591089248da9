//! `marlas train`'s flags, what they mean for the run (the model configuration, the checkpoint
//! fingerprint, the credit rule), and their checks before any work.

use std::path::PathBuf;

use anyhow::{Result, bail};
use clap::{Args, ValueEnum};
use marlas_shared::config::ModelConfig;
use marlas_shared::field::{self, Field};
use serde::Serialize;

use super::dagger::DaggerParams;
use super::ppo;

/// Which reward each robot's return is built from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Credit {
    /// The team average of the robots' rewards (the paper's centralised reward).
    Team,
    /// Each robot's own reward.
    Individual,
    /// (1 - s) * own reward + s * team average, s = `--team-share`.
    Mixed,
    /// Own reward minus what a teammate would have collected from the same cells without this
    /// robot (a difference reward, `train/credit.rs`).
    Difference,
}

/// What each epoch trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Curriculum {
    /// The `--agents` robots from random starts on a `--field`-sized map every epoch.
    Fixed,
    /// Every epoch draws a team size in [--min-agents, --max-agents], a square map side in
    /// [--min-side, --max-side], a start rule (random, corner, row) and a field family (mixture
    /// of 1-12 Gaussians, or a Gray-Scott pattern of seed >= 1, never the test fields' seed 0;
    /// curved ridges in a `--ridge-share` of epochs).
    Varied,
}

/// The policy's input layout (`marlas_agent::features`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FeatureSet {
    /// The 49 inputs: belief-map regions, teammate-belief regions, scale.
    Basic,
    /// The 73 inputs: basic plus the regions' counts of teammates predicted along their headings.
    Intent,
    /// The 74 inputs: basic plus the regions' value this robot reaches before every teammate.
    Claims,
}

/// The policy update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Algo {
    /// The paper's REINFORCE with the per-robot, per-tick mean baseline: one step per epoch.
    Reinforce,
    /// PPO's clipped surrogate with GAE on that baseline and an entropy bonus (`ppo.rs`).
    Ppo,
    /// DAgger: imitation of the centralised oracle on the student's own states (`dagger.rs`).
    Dagger,
}

/// Which validation settings pick the shipped checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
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
}

/// Which field each epoch trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FieldMode {
    /// The one training map (the paper's setting).
    Fixed,
    /// A fresh random mixture of Gaussians every epoch.
    Random,
}

/// Serialised (less the fields marked `skip`, which do not change what an epoch computes), it is
/// the checkpoint fingerprint: a flag added here is in it without further code.
#[derive(Debug, Clone, Args, Serialize)]
pub struct TrainArgs {
    /// Epochs to train (a resumed run may extend them)
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u32).range(1..))]
    #[serde(skip)]
    pub epochs: u32,
    /// Adam learning rate
    #[arg(long, default_value_t = 3e-3)]
    pub lr: f32,
    /// Seed for initial weights and every rollout
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Training field: mog (the 30x30 training map) or a .csv/.npy/.png file
    #[arg(long, default_value = "mog")]
    pub field: String,
    /// Fixed field, or a fresh random mixture of Gaussians every epoch
    #[arg(long, value_enum, default_value_t = FieldMode::Random)]
    pub field_mode: FieldMode,
    /// Rollouts per epoch M
    #[arg(long, default_value_t = 40)]
    pub rollouts: u32,
    /// The model numbers of every rollout and validation (`--agents 1` trains the single-robot
    /// policy of the independent baseline); the same flags as `marlas sim`. Rollouts sample and
    /// run without the stall guard (a deployment rule); validation deploys with `--act`.
    #[command(flatten)]
    #[serde(skip)] // in the fingerprint as `config()`, the numbers rollouts run with
    pub model: ModelConfig,
    /// Reward each robot's return is built from
    #[arg(long, value_enum, default_value_t = Credit::Individual)]
    pub credit: Credit,
    /// Share of the team average in the mixed credit
    #[arg(long, default_value_t = 0.5)]
    pub team_share: f64,
    /// Training distribution
    #[arg(long, value_enum, default_value_t = Curriculum::Fixed)]
    pub curriculum: Curriculum,
    /// Largest team of the varied curriculum
    #[arg(long, default_value_t = 10)]
    pub max_agents: usize,
    /// Smallest team of the varied curriculum
    #[arg(long, default_value_t = 2)]
    #[serde(skip_serializing_if = "is_two")] // the fingerprint of a run without it is unchanged
    pub min_agents: usize,
    /// Smallest map side of the varied curriculum
    #[arg(long, default_value_t = 20)]
    pub min_side: usize,
    /// Largest map side of the varied curriculum
    #[arg(long, default_value_t = 40)]
    pub max_side: usize,
    /// Share of the varied curriculum's epochs on curved ridges (`marlas_shared::field::ridges`,
    /// 1-4 arcs) instead of its mixtures and Gray-Scott patterns; 0 draws nothing for it, so a
    /// run without it is the run before the flag
    #[arg(long, default_value_t = 0.0)]
    #[serde(skip_serializing_if = "is_zero")] // the fingerprint of a run without it is unchanged
    pub ridge_share: f64,
    /// Validation settings that pick the shipped checkpoint
    #[arg(long, value_enum, default_value_t = Validation::Basic)]
    pub validation: Validation,
    /// Folder holding the survey rasters of `--validation families`
    #[arg(long, default_value = "../shared/data")]
    #[serde(skip)]
    pub data_dir: PathBuf,
    /// Input layout of the policy
    #[arg(long, value_enum, default_value_t = FeatureSet::Basic)]
    pub features: FeatureSet,
    /// Policy update: the paper's REINFORCE, or PPO (clipped ratio, GAE, entropy bonus)
    #[arg(long, value_enum, default_value_t = Algo::Reinforce)]
    pub algo: Algo,
    /// PPO: passes over each epoch's steps
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub ppo_passes: u32,
    /// PPO: shuffled minibatches per pass (one Adam step each)
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub ppo_minibatches: u32,
    /// PPO: clip range epsilon of the probability ratio
    #[arg(long, default_value_t = 0.2)]
    pub clip: f32,
    /// PPO: entropy bonus coefficient
    #[arg(long, default_value_t = 0.01)]
    pub entropy: f32,
    /// PPO: GAE lambda (1 = REINFORCE's return minus baseline)
    #[arg(long, default_value_t = 0.95)]
    pub gae_lambda: f64,
    /// DAgger: probability of executing the teacher's move in epoch 0
    #[arg(long, default_value_t = 1.0)]
    pub beta: f64,
    /// DAgger: beta of epoch e is beta * beta_decay^e
    #[arg(long, default_value_t = 0.5)]
    pub beta_decay: f64,
    /// DAgger: Adam steps on the aggregated data set per epoch
    #[arg(long, default_value_t = 50, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub dagger_steps: u32,
    /// DAgger: rows per minibatch
    #[arg(long, default_value_t = 1024)]
    pub dagger_batch: usize,
    /// DAgger: largest aggregated data set in rows (a uniform reservoir sample of all labels)
    #[arg(long, default_value_t = 200_000)]
    pub dagger_buffer: usize,
    /// Start from these weights instead of a random network (fine-tuning, e.g. after DAgger)
    #[arg(long)]
    pub init: Option<PathBuf>,
    /// Evaluate on the validation fields every this many epochs (the best is shipped)
    #[arg(long, default_value_t = 5)]
    pub eval_every: u32,
    /// Write a checkpoint every this many epochs
    #[arg(long, default_value_t = 10)]
    #[serde(skip)]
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

fn is_zero(x: &f64) -> bool {
    *x == 0.0
}

fn is_two(n: &usize) -> bool {
    *n == 2
}

impl TrainArgs {
    pub(super) fn config(&self) -> ModelConfig {
        // Rollouts and validation measure the network alone; the guard is a deployment rule.
        let rules = marlas_shared::config::Rules { stall_guard: 0, ..self.model.rules.clone() };
        ModelConfig { rules, ..self.model.clone() }.resolved()
    }

    /// What a checkpoint must have been trained with to be resumed: every flag that changes an
    /// epoch (not `--epochs`, `--out`, `--resume`, `--checkpoint-every`, `--quiet`) and every
    /// model number the rollouts use, as one JSON object.
    pub(super) fn fingerprint(&self) -> String {
        #[derive(Serialize)]
        struct Fingerprint<'a> {
            #[serde(flatten)]
            args: &'a TrainArgs,
            model: ModelConfig,
        }
        serde_json::to_string(&Fingerprint { args: self, model: self.config() }).expect("train flags serialise")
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

    pub(super) fn ppo(&self) -> ppo::PpoParams {
        ppo::PpoParams {
            passes: self.ppo_passes,
            minibatches: self.ppo_minibatches,
            clip: self.clip,
            entropy: self.entropy,
            lambda: self.gae_lambda,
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

/// The reward each return is built from, with its parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CreditRule {
    Individual,
    Team,
    /// The share of the team average.
    Mixed(f64),
    Difference,
}

impl TrainArgs {
    pub(super) fn credit_rule(&self) -> CreditRule {
        match self.credit {
            Credit::Individual => CreditRule::Individual,
            Credit::Team => CreditRule::Team,
            Credit::Mixed => CreditRule::Mixed(self.team_share),
            Credit::Difference => CreditRule::Difference,
        }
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
    if !(0.0..=1.0).contains(&args.team_share) {
        bail!("--team-share must be between 0 and 1, got {}", args.team_share);
    }
    if !(0.0..=1.0).contains(&args.ridge_share) {
        bail!("--ridge-share must be between 0 and 1, got {}", args.ridge_share);
    }
    if args.curriculum == Curriculum::Varied {
        if args.min_side < 10 || args.min_side > args.max_side || args.max_side > 120 {
            bail!("--min-side and --max-side must satisfy 10 <= min <= max <= 120");
        }
        if args.max_agents < 2 || args.max_agents > 40 {
            bail!("--max-agents must be between 2 and 40");
        }
        if args.min_agents < 2 || args.min_agents > args.max_agents {
            bail!("--min-agents must be between 2 and --max-agents ({}), got {}", args.max_agents, args.min_agents);
        }
    }
    if !(args.clip.is_finite() && args.clip > 0.0 && args.clip < 1.0) {
        bail!("--clip must be in (0, 1), got {}", args.clip);
    }
    if !(args.entropy.is_finite() && args.entropy >= 0.0) {
        bail!("--entropy must be a number >= 0, got {}", args.entropy);
    }
    if !(0.0..=1.0).contains(&args.gae_lambda) {
        bail!("--gae-lambda must be between 0 and 1, got {}", args.gae_lambda);
    }
    if !(0.0..=1.0).contains(&args.beta) || !(0.0..=1.0).contains(&args.beta_decay) {
        bail!("--beta and --beta-decay must be between 0 and 1, got {} and {}", args.beta, args.beta_decay);
    }
    if !(1..=65_536).contains(&args.dagger_batch) {
        bail!("--dagger-batch must be between 1 and 65536, got {}", args.dagger_batch);
    }
    if !(1..=5_000_000).contains(&args.dagger_buffer) {
        bail!("--dagger-buffer must be between 1 and 5000000 rows, got {}", args.dagger_buffer);
    }
    if args.algo == Algo::Dagger && args.resume.is_some() {
        bail!("--resume is not supported with --algo dagger (the aggregated data set is not checkpointed)");
    }
    if !(args.lr.is_finite() && args.lr > 0.0) {
        bail!("--lr must be a positive number, got {}", args.lr);
    }
    Ok(())
}
