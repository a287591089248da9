//! One training rollout: a full episode of the in-process world with every robot sampling from
//! the current policy, recording what REINFORCE needs (features, actions, rewards).

use std::sync::Arc;

use marlas_agent::features::FEATURES;
use marlas_agent::policy::Mlp;
use marlas_agent::{Brain, Controller, Decision, Selection};
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::world::{TickRecord, Truth, World};
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::Field;
use marlas_shared::rng::{Rng, Stream, stream};
use marlas_shared::{RobotId, Walls};
use rand::Rng as _;

use crate::episode::{self, Observer};

/// The cell of a robot that is no longer active (`Rollout::cells`).
pub const NOWHERE: u32 = u32::MAX;

/// What one robot did at one tick, when its policy chose the action.
#[derive(Debug, Clone)]
pub struct Step {
    pub tick: u32,
    /// The policy's input (the first `Mlp::input_size` values are used).
    pub features: [f32; FEATURES],
    pub action: u8,
}

/// A finished rollout.
#[derive(Debug, Clone)]
pub struct Rollout {
    /// steps[i]: robot i's policy steps.
    pub steps: Vec<Vec<Step>>,
    /// rewards[i][t]: robot i's training reward for its move at tick t.
    pub rewards: Vec<Vec<f64>>,
    /// data[i][t]: the data robot i collected at tick t (the metric's share).
    pub data: Vec<Vec<f64>>,
    /// cells[i][t]: the cell (row-major index) robot i stood on after tick t's move, or
    /// [`NOWHERE`] once it has failed.
    pub cells: Vec<Vec<u32>>,
    /// Team discounted data reward (the evaluation metric), for the learning curve.
    pub discounted_data: f64,
}

struct Recorder {
    steps: Vec<Vec<Step>>,
    rewards: Vec<Vec<f64>>,
    data: Vec<Vec<f64>>,
    cells: Vec<Vec<u32>>,
}

impl Observer for Recorder {
    fn tick(&mut self, w: &World, rec: &TickRecord) {
        for (i, r) in rec.reward.iter().enumerate() {
            self.rewards[i].push(*r);
            self.data[i].push(rec.data[i]);
            // A failed robot holds its cell but collects nothing: it is nowhere for the credit.
            let k = w.grid().index(w.positions()[i]);
            let cell = if w.is_active(i as RobotId) { u32::try_from(k).unwrap_or(NOWHERE) } else { NOWHERE };
            self.cells[i].push(cell);
        }
    }

    fn decision(&mut self, robot: RobotId, brain: &Brain, d: &Decision) {
        if d.from_policy {
            let tick = self.rewards[usize::from(robot)].len() as u32;
            let mut features = [0.0; FEATURES];
            features[..brain.features().len()].copy_from_slice(brain.features());
            self.steps[usize::from(robot)].push(Step { tick, features, action: d.action.index() as u8 });
        }
    }
}

/// The world of rollout `index` of `epoch` on `field` (starts by `rule`, all drawn from the run
/// seed), and the rollout's stream after the world's seed was taken from it.
pub fn rollout_world(
    field: &Field,
    cfg: &ModelConfig,
    rule: &StartRule,
    seed: u64,
    epoch: u32,
    index: u32,
) -> (World, Rng) {
    let mut rng = stream(seed, Stream::Rollout { epoch, index });
    let world_seed: u64 = rng.random();
    let starts = rule
        .cells(&Walls::of(field), cfg.agents, &mut stream(world_seed, Stream::Starts))
        .expect("training settings were validated");
    let world = World::new(Truth::Static(field.clone()), cfg.clone(), starts, world_seed, FailurePlan::default());
    (world, rng)
}

/// Runs rollout `index` of `epoch` on `field`, from starts by `rule` drawn from the run seed.
pub fn rollout(
    net: &Arc<Mlp>,
    field: &Field,
    cfg: &ModelConfig,
    rule: &StartRule,
    seed: u64,
    epoch: u32,
    index: u32,
) -> Rollout {
    let (mut world, _) = rollout_world(field, cfg, rule, seed, epoch, index);
    let n = cfg.agents;
    let mut rec = Recorder {
        steps: vec![Vec::new(); n],
        rewards: vec![Vec::new(); n],
        data: vec![Vec::new(); n],
        cells: vec![Vec::new(); n],
    };
    episode::run(&mut world, &Controller::Marlas(net.clone()), Selection::Sample, false, &mut rec)
        .expect("training settings were validated");
    let summary = world.summary("marlas", "training");
    Rollout {
        steps: rec.steps,
        rewards: rec.rewards,
        data: rec.data,
        cells: rec.cells,
        discounted_data: summary.discounted_reward,
    }
}

/// Discounted returns G_t = r_t + gamma G_{t+1}.
pub fn returns(rewards: &[f64], gamma: f64) -> Vec<f64> {
    let mut g = vec![0.0; rewards.len()];
    let mut acc = 0.0;
    for t in (0..rewards.len()).rev() {
        acc = rewards[t] + gamma * acc;
        g[t] = acc;
    }
    g
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn returns_by_hand() {
        assert_eq!(returns(&[1.0, 0.0, 2.0], 0.5), vec![1.5, 1.0, 2.0]);
    }
}
