//! Maxima search: each robot heads for the highest-valued cell of its own belief map that no
//! teammate is believed to be heading for, and re-chooses when it arrives or when its belief
//! map says the target's value is (mostly) consumed.
//!
//! How a robot infers its teammates' targets (the paper does not say; `docs/EXPERIMENTS.md`):
//! every robot runs the same deterministic assignment, in robot-id order, on its own belief map:
//! robot j takes the best cell not within `exclusion` cells of a target taken by a lower id,
//! scoring cells by value times `0.97^moves` from j's position (the value dominates; the mild
//! distance factor makes the nearer of two equal peaks win and keeps a target stable). For a
//! teammate the position is its estimate (the mode of the robot's belief about it); for itself,
//! its true cell. A robot only needs the assignment up to its own id.

use marlas_shared::{Action, Cell, Grid, Walls};

use super::grid_util::chebyshev;

/// Per-move discount of a candidate target's score.
const DISTANCE_FACTOR: f64 = 0.97;
/// Re-choose once the target's believed value fell below this fraction of its value when chosen.
const CONSUMED: f32 = 0.5;

/// One robot's maxima-search state.
#[derive(Debug, Clone, Default)]
pub struct Maxima {
    target: Option<(Cell, f32)>,
}

impl Maxima {
    pub fn target(&self) -> Option<Cell> {
        self.target.map(|t| t.0)
    }

    /// The action towards the current target, re-choosing it when needed. `positions[j]` is
    /// robot j's (estimated) cell, `positions[me]` the robot's own. None when the belief map has
    /// no value left (the caller falls back to another controller), or its target cannot be reached
    /// around walls.
    pub fn choose(
        &mut self,
        walls: &Walls,
        fhat: &[f32],
        me: usize,
        positions: &[Cell],
        exclusion: f64,
    ) -> Option<Action> {
        let grid = walls.grid();
        let own = positions[me];
        let stale = match self.target {
            None => true,
            Some((c, v)) => c == own || fhat[grid.index(c)] < CONSUMED * v || fhat[grid.index(c)] <= 0.0,
        };
        if stale {
            self.target = assign(grid, fhat, positions, exclusion, me).map(|c| (c, fhat[grid.index(c)]));
        }
        let (t, _) = self.target?;
        walls.toward(own, t)
    }
}

/// The target of robot `upto` in the id-ordered assignment (None if nothing is left).
pub fn assign(grid: Grid, fhat: &[f32], positions: &[Cell], exclusion: f64, upto: usize) -> Option<Cell> {
    let mut taken: Vec<Cell> = Vec::with_capacity(upto + 1);
    for (j, &p) in positions.iter().enumerate().take(upto + 1) {
        let mut best: Option<(f64, Cell)> = None;
        for (k, &v) in fhat.iter().enumerate() {
            if v <= 0.0 {
                continue;
            }
            let c = grid.cell_of(k);
            if taken.iter().any(|t| t.distance(c) <= exclusion) {
                continue;
            }
            let score = f64::from(v) * DISTANCE_FACTOR.powi(chebyshev(p, c) as i32);
            if best.is_none_or(|(s, _)| score > s) {
                best = Some((score, c));
            }
        }
        match best {
            Some((_, c)) if j == upto => return Some(c),
            Some((_, c)) => taken.push(c),
            // Everything left is claimed by lower ids: go for the best cell regardless.
            None if j == upto => {
                return fhat
                    .iter()
                    .enumerate()
                    .filter(|(_, v)| **v > 0.0)
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .map(|(k, _)| grid.cell_of(k));
            }
            None => {}
        }
    }
    None
}

/// The exclusion radius around a claimed target: a tenth of the longer side, at least 3 cells.
pub fn exclusion_radius(grid: Grid) -> f64 {
    (grid.h.max(grid.w) as f64 / 10.0).max(3.0)
}

/// The mode of a belief (first cell on ties).
pub fn mode(grid: Grid, belief: &[f32]) -> Cell {
    let mut best = 0;
    for (k, &p) in belief.iter().enumerate() {
        if p > belief[best] {
            best = k;
        }
    }
    grid.cell_of(best)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn walks_to_a_known_maximum_on_a_toy_map() {
        let g = Grid::new(9, 9);
        let mut f = vec![0.1f32; g.cells()];
        f[g.index(Cell::new(7, 6))] = 1.0;
        let mut m = Maxima::default();
        let mut me = Cell::new(0, 0);
        f[g.index(me)] = 0.0;
        for _ in 0..20 {
            if me == Cell::new(7, 6) {
                break;
            }
            let a = m.choose(&Walls::none(g), &f, 0, &[me], 3.0).unwrap();
            me = g.step(me, a);
            f[g.index(me)] = 0.0;
        }
        assert_eq!(me, Cell::new(7, 6));
        // Then it re-chooses: the max is consumed, another cell is targeted.
        m.choose(&Walls::none(g), &f, 0, &[me], 3.0).unwrap();
        assert_ne!(m.target(), Some(Cell::new(7, 6)));
    }

    #[test]
    fn teammates_take_different_peaks() {
        let g = Grid::new(10, 10);
        let mut f = vec![0.0f32; g.cells()];
        f[g.index(Cell::new(1, 1))] = 1.0;
        f[g.index(Cell::new(1, 2))] = 0.95;
        f[g.index(Cell::new(8, 8))] = 0.9;
        let pos = [Cell::new(0, 0), Cell::new(0, 1)];
        assert_eq!(assign(g, &f, &pos, 3.0, 0), Some(Cell::new(1, 1)));
        // Robot 1 skips the peak robot 0 takes and its neighbour within the radius.
        assert_eq!(assign(g, &f, &pos, 3.0, 1), Some(Cell::new(8, 8)));
        assert_eq!(mode(g, &f), Cell::new(1, 1));
    }
}
