//! What one robot believes about each teammate: a live Bayes-filter belief, the last tick at which
//! it knew the teammate's cell exactly (the anchor), and the sensor readings since then so the
//! filter can be replayed when a history arrives.
//!
//! Replay is what keeps memory small: the belief map must subtract a teammate's old belief at
//! every corrected tick, and instead of storing l full grids per teammate we recompute those
//! beliefs, bit for bit, only when a history arrives. The live belief at a tick and its replay
//! are the same operations on the same inputs, so they are equal bit for bit.
//!
//! Replays are bounded: every `checkpoint_every` ticks since the anchor the live belief is saved
//! (on its support only), and a replay starts from the newest checkpoint before the first tick it
//! must correct, so it covers at most l + `checkpoint_every` ticks however long the teammate was
//! out of contact, instead of every tick since the anchor; at a tick with a checkpoint it takes
//! the saved belief instead of recomputing it. Checkpoints and readings that no future replay can
//! need (older than the belief map's window) are dropped, so memory is bounded too: at most
//! l / `checkpoint_every` + 1 checkpoints per teammate, whose interval [`checkpoint_interval`]
//! picks from a memory budget. A history that corrects no tick still in the window replays
//! nothing.
//!
//! Bounded tracking (`Rules::forget`): a teammate not heard from for more than `forget` ticks is
//! no longer tracked. Its belief's storage is freed, it takes no readings, and it contributes the
//! unknown prior (uniform over the passable cells, counted by the belief map) until its next
//! history, which corrects the untracked ticks in the window by taking one unknown share out,
//! the tracked ones by replay as before, and tracks it again from its true cell.

use std::collections::VecDeque;
use std::ops::Range;

use marlas_shared::{Cell, Grid, RobotId};

use crate::filter::{Belief, Scratch, SensorModel, Snapshot};
use crate::map::BeliefMap;

/// Memory a robot may spend on checkpoints, all teammates together (at least 3 per teammate are
/// kept whatever the budget): shorter intervals make replays shorter, not results different.
pub const CHECKPOINT_BUDGET_BYTES: usize = 4 << 20;

/// The checkpoint interval for `teammates` filters on a grid of `cells` cells with a window of
/// `window` ticks: the shortest (at least 1 tick, at most `window / 2`) whose checkpoints, l /
/// interval + 1 full-grid beliefs per teammate, fit [`CHECKPOINT_BUDGET_BYTES`].
pub fn checkpoint_interval(window: usize, teammates: usize, cells: usize) -> u32 {
    let window = window.max(1);
    let per_set = (teammates * cells * std::mem::size_of::<f32>()).max(1);
    let sets = (CHECKPOINT_BUDGET_BYTES / per_set).max(3);
    window.div_ceil(sets - 1).clamp(1, window.div_ceil(2)) as u32
}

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
    /// Readings since the anchor (or since the oldest checkpoint), by tick.
    readings: VecDeque<Reading>,
    /// The live belief after the reading of the given tick, oldest first.
    checkpoints: VecDeque<(u32, Snapshot)>,
    /// Dropped checkpoints, kept to reuse their storage.
    spare: Vec<Snapshot>,
    /// Ticks in the belief map's window (l).
    window: u32,
    checkpoint_every: u32,
    /// Whether the current tick's contribution should be the live belief (false when estimation
    /// is off this tick).
    estimating: bool,
    /// The newest reading is not yet applied to the live belief (`observe` to `contribute`).
    unstepped: bool,
    /// Ticks without a history after which the teammate is no longer tracked (0 = never).
    forget_after: u32,
    /// The first tick it was not tracked, while it is not.
    untracked_since: Option<u32>,
}

impl Teammate {
    /// A teammate starting at `start`, for a belief map whose window is `window` ticks; replays
    /// checkpoint every `window / 2` ticks.
    pub fn new(id: RobotId, grid: Grid, start: Cell, window: usize) -> Self {
        let window = window.max(1) as u32;
        Self {
            id,
            belief: Belief::point(grid, start),
            anchor_tick: 0,
            anchor_cell: start,
            readings: VecDeque::new(),
            checkpoints: VecDeque::new(),
            spare: Vec::new(),
            window,
            checkpoint_every: window.div_ceil(2),
            estimating: true,
            unstepped: false,
            forget_after: 0,
            untracked_since: None,
        }
    }

    /// Stops tracking after `ticks` ticks without a history (0: tracked always, exactly).
    pub fn with_forget(mut self, ticks: u32) -> Self {
        self.forget_after = ticks;
        self
    }

    /// Whether the teammate is tracked (its belief is a filter's, not the unknown prior).
    pub fn tracked(&self) -> bool {
        self.untracked_since.is_none()
    }

    /// Checkpoints every `ticks` ticks instead (at least 1; `u32::MAX` never).
    pub fn with_checkpoint_every(mut self, ticks: u32) -> Self {
        self.checkpoint_every = ticks.max(1);
        self
    }

    /// The live belief: one probability per cell, row-major over the whole grid (a copy), as
    /// of the last `contribute` (in `Brain::decide`). Empty while the teammate is not tracked.
    pub fn belief(&self) -> Vec<f32> {
        self.belief.p()
    }

    /// The live belief on the cells `rows` x `cols`, row-major, into `out` (see
    /// [`Teammate::belief`]; all 0 while not tracked).
    pub fn belief_on(&self, rows: Range<usize>, cols: Range<usize>, out: &mut Vec<f32>) {
        self.belief.window_into(rows, cols, out);
    }

    /// The live belief's most likely cell and its probability, at any point of a tick (between
    /// `observe` and `contribute`, the previous tick's; see [`Belief::mode_unsettled`]).
    pub fn mode(&self) -> (Cell, f32) {
        self.belief.mode_unsettled()
    }

    /// Cells the live belief holds storage for (its frame; 0 while not tracked).
    pub fn stored_cells(&self) -> usize {
        self.belief.stored_cells()
    }

    /// Rows and columns (clipped to the grid) outside which [`Teammate::belief`] is exactly 0.
    pub fn support(&self) -> (Range<usize>, Range<usize>) {
        self.belief.support()
    }

    /// Where the teammate was last known exactly (its start, or the end of its last history).
    pub fn anchor(&self) -> Cell {
        self.anchor_cell
    }

    /// Records this tick's reading. The live belief advances in [`Teammate::contribute`], after
    /// the tick's histories: a teammate fixed this tick never needs the step (a fix replays only
    /// earlier readings and then collapses the belief), and the step's second pass (the scaling,
    /// added to the belief map) follows its first while the belief is still in cache.
    pub fn observe(&mut self, reading: Reading) {
        self.estimating = reading.estimation;
        if !self.tracked() {
            return;
        }
        self.unstepped = true;
        self.readings.push_back(reading);
    }

    /// Drops what no replay can need: a replay at tick `now` or later corrects only ticks at or
    /// after now - l, so a checkpoint older than that with a newer one also older is useless, and
    /// so are the readings up to the oldest checkpoint once it is older than that.
    fn forget(&mut self, now: u32) {
        let oldest_needed = now.saturating_sub(self.window);
        while self.checkpoints.len() >= 2 && self.checkpoints[1].0 < oldest_needed {
            self.spare.extend(self.checkpoints.pop_front().map(|(_, s)| s));
        }
        if let Some(&(c, _)) = self.checkpoints.front().filter(|(c, _)| *c < oldest_needed) {
            while self.readings.front().is_some_and(|r| r.tick <= c) {
                self.readings.pop_front();
            }
        }
        // Untracked since before the window: no tracked tick is left to correct.
        if self.untracked_since.is_some_and(|d| d <= oldest_needed) {
            self.readings = VecDeque::new();
            self.checkpoints = VecDeque::new();
            self.spare = Vec::new();
        }
    }

    /// Stops tracking at `tick`: this tick's reading is not applied, the belief's storage freed.
    fn stop_tracking(&mut self, tick: u32) {
        if self.readings.back().is_some_and(|r| r.tick == tick) {
            self.readings.pop_back();
        }
        self.belief = Belief::default();
        self.unstepped = false;
        self.untracked_since = Some(tick);
    }

    /// Advances the live belief with this tick's reading (unless a fix this tick replaced it) and
    /// adds its contribution for `tick` to the belief map's open slot. [`Teammate::belief`] is
    /// settled from here until the next `observe`. Returns true when the contribution is the
    /// unknown prior (not tracked, estimating), which the caller counts for the belief map
    /// ([`BeliefMap::set_unknown`]).
    pub fn contribute(
        &mut self,
        grid: Grid,
        sensor: &SensorModel,
        tick: u32,
        slot: &mut [f32],
        scratch: &mut Scratch,
    ) -> bool {
        if self.tracked() && self.forget_after > 0 && tick.saturating_sub(self.anchor_tick) > self.forget_after {
            self.stop_tracking(tick);
        }
        if !self.tracked() {
            self.forget(tick);
            return self.estimating;
        }
        if std::mem::take(&mut self.unstepped) {
            self.step(grid, sensor, tick, scratch);
        }
        if self.anchor_tick == tick {
            // Known exactly (tick 0, or fixed this tick): the filter still ran at tick 0.
            self.belief.settle();
            slot[grid.index(self.anchor_cell)] += 1.0;
        } else if self.estimating {
            self.belief.settle_into(slot);
        } else {
            self.belief.settle();
        }
        self.checkpoint(tick);
        false
    }

    /// The live filter step with the newest reading (of `tick`); its normalisation is left
    /// pending for `contribute`'s pass.
    fn step(&mut self, grid: Grid, sensor: &SensorModel, tick: u32, scratch: &mut Scratch) {
        if let Some(r) = self.readings.back().filter(|r| r.tick == tick) {
            apply(&mut self.belief, grid, sensor, r, scratch, true);
        }
    }

    /// Saves the (settled) live belief every `checkpoint_every` ticks since the anchor, then
    /// drops what no replay can need. Under bounded tracking no checkpoint is saved from
    /// `forget` ticks since the anchor on: the teammate is dropped at the next tick unless a
    /// history comes then, and that one replay starts from the previous checkpoint (or the
    /// anchor), at most `forget + 1` ticks. At a few hundred robots these last checkpoints,
    /// one per teammate, were a third of the memory.
    fn checkpoint(&mut self, tick: u32) {
        let since = tick.saturating_sub(self.anchor_tick);
        let dropped_next = self.forget_after > 0 && since >= self.forget_after;
        if since > 0 && since.is_multiple_of(self.checkpoint_every) && !dropped_next {
            let mut snap = self.spare.pop().unwrap_or_default();
            self.belief.save(&mut snap);
            self.checkpoints.push_back((tick, snap));
        }
        self.forget(tick);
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
        let window = self.window;
        if let Some(need) = self.readings.iter().map(|r| r.tick).find(|&t| corrects(map, window, first_tick, now, t)) {
            self.replay(grid, sensor, map, need, now, positions, scratch);
        }
        if let Some(since) = self.untracked_since.take() {
            for t in since.max(first_tick)..now {
                if corrects(map, window, first_tick, now, t) {
                    map.correct_unknown(t, positions[(t - first_tick) as usize]);
                }
            }
        }
        self.belief.collapse(grid, last);
        self.anchor_tick = now;
        self.anchor_cell = last;
        self.readings.clear();
        self.spare.extend(self.checkpoints.drain(..).map(|(_, s)| s));
        self.unstepped = false;
    }

    /// Recomputes the beliefs of ticks `need..now` from the newest checkpoint before `need` (or
    /// the anchor) and corrects the belief map with them.
    #[allow(clippy::too_many_arguments)]
    fn replay(
        &self,
        grid: Grid,
        sensor: &SensorModel,
        map: &mut BeliefMap,
        need: u32,
        now: u32,
        positions: &[Cell],
        scratch: &mut Scratch,
    ) {
        let first_tick = now + 1 - positions.len() as u32;
        let mut replay = std::mem::take(&mut scratch.replay);
        let start = self.checkpoints.iter().rposition(|(c, _)| *c < need);
        let from = match start {
            Some(i) => {
                let (c, snap) = &self.checkpoints[i];
                replay.restore(grid, snap);
                self.readings.partition_point(|r| r.tick <= *c)
            }
            // `forget` keeps every reading since the anchor until a checkpoint older than any
            // tick a replay corrects exists.
            None => {
                replay.collapse(grid, self.anchor_cell);
                0
            }
        };
        // The checkpoints after the start, met in tick order.
        let mut saved = self.checkpoints.range(start.map_or(0, |i| i + 1)..).peekable();
        for r in self.readings.range(from..) {
            if r.tick >= now {
                break;
            }
            while saved.next_if(|(c, _)| *c < r.tick).is_some() {}
            match saved.next_if(|(c, _)| *c == r.tick) {
                // The live belief after this very reading: what the step would give, bit for bit.
                Some((_, snap)) => replay.restore(grid, snap),
                // The normalisation is applied in `correct`'s pass (or by the next step).
                None => apply(&mut replay, grid, sensor, r, scratch, true),
            }
            if corrects(map, self.window, first_tick, now, r.tick) {
                let cell = positions[(r.tick - first_tick) as usize];
                map.correct(r.tick, r.estimation.then_some(&mut replay), cell);
            }
        }
        replay.settle();
        scratch.replay = replay;
    }
}

/// Whether a fix at `now` by a history starting at `first_tick` corrects tick `t`: a past tick the
/// history covers, still in the belief map's window of `window` ticks.
fn corrects(map: &BeliefMap, window: u32, first_tick: u32, now: u32, t: u32) -> bool {
    t < now && t >= first_tick && t + window >= now && map.in_window(t)
}

/// One reading's filter step; with `defer` the normalisation is left pending
/// ([`Belief::step_deferred`]).
fn apply(b: &mut Belief, grid: Grid, sensor: &SensorModel, r: &Reading, scratch: &mut Scratch, defer: bool) {
    if !r.estimation {
        return;
    }
    if sensor.walls.any() {
        if r.tick > 0 {
            b.action_update_walls(&sensor.walls, scratch);
        }
        b.sensor_update(grid, sensor, r.own, &r.detected, scratch);
    } else if defer {
        b.step_deferred(grid, sensor, r.tick > 0, r.own, &r.detected, scratch);
    } else {
        b.step(grid, sensor, r.tick > 0, r.own, &r.detected, scratch);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use marlas_shared::field::Field;
    use marlas_shared::grid::Disk;

    #[test]
    fn fix_replaces_filtered_ticks_with_truth() {
        let g = Grid::new(9, 9);
        let sensor = SensorModel {
            disk: Disk::new(1.0, g),
            false_positive: 0.001,
            false_negative: 0.05,
            walls: marlas_shared::Walls::none(Grid::new(9, 9)),
        };
        let mut s = Scratch::default();
        let prior = Field::new(9, 9, vec![1.0; 81]).unwrap();
        let mut map = BeliefMap::new(&prior, 10);
        let mut mate = Teammate::new(1, g, Cell::new(4, 4), 10);
        let me = Cell::new(0, 0);
        // Tick 0: the teammate is at its start, known exactly.
        mate.observe(Reading { tick: 0, own: me, detected: vec![], estimation: true });
        mate.contribute(g, &sensor, 0, map.open_tick(0), &mut s);
        map.close_tick(0);
        // Ticks 1..=3: out of sight, the belief spreads.
        for t in 1..=3 {
            mate.observe(Reading { tick: t, own: me, detected: vec![], estimation: true });
            mate.contribute(g, &sensor, t, map.open_tick(t), &mut s);
            map.close_tick(t);
        }
        // Measured 0.047 (3/64).
        assert!(mate.belief()[g.index(Cell::new(4, 4))] < 0.06);
        // Tick 4: the history arrives: (4,4) (4,5) (4,6) (4,7) (4,8).
        mate.observe(Reading { tick: 4, own: me, detected: vec![], estimation: true });
        let path: Vec<Cell> = (4..=8).map(|c| Cell::new(4, c)).collect();
        mate.fix(g, &sensor, &mut map, 4, &path, &mut s);
        mate.contribute(g, &sensor, 4, map.open_tick(4), &mut s);
        map.close_tick(4);
        map.recompute();
        // Every cell of the path is consumed in the belief; other cells are untouched.
        for c in 4..=8 {
            assert_eq!(map.fhat()[g.index(Cell::new(4, c))], 0.0);
        }
        for t in 1..=3u32 {
            let slot = map.team_of(t).unwrap();
            let total: f32 = slot.iter().sum();
            assert!((total - 1.0).abs() < 1e-4, "tick {t} sums to {total}");
            assert!((slot[g.index(Cell::new(4, 4 + t as u16))] - 1.0).abs() < 1e-4);
        }
        assert!((map.fhat()[g.index(Cell::new(3, 3))] - 1.0).abs() < 1e-4);
        assert_eq!(mate.belief()[g.index(Cell::new(4, 8))], 1.0);
    }

    #[test]
    fn an_untracked_teammate_is_the_unknown_prior_until_its_history_corrects_it() {
        let (g, l) = (Grid::new(9, 9), 6usize);
        let sensor = SensorModel {
            disk: Disk::new(1.0, g),
            false_positive: 0.001,
            false_negative: 0.05,
            walls: marlas_shared::Walls::none(g),
        };
        let mut s = Scratch::default();
        let mut map = BeliefMap::new(&Field::new(9, 9, vec![1.0; 81]).unwrap(), l);
        let mut mate = Teammate::new(1, g, Cell::new(4, 4), l).with_forget(3);
        let me = Cell::new(0, 0);
        let mut step = |mate: &mut Teammate, map: &mut BeliefMap, t: u32, fix: Option<&[Cell]>| {
            mate.observe(Reading { tick: t, own: me, detected: vec![], estimation: true });
            if let Some(path) = fix {
                mate.fix(g, &sensor, map, t, path, &mut s);
            }
            let unknown = mate.contribute(g, &sensor, t, map.open_tick(t), &mut s);
            map.set_unknown(t, u32::from(unknown));
            map.close_and_recompute(t);
            unknown
        };
        // Tracked at ticks 0-3 (3 ticks since the start), unknown from tick 4 on.
        for t in 0..=3 {
            assert!(!step(&mut mate, &mut map, t, None), "tick {t}");
            assert!(mate.tracked());
        }
        for t in 4..=6 {
            assert!(step(&mut mate, &mut map, t, None), "tick {t}");
            assert!(!mate.tracked() && mate.belief().is_empty());
            // One teammate spread uniformly: 1/81 on every cell, its mass 1.
            let team = map.team_at(t).unwrap();
            assert!(team.iter().all(|&v| (v - 1.0 / 81.0).abs() < 1e-9));
        }
        // The window (l = 6) holds ticks 1-6: three tracked beliefs and three unknown shares.
        let far = g.index(Cell::new(8, 8));
        assert!((map.fhat()[far] - (1.0 - 3.0 / 81.0)).abs() < 1e-6, "{}", map.fhat()[far]);
        // Tick 7: a history of 6 positions (ticks 2-7) along row 4 from (4,4).
        let path: Vec<Cell> = (4..=9).map(|c| Cell::new(4, c.min(8))).collect();
        assert!(!step(&mut mate, &mut map, 7, Some(&path)));
        assert!(mate.tracked());
        for t in 2..=6u32 {
            let team = map.team_of(t).unwrap();
            let total: f32 = team.iter().sum();
            assert!((total - 1.0).abs() < 1e-4, "tick {t} sums to {total}");
            assert!((team[g.index(path[(t - 2) as usize])] - 1.0).abs() < 1e-4, "tick {t}");
        }
        // No unknown share is left in the window: the far cell keeps its value.
        assert!((map.fhat()[far] - 1.0).abs() < 1e-4, "{}", map.fhat()[far]);
        assert_eq!(mate.belief()[g.index(Cell::new(4, 8))], 1.0);
    }

    /// A 30x30 flat prior with a window of `l` ticks, a sensing disk of radius 3 and the
    /// filter's scratch.
    fn flat_30(g: Grid, l: usize) -> (SensorModel, BeliefMap, Scratch) {
        let sensor = SensorModel {
            disk: Disk::new(3.0, g),
            false_positive: 0.001,
            false_negative: 0.05,
            walls: marlas_shared::Walls::none(g),
        };
        let prior = Field::new(30, 30, vec![1.0; 900]).unwrap();
        (sensor, BeliefMap::new(&prior, l), Scratch::default())
    }

    /// A long absence, then a history: the belief map after the fix, and the teammate's memory.
    fn absence_then_fix(checkpoint_every: u32) -> (Vec<f32>, Vec<Vec<f32>>, usize) {
        let (g, l) = (Grid::new(30, 30), 10usize);
        let (sensor, mut map, mut s) = flat_30(g, l);
        let mut mate = Teammate::new(1, g, Cell::new(15, 15), l).with_checkpoint_every(checkpoint_every);
        let mut kept = 0;
        for t in 0..=120u32 {
            // The observer sweeps a row; it sees the teammate now and then.
            let me = Cell::new(5, (t % 30) as u16);
            let detected = if t % 17 == 3 { vec![Cell::new(6, (t % 30) as u16)] } else { vec![] };
            let reading = Reading { tick: t, own: me, detected, estimation: t % 23 != 7 };
            mate.observe(reading);
            kept = kept.max(mate.readings.len() + mate.checkpoints.len());
            if t == 120 {
                let path: Vec<Cell> = (0..l as u16).map(|k| Cell::new(20, k)).collect();
                mate.fix(g, &sensor, &mut map, t, &path, &mut s);
            }
            mate.contribute(g, &sensor, t, map.open_tick(t), &mut s);
            map.close_tick(t);
            map.recompute();
        }
        let slots = (111..=120).map(|t| map.team_of(t).unwrap()).collect();
        (map.fhat().to_vec(), slots, kept)
    }

    #[test]
    fn checkpointed_replay_equals_the_full_replay_bit_for_bit() {
        let (fhat, slots, kept_all) = absence_then_fix(u32::MAX);
        for every in [1, 4, 5, 7] {
            let (f, s, kept) = absence_then_fix(every);
            assert_eq!(f, fhat, "checkpoints every {every}: belief map differs");
            assert_eq!(s, slots, "checkpoints every {every}: a corrected slot differs");
            assert!(kept < 40 && kept_all > 120, "memory: {kept} entries with checkpoints, {kept_all} without");
        }
    }

    /// Under bounded tracking (forget 8) a teammate seen from the start and fixed at tick
    /// `fix_at`: the belief map's slots after the fix, and the most checkpoints it held.
    fn forgetful_fix(checkpoint_every: u32, fix_at: u32) -> (Vec<Vec<f32>>, usize) {
        let (g, l, forget) = (Grid::new(30, 30), 10usize, 8u32);
        let (sensor, mut map, mut s) = flat_30(g, l);
        let mut mate =
            Teammate::new(1, g, Cell::new(15, 15), l).with_checkpoint_every(checkpoint_every).with_forget(forget);
        let mut most = 0;
        for t in 0..=fix_at {
            let me = Cell::new(5, (t % 30) as u16);
            let detected = if t % 5 == 3 { vec![Cell::new(6, (t % 30) as u16)] } else { vec![] };
            mate.observe(Reading { tick: t, own: me, detected, estimation: true });
            if t == fix_at {
                // One position: only tick fix_at is corrected, replayed from the newest
                // checkpoint before it.
                mate.fix(g, &sensor, &mut map, t, &[Cell::new(15, 12)], &mut s);
            }
            mate.contribute(g, &sensor, t, map.open_tick(t), &mut s);
            most = most.max(mate.checkpoints.len());
            map.close_tick(t);
        }
        assert!(mate.tracked(), "fixed at tick {fix_at}, within forget + 1");
        ((fix_at + 1 - l as u32..=fix_at).map(|t| map.team_of(t).unwrap()).collect(), most)
    }

    #[test]
    fn under_forget_the_last_checkpoint_is_not_saved_and_the_replay_is_the_same() {
        // A fix at forget + 1 (the last tick it can come) replays from the checkpoint at tick 4
        // or from the anchor, not from one at tick 8 = forget; the result is the full
        // replay's, bit for bit.
        let (full, none) = forgetful_fix(u32::MAX, 9);
        assert_eq!(none, 0);
        let (slots, most) = forgetful_fix(4, 9);
        assert_eq!(slots, full, "a corrected slot differs");
        assert_eq!(most, 1, "only the checkpoint at tick 4: none at tick 8 = forget");
        let (slots, most) = forgetful_fix(8, 9);
        assert_eq!((slots, most), (full, 0), "a checkpoint at forget is never saved");
    }

    #[test]
    fn the_checkpoint_interval_follows_the_memory_budget() {
        // 30x30, N = 5: checkpoints are cheap, every tick.
        assert_eq!(checkpoint_interval(50, 4, 900), 1);
        // 80x80, N = 20: 19 full-grid beliefs are 486 KB, so 8 sets fit 4 MiB: every 8 ticks.
        assert_eq!(checkpoint_interval(50, 19, 6400), 8);
        // 80x80, N = 40: 4 sets, every 17 ticks.
        assert_eq!(checkpoint_interval(50, 39, 6400), 17);
        // 180x180, N = 100: 3 sets whatever the budget, every l / 2 ticks.
        assert_eq!(checkpoint_interval(50, 99, 32_400), 25);
        assert_eq!(checkpoint_interval(1, 0, 1), 1);
        for (window, mates, cells) in [(50, 19, 6400), (50, 39, 6400), (7, 3, 100), (255, 99, 32_400)] {
            let every = checkpoint_interval(window, mates, cells) as usize;
            let kept = window.div_ceil(every) + 1;
            let bytes = kept * mates * cells * 4;
            assert!(bytes <= CHECKPOINT_BUDGET_BYTES || every == window.div_ceil(2), "{window} {mates} {cells}");
        }
    }
}
