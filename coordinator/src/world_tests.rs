//! The world's rules, worked by hand on tiny fields: rewards and their discounting, consumption
//! (a cell's data is collected once, split among the active robots that reach it together), the
//! collision penalty beta_col, walls, failed robots, links, and the sensing noise rates.

use super::*;
use marlas_shared::Action::{E, N, NE, SE, W};

/// A model with the numbers these tests work by hand: gamma 0.5, revisit penalty -0.1,
/// beta_col -2, no sensing noise.
fn cfg(agents: usize) -> ModelConfig {
    ModelConfig {
        agents,
        horizon: 50,
        gamma: 0.5,
        revisit_penalty: -0.1,
        beta_col: -2.0,
        false_positive: 0.0,
        false_negative: 0.0,
        comm_radius: 10.0,
        sense_radius: None,
        ..ModelConfig::default()
    }
}

/// One row of cells with these values.
fn row(values: &[f64]) -> Field {
    Field::new(1, values.len(), values.to_vec()).unwrap()
}

fn world(field: Field, cfg: ModelConfig, starts: &[(u16, u16)]) -> World {
    let starts = starts.iter().map(|&(r, c)| Cell::new(r, c)).collect();
    World::new(Truth::Static(field), cfg, starts, 7, FailurePlan::default())
}

fn go(w: &mut World, actions: &[Action]) -> TickRecord {
    w.messages();
    w.step(&actions.iter().map(|&a| Some(a)).collect::<Vec<_>>())
}

const EPS: f64 = 1e-12;

#[test]
fn a_robot_collects_each_cell_once_and_rewards_are_discounted() {
    // Start on 0.5 (consumed at the start, never paid), then 1, then 2, then the edge holds it
    // on the consumed 2, then back onto the consumed 1.
    let mut w = world(row(&[0.5, 1.0, 2.0]), cfg(1), &[(0, 0)]);
    assert_eq!(w.consumed(), &[true, false, false]);
    let paid: Vec<(f64, f64)> = [E, E, E, W]
        .iter()
        .map(|&a| {
            let r = go(&mut w, &[a]);
            (r.data[0], r.reward[0])
        })
        .collect();
    assert_eq!(paid, vec![(1.0, 1.0), (2.0, 2.0), (0.0, -0.1), (0.0, -0.1)]);
    assert_eq!(w.consumed(), &[true, true, true]);
    assert_eq!(w.positions(), &[Cell::new(0, 1)]);
    // Discounted data (the metric, no penalty): 1 + 0.5 * 2 = 2; undiscounted 3.
    assert!((w.discounted_so_far() - 2.0).abs() < EPS);
    assert!((w.collected_so_far() - 3.0).abs() < EPS);
    assert_eq!(w.collected_by_robot(), vec![3.0]);
    let s = w.summary("test", "row");
    assert!((s.discounted_reward - 2.0).abs() < EPS);
    assert!((s.collected - 3.0).abs() < EPS);
    // Only the start cell's 0.5 was never collected, and it is consumed: nothing remains.
    assert_eq!(w.remaining_value(), 0.0);
    assert_eq!(w.tick(), 4);
}

#[test]
fn robots_reaching_a_cell_together_split_its_data_and_pay_the_collision_penalty() {
    // Robots at 0 and 2 both move onto cell 1 (value 3): each collects 1.5 and pays beta_col
    // once (one other robot there): 1.5 - 2 = -0.5. The cell's data is collected once in all.
    let mut w = world(row(&[1.0, 3.0, 1.0]), cfg(2), &[(0, 0), (0, 2)]);
    let r = go(&mut w, &[E, W]);
    assert_eq!(r.data, vec![1.5, 1.5]);
    assert_eq!(r.reward, vec![-0.5, -0.5]);
    assert_eq!(r.collisions, 1);
    assert!((r.collected_total - 3.0).abs() < EPS);
    // Held together on the consumed cell (a move off a one-row grid is clamped): revisit
    // penalty plus the collision, 0 data.
    let r = go(&mut w, &[N, N]);
    assert_eq!(r.data, vec![0.0, 0.0]);
    assert_eq!(r.reward, vec![-2.1, -2.1]);
    assert_eq!(r.collisions, 1);
    // Apart again, back on their own (consumed) start cells: no collision.
    let r = go(&mut w, &[W, E]);
    assert_eq!(r.reward, vec![-0.1, -0.1]);
    assert_eq!(r.collisions, 0);
    assert!((w.collected_so_far() - 3.0).abs() < EPS);
}

#[test]
fn three_robots_on_one_cell_count_three_collisions_and_pay_for_two_others_each() {
    let field = Field::new(2, 2, vec![0.0, 6.0, 0.0, 0.0]).unwrap();
    let mut w = world(field, cfg(3), &[(0, 0), (1, 1), (1, 0)]);
    // Onto (0,1): from (0,0) east, from (1,1) north, from (1,0) north-east.
    let r = go(&mut w, &[E, N, NE]);
    assert_eq!(r.data, vec![2.0, 2.0, 2.0]);
    assert_eq!(r.reward, vec![2.0 - 4.0; 3]);
    assert_eq!(r.collisions, 3);
    // beta_col = 0 turns the penalty off: the same move pays the data share alone.
    let field = Field::new(2, 2, vec![0.0, 6.0, 0.0, 0.0]).unwrap();
    let mut w = world(field, ModelConfig { beta_col: 0.0, ..cfg(3) }, &[(0, 0), (1, 1), (1, 0)]);
    let r = go(&mut w, &[E, N, NE]);
    assert_eq!(r.reward, vec![2.0; 3]);
    assert_eq!(r.collisions, 3);
}

#[test]
fn a_failed_robot_collects_nothing_but_still_occupies_its_cell() {
    // Robot 1 fails in cell 1 (consumed: it started there) and its action is ignored; robot 0
    // moves onto it and pays the revisit penalty and the collision with the robot standing there.
    let mut w = world(row(&[0.0, 4.0, 0.0]), cfg(2), &[(0, 0), (0, 1)]);
    w.mark_failed(1);
    assert!(!w.is_active(1));
    let r = go(&mut w, &[E, E]);
    assert_eq!(w.positions(), &[Cell::new(0, 1), Cell::new(0, 1)]);
    assert_eq!(r.data, vec![0.0, 0.0]);
    assert_eq!(r.reward, vec![-0.1 - 2.0, 0.0]);
    assert_eq!(r.collisions, 1, "the meeting is counted as it is paid for");
    assert_eq!(r.active, 1);
    assert_eq!(w.status()[1], Status::Failed(0));
    // Failed robots get no message.
    assert!(w.messages().iter().all(|(i, _)| *i == 0));
}

#[test]
fn a_missing_action_holds_the_robot_and_is_counted() {
    let mut w = world(row(&[0.0, 1.0]), cfg(1), &[(0, 0)]);
    w.messages();
    let r = w.step(&[None]);
    assert_eq!(r.missed, vec![0]);
    assert_eq!(r.reward, vec![-0.1]);
    assert_eq!(w.positions(), &[Cell::new(0, 0)]);
    assert_eq!(w.summary("test", "row").missed_actions, 1);
}

#[test]
fn a_move_into_a_wall_holds_the_robot_on_its_consumed_cell() {
    // 1x3 with the middle cell nodata.
    let f = Field::with_nodata(1, 3, vec![1.0, 9.0, 1.0], vec![false, true, false]).unwrap();
    let mut w = world(f, cfg(1), &[(0, 0)]);
    let r = go(&mut w, &[E]);
    assert_eq!(w.positions(), &[Cell::new(0, 0)]);
    assert_eq!((r.data[0], r.reward[0]), (0.0, -0.1));
    // A diagonal off a one-row grid is clamped onto the same wall.
    let r = go(&mut w, &[SE]);
    assert_eq!(w.positions(), &[Cell::new(0, 0)]);
    assert_eq!(r.reward[0], -0.1);
}

#[test]
fn links_join_robots_within_the_communication_radius_boundary_included() {
    let field = Field::zeros(1, 10);
    let mut w = world(field, ModelConfig { comm_radius: 3.0, ..cfg(3) }, &[(0, 0), (0, 3), (0, 7)]);
    w.messages();
    assert_eq!(w.links(), &[vec![1], vec![0], vec![]]);
    // Robot 2 steps to column 6, 3 from robot 1.
    w.step(&[Some(N), Some(N), Some(W)]);
    w.messages();
    assert_eq!(w.links(), &[vec![1], vec![0, 2], vec![1]]);
}

/// Robot 0's detections of robot 1 in each of `draws` observations at tick 0.
fn detections(w: &mut World, draws: usize) -> Vec<Vec<Cell>> {
    (0..draws)
        .map(|_| {
            let msgs = w.messages();
            let WorldMsg::Observe(obs) = &msgs[0].1 else { panic!("robot 0 is running") };
            obs.detections.iter().find(|d| d.robot == 1).map(|d| d.cells.clone()).unwrap_or_default()
        })
        .collect()
}

#[test]
fn without_noise_a_teammate_is_seen_exactly_within_the_sensing_radius() {
    let field = Field::zeros(1, 10);
    let c = ModelConfig { sense_radius: Some(3.0), ..cfg(2) };
    let mut near = world(field.clone(), c.clone(), &[(0, 0), (0, 3)]);
    assert!(detections(&mut near, 5).iter().all(|d| d == &[Cell::new(0, 3)]));
    let mut far = world(field, c, &[(0, 0), (0, 4)]);
    assert!(detections(&mut far, 5).iter().all(Vec::is_empty));
}

#[test]
fn a_teammate_in_range_is_missed_at_the_false_negative_rate() {
    let c = ModelConfig { false_negative: 0.2, sense_radius: Some(2.0), ..cfg(2) };
    let mut w = world(Field::zeros(5, 5), c, &[(2, 2), (2, 3)]);
    let draws = 20_000;
    let seen = detections(&mut w, draws);
    assert!(seen.iter().all(|d| d.is_empty() || d == &[Cell::new(2, 3)]), "no false positive at rate 0");
    let missed = seen.iter().filter(|d| d.is_empty()).count() as f64 / draws as f64;
    // Standard error sqrt(0.2 * 0.8 / 20000) = 0.0028: the tolerance is about 5 of them.
    assert!((missed - 0.2).abs() < 0.015, "missed {missed}");
}

#[test]
fn every_other_disk_cell_reads_occupied_at_the_false_positive_rate() {
    // Robot 0 in the middle of a 21x21 grid, radius 3: its disk holds 29 cells. Robot 1 is far
    // outside it, so every detected cell is a false positive.
    let c = ModelConfig { false_positive: 0.02, sense_radius: Some(3.0), ..cfg(2) };
    let mut w = world(Field::zeros(21, 21), c, &[(10, 10), (0, 0)]);
    let disk: Vec<Cell> = (7..=13u16)
        .flat_map(|r| (7..=13u16).map(move |col| Cell::new(r, col)))
        .filter(|x| x.distance(Cell::new(10, 10)) <= 3.0)
        .collect();
    assert_eq!(disk.len(), 29);
    let draws = 20_000;
    let seen = detections(&mut w, draws);
    let mut hits = vec![0usize; disk.len()];
    for d in &seen {
        let mut sorted = d.clone();
        sorted.dedup();
        assert_eq!(&sorted, d, "cells sorted, each once");
        for cell in d {
            let k = disk.iter().position(|x| x == cell).unwrap_or_else(|| panic!("{cell} is outside the disk"));
            hits[k] += 1;
        }
    }
    let total: usize = hits.iter().sum();
    let rate = total as f64 / (draws * disk.len()) as f64;
    // Standard error sqrt(0.02 * 0.98 / 580000) = 0.00018: the tolerance is about 5 of them.
    assert!((rate - 0.02).abs() < 0.001, "rate {rate}");
    // No cell of the disk is favoured: each within 6 standard errors (sqrt(400 * 0.98) = 20) of
    // its expected 400 hits.
    assert!(hits.iter().all(|&h| h.abs_diff(400) < 120), "{hits:?}");
}

#[test]
fn a_teammates_true_cell_is_never_a_false_positive_twice() {
    // fp 0.3 on a 3x3 disk around robot 0 with robot 1 inside and fn 0: robot 1's cell is in
    // every reading exactly once, the other cells at rate fp.
    let c = ModelConfig { false_positive: 0.3, sense_radius: Some(1.5), ..cfg(2) };
    let mut w = world(Field::zeros(3, 3), c, &[(1, 1), (0, 0)]);
    let draws = 10_000;
    let seen = detections(&mut w, draws);
    assert!(seen.iter().all(|d| d.iter().filter(|&&x| x == Cell::new(0, 0)).count() == 1));
    let others: usize = seen.iter().map(|d| d.len() - 1).sum();
    // 8 other cells: expected 0.3 * 8 = 2.4 per reading; standard error of the rate
    // sqrt(0.3 * 0.7 / 80000) = 0.0016, tolerance about 5 of them.
    let rate = others as f64 / (draws * 8) as f64;
    assert!((rate - 0.3).abs() < 0.008, "rate {rate}");
}

#[test]
fn the_same_seed_draws_the_same_noise() {
    let c = ModelConfig { false_positive: 0.05, false_negative: 0.3, sense_radius: Some(2.0), ..cfg(2) };
    let mut a = world(Field::zeros(6, 6), c.clone(), &[(2, 2), (3, 3)]);
    let mut b = world(Field::zeros(6, 6), c, &[(2, 2), (3, 3)]);
    assert_eq!(detections(&mut a, 200), detections(&mut b, 200));
}
