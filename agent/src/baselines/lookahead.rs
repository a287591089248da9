//! Depth-d lookahead: the planner a practitioner would try instead of learning.
//!
//! Each robot, on its own belief map F_hat, scores every sequence of `depth` moves by
//! sum_k gamma^(k-1) * F_hat(x_k) * free(x_k, k), counting a cell once per sequence (and never the
//! robot's own cell), and takes the first move of the best sequence. `free(x, k)` is the
//! probability that no teammate reaches x before the robot does at step k, from the robot's
//! teammate beliefs pushed forward with the filter's own random-walk model: teammate j "reaches
//! first" if it is at x at a step s < k, or at s = k when j has the lower id (a fixed tie rule, so
//! two robots never both yield a cell). Per teammate, `first_j(x, k) = min(1, sum_{s<k} q_s(x) +
//! [j < me] q_k(x))`, and `free(x, k) = prod_j (1 - first_j(x, k))`.
//!
//! Only the window of cells within 2*depth of the robot matters: teammate mass farther away cannot
//! reach a cell within `depth` of the robot in `depth` random-walk steps, so the prediction runs on
//! that window alone and is exact there. Cost per decision: about `8 * depth * (4 depth + 1)^2`
//! operations per teammate, plus `8^depth * depth` for the sequences.
//!
//! Ties between equally scored first moves go to the move earliest in `Action::ALL` rotated by the
//! robot's id, so robots sharing a cell fan out. When every sequence scores (almost) nothing, the
//! robot heads for the nearest cell its belief still values ([`crate::guard::nearest_value`]),
//! so the planner never parks on consumed cells while value is left elsewhere.

use std::ops::Range;

use marlas_shared::{Action, Cell, Grid, RobotId, Walls};

/// The largest depth accepted (8^depth sequences per decision).
pub const MAX_DEPTH: u32 = 5;

/// Reusable buffers for one robot's planning.
#[derive(Debug, Clone, Default)]
pub struct Scratch {
    /// free[(k-1) * cells + x] over the window, then the gains of entering each cell ([`gains`]).
    free: Vec<f64>,
    q: Vec<f64>,
    next: Vec<f64>,
    cum: Vec<f64>,
    /// The window's move table ([`moves`]), and the window shape it was made for when the
    /// grid has no walls.
    moves: Vec<u32>,
    /// (height << 36 | width << 8 | the four edge flags).
    moves_for: Option<u64>,
}

/// A rectangle of the grid, rows [r0, r1) and columns [c0, c1).
#[derive(Debug, Clone, Copy)]
struct Window {
    r0: usize,
    r1: usize,
    c0: usize,
    c1: usize,
}

impl Window {
    fn around(grid: Grid, own: Cell, radius: usize) -> Self {
        let (r, c) = (usize::from(own.row), usize::from(own.col));
        Self {
            r0: r.saturating_sub(radius),
            r1: (r + radius + 1).min(grid.h),
            c0: c.saturating_sub(radius),
            c1: (c + radius + 1).min(grid.w),
        }
    }

    fn width(&self) -> usize {
        self.c1 - self.c0
    }

    fn cells(&self) -> usize {
        (self.r1 - self.r0) * self.width()
    }

    /// The window rows and columns (window coordinates) within `radius` moves of window cell
    /// `x`.
    fn within(&self, x: usize, radius: usize) -> (Range<usize>, Range<usize>) {
        let (r, c, h, w) = (x / self.width(), x % self.width(), self.r1 - self.r0, self.width());
        (r.saturating_sub(radius)..(r + radius + 1).min(h), c.saturating_sub(radius)..(c + radius + 1).min(w))
    }

    fn local(&self, cell: Cell) -> Option<usize> {
        let (r, c) = (usize::from(cell.row), usize::from(cell.col));
        (r >= self.r0 && r < self.r1 && c >= self.c0 && c < self.c1)
            .then(|| (r - self.r0) * self.width() + (c - self.c0))
    }
}

/// The cells whose teammate beliefs a depth-`depth` plan from `own` reads (rows, columns): those
/// within `2 depth` of it. The planners take each teammate's belief on them, row-major.
pub fn window(grid: Grid, own: Cell, depth: u32) -> (std::ops::Range<usize>, std::ops::Range<usize>) {
    let w = Window::around(grid, own, 2 * depth.clamp(1, MAX_DEPTH) as usize);
    (w.r0..w.r1, w.c0..w.c1)
}

/// The first move of the best depth-`depth` sequence for robot `me` at `own`, given its belief
/// map and its teammates' beliefs (id, belief on [`window`]). Moves follow the world's rule
/// (`Walls::step`: into a nodata cell means staying), and a first move into a wall is never
/// chosen. None only on a fully consumed map (or no reachable value).
#[allow(clippy::too_many_arguments)]
pub fn plan<'a>(
    walls: &Walls,
    fhat: &[f32],
    own: Cell,
    me: RobotId,
    mates: impl Iterator<Item = (RobotId, &'a [f32])>,
    depth: u32,
    gamma: f64,
    scratch: &mut Scratch,
) -> Option<Action> {
    let found = search(walls, fhat, own, me, mates, depth, gamma, scratch);
    let max = crate::guard::largest(fhat);
    if found.best > 1e-6 * f64::from(max) {
        return found.first;
    }
    let target = crate::guard::nearest_value(walls.grid(), fhat, own)?;
    walls.toward(own, target)
}

/// Per first move (in `Action::ALL` order), the score of the best depth-`depth` sequence that
/// starts with it, as [`plan`] scores sequences; minus infinity for a first move into a wall.
#[allow(clippy::too_many_arguments)]
pub fn first_values<'a>(
    walls: &Walls,
    fhat: &[f32],
    own: Cell,
    me: RobotId,
    mates: impl Iterator<Item = (RobotId, &'a [f32])>,
    depth: u32,
    gamma: f64,
    scratch: &mut Scratch,
) -> [f64; 8] {
    search(walls, fhat, own, me, mates, depth, gamma, scratch).values
}

/// Every sequence of `depth` moves from `own`, scored; first moves in the order of
/// `Action::ALL` rotated by the robot's id.
#[allow(clippy::too_many_arguments)]
fn search<'a, 's>(
    walls: &'s Walls,
    fhat: &'s [f32],
    own: Cell,
    me: RobotId,
    mates: impl Iterator<Item = (RobotId, &'a [f32])>,
    depth: u32,
    gamma: f64,
    scratch: &'s mut Scratch,
) -> Search<'s> {
    let grid = walls.grid();
    let d = depth.clamp(1, MAX_DEPTH) as usize;
    let win = Window::around(grid, own, 2 * d);
    // Without walls the table depends only on the window's size and which grid edges it
    // touches (where moves clamp): most decisions reuse the last one.
    let edges = [win.r0 == 0, win.r1 == grid.h, win.c0 == 0, win.c1 == grid.w];
    let key = ((win.r1 - win.r0) as u64) << 36
        | (win.width() as u64) << 8
        | edges.iter().fold(0u64, |k, &e| k << 1 | u64::from(e));
    if walls.any() || scratch.moves_for != Some(key) {
        moves(walls, &win, &mut scratch.moves);
        scratch.moves_for = (!walls.any()).then_some(key);
    }
    let own_at = win.local(own).expect("the window is centred on the robot") as u32;
    let open = !walls.any() && win.r0 > 0 && win.c0 > 0 && win.r1 < grid.h && win.c1 < grid.w;
    free_map(&win, own_at as usize, open, me, mates, d, scratch);
    gains(grid, fhat, &win, d, gamma, &mut scratch.free);
    let mut search = Search {
        win,
        own: own_at,
        gains: &scratch.free,
        moves: &scratch.moves,
        best: f64::NEG_INFINITY,
        first: None,
        values: [f64::NEG_INFINITY; 8],
    };
    let rotation = usize::from(me) % 8;
    let mut path = Vec::with_capacity(d);
    for i in 0..8 {
        let a = Action::ALL[(i + rotation) % 8];
        if walls.allows(own, a) {
            search.descend(a, own_at, 1, d, 0.0, &mut path, a);
        }
    }
    search
}

/// Turns free(x, k) into the gain of entering window cell x at step k, gamma^(k-1) F_hat(x)
/// free(x, k) (the same product a sequence's score adds, made once per cell and step).
fn gains(grid: Grid, fhat: &[f32], win: &Window, d: usize, gamma: f64, free: &mut [f64]) {
    let n = win.cells();
    for k in 1..=d {
        let g = gamma.powi(k as i32 - 1);
        let mut x = (k - 1) * n;
        for r in win.r0..win.r1 {
            for &v in &fhat[r * grid.w + win.c0..r * grid.w + win.c1] {
                free[x] *= g * f64::from(v);
                x += 1;
            }
        }
    }
}

/// Fills `scratch.free` with free(x, k) for k = 1..=d over the window, where a plan from window
/// cell `own` can read it (within k moves at step k; elsewhere the values are not used).
/// `open`: the grid has no walls and the window lies 2d around the robot without touching a grid
/// edge, so every move is to the neighbour it points at ([`gather_step`]).
#[allow(clippy::too_many_arguments)]
fn free_map<'a>(
    win: &Window,
    own: usize,
    open: bool,
    me: RobotId,
    mates: impl Iterator<Item = (RobotId, &'a [f32])>,
    d: usize,
    s: &mut Scratch,
) {
    let n = win.cells();
    s.free.clear();
    s.free.resize(d * n, 1.0);
    for (id, belief) in mates {
        debug_assert_eq!(belief.len(), n, "a teammate's belief on the window");
        s.q.clear();
        s.q.extend(belief.iter().map(|&v| f64::from(v)));
        s.q.resize(n, 0.0);
        // The sum of non-negative values is at least each of them: the exact sum is needed
        // only when every value is below the threshold.
        if s.q.iter().all(|&v| v < 1e-9) && s.q.iter().fold(0.0, |m, &v| m + v) < 1e-9 {
            continue;
        }
        s.cum.clear();
        s.cum.resize(n, 0.0);
        let lower = id < me;
        let near = win.within(own, d);
        for k in 1..=d {
            // Step k is read within 2d - k moves of the robot (step d itself within d), so its
            // sources are the cells within 2d - k + 1.
            if open {
                let (rows, cols) = win.within(own, 2 * d - k);
                gather_step(&s.q, &mut s.next, win.width(), rows, cols);
            } else {
                let (rows, cols) = win.within(own, 2 * d + 1 - k);
                step(&s.moves, &s.q, &mut s.next, win.width(), rows, cols);
            }
            std::mem::swap(&mut s.q, &mut s.next);
            // A plan reaches no cell beyond d moves: free and cum are kept within d.
            for r in near.0.clone() {
                let cells = r * win.width() + near.1.start..r * win.width() + near.1.end;
                let free = &mut s.free[(k - 1) * n + cells.start..(k - 1) * n + cells.end];
                for ((f, cum), &q) in free.iter_mut().zip(&mut s.cum[cells.clone()]).zip(&s.q[cells]) {
                    // first_j(x, k): at x before step k, or at step k with the lower id.
                    let first = if lower { *cum + q } else { *cum };
                    *f *= 1.0 - first.min(1.0);
                    *cum += q;
                }
            }
        }
    }
}

/// Where each move leads from each cell of the window under the world's move rule (clamping,
/// walls): `to[8 x + a]` is the window index reached by action `a` from window cell `x`, or
/// [`OUTSIDE`]. Made once per decision and shared by every teammate's prediction.
fn moves(walls: &Walls, win: &Window, to: &mut Vec<u32>) {
    to.clear();
    to.reserve(8 * win.cells());
    let grid = walls.grid();
    let (last_r, last_c) = (grid.h as i64 - 1, grid.w as i64 - 1);
    let deltas = Action::ALL.map(|a| a.delta());
    for r in win.r0..win.r1 {
        for c in win.c0..win.c1 {
            for &(dr, dc) in &deltas {
                // `Walls::step`: the clamped move, or the cell itself when that is a wall.
                let (tr, tc) = ((r as i64 + dr).clamp(0, last_r) as usize, (c as i64 + dc).clamp(0, last_c) as usize);
                let (tr, tc) = if walls.passable_index(tr * grid.w + tc) { (tr, tc) } else { (r, c) };
                let inside = (win.r0..win.r1).contains(&tr) && (win.c0..win.c1).contains(&tc);
                to.push(if inside { ((tr - win.r0) * win.width() + (tc - win.c0)) as u32 } else { OUTSIDE });
            }
        }
    }
}

/// The beliefs of the teammates still tracked (the planners do not plan around the others) that
/// a depth-`depth` plan from `own` can meet, each on the plan's [`window`], in buffers kept
/// between decisions: a belief that is 0 on every cell within `2 depth` moves adds nothing to the
/// plan, so it is not copied.
#[derive(Debug, Clone, Default)]
pub struct MatesOnWindow {
    ids: Vec<RobotId>,
    /// One buffer per teammate taken this decision (the first `ids.len()`), reused.
    beliefs: Vec<Vec<f32>>,
}

impl MatesOnWindow {
    pub fn fill(&mut self, teammates: &[crate::teammates::Teammate], grid: Grid, own: Cell, depth: u32) {
        let reach = 2 * depth.clamp(1, MAX_DEPTH) as usize;
        let near = |at: u16, span: std::ops::Range<usize>| {
            let at = usize::from(at);
            span.start <= at + reach && at < span.end + reach
        };
        let (rows, cols) = window(grid, own, depth);
        self.ids.clear();
        for m in teammates.iter().filter(|m| m.tracked()) {
            let (r, c) = m.support();
            if near(own.row, r) && near(own.col, c) {
                if self.beliefs.len() == self.ids.len() {
                    self.beliefs.push(Vec::new());
                }
                m.belief_on(rows.clone(), cols.clone(), &mut self.beliefs[self.ids.len()]);
                self.ids.push(m.id);
            }
        }
    }

    /// Each teammate's id and its belief on the window.
    pub fn iter(&self) -> impl Iterator<Item = (RobotId, &[f32])> {
        self.ids.iter().copied().zip(self.beliefs.iter().map(Vec::as_slice))
    }
}

/// A move that leaves the window ([`moves`]).
const OUTSIDE: u32 = u32::MAX;

/// One random-walk step inside the window by the move table `to` ([`moves`]) from the cells of
/// window rows `rows` and columns `cols` (a window `width` wide); mass leaving the window is
/// dropped (it cannot come back to a candidate cell in time).
fn step(to: &[u32], q: &[f64], out: &mut Vec<f64>, width: usize, rows: Range<usize>, cols: Range<usize>) {
    out.clear();
    out.resize(q.len(), 0.0);
    for r in rows {
        let (a, b) = (r * width + cols.start, r * width + cols.end);
        for (&m, moves) in q[a..b].iter().zip(to[8 * a..8 * b].chunks_exact(8)) {
            if m == 0.0 {
                continue;
            }
            let share = m / 8.0;
            // OUTSIDE is past every window index: one check drops it and bounds the index.
            for &y in moves {
                if let Some(o) = out.get_mut(y as usize) {
                    *o += share;
                }
            }
        }
    }
}

/// [`step`] where every move goes to the neighbour it points at (no walls, no clamping), for the
/// targets in window rows `rows` and columns `cols`, which lie at least one cell inside the
/// window: each sums its eight neighbours' shares in the order the scatter adds them (row-major
/// sources), so the values are the same bits; a zero share the scatter skips adds +0.
fn gather_step(q: &[f64], out: &mut Vec<f64>, width: usize, rows: Range<usize>, cols: Range<usize>) {
    out.clear();
    out.resize(q.len(), 0.0);
    for r in rows {
        let (up, mid, down) =
            (&q[(r - 1) * width..r * width], &q[r * width..(r + 1) * width], &q[(r + 1) * width..(r + 2) * width]);
        for c in cols.clone() {
            let mut acc = 0.0;
            for v in [up[c - 1], up[c], up[c + 1], mid[c - 1], mid[c + 1], down[c - 1], down[c], down[c + 1]] {
                acc += v / 8.0;
            }
            out[r * width + c] = acc;
        }
    }
}

struct Search<'a> {
    win: Window,
    /// The robot's cell, as a window index.
    own: u32,
    /// gains[(k-1) * cells + x]: what entering window cell x at step k adds ([`gains`]).
    gains: &'a [f64],
    /// The window's move table ([`moves`]).
    moves: &'a [u32],
    best: f64,
    first: Option<Action>,
    /// The best score per first move, by its index in `Action::ALL`.
    values: [f64; 8],
}

impl Search<'_> {
    /// Scores the sequences that continue with `a` from window cell `from` at step `k`. Every
    /// cell within `depth` moves of the robot lies in the window (it spans 2 depth).
    #[allow(clippy::too_many_arguments)]
    fn descend(&mut self, a: Action, from: u32, k: usize, d: usize, score: f64, path: &mut Vec<u32>, first: Action) {
        let to = self.moves[8 * from as usize + a.index()];
        let score = score + self.gain(to, k, path);
        if k == d {
            return self.finish(score, first);
        }
        path.push(to);
        if k + 1 == d {
            // The last step: its eight sequences in `Action::ALL` order, without the recursion.
            for b in 0..8 {
                let last = self.moves[8 * to as usize + b];
                self.finish(score + self.gain(last, d, path), first);
            }
        } else {
            for b in Action::ALL {
                self.descend(b, to, k + 1, d, score, path, first);
            }
        }
        path.pop();
    }

    /// What entering window cell `to` at step `k` adds, after the cells of `path`.
    #[inline(always)]
    fn gain(&self, to: u32, k: usize, path: &[u32]) -> f64 {
        debug_assert_ne!(to, OUTSIDE, "a cell within depth moves of the robot is in its window");
        let fresh = to != self.own && !path.contains(&to);
        if fresh && to != OUTSIDE { self.gains[(k - 1) * self.win.cells() + to as usize] } else { 0.0 }
    }

    /// A whole sequence scored `score`, starting with `first`.
    #[inline(always)]
    fn finish(&mut self, score: f64, first: Action) {
        let v = &mut self.values[first.index()];
        *v = v.max(score);
        // Strictly better only: the first sequence met (in rotated order) wins ties.
        if score > self.best + 1e-12 {
            self.best = score;
            self.first = Some(first);
        }
    }
}

#[cfg(test)]
#[path = "lookahead_tests.rs"]
mod tests;
