//! One episode in one process: the coordinator's world and N robot brains, passing each other
//! exactly the messages the distributed runtime carries over Zenoh (and in the same order), so
//! `marlas sim` and `marlas run` give the same trajectories for the same seed.

use marlas_agent::{Brain, Controller, Decision, Selection};
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::world::{TickRecord, Truth, World};
use marlas_shared::RobotId;
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::Field;
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::coordinator_to_agent::WorldMsg;
use marlas_shared::protocol::{decode, encode};
use marlas_shared::rng::{Stream, stream};

use crate::stall::StallWatch;

/// What an observer of the episode is shown after each tick.
pub trait Observer {
    /// Called after tick `rec.tick` is applied.
    fn tick(&mut self, _world: &World, _rec: &TickRecord) {}
    /// Called for each robot decision (training records them).
    fn decision(&mut self, _robot: RobotId, _brain: &Brain, _d: &Decision) {}
    /// Called after every robot decided and before the world steps; may replace actions
    /// (training's DAgger executes the teacher's move with probability beta).
    fn steer(&mut self, _world: &World, _actions: &mut [Option<marlas_shared::Action>]) {}
}

impl Observer for () {}

/// Counts of messages the brains refused.
#[derive(Debug, Default, Clone, Copy)]
pub struct Drops {
    pub histories: u64,
}

/// Runs `world` to its horizon with one brain per robot. `wire` round-trips every message
/// through the protocol encoding, exactly as the network would.
pub fn run(
    world: &mut World,
    controller: &Controller,
    selection: Selection,
    wire: bool,
    obs: &mut impl Observer,
) -> Result<Drops, marlas_agent::brain::SetupError> {
    let setup = world.setup(controller.name());
    let n = setup.config.agents;
    let mut brains: Vec<Option<Brain>> = (0..n as RobotId)
        .map(|i| Brain::new(i, &setup, controller.clone(), selection).map(Some))
        .collect::<Result<_, _>>()?;
    let mut drops = Drops::default();
    let mut outbox: Vec<(Vec<RobotId>, HistoryMsg)> = Vec::with_capacity(n);
    let mut actions = vec![None; n];
    while !world.done() {
        outbox.clear();
        actions.iter_mut().for_each(|a| *a = None);
        for (i, msg) in world.messages() {
            let msg = if wire { decode::<WorldMsg>(&encode(&msg)).expect("own encoding decodes") } else { msg };
            match msg {
                WorldMsg::Stop(_) => brains[usize::from(i)] = None,
                WorldMsg::Observe(o) => {
                    if let Some(h) = brains[usize::from(i)].as_mut().and_then(|b| b.observe(&o)) {
                        outbox.push((o.links.clone(), h));
                    }
                }
                // The world's deliveries of histories are the loop below here.
                WorldMsg::Setup(_) | WorldMsg::Heard(_) => {}
            }
        }
        for (links, h) in &outbox {
            let h = if wire { decode::<HistoryMsg>(&encode(h)).expect("own encoding decodes") } else { h.clone() };
            for &j in links {
                if brains[usize::from(j)].as_mut().is_some_and(|b| b.receive(&h).is_err()) {
                    drops.histories += 1;
                }
            }
        }
        for (i, slot) in brains.iter_mut().enumerate() {
            if let Some(b) = slot.as_mut() {
                let d = b.decide();
                obs.decision(i as RobotId, b, &d);
                actions[i] = Some(d.action);
            }
        }
        obs.steer(world, &mut actions);
        let rec = world.step(&actions);
        obs.tick(world, &rec);
    }
    Ok(drops)
}

/// One deployment episode of `controller` on a fixed `field` from `rule`'s start cells (argmax,
/// or `cfg.rules.act` in the first ticks): its summary and how many robots stalled
/// (`crate::stall`). Training's validation runs on it; experiments go through run specs.
pub fn deploy(
    controller: &Controller,
    field: &Field,
    cfg: &ModelConfig,
    rule: &StartRule,
    seed: u64,
) -> anyhow::Result<(marlas_coordinator::Summary, usize)> {
    let starts = rule.cells(&marlas_shared::Walls::of(field), cfg.agents, &mut stream(seed, Stream::Starts))?;
    let mut world = World::new(Truth::Static(field.clone()), cfg.clone(), starts, seed, FailurePlan::default());
    let mut watch = StallObserver(StallWatch::new(&world));
    run(&mut world, controller, Selection::Argmax, false, &mut watch)
        .map_err(|e| anyhow::anyhow!("the robots refused the setup: {e}"))?;
    Ok((world.summary(controller.name(), "eval"), watch.0.count()))
}

struct StallObserver(StallWatch);

impl Observer for StallObserver {
    fn tick(&mut self, world: &World, rec: &TickRecord) {
        self.0.tick(world, rec);
    }
}

#[cfg(test)]
#[path = "episode_tests.rs"]
mod tests;
