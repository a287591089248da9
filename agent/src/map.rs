//! The belief reward map F_hat (paper section 3, "Spatial Feature Aggregation"), kept
//! incrementally.
//!
//! The paper writes F_hat_t = F_hat_{t-l} * [1 - sum_{k=t-l+1..t} sum_j x_hat_{j,k}]_+. We keep it
//! in sliding form: `committed` is the map with every step older than the window folded in, and
//! `window` the running sum of the per-tick teammate beliefs S_k for the last l ticks. Each tick
//! one step leaves the window (committed *= [1 - S_old]_+, window -= S_old) and one enters
//! (window += S_new), so a tick costs a few passes over the grid, never l of them. A history that
//! corrects tick k replaces its part of S_k and `window` in place. The robot's own visits, and
//! cells a teammate's history proves visited, are exact zeros. `docs/MODEL.md`, "Belief map".
//!
//! The open tick's S is a full grid (`current`); once closed it is kept in the ring as tiles
//! ([`Tiles`]): only the 16x16 blocks holding a non-zero, so the l slots cost what the teammates'
//! beliefs cover, not l grids.
//!
//! Teammates no longer tracked (`Rules::forget`) contribute the unknown prior, uniform over the
//! passable cells: each slot keeps their number, not their grids, and the passes add
//! `number / passable` on every passable cell. With none, every pass is the plain one.

use marlas_shared::field::Field;
use marlas_shared::{Cell, Grid, Walls};

use crate::filter::Belief;

/// The side of a tile of the ring's slots, in cells.
const TILE: usize = 16;
/// No tile stored.
const ABSENT: u32 = u32::MAX;

/// One closed tick's summed beliefs: the 16x16 tiles of the grid that hold a non-zero (the
/// others are 0), each stored as 256 values row-major (cells beyond the grid's edge unused).
#[derive(Debug, Clone, Default)]
struct Tiles {
    /// Per tile (row-major over the tiles): where its values start in `values`, in tiles.
    index: Vec<u32>,
    values: Vec<f32>,
}

impl Tiles {
    fn tiles_wide(grid: Grid) -> usize {
        grid.w.div_ceil(TILE)
    }

    /// Empties the slot, keeping its storage.
    fn clear(&mut self, grid: Grid) {
        let n = grid.h.div_ceil(TILE) * Self::tiles_wide(grid);
        self.index.clear();
        self.index.resize(n, ABSENT);
        self.values.clear();
    }

    /// The values of the tile holding cell (r, c), made (zero) if absent; and the cell's offset.
    fn tile_mut(&mut self, grid: Grid, r: usize, c: usize) -> (&mut [f32], usize) {
        let t = (r / TILE) * Self::tiles_wide(grid) + c / TILE;
        if self.index[t] == ABSENT {
            self.index[t] = (self.values.len() / (TILE * TILE)) as u32;
            self.values.resize(self.values.len() + TILE * TILE, 0.0);
        }
        let at = self.index[t] as usize * TILE * TILE;
        (&mut self.values[at..at + TILE * TILE], (r % TILE) * TILE + c % TILE)
    }

    /// Stores `full` (a full-grid slot): its tiles that hold a non-zero. The storage is sized
    /// to them exactly, not grown by doubling (at a few hundred robots the slack of l full-grid
    /// slots is gigabytes), and given back when it is over twice what the slot holds.
    fn store(&mut self, grid: Grid, full: &[f32]) {
        self.clear(grid);
        let tw = Self::tiles_wide(grid);
        let rows_of = |t: usize| (t / tw) * TILE..((t / tw + 1) * TILE).min(grid.h);
        let cols_of = |t: usize| (t % tw) * TILE..((t % tw + 1) * TILE).min(grid.w);
        let mut stored = 0;
        for (t, at) in self.index.iter_mut().enumerate() {
            let cols = cols_of(t);
            if rows_of(t).any(|r| full[r * grid.w + cols.start..r * grid.w + cols.end].iter().any(|&v| v != 0.0)) {
                *at = stored;
                stored += 1;
            }
        }
        let need = stored as usize * TILE * TILE;
        if self.values.capacity() > 2 * need {
            self.values = Vec::new();
        }
        self.values.reserve_exact(need);
        self.values.resize(need, 0.0);
        for (t, &at) in self.index.iter().enumerate() {
            if at == ABSENT {
                continue;
            }
            let (cols, tile) = (cols_of(t), &mut self.values[at as usize * TILE * TILE..][..TILE * TILE]);
            for r in rows_of(t) {
                let from = (r % TILE) * TILE;
                tile[from..from + cols.len()].copy_from_slice(&full[r * grid.w + cols.start..r * grid.w + cols.end]);
            }
        }
    }

    /// Calls `f(first grid index, values)` for each row piece of every stored tile, the pieces
    /// of a tile row-major.
    fn for_each_piece(&self, grid: Grid, mut f: impl FnMut(usize, &[f32])) {
        let tw = Self::tiles_wide(grid);
        for (t, &at) in self.index.iter().enumerate() {
            if at == ABSENT {
                continue;
            }
            let (tr, tc) = (t / tw, t % tw);
            let cols = tc * TILE..((tc + 1) * TILE).min(grid.w);
            let tile = &self.values[at as usize * TILE * TILE..(at as usize + 1) * TILE * TILE];
            for r in tr * TILE..((tr + 1) * TILE).min(grid.h) {
                let from = (r % TILE) * TILE;
                f(r * grid.w + cols.start, &tile[from..from + cols.len()]);
            }
        }
    }

    /// Calls `f(values, offset in the row)` for the pieces of row segment [k, k + n) of the grid
    /// (within one row), tile by tile from left to right, making absent tiles.
    fn segment_mut(&mut self, grid: Grid, k: usize, n: usize, mut f: impl FnMut(&mut [f32], usize)) {
        let (r, c0) = (k / grid.w, k % grid.w);
        let mut c = c0;
        while c < c0 + n {
            let end = ((c / TILE + 1) * TILE).min(c0 + n);
            let (tile, off) = self.tile_mut(grid, r, c);
            f(&mut tile[off..off + (end - c)], c - c0);
            c = end;
        }
    }

    /// The values of tile `t`, if stored.
    fn tile(&self, t: usize) -> Option<&[f32]> {
        let at = *self.index.get(t)?;
        (at != ABSENT).then(|| &self.values[at as usize * TILE * TILE..(at as usize + 1) * TILE * TILE])
    }

    /// Calls `f(grid index, value)` for every cell of the grid, tile by tile (0 where no tile
    /// is stored).
    fn for_each_cell(&self, grid: Grid, mut f: impl FnMut(usize, f32)) {
        let tw = Self::tiles_wide(grid);
        for tr in 0..grid.h.div_ceil(TILE) {
            for tc in 0..tw {
                let tile = self.tile(tr * tw + tc);
                let cols = tc * TILE..((tc + 1) * TILE).min(grid.w);
                for r in tr * TILE..((tr + 1) * TILE).min(grid.h) {
                    for (i, c) in cols.clone().enumerate() {
                        f(r * grid.w + c, tile.map_or(0.0, |t| t[(r % TILE) * TILE + i]));
                    }
                }
            }
        }
    }

    /// The slot as a full grid.
    fn dense(&self, grid: Grid) -> Vec<f32> {
        let mut out = vec![0.0; grid.cells()];
        self.for_each_cell(grid, |k, v| out[k] = v);
        out
    }
}

#[derive(Debug, Clone)]
pub struct BeliefMap {
    grid: Grid,
    committed: Vec<f32>,
    /// The open (or last closed) tick's summed beliefs, a full grid.
    current: Vec<f32>,
    /// The tick `current` holds.
    current_tick: Option<u32>,
    /// The closed ticks of the window, by tick modulo l.
    ring: Vec<Tiles>,
    ring_tick: Vec<Option<u32>>,
    window: Vec<f32>,
    known_visited: Vec<bool>,
    fhat: Vec<f32>,
    /// Per slot: teammates whose contribution at that tick is the unknown prior.
    unknown: Vec<f32>,
    /// Their sum over the window.
    unknown_window: f32,
    /// 1 / the number of passable cells: one unknown teammate's belief on a passable cell.
    unit: f32,
    /// 1 on passable cells, 0 on walls; empty when the prior has no walls.
    passable: Vec<f32>,
    /// The current tick's summed beliefs with the unknown teammates' share, when it has any.
    team_now: Vec<f32>,
    /// The current tick is closed (stored in the ring).
    closed: bool,
}

impl BeliefMap {
    pub fn new(prior: &Field, history_len: usize) -> Self {
        let grid = prior.grid();
        let n = grid.cells();
        let committed: Vec<f32> = prior.data().iter().map(|&v| v as f32).collect();
        let walls = Walls::of(prior);
        let open: Vec<f32> = if walls.any() {
            (0..n).map(|k| if walls.passable(grid.cell_of(k)) { 1.0 } else { 0.0 }).collect()
        } else {
            Vec::new()
        };
        let passable = if walls.any() { walls.passable_cells().len() } else { n };
        let mut empty = Tiles::default();
        empty.clear(grid);
        Self {
            grid,
            fhat: committed.clone(),
            committed,
            current: vec![0.0; n],
            current_tick: None,
            ring: vec![empty; history_len.max(1)],
            ring_tick: vec![None; history_len.max(1)],
            window: vec![0.0; n],
            known_visited: vec![false; n],
            unknown: vec![0.0; history_len.max(1)],
            unknown_window: 0.0,
            unit: 1.0 / passable.max(1) as f32,
            passable: open,
            team_now: Vec::new(),
            closed: false,
        }
    }

    /// One unknown teammate's share of cell `k`, times `count`.
    fn share(&self, count: f32, k: usize) -> f32 {
        let u = count * self.unit;
        if self.passable.is_empty() { u } else { u * self.passable[k] }
    }

    /// The current belief of the reward map, as of the last [`BeliefMap::recompute`].
    pub fn fhat(&self) -> &[f32] {
        &self.fhat
    }

    /// The summed teammate beliefs of the open or last closed tick `tick` (after
    /// [`BeliefMap::close_and_recompute`], the unknown teammates' share included); None for
    /// any other tick.
    pub fn team_at(&self, tick: u32) -> Option<&[f32]> {
        if self.current_tick != Some(tick) {
            return None;
        }
        let slot = tick as usize % self.ring.len();
        Some(if self.unknown[slot] > 0.0 && !self.team_now.is_empty() { &self.team_now } else { &self.current })
    }

    /// The summed teammate beliefs recorded for `tick` (unknown teammates not included), if it
    /// is still in the window: a copy, for tests and debugging.
    pub fn team_of(&self, tick: u32) -> Option<Vec<f32>> {
        if self.current_tick == Some(tick) && !self.closed {
            return Some(self.current.clone());
        }
        let slot = tick as usize % self.ring.len();
        (self.ring_tick[slot] == Some(tick)).then(|| self.ring[slot].dense(self.grid))
    }

    /// Teammates whose contribution at `tick` (the open slot) is the unknown prior.
    pub fn set_unknown(&mut self, tick: u32, count: u32) {
        let slot = tick as usize % self.ring.len();
        debug_assert_eq!(self.ring_tick[slot], Some(tick), "set_unknown on a slot not open");
        self.unknown[slot] = count as f32;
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
        let old_unknown = std::mem::take(&mut self.unknown[slot]);
        if self.ring_tick[slot].is_some() {
            self.fold(slot, old_unknown);
        }
        self.ring[slot].clear(self.grid);
        self.ring_tick[slot] = Some(tick);
        self.current.fill(0.0);
        self.current_tick = Some(tick);
        self.closed = false;
        self.team_now.clear();
        &mut self.current
    }

    /// The step of slot `slot` leaves the window: committed *= [1 - S]_+ and window -= S, on
    /// its stored tiles (elsewhere S is 0: committed * 1 and window - 0 are the same values),
    /// or on every cell when it holds unknown teammates.
    fn fold(&mut self, slot: usize, unknown: f32) {
        let (committed, window) = (&mut self.committed, &mut self.window);
        if unknown > 0.0 {
            self.unknown_window -= unknown;
            let (u, open) = (unknown * self.unit, &self.passable);
            self.ring[slot].for_each_cell(self.grid, |k, s| {
                let share = if open.is_empty() { u } else { u * open[k] };
                committed[k] *= (1.0 - (s + share)).max(0.0);
                window[k] -= s;
            });
            return;
        }
        self.ring[slot].for_each_piece(self.grid, |k, piece| {
            let n = piece.len();
            for ((c, w), &s) in committed[k..k + n].iter_mut().zip(&mut window[k..k + n]).zip(piece.iter()) {
                *c *= (1.0 - s).max(0.0);
                *w -= s;
            }
        });
    }

    /// Adds the filled slot of `tick` to the window sum (after [`BeliefMap::open_tick`]).
    pub fn close_tick(&mut self, tick: u32) {
        let slot = tick as usize % self.ring.len();
        self.unknown_window += self.unknown[slot];
        for (w, &s) in self.window.iter_mut().zip(&self.current) {
            *w += s;
        }
        self.close(slot);
    }

    /// [`BeliefMap::close_tick`] then [`BeliefMap::recompute`], in one pass (the same values).
    pub fn close_and_recompute(&mut self, tick: u32) {
        let slot = tick as usize % self.ring.len();
        self.unknown_window += self.unknown[slot];
        if self.unknown_window > 0.0 {
            for (w, &s) in self.window.iter_mut().zip(&self.current) {
                *w += s;
            }
            self.recompute();
        } else {
            let cells = self.fhat.iter_mut().zip(&self.committed).zip(self.window.iter_mut()).zip(&self.current);
            for (((f, &c), w), &s) in cells {
                *w += s;
                *f = c * (1.0 - *w).max(0.0);
            }
        }
        self.close(slot);
    }

    /// Stores the open tick in the ring and, when it holds unknown teammates, keeps it with
    /// their share for [`BeliefMap::team_at`].
    fn close(&mut self, slot: usize) {
        self.ring[slot].store(self.grid, &self.current);
        let count = self.unknown[slot];
        if count > 0.0 {
            let mut team = std::mem::take(&mut self.team_now);
            team.clear();
            team.extend(self.current.iter().enumerate().map(|(k, &s)| s + self.share(count, k)));
            self.team_now = team;
        }
        self.closed = true;
    }

    /// A history proved that a teammate whose belief at `tick` was `old` stood at `cell`.
    /// `old` may have its normalisation pending: it is settled here, in the same pass.
    pub fn correct(&mut self, tick: u32, old: Option<&mut Belief>, cell: Cell) {
        let slot = tick as usize % self.ring.len();
        if self.ring_tick[slot] != Some(tick) {
            return;
        }
        let (grid, tiles, window) = (self.grid, &mut self.ring[slot], &mut self.window);
        if let Some(old) = old {
            // Only the belief's support can be non-zero.
            old.settle_rows(|k, row| {
                tiles.segment_mut(grid, k, row.len(), |piece, from| {
                    let n = piece.len();
                    for ((v, w), &o) in
                        piece.iter_mut().zip(&mut window[k + from..k + from + n]).zip(&row[from..from + n])
                    {
                        *v -= o;
                        *w -= o;
                    }
                });
            });
        }
        self.add_one(slot, cell);
    }

    /// The true cell of a teammate enters slot `slot`.
    fn add_one(&mut self, slot: usize, cell: Cell) {
        let (r, c) = (usize::from(cell.row), usize::from(cell.col));
        let (tile, off) = self.ring[slot].tile_mut(self.grid, r, c);
        tile[off] += 1.0;
        self.window[self.grid.index(cell)] += 1.0;
    }

    /// A history proved that a teammate not tracked at `tick` stood at `cell`: one unknown
    /// teammate's share leaves the slot (when estimation was on then, it contributed one), the
    /// true cell enters it.
    pub fn correct_unknown(&mut self, tick: u32, cell: Cell) {
        let slot = tick as usize % self.ring.len();
        if self.ring_tick[slot] != Some(tick) {
            return;
        }
        if self.unknown[slot] >= 1.0 {
            self.unknown[slot] -= 1.0;
            self.unknown_window -= 1.0;
        }
        self.add_one(slot, cell);
    }

    /// A fresh prior (a changing field): rebuild from it, keeping every cell known visited at zero.
    pub fn set_prior(&mut self, prior: &Field) {
        for (k, c) in self.committed.iter_mut().enumerate() {
            *c = if self.known_visited[k] { 0.0 } else { prior.data()[k] as f32 };
        }
    }

    /// F_hat = committed * [1 - window]_+ (the window with the unknown teammates' share).
    pub fn recompute(&mut self) {
        if self.unknown_window > 0.0 {
            let (u, open) = (self.unknown_window * self.unit, &self.passable);
            for (k, ((f, &c), &w)) in self.fhat.iter_mut().zip(&self.committed).zip(&self.window).enumerate() {
                let share = if open.is_empty() { u } else { u * open[k] };
                *f = c * (1.0 - (w + share)).max(0.0);
            }
            return;
        }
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
    fn a_slot_holds_storage_for_its_tiles_only() {
        // 40x40 is 3x3 tiles. A full slot, then one tile's worth, then full again.
        let g = Grid::new(40, 40);
        let mut t = Tiles::default();
        t.store(g, &vec![0.5; g.cells()]);
        assert_eq!((t.values.len(), t.values.capacity()), (9 * TILE * TILE, 9 * TILE * TILE));
        let mut one = vec![0.0; g.cells()];
        one[g.index(Cell::new(20, 20))] = 1.0;
        t.store(g, &one);
        assert_eq!(t.values.len(), TILE * TILE);
        assert!(t.values.capacity() <= 2 * TILE * TILE, "given back: {}", t.values.capacity());
        assert_eq!(t.dense(g), one);
        t.store(g, &vec![0.5; g.cells()]);
        assert_eq!(t.values.capacity(), 9 * TILE * TILE);
        assert_eq!(t.dense(g), vec![0.5; g.cells()]);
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
        assert_eq!(m.team_of(0).unwrap(), vec![0.0, 0.0, 1.0]);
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
    fn unknown_teammates_spread_over_the_passable_cells() {
        // A 1x4 field whose last cell is nodata: one unknown teammate is 1/3 on each other cell.
        let prior = Field::with_nodata(1, 4, vec![1.0, 1.0, 1.0, 0.0], vec![false, false, false, true]).unwrap();
        let mut m = BeliefMap::new(&prior, 2);
        m.open_tick(0).copy_from_slice(&[0.5, 0.0, 0.0, 0.0]);
        m.set_unknown(0, 1);
        m.close_and_recompute(0);
        let third = 1.0f32 / 3.0;
        assert_eq!(m.team_at(0).unwrap(), &[0.5 + third, third, third, 0.0]);
        assert_eq!(m.fhat(), &[1.0 - (0.5 + third), 1.0 - third, 1.0 - third, 0.0]);
        // Tick 1: the history of that teammate says it stood on cell 2 at tick 0.
        m.open_tick(1).fill(0.0);
        m.correct_unknown(0, Cell::new(0, 2));
        m.close_and_recompute(1);
        assert_eq!(m.team_of(0).unwrap(), vec![0.5, 0.0, 1.0, 0.0]);
        assert_eq!(m.fhat(), &[0.5, 1.0, 0.0, 0.0]);
        // Tick 2: tick 0 leaves the window and is committed as corrected.
        m.open_tick(2).fill(0.0);
        m.set_unknown(2, 2);
        m.close_and_recompute(2);
        assert_eq!(m.fhat(), &[0.5 * (1.0 - 2.0 * third), 1.0 - 2.0 * third, 0.0, 0.0]);
    }

    #[test]
    fn the_ring_keeps_the_tiles_that_hold_values_and_equals_full_grids() {
        // 40x37: tiles cut at both edges. Slots filled on a few blocks, corrected later.
        let (h, w) = (40, 37);
        let prior = Field::new(h, w, (0..h * w).map(|k| (k % 7) as f64 * 0.1).collect()).unwrap();
        let mut m = BeliefMap::new(&prior, 4);
        let mut full: Vec<Vec<f32>> = Vec::new();
        for t in 0..9u32 {
            let slot = m.open_tick(t);
            for (k, v) in slot.iter_mut().enumerate() {
                let (r, c) = (k / w, k % w);
                if (r + t as usize) % 19 < 3 && c > 32 {
                    *v = 0.01 * (k % 13) as f32;
                }
            }
            full.push(slot.to_vec());
            m.close_and_recompute(t);
            // Rows 19k - t .. +3 at columns 33-36: in the last column of tiles, 3 tiles at most.
            let stored = m.ring[t as usize % 4].values.len() / (TILE * TILE);
            assert!(stored <= 3, "tick {t}: {stored} tiles");
            assert_eq!(m.team_of(t).unwrap(), full[t as usize], "tick {t}");
            if t >= 2 {
                let old = Belief::from_probabilities(Grid::new(h, w), full[t as usize - 1].clone());
                let cell = Cell::new(3, 4);
                m.correct(t - 1, Some(&mut old.clone()), cell);
                full[t as usize - 1] = vec![0.0; h * w];
                full[t as usize - 1][3 * w + 4] = 1.0;
                let got = m.team_of(t - 1).unwrap();
                assert!(got.iter().zip(&full[t as usize - 1]).all(|(a, b)| (a - b).abs() < 1e-6), "tick {t}");
            }
        }
        // The window holds ticks 5-8, corrected as above: F_hat as from full grids.
        m.recompute();
        let mut committed: Vec<f32> = prior.data().iter().map(|&v| v as f32).collect();
        for s in &full[..5] {
            for (c, &v) in committed.iter_mut().zip(s) {
                *c *= (1.0 - v).max(0.0);
            }
        }
        for (k, &f) in m.fhat().iter().enumerate() {
            let window: f32 = full[5..].iter().map(|s| s[k]).sum();
            let want = committed[k] * (1.0 - window).max(0.0);
            assert!((f - want).abs() < 1e-5, "cell {k}: {f} against {want}");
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
