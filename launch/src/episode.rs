//! One episode in one process: the coordinator's world and N robot brains, passing each other
//! exactly the messages the distributed runtime carries over Zenoh (and in the same order), so
//! `marlas sim` and `marlas run` give the same trajectories for the same seed.

use marlas_agent::{Brain, Controller, Decision, Selection};
use marlas_coordinator::world::{TickRecord, World};
use marlas_shared::RobotId;
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::coordinator_to_agent::WorldMsg;
use marlas_shared::protocol::{decode, encode};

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
                WorldMsg::Setup(_) => {}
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

#[cfg(test)]
#[path = "episode_tests.rs"]
mod tests;
