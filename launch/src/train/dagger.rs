//! `marlas train --algo dagger`: imitation of the centralised oracle (Ross, Gordon and Bagnell
//! 2011, DAgger), the CTDE teacher. Every epoch rolls out the student as deployed (each robot
//! its own beliefs and features, the deployment rule), and at every visited joint state labels
//! each robot's state with the oracle's move for that robot (`oracle::team_moves`: the truth,
//! every position, robots planning in id order, earlier robots' depth-3 plans claiming their
//! cells). With probability beta_e = beta * decay^e a robot executes the teacher's move instead
//! of its own (epoch 0 with beta = 1 is behaviour cloning). The labelled states are aggregated
//! over epochs in a bounded reservoir (a uniform sample of everything seen, `--dagger-buffer`
//! rows), and each epoch takes `--dagger-steps` Adam steps of the mean cross-entropy on
//! minibatches drawn from it. Everything follows from the run seed; gradients are summed over
//! fixed chunks in order, so the thread count does not change the weights.

use std::sync::Arc;

use marlas_agent::features::FEATURES;
use marlas_agent::grad::{Adam, Grads, imitation_gradient};
use marlas_agent::policy::Mlp;
use marlas_agent::{Brain, Controller, Decision, Selection};
use marlas_coordinator::world::{TickRecord, World};
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::Field;
use marlas_shared::rng::{Rng, Stream, stream};
use marlas_shared::{Action, RobotId};
use ndarray::Array2;
use rand::Rng as _;
use rayon::prelude::*;

use crate::episode::{self, Observer};
use crate::oracle;

/// DAgger's settings (`marlas train --algo dagger`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaggerParams {
    /// Probability of executing the teacher's move in epoch 0.
    pub beta: f64,
    /// beta_e = beta * decay^e.
    pub decay: f64,
    /// Adam steps per epoch.
    pub steps: u32,
    /// Rows per minibatch.
    pub batch: usize,
    /// Largest aggregated data set, in rows.
    pub buffer: usize,
}

impl DaggerParams {
    /// The teacher's share of the executed moves in `epoch`.
    pub fn beta_at(&self, epoch: u32) -> f64 {
        self.beta * self.decay.powi(epoch.min(i32::MAX as u32) as i32)
    }
}

/// Rows per parallel gradient chunk (fixed, so sums do not depend on the thread count).
const CHUNK: usize = 256;

/// The aggregated data set: student features and teacher labels, a uniform reservoir sample of
/// every labelled state seen, at most `cap` rows.
#[derive(Debug, Clone)]
pub struct Buffer {
    width: usize,
    cap: usize,
    x: Vec<f32>,
    labels: Vec<u8>,
    seen: u64,
}

impl Buffer {
    pub fn new(width: usize, cap: usize) -> Self {
        Self { width, cap: cap.max(1), x: Vec::new(), labels: Vec::new(), seen: 0 }
    }

    pub fn len(&self) -> usize {
        self.labels.len()
    }

    pub fn is_empty(&self) -> bool {
        self.labels.is_empty()
    }

    /// Rows offered so far (kept or not).
    pub fn seen(&self) -> u64 {
        self.seen
    }

    /// Offers one labelled state; reservoir sampling keeps each offered row with equal chance.
    pub fn push(&mut self, features: &[f32], label: u8, rng: &mut Rng) {
        self.seen += 1;
        let f = &features[..self.width];
        if self.labels.len() < self.cap {
            self.x.extend_from_slice(f);
            self.labels.push(label);
            return;
        }
        let j = rng.random_range(0..self.seen);
        if let Ok(j) = usize::try_from(j)
            && j < self.cap
        {
            self.x[j * self.width..(j + 1) * self.width].copy_from_slice(f);
            self.labels[j] = label;
        }
    }

    pub fn row(&self, k: usize) -> (&[f32], usize) {
        (&self.x[k * self.width..(k + 1) * self.width], usize::from(self.labels[k]))
    }

    /// The rows `idx` as a batch.
    fn batch(&self, idx: &[usize]) -> (Array2<f32>, Vec<usize>) {
        let mut x = Array2::<f32>::zeros((idx.len(), self.width));
        let mut labels = Vec::with_capacity(idx.len());
        for (r, &k) in idx.iter().enumerate() {
            let (f, l) = self.row(k);
            x.row_mut(r).assign(&ndarray::ArrayView1::from(f));
            labels.push(l);
        }
        (x, labels)
    }
}

/// One labelled state: the student's input and the teacher's move.
#[derive(Debug, Clone)]
pub struct Labelled {
    pub features: [f32; FEATURES],
    pub label: u8,
    /// The student's own choice (before the teacher's override), for the agreement rate.
    pub student: u8,
}

/// A finished DAgger rollout.
#[derive(Debug, Clone)]
pub struct DaggerRollout {
    pub samples: Vec<Labelled>,
    /// rewards[i][t]: robot i's training reward at tick t.
    pub rewards: Vec<Vec<f64>>,
    pub discounted_data: f64,
    /// Executed moves that were the teacher's.
    pub teacher_moves: u64,
}

/// The teacher: labels every robot's decision with the oracle's move and, with probability
/// beta, executes it.
pub struct Teacher {
    gamma: f64,
    depth: usize,
    beta: f64,
    coin: Rng,
    consumed: Vec<bool>,
    /// This tick's student decisions: (features, action), by robot.
    pending: Vec<Option<([f32; FEATURES], u8)>>,
    pub samples: Vec<Labelled>,
    pub rewards: Vec<Vec<f64>>,
    pub teacher_moves: u64,
}

impl Teacher {
    /// A teacher for `world` as it is before its first tick.
    pub fn new(world: &World, gamma: f64, depth: usize, beta: f64, coin: Rng) -> Self {
        let grid = world.grid();
        let n = world.positions().len();
        let mut consumed = vec![false; grid.cells()];
        world.positions().iter().for_each(|&s| consumed[grid.index(s)] = true);
        Self {
            gamma,
            depth,
            beta,
            coin,
            consumed,
            pending: vec![None; n],
            samples: Vec::new(),
            rewards: vec![Vec::new(); n],
            teacher_moves: 0,
        }
    }

    /// The oracle's move for every robot of `world` now (`oracle::team_moves`).
    pub fn labels(&self, world: &World) -> Vec<Option<Action>> {
        let active: Vec<bool> = (0..world.positions().len()).map(|i| world.is_active(i as RobotId)).collect();
        oracle::team_moves(
            world.grid(),
            world.field().data(),
            &self.consumed,
            world.positions(),
            &active,
            self.gamma,
            self.depth,
        )
    }
}

impl Observer for Teacher {
    fn decision(&mut self, robot: RobotId, brain: &Brain, d: &Decision) {
        let mut features = [0.0; FEATURES];
        features[..brain.features().len()].copy_from_slice(brain.features());
        self.pending[usize::from(robot)] = Some((features, d.action.index() as u8));
    }

    fn steer(&mut self, world: &World, actions: &mut [Option<Action>]) {
        let grid = world.grid();
        let labels = self.labels(world);
        for (i, (slot, label)) in actions.iter_mut().zip(labels).enumerate() {
            let pending = self.pending[i].take();
            let (Some(a), Some(label)) = (slot.as_mut(), label) else { continue };
            // A move off the grid is a move no deployed robot can take (the mask forbids it).
            let (dr, dc) = label.delta();
            let own = world.positions()[i];
            let on_grid = grid.contains(i64::from(own.row) + dr, i64::from(own.col) + dc);
            if let (Some((features, student)), true) = (pending, on_grid) {
                self.samples.push(Labelled { features, label: label.index() as u8, student });
            }
            if self.coin.random::<f64>() < self.beta {
                *a = label;
                self.teacher_moves += 1;
            }
        }
    }

    fn tick(&mut self, world: &World, rec: &TickRecord) {
        let grid = world.grid();
        for (i, r) in rec.reward.iter().enumerate() {
            self.rewards[i].push(*r);
            if world.is_active(i as RobotId) {
                self.consumed[grid.index(world.positions()[i])] = true;
            }
        }
    }
}

/// One DAgger rollout: the student (`net`, deployed with argmax and the deployment rule) on
/// `field` from starts by `rule`, the teacher labelling and executing with probability `beta`.
#[allow(clippy::too_many_arguments)]
pub fn rollout(
    net: &Arc<Mlp>,
    field: &Field,
    cfg: &ModelConfig,
    rule: &StartRule,
    beta: f64,
    seed: u64,
    epoch: u32,
    index: u32,
) -> DaggerRollout {
    let (mut world, rng) = super::rollout::rollout_world(field, cfg, rule, seed, epoch, index);
    let mut teacher = Teacher::new(&world, cfg.gamma, oracle::DEPTH, beta, rng);
    episode::run(&mut world, &Controller::Marlas(net.clone()), Selection::Argmax, false, &mut teacher)
        .expect("training settings were validated");
    let summary = world.summary("marlas", "training");
    DaggerRollout {
        samples: teacher.samples,
        rewards: teacher.rewards,
        discounted_data: summary.discounted_reward,
        teacher_moves: teacher.teacher_moves,
    }
}

/// Mean cross-entropy of `net` on the rows `idx` of `buf`, and its gradient; chunks summed in
/// order.
pub fn batch_gradient(net: &Mlp, buf: &Buffer, idx: &[usize]) -> (f32, Grads) {
    let scale = 1.0 / idx.len().max(1) as f32;
    let parts: Vec<(f32, Grads)> = idx
        .par_chunks(CHUNK)
        .map(|rows| {
            let (x, labels) = buf.batch(rows);
            imitation_gradient(net, x.view(), &labels, scale)
        })
        .collect();
    let mut total = Grads::zeros_like(net);
    let mut loss = 0.0;
    for (l, g) in &parts {
        loss += l;
        total.add(g);
    }
    (loss, total)
}

/// `steps` Adam steps on minibatches of `batch` rows drawn from `buf`; the mean loss of the
/// first and of the last step.
pub fn update(net: &mut Mlp, adam: &mut Adam, buf: &Buffer, steps: u32, batch: usize, rng: &mut Rng) -> (f32, f32) {
    if buf.is_empty() {
        return (0.0, 0.0);
    }
    let size = batch.clamp(1, buf.len());
    let (mut first, mut last) = (f32::NAN, f32::NAN);
    for s in 0..steps {
        let idx: Vec<usize> = (0..size).map(|_| rng.random_range(0..buf.len())).collect();
        let (loss, g) = batch_gradient(net, buf, &idx);
        adam.step(net, &g);
        if s == 0 {
            first = loss;
        }
        last = loss;
    }
    (first, last)
}

/// What one DAgger epoch measured.
#[derive(Debug, Clone)]
pub struct EpochStats {
    /// Per-rollout mean over robots of the training return from tick 0.
    pub returns: Vec<f64>,
    pub discounted_data: f64,
    pub loss_first: f32,
    pub loss_last: f32,
    /// Share of this epoch's labelled states where the student chose the teacher's move.
    pub agreement: f64,
    pub beta: f64,
    pub buffer: usize,
}

/// One DAgger epoch: `rollouts` rollouts of the setting in parallel, their labels aggregated
/// into `buf` in rollout order, then the epoch's Adam steps.
#[allow(clippy::too_many_arguments)]
pub fn epoch(
    net: &mut Mlp,
    adam: &mut Adam,
    buf: &mut Buffer,
    setting: &super::EpochSetting,
    p: &DaggerParams,
    rollouts: u32,
    seed: u64,
    epoch: u32,
) -> EpochStats {
    let beta = p.beta_at(epoch);
    let shared = Arc::new(net.clone());
    let done: Vec<DaggerRollout> = (0..rollouts)
        .into_par_iter()
        .map(|m| rollout(&shared, &setting.field, &setting.cfg, &setting.start, beta, seed, epoch, m))
        .collect();
    let mut rng = stream(seed, Stream::Rollout { epoch, index: u32::MAX - 2 });
    let (mut agree, mut total) = (0u64, 0u64);
    for r in &done {
        for s in &r.samples {
            buf.push(&s.features, s.label, &mut rng);
            agree += u64::from(s.label == s.student);
            total += 1;
        }
    }
    let (loss_first, loss_last) = update(net, adam, buf, p.steps, p.batch, &mut rng);
    let gamma = setting.cfg.gamma;
    let n = setting.cfg.agents as f64;
    let returns = done
        .iter()
        .map(|r| r.rewards.iter().map(|rw| super::rollout::returns(rw, gamma)[0]).sum::<f64>() / n)
        .collect();
    EpochStats {
        returns,
        discounted_data: done.iter().map(|r| r.discounted_data).sum::<f64>() / done.len().max(1) as f64,
        loss_first,
        loss_last,
        agreement: agree as f64 / total.max(1) as f64,
        beta,
        buffer: buf.len(),
    }
}

#[cfg(test)]
#[path = "dagger_tests.rs"]
mod tests;
