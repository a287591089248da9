//! DARP on small maps: regions connected and within the share tolerance, including starts in the
//! same cell and one or two cells apart (where the public Python DARP oscillates), and a clear
//! error instead of a hang when the iteration cap is hit.

use super::*;
use crate::baselines::grid_util::components;

fn c(r: u16, col: u16) -> Cell {
    Cell::new(r, col)
}

/// Runs DARP and checks every property of a valid partition; returns it.
fn valid(grid: Grid, starts: &[Cell], seed: u64) -> Partition {
    let p = partition(grid, starts, &DarpParams::default(), seed)
        .unwrap_or_else(|e| panic!("{}x{} starts {starts:?}: {e}", grid.h, grid.w));
    let n = starts.len();
    assert_eq!(p.owner.len(), grid.cells());
    assert_eq!(p.counts.iter().sum::<usize>(), grid.cells());
    let tol = (0.01 * p.fair).max(1.0);
    for i in 0..n {
        assert!(
            (p.counts[i] as f64 - p.fair).abs() <= tol,
            "robot {i} has {} cells, fair {:.1} +- {tol:.1} ({starts:?})",
            p.counts[i],
            p.fair
        );
        let pieces = components(grid, &p.owner, i as u16);
        assert_eq!(pieces.len(), 1, "robot {i}'s region is in {} pieces ({starts:?})", pieces.len());
    }
    // A robot alone in its start cell owns it (a shared start cell is left to the weights).
    for (i, &s) in starts.iter().enumerate() {
        let o = usize::from(p.owner[grid.index(s)]);
        if starts.iter().filter(|&&t| t == s).count() == 1 {
            assert_eq!(o, i, "robot {i} does not own its start {s}");
        }
    }
    p
}

#[test]
fn small_maps_with_spread_starts() {
    valid(Grid::new(6, 6), &[c(0, 0), c(5, 5)], 1);
    valid(Grid::new(6, 6), &[c(0, 0), c(5, 5), c(0, 5)], 2);
    valid(Grid::new(6, 6), &[c(0, 0), c(5, 5), c(0, 5), c(5, 0)], 3);
    valid(Grid::new(10, 10), &[c(2, 3), c(7, 7), c(1, 8)], 4);
    valid(Grid::new(10, 10), &[c(4, 4), c(5, 5), c(0, 9), c(9, 0)], 5);
}

#[test]
fn starts_one_or_two_cells_apart() {
    for seed in 0..4 {
        valid(Grid::new(10, 10), &[c(0, 0), c(0, 1)], seed);
        valid(Grid::new(10, 10), &[c(0, 0), c(0, 2)], seed);
        valid(Grid::new(10, 10), &[c(4, 4), c(5, 5), c(4, 6)], seed);
        valid(Grid::new(6, 6), &[c(2, 2), c(2, 3), c(3, 2), c(3, 3)], seed);
        valid(Grid::new(10, 10), &[c(0, 0), c(0, 2), c(0, 4), c(0, 6)], seed);
    }
}

#[test]
fn starts_in_the_same_cell() {
    for seed in 0..4 {
        valid(Grid::new(10, 10), &[c(0, 0), c(0, 0)], seed);
        valid(Grid::new(10, 10), &[c(5, 5), c(5, 5), c(5, 5)], seed);
        valid(Grid::new(6, 6), &[c(0, 0); 4], seed);
        valid(Grid::new(10, 10), &[c(0, 9), c(0, 9), c(3, 3)], seed);
    }
}

#[test]
fn the_experiment_settings_converge() {
    valid(Grid::new(30, 30), &[c(0, 0); 5], 0);
    let row: Vec<Cell> = (0..5).map(|i| c(0, 2 * i)).collect();
    valid(Grid::new(30, 30), &row, 0);
    valid(Grid::new(26, 26), &[c(0, 0); 2], 0);
}

#[test]
fn team_size_settings_converge() {
    for (side, n, seed) in [(40, 5, 0), (57, 10, 0), (70, 15, 0), (80, 20, 0), (80, 20, 7)] {
        let t = std::time::Instant::now();
        let p = valid(Grid::new(side, side), &vec![c(0, 0); n], seed);
        eprintln!("{side}x{side} N={n}: {} iterations, {:?}", p.iterations, t.elapsed());
    }
}

#[test]
fn same_seed_same_partition() {
    let s = [c(1, 1), c(1, 2), c(8, 8)];
    let a = partition(Grid::new(10, 10), &s, &DarpParams::default(), 9).unwrap();
    let b = partition(Grid::new(10, 10), &s, &DarpParams::default(), 9).unwrap();
    assert_eq!(a, b);
}

#[test]
fn the_cap_gives_a_clear_error_not_a_hang() {
    let p = DarpParams { max_iter: 1, ..DarpParams::default() };
    let e = partition(Grid::new(10, 10), &[c(0, 0), c(0, 0), c(0, 1)], &p, 0).unwrap_err();
    assert!(matches!(e, DarpError::NoConvergence { iterations: 1, .. }), "{e}");
    assert!(e.to_string().contains("did not converge in 1 iterations"), "{e}");
    assert_eq!(partition(Grid::new(2, 2), &[c(0, 0); 5], &p, 0), Err(DarpError::TooManyRobots { robots: 5, cells: 4 }));
    assert_eq!(partition(Grid::new(2, 2), &[], &p, 0), Err(DarpError::NoRobots));
    assert_eq!(partition(Grid::new(2, 2), &[c(3, 0)], &p, 0), Err(DarpError::StartOutside(c(3, 0))));
}

#[test]
fn weights_stay_finite_on_hard_cases() {
    // Many robots in one corner of a thin strip: the hardest case for weights.
    let r = partition(Grid::new(3, 40), &[c(0, 0); 6], &DarpParams::default(), 0);
    match r {
        Ok(p) => assert_eq!(p.counts.iter().sum::<usize>(), 120),
        Err(DarpError::NoConvergence { worst_gap, .. }) => assert!(worst_gap.is_finite()),
        Err(e) => panic!("{e}"),
    }
}
