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

pub use marlas_shared::grid::Disk;
use marlas_shared::{Cell, Grid};

/// The sensing disk and noise rates every teammate filter shares.
#[derive(Debug, Clone)]
pub struct SensorModel {
    pub disk: Disk,
    pub false_positive: f64,
    pub false_negative: f64,
}

/// Scratch space reused across updates so a step allocates nothing.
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
            // Detections outside the disk cannot happen; ignore rather than trust them. The disk's
            // cells come in row-major order, so the ratio list is sorted by cell index.
            if let Ok(at) = ratio.binary_search_by_key(&k, |e| e.0) {
                ratio[at].1 = hit;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn sum(b: &Belief) -> f32 {
        b.p.iter().sum()
    }

    #[test]
    fn interior_point_spreads_to_eight_neighbours() {
        let g = Grid::new(5, 5);
        let mut b = Belief::point(g, Cell::new(2, 2));
        b.action_update(g, &mut Scratch::default());
        for r in 0..5 {
            for c in 0..5 {
                let v = b.p[r * 5 + c];
                let expect = if (r, c) != (2, 2) && (r as i32 - 2).abs() <= 1 && (c as i32 - 2).abs() <= 1 {
                    0.125
                } else {
                    0.0
                };
                assert!((v - expect).abs() < 1e-6, "cell ({r},{c}) = {v}");
            }
        }
    }

    #[test]
    fn corner_point_follows_the_clamp_rule() {
        // From (0,0): N, NW, W stay; NE->(0,1); E->(0,1); SE->(1,1); S->(1,0); SW->(1,0).
        let g = Grid::new(3, 3);
        let mut b = Belief::point(g, Cell::new(0, 0));
        b.action_update(g, &mut Scratch::default());
        let expect = [3.0, 2.0, 0.0, 2.0, 1.0, 0.0, 0.0, 0.0, 0.0].map(|x: f32| x / 8.0);
        for (k, (&got, &want)) in b.p.iter().zip(&expect).enumerate() {
            assert!((got - want).abs() < 1e-6, "index {k}: {got} vs {want}");
        }
        // Matches moving the point with Grid::step for every action.
        let mut direct = [0.0f32; 9];
        for a in marlas_shared::Action::ALL {
            direct[g.index(g.step(Cell::new(0, 0), a))] += 0.125;
        }
        assert_eq!(direct.map(|x| (x * 8.0) as i32), expect.map(|x| (x * 8.0).round() as i32));
    }

    #[test]
    fn stays_normalised_over_many_steps() {
        let g = Grid::new(7, 4);
        let mut b = Belief::point(g, Cell::new(6, 3));
        let mut s = Scratch::default();
        for _ in 0..200 {
            b.action_update(g, &mut s);
        }
        assert!((sum(&b) - 1.0).abs() < 1e-5);
        assert!(b.p.iter().all(|&v| v >= 0.0));
    }

    #[test]
    fn detection_collapses_and_miss_keeps_mass_outside() {
        let g = Grid::new(20, 20);
        let sensor = SensorModel { disk: Disk::new(3.0, g), false_positive: 0.001, false_negative: 0.05 };
        let mut s = Scratch::default();
        let mut b = Belief { p: vec![1.0 / 400.0; 400] };
        b.sensor_update(g, &sensor, Cell::new(10, 10), &[Cell::new(11, 10)], &mut s);
        assert!((sum(&b) - 1.0).abs() < 1e-5);
        let at = b.p[g.index(Cell::new(11, 10))];
        assert!(at > 0.7, "a detection should hold most of the mass, got {at}");

        // No detection: the disk's cells lose mass but keep some (false negatives), the rest
        // of the map gains it.
        let mut b = Belief { p: vec![1.0 / 400.0; 400] };
        b.sensor_update(g, &sensor, Cell::new(10, 10), &[], &mut s);
        let inside = b.p[g.index(Cell::new(10, 10))];
        let outside = b.p[g.index(Cell::new(0, 0))];
        assert!(inside > 0.0 && inside < outside);
        let ratio = inside / outside;
        assert!((ratio - (0.05 / 0.999) as f32).abs() < 1e-4, "ratio {ratio}");
        assert!((sum(&b) - 1.0).abs() < 1e-5);
    }
}
