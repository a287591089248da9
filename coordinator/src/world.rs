//! The world's ground truth as a deterministic state machine: true positions, the true field and
//! its consumption, rewards and collisions, what each robot senses (with noise), who is in
//! communication range, the failures of the plan, and the metrics. No IO and no clock: the
//! in-process simulator and the coordinator process drive this same code.
//!
//! A tick t is: [`World::messages`] (one message per robot still running: its observation of tick
//! t, or the order to stop), then [`World::step`] with the actions that arrived (a missing action
//! holds the robot in its cell), which moves the robots to their tick t+1 cells and pays rewards.

use marlas_shared::config::ModelConfig;
use marlas_shared::controller::Lookahead;
use marlas_shared::field::{Field, TimeVaryingMog};
use marlas_shared::grid::Disk;
use marlas_shared::protocol::coordinator_to_agent::{Detection, Observation, Setup, StopReason, WorldMsg};
use marlas_shared::rng::{Rng, Stream, stream};
use marlas_shared::{Action, Cell, Grid, RobotId, Walls};
use rand::Rng as _;
use serde::Serialize;

use crate::metrics::{self, Summary};
use crate::plan::FailurePlan;

/// The true field: fixed, or changing with time.
#[derive(Debug, Clone, PartialEq)]
pub enum Truth {
    Static(Field),
    Varying(TimeVaryingMog),
}

impl Truth {
    pub fn at(&self, tick: u32) -> Field {
        match self {
            Truth::Static(f) => f.clone(),
            Truth::Varying(v) => v.at(tick),
        }
    }
}

/// A robot's standing with the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Status {
    Active,
    /// Stopped by the plan (or found dead) at this tick; it stays in its cell, collects nothing.
    Failed(u32),
}

/// What happened in one tick, for logs and training.
#[derive(Debug, Clone, Serialize)]
pub struct TickRecord {
    pub tick: u32,
    /// Data collected by each robot on this move (the metric; 0 for inactive robots).
    pub data: Vec<f64>,
    /// The training reward: data + collisions + revisit penalty.
    pub reward: Vec<f64>,
    pub collected_total: f64,
    pub discounted_total: f64,
    pub links: usize,
    pub active: usize,
    pub missed: Vec<RobotId>,
    /// Pairs of robots sharing a cell after the move, at least one of them active.
    pub collisions: usize,
}

pub struct World {
    grid: Grid,
    /// The nodata cells of the truth: no robot enters them (`docs/MODEL.md`, "Walls").
    walls: Walls,
    cfg: ModelConfig,
    seed: u64,
    truth: Truth,
    field: Field,
    consumed: Vec<bool>,
    positions: Vec<Cell>,
    starts: Vec<Cell>,
    status: Vec<Status>,
    tick: u32,
    rng: Rng,
    disk: Disk,
    plan: FailurePlan,
    links: Vec<Vec<RobotId>>,
    trajectories: Vec<Vec<Cell>>,
    data: Vec<Vec<f64>>,
    link_count: u64,
    missed: u64,
    discount: f64,
    discounted_total: f64,
    collected_total: f64,
    bound: f64,
    lookahead: Lookahead,
}

impl World {
    /// `cfg` and `plan` must already be validated against the grid and team.
    pub fn new(truth: Truth, cfg: ModelConfig, starts: Vec<Cell>, seed: u64, plan: FailurePlan) -> Self {
        let cfg = cfg.resolved();
        let field = truth.at(0);
        let grid = field.grid();
        let mut consumed = vec![false; grid.cells()];
        for &s in &starts {
            consumed[grid.index(s)] = true;
        }
        let n = cfg.agents;
        let bound = metrics::coverage_bound(field.data(), grid, &starts, n * cfg.horizon as usize);
        Self {
            grid,
            walls: Walls::of(&field),
            disk: Disk::new(cfg.sense_radius(), grid),
            rng: stream(seed, Stream::Sensing),
            seed,
            truth,
            field,
            consumed,
            positions: starts.clone(),
            trajectories: starts.iter().map(|&s| vec![s]).collect(),
            starts,
            status: vec![Status::Active; n],
            tick: 0,
            plan,
            links: vec![Vec::new(); n],
            data: vec![Vec::new(); n],
            link_count: 0,
            missed: 0,
            discount: 1.0,
            discounted_total: 0.0,
            collected_total: 0.0,
            bound,
            cfg,
            lookahead: Lookahead::default(),
        }
    }

    pub fn grid(&self) -> Grid {
        self.grid
    }
    pub fn tick(&self) -> u32 {
        self.tick
    }
    pub fn done(&self) -> bool {
        self.tick >= self.cfg.horizon
    }
    pub fn positions(&self) -> &[Cell] {
        &self.positions
    }
    pub fn trajectories(&self) -> &[Vec<Cell>] {
        &self.trajectories
    }
    pub fn status(&self) -> &[Status] {
        &self.status
    }
    pub fn field(&self) -> &Field {
        &self.field
    }
    pub fn walls(&self) -> &Walls {
        &self.walls
    }
    /// Cells consumed so far (row-major).
    pub fn consumed(&self) -> &[bool] {
        &self.consumed
    }
    /// Each robot's teammates linked in the current tick.
    /// The history length l of the run's model.
    pub fn history_len(&self) -> usize {
        self.cfg.history_len
    }

    pub fn links(&self) -> &[Vec<RobotId>] {
        &self.links
    }
    pub fn horizon(&self) -> u32 {
        self.cfg.horizon
    }
    pub fn is_active(&self, robot: RobotId) -> bool {
        self.status.get(usize::from(robot)) == Some(&Status::Active)
    }

    /// What every robot is told before tick 0. The prior is the field at tick 0, coarsened when
    /// the plan asks for a low-resolution prior.
    pub fn setup(&self, controller: &str) -> Setup {
        Setup {
            run_seed: self.seed,
            config: self.cfg.clone(),
            prior: self.prior(0),
            starts: self.starts.clone(),
            controller: controller.to_string(),
            lookahead: self.lookahead,
        }
    }

    /// The world, telling the robots these lookahead parameters (default: [`Lookahead::default`]).
    pub fn with_lookahead(self, lookahead: Lookahead) -> Self {
        Self { lookahead, ..self }
    }

    fn prior(&self, tick: u32) -> Field {
        let f = self.truth.at(tick);
        match self.plan.priors.as_ref().and_then(|p| p.resolution) {
            Some(r) => f.resample(r.min(f.h()), r.min(f.w())).resample(f.h(), f.w()).with_mask_of(&f),
            None => f,
        }
    }

    /// A robot whose process died (noticed by the runtime): it fails from now on.
    pub fn mark_failed(&mut self, robot: RobotId) {
        if let Some(s) = self.status.get_mut(usize::from(robot)).filter(|s| **s == Status::Active) {
            *s = Status::Failed(self.tick);
        }
    }

    /// The messages of tick `self.tick()`, one per robot active at its start, sorted by robot.
    /// Robots whose failure is scheduled now get `Stop(Failed)` and are inactive from now on.
    pub fn messages(&mut self) -> Vec<(RobotId, WorldMsg)> {
        let t = self.tick;
        let n = self.cfg.agents;
        let mut out = Vec::with_capacity(n);
        for i in 0..n as RobotId {
            if self.is_active(i) && self.plan.failure_at(i, t).is_some() {
                self.status[usize::from(i)] = Status::Failed(t);
                out.push((i, WorldMsg::Stop(StopReason::Failed)));
            }
        }
        self.compute_links();
        let new_prior = self.plan.priors.as_ref().filter(|p| p.due(t)).map(|_| self.prior(t));
        for i in 0..n as RobotId {
            if !self.is_active(i) {
                continue;
            }
            let estimation = !self.plan.estimation_failure.as_ref().is_some_and(|o| o.hits(i, t));
            let detections = self.sense(i);
            let obs = Observation {
                tick: t,
                own: self.positions[usize::from(i)],
                detections,
                links: self.links[usize::from(i)].clone(),
                estimation,
                new_prior: new_prior.clone(),
            };
            out.push((i, WorldMsg::Observe(obs)));
        }
        out.sort_by_key(|(i, _)| *i);
        out
    }

    fn comm_ok(&self, i: RobotId) -> bool {
        self.is_active(i) && !self.plan.comm_failure.as_ref().is_some_and(|o| o.hits(i, self.tick))
    }

    fn compute_links(&mut self) {
        let n = self.cfg.agents;
        for l in &mut self.links {
            l.clear();
        }
        for i in 0..n {
            for j in i + 1..n {
                let (a, b) = (i as RobotId, j as RobotId);
                if !self.comm_ok(a) || !self.comm_ok(b) {
                    continue;
                }
                if self.plan.global_comm || self.positions[i].distance(self.positions[j]) <= self.cfg.comm_radius {
                    self.links[i].push(b);
                    self.links[j].push(a);
                }
            }
        }
        self.link_count += self.links.iter().map(|l| l.len() as u64).sum::<u64>();
    }

    /// Noisy occupancy readings of every teammate inside robot i's sensing disk: the teammate's
    /// true cell reads occupied unless missed (false negative), and every other cell of the disk
    /// reads occupied with the false-positive rate (drawn by geometric skipping).
    fn sense(&mut self, i: RobotId) -> Vec<Detection> {
        let own = self.positions[usize::from(i)];
        let mut disk_cells = Vec::with_capacity(self.disk.len());
        self.disk.for_each(self.grid, own, |k| disk_cells.push(k));
        let mut out = Vec::new();
        let fp = self.cfg.false_positive;
        let log_q = (1.0 - fp).ln();
        for j in 0..self.cfg.agents as RobotId {
            if j == i {
                continue;
            }
            let truth = self.positions[usize::from(j)];
            let truth_k = self.grid.index(truth);
            let mut cells = Vec::new();
            if own.distance(truth) <= self.cfg.sense_radius() && self.rng.random::<f64>() >= self.cfg.false_negative {
                cells.push(truth);
            }
            if fp > 0.0 {
                let mut k = 0usize;
                loop {
                    let u: f64 = self.rng.random::<f64>();
                    k += ((1.0 - u).ln() / log_q).floor() as usize;
                    if k >= disk_cells.len() {
                        break;
                    }
                    if disk_cells[k] != truth_k {
                        cells.push(self.grid.cell_of(disk_cells[k]));
                    }
                    k += 1;
                }
            }
            if !cells.is_empty() {
                cells.sort();
                out.push(Detection { robot: j, cells });
            }
        }
        out
    }

    /// Applies tick `self.tick()`'s actions (None: the robot missed the deadline or is inactive
    /// and holds its cell), pays rewards and advances to the next tick.
    pub fn step(&mut self, actions: &[Option<Action>]) -> TickRecord {
        let n = self.cfg.agents;
        let t = self.tick;
        let mut missed = Vec::new();
        for i in 0..n {
            if self.status[i] != Status::Active {
                continue;
            }
            match actions.get(i).copied().flatten() {
                Some(a) => self.positions[i] = self.walls.step(self.positions[i], a),
                None => missed.push(i as RobotId),
            }
        }
        self.missed += missed.len() as u64;
        if let Truth::Varying(_) = self.truth {
            self.field = self.truth.at(t + 1);
        }
        let mut active_in = vec![0u32; self.grid.cells()];
        let mut all_in = vec![0u32; self.grid.cells()];
        for i in 0..n {
            let k = self.grid.index(self.positions[i]);
            all_in[k] += 1;
            if self.status[i] == Status::Active {
                active_in[k] += 1;
            }
        }
        let mut data = vec![0.0; n];
        let mut reward = vec![0.0; n];
        for i in 0..n {
            self.trajectories[i].push(self.positions[i]);
            if self.status[i] != Status::Active {
                self.data[i].push(0.0);
                continue;
            }
            let k = self.grid.index(self.positions[i]);
            let others = f64::from(all_in[k] - 1);
            if self.consumed[k] {
                reward[i] = self.cfg.revisit_penalty;
            } else {
                data[i] = self.field.data()[k] / f64::from(active_in[k]);
                reward[i] = data[i];
            }
            reward[i] += self.cfg.beta_col * others;
            self.data[i].push(data[i]);
        }
        for i in 0..n {
            if self.status[i] == Status::Active {
                self.consumed[self.grid.index(self.positions[i])] = true;
            }
        }
        // Pairs of robots sharing a cell, at least one of them active (a failed robot is an
        // obstacle its teammates pay for meeting, as the rewards above have it).
        let pairs = |m: u32| (m as usize * m.saturating_sub(1) as usize) / 2;
        let mut collisions = 0;
        for i in 0..n {
            let k = self.grid.index(self.positions[i]);
            if active_in[k] > 0 {
                collisions += pairs(all_in[k]) - pairs(all_in[k] - active_in[k]);
                active_in[k] = 0; // this cell is counted
            }
        }
        let collected: f64 = data.iter().sum();
        self.collected_total += collected;
        self.discounted_total += self.discount * collected;
        self.discount *= self.cfg.gamma;
        self.tick += 1;
        TickRecord {
            tick: t,
            data,
            reward,
            collected_total: self.collected_total,
            discounted_total: self.discounted_total,
            links: self.links.iter().map(Vec::len).sum(),
            active: self.status.iter().filter(|s| **s == Status::Active).count(),
            missed,
            collisions,
        }
    }

    /// The run's metrics so far (complete once `done()`).
    pub fn summary(&self, controller: &str, field_name: &str) -> Summary {
        let n = self.cfg.agents;
        let per_robot = metrics::discounted(&self.data, self.cfg.gamma);
        let overlap = metrics::pairwise_overlap(self.grid, &self.trajectories);
        let moves = f64::from(self.tick.max(1));
        let failed: Vec<u16> = (0..n).filter(|&i| self.status[i] != Status::Active).map(|i| i as u16).collect();
        Summary {
            discounted_reward: per_robot.iter().sum(),
            discounted_reward_std: metrics::std_dev(&per_robot),
            pairwise_overlap: overlap,
            overlap_percentage: 100.0 * overlap / moves,
            coverage: if self.bound > 0.0 { self.collected_total / self.bound } else { 0.0 },
            comm_volume: self.link_count as f64 / n as f64,
            collected: self.collected_total,
            coverage_bound: self.bound,
            per_robot_discounted: per_robot,
            robots: n,
            robots_finished: n - failed.len(),
            failed_robots: failed,
            missed_actions: self.missed,
            seed: self.seed,
            controller: controller.to_string(),
            field: field_name.to_string(),
            config: self.cfg.clone(),
            spec: None,
        }
    }
}

impl World {
    /// The data each robot collected so far (undiscounted), by robot id.
    pub fn collected_by_robot(&self) -> Vec<f64> {
        self.data.iter().map(|d| d.iter().sum()).collect()
    }

    /// The team's discounted reward so far.
    pub fn discounted_so_far(&self) -> f64 {
        self.discounted_total
    }

    /// The team's collected data so far (undiscounted).
    pub fn collected_so_far(&self) -> f64 {
        self.collected_total
    }

    /// The value still unconsumed in the true field (to tell a stalled robot from a finished map).
    pub fn remaining_value(&self) -> f64 {
        self.field.data().iter().zip(&self.consumed).filter(|(_, c)| !**c).map(|(v, _)| v).sum()
    }
}

#[cfg(test)]
#[path = "world_tests.rs"]
mod tests;
