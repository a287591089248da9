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

/// One sensing disk: the offsets of the cells within a radius, in row-major order.
#[derive(Debug, Clone)]
pub struct Disk {
    offsets: Vec<(i32, i32)>,
}

impl Disk {
    pub fn new(radius: f64) -> Self {
        let r = radius.floor() as i32;
        let mut offsets = Vec::new();
        for dr in -r..=r {
            for dc in -r..=r {
                if f64::from(dr * dr + dc * dc) <= radius * radius {
                    offsets.push((dr, dc));
                }
            }
        }
        Self { offsets }
    }

    /// Calls `f` with the index of every in-grid cell of the disk centred at `centre`.
    pub fn for_each(&self, grid: Grid, centre: Cell, mut f: impl FnMut(usize)) {
        let (r0, c0) = (i32::from(centre.row), i32::from(centre.col));
        for &(dr, dc) in &self.offsets {
            let (r, c) = (r0 + dr, c0 + dc);
            if r >= 0 && c >= 0 && (r as usize) < grid.h && (c as usize) < grid.w {
                f(r as usize * grid.w + c as usize);
            }
        }
    }

    /// Whether `cell` lies in the disk centred at `centre` (offsets are sorted row-major).
    pub fn covers(&self, centre: Cell, cell: Cell) -> bool {
        let d = (i32::from(cell.row) - i32::from(centre.row), i32::from(cell.col) - i32::from(centre.col));
        self.offsets.binary_search(&d).is_ok()
    }

    pub fn len(&self) -> usize {
        self.offsets.len()
    }

    pub fn is_empty(&self) -> bool {
        self.offsets.is_empty()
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
        assert_eq!(Disk::new(0.0).len(), 1);
        assert_eq!(Disk::new(1.0).len(), 5);
        assert_eq!(Disk::new(1.5).len(), 9);
        let mut n = 0;
        Disk::new(2.0).for_each(Grid::new(10, 10), Cell::new(0, 0), |_| n += 1);
        assert_eq!(n, 6);
    }
}
