//! The straightforward teammate filter, the reference the support-window filter (`super`) is
//! tested against: every cell of the grid,
//! every step, a normalisation after prediction and another after sensing.

use marlas_shared::{Cell, Grid};

use super::SensorModel;

/// Scratch space of the reference filter.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    rows: Vec<f32>,
    ratio: Vec<(usize, f32)>,
}

/// A belief over one teammate's cell: non-negative, summing to 1.
#[derive(Debug, Clone, PartialEq)]
pub struct Belief {
    pub p: Vec<f32>,
}

impl Belief {
    pub fn point(grid: Grid, cell: Cell) -> Self {
        let mut p = vec![0.0; grid.cells()];
        p[grid.index(cell)] = 1.0;
        Self { p }
    }

    pub fn collapse(&mut self, grid: Grid, cell: Cell) {
        self.p.fill(0.0);
        self.p[grid.index(cell)] = 1.0;
    }

    /// Random-walk prediction: one unobserved move to a uniformly random 8-connected neighbour.
    pub fn action_update(&mut self, grid: Grid, scratch: &mut Scratch) {
        let (h, w) = (grid.h, grid.w);
        let p = &mut self.p;
        if h * w == 1 {
            return;
        }
        // Column pass (along each row): each source sends 1 to c-1, c, c+1, clamped.
        let rows = &mut scratch.rows;
        rows.clear();
        rows.resize(h * w, 0.0);
        for r in 0..h {
            let src = &p[r * w..(r + 1) * w];
            let dst = &mut rows[r * w..(r + 1) * w];
            if w == 1 {
                dst[0] = 3.0 * src[0];
                continue;
            }
            dst[0] = 2.0 * src[0] + src[1];
            for c in 1..w - 1 {
                dst[c] = src[c - 1] + src[c] + src[c + 1];
            }
            dst[w - 1] = src[w - 2] + 2.0 * src[w - 1];
        }
        // Row pass on the result, then remove the stay term and divide by 8.
        let eighth = 1.0f32 / 8.0;
        for r in 0..h {
            let up = if r == 0 { 0 } else { r - 1 };
            let down = if r + 1 == h { h - 1 } else { r + 1 };
            // Mass from row r-1 moving down, from row r, and from row r+1 moving up; at an edge
            // the clamped row receives its own mass twice.
            for c in 0..w {
                let mut s = rows[r * w + c];
                s += if r == 0 { rows[c] } else { rows[up * w + c] };
                s += if r + 1 == h { rows[r * w + c] } else { rows[down * w + c] };
                p[r * w + c] = (s - p[r * w + c]) * eighth;
            }
        }
        // Rounding drifts the total by ~1e-7 per step; renormalise so beliefs stay distributions.
        normalise(p);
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
        let (disk, fp, fneg) = (&sensor.disk, sensor.false_positive, sensor.false_negative);
        let hit = ((1.0 - fneg) / fp.max(1e-12)) as f32;
        let miss = (fneg / (1.0 - fp)) as f32;
        let ratio = &mut scratch.ratio;
        ratio.clear();
        disk.for_each(grid, own, |k| ratio.push((k, miss)));
        for &cell in detected {
            if !grid.contains(i64::from(cell.row), i64::from(cell.col)) {
                continue;
            }
            let k = grid.index(cell);
            // Detections outside the disk cannot happen; ignore rather than trust them.
            if let Some(e) = ratio.iter_mut().find(|e| e.0 == k) {
                e.1 = hit;
            }
        }
        for &(k, m) in ratio.iter() {
            self.p[k] *= m;
        }
        let total: f32 = self.p.iter().sum();
        if total > 0.0 && total.is_finite() {
            let inv = 1.0 / total;
            self.p.iter_mut().for_each(|v| *v *= inv);
        } else {
            // Every cell ruled out (possible only with fn = 0): fall back to uniform ignorance.
            let u = 1.0 / self.p.len() as f32;
            self.p.fill(u);
        }
    }
}

fn normalise(p: &mut [f32]) {
    let total: f32 = p.iter().sum();
    if total > 0.0 {
        let inv = 1.0 / total;
        p.iter_mut().for_each(|v| *v *= inv);
    }
}
