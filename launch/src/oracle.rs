//! The experiments' references that see the truth: a centralised oracle planner and an upper
//! bound on discounted reward that no method can exceed.
//!
//! **Oracle** (the paper's "global communication" reference taken to the limit): one planner
//! knows the true unconsumed field and every position. Each tick the robots plan in id order;
//! robot i picks the first move of the depth-`DEPTH` move sequence with the largest discounted
//! value on the true field, where cells already consumed, or claimed by the plans of robots
//! earlier in the order this tick, are worth nothing. When nothing within reach is worth
//! anything it heads for the unclaimed cell maximising `F * gamma^moves`. It is not a `Brain`
//! controller (no robot can see the truth), so it drives `World` with its own loop.
//!
//! **Upper bound**: the smaller of two bounds, each valid on its own. (a) The sum over robots of
//! the best single-robot discounted path value from its start, revisits paying again, by dynamic
//! programming over (cell, move); it ignores teammates, so it over-counts shared cells. (b) For a
//! fixed field: at move t the team enters at most N cells, each paid once, so the best is the N
//! largest values at move 1, the next N at move 2, and so on. Start cells are worth nothing (they
//! are consumed at deployment).

use marlas_agent::baselines::{chebyshev, step_towards};
use marlas_coordinator::world::{Truth, World};
use marlas_shared::config::ModelConfig;
use marlas_shared::{Action, Cell, Grid};

use crate::episode::Observer;

/// Lookahead depth of the oracle.
pub const DEPTH: usize = 3;

/// Drives `world` to its horizon with the oracle's actions.
pub fn run(world: &mut World, gamma: f64, depth: usize, obs: &mut impl Observer) {
    let grid = world.grid();
    let n = world.positions().len();
    let mut consumed = vec![false; grid.cells()];
    world.positions().iter().for_each(|&s| consumed[grid.index(s)] = true);
    while !world.done() {
        // Applies the plan's failures and counts links, as for every other method.
        let _ = world.messages();
        let active: Vec<bool> = (0..n).map(|i| world.is_active(i as u16)).collect();
        let actions = team_moves(grid, world.field().data(), &consumed, world.positions(), &active, gamma, depth);
        let rec = world.step(&actions);
        for i in 0..n {
            if world.is_active(i as u16) {
                consumed[grid.index(world.positions()[i])] = true;
            }
        }
        obs.tick(world, &rec);
    }
}

/// The oracle's move for every robot in one joint state: robots plan in id order, each on the
/// true `field` with the `consumed` cells and the cells claimed by earlier robots' plans worth
/// nothing; None for an inactive robot. This is also the teacher of `marlas train --algo dagger`.
pub fn team_moves(
    grid: Grid,
    field: &[f64],
    consumed: &[bool],
    positions: &[Cell],
    active: &[bool],
    gamma: f64,
    depth: usize,
) -> Vec<Option<Action>> {
    let mut claimed = consumed.to_vec();
    let mut actions = vec![None; positions.len()];
    for (i, action) in actions.iter_mut().enumerate() {
        if !active[i] {
            continue;
        }
        let (a, path) = plan(grid, field, &claimed, positions[i], gamma, depth);
        path.iter().for_each(|&k| claimed[k] = true);
        *action = Some(a);
    }
    actions
}

/// One robot's move and the cells its plan claims.
pub fn plan(grid: Grid, field: &[f64], claimed: &[bool], own: Cell, gamma: f64, depth: usize) -> (Action, Vec<usize>) {
    let mut best = (0.0, Action::N, Vec::new());
    let mut stack = Vec::with_capacity(depth);
    for a in Action::ALL {
        search(grid, field, claimed, own, gamma, depth, a, 0.0, 1.0, &mut stack, &mut best);
    }
    if best.0 > 0.0 {
        return (best.1, best.2);
    }
    // Nothing in reach: the unclaimed cell worth most after the trip there.
    let target = (0..grid.cells())
        .filter(|&k| !claimed[k] && field[k] > 0.0)
        .map(|k| (field[k] * gamma.powi(chebyshev(own, grid.cell_of(k)) as i32), k))
        .max_by(|a, b| a.0.total_cmp(&b.0).then(b.1.cmp(&a.1)));
    match target.and_then(|(_, k)| step_towards(own, grid.cell_of(k))) {
        Some(a) => (a, vec![grid.index(grid.step(own, a))]),
        None => (Action::N, Vec::new()),
    }
}

/// Depth-first search over move sequences that start with `first`; keeps the best (value, first
/// move, path) in `best`. A cell on the path pays once.
#[allow(clippy::too_many_arguments)]
fn search(
    grid: Grid,
    field: &[f64],
    claimed: &[bool],
    at: Cell,
    gamma: f64,
    left: usize,
    first: Action,
    value: f64,
    discount: f64,
    stack: &mut Vec<usize>,
    best: &mut (f64, Action, Vec<usize>),
) {
    if left == 0 {
        if value > best.0 {
            *best = (value, first, stack.clone());
        }
        return;
    }
    let moves: &[Action] = if stack.is_empty() { std::slice::from_ref(&first) } else { &Action::ALL };
    for &a in moves {
        let next = grid.step(at, a);
        let k = grid.index(next);
        let gain = if claimed[k] || stack.contains(&k) { 0.0 } else { field[k] * discount };
        stack.push(k);
        search(grid, field, claimed, next, gamma, left - 1, first, value + gain, discount * gamma, stack, best);
        stack.pop();
    }
}

/// An upper bound on the team's discounted reward (see the module documentation).
pub fn upper_bound(truth: &Truth, cfg: &ModelConfig, starts: &[Cell]) -> f64 {
    let h = cfg.horizon as usize;
    let first = truth.at(0);
    let grid = first.grid();
    // Values paid by move m (1-based) are those of the field at tick m.
    let fields: Vec<Vec<f64>> = match truth {
        Truth::Static(f) => vec![f.data().to_vec()],
        Truth::Varying(_) => (1..=h).map(|m| truth.at(m as u32).data().to_vec()).collect(),
    };
    let value = |m: usize, k: usize| -> f64 {
        let f = &fields[if fields.len() == 1 { 0 } else { m - 1 }];
        f[k]
    };
    let mut start_cell = vec![false; grid.cells()];
    starts.iter().for_each(|&s| start_cell[grid.index(s)] = true);
    // (a) Dynamic programming, one pass for all robots: V_{m-1}(x) = max_y gamma^(m-1) F_m(y) + V_m(y).
    let mut v = vec![0.0f64; grid.cells()];
    let mut prev = vec![0.0f64; grid.cells()];
    for m in (1..=h).rev() {
        let g = cfg.gamma.powi(m as i32 - 1);
        let gain: Vec<f64> =
            (0..grid.cells()).map(|k| if start_cell[k] { v[k] } else { g * value(m, k) + v[k] }).collect();
        for (k, p) in prev.iter_mut().enumerate() {
            let c = grid.cell_of(k);
            *p = Action::ALL.iter().map(|&a| gain[grid.index(grid.step(c, a))]).fold(gain[k], f64::max);
        }
        std::mem::swap(&mut v, &mut prev);
    }
    let dp: f64 = starts.iter().map(|&s| v[grid.index(s)]).sum();
    // (b) Each cell once, the best cells first (fixed fields only).
    if let Truth::Static(f) = truth {
        let mut vals: Vec<f64> =
            f.data().iter().enumerate().map(|(k, &x)| if start_cell[k] { 0.0 } else { x }).collect();
        vals.sort_by(|a, b| b.total_cmp(a));
        let n = starts.len();
        let sorted: f64 =
            vals.chunks(n).take(h).enumerate().map(|(m, c)| cfg.gamma.powi(m as i32) * c.iter().sum::<f64>()).sum();
        return dp.min(sorted);
    }
    dp
}

#[cfg(test)]
#[path = "oracle_tests.rs"]
mod tests;
