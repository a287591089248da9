//! The environment's core: the world and one brain per robot, driven tick by tick exactly as
//! `marlas sim` drives them (`marlas_launch::episode::run`: the world's messages, the histories
//! between linked robots, the decisions, the world's step), with each robot's move chosen in
//! Python between the brain's `prepare` (belief map and inputs) and `decide_with` (stall guard,
//! collision avoidance, wall safety).

use std::sync::Arc;

use marlas_agent::policy::Mlp;
use marlas_agent::{Brain, Controller, Decision, Selection};
use marlas_coordinator::World;
use marlas_coordinator::scenario::{RunArgs, Scenario};
use marlas_coordinator::spec::RunSpec;
use marlas_coordinator::world::Truth;
use marlas_shared::controller::ControllerKind;
use marlas_shared::geo::GeoRef;
use marlas_shared::protocol::coordinator_to_agent::WorldMsg;
use marlas_shared::{Action, RobotId};
use pyo3::prelude::*;
use pyo3::types::{PyBytes, PyDict};

use crate::MarlasError;

/// What each robot observes.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Observations {
    /// The learned policy's input vector.
    Features,
    /// The belief reward map, the summed teammate beliefs and the own cell, each H x W.
    Maps,
}

/// What a step gives: every robot's reward and data, the robots stopped, the horizon reached.
type Stepped = (Vec<f64>, Vec<f64>, Vec<usize>, bool);
/// A running robot's row, column, allowed moves, last applied move, whether it was replaced.
type Detail = (u16, u16, Vec<u8>, i64, bool);

/// Slack on the observation bounds for rounding (beliefs that sum to one, summed-area tables).
const SLACK: f32 = 1e-4;

/// One environment: a resolved run spec and, after `reset`, an episode of it.
#[pyclass(module = "marlas._core")]
pub struct Env {
    spec: RunSpec,
    truth: Truth,
    geo: Option<GeoRef>,
    net: Arc<Mlp>,
    observations: Observations,
    agents: usize,
    seed: u64,
    episode: Option<Episode>,
}

struct Episode {
    world: World,
    field_name: String,
    brains: Vec<Option<Brain>>,
    /// The last decision of each robot (the move the world applied, whether it was replaced).
    decisions: Vec<Option<Decision>>,
}

fn refuse(what: impl std::fmt::Display) -> PyErr {
    MarlasError::new_err(what.to_string())
}

#[pymethods]
impl Env {
    #[new]
    fn new(keys: &Bound<'_, PyDict>, observations: &str) -> PyResult<Self> {
        let what = "marlas.parallel_env";
        if keys.contains("controller")? {
            return Err(refuse(format!(
                "{what}: key controller: the environment's agents choose the moves (controller is a key of marlas.sim)"
            )));
        }
        let observations = match observations {
            "features" => Observations::Features,
            "maps" => Observations::Maps,
            other => {
                return Err(refuse(format!("{what}: observations='{other}': use 'features' or 'maps'")));
            }
        };
        // With a policy file the run adopts the rules it records, as `marlas sim --policy` does;
        // without one the keys' rules (default: the marlas preset) are the run's.
        let kind = if keys.contains("policy")? { ControllerKind::Marlas } else { ControllerKind::Greedy };
        let mut spec = crate::keys::spec_of(keys, what, Some(kind))?;
        if kind == ControllerKind::Greedy && spec.policy.is_some() {
            // A spec file's policy: its rules, as for a policy key.
            spec = crate::keys::spec_of(keys, what, Some(ControllerKind::Marlas))?;
        }
        spec.controller = ControllerKind::Marlas;
        let scenario = Scenario::from_args(&spec.run).map_err(|e| refuse(format!("{what}: {e}")))?;
        let net = match &spec.policy {
            Some(p) => Arc::new(Mlp::load(p).map_err(|e| refuse(format!("{what}: {e}")))?),
            None => Arc::new(marlas_agent::policy::shipped()),
        };
        Ok(Self {
            agents: scenario.config.agents,
            seed: scenario.seed,
            truth: scenario.truth,
            geo: scenario.geo,
            spec,
            net,
            observations,
            episode: None,
        })
    }

    /// The number of robots.
    #[getter]
    fn agents(&self) -> usize {
        self.agents
    }

    /// The grid's (H, W).
    #[getter]
    fn grid(&self) -> (usize, usize) {
        self.spec.run.size
    }

    /// The horizon H.
    #[getter]
    fn horizon(&self) -> u32 {
        self.spec.run.model.horizon
    }

    /// The resolved run spec as TOML.
    fn spec_toml(&self) -> PyResult<String> {
        self.spec.to_toml().map_err(refuse)
    }

    /// The rules the episode runs under, as JSON.
    fn rules_json(&self) -> String {
        serde_json::to_string(&self.spec.run.model.rules).expect("rules serialise")
    }

    /// The seed of the current (or, before the first reset, the next) episode.
    #[getter]
    fn seed(&self) -> u64 {
        self.seed
    }

    /// (shape, low, high) of one robot's observation (float32, little-endian bytes). Region sums
    /// come from summed-area tables in f64, whose rounding leaves values within [`SLACK`] of
    /// their exact range.
    fn observation_bounds<'py>(&self, py: Python<'py>) -> (Vec<usize>, Bound<'py, PyBytes>, Bound<'py, PyBytes>) {
        let (h, w) = self.spec.run.size;
        let mates = self.agents.saturating_sub(1) as f32 * (1.0 + SLACK) + SLACK;
        // The belief map never exceeds the prior, which is the true field (for a fixed field).
        let top = match &self.truth {
            Truth::Static(f) => f.max() as f32 * (1.0 + SLACK),
            Truth::Varying(_) => f32::INFINITY,
        };
        let (shape, low, high): (Vec<usize>, Vec<f32>, Vec<f32>) = match self.observations {
            Observations::Features => {
                let r = marlas_agent::features::REGIONS;
                let mut high = vec![1.0f32; r];
                high.extend(std::iter::repeat_n(mates, r));
                high.push(top);
                let mut low = vec![-SLACK; 2 * r];
                // The scale is a maximum over regions, from 0.
                low.push(0.0);
                (vec![marlas_agent::features::FEATURES], low, high)
            }
            Observations::Maps => {
                let cells = h * w;
                let mut high = vec![top; cells];
                high.extend(std::iter::repeat_n(mates, cells));
                high.extend(std::iter::repeat_n(1.0f32, cells));
                let mut low = vec![-SLACK; 2 * cells];
                low.extend(std::iter::repeat_n(0.0, cells));
                (vec![3, h, w], low, high)
            }
        };
        (shape, f32_bytes(py, &low), f32_bytes(py, &high))
    }

    /// (shape, high) of the global state: the unconsumed true field and the robots per cell.
    fn state_bounds<'py>(&self, py: Python<'py>) -> (Vec<usize>, Bound<'py, PyBytes>) {
        let (h, w) = self.spec.run.size;
        let top = match &self.truth {
            Truth::Static(f) => f.max() as f32,
            Truth::Varying(_) => f32::INFINITY,
        };
        let mut high = vec![top; h * w];
        high.extend(std::iter::repeat_n(self.agents as f32, h * w));
        (vec![2, h, w], f32_bytes(py, &high))
    }

    /// Starts an episode (with `seed`, or the spec's seed on the first reset and the previous
    /// seed + 1 after it); returns the robots that are running.
    #[pyo3(signature = (seed=None))]
    fn reset(&mut self, seed: Option<u64>) -> PyResult<Vec<usize>> {
        let seed = match (seed, &self.episode) {
            (Some(s), _) => s,
            (None, None) => self.seed,
            (None, Some(_)) => self.seed.wrapping_add(1),
        };
        let run = RunArgs { seed, ..self.spec.run.clone() };
        let (truth, geo) = (self.truth.clone(), self.geo.clone());
        let scenario = Scenario::from_args_with(&run, |_, _| Ok((truth, geo))).map_err(refuse)?;
        let world = scenario.world();
        let controller = Controller::Marlas(self.net.clone());
        let setup = world.setup(controller.name());
        let brains = (0..self.agents as RobotId)
            .map(|i| Brain::new(i, &setup, controller.clone(), Selection::Argmax).map(Some))
            .collect::<Result<Vec<_>, _>>()
            .map_err(|e| refuse(format!("the robots refused the setup: {e}")))?;
        let mut ep = Episode { world, field_name: scenario.field_name, brains, decisions: vec![None; self.agents] };
        ep.begin_tick();
        self.seed = seed;
        self.episode = Some(ep);
        Ok(self.live())
    }

    /// Applies one move per running robot (`actions[i]`: an action index 0..8, N NE E SE S SW W
    /// NW; None for a robot that is not running). Returns (rewards of every robot, the robots
    /// stopped by the plan at the new tick, whether the horizon is reached).
    fn step(&mut self, actions: Vec<Option<i64>>) -> PyResult<Stepped> {
        let ep = self.episode.as_mut().ok_or_else(|| refuse("step() before reset()"))?;
        if ep.world.done() {
            return Err(refuse("step() after the episode ended: call reset()"));
        }
        if actions.len() != self.agents {
            return Err(refuse(format!("step(): {} actions for {} robots", actions.len(), self.agents)));
        }
        let mut moves = vec![None; self.agents];
        for (i, (slot, a)) in ep.brains.iter().zip(&actions).enumerate() {
            match (slot, a) {
                (Some(_), Some(a)) if (0..8).contains(a) => moves[i] = Some(Action::ALL[*a as usize]),
                (Some(_), Some(a)) => {
                    return Err(refuse(format!("step(): robot_{i}: action {a} is not one of 0..8 (Discrete(8))")));
                }
                (Some(_), None) => return Err(refuse(format!("step(): no action for robot_{i}, which is running"))),
                (None, Some(_)) => return Err(refuse(format!("step(): robot_{i} has stopped and takes no action"))),
                (None, None) => {}
            }
        }
        let mut applied = vec![None; self.agents];
        for (i, slot) in ep.brains.iter_mut().enumerate() {
            if let (Some(b), Some(a)) = (slot.as_mut(), moves[i]) {
                let d = b.decide_with(a);
                ep.decisions[i] = Some(d);
                applied[i] = Some(d.action);
            }
        }
        let rec = ep.world.step(&applied);
        let done = ep.world.done();
        let stopped = if done { Vec::new() } else { ep.begin_tick() };
        Ok((rec.reward, rec.data, stopped, done))
    }

    /// The running robots, by id.
    fn live(&self) -> Vec<usize> {
        self.episode.as_ref().map_or_else(Vec::new, |ep| {
            ep.brains.iter().enumerate().filter(|(_, b)| b.is_some()).map(|(i, _)| i).collect()
        })
    }

    /// The observations of the running robots, in id order (float32 bytes, one observation after
    /// the other).
    fn observe<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let ep = self.episode.as_ref().ok_or_else(|| refuse("observe() before reset()"))?;
        let mut out: Vec<f32> = Vec::new();
        for b in ep.brains.iter().flatten() {
            match self.observations {
                Observations::Features => out.extend_from_slice(b.features()),
                Observations::Maps => {
                    let grid = ep.world.grid();
                    out.extend_from_slice(b.belief_map());
                    match b.teammate_beliefs() {
                        Some(t) => out.extend_from_slice(t),
                        None => out.extend(std::iter::repeat_n(0.0, grid.cells())),
                    }
                    let at = out.len();
                    out.extend(std::iter::repeat_n(0.0, grid.cells()));
                    out[at + grid.index(b.own())] = 1.0;
                }
            }
        }
        Ok(f32_bytes(py, &out))
    }

    /// Per running robot: (row, col, the 8 allowed moves as bytes 0/1, the move the world
    /// applied last tick or -1, whether the stall guard, collision avoidance or the wall safety
    /// replaced the robot's chosen move).
    fn details(&self) -> PyResult<Vec<Detail>> {
        let ep = self.episode.as_ref().ok_or_else(|| refuse("details() before reset()"))?;
        Ok(ep
            .brains
            .iter()
            .enumerate()
            .filter_map(|(i, b)| b.as_ref().map(|b| (i, b)))
            .map(|(i, b)| {
                let own = b.own();
                let mask = b.walls().allowed(own).map(u8::from).to_vec();
                let (applied, replaced) = match ep.decisions[i] {
                    Some(d) => (d.action.index() as i64, !d.from_policy),
                    None => (-1, false),
                };
                (own.row, own.col, mask, applied, replaced)
            })
            .collect())
    }

    /// (tick, team discounted reward so far, team data collected so far).
    fn progress(&self) -> PyResult<(u32, f64, f64)> {
        let ep = self.episode.as_ref().ok_or_else(|| refuse("progress() before reset()"))?;
        Ok((ep.world.tick(), ep.world.discounted_so_far(), ep.world.collected_so_far()))
    }

    /// The episode's summary (summary.json's numbers) as JSON.
    fn summary_json(&self) -> PyResult<String> {
        let ep = self.episode.as_ref().ok_or_else(|| refuse("summary() before reset()"))?;
        Ok(marlas_coordinator::output::summary_json(&ep.world.summary("python", &ep.field_name)))
    }

    /// Every robot's cells so far, (row, col) from its start.
    fn trajectories(&self) -> PyResult<Vec<Vec<(u16, u16)>>> {
        let ep = self.episode.as_ref().ok_or_else(|| refuse("trajectories() before reset()"))?;
        Ok(ep.world.trajectories().iter().map(|t| t.iter().map(|c| (c.row, c.col)).collect()).collect())
    }

    /// The global state: the unconsumed true field and the robots per cell (float32 bytes).
    fn state<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyBytes>> {
        let ep = self.episode.as_ref().ok_or_else(|| refuse("state() before reset()"))?;
        let w = &ep.world;
        let mut out: Vec<f32> =
            w.field().data().iter().zip(w.consumed()).map(|(&v, &c)| if c { 0.0 } else { v as f32 }).collect();
        let at = out.len();
        out.extend(std::iter::repeat_n(0.0, at));
        for &p in w.positions() {
            out[at + w.grid().index(p)] += 1.0;
        }
        Ok(f32_bytes(py, &out))
    }

    /// The run picture so far (run.png's drawing): (height, width, RGB bytes).
    fn render<'py>(&self, py: Python<'py>) -> PyResult<(u32, u32, Bound<'py, PyBytes>)> {
        let ep = self.episode.as_ref().ok_or_else(|| refuse("render() before reset()"))?;
        let w = &ep.world;
        let title = format!("{} - N={} seed {} - tick {}", ep.field_name, self.agents, self.seed, w.tick());
        let cv = marlas_coordinator::plot::draw_run(w.field(), w.trajectories(), &title);
        Ok((cv.height(), cv.width(), PyBytes::new(py, cv.rgb())))
    }
}

impl Episode {
    /// Delivers the world's messages of its current tick and the histories between linked
    /// robots, and prepares every running robot's decision; returns the robots stopped now.
    fn begin_tick(&mut self) -> Vec<usize> {
        let mut stopped = Vec::new();
        let mut outbox = Vec::new();
        for (i, msg) in self.world.messages() {
            let i = usize::from(i);
            match msg {
                WorldMsg::Stop(_) => {
                    if self.brains[i].take().is_some() {
                        stopped.push(i);
                    }
                }
                WorldMsg::Observe(o) => {
                    if let Some(h) = self.brains[i].as_mut().and_then(|b| b.observe(&o)) {
                        outbox.push((o.links, h));
                    }
                }
                WorldMsg::Setup(_) | WorldMsg::Heard(_) => {}
            }
        }
        for (links, h) in &outbox {
            for &j in links {
                if let Some(b) = self.brains[usize::from(j)].as_mut() {
                    // The world linked them and the history is this tick's: it is accepted.
                    let _ = b.receive(h);
                }
            }
        }
        for b in self.brains.iter_mut().flatten() {
            b.prepare();
        }
        stopped
    }
}

pub fn f32_bytes<'py>(py: Python<'py>, v: &[f32]) -> Bound<'py, PyBytes> {
    let bytes: Vec<u8> = v.iter().flat_map(|x| x.to_le_bytes()).collect();
    PyBytes::new(py, &bytes)
}
