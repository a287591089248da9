//! DARP, "Divide Areas based on Robots' initial Positions" (Kapoutsis et al. 2017): splits the grid
//! into one connected region per robot with (nearly) equal cell counts.
//!
//! Each robot i has a distance matrix `d_i` from its start; a cell goes to the robot with the
//! smallest evaluation `E_i = m_i * C_i * d_i * (1 + noise)`. The weights `m_i` are corrected
//! multiplicatively towards the fair share, the connectivity matrices `C_i` penalise the cells
//! near a region's pieces cut off from its main piece, and a small seeded perturbation breaks
//! ties. Four changes keep it from the public Python version's failure modes (oscillating, or
//! overflowing its weights, when starts are one or two cells apart), see `docs/EXPERIMENTS.md`:
//! - the correction step adapts per robot (halved when a share's error changes sign, grown
//!   slowly otherwise), so a share that depends very steeply on its weight is still reached;
//! - the weights are renormalised to geometric mean 1 every iteration, so they never overflow;
//! - robots sharing a start cell get distance origins on an arc around it, spread over the
//!   directions that point into the grid, since identical distance matrices cannot be split by
//!   weights at all (the shared cell is not fixed to any of them);
//! - the connectivity matrices accumulate over iterations instead of being reset, which removes
//!   the flip-flop between a corrected, connected region and an uncorrected, split one.
//!
//! When the shares are within tolerance but a region keeps a detached sliver, the sliver is handed
//! to the neighbouring region it touches most, if that leaves every region connected and within
//! tolerance (a repair the paper does not have).
//!
//! Every run has an iteration cap and ends with a partition or a [`DarpError`], never a hang.

use marlas_shared::rng::{Rng, Stream, stream};
use marlas_shared::{Cell, Grid};
use rand::Rng as _;
use thiserror::Error;

use super::grid_util::{components, distance_transform};

/// The knobs of DARP; the defaults are the ones the experiments use.
#[derive(Debug, Clone, PartialEq)]
pub struct DarpParams {
    /// Iteration cap.
    pub max_iter: usize,
    /// Share tolerance as a fraction of the fair share; never tighter than one cell.
    pub tolerance: f64,
    /// Half-width of the connectivity matrix range, `C_i` in `[1 - cc, 1 + cc]`.
    pub connectivity: f64,
    /// Relative amplitude of the random perturbation of the evaluation matrices.
    pub noise: f64,
    /// Initial (and largest) relative weight correction per unit relative share error.
    pub step: f64,
}

impl Default for DarpParams {
    fn default() -> Self {
        Self { max_iter: 3000, tolerance: 0.01, connectivity: 0.005, noise: 1e-4, step: 0.3 }
    }
}

/// A finished partition: the owner of every cell.
#[derive(Debug, Clone, PartialEq)]
pub struct Partition {
    pub grid: Grid,
    /// Owner robot of each cell, row-major.
    pub owner: Vec<u16>,
    /// Cells per robot.
    pub counts: Vec<usize>,
    /// Cells per robot if the split were exact (cells / N).
    pub fair: f64,
    /// The share tolerance in cells that was met.
    pub tolerance: f64,
    pub iterations: usize,
}

/// Why DARP produced no partition.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DarpError {
    #[error("DARP needs at least one robot")]
    NoRobots,
    #[error("DARP cannot split {cells} cells among {robots} robots")]
    TooManyRobots { robots: usize, cells: usize },
    #[error("DARP start cell {0} is outside the grid")]
    StartOutside(Cell),
    #[error(
        "DARP did not converge in {iterations} iterations: worst share error {worst_gap:.1} cells \
         (tolerance {tolerance:.1}), {disconnected} region(s) disconnected"
    )]
    NoConvergence { iterations: usize, worst_gap: f64, tolerance: f64, disconnected: usize },
}

/// The stream of DARP's perturbation. It must be the same on every robot (all compute the same
/// partition), so it cannot be a robot's own stream; the salt keeps it apart from field generation.
fn perturbation_stream(seed: u64) -> Rng {
    stream(seed ^ 0x4441_5250_5041_5254, Stream::Field)
}

/// Splits `grid` among robots starting at `starts`.
pub fn partition(grid: Grid, starts: &[Cell], params: &DarpParams, seed: u64) -> Result<Partition, DarpError> {
    let n = starts.len();
    let cells = grid.cells();
    if n == 0 {
        return Err(DarpError::NoRobots);
    }
    if n > cells {
        return Err(DarpError::TooManyRobots { robots: n, cells });
    }
    if let Some(&c) = starts.iter().find(|c| !grid.contains(i64::from(c.row), i64::from(c.col))) {
        return Err(DarpError::StartOutside(c));
    }
    let fair = cells as f64 / n as f64;
    let tolerance = (params.tolerance * fair).max(1.0);
    let dist = distance_matrices(grid, starts);
    // A robot alone in its start cell owns it, whatever the weights say. A shared start cell is
    // left to the weights: fixing it to one of the robots there can cut it off from that robot's
    // region (their distance origins are away from the cell), which no correction repairs.
    let mut fixed: Vec<Option<u16>> = vec![None; cells];
    for (i, &s) in starts.iter().enumerate() {
        if starts.iter().filter(|&&t| t == s).count() == 1 {
            fixed[grid.index(s)] = Some(i as u16);
        }
    }
    let mut rng = perturbation_stream(seed);
    let mut m = vec![1.0f64; n];
    let mut step = vec![params.step; n];
    let mut last_err = vec![0.0f64; n];
    let mut conn = vec![vec![1.0f64; cells]; n];
    let mut owner = vec![0u16; cells];
    let mut fresh = vec![1.0f64; cells];
    let mut best = (f64::INFINITY, n);
    for iter in 1..=params.max_iter {
        assign(&dist, &m, &conn, &fixed, params.noise, &mut rng, &mut owner);
        let mut counts = vec![0usize; n];
        owner.iter().for_each(|&o| counts[usize::from(o)] += 1);
        let worst = counts.iter().map(|&k| (k as f64 - fair).abs()).fold(0.0, f64::max);
        let mut disconnected = 0;
        for i in 0..n {
            let pieces = components(grid, &owner, i as u16);
            if pieces.len() != 1 {
                disconnected += 1;
                connectivity_matrix(grid, &pieces, starts[i], params.connectivity, &mut fresh);
                // Accumulated, not reset once connected: a reset makes the region flip between
                // "corrected and connected" and "uncorrected and split" forever.
                for (c, f) in conn[i].iter_mut().zip(&fresh) {
                    *c = (*c * f).clamp(0.25, 4.0);
                }
            }
        }
        if disconnected == 0 && worst <= tolerance {
            return Ok(Partition { grid, owner, counts, fair, tolerance, iterations: iter });
        }
        if let Some((owner, counts)) =
            (disconnected > 0 && worst <= tolerance).then(|| repaired(grid, &owner, starts, fair, tolerance)).flatten()
        {
            return Ok(Partition { grid, owner, counts, fair, tolerance, iterations: iter });
        }
        if (worst, disconnected) < best {
            best = (worst, disconnected);
        }
        for i in 0..n {
            let err = (counts[i] as f64 - fair) / fair;
            // Rprop-like step control: a sign change means the last correction overshot.
            if err * last_err[i] < 0.0 {
                step[i] *= 0.5;
            } else {
                step[i] = (step[i] * 1.2).min(params.step);
            }
            step[i] = step[i].max(1e-9);
            last_err[i] = err;
            // A region too large gets a larger weight, so larger evaluations and fewer cells.
            m[i] *= (step[i] * err).clamp(-0.5, 0.5).exp();
        }
        let log_mean = m.iter().map(|v| v.ln()).sum::<f64>() / n as f64;
        m.iter_mut().for_each(|v| *v = (v.ln() - log_mean).exp());
    }
    Err(DarpError::NoConvergence { iterations: params.max_iter, worst_gap: best.0, tolerance, disconnected: best.1 })
}

/// Spacing of the distance origins of robots sharing a start cell, along an arc around it. Closer
/// origins make the shares steeper in the weights (harder to balance); two cells apart converges
/// for 20 robots in one corner.
const ORIGIN_SPACING: f64 = 2.0;

/// Euclidean distances from each robot's distance origin, in cells. A robot alone in its start
/// cell uses the cell's centre; robots sharing a cell use origins on an arc around it, about
/// ORIGIN_SPACING apart and at least that far from it, at evenly spread angles within the
/// directions that point into the grid.
fn distance_matrices(grid: Grid, starts: &[Cell]) -> Vec<Vec<f64>> {
    let mut origins: Vec<(f64, f64)> = starts.iter().map(|c| (f64::from(c.row), f64::from(c.col))).collect();
    let mut done = vec![false; starts.len()];
    for i in 0..starts.len() {
        if done[i] {
            continue;
        }
        let group: Vec<usize> = (i..starts.len()).filter(|&j| starts[j] == starts[i]).collect();
        group.iter().for_each(|&j| done[j] = true);
        if group.len() < 2 {
            continue;
        }
        let (lo, span) = inward_arc(grid, starts[i]);
        // Neighbouring origins about ORIGIN_SPACING apart along the arc.
        let radius = (ORIGIN_SPACING * group.len() as f64 / span.max(0.1)).max(ORIGIN_SPACING);
        for (k, &j) in group.iter().enumerate() {
            let a = lo + span * (k as f64 + 0.5) / group.len() as f64;
            origins[j].0 += radius * a.sin();
            origins[j].1 += radius * a.cos();
        }
    }
    origins
        .iter()
        .map(|&(r0, c0)| {
            (0..grid.cells())
                .map(|k| {
                    let c = grid.cell_of(k);
                    let (dr, dc) = (f64::from(c.row) - r0, f64::from(c.col) - c0);
                    (dr * dr + dc * dc).sqrt()
                })
                .collect()
        })
        .collect()
}

/// The arc (start angle, width) of directions from `c` that stay inside the grid for a few cells;
/// angle 0 points east (+col), pi/2 south (+row).
fn inward_arc(grid: Grid, c: Cell) -> (f64, f64) {
    const K: usize = 360;
    let inside = |k: usize| {
        let a = std::f64::consts::TAU * k as f64 / K as f64;
        let (r, col) = (f64::from(c.row) + 2.0 * a.sin(), f64::from(c.col) + 2.0 * a.cos());
        r >= -1e-9 && col >= -1e-9 && r <= (grid.h - 1) as f64 + 1e-9 && col <= (grid.w - 1) as f64 + 1e-9
    };
    let ok: Vec<bool> = (0..K).map(inside).collect();
    let count = ok.iter().filter(|b| **b).count();
    if count == K || count == 0 {
        return (0.0, std::f64::consts::TAU);
    }
    // The allowed directions form one arc: start it just after a refused direction.
    let first = (0..K).find(|&k| ok[k] && !ok[(k + K - 1) % K]).unwrap_or(0);
    let step = std::f64::consts::TAU / K as f64;
    (first as f64 * step, (count - 1) as f64 * step)
}

/// Gives each cell to the robot with the smallest perturbed evaluation (unshared start cells
/// fixed).
fn assign(
    dist: &[Vec<f64>],
    m: &[f64],
    conn: &[Vec<f64>],
    fixed: &[Option<u16>],
    noise: f64,
    rng: &mut Rng,
    owner: &mut [u16],
) {
    for (k, o) in owner.iter_mut().enumerate() {
        if let Some(f) = fixed[k] {
            *o = f;
            continue;
        }
        let mut best = (f64::INFINITY, 0u16);
        for i in 0..m.len() {
            let e = m[i] * conn[i][k] * (dist[i][k] + 1e-3) * (1.0 + noise * (rng.random::<f64>() - 0.5));
            if e < best.0 {
                best = (e, i as u16);
            }
        }
        *o = best.1;
    }
}

/// The main piece of a split region: the one holding the robot's start, else the largest.
fn main_piece(grid: Grid, pieces: &[Vec<usize>], start: Cell) -> usize {
    let s = grid.index(start);
    pieces
        .iter()
        .position(|p| p.contains(&s))
        .unwrap_or_else(|| (0..pieces.len()).max_by_key(|&i| (pieces[i].len(), usize::MAX - i)).unwrap_or(0))
}

/// A repair DARP itself lacks: when the shares are fine but some regions still have small
/// detached pieces (many robots sharing a start leave slivers the weights cannot remove), each
/// detached piece goes to the neighbouring region it touches most. Returns the partition if it is
/// then connected and within the tolerance.
fn repaired(grid: Grid, owner: &[u16], starts: &[Cell], fair: f64, tol: f64) -> Option<(Vec<u16>, Vec<usize>)> {
    let n = starts.len();
    let mut out = owner.to_vec();
    for (i, &start) in starts.iter().enumerate() {
        let pieces = components(grid, owner, i as u16);
        let main = main_piece(grid, &pieces, start);
        for (_, piece) in pieces.iter().enumerate().filter(|(p, _)| *p != main) {
            let mut touch = vec![0usize; n];
            for &k in piece {
                for y in super::grid_util::neighbours(grid, k) {
                    if owner[y] != i as u16 {
                        touch[usize::from(owner[y])] += 1;
                    }
                }
            }
            let to = (0..n).max_by_key(|&j| (touch[j], usize::MAX - j))?;
            if touch[to] == 0 {
                return None;
            }
            piece.iter().for_each(|&k| out[k] = to as u16);
        }
    }
    let mut counts = vec![0usize; n];
    out.iter().for_each(|&o| counts[usize::from(o)] += 1);
    let ok = (0..n).all(|i| (counts[i] as f64 - fair).abs() <= tol && components(grid, &out, i as u16).len() == 1);
    ok.then_some((out, counts))
}

/// DARP's connectivity matrix for a region in several pieces: cells near the main piece (the one
/// holding the robot's start, else the largest) get `1 - cc`, cells near the other pieces `1 + cc`,
/// linearly in the difference of the distances to the two sets.
fn connectivity_matrix(grid: Grid, pieces: &[Vec<usize>], start: Cell, cc: f64, out: &mut [f64]) {
    let main = main_piece(grid, pieces, start);
    let mut in_main = vec![false; grid.cells()];
    let mut in_rest = vec![false; grid.cells()];
    for (i, p) in pieces.iter().enumerate() {
        let set = if i == main { &mut in_main } else { &mut in_rest };
        p.iter().for_each(|&k| set[k] = true);
    }
    let dr = distance_transform(grid, &in_main);
    let dq = distance_transform(grid, &in_rest);
    let diff: Vec<f64> = dr.iter().zip(&dq).map(|(a, b)| a - b).collect();
    let lo = diff.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = diff.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let span = if hi > lo { hi - lo } else { 1.0 };
    for (o, d) in out.iter_mut().zip(&diff) {
        *o = 1.0 - cc + 2.0 * cc * (d - lo) / span;
    }
}

#[cfg(test)]
#[path = "darp_tests.rs"]
mod tests;
