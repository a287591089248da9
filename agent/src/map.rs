//! The belief reward map F_hat (paper section 3, "Spatial Feature Aggregation"), kept
//! incrementally.
//!
//! The paper writes F_hat_t = F_hat_{t-l} * [1 - sum_{k=t-l+1..t} sum_j x_hat_{j,k}]_+. We keep it
//! in sliding form: `committed` is the map with every step older than the window folded in, and
//! `window` the running sum of the per-tick teammate beliefs `ring[k]` for the last l ticks. Each
//! tick one step leaves the window (committed *= [1 - S_old]_+, window -= S_old) and one enters
//! (window += S_new), so a tick costs a few passes over the grid, never l of them. A history that
//! corrects tick k replaces its part of `ring[k]` and `window` in place. The robot's own visits,
//! and cells a teammate's history proves visited, are exact zeros. `docs/MODEL.md`, "Belief map".

use marlas_shared::field::Field;
use marlas_shared::{Cell, Grid};

use crate::filter::Belief;

#[derive(Debug, Clone)]
pub struct BeliefMap {
    grid: Grid,
    committed: Vec<f32>,
    ring: Vec<Vec<f32>>,
    ring_tick: Vec<Option<u32>>,
    window: Vec<f32>,
    known_visited: Vec<bool>,
    fhat: Vec<f32>,
}

impl BeliefMap {
    pub fn new(prior: &Field, history_len: usize) -> Self {
        let grid = prior.grid();
        let n = grid.cells();
        let committed: Vec<f32> = prior.data().iter().map(|&v| v as f32).collect();
        Self {
            grid,
            fhat: committed.clone(),
            committed,
            ring: vec![vec![0.0; n]; history_len.max(1)],
            ring_tick: vec![None; history_len.max(1)],
            window: vec![0.0; n],
            known_visited: vec![false; n],
        }
    }

    /// The current belief of the reward map, as of the last [`BeliefMap::recompute`].
    pub fn fhat(&self) -> &[f32] {
        &self.fhat
    }

    /// The summed teammate beliefs recorded for `tick`, if it is still in the window.
    pub fn team_at(&self, tick: u32) -> Option<&[f32]> {
        let slot = tick as usize % self.ring.len();
        (self.ring_tick[slot] == Some(tick)).then(|| self.ring[slot].as_slice())
    }

    pub fn in_window(&self, tick: u32) -> bool {
        self.ring_tick[tick as usize % self.ring.len()] == Some(tick)
    }

    /// A cell known to have been visited (by this robot, or by a teammate per its history).
    pub fn mark_visited(&mut self, cell: Cell) {
        let k = self.grid.index(cell);
        self.known_visited[k] = true;
        self.committed[k] = 0.0;
    }

    /// Opens tick `tick`'s slot, folding the step that leaves the window into `committed`, and
    /// returns the slot to fill with the summed teammate beliefs (zeroed).
    pub fn open_tick(&mut self, tick: u32) -> &mut [f32] {
        let slot = tick as usize % self.ring.len();
        let s = &mut self.ring[slot];
        if self.ring_tick[slot].is_some() {
            // One pass: fold the old step in and clear its slot.
            for ((c, w), s) in self.committed.iter_mut().zip(self.window.iter_mut()).zip(s.iter_mut()) {
                *c *= (1.0 - *s).max(0.0);
                *w -= *s;
                *s = 0.0;
            }
        } else {
            s.fill(0.0);
        }
        self.ring_tick[slot] = Some(tick);
        s
    }

    /// Adds the filled slot of `tick` to the window sum (after [`BeliefMap::open_tick`]).
    pub fn close_tick(&mut self, tick: u32) {
        let slot = tick as usize % self.ring.len();
        for (w, &s) in self.window.iter_mut().zip(&self.ring[slot]) {
            *w += s;
        }
    }

    /// [`BeliefMap::close_tick`] then [`BeliefMap::recompute`], in one pass (the same values).
    pub fn close_and_recompute(&mut self, tick: u32) {
        let slot = tick as usize % self.ring.len();
        let cells = self.fhat.iter_mut().zip(&self.committed).zip(self.window.iter_mut()).zip(&self.ring[slot]);
        for (((f, &c), w), &s) in cells {
            *w += s;
            *f = c * (1.0 - *w).max(0.0);
        }
    }

    /// A history proved that a teammate whose belief at `tick` was `old` stood at `cell`.
    /// `old` may have its normalisation pending: it is settled here, in the same pass.
    pub fn correct(&mut self, tick: u32, old: Option<&mut Belief>, cell: Cell) {
        let slot = tick as usize % self.ring.len();
        if self.ring_tick[slot] != Some(tick) {
            return;
        }
        let s = &mut self.ring[slot];
        if let Some(old) = old {
            // Only the belief's support can be non-zero.
            let window = &mut self.window;
            old.settle_rows(|k, row| {
                let n = row.len();
                for ((v, w), &o) in s[k..k + n].iter_mut().zip(&mut window[k..k + n]).zip(row) {
                    *v -= o;
                    *w -= o;
                }
            });
        }
        let k = self.grid.index(cell);
        s[k] += 1.0;
        self.window[k] += 1.0;
    }

    /// A fresh prior (a changing field): rebuild from it, keeping every cell known visited at zero.
    pub fn set_prior(&mut self, prior: &Field) {
        for (k, c) in self.committed.iter_mut().enumerate() {
            *c = if self.known_visited[k] { 0.0 } else { prior.data()[k] as f32 };
        }
    }

    /// F_hat = committed * [1 - window]_+.
    pub fn recompute(&mut self) {
        for ((f, &c), &w) in self.fhat.iter_mut().zip(&self.committed).zip(&self.window) {
            *f = c * (1.0 - w).max(0.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flat(h: usize, w: usize) -> Field {
        Field::new(h, w, vec![1.0; h * w]).unwrap()
    }

    #[test]
    fn window_slides_and_commits() {
        let g = Grid::new(1, 3);
        let mut m = BeliefMap::new(&flat(1, 3), 2);
        // Tick 0: a teammate believed half at cell 0, half at cell 1.
        m.open_tick(0).copy_from_slice(&[0.5, 0.5, 0.0]);
        m.close_tick(0);
        m.recompute();
        assert_eq!(m.fhat(), &[0.5, 0.5, 1.0]);
        // Tick 1: at cell 1 for sure; the window holds both ticks: [1 - (0.5+1)]_+ = 0.
        m.open_tick(1).copy_from_slice(&[0.0, 1.0, 0.0]);
        m.close_tick(1);
        m.recompute();
        assert_eq!(m.fhat(), &[0.5, 0.0, 1.0]);
        // Tick 2: tick 0 leaves the window and is committed: cell 0 keeps 0.5, cell 1 0.5*0.
        m.open_tick(2).copy_from_slice(&[0.0, 0.0, 0.25]);
        m.close_tick(2);
        m.recompute();
        assert_eq!(m.fhat(), &[0.5, 0.0, 0.75]);
        assert!(!m.in_window(0) && m.in_window(1) && m.in_window(2));
        let _ = g;
    }

    #[test]
    fn correction_replaces_a_belief_with_the_truth() {
        let mut m = BeliefMap::new(&flat(1, 3), 3);
        let old = [0.25, 0.5, 0.25];
        m.open_tick(0).copy_from_slice(&old);
        m.close_tick(0);
        m.correct(0, Some(&mut Belief::from_probabilities(Grid::new(1, 3), old.to_vec())), Cell::new(0, 2));
        m.recompute();
        assert_eq!(m.fhat(), &[1.0, 1.0, 0.0]);
        assert_eq!(m.team_at(0).unwrap(), &[0.0, 0.0, 1.0]);
    }

    #[test]
    fn the_fused_pass_equals_close_then_recompute() {
        let prior = Field::new(3, 4, (0..12).map(|k| 0.1 * k as f64).collect()).unwrap();
        let (mut a, mut b) = (BeliefMap::new(&prior, 3), BeliefMap::new(&prior, 3));
        for t in 0..8u32 {
            let fill: Vec<f32> = (0..12).map(|k| ((k * 7 + t as usize * 3) % 5) as f32 * 0.13).collect();
            a.open_tick(t).copy_from_slice(&fill);
            b.open_tick(t).copy_from_slice(&fill);
            a.close_tick(t);
            a.recompute();
            b.close_and_recompute(t);
            assert_eq!(a.fhat(), b.fhat(), "tick {t}");
            assert_eq!(a.window, b.window, "tick {t}");
        }
    }

    #[test]
    fn visits_survive_a_new_prior() {
        let mut m = BeliefMap::new(&flat(2, 2), 2);
        m.mark_visited(Cell::new(1, 1));
        m.set_prior(&Field::new(2, 2, vec![0.1, 0.2, 0.3, 0.4]).unwrap());
        m.recompute();
        assert_eq!(m.fhat(), &[0.1, 0.2, 0.3, 0.0]);
    }
}
