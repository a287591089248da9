//! `marlas train`: centralised training with decentralised execution (paper section 3). Every
//! robot runs the same policy on its own beliefs; REINFORCE with the per-robot, per-tick baseline
//! b_t^i = mean over the M rollouts of G_t^i, and Adam. Rollouts run in parallel on every core;
//! their seeds derive from (run seed, epoch, rollout) and gradients are summed in rollout order,
//! so the same seed gives the same weights whatever the number of threads.

pub mod checkpoint;
pub mod ppo;
pub mod rollout;
pub mod validation;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use marlas_agent::Controller;
use marlas_agent::grad::{Adam, Grads, policy_gradient};
use marlas_agent::policy::Mlp;
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::{self, Field};
use marlas_shared::rng::{Stream, stream};
use ndarray::Array2;
use rand::Rng as _;
use rayon::prelude::*;

use checkpoint::{CHECKPOINT_FORMAT, Checkpoint, CurveRow};
use rollout::{Rollout, returns, rollout};
pub use validation::{validate, validate_seeds, validate_with, validation_fields};

/// Which reward each robot's return is built from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Credit {
    /// The team average of the robots' rewards (the paper's centralised reward).
    Team,
    /// Each robot's own reward.
    Individual,
    /// (1 - s) * own reward + s * team average, s = `--team-share`.
    Mixed,
}

/// What each epoch trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Curriculum {
    /// The `--agents` robots from random starts on a `--field`-sized map every epoch.
    Fixed,
    /// Every epoch draws a team size in [2, --max-agents], a square map side in
    /// [--min-side, --max-side], a start rule (random, corner, row) and a field family (mixture
    /// of 1-12 Gaussians, or a Gray-Scott pattern of seed >= 1, never the test fields' seed 0).
    Varied,
}

/// The policy's input layout (`marlas_agent::features`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FeatureSet {
    /// The 49 inputs: belief-map regions, teammate-belief regions, scale.
    Basic,
    /// The 73 inputs: basic plus the regions' counts of teammates predicted along their headings.
    Intent,
}

/// The policy update.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Algo {
    /// The paper's REINFORCE with the per-robot, per-tick mean baseline: one step per epoch.
    Reinforce,
    /// PPO's clipped surrogate with GAE on that baseline and an entropy bonus (`ppo.rs`).
    Ppo,
}

/// Which validation settings pick the shipped checkpoint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Validation {
    /// N = 5 on three 30x30 validation mixtures, row and corner starts, seeds 0-3.
    Basic,
    /// Basic plus random starts, and N = 10 from the corner on two 45x45 validation mixtures.
    Extended,
}

/// Which field each epoch trains on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FieldMode {
    /// The one training map (the paper's setting).
    Fixed,
    /// A fresh random mixture of Gaussians every epoch.
    Random,
}

#[derive(Debug, Clone, Args)]
pub struct TrainArgs {
    /// Epochs to train
    #[arg(long, default_value_t = 120, value_parser = clap::value_parser!(u32).range(1..))]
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
    /// Team size N (1 trains the single-robot policy of the independent baseline)
    #[arg(long, default_value_t = 5)]
    pub agents: usize,
    /// Rollouts per epoch M
    #[arg(long, default_value_t = 40)]
    pub rollouts: u32,
    /// Horizon H
    #[arg(long, default_value_t = 200)]
    pub horizon: u32,
    /// Communication and sensing radius d_cr
    #[arg(long, default_value_t = 10.0, allow_hyphen_values = true)]
    pub radius: f64,
    /// History length l
    #[arg(long, default_value_t = 50)]
    pub history: usize,
    /// Revisit penalty in the training reward
    #[arg(long, default_value_t = -0.1, allow_hyphen_values = true)]
    pub revisit_penalty: f64,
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
    /// Smallest map side of the varied curriculum
    #[arg(long, default_value_t = 20)]
    pub min_side: usize,
    /// Largest map side of the varied curriculum
    #[arg(long, default_value_t = 40)]
    pub max_side: usize,
    /// Validation settings that pick the shipped checkpoint
    #[arg(long, value_enum, default_value_t = Validation::Basic)]
    pub validation: Validation,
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
    /// Evaluate on the validation fields every this many epochs (the best is shipped)
    #[arg(long, default_value_t = 5)]
    pub eval_every: u32,
    /// Write a checkpoint every this many epochs
    #[arg(long, default_value_t = 10)]
    pub checkpoint_every: u32,
    /// Resume from a checkpoint
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Output folder
    #[arg(long, default_value = "out/train")]
    pub out: PathBuf,
    /// Log lines instead of a progress bar
    #[arg(long)]
    pub quiet: bool,
}

impl TrainArgs {
    fn config(&self) -> ModelConfig {
        ModelConfig {
            agents: self.agents,
            horizon: self.horizon,
            comm_radius: self.radius,
            sense_radius: self.radius,
            history_len: self.history,
            revisit_penalty: self.revisit_penalty,
            // Rollouts and validation measure the network alone; the guard is a deployment rule.
            stall_guard: 0,
            ..ModelConfig::default()
        }
    }

    fn fingerprint(&self) -> String {
        let mut f = self.basic_fingerprint();
        if self.credit == Credit::Mixed {
            f.push_str(&format!(" team-share={}", self.team_share));
        }
        if self.curriculum == Curriculum::Varied {
            f.push_str(&format!(" varied agents<={} side={}..={}", self.max_agents, self.min_side, self.max_side));
        }
        if self.validation == Validation::Extended {
            f.push_str(" validation=extended");
        }
        if self.features == FeatureSet::Intent {
            f.push_str(" features=intent");
        }
        if self.algo == Algo::Ppo {
            let p = self.ppo();
            f.push_str(&format!(
                " ppo passes={} minibatches={} clip={} entropy={} lambda={}",
                p.passes, p.minibatches, p.clip, p.entropy, p.lambda
            ));
        }
        f
    }

    fn basic_fingerprint(&self) -> String {
        format!(
            "lr={} seed={} field={} mode={:?} agents={} rollouts={} horizon={} radius={} history={} revisit={} credit={:?}",
            self.lr,
            self.seed,
            self.field,
            self.field_mode,
            self.agents,
            self.rollouts,
            self.horizon,
            self.radius,
            self.history,
            self.revisit_penalty,
            self.credit
        )
    }

    fn ppo(&self) -> ppo::PpoParams {
        ppo::PpoParams {
            passes: self.ppo_passes,
            minibatches: self.ppo_minibatches,
            clip: self.clip,
            entropy: self.entropy,
            lambda: self.gae_lambda,
        }
    }

    fn base_field(&self) -> Result<Field> {
        if self.field == "mog" {
            return Ok(field::training_field());
        }
        let s = field::TRAINING_SIZE;
        Ok(field::load_resampled(std::path::Path::new(&self.field), s, s)?)
    }
}

/// One epoch's training setting: the team, the field and the start rule.
pub struct EpochSetting {
    pub cfg: ModelConfig,
    pub field: Field,
    pub start: StartRule,
}

/// The setting of `epoch`: fixed, or drawn from the varied curriculum with the epoch's own seed.
pub fn epoch_setting(args: &TrainArgs, base: &Field, cfg: &ModelConfig, epoch: u32) -> EpochSetting {
    let mut rng = stream(args.seed, Stream::Rollout { epoch, index: u32::MAX });
    let s: u64 = rng.random();
    match args.curriculum {
        Curriculum::Fixed => {
            let field = match args.field_mode {
                FieldMode::Fixed => base.clone(),
                FieldMode::Random => field::mixture_of_gaussians(base.h(), base.w(), field::TRAINING_COMPONENTS, s),
            };
            EpochSetting { cfg: cfg.clone(), field, start: StartRule::Random }
        }
        Curriculum::Varied => {
            let agents = rng.random_range(2..=args.max_agents.max(2));
            let side = rng.random_range(args.min_side..=args.max_side.max(args.min_side));
            // A row needs 2N - 1 columns; smaller maps take random or corner starts.
            let start = match rng.random_range(0..3u32) {
                0 => StartRule::Corner,
                1 if 2 * agents <= side => StartRule::Row,
                _ => StartRule::Random,
            };
            let field = if rng.random_range(0..4u32) == 0 {
                field::reaction_diffusion(side, side, s.max(1))
            } else {
                field::mixture_of_gaussians(side, side, rng.random_range(1..=12), s)
            };
            EpochSetting { cfg: ModelConfig { agents, ..cfg.clone() }, field, start }
        }
    }
}

/// The reward each return is built from, with its parameter.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum CreditRule {
    Individual,
    Team,
    /// The share of the team average.
    Mixed(f64),
}

impl TrainArgs {
    fn credit_rule(&self) -> CreditRule {
        match self.credit {
            Credit::Individual => CreditRule::Individual,
            Credit::Team => CreditRule::Team,
            Credit::Mixed => CreditRule::Mixed(self.team_share),
        }
    }
}

/// A robot's mixed-credit reward: (1 - share) * its own + share * the team average.
pub fn mixed_reward(own: f64, team_mean: f64, share: f64) -> f64 {
    (1.0 - share) * own + share * team_mean
}

/// Each robot's per-tick reward in `r` under the credit rule.
pub fn credited(r: &Rollout, credit: CreditRule) -> Vec<Vec<f64>> {
    let n = r.rewards.len();
    let h = r.rewards[0].len();
    let mean: Vec<f64> = (0..h).map(|t| r.rewards.iter().map(|rw| rw[t]).sum::<f64>() / n as f64).collect();
    match credit {
        CreditRule::Individual => r.rewards.clone(),
        CreditRule::Team => vec![mean; n],
        CreditRule::Mixed(share) => r
            .rewards
            .iter()
            .map(|rw| rw.iter().zip(&mean).map(|(o, m)| mixed_reward(*o, *m, share)).collect())
            .collect(),
    }
}

/// One epoch's REINFORCE gradient from its rollouts.
pub fn epoch_gradient(net: &Mlp, rollouts: &[Rollout], gamma: f64, credit: CreditRule) -> Grads {
    let n = rollouts[0].rewards.len();
    let m = rollouts.len();
    // G[m][i][t]
    let g: Vec<Vec<Vec<f64>>> =
        rollouts.iter().map(|r| credited(r, credit).iter().map(|rw| returns(rw, gamma)).collect()).collect();
    let h = g[0][0].len();
    let baseline: Vec<Vec<f64>> =
        (0..n).map(|i| (0..h).map(|t| g.iter().map(|gm| gm[i][t]).sum::<f64>() / m as f64).collect()).collect();
    let scale = 1.0 / (n * m) as f64;
    let parts: Vec<Grads> = rollouts
        .par_iter()
        .enumerate()
        .map(|(mi, r)| {
            let rows: usize = r.steps.iter().map(Vec::len).sum();
            let width = net.input_size();
            let mut x = Array2::<f32>::zeros((rows.max(1), width));
            let mut actions = vec![0usize; rows.max(1)];
            let mut weights = vec![0.0f32; rows.max(1)];
            let mut k = 0;
            for (i, steps) in r.steps.iter().enumerate() {
                for s in steps {
                    x.row_mut(k).assign(&ndarray::ArrayView1::from(&s.features[..width]));
                    actions[k] = usize::from(s.action);
                    let t = s.tick as usize;
                    weights[k] = ((g[mi][i][t] - baseline[i][t]) * scale) as f32;
                    k += 1;
                }
            }
            policy_gradient(net, x.view(), &actions, &weights).1
        })
        .collect();
    let mut total = Grads::zeros_like(net);
    for p in &parts {
        total.add(p);
    }
    total
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let mean = v.iter().sum::<f64>() / n;
    (mean, (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n).sqrt())
}

/// Refuses settings that cannot train, before any work.
fn check_args(args: &TrainArgs) -> Result<()> {
    if args.rollouts < 2 {
        bail!("--rollouts must be at least 2 (the baseline is a mean over rollouts)");
    }
    if args.epochs == 0 {
        bail!("--epochs must be at least 1 (0 would write an untrained policy)");
    }
    if !(0.0..=1.0).contains(&args.team_share) {
        bail!("--team-share must be between 0 and 1, got {}", args.team_share);
    }
    if args.curriculum == Curriculum::Varied {
        if args.min_side < 10 || args.min_side > args.max_side || args.max_side > 120 {
            bail!("--min-side and --max-side must satisfy 10 <= min <= max <= 120");
        }
        if args.max_agents < 2 || args.max_agents > 40 {
            bail!("--max-agents must be between 2 and 40");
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
    if !(args.lr.is_finite() && args.lr > 0.0) {
        bail!("--lr must be a positive number, got {}", args.lr);
    }
    Ok(())
}

/// Runs training and writes `policy.bin` (best on validation), `final.bin`, checkpoints,
/// `learning_curve.csv` and `learning_curve.png` to the output folder.
pub fn run(args: &TrainArgs) -> Result<Checkpoint> {
    let cfg = args.config();
    let base = args.base_field()?;
    cfg.validate(base.grid()).context("impossible training settings")?;
    check_args(args)?;
    let resumed = match &args.resume {
        Some(p) => {
            let ck = Checkpoint::load(p)?;
            if ck.fingerprint != args.fingerprint() {
                bail!(
                    "checkpoint {} was made with other settings:\n  checkpoint: {}\n  now:        {}",
                    p.display(),
                    ck.fingerprint,
                    args.fingerprint()
                );
            }
            Some(ck)
        }
        None => None,
    };
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;

    let inputs = match args.features {
        FeatureSet::Basic => marlas_agent::features::FEATURES,
        FeatureSet::Intent => marlas_agent::features::INTENT_FEATURES,
    };
    let mut net = Mlp::init(&Mlp::shape_for(inputs), &mut stream(args.seed, Stream::Init));
    let mut adam = Adam::new(&net, args.lr);
    let mut best = net.clone();
    let mut best_score = f64::NEG_INFINITY;
    let mut best_epoch = 0;
    let mut curve = Vec::new();
    let mut start_epoch = 0;
    if let Some(ck) = resumed {
        net = Mlp::from_bytes(&ck.net, "checkpoint")?;
        best = Mlp::from_bytes(&ck.best, "checkpoint")?;
        if !adam.restore(ck.adam_t, &ck.adam_m, &ck.adam_v) {
            bail!("checkpoint optimiser state does not fit the network");
        }
        best_score = ck.best_score;
        best_epoch = ck.best_epoch;
        curve = ck.curve;
        start_epoch = ck.epochs_done;
    }

    let epochs = u64::from(args.epochs);
    let bar = if args.quiet { crate::progress::hidden() } else { crate::progress::bar(epochs, "", "epochs") };
    bar.set_position(u64::from(start_epoch));
    let started = Instant::now();
    let checkpoint =
        |net: &Mlp, best: &Mlp, adam: &Adam, epochs_done, best_score, best_epoch, curve: &Vec<CurveRow>| {
            let (t, m, v) = adam.state();
            Checkpoint {
                format: CHECKPOINT_FORMAT,
                fingerprint: args.fingerprint(),
                epochs_done,
                net: net.to_bytes(),
                best: best.to_bytes(),
                best_score,
                best_epoch,
                adam_t: t,
                adam_m: m,
                adam_v: v,
                curve: curve.clone(),
            }
        };
    for epoch in start_epoch..args.epochs {
        let t0 = Instant::now();
        let setting = epoch_setting(args, &base, &cfg, epoch);
        let shared = Arc::new(net.clone());
        let rollouts: Vec<Rollout> = (0..args.rollouts)
            .into_par_iter()
            .map(|m| rollout(&shared, &setting.field, &setting.cfg, &setting.start, args.seed, epoch, m))
            .collect();
        match args.algo {
            Algo::Reinforce => {
                let g = epoch_gradient(&net, &rollouts, cfg.gamma, args.credit_rule());
                adam.step(&mut net, &g);
            }
            Algo::Ppo => {
                let mut shuffle = stream(args.seed, Stream::Rollout { epoch, index: u32::MAX - 1 });
                ppo::update(&mut net, &mut adam, &rollouts, cfg.gamma, args.credit_rule(), &args.ppo(), &mut shuffle);
            }
        }

        let rets: Vec<f64> = rollouts
            .iter()
            .map(|r| r.rewards.iter().map(|rw| returns(rw, cfg.gamma)[0]).sum::<f64>() / setting.cfg.agents as f64)
            .collect();
        let (mean, std) = mean_std(&rets);
        let data = rollouts.iter().map(|r| r.discounted_data).sum::<f64>() / rollouts.len() as f64;
        let validation = if (epoch + 1) % args.eval_every.max(1) == 0 || epoch + 1 == args.epochs {
            let v = validate_with(&Controller::Marlas(Arc::new(net.clone())), &cfg, args.validation);
            if v > best_score {
                best_score = v;
                best = net.clone();
                best_epoch = epoch + 1;
            }
            Some(v)
        } else {
            None
        };
        let row = CurveRow {
            epoch: epoch + 1,
            mean_return: mean,
            std_return: std,
            min_return: rets.iter().copied().fold(f64::INFINITY, f64::min),
            max_return: rets.iter().copied().fold(f64::NEG_INFINITY, f64::max),
            mean_discounted_data: data,
            validation,
            seconds: t0.elapsed().as_secs_f64(),
        };
        let msg = format!(
            "return {:.3} (best rollout {:.3})  validation {}  best {:.3}@{}",
            row.mean_return,
            row.max_return,
            validation.map_or("-".to_string(), |v| format!("{v:.3}")),
            best_score,
            best_epoch
        );
        if args.quiet {
            eprintln!("epoch {}/{} {msg} ({:.2} s)", epoch + 1, args.epochs, row.seconds);
        }
        bar.set_message(msg);
        bar.inc(1);
        curve.push(row);
        if (epoch + 1) % args.checkpoint_every.max(1) == 0 {
            let ck = checkpoint(&net, &best, &adam, epoch + 1, best_score, best_epoch, &curve);
            ck.save(&args.out.join(format!("checkpoint-{:04}.ckpt", epoch + 1)))?;
            ck.save(&args.out.join("latest.ckpt"))?;
        }
    }
    bar.finish_and_clear();
    let ck = checkpoint(&net, &best, &adam, args.epochs, best_score, best_epoch, &curve);
    ck.save(&args.out.join("latest.ckpt"))?;
    best.save(&args.out.join("policy.bin")).context("cannot write policy.bin")?;
    net.save(&args.out.join("final.bin")).context("cannot write final.bin")?;
    checkpoint::write_curve(&args.out, &curve)?;
    eprintln!(
        "trained {} epochs in {:.1} s; best validation {:.4} at epoch {} -> {}",
        args.epochs - start_epoch,
        started.elapsed().as_secs_f64(),
        best_score,
        best_epoch,
        args.out.join("policy.bin").display()
    );
    Ok(ck)
}

#[cfg(test)]
mod tests;
