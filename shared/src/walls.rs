//! Walls: the cells no robot may enter (a field's nodata cells), and the move rule around them.
//!
//! The rule (`docs/MODEL.md`, "Walls"): a move is first clamped at the grid's edge as always
//! (`Grid::step`); if the cell it reaches is a wall, the robot stays where it is, exactly as a
//! move straight into the grid's edge. The world applies this rule, and every controller masks
//! such moves before choosing, so no robot ever tries one. A field without nodata has no walls
//! and every function here then behaves exactly as the plain grid.

use std::collections::VecDeque;
use std::sync::Arc;

use crate::field::Field;
use crate::grid::{Action, Cell, Grid};

/// The wall cells of a grid (none for most fields). Cheap to clone.
#[derive(Debug, Clone, PartialEq)]
pub struct Walls {
    grid: Grid,
    blocked: Option<Arc<[bool]>>,
}

impl Walls {
    /// No walls.
    pub fn none(grid: Grid) -> Self {
        Self { grid, blocked: None }
    }

    /// The nodata cells of `field`.
    pub fn of(field: &Field) -> Self {
        Self { grid: field.grid(), blocked: field.nodata().map(Arc::from) }
    }

    pub fn grid(&self) -> Grid {
        self.grid
    }

    /// Whether the grid has any wall.
    pub fn any(&self) -> bool {
        self.blocked.is_some()
    }

    /// Whether the cell with row-major index `k` may be entered (true off the mask's range, so a
    /// caller's bad index is not turned into a wall).
    pub fn passable_index(&self, k: usize) -> bool {
        self.blocked.as_ref().is_none_or(|b| !b.get(k).copied().unwrap_or(false))
    }

    /// Whether `cell` may be entered.
    pub fn passable(&self, cell: Cell) -> bool {
        self.passable_index(self.grid.index(cell))
    }

    /// Where `action` takes a robot in `cell`: the clamped move, or `cell` itself when that
    /// reaches a wall.
    pub fn step(&self, cell: Cell, action: Action) -> Cell {
        let to = self.grid.step(cell, action);
        if self.passable(to) { to } else { cell }
    }

    /// Whether `action` from `cell` is a move a controller may choose (it does not reach a wall).
    pub fn allows(&self, cell: Cell, action: Action) -> bool {
        self.passable(self.grid.step(cell, action))
    }

    /// Which of the 8 actions (in `Action::ALL` order) `allows` from `cell`.
    pub fn allowed(&self, cell: Cell) -> [bool; 8] {
        let mut out = [true; 8];
        if self.any() {
            for a in Action::ALL {
                out[a.index()] = self.allows(cell, a);
            }
        }
        out
    }

    /// Which of the 8 actions reach the neighbouring cell they point at: a move into a wall is
    /// left out, and so is a move off the grid, which the world clamps (straight off the edge the
    /// robot stays; diagonally it slides along the edge onto a cell another move reaches).
    pub fn leaving(&self, cell: Cell) -> [bool; 8] {
        let mut out = [false; 8];
        for a in Action::ALL {
            let (dr, dc) = a.delta();
            let (r, c) = (i64::from(cell.row) + dr, i64::from(cell.col) + dc);
            out[a.index()] = self.grid.contains(r, c) && self.passable(Cell::new(r as u16, c as u16));
        }
        out
    }

    /// The first move of a shortest 8-connected path from `from` to `to` through passable cells
    /// (with no walls: the straight step, as the planners always took). None when `from == to`
    /// or `to` cannot be reached.
    pub fn toward(&self, from: Cell, to: Cell) -> Option<Action> {
        if from == to {
            return None;
        }
        if !self.any() {
            let d = (
                (i64::from(to.row) - i64::from(from.row)).signum(),
                (i64::from(to.col) - i64::from(from.col)).signum(),
            );
            return Action::ALL.into_iter().find(|a| a.delta() == d);
        }
        // Breadth-first search backwards from the target, so the first move is read off at `from`.
        let g = self.grid;
        let mut dist = vec![u32::MAX; g.cells()];
        let (start, goal) = (g.index(to), g.index(from));
        if !self.passable_index(start) {
            return None;
        }
        dist[start] = 0;
        let mut queue = VecDeque::from([start]);
        while let Some(k) = queue.pop_front() {
            if k == goal {
                break;
            }
            let c = g.cell_of(k);
            for a in Action::ALL {
                let (dr, dc) = a.delta();
                let (r, col) = (i64::from(c.row) + dr, i64::from(c.col) + dc);
                if !g.contains(r, col) {
                    continue;
                }
                let n = r as usize * g.w + col as usize;
                if dist[n] == u32::MAX && (n == goal || self.passable_index(n)) {
                    dist[n] = dist[k] + 1;
                    queue.push_back(n);
                }
            }
        }
        if dist[goal] == u32::MAX {
            return None;
        }
        // The neighbour one step nearer the target; the first in action order on ties.
        Action::ALL.into_iter().find(|&a| {
            let n = g.step(from, a);
            n != from && self.passable(n) && dist[g.index(n)].checked_add(1) == Some(dist[goal])
        })
    }

    /// `action` if allowed, else the allowed action best aligned with it (largest cosine; the
    /// first in action order on ties). Only a robot walled in on all sides keeps `action`, which
    /// then leaves it in place. This is the last safety of every brain.
    pub fn nearest_allowed(&self, cell: Cell, action: Action) -> Action {
        if self.allows(cell, action) {
            return action;
        }
        let (ar, ac) = action.delta();
        let mut best: Option<(f64, Action)> = None;
        for a in Action::ALL.into_iter().filter(|&a| self.allows(cell, a)) {
            let (dr, dc) = a.delta();
            let cos = (ar * dr + ac * dc) as f64 / (((ar * ar + ac * ac) * (dr * dr + dc * dc)) as f64).sqrt();
            if best.is_none_or(|(b, _)| cos > b) {
                best = Some((cos, a));
            }
        }
        best.map_or(action, |(_, a)| a)
    }

    /// The passable cells, row-major.
    pub fn passable_cells(&self) -> Vec<Cell> {
        (0..self.grid.cells()).filter(|&k| self.passable_index(k)).map(|k| self.grid.cell_of(k)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 5x5 field with a wall column at col 2, open only at row 4.
    fn walled() -> Walls {
        let g = Grid::new(5, 5);
        let nodata: Vec<bool> = (0..25).map(|k| k % 5 == 2 && k / 5 != 4).collect();
        let f = Field::with_nodata(5, 5, vec![1.0; 25], nodata).unwrap();
        let w = Walls::of(&f);
        assert_eq!(w.grid(), g);
        w
    }

    #[test]
    fn a_move_into_a_wall_stays_put_and_is_not_allowed() {
        let w = walled();
        let c = Cell::new(1, 1);
        assert_eq!(w.step(c, Action::E), c);
        assert!(!w.allows(c, Action::E) && !w.allows(c, Action::NE) && w.allows(c, Action::N));
        assert_eq!(w.step(c, Action::W), Cell::new(1, 0));
        assert_eq!(w.allowed(c), [true, false, false, false, true, true, true, true]);
        assert_eq!(w.nearest_allowed(c, Action::E), Action::N);
        assert_eq!(w.passable_cells().len(), 21);
        // No walls: every move allowed, the plain grid rule.
        let none = Walls::none(Grid::new(3, 3));
        assert_eq!(none.allowed(Cell::new(0, 0)), [true; 8]);
        assert_eq!(none.step(Cell::new(0, 0), Action::NW), Cell::new(0, 0));
        // Leaving: only the moves onto the neighbour they point at, off the grid and walls left out.
        assert_eq!(none.leaving(Cell::new(0, 0)), [false, false, true, true, true, false, false, false]);
        assert_eq!(none.leaving(Cell::new(1, 1)), [true; 8]);
        assert_eq!(w.leaving(c), [true, false, false, false, true, true, true, true]);
        assert_eq!(w.leaving(Cell::new(0, 1)), [false, false, false, false, true, true, true, false]);
    }

    #[test]
    fn toward_goes_around_walls() {
        let w = walled();
        let (mut at, to) = (Cell::new(0, 0), Cell::new(0, 4));
        let mut moves = 0;
        while at != to {
            let a = w.toward(at, to).expect("reachable");
            at = w.step(at, a);
            assert!(w.passable(at));
            moves += 1;
            assert!(moves < 20);
        }
        // Down to row 4, through the gap, and up again: 8 moves.
        assert_eq!(moves, 8);
        assert_eq!(w.toward(to, Cell::new(0, 2)), None, "a wall is never a target");
        assert_eq!(Walls::none(Grid::new(5, 5)).toward(Cell::new(0, 0), Cell::new(3, 1)), Some(Action::SE));
    }
}
