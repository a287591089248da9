//! The paper's metrics (section 4, "Performance Metrics"), as pure functions of what happened, and
//! the summary a run writes. How each is computed is in `docs/MODEL.md`, "Metrics".

use serde::{Deserialize, Serialize};

use marlas_shared::{Cell, Grid};

/// Per-robot discounted data reward: sum over moves t = 1..H of gamma^(t-1) * data collected at
/// move t. `data[i][t-1]` is robot i's data at move t.
pub fn discounted(data: &[Vec<f64>], gamma: f64) -> Vec<f64> {
    data.iter()
        .map(|d| {
            let mut g = 1.0;
            let mut acc = 0.0;
            for &v in d {
                acc += g * v;
                g *= gamma;
            }
            acc
        })
        .collect()
}

/// Population standard deviation.
pub fn std_dev(values: &[f64]) -> f64 {
    if values.is_empty() {
        return 0.0;
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    (values.iter().map(|v| (v - mean) * (v - mean)).sum::<f64>() / n).sqrt()
}

/// Average pair-wise overlap: the number of distinct cells two trajectories share, averaged over
/// all N(N-1)/2 pairs (0 for a single robot).
pub fn pairwise_overlap(grid: Grid, trajectories: &[Vec<Cell>]) -> f64 {
    let n = trajectories.len();
    if n < 2 {
        return 0.0;
    }
    let sets: Vec<Vec<bool>> = trajectories
        .iter()
        .map(|t| {
            let mut s = vec![false; grid.cells()];
            t.iter().for_each(|&c| s[grid.index(c)] = true);
            s
        })
        .collect();
    let mut total = 0usize;
    for i in 0..n {
        for j in i + 1..n {
            total += sets[i].iter().zip(&sets[j]).filter(|(a, b)| **a && **b).count();
        }
    }
    total as f64 / (n * (n - 1) / 2) as f64
}

/// The most data N robots could collect in H moves, bounded above by the sum of the N*H largest
/// cell values (each move enters at most one cell), start cells excluded since they are sampled at
/// deployment.
pub fn coverage_bound(values: &[f64], grid: Grid, starts: &[Cell], moves: usize) -> f64 {
    let mut v: Vec<f64> = values.to_vec();
    for &s in starts {
        v[grid.index(s)] = 0.0;
    }
    v.sort_by(|a, b| b.total_cmp(a));
    v.iter().take(moves).sum()
}

/// The summary every run writes as `summary.json`. No wall-clock fields: the same seed and
/// configuration give the same bytes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub discounted_reward: f64,
    pub discounted_reward_std: f64,
    pub pairwise_overlap: f64,
    pub overlap_percentage: f64,
    pub coverage: f64,
    pub comm_volume: f64,
    pub collected: f64,
    pub coverage_bound: f64,
    pub per_robot_discounted: Vec<f64>,
    pub robots: usize,
    pub robots_finished: usize,
    pub failed_robots: Vec<u16>,
    pub missed_actions: u64,
    pub seed: u64,
    pub controller: String,
    pub field: String,
    pub config: marlas_shared::config::ModelConfig,
    /// The resolved run spec (the same as `spec.toml`): `marlas sim --spec summary.json` re-runs
    /// the result. `World::summary` leaves it to the command that knows the spec.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spec: Option<crate::spec::RunSpec>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discounting_by_hand() {
        let d = discounted(&[vec![1.0, 1.0, 1.0], vec![0.0, 2.0]], 0.5);
        assert_eq!(d, vec![1.75, 1.0]);
        assert!((std_dev(&d) - 0.375).abs() < 1e-12);
    }

    #[test]
    fn overlap_by_hand() {
        let g = Grid::new(3, 3);
        let a = vec![Cell::new(0, 0), Cell::new(0, 1), Cell::new(0, 2), Cell::new(0, 1)];
        let b = vec![Cell::new(0, 0), Cell::new(1, 1), Cell::new(0, 2)];
        let c = vec![Cell::new(2, 2)];
        // a&b share (0,0),(0,2) = 2; a&c 0; b&c 0 -> 2/3. Revisits count once.
        assert!((pairwise_overlap(g, &[a.clone(), b, c]) - 2.0 / 3.0).abs() < 1e-12);
        assert_eq!(pairwise_overlap(g, &[a]), 0.0);
    }

    #[test]
    fn bound_takes_the_best_cells_but_not_the_starts() {
        let g = Grid::new(2, 2);
        let v = [4.0, 3.0, 2.0, 1.0];
        assert_eq!(coverage_bound(&v, g, &[Cell::new(0, 0)], 2), 5.0);
        assert_eq!(coverage_bound(&v, g, &[], 10), 10.0);
    }
}
