//! `marlas train`: centralised training with decentralised execution (paper section 3). Every
//! robot runs the same policy on its own beliefs; REINFORCE with the per-robot, per-tick baseline
//! b_t^i = mean over the M rollouts of G_t^i, and Adam (or imitation of the centralised oracle,
//! `dagger.rs`). A training spec (`spec.rs`) may chain stages, each fine-tuning the last. Rollouts run in parallel on every core; their seeds derive
//! from (run seed, epoch, rollout) and gradients are summed in rollout order, so the same seed
//! gives the same weights whatever the number of threads.

mod args;
pub mod checkpoint;
mod credit;
pub mod dagger;
pub mod rollout;
pub mod spec;
pub mod validation;

use std::sync::Arc;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use indicatif::ProgressBar;
use marlas_agent::Controller;
use marlas_agent::grad::{Adam, Grads, policy_gradient};
use marlas_agent::policy::Mlp;
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::{self, Field};
use marlas_shared::rng::{Stream, stream};
use ndarray::Array2;
use rand::Rng as _;
use rayon::prelude::*;

use args::check_args;
pub use args::{Algo, Credit, Curriculum, FieldMode, TrainArgs, Validation};
use checkpoint::{CHECKPOINT_FORMAT, Checkpoint, CurveRow};
use rollout::{Rollout, returns, rollout};
pub use validation::{
    Detail, FAMILY_RASTERS, ValidationSet, validate, validate_detail, validate_seeds, validate_with, validation_fields,
};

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
            // No draw when the share is 0.
            let field = if args.ridge_share > 0.0 && rng.random_bool(args.ridge_share) {
                field::ridges(side, side, rng.random_range(1..=4), s)
            } else if rng.random_range(0..4u32) == 0 {
                field::reaction_diffusion(side, side, s.max(1))
            } else {
                field::mixture_of_gaussians(side, side, rng.random_range(1..=12), s)
            };
            EpochSetting { cfg: ModelConfig { agents, ..cfg.clone() }, field, start }
        }
    }
}

/// Each robot's per-tick reward in `r` under the credit rule (`gamma` discounts the difference
/// rule's counterfactual visits).
pub fn credited(r: &Rollout, credit: Credit, gamma: f64) -> Vec<Vec<f64>> {
    match credit {
        Credit::Individual => r.rewards.clone(),
        Credit::Difference => credit::difference(&r.rewards, &r.data, &r.cells, gamma),
    }
}

/// One epoch's REINFORCE gradient from its rollouts.
pub fn epoch_gradient(net: &Mlp, rollouts: &[Rollout], gamma: f64, credit: Credit) -> Grads {
    let n = rollouts[0].rewards.len();
    let m = rollouts.len();
    // G[m][i][t]
    let g: Vec<Vec<Vec<f64>>> =
        rollouts.iter().map(|r| credited(r, credit, gamma).iter().map(|rw| returns(rw, gamma)).collect()).collect();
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

/// What a run carries from epoch to epoch (and a checkpoint holds).
struct State {
    net: Mlp,
    adam: Adam,
    best: Mlp,
    best_score: f64,
    best_epoch: u32,
    curve: Vec<CurveRow>,
    start_epoch: u32,
}

impl State {
    fn checkpoint(&self, args: &TrainArgs, epochs_done: u32) -> Checkpoint {
        let (t, m, v) = self.adam.state();
        Checkpoint {
            format: CHECKPOINT_FORMAT,
            fingerprint: args.fingerprint(),
            epochs_done,
            net: self.net.to_bytes(),
            best: self.best.to_bytes(),
            best_score: self.best_score,
            best_epoch: self.best_epoch,
            adam_t: t,
            adam_m: m,
            adam_v: v,
            curve: self.curve.clone(),
        }
    }
}

/// The starting state: a fresh seeded network, `--init`'s weights, or a checkpoint to resume.
fn initial_state(args: &TrainArgs) -> Result<State> {
    let mut net = Mlp::init(&Mlp::shape(), &mut stream(args.seed, Stream::Init));
    if let Some(p) = &args.init {
        // `Mlp::load` refuses a network of another shape, naming the file.
        net = Mlp::load(p).with_context(|| format!("cannot start from --init {}", p.display()))?;
        // Trained on here under this run's rules, which its files will record.
        net.rules = None;
    }
    let adam = Adam::new(&net, args.lr);
    let mut st = State {
        best: net.clone(),
        net,
        adam,
        best_score: f64::NEG_INFINITY,
        best_epoch: 0,
        curve: Vec::new(),
        start_epoch: 0,
    };
    let Some(p) = &args.resume else { return Ok(st) };
    let ck = Checkpoint::load(p)?;
    let now = args.fingerprint();
    if ck.fingerprint != now {
        bail!(
            "checkpoint {} was made with other settings: {}",
            p.display(),
            checkpoint::differences(&ck.fingerprint, &now)
        );
    }
    st.net = Mlp::from_bytes(&ck.net, "checkpoint")?;
    st.best = Mlp::from_bytes(&ck.best, "checkpoint")?;
    if !st.adam.restore(ck.adam_t, &ck.adam_m, &ck.adam_v) {
        bail!("checkpoint optimiser state does not fit the network");
    }
    st.best_score = ck.best_score;
    st.best_epoch = ck.best_epoch;
    st.curve = ck.curve;
    st.start_epoch = ck.epochs_done;
    Ok(st)
}

/// What one epoch's update measured: each rollout's mean training return, the mean team
/// discounted data reward, and a note for the log.
struct Outcome {
    returns: Vec<f64>,
    data: f64,
    note: String,
}

/// One epoch of the chosen update on the epoch's setting.
fn train_epoch(
    args: &TrainArgs,
    st: &mut State,
    buf: Option<&mut dagger::Buffer>,
    s: &EpochSetting,
    epoch: u32,
) -> Outcome {
    if let Some(buf) = buf {
        let e = dagger::epoch(&mut st.net, &mut st.adam, buf, s, &args.dagger(), args.rollouts, args.seed, epoch);
        let note = format!(
            "  imitation loss {:.3}->{:.3} agree {:.3} beta {:.3} data {}",
            e.loss_first, e.loss_last, e.agreement, e.beta, e.buffer
        );
        return Outcome { returns: e.returns, data: e.discounted_data, note };
    }
    let shared = Arc::new(st.net.clone());
    let rollouts: Vec<Rollout> = (0..args.rollouts)
        .into_par_iter()
        .map(|m| rollout(&shared, &s.field, &s.cfg, &s.start, args.seed, epoch, m))
        .collect();
    let gamma = s.cfg.gamma;
    let g = epoch_gradient(&st.net, &rollouts, gamma, args.credit);
    st.adam.step(&mut st.net, &g);
    let returns = rollouts
        .iter()
        .map(|r| r.rewards.iter().map(|rw| returns(rw, gamma)[0]).sum::<f64>() / s.cfg.agents as f64)
        .collect();
    let data = rollouts.iter().map(|r| r.discounted_data).sum::<f64>() / rollouts.len() as f64;
    Outcome { returns, data, note: String::new() }
}

/// Scores the network on the validation fields every `--eval-every` epochs and at the end,
/// keeping the best.
fn validate_epoch(set: &ValidationSet, args: &TrainArgs, cfg: &ModelConfig, st: &mut State, epoch: u32) -> Option<f64> {
    if !(epoch + 1).is_multiple_of(args.eval_every.max(1)) && epoch + 1 != args.epochs {
        return None;
    }
    let v = validate_with(&Controller::Marlas(Arc::new(st.net.clone())), cfg, set);
    if v > st.best_score {
        st.best_score = v;
        st.best = st.net.clone();
        st.best_epoch = epoch + 1;
    }
    Some(v)
}

fn curve_row(epoch: u32, out: &Outcome, validation: Option<f64>, seconds: f64) -> CurveRow {
    let (mean, std) = mean_std(&out.returns);
    CurveRow {
        epoch: epoch + 1,
        mean_return: mean,
        std_return: std,
        min_return: out.returns.iter().copied().fold(f64::INFINITY, f64::min),
        max_return: out.returns.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        mean_discounted_data: out.data,
        validation,
        seconds,
    }
}

fn progress_bar(args: &TrainArgs, start_epoch: u32) -> ProgressBar {
    let epochs = u64::from(args.epochs);
    let bar = if args.quiet { crate::progress::hidden() } else { crate::progress::bar(epochs, "", "epochs") };
    bar.set_position(u64::from(start_epoch));
    bar
}

/// The checks of one training run before any work, and what it trains and validates on.
pub(super) fn prepare(args: &TrainArgs) -> Result<(ModelConfig, Field, ValidationSet)> {
    let cfg = args.config();
    let base = args.base_field()?;
    cfg.validate(base.grid()).context("impossible training settings")?;
    check_args(args)?;
    if args.curriculum == Curriculum::Fixed && args.field_mode == FieldMode::Fixed {
        // Every epoch draws random starts among this field's passable cells.
        StartRule::Random
            .cells(&marlas_shared::Walls::of(&base), cfg.agents, &mut stream(args.seed, Stream::Starts))
            .with_context(|| format!("--field {}", args.field))?;
    }
    let set = ValidationSet::new(args.validation, &args.data_dir, cfg.agents)?;
    Ok((cfg, base, set))
}

/// Runs one training run and writes `policy.bin` (best on validation), `final.bin`,
/// checkpoints, `learning_curve.csv` and `learning_curve.png` to its output folder
/// (`spec::train` is the command, which may chain several).
pub fn run(args: &TrainArgs) -> Result<Checkpoint> {
    let (cfg, base, set) = prepare(args)?;
    let mut st = initial_state(args)?;
    std::fs::create_dir_all(&args.out).with_context(|| format!("cannot create {}", args.out.display()))?;
    let mut buf = (args.algo == Algo::Dagger).then(|| dagger::Buffer::new(st.net.input_size(), args.dagger_buffer));
    let bar = progress_bar(args, st.start_epoch);
    let started = Instant::now();
    for epoch in st.start_epoch..args.epochs {
        let t0 = Instant::now();
        let setting = epoch_setting(args, &base, &cfg, epoch);
        let out = train_epoch(args, &mut st, buf.as_mut(), &setting, epoch);
        let validation = validate_epoch(&set, args, &cfg, &mut st, epoch);
        let row = curve_row(epoch, &out, validation, t0.elapsed().as_secs_f64());
        let msg = format!(
            "return {:.3} (best rollout {:.3})  validation {}  best {:.3}@{}{}",
            row.mean_return,
            row.max_return,
            validation.map_or("-".to_string(), |v| format!("{v:.3}")),
            st.best_score,
            st.best_epoch,
            out.note
        );
        if args.quiet {
            eprintln!("epoch {}/{} {msg} ({:.2} s)", epoch + 1, args.epochs, row.seconds);
        }
        bar.set_message(msg);
        bar.inc(1);
        st.curve.push(row);
        if (epoch + 1) % args.checkpoint_every.max(1) == 0 {
            let ck = st.checkpoint(args, epoch + 1);
            ck.save(&args.out.join(format!("checkpoint-{:04}.ckpt", epoch + 1)))?;
            ck.save(&args.out.join("latest.ckpt"))?;
        }
    }
    bar.finish_and_clear();
    let ck = st.checkpoint(args, args.epochs);
    ck.save(&args.out.join("latest.ckpt"))?;
    // The files record the rules the network was trained under (its deployment's stall guard
    // included, though rollouts and validation run without it).
    let rules = &args.model.rules;
    st.best.clone().with_rules(rules.clone()).save(&args.out.join("policy.bin")).context("cannot write policy.bin")?;
    st.net.clone().with_rules(rules.clone()).save(&args.out.join("final.bin")).context("cannot write final.bin")?;
    checkpoint::write_curve(&args.out, &st.curve)?;
    eprintln!(
        "trained {} epochs in {:.1} s; best validation {:.4} at epoch {} -> {}",
        args.epochs - st.start_epoch,
        started.elapsed().as_secs_f64(),
        st.best_score,
        st.best_epoch,
        args.out.join("policy.bin").display()
    );
    Ok(ck)
}

#[cfg(test)]
mod tests;
