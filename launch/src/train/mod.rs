//! `marlas train`: centralised training with decentralised execution (paper section 3). Every
//! robot runs the same policy on its own beliefs; REINFORCE with the per-robot, per-tick baseline
//! b_t^i = mean over the M rollouts of G_t^i, and Adam. Rollouts run in parallel on every core;
//! their seeds derive from (run seed, epoch, rollout) and gradients are summed in rollout order,
//! so the same seed gives the same weights whatever the number of threads.

pub mod checkpoint;
pub mod rollout;

use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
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

/// Which reward each robot's return is built from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Credit {
    /// The team average of the robots' rewards (the paper's centralised reward).
    Team,
    /// Each robot's own reward.
    Individual,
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

    fn base_field(&self) -> Result<Field> {
        if self.field == "mog" {
            return Ok(field::training_field());
        }
        let s = field::TRAINING_SIZE;
        Ok(field::load_resampled(std::path::Path::new(&self.field), s, s)?)
    }
}

/// The validation fields: mixtures of Gaussians that are neither the training map nor a test
/// field. The shipped policy is the one that scores best on them.
pub fn validation_fields() -> Vec<Field> {
    [1001u64, 1002, 1003].iter().map(|&s| field::mixture_of_gaussians(30, 30, field::TRAINING_COMPONENTS, s)).collect()
}

/// Mean team discounted data reward of argmax deployment over the validation fields, with
/// robots in a row and in the corner, seeds 0..4.
pub fn validate(controller: &Controller, cfg: &ModelConfig) -> f64 {
    let fields = validation_fields();
    let cases: Vec<(usize, StartRule, u64)> = (0..fields.len())
        .flat_map(|f| {
            [StartRule::Row, StartRule::Corner].into_iter().flat_map(move |r| (0..4u64).map(move |s| (f, r.clone(), s)))
        })
        .collect();
    let total: f64 = cases
        .par_iter()
        .map(|(f, rule, s)| crate::evaluate::trial(controller, &fields[*f], cfg, rule, *s).0.discounted_reward)
        .collect::<Vec<f64>>()
        .iter()
        .sum();
    total / cases.len() as f64
}

/// One epoch's REINFORCE gradient from its rollouts.
pub fn epoch_gradient(net: &Mlp, rollouts: &[Rollout], gamma: f64, credit: Credit) -> Grads {
    let n = rollouts[0].rewards.len();
    let m = rollouts.len();
    // G[m][i][t]
    let g: Vec<Vec<Vec<f64>>> = rollouts
        .iter()
        .map(|r| match credit {
            Credit::Individual => r.rewards.iter().map(|rw| returns(rw, gamma)).collect(),
            Credit::Team => {
                let h = r.rewards[0].len();
                let mean: Vec<f64> = (0..h).map(|t| r.rewards.iter().map(|rw| rw[t]).sum::<f64>() / n as f64).collect();
                vec![returns(&mean, gamma); n]
            }
        })
        .collect();
    let h = g[0][0].len();
    let baseline: Vec<Vec<f64>> =
        (0..n).map(|i| (0..h).map(|t| g.iter().map(|gm| gm[i][t]).sum::<f64>() / m as f64).collect()).collect();
    let scale = 1.0 / (n * m) as f64;
    let parts: Vec<Grads> = rollouts
        .par_iter()
        .enumerate()
        .map(|(mi, r)| {
            let rows: usize = r.steps.iter().map(Vec::len).sum();
            let mut x = Array2::<f32>::zeros((rows.max(1), marlas_agent::features::FEATURES));
            let mut actions = vec![0usize; rows.max(1)];
            let mut weights = vec![0.0f32; rows.max(1)];
            let mut k = 0;
            for (i, steps) in r.steps.iter().enumerate() {
                for s in steps {
                    x.row_mut(k).assign(&ndarray::ArrayView1::from(&s.features[..]));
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

/// Runs training and writes `policy.bin` (best on validation), `final.bin`, checkpoints,
/// `learning_curve.csv` and `learning_curve.png` to the output folder.
pub fn run(args: &TrainArgs) -> Result<Checkpoint> {
    let cfg = args.config();
    let base = args.base_field()?;
    cfg.validate(base.grid()).context("impossible training settings")?;
    if args.rollouts < 2 {
        bail!("--rollouts must be at least 2 (the baseline is a mean over rollouts)");
    }
    if !(args.lr.is_finite() && args.lr > 0.0) {
        bail!("--lr must be a positive number, got {}", args.lr);
    }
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

    let mut net = Mlp::init(&Mlp::shape(), &mut stream(args.seed, Stream::Init));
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

    let bar = if args.quiet { ProgressBar::hidden() } else { ProgressBar::new(u64::from(args.epochs)) };
    bar.set_style(
        ProgressStyle::with_template("{bar:30} {pos}/{len} epochs  {msg}  [{elapsed_precise}, {eta} left]")
            .expect("valid template"),
    );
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
        let field = match args.field_mode {
            FieldMode::Fixed => base.clone(),
            FieldMode::Random => {
                let s: u64 = stream(args.seed, Stream::Rollout { epoch, index: u32::MAX }).random();
                field::mixture_of_gaussians(base.h(), base.w(), field::TRAINING_COMPONENTS, s)
            }
        };
        let shared = Arc::new(net.clone());
        let rollouts: Vec<Rollout> =
            (0..args.rollouts).into_par_iter().map(|m| rollout(&shared, &field, &cfg, args.seed, epoch, m)).collect();
        let g = epoch_gradient(&net, &rollouts, cfg.gamma, args.credit);
        adam.step(&mut net, &g);

        let rets: Vec<f64> = rollouts
            .iter()
            .map(|r| r.rewards.iter().map(|rw| returns(rw, cfg.gamma)[0]).sum::<f64>() / cfg.agents as f64)
            .collect();
        let (mean, std) = mean_std(&rets);
        let data = rollouts.iter().map(|r| r.discounted_data).sum::<f64>() / rollouts.len() as f64;
        let validation = if (epoch + 1) % args.eval_every.max(1) == 0 || epoch + 1 == args.epochs {
            let v = validate(&Controller::Marlas(Arc::new(net.clone())), &cfg);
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
    write_curve(&args.out, &curve)?;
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

fn write_curve(dir: &std::path::Path, curve: &[CurveRow]) -> Result<()> {
    let mut csv =
        String::from("epoch,mean_return,std_return,min_return,max_return,mean_discounted_data,validation,seconds\n");
    for r in curve {
        csv.push_str(&format!(
            "{},{},{},{},{},{},{},{:.3}\n",
            r.epoch,
            r.mean_return,
            r.std_return,
            r.min_return,
            r.max_return,
            r.mean_discounted_data,
            r.validation.map_or(String::new(), |v| v.to_string()),
            r.seconds
        ));
    }
    marlas_coordinator::output::write_atomic(&dir.join("learning_curve.csv"), csv.as_bytes())?;
    let x: Vec<f64> = curve.iter().map(|r| f64::from(r.epoch)).collect();
    let mean: Vec<f64> = curve.iter().map(|r| r.mean_return).collect();
    let lo: Vec<f64> = curve.iter().map(|r| r.mean_return - r.std_return).collect();
    let hi: Vec<f64> = curve.iter().map(|r| r.mean_return + r.std_return).collect();
    let val: Vec<f64> = curve.iter().map(|r| r.validation.map_or(f64::NAN, |v| v / 5.0)).collect();
    let series = vec![
        marlas_coordinator::plot::Series {
            name: "return per robot, 1 sd".into(),
            x: x.clone(),
            y: mean,
            band: Some((lo, hi)),
        },
        marlas_coordinator::plot::Series { name: "validation (team / 5)".into(), x, y: val, band: None },
    ];
    let png = dir.join("learning_curve.png");
    marlas_coordinator::plot::line_chart("MARLAS training", "epoch", "discounted return", &series, &png)
        .with_context(|| format!("cannot write {}", png.display()))
}

#[cfg(test)]
mod tests;
