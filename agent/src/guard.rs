//! The stall guard: a recovery behaviour for the learned policies under argmax deployment.
//!
//! A deterministic policy whose observation stops changing repeats itself: a robot that has used up
//! its neighbourhood can settle into a short loop on consumed cells (most often two cells, back and
//! forth) while value remains elsewhere, and nothing in its inputs changes to take it out. The
//! shipped network alone does this in about 1 robot-episode in 100 of the quality table.
//!
//! The guard watches what the robot itself knows, never the truth: for each of its last `window`
//! ticks, the cell it entered and whether its belief map gave that cell any value; ticks where
//! collision avoidance chose the move are left out (a team jammed in its shared start cell is
//! yielding, not looping). When none of them had value and they cover at most `window / 2` distinct cells, the robot is looping on
//! consumed cells; it then leaves the policy and heads, one 8-connected step per tick, for the
//! nearest cell whose belief is at least [`TARGET_SHARE`] of the map's largest (nearest in moves,
//! that is Chebyshev distance; ties go to the higher value, then the lower cell index), until it
//! enters a cell with value. Then the policy drives again. Collision avoidance still applies to the
//! guard's moves, and they are marked `from_policy = false` like avoidance moves.
//!
//! It is a deployment rule, like the recovery behaviours of a navigation stack, not part of the
//! paper's method: `Rules::stall_guard` (= `window`, spec key `rules.stall_guard`, 0 turns it off) sets
//! it, training rollouts run without it, and `docs/MODEL.md` and `docs/TRAINING.md` report the
//! learned policy with and without it.

use std::collections::VecDeque;

use marlas_shared::{Action, Cell, Grid, Walls};

/// The guard heads for cells holding at least this share of the belief map's largest value.
pub const TARGET_SHARE: f32 = 0.1;

/// Belief values at or below this count as consumed.
const EMPTY: f32 = 1e-6;

#[derive(Debug, Clone, Default)]
pub struct StallGuard {
    window: usize,
    /// The cells the robot entered over the last `window` ticks and whether they held value.
    recent: VecDeque<(Cell, bool)>,
    recovering: bool,
    /// The next cell entered was chosen by collision avoidance.
    skip_next: bool,
    /// Ticks spent recovering (a bound: the guard gives up after two grid diameters).
    recovery_ticks: usize,
}

impl StallGuard {
    pub fn new(window: u32) -> Self {
        Self { window: window as usize, recent: VecDeque::with_capacity(window as usize + 1), ..Self::default() }
    }

    /// The robot entered `cell`, which its belief map valued at `belief` (before marking it visited).
    pub fn entered(&mut self, cell: Cell, belief: f32) {
        if self.window == 0 {
            return;
        }
        let valued = belief > EMPTY;
        if valued {
            self.recovering = false;
        }
        if std::mem::take(&mut self.skip_next) {
            return;
        }
        if self.recent.len() == self.window {
            self.recent.pop_front();
        }
        self.recent.push_back((cell, valued));
    }

    /// Collision avoidance replaced the robot's move: the cell it enters next was not its
    /// policy's choice, so that tick is left out of the watch (a team jammed in its shared start
    /// cell is yielding, not looping).
    pub fn yielded(&mut self) {
        self.skip_next = true;
    }

    /// True while the guard is driving the robot.
    pub fn recovering(&self) -> bool {
        self.recovering
    }

    /// The guard's move from `own` on belief map `fhat`, or None to let the policy choose.
    /// Steps go around walls (`Walls::toward`); an unreachable target ends the recovery.
    pub fn action(&mut self, walls: &Walls, fhat: &[f32], own: Cell) -> Option<Action> {
        let grid = walls.grid();
        if self.window == 0 {
            return None;
        }
        if !self.recovering && self.looping() {
            self.recovering = true;
            self.recovery_ticks = 0;
        }
        if !self.recovering {
            return None;
        }
        self.recovery_ticks += 1;
        let target = if self.recovery_ticks > 2 * grid.h.max(grid.w) { None } else { nearest_value(grid, fhat, own) };
        let Some(t) = target else {
            self.recovering = false;
            return None;
        };
        let step = walls.toward(own, t);
        if step.is_none() {
            self.recovering = false;
        }
        step
    }

    fn looping(&self) -> bool {
        if self.recent.len() < self.window || self.recent.iter().any(|e| e.1) {
            return false;
        }
        let mut cells: Vec<Cell> = self.recent.iter().map(|e| e.0).collect();
        cells.sort();
        cells.dedup();
        cells.len() <= self.window / 2
    }
}

/// The largest value of a belief map (0 for an empty or all-zero one): the same as folding
/// `f32::max` from 0 over values that are never NaN, in eight independent lanes, so it
/// vectorises (a planner reads it once per decision).
pub fn largest(fhat: &[f32]) -> f32 {
    let mut lanes = [0.0f32; 8];
    let chunks = fhat.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (m, &x) in lanes.iter_mut().zip(c) {
            if x > *m {
                *m = x;
            }
        }
    }
    lanes.iter().chain(rest).fold(0.0f32, |m, &x| if x > m { x } else { m })
}

/// The nearest cell (in 8-connected moves) other than `own` whose belief is at least
/// [`TARGET_SHARE`] of the largest; ties to the higher value, then the lower index.
pub fn nearest_value(grid: Grid, fhat: &[f32], own: Cell) -> Option<Cell> {
    let max = largest(fhat);
    if max <= EMPTY {
        return None;
    }
    let floor = (TARGET_SHARE * max).max(EMPTY);
    let mut best: Option<(usize, f32, usize)> = None;
    for (k, &v) in fhat.iter().enumerate() {
        if v < floor {
            continue;
        }
        let (r, c) = (k / grid.w, k % grid.w);
        let d = r.abs_diff(usize::from(own.row)).max(c.abs_diff(usize::from(own.col)));
        if d == 0 {
            continue;
        }
        let better = match best {
            None => true,
            Some((bd, bv, _)) => d < bd || (d == bd && v > bv),
        };
        if better {
            best = Some((d, v, k));
        }
    }
    best.map(|(_, _, k)| Cell::new((k / grid.w) as u16, (k % grid.w) as u16))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid() -> Grid {
        Grid::new(10, 10)
    }

    #[test]
    fn a_two_cell_loop_on_consumed_cells_triggers_recovery_toward_the_nearest_value() {
        let g = grid();
        let mut fhat = vec![0.0f32; 100];
        fhat[g.index(Cell::new(2, 8))] = 0.5; // nearest valued cell: 6 moves east
        fhat[g.index(Cell::new(9, 9))] = 1.0; // the biggest, but 7 moves away
        let mut guard = StallGuard::new(8);
        let (a, b) = (Cell::new(3, 2), Cell::new(2, 2));
        for t in 0..8 {
            assert_eq!(
                guard.action(&Walls::none(g), &fhat, if t % 2 == 0 { a } else { b }),
                None,
                "no trigger before the window fills"
            );
            guard.entered(if t % 2 == 0 { b } else { a }, 0.0);
        }
        // Eight empty ticks over two cells: a loop. The robot at (3,2) heads north-east to (2,8).
        assert_eq!(guard.action(&Walls::none(g), &fhat, a), Some(Action::NE));
        assert!(guard.recovering());
        // It keeps recovering while crossing empty cells, then stops once it enters value.
        guard.entered(Cell::new(2, 3), 0.0);
        assert_eq!(guard.action(&Walls::none(g), &fhat, Cell::new(2, 3)), Some(Action::E));
        guard.entered(Cell::new(2, 8), 0.5);
        assert!(!guard.recovering());
        assert_eq!(guard.action(&Walls::none(g), &fhat, Cell::new(2, 8)), None);
    }

    #[test]
    fn crossing_empty_cells_or_collecting_is_not_a_loop() {
        let g = grid();
        let fhat = vec![1.0f32; 100];
        let mut guard = StallGuard::new(8);
        for c in 0..8 {
            guard.entered(Cell::new(0, c), 0.0); // eight different empty cells
        }
        assert_eq!(guard.action(&Walls::none(g), &fhat, Cell::new(0, 7)), None);
        let mut guard = StallGuard::new(8);
        for t in 0..8 {
            guard.entered(Cell::new(0, t % 2), if t == 5 { 0.2 } else { 0.0 }); // one had value
        }
        assert_eq!(guard.action(&Walls::none(g), &fhat, Cell::new(0, 1)), None);
    }

    #[test]
    fn moves_made_by_collision_avoidance_are_left_out() {
        let g = grid();
        let mut guard = StallGuard::new(4);
        for _ in 0..6 {
            guard.yielded();
            guard.entered(Cell::new(0, 0), 0.0);
        }
        assert_eq!(guard.action(&Walls::none(g), &[1.0; 100], Cell::new(0, 0)), None, "six yields are no loop");
        for _ in 0..3 {
            guard.entered(Cell::new(0, 0), 0.0);
        }
        assert_eq!(guard.action(&Walls::none(g), &[1.0; 100], Cell::new(0, 0)), None, "three of four policy ticks");
        guard.entered(Cell::new(0, 0), 0.0);
        assert!(guard.action(&Walls::none(g), &[1.0; 100], Cell::new(0, 0)).is_some());
    }

    #[test]
    fn off_and_nothing_left_leave_the_policy_in_charge() {
        let g = grid();
        let mut off = StallGuard::new(0);
        for _ in 0..20 {
            off.entered(Cell::new(0, 0), 0.0);
        }
        assert_eq!(off.action(&Walls::none(g), &[1.0; 100], Cell::new(0, 0)), None);
        let mut guard = StallGuard::new(4);
        for _ in 0..4 {
            guard.entered(Cell::new(0, 0), 0.0);
        }
        assert_eq!(guard.action(&Walls::none(g), &[0.0; 100], Cell::new(0, 0)), None, "an empty map has no target");
        assert!(!guard.recovering());
    }

    #[test]
    fn dust_below_the_target_share_is_not_a_target() {
        let g = grid();
        let mut fhat = vec![0.0f32; 100];
        fhat[g.index(Cell::new(0, 1))] = 0.05; // adjacent, but 5% of the max
        fhat[g.index(Cell::new(0, 5))] = 1.0;
        assert_eq!(nearest_value(g, &fhat, Cell::new(0, 0)), Some(Cell::new(0, 5)));
    }

    #[test]
    fn the_largest_value_is_the_plain_maximum() {
        for n in [0usize, 1, 7, 8, 9, 64, 6401] {
            let v: Vec<f32> = (0..n).map(|k| ((k * 37 % 101) as f32 * 0.013).sin().abs()).collect();
            assert_eq!(largest(&v).to_bits(), v.iter().copied().fold(0.0f32, f32::max).to_bits(), "{n}");
        }
        assert_eq!(largest(&[0.0, 0.0, 3.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 7.25]), 7.25);
    }
}
