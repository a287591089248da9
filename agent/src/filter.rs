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
//! **Cost follows knowledge.** A belief is stored on the full grid (so consumers read one
//! row-major slice) but carries its *support*, a bounding box of rows and columns outside which
//! every cell is exactly 0. A point belief has a 1x1 support; each prediction grows it by one cell
//! on every side (clipped to the grid), so a teammate last known t ticks ago costs (2t+1)^2 cells,
//! not h*w. Sensing never grows it. Every pass (prediction, normalisation, the belief map's sums)
//! runs on the support only. One filter step ([`Belief::step`]) normalises once, after sensing;
//! sums use 8 fixed lanes so they vectorise and stay deterministic. Compared with the reference
//! filter (`filter_reference.rs`, the previous implementation, kept for the tests) beliefs agree to
//! f32 rounding: the tests bound the L1 gap (see `docs/PERFORMANCE.md`).

use std::ops::Range;

pub use marlas_shared::grid::Disk;
use marlas_shared::{Action, Cell, Grid, Walls};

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

/// A rectangle of the grid: rows `r0..r1`, columns `c0..c1` (half-open).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct Window {
    r0: usize,
    r1: usize,
    c0: usize,
    c1: usize,
}

impl Window {
    fn cell(grid: Grid, cell: Cell) -> Self {
        let (r, c) = (usize::from(cell.row), usize::from(cell.col));
        debug_assert!(r < grid.h && c < grid.w);
        Self { r0: r, r1: r + 1, c0: c, c1: c + 1 }
    }

    fn full(grid: Grid) -> Self {
        Self { r0: 0, r1: grid.h, c0: 0, c1: grid.w }
    }

    /// Grown by `k` cells on every side, clipped to the grid.
    fn grown(self, grid: Grid, k: usize) -> Self {
        Self {
            r0: self.r0.saturating_sub(k),
            r1: (self.r1 + k).min(grid.h),
            c0: self.c0.saturating_sub(k),
            c1: (self.c1 + k).min(grid.w),
        }
    }

    fn cells(self) -> usize {
        (self.r1 - self.r0) * (self.c1 - self.c0)
    }
}

/// A belief over one teammate's cell: non-negative, summing to 1, zero outside its support.
#[derive(Debug, Clone, Default)]
pub struct Belief {
    p: Vec<f32>,
    w: usize,
    support: Window,
    /// A normalisation factor not yet applied to the support ([`Belief::step_deferred`]): the
    /// belief is `p * pending` until [`Belief::settle`] or [`Belief::settle_into`] applies it.
    pending: Option<f32>,
}

impl PartialEq for Belief {
    /// Equal as distributions (the support box is bookkeeping).
    fn eq(&self, other: &Self) -> bool {
        self.p == other.p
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
        Self { p, w: grid.w, support: s, pending: None }
    }

    /// The probabilities, one per cell, row-major over the whole grid.
    pub fn p(&self) -> &[f32] {
        debug_assert!(self.pending.is_none(), "reading an unnormalised belief");
        &self.p
    }

    /// The stored values and the factor they are still to be multiplied by (1 once settled):
    /// a reader between a deferred step and its settling computes `value * factor`, which is the
    /// settled value bit for bit.
    pub fn unsettled(&self) -> (&[f32], f32) {
        (&self.p, self.pending.unwrap_or(1.0))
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

    /// All mass on `cell`; reuses the storage, clearing only the old support.
    pub fn collapse(&mut self, grid: Grid, cell: Cell) {
        if self.p.len() != grid.cells() || self.w != grid.w {
            self.p = vec![0.0; grid.cells()];
            self.w = grid.w;
        } else {
            self.clear_support();
        }
        self.support = Window::cell(grid, cell);
        self.pending = None;
        self.p[grid.index(cell)] = 1.0;
    }

    fn clear_support(&mut self) {
        let (s, w) = (self.support, self.w);
        for r in s.r0..s.r1 {
            self.p[r * w + s.c0..r * w + s.c1].fill(0.0);
        }
    }

    /// Copies the support into `into` (reusing its allocation); the belief must be settled.
    pub fn save(&self, into: &mut Snapshot) {
        debug_assert!(self.pending.is_none(), "saving an unnormalised belief");
        let (s, w) = (self.support, self.w);
        into.support = s;
        into.values.clear();
        for r in s.r0..s.r1 {
            into.values.extend_from_slice(&self.p[r * w + s.c0..r * w + s.c1]);
        }
    }

    /// Becomes the belief `from` was saved from (on `grid`).
    pub fn restore(&mut self, grid: Grid, from: &Snapshot) {
        if self.p.len() != grid.cells() || self.w != grid.w {
            self.p = vec![0.0; grid.cells()];
            self.w = grid.w;
        } else {
            self.clear_support();
        }
        let (s, w) = (from.support, grid.w);
        let width = s.c1 - s.c0;
        for (i, r) in (s.r0..s.r1).enumerate() {
            self.p[r * w + s.c0..r * w + s.c1].copy_from_slice(&from.values[i * width..(i + 1) * width]);
        }
        self.support = s;
        self.pending = None;
    }

    /// Calls `f(first index, values)` for each row of the support.
    pub fn for_each_row(&self, mut f: impl FnMut(usize, &[f32])) {
        debug_assert!(self.pending.is_none(), "reading an unnormalised belief");
        let (s, w) = (self.support, self.w);
        for r in s.r0..s.r1 {
            let k = r * w + s.c0;
            f(k, &self.p[k..k + s.c1 - s.c0]);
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
            let (s, w) = (self.support, self.w);
            for r in s.r0..s.r1 {
                self.p[r * w + s.c0..r * w + s.c1].iter_mut().for_each(|v| *v *= inv);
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
            let row = &mut self.p[r * w + s.c0..r * w + s.c1];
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
        let out = &mut scratch.rows;
        out.clear();
        out.resize(grid.cells(), 0.0);
        for (k, &m) in self.p.iter().enumerate() {
            if m == 0.0 {
                continue;
            }
            let c = grid.cell_of(k);
            for a in Action::ALL {
                out[grid.index(walls.step(c, a))] += m * 0.125;
            }
        }
        self.p.copy_from_slice(out);
        // A move changes a cell by at most one row and one column.
        self.support = self.support.grown(grid, 1);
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
        let p = &mut self.p;
        let rows = &mut scratch.rows;
        if rows.len() < h * w {
            rows.resize(h * w, 0.0);
        }
        // Column pass (along each row) on the output columns: each source sends 1 to c-1, c,
        // c+1, clamped. Sources outside the support are 0.
        for r in read.r0..read.r1 {
            let src = &p[r * w..(r + 1) * w];
            let dst = &mut rows[r * w..(r + 1) * w];
            if w == 1 {
                dst[0] = 3.0 * src[0];
                continue;
            }
            if out.c0 == 0 {
                dst[0] = 2.0 * src[0] + src[1];
            }
            for c in out.c0.max(1)..out.c1.min(w - 1) {
                dst[c] = src[c - 1] + src[c] + src[c + 1];
            }
            if out.c1 == w {
                dst[w - 1] = src[w - 2] + 2.0 * src[w - 1];
            }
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
            let dst = &mut p[r * w + a..r * w + b];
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
    /// column pass runs one row ahead in a 3-row buffer, so the sweep stays in cache.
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
        // Detections in the disk, in the order `sense` applies them (saved value, then hit).
        saved.clear();
        for &cell in detected {
            if grid.contains(i64::from(cell.row), i64::from(cell.col)) && sensor.disk.covers(own, cell) {
                saved.push((grid.index(cell), 0.0));
            }
        }
        let eighth = 1.0f32 / 8.0;
        let mut acc = [0.0f32; 8];
        let p = &mut self.p;
        for r in read.r0..(out.r0 + 1).min(read.r1) {
            column_pass(&p[r * w..(r + 1) * w], &mut rows[(r % 3) * w..(r % 3 + 1) * w], out);
        }
        for r in out.r0..out.r1 {
            if r + 1 < read.r1 {
                let next = r + 1;
                column_pass(&p[next * w..(next + 1) * w], &mut rows[(next % 3) * w..(next % 3 + 1) * w], out);
            }
            let (up, down) = (r.saturating_sub(1), (r + 1).min(h - 1));
            let mid = &rows[(r % 3) * w + a..(r % 3) * w + b];
            let above = &rows[(up % 3) * w + a..(up % 3) * w + b];
            let below = &rows[(down % 3) * w + a..(down % 3) * w + b];
            let dst = &mut p[r * w + a..r * w + b];
            for (((d, &m), &u), &l) in dst.iter_mut().zip(mid).zip(above).zip(below) {
                *d = (m + u + l - *d) * eighth;
            }
            let in_row = (r * w + a)..(r * w + b);
            for (k, v) in saved.iter_mut().filter(|(k, _)| in_row.contains(k)) {
                *v = p[*k];
            }
            let span = spans[r - out.r0].clone();
            p[r * w + span.start..r * w + span.end].iter_mut().for_each(|v| *v *= miss);
            for &(k, v) in saved.iter().filter(|(k, _)| in_row.contains(k)) {
                p[k] = v * hit;
            }
            add_lanes(&mut acc, lane_offset(out, w, r), &p[r * w + a..r * w + b]);
        }
        self.support = out;
        combine(&acc)
    }

    /// Multiplies the cells of the disk around `own` by their likelihood ratios (unnormalised).
    fn sense(&mut self, grid: Grid, sensor: &SensorModel, own: Cell, detected: &[Cell], scratch: &mut Scratch) {
        let (hit, miss) = sensor.ratios();
        let saved = &mut scratch.saved;
        saved.clear();
        for &cell in detected {
            // Detections outside the disk cannot happen; ignore rather than trust them.
            if grid.contains(i64::from(cell.row), i64::from(cell.col)) && sensor.disk.covers(own, cell) {
                let k = grid.index(cell);
                saved.push((k, self.p[k]));
            }
        }
        let p = &mut self.p;
        sensor.disk.for_each(grid, own, |k| p[k] *= miss);
        for &(k, v) in saved.iter() {
            p[k] = v * hit;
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
            self.p.fill(1.0 / grid.cells() as f32);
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
            add_lanes(&mut acc, lane_offset(s, w, r), &self.p[r * w + s.c0..r * w + s.c1]);
        }
        combine(&acc)
    }
}

/// The lane of the first cell of row `r` of support `s` in [`Belief::sum`].
fn lane_offset(s: Window, w: usize, r: usize) -> usize {
    if s.c0 == 0 && s.c1 == w { ((r - s.r0) * w) % 8 } else { 0 }
}

/// Adds `xs` to the lanes, the first value to lane `first`, the next to the next lane, cyclically.
fn add_lanes(acc: &mut [f32; 8], first: usize, xs: &[f32]) {
    let head = ((8 - first) % 8).min(xs.len());
    for (a, &v) in acc[first..].iter_mut().zip(&xs[..head]) {
        *a += v;
    }
    let mut chunks = xs[head..].chunks_exact(8);
    for ch in &mut chunks {
        for (a, &v) in acc.iter_mut().zip(ch) {
            *a += v;
        }
    }
    for (a, &v) in acc.iter_mut().zip(chunks.remainder()) {
        *a += v;
    }
}

/// One row's column pass of the prediction on the output columns of `out`: each source sends
/// 1 to c-1, c and c+1, clamped (sources outside the support are 0).
fn column_pass(src: &[f32], dst: &mut [f32], out: Window) {
    let w = src.len();
    if w == 1 {
        dst[0] = 3.0 * src[0];
        return;
    }
    if out.c0 == 0 {
        dst[0] = 2.0 * src[0] + src[1];
    }
    for c in out.c0.max(1)..out.c1.min(w - 1) {
        dst[c] = src[c - 1] + src[c] + src[c + 1];
    }
    if out.c1 == w {
        dst[w - 1] = src[w - 2] + 2.0 * src[w - 1];
    }
}

fn combine(acc: &[f32; 8]) -> f32 {
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

#[cfg(test)]
#[path = "filter_reference.rs"]
pub(crate) mod reference;

#[cfg(test)]
#[path = "filter_tests.rs"]
mod tests;
