//! Baseline controllers the experiments compare MARLAS with: DARP area division with a coverage
//! path per region, and maxima search. Both run inside the same [`crate::Brain`] as MARLAS (same
//! observations, histories, belief map and collision avoidance); this module holds their planning
//! and the state each keeps per robot, which `crate::Controller` carries.

pub mod coverage;
pub mod darp;
mod grid_util;
pub mod lookahead;
pub mod maxima;

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use marlas_shared::protocol::coordinator_to_agent::Setup;
use marlas_shared::{Action, Cell, Grid, RobotId, Walls};

pub use darp::{DarpError, DarpParams, Partition, partition};
pub use grid_util::{chebyshev, step_towards};
pub use maxima::Maxima;

/// Share tolerances DARP tries in turn (fractions of the fair share): the strict one first, and
/// looser ones if it does not converge within its iteration cap, so a run always gets a plan.
const TOLERANCES: [f64; 3] = [0.01, 0.03, 0.1];
/// Perturbation sequences tried per tolerance: a rare unlucky sequence leaves a region split.
const ATTEMPTS: u64 = 3;

/// DARP settings plus a memo of finished plans. Every robot computes the same partition from the
/// same prior, starts and seed; in one process the robots of an episode share the `Arc`, so the
/// first one to plan does the work and the others reuse the identical result.
#[derive(Debug, Default)]
pub struct DarpPlanner {
    pub params: DarpParams,
    memo: Mutex<HashMap<u64, Arc<Partition>>>,
}

impl DarpPlanner {
    pub fn new(params: DarpParams) -> Self {
        Self { params, memo: Mutex::default() }
    }

    /// The partition for this setup: the strict tolerance if it converges, else the looser ones,
    /// each with a few perturbation sequences; the last error if none converges.
    pub fn partition(&self, setup: &Setup) -> Result<Arc<Partition>, DarpError> {
        let grid = setup.prior.grid();
        let key = memo_key(grid, &setup.starts, setup.run_seed, &self.params);
        if let Some(p) = self.memo.lock().unwrap_or_else(|e| e.into_inner()).get(&key) {
            return Ok(p.clone());
        }
        let mut last = None;
        let tolerances = TOLERANCES.into_iter().filter(|&t| t >= self.params.tolerance);
        for (tol, attempt) in tolerances.flat_map(|t| (0..ATTEMPTS).map(move |a| (t, a))) {
            let params = DarpParams { tolerance: tol, ..self.params.clone() };
            // Another perturbation sequence, derived from the run seed so every robot agrees.
            let seed = setup.run_seed.wrapping_add(attempt.wrapping_mul(0x9E37_79B9_7F4A_7C15));
            match partition(grid, &setup.starts, &params, seed) {
                Ok(p) => {
                    let p = Arc::new(p);
                    let mut memo = self.memo.lock().unwrap_or_else(|e| e.into_inner());
                    // The memo only saves work; bound it so long experiments do not grow it.
                    if memo.len() > 256 {
                        memo.clear();
                    }
                    memo.insert(key, p.clone());
                    return Ok(p);
                }
                Err(e @ DarpError::NoConvergence { .. }) => last = Some(e),
                Err(e) => return Err(e),
            }
        }
        Err(last.unwrap_or(DarpError::NoRobots))
    }
}

/// DARP ignores field values, so the partition depends only on the grid, starts, seed and knobs.
fn memo_key(grid: Grid, starts: &[Cell], seed: u64, p: &DarpParams) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut h = std::collections::hash_map::DefaultHasher::new();
    (grid.h, grid.w, starts, seed, p.max_iter, p.tolerance.to_bits()).hash(&mut h);
    (p.connectivity.to_bits(), p.noise.to_bits(), p.step.to_bits()).hash(&mut h);
    h.finish()
}

/// A planned path, followed one move per tick.
#[derive(Debug, Clone)]
pub struct PathFollower {
    path: Vec<Cell>,
    next: usize,
}

impl PathFollower {
    /// Robot `id`'s DARP coverage path for this setup.
    pub fn darp(planner: &DarpPlanner, id: RobotId, setup: &Setup) -> Result<Self, DarpError> {
        let part = planner.partition(setup)?;
        let grid = setup.prior.grid();
        // The split is of the whole grid; the path covers only the region's passable cells and
        // travels through passable cells (`docs/MODEL.md`, "Walls").
        let walls = Walls::of(&setup.prior);
        let passable: Vec<bool> = (0..grid.cells()).map(|k| walls.passable_index(k)).collect();
        let region: Vec<bool> = part.owner.iter().zip(&passable).map(|(&o, &p)| o == id && p).collect();
        let start = setup.starts[usize::from(id)];
        let path = coverage::coverage_path(grid, &region, &passable, start, setup.prior.data());
        Ok(Self { path, next: 1 })
    }

    pub fn path(&self) -> &[Cell] {
        &self.path
    }

    /// The move towards the next cell of the path. A robot pushed off its path (collision
    /// avoidance, a blocked move) heads back to the cell it was going to (straight, or around
    /// walls). None once the path is done.
    pub fn action(&mut self, own: Cell, walls: &Walls) -> Option<Action> {
        while self.next < self.path.len() && self.path[self.next] == own {
            self.next += 1;
        }
        let target = *self.path.get(self.next)?;
        walls.toward(own, target)
    }
}
