//! The Bayes filter over one teammate's position (paper section 3, "Distributed Belief State
//! Estimate"): a random-walk action update and a noisy occupancy sensor update.
//!
//! The action update moves the belief to the 8 neighbouring cells with probability 1/8 each, under
//! the same clamping boundary rule as the world. Clamping acts on each axis separately, so the
//! 9-move kernel (the 8 moves plus staying) factors into a row pass and a column pass; the 8-move
//! update is that minus the stay term, divided by 8. Cost: about 7 additions per cell.
//!
//! The sensor update uses the per-cell likelihood ratio of the reading against "no teammate here":
//! a cell read as occupied scores (1 - fn) / fp, an empty cell inside the disk fn / (1 - fp), and
//! every cell outside the disk 1. See `docs/MODEL.md`, "Sensing".
//!
//! **Cost follows knowledge.** A belief carries its *support*, a bounding box of rows and
//! columns outside which every cell is exactly 0, and is stored on a *frame*, the support with a
//! margin (re-made larger as the support grows), so its memory follows the support too. A point belief has a 1x1 support; each prediction grows it by one cell
//! on every side (clipped to the grid), so a teammate last known t ticks ago costs (2t+1)^2 cells,
//! not h*w. Sensing never grows it. Every pass (prediction, normalisation, the belief map's sums)
//! runs on the support only. One filter step ([`Belief::step`]) normalises once, after sensing;
//! sums use 8 fixed lanes so they vectorise and stay deterministic. Compared with the reference
//! filter (`filter_reference.rs`, the previous implementation, kept for the tests) beliefs agree to
//! f32 rounding: the tests bound the L1 gap (see `docs/PERFORMANCE.md`).

use std::ops::Range;

pub use marlas_shared::grid::Disk;
use marlas_shared::{Action, Cell, Grid, Walls};

#[path = "filter_kernels.rs"]
mod kernels;
use kernels::{Window, add_lanes, column_pass, combine, frame_index, lane_offset};

/// The sensing disk, noise rates and walls every teammate filter shares.
#[derive(Debug, Clone)]
pub struct SensorModel {
    pub disk: Disk,
    pub false_positive: f64,
    pub false_negative: f64,
    /// The field's nodata cells: a teammate's random walk never enters them.
    pub walls: Walls,
}

impl SensorModel {
    /// The likelihood ratios (read occupied, read empty) of a cell inside the disk.
    fn ratios(&self) -> (f32, f32) {
        let (fp, fneg) = (self.false_positive, self.false_negative);
        (((1.0 - fneg) / fp.max(1e-12)) as f32, (fneg / (1.0 - fp)) as f32)
    }
}

/// Scratch space reused across updates so a step allocates nothing.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    rows: Vec<f32>,
    saved: Vec<(usize, f32)>,
    /// Per row of the new support, the disk's columns on it (empty when it misses the row).
    spans: Vec<Range<usize>>,
    /// The belief a replay runs on (`crate::teammates`), kept to reuse its grid.
    pub(crate) replay: Belief,
}

/// A belief over one teammate's cell: non-negative, summing to 1, zero outside its support.
///
/// Stored on a *frame*, a rectangle of the grid that holds the support with a margin, so a
/// belief costs memory for the cells it covers, not for the grid. Cells of the frame outside the
/// support are exactly 0, and so is every cell outside the frame.
#[derive(Debug, Clone, Default)]
pub struct Belief {
    /// The frame's values, row-major, as wide as the frame.
    p: Vec<f32>,
    /// The grid's height and width.
    h: usize,
    w: usize,
    frame: Window,
    support: Window,
    /// A normalisation factor not yet applied to the support ([`Belief::step_deferred`]): the
    /// belief is `p * pending` until [`Belief::settle`] or [`Belief::settle_into`] applies it.
    pending: Option<f32>,
}

/// Cells a new frame extends beyond what it must hold, on every side: a spreading belief is
/// moved to a larger frame every few predictions, not every one.
const FRAME_MARGIN: usize = 8;

impl PartialEq for Belief {
    /// Equal as distributions (the support box and the frame are bookkeeping).
    fn eq(&self, other: &Self) -> bool {
        (self.h, self.w) == (other.h, other.w) && self.dense() == other.dense()
    }
}

/// A compact copy of a belief: its support box and the values inside it.
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    support: Window,
    values: Vec<f32>,
}

impl Belief {
    pub fn point(grid: Grid, cell: Cell) -> Self {
        let mut b = Self::default();
        b.collapse(grid, cell);
        b
    }

    /// A belief from full-grid probabilities (the support is the bounding box of the non-zeros).
    pub fn from_probabilities(grid: Grid, p: Vec<f32>) -> Self {
        assert_eq!(p.len(), grid.cells(), "one probability per cell");
        let mut s = Window { r0: grid.h, r1: 0, c0: grid.w, c1: 0 };
        for (k, _) in p.iter().enumerate().filter(|(_, v)| **v != 0.0) {
            let (r, c) = (k / grid.w, k % grid.w);
            s = Window { r0: s.r0.min(r), r1: s.r1.max(r + 1), c0: s.c0.min(c), c1: s.c1.max(c + 1) };
        }
        if s.r0 >= s.r1 {
            s = Window::default();
        }
        Self { p, h: grid.h, w: grid.w, frame: Window::full(grid), support: s, pending: None }
    }

    /// The index in `p` of cell (r, c), which the frame holds.
    fn at(&self, r: usize, c: usize) -> usize {
        frame_index(self.frame, r, c)
    }

    /// The index in `p` of the grid's cell index `k`, when the frame holds it.
    fn local(&self, k: usize) -> Option<usize> {
        let (r, c) = (k / self.w, k % self.w);
        let f = self.frame;
        (r >= f.r0 && r < f.r1 && c >= f.c0 && c < f.c1).then(|| self.at(r, c))
    }

    /// Row `r` of the support, as a range of `p`.
    fn row(&self, r: usize) -> Range<usize> {
        let k = self.at(r, self.support.c0);
        k..k + (self.support.c1 - self.support.c0)
    }

    /// The probabilities, row-major over the whole grid (a copy; empty for a belief never set).
    pub fn p(&self) -> Vec<f32> {
        debug_assert!(self.pending.is_none(), "reading an unnormalised belief");
        self.dense()
    }

    fn dense(&self) -> Vec<f32> {
        let mut out = Vec::new();
        self.copy_window(0..self.h, 0..self.w, &mut out);
        out
    }

    /// The most likely cell and its probability at any point of a tick: the first (row-major)
    /// of the support's largest values, its pending normalisation applied (the settled value bit
    /// for bit); the support's first cell with 0 when nothing in it is positive.
    pub fn mode_unsettled(&self) -> (Cell, f32) {
        let s = self.support;
        let scale = self.pending.unwrap_or(1.0);
        let mut best = (Cell::new(s.r0 as u16, s.c0 as u16), 0.0f32);
        for r in s.r0..s.r1 {
            for (i, &v) in self.p[self.row(r)].iter().enumerate() {
                if v * scale > best.1 {
                    best = (Cell::new(r as u16, (s.c0 + i) as u16), v * scale);
                }
            }
        }
        best
    }

    /// Rows and columns (clipped to the grid) outside which the belief is exactly 0.
    pub fn support(&self) -> (Range<usize>, Range<usize>) {
        let s = self.support;
        (s.r0..s.r1, s.c0..s.c1)
    }

    /// Cells in the support box.
    pub fn support_cells(&self) -> usize {
        self.support.cells()
    }

    /// Cells the belief holds storage for.
    pub fn stored_cells(&self) -> usize {
        self.p.len()
    }

    /// Makes the frame hold `need` (which holds the support), moving the belief to a new frame
    /// with a margin when it does not.
    fn reserve(&mut self, grid: Grid, need: Window) {
        let f = self.frame;
        let holds = f.r0 <= need.r0 && f.r1 >= need.r1 && f.c0 <= need.c0 && f.c1 >= need.c1;
        if holds && (self.h, self.w) == (grid.h, grid.w) && self.p.len() == f.cells() {
            return;
        }
        let frame = need.grown(grid, FRAME_MARGIN);
        let mut p = vec![0.0; frame.cells()];
        if (self.h, self.w) == (grid.h, grid.w) && self.p.len() == f.cells() {
            let s = self.support;
            for r in s.r0..s.r1 {
                let to = frame_index(frame, r, s.c0);
                p[to..to + (s.c1 - s.c0)].copy_from_slice(&self.p[self.row(r)]);
            }
        }
        self.p = p;
        self.frame = frame;
        (self.h, self.w) = (grid.h, grid.w);
    }

    /// All mass on `cell`; reuses the storage when the frame holds the cell, clearing only the
    /// old support.
    pub fn collapse(&mut self, grid: Grid, cell: Cell) {
        let at = Window::cell(grid, cell);
        let f = self.frame;
        let holds = f.r0 <= at.r0 && f.r1 >= at.r1 && f.c0 <= at.c0 && f.c1 >= at.c1;
        if holds && (self.h, self.w) == (grid.h, grid.w) && self.p.len() == f.cells() {
            self.clear_support();
        } else {
            self.support = Window::default();
            self.p = Vec::new();
            self.reserve(grid, at);
        }
        self.support = at;
        self.pending = None;
        let k = self.at(at.r0, at.c0);
        self.p[k] = 1.0;
    }

    fn clear_support(&mut self) {
        for r in self.support.r0..self.support.r1 {
            let range = self.row(r);
            self.p[range].fill(0.0);
        }
    }

    /// Copies the support into `into` (reusing its allocation); the belief must be settled.
    pub fn save(&self, into: &mut Snapshot) {
        debug_assert!(self.pending.is_none(), "saving an unnormalised belief");
        let s = self.support;
        into.support = s;
        into.values.clear();
        for r in s.r0..s.r1 {
            into.values.extend_from_slice(&self.p[self.row(r)]);
        }
    }

    /// Becomes the belief `from` was saved from (on `grid`).
    pub fn restore(&mut self, grid: Grid, from: &Snapshot) {
        if (self.h, self.w) == (grid.h, grid.w) && self.p.len() == self.frame.cells() {
            self.clear_support();
        } else {
            self.p = Vec::new();
        }
        self.support = Window::default();
        let s = from.support;
        if s.cells() == 0 {
            self.reserve(grid, Window::default());
        } else {
            self.reserve(grid, s);
        }
        let width = s.c1 - s.c0;
        for (i, r) in (s.r0..s.r1).enumerate() {
            let k = self.at(r, s.c0);
            self.p[k..k + width].copy_from_slice(&from.values[i * width..(i + 1) * width]);
        }
        self.support = s;
        self.pending = None;
    }

    /// Calls `f(first index, values)` for each row of the support (indices of the grid).
    pub fn for_each_row(&self, mut f: impl FnMut(usize, &[f32])) {
        debug_assert!(self.pending.is_none(), "reading an unnormalised belief");
        let (s, w) = (self.support, self.w);
        for r in s.r0..s.r1 {
            f(r * w + s.c0, &self.p[self.row(r)]);
        }
    }

    /// Adds the belief to `slot` (a full-grid map), touching only the support.
    pub fn add_to(&self, slot: &mut [f32]) {
        self.for_each_row(|k, row| {
            for (s, &v) in slot[k..k + row.len()].iter_mut().zip(row) {
                *s += v;
            }
        });
    }

    /// One tick of the filter: the random-walk prediction (skipped at tick 0, `predict` false),
    /// then the sensor update, then one normalisation.
    pub fn step(
        &mut self,
        grid: Grid,
        sensor: &SensorModel,
        predict: bool,
        own: Cell,
        detected: &[Cell],
        scratch: &mut Scratch,
    ) {
        self.step_deferred(grid, sensor, predict, own, detected, scratch);
        self.settle();
    }

    /// [`Belief::step`] with the last pass, scaling by 1/sum, left pending: whoever reads the
    /// belief next applies it in its own pass ([`Belief::settle_into`] adds the belief to the
    /// belief map's slot while scaling it). The values, once settled, are those of `step` bit
    /// for bit: the same operations in the same order, fewer sweeps over memory.
    pub fn step_deferred(
        &mut self,
        grid: Grid,
        sensor: &SensorModel,
        predict: bool,
        own: Cell,
        detected: &[Cell],
        scratch: &mut Scratch,
    ) {
        self.settle();
        let total = if predict && grid.cells() > 1 && self.support.cells() > 0 {
            self.reserve(grid, self.support.grown(grid, 2));
            self.predict_and_sense(grid, sensor, own, detected, scratch)
        } else {
            self.sense(grid, sensor, own, detected, scratch);
            self.sum()
        };
        self.set_total(grid, total);
    }

    /// Applies a pending normalisation.
    pub fn settle(&mut self) {
        if let Some(inv) = self.pending.take() {
            for r in self.support.r0..self.support.r1 {
                let range = self.row(r);
                self.p[range].iter_mut().for_each(|v| *v *= inv);
            }
        }
    }

    /// Settles the belief and adds it to `slot` (a full-grid map) in one pass over the support.
    pub fn settle_into(&mut self, slot: &mut [f32]) {
        self.settle_rows(|k, row| {
            for (o, &v) in slot[k..k + row.len()].iter_mut().zip(row) {
                *o += v;
            }
        });
    }

    /// Settles the belief row by row, calling `f(first index, values)` on each settled row of
    /// the support while it is still in cache ([`Belief::for_each_row`] after [`Belief::settle`]).
    pub fn settle_rows(&mut self, mut f: impl FnMut(usize, &[f32])) {
        let inv = self.pending.take();
        let (s, w) = (self.support, self.w);
        for r in s.r0..s.r1 {
            let range = self.row(r);
            let row = &mut self.p[range];
            if let Some(inv) = inv {
                row.iter_mut().for_each(|v| *v *= inv);
            }
            f(r * w + s.c0, row);
        }
    }

    /// Random-walk prediction: one unobserved move to a uniformly random 8-connected neighbour.
    pub fn action_update(&mut self, grid: Grid, scratch: &mut Scratch) {
        self.predict(grid, scratch);
        self.normalise(grid);
    }

    /// Random-walk prediction on a grid with walls: each of the 8 moves, with probability 1/8,
    /// under the world's rule (a move reaching a wall stays in place, `Walls::step`). Direct
    /// 8-point form (the walls break the separable passes); about 8 additions per cell.
    pub fn action_update_walls(&mut self, walls: &Walls, scratch: &mut Scratch) {
        let grid = walls.grid();
        if self.support.cells() > 0 {
            // A move changes a cell by at most one row and one column.
            let out = self.support.grown(grid, 1);
            self.reserve(grid, out);
            let f = self.frame;
            let buf = &mut scratch.rows;
            buf.clear();
            buf.resize(self.p.len(), 0.0);
            let s = self.support;
            for r in s.r0..s.r1 {
                for c in s.c0..s.c1 {
                    let m = self.p[self.at(r, c)];
                    if m == 0.0 {
                        continue;
                    }
                    let from = Cell::new(r as u16, c as u16);
                    for a in Action::ALL {
                        let to = walls.step(from, a);
                        buf[frame_index(f, usize::from(to.row), usize::from(to.col))] += m * 0.125;
                    }
                }
            }
            self.p.copy_from_slice(buf);
            self.support = out;
        }
        self.normalise(grid);
    }

    /// Bayes sensor update with the cells read as occupied inside the disk around `own`.
    pub fn sensor_update(
        &mut self,
        grid: Grid,
        sensor: &SensorModel,
        own: Cell,
        detected: &[Cell],
        scratch: &mut Scratch,
    ) {
        self.sense(grid, sensor, own, detected, scratch);
        self.normalise(grid);
    }

    /// The prediction without normalisation (it preserves mass up to rounding).
    fn predict(&mut self, grid: Grid, scratch: &mut Scratch) {
        let (h, w) = (grid.h, grid.w);
        if h * w == 1 || self.support.cells() == 0 {
            return;
        }
        let out = self.support.grown(grid, 1);
        // The column pass reads one row above and below every output row.
        let read = out.grown(grid, 1);
        self.reserve(grid, read);
        let f = self.frame;
        let rows = &mut scratch.rows;
        if rows.len() < h * w {
            rows.resize(h * w, 0.0);
        }
        // Column pass (along each row) on the output columns: each source sends 1 to c-1, c,
        // c+1, clamped. Sources outside the support are 0.
        for r in read.r0..read.r1 {
            let k = frame_index(f, r, f.c0);
            column_pass(&self.p[k..k + (f.c1 - f.c0)], f.c0, w, &mut rows[r * w..(r + 1) * w], out);
        }
        // Row pass: mass from row r-1 moving down, from row r, and from row r+1 moving up; at an
        // edge the clamped row receives its own mass twice. Then remove the stay term, divide by 8.
        let eighth = 1.0f32 / 8.0;
        let (a, b) = (out.c0, out.c1);
        for r in out.r0..out.r1 {
            let (up, down) = (r.saturating_sub(1), (r + 1).min(h - 1));
            let mid = &rows[r * w + a..r * w + b];
            let above = &rows[up * w + a..up * w + b];
            let below = &rows[down * w + a..down * w + b];
            let k = frame_index(f, r, a);
            let dst = &mut self.p[k..k + (b - a)];
            for (((d, &m), &u), &l) in dst.iter_mut().zip(mid).zip(above).zip(below) {
                *d = (m + u + l - *d) * eighth;
            }
        }
        self.support = out;
    }

    /// The prediction and then the sensor update, in one sweep down the rows of the new support,
    /// returning the sum of the result as [`Belief::sum`] computes it. Each cell gets exactly
    /// the operations of `predict`, then `sense`, then `sum`, in the same order, so the result
    /// is bit for bit theirs (test `fused_step_equals_the_separate_passes_bit_for_bit`); the
    /// column pass runs one row ahead in a 3-row buffer, so the sweep stays in cache. The frame
    /// must hold the support grown by 2.
    fn predict_and_sense(
        &mut self,
        grid: Grid,
        sensor: &SensorModel,
        own: Cell,
        detected: &[Cell],
        scratch: &mut Scratch,
    ) -> f32 {
        let (h, w) = (grid.h, grid.w);
        let out = self.support.grown(grid, 1);
        let read = out.grown(grid, 1);
        let (a, b) = (out.c0, out.c1);
        let f = self.frame;
        let fw = f.c1 - f.c0;
        let (hit, miss) = sensor.ratios();
        let Scratch { rows, saved, spans, .. } = scratch;
        rows.resize(3 * w, 0.0);
        spans.clear();
        spans.resize(out.r1 - out.r0, 0..0);
        sensor.disk.for_each_span(grid, own, |r, from, to| {
            if (out.r0..out.r1).contains(&r) {
                spans[r - out.r0] = from.max(a)..(to + 1).min(b).max(from.max(a));
            }
        });
        // Detections in the disk, in the order `sense` applies them (saved value, then hit), by
        // grid index.
        saved.clear();
        for &cell in detected {
            if grid.contains(i64::from(cell.row), i64::from(cell.col)) && sensor.disk.covers(own, cell) {
                saved.push((grid.index(cell), 0.0));
            }
        }
        let eighth = 1.0f32 / 8.0;
        let mut acc = [0.0f32; 8];
        let p = &mut self.p;
        let src = |r: usize| -> Range<usize> {
            let k = frame_index(f, r, f.c0);
            k..k + fw
        };
        for r in read.r0..(out.r0 + 1).min(read.r1) {
            column_pass(&p[src(r)], f.c0, w, &mut rows[(r % 3) * w..(r % 3 + 1) * w], out);
        }
        for r in out.r0..out.r1 {
            if r + 1 < read.r1 {
                let next = r + 1;
                column_pass(&p[src(next)], f.c0, w, &mut rows[(next % 3) * w..(next % 3 + 1) * w], out);
            }
            let (up, down) = (r.saturating_sub(1), (r + 1).min(h - 1));
            let mid = &rows[(r % 3) * w + a..(r % 3) * w + b];
            let above = &rows[(up % 3) * w + a..(up % 3) * w + b];
            let below = &rows[(down % 3) * w + a..(down % 3) * w + b];
            let base = frame_index(f, r, a);
            let dst = &mut p[base..base + (b - a)];
            for (((d, &m), &u), &l) in dst.iter_mut().zip(mid).zip(above).zip(below) {
                *d = (m + u + l - *d) * eighth;
            }
            let in_row = (r * w + a)..(r * w + b);
            for (k, v) in saved.iter_mut().filter(|(k, _)| in_row.contains(k)) {
                *v = p[base + (*k - in_row.start)];
            }
            let span = spans[r - out.r0].clone();
            if !span.is_empty() {
                p[base + (span.start - a)..base + (span.end - a)].iter_mut().for_each(|v| *v *= miss);
            }
            for &(k, v) in saved.iter().filter(|(k, _)| in_row.contains(k)) {
                p[base + (k - in_row.start)] = v * hit;
            }
            add_lanes(&mut acc, lane_offset(out, w, r), &p[base..base + (b - a)]);
        }
        self.support = out;
        combine(&acc)
    }

    /// Multiplies the cells of the disk around `own` by their likelihood ratios (unnormalised).
    /// Cells outside the frame are 0 and stay so.
    fn sense(&mut self, grid: Grid, sensor: &SensorModel, own: Cell, detected: &[Cell], scratch: &mut Scratch) {
        let (hit, miss) = sensor.ratios();
        let saved = &mut scratch.saved;
        saved.clear();
        for &cell in detected {
            // Detections outside the disk cannot happen; ignore rather than trust them.
            if grid.contains(i64::from(cell.row), i64::from(cell.col))
                && sensor.disk.covers(own, cell)
                && let Some(i) = self.local(grid.index(cell))
            {
                saved.push((i, self.p[i]));
            }
        }
        let f = self.frame;
        let p = &mut self.p;
        sensor.disk.for_each_span(grid, own, |r, from, to| {
            let (c0, c1) = (from.max(f.c0), (to + 1).min(f.c1));
            if r >= f.r0 && r < f.r1 && c0 < c1 {
                let k = frame_index(f, r, c0);
                p[k..k + (c1 - c0)].iter_mut().for_each(|v| *v *= miss);
            }
        });
        for &(i, v) in saved.iter() {
            p[i] = v * hit;
        }
    }

    /// Scales the support to sum to 1; all mass ruled out (possible only with fn = 0) falls back
    /// to uniform ignorance over the grid.
    fn normalise(&mut self, grid: Grid) {
        self.settle();
        let total = self.sum();
        self.set_total(grid, total);
        self.settle();
    }

    /// Leaves the scaling by 1/`total` pending, or falls back to uniform ignorance.
    fn set_total(&mut self, grid: Grid, total: f32) {
        if total > 0.0 && total.is_finite() {
            self.pending = Some(1.0 / total);
        } else {
            self.p = vec![1.0 / grid.cells() as f32; grid.cells()];
            (self.h, self.w) = (grid.h, grid.w);
            self.frame = Window::full(grid);
            self.support = Window::full(grid);
            self.pending = None;
        }
    }

    /// The sum over the support, in 8 fixed lanes (vectorises; the same on every machine): in
    /// a support as wide as the grid, cell k of the support's rows goes to lane k % 8, else
    /// cell c of each row to lane (c - c0) % 8; each lane adds its cells in row-major order.
    fn sum(&self) -> f32 {
        let mut acc = [0.0f32; 8];
        let (s, w) = (self.support, self.w);
        for r in s.r0..s.r1 {
            add_lanes(&mut acc, lane_offset(s, w, r), &self.p[self.row(r)]);
        }
        combine(&acc)
    }
}

#[cfg(test)]
#[path = "filter_reference.rs"]
pub(crate) mod reference;

#[cfg(test)]
#[path = "filter_tests.rs"]
mod tests;
