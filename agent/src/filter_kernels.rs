//! The filter's rectangles and the loops its passes share: frame indexing, the 8-lane sums and
//! the prediction's column pass (`crate::filter`); a belief read on a window of the grid.

use std::ops::Range;

use marlas_shared::{Cell, Grid};

/// A rectangle of the grid: rows `r0..r1`, columns `c0..c1` (half-open).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub(super) struct Window {
    pub(super) r0: usize,
    pub(super) r1: usize,
    pub(super) c0: usize,
    pub(super) c1: usize,
}

impl Window {
    pub(super) fn cell(grid: Grid, cell: Cell) -> Self {
        let (r, c) = (usize::from(cell.row), usize::from(cell.col));
        debug_assert!(r < grid.h && c < grid.w);
        Self { r0: r, r1: r + 1, c0: c, c1: c + 1 }
    }

    pub(super) fn full(grid: Grid) -> Self {
        Self { r0: 0, r1: grid.h, c0: 0, c1: grid.w }
    }

    /// Grown by `k` cells on every side, clipped to the grid.
    pub(super) fn grown(self, grid: Grid, k: usize) -> Self {
        Self {
            r0: self.r0.saturating_sub(k),
            r1: (self.r1 + k).min(grid.h),
            c0: self.c0.saturating_sub(k),
            c1: (self.c1 + k).min(grid.w),
        }
    }

    pub(super) fn cells(self) -> usize {
        (self.r1 - self.r0) * (self.c1 - self.c0)
    }
}

/// The index of cell (r, c) in the values of a belief stored on `frame`.
pub(super) fn frame_index(frame: Window, r: usize, c: usize) -> usize {
    (r - frame.r0) * (frame.c1 - frame.c0) + (c - frame.c0)
}
/// The lane of the first cell of row `r` of support `s` in [`Belief::sum`].
pub(super) fn lane_offset(s: Window, w: usize, r: usize) -> usize {
    if s.c0 == 0 && s.c1 == w { ((r - s.r0) * w) % 8 } else { 0 }
}

/// Adds `xs` to the lanes, the first value to lane `first`, the next to the next lane, cyclically.
pub(super) fn add_lanes(acc: &mut [f32; 8], first: usize, xs: &[f32]) {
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
/// 1 to c-1, c and c+1, clamped (sources outside the support are 0). `src` holds the row's
/// columns `c0..c0 + src.len()` (a frame holding `out` grown by one), `dst` the whole row of a
/// grid `w` wide.
pub(super) fn column_pass(src: &[f32], c0: usize, w: usize, dst: &mut [f32], out: Window) {
    if w == 1 {
        dst[0] = 3.0 * src[0];
        return;
    }
    if out.c0 == 0 {
        dst[0] = 2.0 * src[0] + src[1];
    }
    let (lo, hi) = (out.c0.max(1), out.c1.min(w - 1));
    if lo < hi {
        let left = &src[lo - 1 - c0..hi - 1 - c0];
        let mid = &src[lo - c0..hi - c0];
        let right = &src[lo + 1 - c0..hi + 1 - c0];
        for (((d, &l), &m), &r) in dst[lo..hi].iter_mut().zip(left).zip(mid).zip(right) {
            *d = l + m + r;
        }
    }
    if out.c1 == w {
        dst[w - 1] = src[w - 2 - c0] + 2.0 * src[w - 1 - c0];
    }
}

pub(super) fn combine(acc: &[f32; 8]) -> f32 {
    ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]))
}

impl super::Belief {
    /// The probabilities of the cells in `rows` x `cols`, row-major, into `out` (cleared first;
    /// 0 outside the frame): what [`super::Belief::p`] holds there, without the whole grid's copy.
    pub fn window_into(&self, rows: Range<usize>, cols: Range<usize>, out: &mut Vec<f32>) {
        debug_assert!(self.pending.is_none(), "reading an unnormalised belief");
        self.copy_window(rows, cols, out);
    }

    /// [`Self::window_into`] without the check that the belief is settled (the stored values).
    pub(super) fn copy_window(&self, rows: Range<usize>, cols: Range<usize>, out: &mut Vec<f32>) {
        out.clear();
        out.resize(rows.len() * cols.len(), 0.0);
        let f = self.frame;
        if self.p.len() != f.cells() {
            return;
        }
        let (c0, c1) = (cols.start.max(f.c0), cols.end.min(f.c1));
        for r in rows.start.max(f.r0)..rows.end.min(f.r1) {
            if c0 >= c1 {
                break;
            }
            let (k, to) = (self.at(r, c0), (r - rows.start) * cols.len() + (c0 - cols.start));
            out[to..to + (c1 - c0)].copy_from_slice(&self.p[k..k + (c1 - c0)]);
        }
    }
}
