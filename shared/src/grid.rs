//! Grid geometry: cells, the 8 moves, the boundary rule and distances.
//!
//! The boundary rule is documented in `docs/MODEL.md` ("Moves off the grid"): each coordinate is
//! clamped separately, so a diagonal move into a wall slides along it and a move straight into a
//! wall leaves the robot where it is. The teammate filter uses the same rule, so the random-walk
//! model of a teammate and the world agree.

use serde::{Deserialize, Serialize};

/// A grid cell. `row` 0 is north, `col` 0 is west.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct Cell {
    pub row: u16,
    pub col: u16,
}

impl Cell {
    pub const fn new(row: u16, col: u16) -> Self {
        Self { row, col }
    }

    /// Euclidean distance in cells.
    pub fn distance(self, other: Cell) -> f64 {
        let dr = f64::from(self.row) - f64::from(other.row);
        let dc = f64::from(self.col) - f64::from(other.col);
        (dr * dr + dc * dc).sqrt()
    }
}

impl std::fmt::Display for Cell {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "({},{})", self.row, self.col)
    }
}

/// The size of the grid: `h` rows by `w` columns.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Grid {
    pub h: usize,
    pub w: usize,
}

impl Grid {
    pub const fn new(h: usize, w: usize) -> Self {
        Self { h, w }
    }

    pub const fn cells(&self) -> usize {
        self.h * self.w
    }

    /// Row-major index of a cell.
    pub fn index(&self, cell: Cell) -> usize {
        usize::from(cell.row) * self.w + usize::from(cell.col)
    }

    pub fn cell_of(&self, index: usize) -> Cell {
        Cell::new((index / self.w) as u16, (index % self.w) as u16)
    }

    pub fn contains(&self, row: i64, col: i64) -> bool {
        row >= 0 && col >= 0 && (row as usize) < self.h && (col as usize) < self.w
    }

    /// The cell reached by `action` from `cell` under the clamping boundary rule.
    pub fn step(&self, cell: Cell, action: Action) -> Cell {
        let (dr, dc) = action.delta();
        let row = (i64::from(cell.row) + dr).clamp(0, self.h as i64 - 1);
        let col = (i64::from(cell.col) + dc).clamp(0, self.w as i64 - 1);
        Cell::new(row as u16, col as u16)
    }

    /// The largest distance between two cells of the grid (the paper's D_max).
    pub fn max_distance(&self) -> f64 {
        Cell::new(0, 0).distance(Cell::new((self.h - 1) as u16, (self.w - 1) as u16))
    }

    /// The action that moves `from` to the 8-connected `to`, if they are neighbours.
    pub fn action_between(&self, from: Cell, to: Cell) -> Option<Action> {
        Action::ALL.into_iter().find(|&a| {
            let (dr, dc) = a.delta();
            i64::from(from.row) + dr == i64::from(to.row) && i64::from(from.col) + dc == i64::from(to.col)
        })
    }
}

/// Parses a size written HxW, height (rows) by width (columns), as every `--size` flag and
/// `size` spec key takes it: `30x40` is 30 rows of 40 cells. `x` or `X` separates; each side must
/// lie in its range. The error quotes the text and says which side is wrong (a command-line parser
/// adds the flag's name).
pub fn parse_size(
    s: &str,
    rows: std::ops::RangeInclusive<usize>,
    cols: std::ops::RangeInclusive<usize>,
) -> Result<(usize, usize), String> {
    let (h, w) = s.split_once(['x', 'X']).ok_or_else(|| format!("'{s}' is not HxW (rows x columns), e.g. 30x40"))?;
    let side = |text: &str, what: &str, range: &std::ops::RangeInclusive<usize>| -> Result<usize, String> {
        let n: usize = text.trim().parse().map_err(|_| format!("'{s}': the {what} '{text}' is not a whole number"))?;
        if range.contains(&n) {
            Ok(n)
        } else {
            Err(format!("'{s}': the {what} must be between {} and {}, got {n}", range.start(), range.end()))
        }
    };
    Ok((side(h, "height (rows)", &rows)?, side(w, "width (columns)", &cols)?))
}

/// The 8 moves to 8-connected cells, clockwise from north. Their order is the order of the
/// policy's outputs and of every per-direction feature (`docs/MODEL.md`, "Features").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[repr(u8)]
pub enum Action {
    N = 0,
    NE = 1,
    E = 2,
    SE = 3,
    S = 4,
    SW = 5,
    W = 6,
    NW = 7,
}

impl Action {
    pub const COUNT: usize = 8;
    pub const ALL: [Action; 8] =
        [Action::N, Action::NE, Action::E, Action::SE, Action::S, Action::SW, Action::W, Action::NW];

    /// (row delta, column delta); north is row - 1.
    pub const fn delta(self) -> (i64, i64) {
        match self {
            Action::N => (-1, 0),
            Action::NE => (-1, 1),
            Action::E => (0, 1),
            Action::SE => (1, 1),
            Action::S => (1, 0),
            Action::SW => (1, -1),
            Action::W => (0, -1),
            Action::NW => (-1, -1),
        }
    }

    pub const fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(i: usize) -> Option<Action> {
        Action::ALL.get(i).copied()
    }
}

/// One sensing disk, clipped to a grid: per row offset `dr`, the largest column offset `half`
/// with `dr^2 + dc^2 <= radius^2` for every `|dc| <= half`. Rows and columns further than the
/// grid's extent are cut off, so the disk takes O(grid height) memory whatever the radius (an
/// unclipped disk of radius 5000 would hold 78 million offsets). Cells are visited in row-major
/// order, as before clipping.
#[derive(Debug, Clone)]
pub struct Disk {
    rows: Vec<(i64, i64)>,
    len: usize,
}

impl Disk {
    /// The disk of `radius` cells (Euclidean, boundary included) as seen on `grid`: offsets that
    /// cannot land on the grid from any cell are dropped. A NaN or negative radius is empty.
    pub fn new(radius: f64, grid: Grid) -> Self {
        let inside = |dr: i64, dc: i64| ((dr * dr + dc * dc) as f64) <= radius * radius;
        let (max_dr, max_dc) = (grid.h.saturating_sub(1) as i64, grid.w.saturating_sub(1) as i64);
        let mut rows = Vec::new();
        let mut len = 0;
        if radius >= 0.0 && grid.cells() > 0 {
            let r = (radius.floor() as i64).min(max_dr);
            for dr in -r..=r {
                let rest = (radius * radius - (dr * dr) as f64).max(0.0);
                let mut half = (rest.sqrt().floor() as i64).min(max_dc);
                while half < max_dc && inside(dr, half + 1) {
                    half += 1;
                }
                while half >= 0 && !inside(dr, half) {
                    half -= 1;
                }
                if half >= 0 {
                    rows.push((dr, half));
                    len += 2 * half as usize + 1;
                }
            }
        }
        Self { rows, len }
    }

    /// Calls `f` with the index of every in-grid cell of the disk centred at `centre`, in
    /// row-major order.
    pub fn for_each(&self, grid: Grid, centre: Cell, mut f: impl FnMut(usize)) {
        let (r0, c0) = (i64::from(centre.row), i64::from(centre.col));
        let (h, w) = (grid.h as i64, grid.w as i64);
        for &(dr, half) in &self.rows {
            let r = r0 + dr;
            if r < 0 || r >= h {
                continue;
            }
            let (from, to) = ((c0 - half).max(0), (c0 + half).min(w - 1));
            for c in from..=to {
                f((r * w + c) as usize);
            }
        }
    }

    /// Calls `f(row, first column, last column)` for every in-grid row of the disk centred at
    /// `centre`, top to bottom: the same cells as [`Disk::for_each`], one span per row.
    pub fn for_each_span(&self, grid: Grid, centre: Cell, mut f: impl FnMut(usize, usize, usize)) {
        let (r0, c0) = (i64::from(centre.row), i64::from(centre.col));
        let (h, w) = (grid.h as i64, grid.w as i64);
        for &(dr, half) in &self.rows {
            let r = r0 + dr;
            if r >= 0 && r < h {
                f(r as usize, (c0 - half).max(0) as usize, (c0 + half).min(w - 1) as usize);
            }
        }
    }

    /// Whether `cell` lies in the disk centred at `centre` (rows are sorted by row offset).
    pub fn covers(&self, centre: Cell, cell: Cell) -> bool {
        let dr = i64::from(cell.row) - i64::from(centre.row);
        let dc = (i64::from(cell.col) - i64::from(centre.col)).abs();
        match self.rows.binary_search_by_key(&dr, |&(r, _)| r) {
            Ok(i) => dc <= self.rows[i].1,
            Err(_) => false,
        }
    }

    /// The number of offsets (an upper bound on the in-grid cells around any centre).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_clamp_at_walls() {
        let g = Grid::new(3, 4);
        assert_eq!(g.step(Cell::new(0, 0), Action::NW), Cell::new(0, 0));
        assert_eq!(g.step(Cell::new(0, 1), Action::NE), Cell::new(0, 2));
        assert_eq!(g.step(Cell::new(2, 3), Action::SE), Cell::new(2, 3));
        assert_eq!(g.step(Cell::new(1, 1), Action::SW), Cell::new(2, 0));
    }

    #[test]
    fn action_indices_round_trip() {
        for (i, a) in Action::ALL.iter().enumerate() {
            assert_eq!(a.index(), i);
            assert_eq!(Action::from_index(i), Some(*a));
        }
        assert_eq!(Action::from_index(8), None);
    }

    #[test]
    fn index_and_distance() {
        let g = Grid::new(30, 30);
        let c = Cell::new(2, 5);
        assert_eq!(g.cell_of(g.index(c)), c);
        assert!((g.max_distance() - (2.0f64 * 29.0 * 29.0).sqrt()).abs() < 1e-12);
        assert_eq!(g.action_between(c, Cell::new(1, 6)), Some(Action::NE));
        assert_eq!(g.action_between(c, Cell::new(4, 6)), None);
    }

    #[test]
    fn disk_counts_cells() {
        let g = Grid::new(10, 10);
        assert_eq!(Disk::new(0.0, g).len(), 1);
        assert_eq!(Disk::new(1.0, g).len(), 5);
        assert_eq!(Disk::new(1.5, g).len(), 9);
        assert!(Disk::new(f64::NAN, g).is_empty() && Disk::new(-1.0, g).is_empty());
        let mut n = 0;
        Disk::new(2.0, g).for_each(g, Cell::new(0, 0), |_| n += 1);
        assert_eq!(n, 6);
    }

    #[test]
    fn spans_cover_the_cells_of_for_each() {
        let g = Grid::new(9, 13);
        for radius in [0.0, 1.5, 3.0, 20.0] {
            let d = Disk::new(radius, g);
            for centre in [Cell::new(0, 0), Cell::new(4, 6), Cell::new(8, 12), Cell::new(1, 11)] {
                let mut cells = Vec::new();
                d.for_each(g, centre, |k| cells.push(k));
                let mut spans = Vec::new();
                d.for_each_span(g, centre, |r, from, to| spans.extend((from..=to).map(|c| r * g.w + c)));
                assert_eq!(spans, cells, "radius {radius} at {centre}");
            }
        }
    }

    /// The cells of the unclipped (2r+1)^2 construction, for comparison.
    fn reference(radius: f64, grid: Grid, centre: Cell) -> Vec<usize> {
        let r = radius.floor() as i64;
        let mut out = Vec::new();
        for dr in -r..=r {
            for dc in -r..=r {
                let (row, col) = (i64::from(centre.row) + dr, i64::from(centre.col) + dc);
                if ((dr * dr + dc * dc) as f64) <= radius * radius && grid.contains(row, col) {
                    out.push(row as usize * grid.w + col as usize);
                }
            }
        }
        out
    }

    #[test]
    fn clipped_disks_visit_the_same_cells_in_the_same_order() {
        for (h, w) in [(1, 1), (3, 7), (12, 5), (30, 30)] {
            let g = Grid::new(h, w);
            for radius in [0.0, 0.5, 1.0, 1.5, 2.0_f64.sqrt(), 2.9, 5.0, 10.0, 41.0, 100.0] {
                let disk = Disk::new(radius, g);
                for centre in [Cell::new(0, 0), Cell::new((h / 2) as u16, (w / 3) as u16), g.cell_of(g.cells() - 1)] {
                    let mut got = Vec::new();
                    disk.for_each(g, centre, |k| got.push(k));
                    assert_eq!(got, reference(radius, g, centre), "{h}x{w} r={radius} at {centre}");
                }
            }
        }
    }

    #[test]
    fn a_huge_radius_costs_no_more_than_the_grid() {
        let g = Grid::new(30, 30);
        let disk = Disk::new(1e9, g);
        assert_eq!(disk.len(), 59 * 59);
        let mut n = 0;
        disk.for_each(g, Cell::new(7, 9), |_| n += 1);
        assert_eq!(n, 900);
        assert_eq!(Disk::new(5000.0, g).len(), 59 * 59);
    }

    #[test]
    fn sizes_are_height_by_width_and_each_bad_side_is_named() {
        assert_eq!(parse_size("30x40", 1..=4096, 1..=4096), Ok((30, 40)));
        assert_eq!(parse_size(" 3 X 5 ", 1..=9, 1..=9), Ok((3, 5)));
        assert_eq!(parse_size("30", 1..=9, 1..=9), Err("'30' is not HxW (rows x columns), e.g. 30x40".into()));
        assert_eq!(parse_size("ax5", 1..=9, 1..=9), Err("'ax5': the height (rows) 'a' is not a whole number".into()));
        assert_eq!(
            parse_size("5x0", 1..=9, 1..=9),
            Err("'5x0': the width (columns) must be between 1 and 9, got 0".into())
        );
        assert_eq!(
            parse_size("-1x5", 1..=9, 1..=9),
            Err("'-1x5': the height (rows) '-1' is not a whole number".into())
        );
    }
}
