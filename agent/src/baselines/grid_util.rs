//! Small grid algorithms the planners share: 8-connected components, a chamfer distance
//! transform, in-region shortest paths, and the one step towards a target cell.
//!
//! Regions are 8-connected because robots move in 8 directions and the grid has no obstacles, so
//! an 8-connected region can be covered without leaving it.

use std::collections::VecDeque;

use marlas_shared::{Action, Cell, Grid};

/// The in-grid 8-neighbours of cell index `k`, in the action order.
pub fn neighbours(grid: Grid, k: usize) -> impl Iterator<Item = usize> {
    let c = grid.cell_of(k);
    Action::ALL.into_iter().filter_map(move |a| {
        let (dr, dc) = a.delta();
        let (r, col) = (i64::from(c.row) + dr, i64::from(c.col) + dc);
        grid.contains(r, col).then(|| r as usize * grid.w + col as usize)
    })
}

/// The 8-connected components of the cells owned by `id`, each as cell indices (sorted by their
/// smallest index, so the result is deterministic).
pub fn components(grid: Grid, owner: &[u16], id: u16) -> Vec<Vec<usize>> {
    let mut seen = vec![false; grid.cells()];
    let mut out = Vec::new();
    let mut queue = VecDeque::new();
    for k in 0..grid.cells() {
        if owner[k] != id || seen[k] {
            continue;
        }
        let mut piece = Vec::new();
        seen[k] = true;
        queue.push_back(k);
        while let Some(x) = queue.pop_front() {
            piece.push(x);
            for y in neighbours(grid, x) {
                if owner[y] == id && !seen[y] {
                    seen[y] = true;
                    queue.push_back(y);
                }
            }
        }
        out.push(piece);
    }
    out
}

/// Approximate Euclidean distance of every cell to the nearest cell of `set` (two-pass chamfer
/// with costs 1 and sqrt 2). With an empty set every distance is the grid's cell count.
pub fn distance_transform(grid: Grid, set: &[bool]) -> Vec<f64> {
    let big = grid.cells() as f64;
    let mut d: Vec<f64> = set.iter().map(|&b| if b { 0.0 } else { big }).collect();
    let (h, w) = (grid.h as i64, grid.w as i64);
    let diag = std::f64::consts::SQRT_2;
    let forward = [(-1, -1, diag), (-1, 0, 1.0), (-1, 1, diag), (0, -1, 1.0)];
    let backward = [(1, 1, diag), (1, 0, 1.0), (1, -1, diag), (0, 1, 1.0)];
    let mut pass = |rows: Vec<i64>, cols: Vec<i64>, mask: &[(i64, i64, f64)]| {
        for &r in &rows {
            for &c in &cols {
                let k = (r * w + c) as usize;
                for &(dr, dc, cost) in mask {
                    let (rr, cc) = (r + dr, c + dc);
                    if rr >= 0 && cc >= 0 && rr < h && cc < w {
                        let v = d[(rr * w + cc) as usize] + cost;
                        if v < d[k] {
                            d[k] = v;
                        }
                    }
                }
            }
        }
    };
    pass((0..h).collect(), (0..w).collect(), &forward);
    pass((0..h).rev().collect(), (0..w).rev().collect(), &backward);
    d
}

/// The shortest 8-connected path from `from` to the nearest cell satisfying `goal`, moving only
/// through cells where `allowed` holds (`from` itself need not be allowed). Among the nearest
/// goals the first found in action order wins. Excludes `from`; None if no goal is reachable.
pub fn path_to(grid: Grid, from: usize, allowed: &[bool], goal: impl Fn(usize) -> bool) -> Option<Vec<usize>> {
    let mut prev = vec![usize::MAX; grid.cells()];
    let mut queue = VecDeque::from([from]);
    prev[from] = from;
    while let Some(x) = queue.pop_front() {
        if x != from && goal(x) {
            let mut path = vec![x];
            let mut y = x;
            while prev[y] != from {
                y = prev[y];
                path.push(y);
            }
            path.reverse();
            return Some(path);
        }
        for y in neighbours(grid, x) {
            if allowed[y] && prev[y] == usize::MAX {
                prev[y] = x;
                queue.push_back(y);
            }
        }
    }
    None
}

/// The move that brings `from` one step closer to `to` along a straight-as-possible line (the
/// grid has no obstacles); None when they are the same cell.
pub fn step_towards(from: Cell, to: Cell) -> Option<Action> {
    let dr = i64::from(to.row) - i64::from(from.row);
    let dc = i64::from(to.col) - i64::from(from.col);
    let d = (dr.signum(), dc.signum());
    Action::ALL.into_iter().find(|a| a.delta() == d)
}

/// Moves needed between two cells with 8-connected steps.
pub fn chebyshev(a: Cell, b: Cell) -> u32 {
    let dr = (i32::from(a.row) - i32::from(b.row)).unsigned_abs();
    let dc = (i32::from(a.col) - i32::from(b.col)).unsigned_abs();
    dr.max(dc)
}
