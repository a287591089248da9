//! A coverage path inside one region: from the robot's start, a walk that enters every cell of
//! the region, with 8-connected steps.
//!
//! Instead of the classic spanning-tree coverage on a 2x-coarse grid (which needs regions made of
//! whole 2x2 blocks, and DARP's regions on odd-sized or 8-connected grids are not), this is a
//! depth-first walk: step to an unvisited neighbour in the region, preferring the one with the
//! fewest unvisited neighbours (Warnsdorff's rule, which leaves few holes to come back for) and
//! then the higher prior; when none is left, take the shortest in-region path to the nearest
//! unvisited cell. Every cell is visited because the region is connected and the walk only ends
//! when none is left. A robot whose start is outside its region (robots sharing a start cell)
//! first walks straight to the region's nearest cell.

use marlas_shared::{Cell, Grid};

use super::grid_util::{neighbours, path_to};

/// The positions of the walk, starting with `start`. `region[k]` marks the region's cells; the
/// region must be 8-connected (cells it cannot reach are left out). `passable[k]` marks the
/// cells the walk may cross (false only on walls): it walks in through them, and when walls cut
/// the region into pieces it crosses from piece to piece through them.
pub fn coverage_path(grid: Grid, region: &[bool], passable: &[bool], start: Cell, prior: &[f64]) -> Vec<Cell> {
    let walled = passable.iter().any(|&p| !p);
    let mut path = vec![start];
    let mut cur = grid.index(start);
    let mut visited = vec![false; grid.cells()];
    let mut left = region.iter().filter(|b| **b).count();
    if left == 0 {
        return path;
    }
    if region[cur] {
        visited[cur] = true;
        left -= 1;
    } else {
        let Some(way) = path_to(grid, cur, passable, |k| region[k]) else {
            return path;
        };
        for &k in &way {
            path.push(grid.cell_of(k));
            if region[k] && !visited[k] {
                visited[k] = true;
                left -= 1;
            }
        }
        cur = *way.last().expect("non-empty path");
    }
    while left > 0 {
        let free = |k: usize| neighbours(grid, k).filter(|&y| region[y] && !visited[y]).count();
        let next = neighbours(grid, cur)
            .filter(|&y| region[y] && !visited[y])
            .min_by(|&a, &b| free(a).cmp(&free(b)).then(prior[b].total_cmp(&prior[a])));
        let way = match next {
            Some(y) => vec![y],
            None => match path_to(grid, cur, region, |k| region[k] && !visited[k])
                .or_else(|| walled.then(|| path_to(grid, cur, passable, |k| region[k] && !visited[k])).flatten())
            {
                Some(w) => w,
                None => break,
            },
        };
        for &k in &way {
            path.push(grid.cell_of(k));
            // A way across walls may pass cells of other regions: only the region's count.
            if region[k] && !visited[k] {
                visited[k] = true;
                left -= 1;
            }
        }
        cur = *way.last().expect("non-empty path");
    }
    path
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(grid: Grid, region: &[bool], start: Cell) -> Vec<Cell> {
        let prior: Vec<f64> = (0..grid.cells()).map(|k| (k % 7) as f64).collect();
        let path = coverage_path(grid, region, &vec![true; grid.cells()], start, &prior);
        assert_eq!(path[0], start);
        for w in path.windows(2) {
            assert!(grid.action_between(w[0], w[1]).is_some(), "{} -> {} is not one move", w[0], w[1]);
        }
        for (k, &inside) in region.iter().enumerate() {
            if inside {
                assert!(path.contains(&grid.cell_of(k)), "cell {} never visited", grid.cell_of(k));
            }
        }
        path
    }

    #[test]
    fn covers_a_full_grid_and_an_awkward_region() {
        let g = Grid::new(7, 9);
        let full = vec![true; g.cells()];
        let p = check(g, &full, Cell::new(3, 4));
        // Warnsdorff keeps backtracking small: measured 63 steps for the 63 cells; 10% margin.
        assert!(p.len() <= g.cells() + g.cells() / 10, "{} steps for {} cells", p.len(), g.cells());
        // A ring with a diagonal-only joint: 8-connected but not 4-connected.
        let mut ring = vec![false; g.cells()];
        for (k, r) in ring.iter_mut().enumerate() {
            let c = g.cell_of(k);
            *r = (c.row == 0 || c.col == 0 || c.row == 6 || c.col == 8) && !(c.row == 0 && c.col == 4);
        }
        ring[g.index(Cell::new(1, 4))] = true;
        ring[g.index(Cell::new(0, 3))] = false;
        check(g, &ring, Cell::new(6, 8));
    }

    #[test]
    fn a_start_outside_the_region_walks_in_first() {
        let g = Grid::new(6, 6);
        let region: Vec<bool> = (0..g.cells()).map(|k| g.cell_of(k).col >= 3).collect();
        let p = check(g, &region, Cell::new(0, 0));
        assert_eq!(p[1], Cell::new(0, 1));
    }

    #[test]
    fn walls_split_a_region_and_are_never_entered() {
        // Column 3 is a wall except at row 5; the region is every other cell.
        let g = Grid::new(6, 7);
        let passable: Vec<bool> = (0..g.cells()).map(|k| k % 7 != 3 || k / 7 == 5).collect();
        let region: Vec<bool> = passable.iter().enumerate().map(|(k, &p)| p && k / 7 < 5).collect();
        let path = coverage_path(g, &region, &passable, Cell::new(0, 0), &vec![1.0; g.cells()]);
        for w in path.windows(2) {
            assert!(g.action_between(w[0], w[1]).is_some());
        }
        assert!(path.iter().all(|&c| passable[g.index(c)]), "entered a wall");
        for (k, &inside) in region.iter().enumerate() {
            assert!(!inside || path.contains(&g.cell_of(k)), "cell {} never visited", g.cell_of(k));
        }
    }
}
