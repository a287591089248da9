//! The robot's brain: one deterministic state machine that takes the world's observation and the
//! teammates' histories and gives the robot's history and action. No IO, no clock: the in-process
//! simulator, training and the networked agent all drive this same code.
//!
//! A tick is three calls, in this order: [`Brain::observe`] (filters advance, own history grows,
//! returns the history to send to the linked teammates), [`Brain::receive`] for each teammate's
//! history (in any order: they are applied sorted by sender in `decide`), then [`Brain::decide`]
//! (belief map, features, controller, collision avoidance).

use std::sync::Arc;

use marlas_shared::config::{ActRule, ModelConfig};
pub use marlas_shared::controller::ControllerKind;
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::coordinator_to_agent::{Observation, Setup};
use marlas_shared::protocol::{CompactHistory, HistoryError};
use marlas_shared::rng::{Rng, Stream, stream};
use marlas_shared::{Action, Cell, Grid, RobotId, Walls};
use rand::Rng as _;
use thiserror::Error;

pub use crate::act::{argmax, mask_walls, sample};
use crate::avoid::{Avoidance, Sightings, avoid, random_allowed};
pub use crate::controller::{Controller, ControllerError};
use crate::features::{FEATURES, FeatureScratch};
use crate::filter::SensorModel;
use crate::filter::{Disk, Scratch};
use crate::map::BeliefMap;
use crate::teammates::{Reading, Teammate, checkpoint_interval};

/// Stochastic sampling (training) or deployment under the deployment rule `Rules::act`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Selection {
    Sample,
    Argmax,
}

/// A history that the brain will not use.
#[derive(Debug, Error, PartialEq)]
pub enum Reject {
    #[error("history from robot {0}, which is not a teammate")]
    UnknownSender(RobotId),
    #[error("history from robot {sender} for tick {tick}, expected tick {expected}")]
    WrongTick { sender: RobotId, tick: u32, expected: u32 },
    #[error("history from robot {0}, which the world did not link this tick")]
    NotLinked(RobotId),
    #[error("history from robot {sender} is malformed: {source}")]
    Malformed { sender: RobotId, source: HistoryError },
    #[error("history from robot {sender} has {len} positions, more than l = {max} or than ticks elapsed")]
    TooLong { sender: RobotId, len: usize, max: usize },
    #[error("second history from robot {0} this tick")]
    Duplicate(RobotId),
    #[error("history from robot {0} before any observation")]
    NoTick(RobotId),
}

/// A setup the brain cannot run with.
#[derive(Debug, Error, PartialEq)]
pub enum SetupError {
    #[error("robot id {id} is not in a team of {agents}")]
    BadId { id: RobotId, agents: usize },
    #[error("setup lists {starts} start cells for {agents} robots")]
    Starts { starts: usize, agents: usize },
    #[error(transparent)]
    Config(#[from] marlas_shared::config::ConfigError),
    #[error("start cell {0} is outside the prior map")]
    StartOutside(Cell),
    #[error("start cell {0} is a nodata cell of the prior map (a wall)")]
    StartOnWall(Cell),
    #[error(transparent)]
    Darp(#[from] crate::baselines::DarpError),
    #[error("the policy was trained under rules {trained}, but the run asks for {run}")]
    Rules { trained: String, run: String },
    #[error("the policy network takes {got} inputs; the robot's features are {FEATURES}")]
    Inputs { got: usize },
}

/// What the last history of a teammate said: where it was on which tick.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Heard {
    tick: u32,
    cell: Cell,
}

/// What the brain chose, with what training needs to learn from it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    pub action: Action,
    /// True when the controller's choice stood (collision avoidance did not replace it).
    pub from_policy: bool,
}

#[derive(Clone)]
pub struct Brain {
    id: RobotId,
    grid: Grid,
    /// The prior's nodata cells: never entered (`docs/MODEL.md`, "Walls").
    walls: Walls,
    /// Decisions the last safety net had to turn away from a wall (0 for every masked controller).
    wall_corrections: u32,
    cfg: ModelConfig,
    /// The history length this robot keeps and accepts (l, or the whole horizon for the
    /// independent baseline, which exchanges full histories).
    history_len: usize,
    estimate_teammates: bool,
    /// Depth of the lookahead controller's plans.
    lookahead_depth: u32,
    sensor: SensorModel,
    controller: Controller,
    selection: Selection,
    teammates: Vec<Teammate>,
    map: BeliefMap,
    history: std::collections::VecDeque<Cell>,
    rng: Rng,
    tick: Option<u32>,
    own: Cell,
    /// This tick's and the previous tick's detections, for collision avoidance.
    sensed: Sightings,
    links: Vec<RobotId>,
    inbox: Vec<(RobotId, Vec<Cell>)>,
    scratch: Scratch,
    feature_scratch: FeatureScratch,
    features: [f32; FEATURES],
    /// Per teammate (same order as `teammates`): the tick and cell of its last history.
    heard: Vec<Option<Heard>>,
    guard: crate::guard::StallGuard,
    /// This tick's move came from the `split` rule (collision avoidance keeps it).
    split: bool,
    /// The teammate cells this tick's inputs weigh the map against (territory).
    mates: Vec<Cell>,
    /// The decision-time search's buffers (`Rules::search`).
    search: crate::baselines::lookahead::Scratch,
    /// The tracked teammates' beliefs on the planners' window, refilled each decision.
    mates_on_window: crate::baselines::lookahead::MatesOnWindow,
}

impl Brain {
    pub fn new(
        id: RobotId,
        setup: &Setup,
        mut controller: Controller,
        selection: Selection,
    ) -> Result<Self, SetupError> {
        let grid = setup.prior.grid();
        let cfg = setup.config.clone();
        cfg.validate(grid)?;
        setup.lookahead.validate()?;
        if usize::from(id) >= cfg.agents {
            return Err(SetupError::BadId { id, agents: cfg.agents });
        }
        let walls = Walls::of(&setup.prior);
        check_starts(&setup.starts, cfg.agents, &walls)?;
        let every = checkpoint_interval(cfg.history_len, cfg.agents.saturating_sub(1), grid.cells());
        let mate = |j: RobotId| Teammate::new(j, grid, setup.starts[usize::from(j)], cfg.history_len);
        let teammates = (0..cfg.agents as RobotId)
            .filter(|&j| j != id)
            .map(|j| mate(j).with_checkpoint_every(every).with_forget(cfg.rules.forget))
            .collect();
        let sensor = SensorModel {
            disk: Disk::new(cfg.sense_radius(), grid),
            false_positive: cfg.false_positive,
            false_negative: cfg.false_negative,
            walls: walls.clone(),
        };
        let own = setup.starts[usize::from(id)];
        controller.start(id, setup)?;
        let independent = matches!(controller, Controller::Independent(_));
        if let Controller::Marlas(net) | Controller::Blind(net) | Controller::Independent(net) = &controller
            && net.input_size() != FEATURES
        {
            return Err(SetupError::Inputs { got: net.input_size() });
        }
        let learned = matches!(controller, Controller::Marlas(_) | Controller::Blind(_) | Controller::Independent(_));
        let cfg_guard = cfg.rules.stall_guard;
        // The independent baseline exchanges full histories (capped at what the compact encoding
        // carries); its belief map never holds filtered beliefs, so its window stays l long.
        let full = (cfg.horizon as usize + 1).min(usize::from(u16::MAX));
        let history_len = if independent { cfg.history_len.max(full) } else { cfg.history_len };
        Ok(Self {
            id,
            grid,
            walls,
            wall_corrections: 0,
            map: BeliefMap::new(&setup.prior, cfg.history_len),
            history: std::collections::VecDeque::with_capacity(history_len + 1),
            history_len,
            estimate_teammates: !independent,
            lookahead_depth: setup.lookahead.depth,
            rng: stream(setup.run_seed, Stream::Robot(id)),
            sensor,
            heard: vec![None; cfg.agents.saturating_sub(1)],
            cfg,
            controller,
            selection,
            teammates,
            tick: None,
            own,
            sensed: Sightings::default(),
            links: Vec::new(),
            inbox: Vec::new(),
            scratch: Scratch::default(),
            feature_scratch: FeatureScratch::default(),
            features: [0.0; FEATURES],
            guard: crate::guard::StallGuard::new(if learned { cfg_guard } else { 0 }),
            split: false,
            mates: Vec::new(),
            search: Default::default(),
            mates_on_window: Default::default(),
        })
    }

    pub fn id(&self) -> RobotId {
        self.id
    }

    /// The features of the last decision (what the policy saw).
    pub fn features(&self) -> &[f32] {
        &self.features
    }

    /// The robot's cell at the current tick.
    pub fn own(&self) -> Cell {
        self.own
    }

    /// The walls (nodata cells) of the prior, which this robot never enters.
    pub fn walls(&self) -> &Walls {
        &self.walls
    }

    /// How many decisions the last safety net turned away from a wall: a controller that masks
    /// walls itself (all of this crate's) never needs it.
    pub fn wall_corrections(&self) -> u32 {
        self.wall_corrections
    }

    /// The current belief reward map.
    pub fn belief_map(&self) -> &[f32] {
        self.map.fhat()
    }

    /// Where this robot believes each teammate is: the most likely cell of its filter and that
    /// probability (the debug stream of `marlas watch --robot`).
    pub fn teammate_guesses(&self) -> Vec<(RobotId, Cell, f32)> {
        self.teammates
            .iter()
            .map(|t| {
                if !t.tracked() {
                    return (t.id, t.anchor(), 0.0);
                }
                // Callable mid-tick, while a normalisation is pending.
                let (cell, p) = t.mode();
                (t.id, cell, p)
            })
            .collect()
    }

    /// Starts a tick: records every teammate filter's reading (the filters advance in `decide`)
    /// and returns the history to send to the teammates in `obs.links` (None when there are none).
    pub fn observe(&mut self, obs: &Observation) -> Option<HistoryMsg> {
        self.tick = Some(obs.tick);
        self.own = obs.own;
        self.links = obs.links.clone();
        self.inbox.clear();
        if let Some(prior) = obs.new_prior.as_ref().filter(|p| p.grid() == self.grid) {
            self.map.set_prior(prior);
        }
        self.sensed.next_tick();
        let mut det = obs.detections.iter().peekable();
        for mate in &mut self.teammates {
            while det.peek().is_some_and(|d| d.robot < mate.id) {
                det.next();
            }
            let cells: &[Cell] = match det.peek() {
                Some(d) if d.robot == mate.id => &d.cells,
                _ => &[],
            };
            self.sensed.add(mate.id, cells);
            let reading = Reading {
                tick: obs.tick,
                own: obs.own,
                detected: cells.to_vec(),
                estimation: obs.estimation && self.estimate_teammates,
            };
            mate.observe(reading);
        }
        self.guard.entered(obs.own, self.map.fhat()[self.grid.index(obs.own)]);
        self.map.mark_visited(obs.own);
        if self.history.len() == self.history_len {
            self.history.pop_front();
        }
        self.history.push_back(obs.own);
        if self.links.is_empty() {
            return None;
        }
        let positions: Vec<Cell> = self.history.iter().copied().collect();
        Some(HistoryMsg { sender: self.id, tick: obs.tick, history: CompactHistory::encode(&positions) })
    }

    /// Accepts a teammate's history for the current tick, or says why not.
    pub fn receive(&mut self, msg: &HistoryMsg) -> Result<(), Reject> {
        let sender = msg.sender;
        let Some(tick) = self.tick else {
            return Err(Reject::NoTick(sender));
        };
        if sender == self.id || usize::from(sender) >= self.cfg.agents {
            return Err(Reject::UnknownSender(sender));
        }
        if msg.tick != tick {
            return Err(Reject::WrongTick { sender, tick: msg.tick, expected: tick });
        }
        if self.links.binary_search(&sender).is_err() {
            return Err(Reject::NotLinked(sender));
        }
        if self.inbox.iter().any(|(s, _)| *s == sender) {
            return Err(Reject::Duplicate(sender));
        }
        let positions = msg.history.decode(self.grid).map_err(|source| Reject::Malformed { sender, source })?;
        if positions.len() > self.history_len || positions.len() > tick as usize + 1 {
            return Err(Reject::TooLong { sender, len: positions.len(), max: self.history_len });
        }
        self.inbox.push((sender, positions));
        Ok(())
    }

    /// Ends the tick: applies the histories, updates the belief map, and chooses the action.
    pub fn decide(&mut self) -> Decision {
        let tick = self.update();
        let chosen = self.choose(tick);
        self.finish(tick, chosen)
    }

    /// The first half of [`Brain::decide`] for a move chosen outside the brain (the Python
    /// environment's agents): applies the histories, updates the belief map and fills the
    /// learned controllers' inputs ([`Brain::features`], read as this brain's controller reads
    /// them). [`Brain::decide_with`] then ends the tick with the outside move.
    pub fn prepare(&mut self) {
        let tick = self.update();
        self.learned_inputs(tick);
    }

    /// Ends a tick begun by [`Brain::prepare`] with `chosen` in place of the controller's choice:
    /// the stall guard, collision avoidance and the wall safety act on it as on the brain's own
    /// choice (the deployment rule `Rules::act` is the outside chooser's: `chosen` is taken as
    /// it is).
    pub fn decide_with(&mut self, chosen: Action) -> Decision {
        let tick = self.tick.unwrap_or(0);
        self.finish(tick, chosen)
    }

    /// The summed teammate beliefs of this tick (the map the teammate inputs read), once the
    /// tick's decision has begun.
    pub fn teammate_beliefs(&self) -> Option<&[f32]> {
        self.tick.and_then(|t| self.map.team_at(t))
    }

    /// Applies the tick's histories and updates the belief map; returns the tick.
    fn update(&mut self) -> u32 {
        let tick = self.tick.unwrap_or(0);
        self.inbox.sort_by_key(|(s, _)| *s);
        for (sender, positions) in std::mem::take(&mut self.inbox) {
            if let Some(k) = self.teammates.iter().position(|m| m.id == sender) {
                if let Some(&cell) = positions.last() {
                    self.heard[k] = Some(Heard { tick, cell });
                }
                self.teammates[k].fix(self.grid, &self.sensor, &mut self.map, tick, &positions, &mut self.scratch);
            }
        }
        let (grid, sensor, scratch) = (self.grid, &self.sensor, &mut self.scratch);
        let slot = self.map.open_tick(tick);
        let mut unknown = 0;
        for mate in &mut self.teammates {
            unknown += u32::from(mate.contribute(grid, sensor, tick, slot, scratch));
        }
        self.map.set_unknown(tick, unknown);
        self.map.close_and_recompute(tick);
        self.split = false;
        tick
    }

    /// The rest of the decision on the controller's (or an outside) choice `chosen`: the stall
    /// guard, collision avoidance and the wall safety.
    fn finish(&mut self, tick: u32, mut chosen: Action) -> Decision {
        // The stall guard (learned policies only) overrides a policy looping on consumed cells.
        let guarded = self.guard.action(&self.walls, self.map.fhat(), self.own);
        if let Some(a) = guarded {
            chosen = a;
        }
        let avoidance = if self.split {
            Avoidance::Inactive
        } else {
            let heard = |k: usize| self.heard[k].filter(|h| h.tick == tick).map(|h| h.cell);
            let ids = self.teammates.iter().map(|m| m.id);
            let rule = self.cfg.rules.avoidance;
            let near = self.sensed.targets(rule, ids.enumerate().map(|(k, id)| (id, heard(k))));
            let keep = rule.keeps_moves_away().then_some(chosen);
            let rules = crate::avoid::Rules { radius: self.cfg.avoid_radius, rule };
            avoid(self.own, &near, rules, keep, &self.walls, &mut self.rng)
        };
        let mut d = match avoidance {
            Avoidance::Inactive => Decision { action: chosen, from_policy: guarded.is_none() },
            Avoidance::Replace(a) => {
                self.guard.yielded();
                Decision { action: a, from_policy: false }
            }
        };
        // The last safety for every controller: never a move into a wall.
        let safe = self.walls.nearest_allowed(self.own, d.action);
        if safe != d.action {
            self.wall_corrections += 1;
            d = Decision { action: safe, from_policy: false };
        }
        d
    }

    fn choose(&mut self, tick: u32) -> Action {
        match &mut self.controller {
            Controller::Random => random_allowed(&self.walls, self.own, &mut self.rng),
            Controller::Greedy => greedy(&self.walls, self.map.fhat(), self.own, &mut self.rng),
            Controller::Darp(_, path) => {
                let planned = path.as_mut().and_then(|p| p.action(self.own, &self.walls));
                planned.unwrap_or_else(|| greedy(&self.walls, self.map.fhat(), self.own, &mut self.rng))
            }
            Controller::Maxima(maxima) => {
                let me = usize::from(self.id);
                let mut positions = Vec::with_capacity(self.teammates.len() + 1);
                for mate in &self.teammates {
                    if positions.len() == me {
                        positions.push(self.own);
                    }
                    // A teammate no longer tracked is taken where it was last known.
                    let at = if mate.tracked() {
                        crate::baselines::maxima::mode(self.grid, &mate.belief())
                    } else {
                        mate.anchor()
                    };
                    positions.push(at);
                }
                if positions.len() == me {
                    positions.push(self.own);
                }
                let exclusion = crate::baselines::maxima::exclusion_radius(self.grid);
                let planned = maxima.choose(&self.walls, self.map.fhat(), me, &positions, exclusion);
                planned.unwrap_or_else(|| greedy(&self.walls, self.map.fhat(), self.own, &mut self.rng))
            }
            Controller::Lookahead(scratch) => {
                self.mates_on_window.fill(&self.teammates, self.grid, self.own, self.lookahead_depth);
                let planned = crate::baselines::lookahead::plan(
                    &self.walls,
                    self.map.fhat(),
                    self.own,
                    self.id,
                    self.mates_on_window.iter(),
                    self.lookahead_depth,
                    self.cfg.gamma,
                    scratch,
                );
                planned.unwrap_or_else(|| greedy(&self.walls, self.map.fhat(), self.own, &mut self.rng))
            }
            Controller::Marlas(net) | Controller::Blind(net) | Controller::Independent(net) => {
                let net = Arc::clone(net);
                let search = matches!(self.controller, Controller::Marlas(_)) && self.cfg.rules.search > 0.0;
                self.learned_inputs(tick);
                let p = mask_walls(net.probabilities(&self.features), self.walls.allowed(self.own));
                let k = match self.selection {
                    Selection::Argmax => self.deployed(&p, tick, search),
                    Selection::Sample => sample(&self.searched(&p, search), self.rng.random::<f32>()),
                };
                Action::ALL[k]
            }
        }
    }

    /// The decision-time search (`Rules::search`) on the masked probabilities `p`, if `on`.
    fn searched(&mut self, p: &[f32; 8], on: bool) -> [f32; 8] {
        if !on {
            return *p;
        }
        self.mates_on_window.fill(&self.teammates, self.grid, self.own, self.cfg.rules.search_depth);
        let values = crate::baselines::lookahead::first_values(
            &self.walls,
            self.map.fhat(),
            self.own,
            self.id,
            self.mates_on_window.iter(),
            self.cfg.rules.search_depth,
            self.cfg.gamma,
            &mut self.search,
        );
        let best = f64::from(crate::guard::largest(self.map.fhat()));
        let scale = crate::search::value_cap(best, self.cfg.gamma, self.cfg.rules.search_depth);
        crate::search::reweight(p, &values, self.cfg.rules.search, scale)
    }

    /// The deployment rule (`Rules::act`) on the masked probabilities `p`.
    /// The ranked moves of a robot sharing its cell read the network's own `p`; every other
    /// decision reads it after the decision-time search if `search`.
    fn deployed(&mut self, p: &[f32; 8], tick: u32, search: bool) -> usize {
        if tick >= self.cfg.rules.act_ticks {
            return argmax(&self.searched(p, search));
        }
        match self.cfg.rules.act {
            ActRule::Argmax => argmax(&self.searched(p, search)),
            ActRule::Split => {
                // Teammates whose history of this tick ends on this robot's cell.
                let here = |h: &Option<Heard>| h.is_some_and(|h| h.tick == tick && h.cell == self.own);
                if !self.heard.iter().any(here) {
                    return argmax(&self.searched(p, search));
                }
                let rank = self.heard.iter().zip(&self.teammates).filter(|(h, m)| m.id < self.id && here(h)).count();
                self.split = true;
                // The ranked moves are avoidance's move set: under `marlas` a move off the grid,
                // which stays, is not one of them.
                let moves = crate::avoid::candidates(&self.walls, self.own, &[], self.cfg.rules.avoidance);
                crate::act::ranked(p, moves, rank)
            }
        }
    }
}

/// One start cell per robot, each on the grid and off the walls.
fn check_starts(starts: &[Cell], agents: usize, walls: &Walls) -> Result<(), SetupError> {
    let grid = walls.grid();
    if starts.len() != agents {
        return Err(SetupError::Starts { starts: starts.len(), agents });
    }
    if let Some(&c) = starts.iter().find(|c| !grid.contains(i64::from(c.row), i64::from(c.col))) {
        return Err(SetupError::StartOutside(c));
    }
    match starts.iter().find(|&&c| !walls.passable(c)) {
        Some(&c) => Err(SetupError::StartOnWall(c)),
        None => Ok(()),
    }
}

/// The best-valued neighbouring cell of the belief map, ties broken at random; neighbours off
/// the grid or on a wall are skipped.
fn greedy(walls: &Walls, fhat: &[f32], own: Cell, rng: &mut Rng) -> Action {
    let grid = walls.grid();
    let mut best = f32::NEG_INFINITY;
    let mut ties: Vec<Action> = Vec::with_capacity(8);
    for a in Action::ALL {
        let (dr, dc) = a.delta();
        let (r, c) = (i64::from(own.row) + dr, i64::from(own.col) + dc);
        if !grid.contains(r, c) || !walls.passable(Cell::new(r as u16, c as u16)) {
            continue;
        }
        let v = fhat[r as usize * grid.w + c as usize];
        if v > best {
            best = v;
            ties.clear();
        }
        if v == best {
            ties.push(a);
        }
    }
    if ties.is_empty() {
        return Action::N;
    }
    ties[rng.random_range(0..ties.len())]
}

#[cfg(test)]
#[path = "brain_tests.rs"]
mod tests;

#[path = "brain_inputs.rs"]
mod inputs;
