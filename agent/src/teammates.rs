//! What one robot believes about each teammate: a live Bayes-filter belief, the last tick at which
//! it knew the teammate's cell exactly (the anchor), and the sensor readings since then so the
//! filter can be replayed when a history arrives.
//!
//! Replay is what keeps memory small: the belief map must subtract a teammate's old belief at
//! every corrected tick, and instead of storing l full grids per teammate we recompute those
//! beliefs from the anchor, bit for bit, only when a history arrives. Each tick's belief is
//! computed at most twice (live, and once on replay), and in steady contact the replay is empty.

use marlas_shared::{Cell, Grid, RobotId};

use crate::filter::{Belief, Scratch, SensorModel};
use crate::map::BeliefMap;

/// One tick's sensor input about a teammate, kept until the next exact fix.
#[derive(Debug, Clone)]
pub struct Reading {
    pub tick: u32,
    /// The observer's own cell (the centre of its sensing disk).
    pub own: Cell,
    pub detected: Vec<Cell>,
    /// Whether estimation runs this tick.
    pub estimation: bool,
}

#[derive(Debug, Clone)]
pub struct Teammate {
    pub id: RobotId,
    belief: Belief,
    anchor_tick: u32,
    anchor_cell: Cell,
    readings: Vec<Reading>,
    /// Whether the current tick's contribution should be the live belief (false when estimation
    /// is off this tick).
    estimating: bool,
}

impl Teammate {
    pub fn new(id: RobotId, grid: Grid, start: Cell) -> Self {
        Self {
            id,
            belief: Belief::point(grid, start),
            anchor_tick: 0,
            anchor_cell: start,
            readings: Vec::new(),
            estimating: true,
        }
    }

    pub fn belief(&self) -> &[f32] {
        &self.belief.p
    }

    /// Advances the live belief to `tick` with this tick's readings.
    pub fn observe(&mut self, grid: Grid, sensor: &SensorModel, reading: Reading, scratch: &mut Scratch) {
        let estimation = reading.estimation;
        apply(&mut self.belief, grid, sensor, &reading, scratch);
        self.readings.push(reading);
        self.estimating = estimation;
    }

    /// Adds this teammate's contribution for `tick` to the belief map's open slot.
    pub fn contribute(&self, grid: Grid, tick: u32, slot: &mut [f32]) {
        if self.anchor_tick == tick {
            slot[grid.index(self.anchor_cell)] += 1.0;
        } else if self.estimating {
            for (s, &p) in slot.iter_mut().zip(&self.belief.p) {
                *s += p;
            }
        }
    }

    /// A history says the teammate stood at `positions[k]` at tick `first_tick + k`, ending at the
    /// current tick `now`. Corrects the belief map for every replayed tick still in its window,
    /// marks the cells visited, and re-anchors the filter.
    pub fn fix(
        &mut self,
        grid: Grid,
        sensor: &SensorModel,
        map: &mut BeliefMap,
        now: u32,
        positions: &[Cell],
        scratch: &mut Scratch,
    ) {
        let Some(&last) = positions.last() else {
            return;
        };
        let first_tick = now + 1 - positions.len() as u32;
        for &cell in positions {
            map.mark_visited(cell);
        }
        if now <= self.anchor_tick {
            return;
        }
        let mut replay = Belief::point(grid, self.anchor_cell);
        for r in &self.readings {
            if r.tick >= now {
                break;
            }
            apply(&mut replay, grid, sensor, r, scratch);
            if r.tick >= first_tick && map.in_window(r.tick) {
                let cell = positions[(r.tick - first_tick) as usize];
                map.correct(r.tick, r.estimation.then_some(replay.p.as_slice()), cell);
            }
        }
        self.belief.collapse(grid, last);
        self.anchor_tick = now;
        self.anchor_cell = last;
        self.readings.clear();
    }
}

fn apply(b: &mut Belief, grid: Grid, sensor: &SensorModel, r: &Reading, scratch: &mut Scratch) {
    if !r.estimation {
        return;
    }
    if r.tick > 0 {
        b.action_update(grid, scratch);
    }
    b.sensor_update(grid, sensor, r.own, &r.detected, scratch);
}

#[cfg(test)]
mod tests {
    use super::*;
    use marlas_shared::field::Field;
    use marlas_shared::grid::Disk;

    #[test]
    fn fix_replaces_filtered_ticks_with_truth() {
        let g = Grid::new(9, 9);
        let sensor = SensorModel { disk: Disk::new(1.0, g), false_positive: 0.001, false_negative: 0.05 };
        let mut s = Scratch::default();
        let prior = Field::new(9, 9, vec![1.0; 81]).unwrap();
        let mut map = BeliefMap::new(&prior, 10);
        let mut mate = Teammate::new(1, g, Cell::new(4, 4));
        let me = Cell::new(0, 0);
        // Tick 0: the teammate is at its start, known exactly.
        mate.observe(g, &sensor, Reading { tick: 0, own: me, detected: vec![], estimation: true }, &mut s);
        mate.contribute(g, 0, map.open_tick(0));
        map.close_tick(0);
        // Ticks 1..=3: out of sight, the belief spreads.
        for t in 1..=3 {
            mate.observe(g, &sensor, Reading { tick: t, own: me, detected: vec![], estimation: true }, &mut s);
            mate.contribute(g, t, map.open_tick(t));
            map.close_tick(t);
        }
        assert!(mate.belief()[g.index(Cell::new(4, 4))] < 0.5);
        // Tick 4: the history arrives: (4,4) (4,5) (4,6) (4,7) (4,8).
        mate.observe(g, &sensor, Reading { tick: 4, own: me, detected: vec![], estimation: true }, &mut s);
        let path: Vec<Cell> = (4..=8).map(|c| Cell::new(4, c)).collect();
        mate.fix(g, &sensor, &mut map, 4, &path, &mut s);
        mate.contribute(g, 4, map.open_tick(4));
        map.close_tick(4);
        map.recompute();
        // Every cell of the path is consumed in the belief; other cells are untouched.
        for c in 4..=8 {
            assert_eq!(map.fhat()[g.index(Cell::new(4, c))], 0.0);
        }
        for t in 1..=3u32 {
            let slot = map.team_at(t).unwrap();
            let total: f32 = slot.iter().sum();
            assert!((total - 1.0).abs() < 1e-4, "tick {t} sums to {total}");
            assert!((slot[g.index(Cell::new(4, 4 + t as u16))] - 1.0).abs() < 1e-4);
        }
        assert!((map.fhat()[g.index(Cell::new(3, 3))] - 1.0).abs() < 1e-4);
        assert_eq!(mate.belief()[g.index(Cell::new(4, 8))], 1.0);
    }
}
