//! The difference reward (`--credit difference`): what a robot's move added to the team's
//! discounted data, against the counterfactual team that lacks it and keeps the others' paths.
//!
//! A robot that enters an unconsumed cell k at tick t collects d = v_k / c (c robots entered it
//! at that tick). Without that robot, and with every other trajectory as it was:
//! - if another robot entered k at the same tick, it would have collected the robot's share
//!   too, so the team loses nothing: the move's data is worth 0 to the team;
//! - otherwise, if another robot first stands on k at a later tick t', it would have collected
//!   v_k then, worth `gamma^(t'-t) v_k` at t: the move is worth `d - gamma^(t'-t) v_k`;
//! - otherwise it is worth d, as under individual credit.
//!
//! The revisit and collision terms of the robot's reward are its own, as under individual
//! credit. Individual credit pays a robot in full for winning a race to a cell a teammate was
//! about to take; the difference reward pays it only the time it saved, so it rewards going
//! where no teammate is going (Wolpert and Tumer's difference rewards, with the common
//! approximation that the others' paths stay as they were; `docs/TRAINING.md`, "What training does").

use super::rollout::NOWHERE;

/// Each robot's per-tick difference reward. `reward[i][t]` is robot i's training reward at
/// tick t, `data[i][t]` the data it collected there and `cells[i][t]` the cell it stood on
/// after that tick's move ([`NOWHERE`] for a failed robot, which visits nothing); `gamma`
/// discounts the later visit back to tick t.
pub fn difference(reward: &[Vec<f64>], data: &[Vec<f64>], cells: &[Vec<u32>], gamma: f64) -> Vec<Vec<f64>> {
    // Every (cell, tick, robot) of a robot still active, sorted: the visits of one cell are then
    // together and in tick order.
    let mut visits: Vec<(u32, usize, usize)> = cells
        .iter()
        .enumerate()
        .flat_map(|(i, row)| row.iter().enumerate().map(move |(t, &k)| (k, t, i)))
        .filter(|v| v.0 != NOWHERE)
        .collect();
    visits.sort_unstable();
    let mut out: Vec<Vec<f64>> = reward.to_vec();
    for cell in visits.chunk_by(|a, b| a.0 == b.0) {
        credit_cell(cell, data, gamma, &mut out);
    }
    out
}

/// Applies the counterfactual to every data-collecting visit of one cell (`visits` in tick
/// order).
fn credit_cell(visits: &[(u32, usize, usize)], data: &[Vec<f64>], gamma: f64, out: &mut [Vec<f64>]) {
    for (j, &(_, t, i)) in visits.iter().enumerate() {
        let d = data[i][t];
        if d <= 0.0 {
            continue;
        }
        if visits.iter().any(|v| v.1 == t && v.2 != i && data[v.2][t] > 0.0) {
            out[i][t] -= d;
            continue;
        }
        // Alone on the cell, its share d is the cell's whole value.
        if let Some(&(_, later, _)) = visits[j + 1..].iter().find(|v| v.1 > t && v.2 != i) {
            let steps = i32::try_from(later - t).unwrap_or(i32::MAX);
            out[i][t] -= gamma.powi(steps) * d;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn a_cell_no_teammate_reaches_is_worth_its_data() {
        // Robot 0 takes cell 7 (value 2) at tick 0, robot 1 never goes there.
        let r = difference(
            &[vec![2.0, -0.1], vec![0.5, 0.0]],
            &[vec![2.0, 0.0], vec![0.5, 0.0]],
            &[vec![7, 7], vec![3, 4]],
            0.9,
        );
        // Robot 0's revisit penalty at tick 1 is its own.
        assert_eq!(r, vec![vec![2.0, -0.1], vec![0.5, 0.0]]);
    }

    #[test]
    fn winning_a_race_is_worth_only_the_time_saved() {
        // Robot 0 takes cell 7 (value 2) at tick 1; robot 1 stands on it at tick 3 and, the cell
        // consumed, pays the revisit penalty. Without robot 0, robot 1 would have collected 2 at
        // tick 3: worth 0.81 * 2 at tick 1.
        let reward = vec![vec![0.0, 2.0, 0.0, 0.0], vec![0.0, 0.0, 0.0, -0.1]];
        let data = vec![vec![0.0, 2.0, 0.0, 0.0], vec![0.0; 4]];
        let cells = vec![vec![1, 7, 8, 9], vec![4, 5, 6, 7]];
        let r = difference(&reward, &data, &cells, 0.9);
        assert!(close(r[0][1], 2.0 - 0.81 * 2.0), "{r:?}");
        assert_eq!(r[1], reward[1], "the later visitor's reward is its own");
        assert_eq!((r[0][0], r[0][2]), (0.0, 0.0));
    }

    #[test]
    fn sharing_a_cell_at_the_same_tick_adds_nothing_and_own_returns_do_not_count() {
        // Both robots enter cell 7 (value 2) at tick 0, a share of 1 each: each adds nothing.
        // Robot 0 comes back to cell 5 it took at tick 1; its own return is not a teammate's.
        let reward = vec![vec![1.0, 0.5, 0.0, -0.1], vec![1.0, 0.0, 0.0, 0.0]];
        let data = vec![vec![1.0, 0.5, 0.0, 0.0], vec![1.0, 0.0, 0.0, 0.0]];
        let cells = vec![vec![7, 5, 6, 5], vec![7, 8, 9, 10]];
        let r = difference(&reward, &data, &cells, 0.9);
        assert_eq!(r[0], vec![0.0, 0.5, 0.0, -0.1]);
        assert_eq!(r[1], vec![0.0, 0.0, 0.0, 0.0]);
    }

    #[test]
    fn a_failed_robot_parked_on_the_cell_is_no_later_visitor() {
        // Robot 1 failed on cell 7 before tick 0: it holds the cell but is nowhere for the credit,
        // so robot 0, which takes cell 7 at tick 0, keeps its whole data.
        let reward = vec![vec![2.0, 0.0], vec![0.0, 0.0]];
        let data = vec![vec![2.0, 0.0], vec![0.0, 0.0]];
        let cells = vec![vec![7, 8], vec![NOWHERE, NOWHERE]];
        assert_eq!(difference(&reward, &data, &cells, 0.9), reward);
        // Had it been active there at tick 1, robot 0's move would have saved it one tick.
        let r = difference(&reward, &data, &[vec![7, 8], vec![6, 7]], 0.9);
        assert!(close(r[0][0], 2.0 - 0.9 * 2.0), "{r:?}");
    }

    #[test]
    fn only_the_first_later_visitor_counts() {
        // Robot 0 takes cell 7 at tick 0; robot 1 is there at tick 2 and robot 2 at tick 1.
        let reward = vec![vec![3.0, 0.0, 0.0], vec![0.0, 0.0, -0.1], vec![0.0, -0.1, 0.0]];
        let data = vec![vec![3.0, 0.0, 0.0], vec![0.0; 3], vec![0.0; 3]];
        let cells = vec![vec![7, 1, 2], vec![5, 6, 7], vec![8, 7, 9]];
        let r = difference(&reward, &data, &cells, 0.5);
        assert!(close(r[0][0], 3.0 - 0.5 * 3.0), "{r:?}");
    }
}
