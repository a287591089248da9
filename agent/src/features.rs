//! Multiresolution feature aggregation (paper section 3; Manjanna et al. 2018), the one place the
//! feature layout is defined.
//!
//! Around the robot's cell, in the direction order of `Action::ALL` (N, NE, E, SE, S, SW, W, NW):
//! - 8 neighbour cells (1x1);
//! - 8 3x3 blocks of the ring around them, centred three cells away (together a 9x9 window);
//! - 8 regions from the window to the map edges: straight regions keep the window's span across,
//!   diagonal ones take the whole quadrant beyond both window edges.
//!
//! Those 24 regions are read twice: over the belief reward map F_hat (the mean value, cells outside
//! the map counting as zero, so walls look empty) and over the summed teammate beliefs (the
//! expected number of teammates in the region). The 24 belief-map features are divided by the
//! largest of them, and that largest value is the 49th feature: the policy sees where value is
//! relative to the best direction however much of the field is already consumed, and how much is
//! left. Input size: 49. `docs/MODEL.md`, "Features".
//!
//! The territory weight ([`claim`], `Rules::territory`) reads the belief map weighted by who
//! reaches each cell first.

use marlas_shared::{Action, Cell, Grid};

/// Regions per map.
pub const REGIONS: usize = 24;
/// Index of the scale feature: the largest raw belief-map feature.
pub const SCALE: usize = 2 * REGIONS;
/// Length of the policy's input vector (the basic layout).
pub const FEATURES: usize = 2 * REGIONS + 1;

/// A half-open rectangle of rows [r0, r1) and columns [c0, c1), already clipped to the map, with
/// the divisor that turns its sum into the feature's mean.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Rect {
    r0: usize,
    r1: usize,
    c0: usize,
    c1: usize,
    divisor: f64,
}

fn clip(grid: Grid, r0: i64, r1: i64, c0: i64, c1: i64, full_area: Option<f64>) -> Rect {
    let cr0 = r0.clamp(0, grid.h as i64) as usize;
    let cr1 = r1.clamp(0, grid.h as i64) as usize;
    let cc0 = c0.clamp(0, grid.w as i64) as usize;
    let cc1 = c1.clamp(0, grid.w as i64) as usize;
    let (cr1, cc1) = (cr1.max(cr0), cc1.max(cc0));
    let clipped = ((cr1 - cr0) * (cc1 - cc0)) as f64;
    Rect { r0: cr0, r1: cr1, c0: cc0, c1: cc1, divisor: full_area.unwrap_or(clipped).max(1.0) }
}

fn regions(grid: Grid, own: Cell) -> [Rect; REGIONS] {
    let (r, c) = (i64::from(own.row), i64::from(own.col));
    let (h, w) = (grid.h as i64, grid.w as i64);
    let mut out = [Rect { r0: 0, r1: 0, c0: 0, c1: 0, divisor: 1.0 }; REGIONS];
    for (i, a) in Action::ALL.iter().enumerate() {
        let (dr, dc) = a.delta();
        out[i] = clip(grid, r + dr, r + dr + 1, c + dc, c + dc + 1, Some(1.0));
        let (br, bc) = (r + 3 * dr, c + 3 * dc);
        out[8 + i] = clip(grid, br - 1, br + 2, bc - 1, bc + 2, Some(9.0));
        // Beyond the 9x9 window [r-4, r+4] x [c-4, c+4].
        let rows = match dr {
            -1 => (0, r - 4),
            1 => (r + 5, h),
            _ => (r - 4, r + 5),
        };
        let cols = match dc {
            -1 => (0, c - 4),
            1 => (c + 5, w),
            _ => (c - 4, c + 5),
        };
        out[16 + i] = clip(grid, rows.0, rows.1, cols.0, cols.1, None);
    }
    out
}

/// The summed-area table of one or more maps at once, kept only at the corners the regions use.
///
/// The regions' edges fall on at most 8 row and 8 column boundaries, so of the (h+1)(w+1) table
/// only 8x8 entries per map are ever read. Each entry is computed exactly as the full table
/// would compute it (the same f64 additions in the same order: a running sum along each row, and
/// the rows' prefixes added top to bottom), so the features are bit for bit those of a full
/// table (test `corner_sums_equal_the_full_summed_area_table`), but nothing of the grid's size is
/// written, and the two maps' running sums are independent chains the CPU overlaps.
#[derive(Debug, Clone, Default)]
pub struct Corners {
    rows: Vec<usize>,
    cols: Vec<usize>,
    /// Map m's table at (rows[i], cols[j]) is `sat[(m * rows.len() + i) * cols.len() + j]`.
    sat: Vec<f64>,
}

impl Corners {
    /// The boundaries of `rects`, then every map's table entries at them. The maps' running sums
    /// are independent chains in one sweep; each adds its cells in the full table's order.
    fn build<const M: usize>(&mut self, grid: Grid, rects: &[Rect], maps: [&[f32]; M]) {
        self.rows.clear();
        self.cols.clear();
        for q in rects {
            self.rows.extend([q.r0, q.r1]);
            self.cols.extend([q.c0, q.c1]);
        }
        for v in [&mut self.rows, &mut self.cols] {
            v.sort_unstable();
            v.dedup();
        }
        let (nr, nc, w) = (self.rows.len(), self.cols.len(), grid.w);
        let last_col = self.cols.last().copied().unwrap_or(0);
        let last_row = self.rows.last().copied().unwrap_or(0);
        self.sat.clear();
        self.sat.resize(M * nr * nc, 0.0);
        let mut acc = vec![0.0f64; M * nc];
        let mut i = usize::from(self.rows.first() == Some(&0));
        for r in 0..last_row {
            let rows: [&[f32]; M] = std::array::from_fn(|m| &maps[m][r * w..r * w + last_col]);
            let (mut s, mut from) = ([0.0f64; M], 0usize);
            for (j, &c) in self.cols.iter().enumerate() {
                let seg: [&[f32]; M] = std::array::from_fn(|m| &rows[m][from..c]);
                // The M maps in lockstep, each its own chain (an iterator per map cannot zip).
                #[allow(clippy::needless_range_loop)]
                for x in 0..c - from {
                    for m in 0..M {
                        s[m] += f64::from(seg[m][x]);
                    }
                }
                from = c;
                for m in 0..M {
                    acc[m * nc + j] += s[m];
                }
            }
            if self.rows.get(i) == Some(&(r + 1)) {
                for m in 0..M {
                    let at = (m * nr + i) * nc;
                    self.sat[at..at + nc].copy_from_slice(&acc[m * nc..(m + 1) * nc]);
                }
                i += 1;
            }
        }
    }

    fn at(&self, map: usize, r: usize, c: usize) -> f64 {
        let i = self.rows.iter().position(|&x| x == r).expect("a boundary");
        let j = self.cols.iter().position(|&x| x == c).expect("a boundary");
        self.sat[(map * self.rows.len() + i) * self.cols.len() + j]
    }

    /// The sum of map `map` over `q`, as the full table gives it.
    fn sum(&self, map: usize, q: &Rect) -> f64 {
        self.at(map, q.r1, q.c1) - self.at(map, q.r0, q.c1) - self.at(map, q.r1, q.c0) + self.at(map, q.r0, q.c0)
    }
}

/// Scratch for feature extraction.
#[derive(Debug, Clone, Default)]
pub struct FeatureScratch {
    corners: Corners,
    /// F_hat weighted by who reaches each cell first ([`claim`], the territory weight).
    claimed: Vec<f32>,
}

/// Fills `out` with the 49 features for a robot at `own`.
pub fn extract(
    grid: Grid,
    fhat: &[f32],
    team: &[f32],
    own: Cell,
    scratch: &mut FeatureScratch,
    out: &mut [f32; FEATURES],
) {
    extract_with(&mut scratch.corners, grid, fhat, team, own, out);
}

/// [`extract`] with the belief map read under the territory weight `yielded`
/// (`Rules::territory`): F_hat weighted by [`claim`] against `teammates` by straight-line
/// distance. With no teammate the weighting is the identity and is skipped, so this is exactly
/// [`extract`].
#[allow(clippy::too_many_arguments)]
pub fn extract_territory(
    grid: Grid,
    fhat: &[f32],
    team: &[f32],
    own: Cell,
    teammates: &[Cell],
    yielded: f32,
    scratch: &mut FeatureScratch,
    out: &mut [f32; FEATURES],
) {
    if teammates.is_empty() {
        return extract(grid, fhat, team, own, scratch, out);
    }
    let FeatureScratch { corners, claimed } = scratch;
    claim(grid, fhat, own, teammates, yielded, claimed);
    extract_with(corners, grid, claimed, team, own, out);
    if grid.cells() > KEEP_CLAIM_CELLS {
        // Two full grids per robot: on a large survey area they are given back after every
        // decision (hundreds of brains in one process would otherwise hold them all).
        *claimed = Vec::new();
    }
}

/// The largest grid whose territory scratch a robot keeps between decisions (128x128).
const KEEP_CLAIM_CELLS: usize = 128 * 128;

fn extract_with(corners: &mut Corners, grid: Grid, fhat: &[f32], team: &[f32], own: Cell, out: &mut [f32; FEATURES]) {
    let rects = regions(grid, own);
    corners.build(grid, &rects, [fhat, team]);
    let sums = &*corners;
    let mut scale = 0.0f64;
    let mut raw = [0.0f64; REGIONS];
    for (i, q) in rects.iter().enumerate() {
        raw[i] = sums.sum(0, q) / q.divisor;
        scale = scale.max(raw[i]);
        out[REGIONS + i] = sums.sum(1, q) as f32;
    }
    // Values below 1e-9 of the field's scale are rounding residue of consumed cells.
    let inv = if scale > 1e-9 { 1.0 / scale } else { 0.0 };
    for i in 0..REGIONS {
        out[i] = (raw[i] * inv) as f32;
    }
    out[SCALE] = scale as f32;
}

/// Fills `out` with F_hat weighted by who reaches each cell first: 1 where this robot at `own`
/// is nearer in straight-line distance than every teammate in `teammates` (or none is known),
/// `yielded` where a teammate is nearer, and halfway between the two on a tie. Distances ignore
/// walls.
///
/// O(N x rows + cells): teammate m is at least as near to cell (r, c) as the robot exactly when
/// d_m^2 - d_own^2 <= 0, and along a row that difference is linear in c (the bisector of the two),
/// so each teammate takes a half-line of the row (or all or none of it), the robot keeps the one
/// interval where no teammate is nearer, and ties lie on its ends or fill it (a teammate on the
/// robot's own column offset). Exact integer arithmetic: the same weights as comparing squared
/// distances cell by cell.
pub fn claim(grid: Grid, fhat: &[f32], own: Cell, teammates: &[Cell], yielded: f32, out: &mut Vec<f32>) {
    let (h, w) = (grid.h, grid.w);
    // Every cell is written below: no clearing pass.
    out.resize(h * w, 0.0);
    let tie = 0.5 * (1.0 + yielded);
    let (or, oc) = (i64::from(own.row), i64::from(own.col));
    let mut zeros: Vec<usize> = Vec::with_capacity(teammates.len());
    for r in 0..h {
        let ri = r as i64;
        // Columns lo..=hi are where no teammate is nearer; `all_tie`: some teammate is exactly as
        // near on the whole row; `zeros`: single columns where one is exactly as near.
        let (mut lo, mut hi, mut all_tie) = (0i64, w as i64 - 1, false);
        zeros.clear();
        for m in teammates {
            let (mr, mc) = (i64::from(m.row), i64::from(m.col));
            // d_m^2 - d_own^2 = a + b c along this row.
            let a = (ri - mr) * (ri - mr) - (ri - or) * (ri - or) + mc * mc - oc * oc;
            let b = -2 * (mc - oc);
            let zero = match b.cmp(&0) {
                std::cmp::Ordering::Equal => {
                    lo = if a < 0 { w as i64 } else { lo };
                    all_tie |= a == 0;
                    None
                }
                // Nearer for c < -a / b: the robot's side starts at the ceiling.
                std::cmp::Ordering::Greater => {
                    let (q, rem) = ((-a).div_euclid(b), (-a).rem_euclid(b));
                    lo = lo.max(q + i64::from(rem != 0));
                    (rem == 0).then_some(q)
                }
                // Nearer for c > a / |b|: the robot's side ends at the floor.
                std::cmp::Ordering::Less => {
                    let (q, rem) = (a.div_euclid(-b), a.rem_euclid(-b));
                    hi = hi.min(q);
                    (rem == 0).then_some(q)
                }
            };
            if lo > hi {
                // A teammate is nearer on the whole row: nothing else changes it.
                break;
            }
            if let Some(c) = zero.filter(|&c| (0..w as i64).contains(&c)) {
                zeros.push(c as usize);
            }
        }
        let row = &mut out[r * w..(r + 1) * w];
        let f = &fhat[r * w..(r + 1) * w];
        for (o, &v) in row.iter_mut().zip(f) {
            *o = v * yielded;
        }
        if lo > hi {
            continue;
        }
        let (lo, hi) = (lo as usize, hi as usize);
        let weight = if all_tie { tie } else { 1.0 };
        for (o, &v) in row[lo..=hi].iter_mut().zip(&f[lo..=hi]) {
            *o = v * weight;
        }
        for &c in zeros.iter().filter(|&&c| (lo..=hi).contains(&c)) {
            row[c] = f[c] * tie;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_on_a_known_map() {
        // 12x12 map whose value is 1 + row*12 + col; robot at (5, 6).
        let g = Grid::new(12, 12);
        let map: Vec<f32> = (0..144).map(|k| 1.0 + k as f32).collect();
        let mut team = vec![0.0f32; 144];
        team[g.index(Cell::new(0, 0))] = 0.5; // NW far region
        team[g.index(Cell::new(4, 6))] = 1.0; // N neighbour
        team[g.index(Cell::new(8, 9))] = 0.25; // SE ring block
        let mut out = [0.0; FEATURES];
        extract(g, &map, &team, Cell::new(5, 6), &mut FeatureScratch::default(), &mut out);
        let v = |r: usize, c: usize| 1.0 + (r * 12 + c) as f32;
        let scale = out[SCALE];
        let out: Vec<f32> = out.iter().enumerate().map(|(i, &x)| if i < REGIONS { x * scale } else { x }).collect();
        // The largest belief-map region is the S neighbour (6, 6) or a southern block.
        assert!(out[..REGIONS].iter().all(|&x| x <= scale + 1e-3));
        // Neighbours in Action order.
        assert!((out[0] - v(4, 6)).abs() < 1e-3);
        assert!((out[1] - v(4, 7)).abs() < 1e-3);
        assert!((out[2] - v(5, 7)).abs() < 1e-3);
        assert!((out[7] - v(4, 5)).abs() < 1e-3);
        // N ring block: rows 1..=3, cols 5..=7, mean = centre value.
        assert!((out[8] - v(2, 6)).abs() < 1e-4);
        // SE ring block centred at (8, 9).
        assert!((out[11] - v(8, 9)).abs() < 1e-4);
        // N far region: rows 0..=0 (r-4 = 1 excluded), cols 2..=10: mean of row 0 there.
        let n_far: f32 = (2..=10).map(|c| v(0, c)).sum::<f32>() / 9.0;
        assert!((out[16] - n_far).abs() < 1e-3);
        // E far region: rows 1..=9, cols 11..=11.
        let e_far: f32 = (1..=9).map(|r| v(r, 11)).sum::<f32>() / 9.0;
        assert!((out[18] - e_far).abs() < 1e-3);
        // Teammate features are sums.
        assert_eq!(out[REGIONS], 1.0);
        assert_eq!(out[REGIONS + 11], 0.25);
        assert_eq!(out[REGIONS + 23], 0.5);
        assert_eq!(out[REGIONS + 16], 0.0);
    }

    #[test]
    fn outside_counts_as_zero_at_walls() {
        let g = Grid::new(10, 10);
        let map = vec![1.0f32; 100];
        let team = vec![0.0f32; 100];
        let mut out = [0.0; FEATURES];
        extract(g, &map, &team, Cell::new(0, 0), &mut FeatureScratch::default(), &mut out);
        assert_eq!(out[SCALE], 1.0); // the best region of a flat map has mean 1
        assert_eq!(out[0], 0.0); // N neighbour off the map
        assert_eq!(out[2], 1.0); // E neighbour
        // E ring block centred at (0, 3): rows -1..=1 -> 2 of 3 rows in the map.
        assert!((out[10] - 6.0 / 9.0).abs() < 1e-6);
        // N far region empty.
        assert_eq!(out[16], 0.0);
        // SE far region: rows 5..10, cols 5..10, mean 1.
        assert_eq!(out[19], 1.0);
    }
}

#[cfg(test)]
mod corner_tests {
    use super::*;

    /// The full summed-area table the features were first computed with.
    fn full_table(grid: Grid, values: &[f32]) -> Vec<f64> {
        let w1 = grid.w + 1;
        let mut sat = vec![0.0f64; (grid.h + 1) * w1];
        for r in 0..grid.h {
            let mut row = 0.0f64;
            for c in 0..grid.w {
                row += f64::from(values[r * grid.w + c]);
                sat[(r + 1) * w1 + c + 1] = sat[r * w1 + c + 1] + row;
            }
        }
        sat
    }

    #[test]
    fn corner_sums_equal_the_full_summed_area_table() {
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = move || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            x
        };
        let mut scratch = FeatureScratch::default();
        for (h, w) in [(1, 1), (3, 7), (12, 12), (30, 19), (80, 80)] {
            let g = Grid::new(h, w);
            // Values over many magnitudes, so the f64 sums round.
            let map: Vec<f32> =
                (0..h * w).map(|_| (next() % 1000) as f32 * 10f32.powi(-((next() % 30) as i32))).collect();
            let team: Vec<f32> = (0..h * w).map(|_| (next() % 7) as f32 / 3.0).collect();
            let (sa, sb) = (full_table(g, &map), full_table(g, &team));
            for _ in 0..20 {
                let own = Cell::new((next() % h as u64) as u16, (next() % w as u64) as u16);
                let rects = regions(g, own);
                scratch.corners.build(g, &rects, [&map, &team]);
                for q in &rects {
                    let w1 = w + 1;
                    let full = |s: &[f64]| {
                        s[q.r1 * w1 + q.c1] - s[q.r0 * w1 + q.c1] - s[q.r1 * w1 + q.c0] + s[q.r0 * w1 + q.c0]
                    };
                    assert_eq!(scratch.corners.sum(0, q).to_bits(), full(&sa).to_bits(), "{h}x{w} at {own}");
                    assert_eq!(scratch.corners.sum(1, q).to_bits(), full(&sb).to_bits(), "{h}x{w} at {own}");
                }
            }
        }
    }
}

#[cfg(test)]
mod scale_tests {
    use super::*;

    #[test]
    fn consumed_map_gives_zero_features_and_scale() {
        let g = Grid::new(10, 10);
        let mut out = [1.0; FEATURES];
        extract(g, &[0.0; 100], &[0.0; 100], Cell::new(5, 5), &mut FeatureScratch::default(), &mut out);
        assert!(out.iter().all(|&x| x == 0.0));
        // A nearly consumed map still points the way: relative features reach 1.
        let mut m = vec![0.0f32; 100];
        m[g.index(Cell::new(9, 9))] = 1e-3;
        extract(g, &m, &[0.0; 100], Cell::new(0, 0), &mut FeatureScratch::default(), &mut out);
        assert_eq!(out[19], 1.0, "SE far region is the best direction");
        assert!((out[SCALE] - 1e-3 / 25.0).abs() < 1e-7);
    }
}

#[cfg(test)]
mod territory_tests {
    use super::*;

    #[test]
    fn claim_weights_own_cells_one_ties_halfway_and_yielded_cells_by_the_weight() {
        // A 1x9 row: columns 0-2 the robot's, 3 a tie, 4-8 the teammate's.
        let g = Grid::new(1, 9);
        let fhat: Vec<f32> = (1..=9).map(|v| v as f32).collect();
        let mut out = Vec::new();
        for yielded in [0.0f32, 0.25, 1.0] {
            claim(g, &fhat, Cell::new(0, 0), &[Cell::new(0, 6)], yielded, &mut out);
            let tie = (1.0 + yielded) / 2.0;
            let want: Vec<f32> = fhat
                .iter()
                .enumerate()
                .map(|(c, &v)| v * [1.0, 1.0, 1.0, tie][..].get(c).copied().unwrap_or(yielded))
                .collect();
            assert_eq!(out, want, "yielded {yielded}");
        }
        // No teammate: the map itself.
        claim(g, &fhat, Cell::new(0, 0), &[], 0.0, &mut out);
        assert_eq!(out, fhat);
    }

    #[test]
    fn the_straight_line_decides_where_move_counts_would_not() {
        // 8x8 of value 1, the robot at (0,0), yielded 0 (so a tie reads 0.5).
        let g = Grid::new(8, 8);
        let fhat = vec![1.0f32; 64];
        let mut out = Vec::new();
        let mut weight = |mate: Cell, cell: Cell| {
            claim(g, &fhat, Cell::new(0, 0), &[mate], 0.0, &mut out);
            out[g.index(cell)]
        };
        // (3,3): 3 moves and a line of sqrt(18) from the robot; 4 moves and a line of 4 from a
        // teammate at (7,3): the line gives it to the teammate.
        assert_eq!(weight(Cell::new(7, 3), Cell::new(3, 3)), 0.0);
        // (4,1) against a teammate at (0,4): 4 moves each, but a line of sqrt(17) against 5.
        assert_eq!(weight(Cell::new(0, 4), Cell::new(4, 1)), 1.0);
        // (2,2) against (0,4): sqrt(8) each, a tie.
        assert_eq!(weight(Cell::new(0, 4), Cell::new(2, 2)), 0.5);
    }

    #[test]
    fn a_long_row_splits_at_the_midpoint() {
        // Column 100 of a robot at 0 and a teammate at 200 is a tie.
        let g = Grid::new(1, 300);
        let fhat: Vec<f32> = (0..300).map(|k| 1.0 + k as f32).collect();
        let mut out = Vec::new();
        claim(g, &fhat, Cell::new(0, 0), &[Cell::new(0, 200)], 0.25, &mut out);
        let want: Vec<f32> = fhat
            .iter()
            .enumerate()
            .map(|(c, &v)| {
                v * if c < 100 {
                    1.0
                } else if c == 100 {
                    0.625
                } else {
                    0.25
                }
            })
            .collect();
        assert_eq!(out, want);
    }

    /// The definition, cell by cell: compare squared straight-line distances.
    fn claim_by_cells(grid: Grid, fhat: &[f32], own: Cell, teammates: &[Cell], yielded: f32) -> Vec<f32> {
        let d = |a: Cell, r: usize, c: usize| {
            let (dr, dc) = (a.row as i64 - r as i64, a.col as i64 - c as i64);
            dr * dr + dc * dc
        };
        let tie = 0.5 * (1.0 + yielded);
        (0..grid.cells())
            .map(|k| {
                let (r, c) = (k / grid.w, k % grid.w);
                let (me, n) = (d(own, r, c), teammates.iter().map(|&m| d(m, r, c)).min().unwrap_or(i64::MAX));
                fhat[k]
                    * if me < n {
                        1.0
                    } else if me == n {
                        tie
                    } else {
                        yielded
                    }
            })
            .collect()
    }

    #[test]
    fn the_row_intervals_give_the_cell_by_cell_weights_bit_for_bit() {
        use rand::{Rng as _, SeedableRng};
        let mut rng = marlas_shared::rng::Rng::seed_from_u64(11);
        let mut out = Vec::new();
        for case in 0..400 {
            let (h, w) = [(1, 9), (9, 1), (2, 300), (7, 7), (30, 30), (80, 80), (13, 41)][case % 7];
            let g = Grid::new(h, w);
            let cell = |rng: &mut marlas_shared::rng::Rng| g.cell_of(rng.random_range(0..g.cells()));
            let own = cell(&mut rng);
            let k = rng.random_range(0..12);
            let mut mates: Vec<Cell> = (0..k).map(|_| cell(&mut rng)).collect();
            if case % 5 == 0 {
                mates.push(own);
            }
            if case % 3 == 0 && !mates.is_empty() {
                mates.push(mates[0]);
            }
            let fhat: Vec<f32> = (0..g.cells()).map(|k| 0.5 + (k % 17) as f32 * 0.37).collect();
            let yielded = [0.0f32, 0.25, 1.0][case % 3];
            claim(g, &fhat, own, &mates, yielded, &mut out);
            let want = claim_by_cells(g, &fhat, own, &mates, yielded);
            let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&out), bits(&want), "case {case}: {h}x{w}, own {own:?}, teammates {mates:?}");
        }
    }
}
