//! `marlas train --algo ppo`: PPO's clipped surrogate (Schulman et al. 2017) with generalised
//! advantage estimation and an entropy bonus, on the same rollouts as REINFORCE. The value
//! estimate V_t^i is the REINFORCE baseline (the mean over the epoch's M rollouts of robot i's
//! return from tick t, all rollouts sharing the epoch's setting), so no critic network is learned;
//! GAE(lambda) bootstraps on it: delta_t = r_t + gamma V_{t+1} - V_t, A_t = sum (gamma lambda)^k
//! delta_{t+k} (lambda = 1 gives REINFORCE's G_t - V_t). Advantages are normalised over the epoch,
//! then `passes` passes over the epoch's steps in `minibatches` shuffled minibatches, one Adam step
//! each. Minibatch gradients are summed over fixed chunks in order, so threads do not change them.

use marlas_agent::grad::{Adam, Grads, PpoBatch, log_probs, ppo_gradient};
use marlas_agent::policy::Mlp;
use ndarray::Array2;
use rand::seq::SliceRandom;
use rayon::prelude::*;

use super::CreditRule;
use super::rollout::{Rollout, returns};

/// PPO's settings (`marlas train --algo ppo`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PpoParams {
    pub passes: u32,
    pub minibatches: u32,
    pub clip: f32,
    pub entropy: f32,
    pub lambda: f64,
}

/// Rows per parallel gradient chunk (fixed, so sums do not depend on the thread count).
const CHUNK: usize = 1024;

/// GAE(lambda) advantages of one robot's rewards against the value estimate `value` (one per
/// tick; the value after the last tick is 0).
pub fn gae(rewards: &[f64], value: &[f64], gamma: f64, lambda: f64) -> Vec<f64> {
    let h = rewards.len();
    let mut adv = vec![0.0; h];
    let mut acc = 0.0;
    for t in (0..h).rev() {
        let next = if t + 1 < h { value[t + 1] } else { 0.0 };
        let delta = rewards[t] + gamma * next - value[t];
        acc = delta + gamma * lambda * acc;
        adv[t] = acc;
    }
    adv
}

/// The epoch's policy steps as one batch: features, actions and normalised advantages.
struct Steps {
    x: Array2<f32>,
    actions: Vec<usize>,
    advantage: Vec<f32>,
}

fn steps(width: usize, rollouts: &[Rollout], gamma: f64, credit: CreditRule, lambda: f64) -> Steps {
    let rewards: Vec<Vec<Vec<f64>>> = rollouts.iter().map(|r| super::credited(r, credit, gamma)).collect();
    let n = rewards[0].len();
    let m = rollouts.len();
    let g: Vec<Vec<Vec<f64>>> = rewards.iter().map(|rs| rs.iter().map(|rw| returns(rw, gamma)).collect()).collect();
    let h = g[0][0].len();
    let value: Vec<Vec<f64>> =
        (0..n).map(|i| (0..h).map(|t| g.iter().map(|gm| gm[i][t]).sum::<f64>() / m as f64).collect()).collect();
    let rows: usize = rollouts.iter().map(|r| r.steps.iter().map(Vec::len).sum::<usize>()).sum();
    let mut x = Array2::<f32>::zeros((rows, width));
    let mut actions = Vec::with_capacity(rows);
    let mut adv = Vec::with_capacity(rows);
    let mut k = 0;
    for (mi, r) in rollouts.iter().enumerate() {
        for (i, robot_steps) in r.steps.iter().enumerate() {
            let a = gae(&rewards[mi][i], &value[i], gamma, lambda);
            for s in robot_steps {
                x.row_mut(k).assign(&ndarray::ArrayView1::from(&s.features[..width]));
                actions.push(usize::from(s.action));
                adv.push(a[s.tick as usize]);
                k += 1;
            }
        }
    }
    let mean = adv.iter().sum::<f64>() / rows.max(1) as f64;
    let sd = (adv.iter().map(|a| (a - mean).powi(2)).sum::<f64>() / rows.max(1) as f64).sqrt().max(1e-8);
    let advantage = adv.iter().map(|a| ((a - mean) / sd) as f32).collect();
    Steps { x, actions, advantage }
}

/// One epoch of PPO updates of `net` on `rollouts` (collected with `net` as it is now).
pub fn update(
    net: &mut Mlp,
    adam: &mut Adam,
    rollouts: &[Rollout],
    gamma: f64,
    credit: CreditRule,
    p: &PpoParams,
    shuffle: &mut marlas_shared::rng::Rng,
) {
    let s = steps(net.input_size(), rollouts, gamma, credit, p.lambda);
    let rows = s.actions.len();
    if rows == 0 {
        return;
    }
    let old = log_probs(net, s.x.view(), &s.actions);
    let mut order: Vec<usize> = (0..rows).collect();
    let size = rows.div_ceil(p.minibatches.max(1) as usize);
    for _ in 0..p.passes {
        order.shuffle(shuffle);
        for batch in order.chunks(size) {
            let g = minibatch_gradient(net, &s, &old, batch, p);
            adam.step(net, &g);
        }
    }
}

fn minibatch_gradient(net: &Mlp, s: &Steps, old: &[f32], batch: &[usize], p: &PpoParams) -> Grads {
    let scale = 1.0 / batch.len() as f32;
    let parts: Vec<Grads> = batch
        .par_chunks(CHUNK)
        .map(|idx| {
            let x = s.x.select(ndarray::Axis(0), idx);
            let actions: Vec<usize> = idx.iter().map(|&k| s.actions[k]).collect();
            let old_log_prob: Vec<f32> = idx.iter().map(|&k| old[k]).collect();
            let advantage: Vec<f32> = idx.iter().map(|&k| s.advantage[k]).collect();
            let b = PpoBatch {
                x: x.view(),
                actions: &actions,
                old_log_prob: &old_log_prob,
                advantage: &advantage,
                scale,
                clip: p.clip,
                entropy: p.entropy,
            };
            ppo_gradient(net, &b).1
        })
        .collect();
    let mut total = Grads::zeros_like(net);
    for g in &parts {
        total.add(g);
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gae_with_lambda_one_is_return_minus_value() {
        let r = [1.0, 0.0, 2.0];
        let v = [0.5, 0.25, 1.0];
        let a = gae(&r, &v, 0.5, 1.0);
        let g = returns(&r, 0.5);
        for t in 0..3 {
            assert!((a[t] - (g[t] - v[t])).abs() < 1e-12);
        }
        // lambda = 0: the one-step TD error.
        let td = gae(&r, &v, 0.5, 0.0);
        assert!((td[0] - (1.0 + 0.5 * 0.25 - 0.5)).abs() < 1e-12);
        assert!((td[2] - (2.0 - 1.0)).abs() < 1e-12);
    }
}
