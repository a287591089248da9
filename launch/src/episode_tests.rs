//! The in-process swarm: determinism, the wire round trip, failures and metrics of whole episodes.

use marlas_agent::{Controller, Selection};
use marlas_coordinator::plan::{FailureKind, FailurePlan, Outage, RobotFailure};
use marlas_coordinator::world::{Status, Truth, World};
use marlas_shared::Walls;
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field;
use marlas_shared::rng::{Stream, stream};

use super::*;

fn world(seed: u64, plan: FailurePlan) -> World {
    let f = field::training_field();
    let cfg = ModelConfig { horizon: 60, ..ModelConfig::default() };
    let starts = StartRule::Random.cells(&Walls::of(&f), 5, &mut stream(seed, Stream::Starts)).unwrap();
    World::new(Truth::Static(f), cfg, starts, seed, plan)
}

fn marlas() -> Controller {
    Controller::from_name("marlas", None).unwrap()
}

#[test]
fn same_seed_same_episode_and_the_wire_changes_nothing() {
    let mut a = world(4, FailurePlan::default());
    let mut b = world(4, FailurePlan::default());
    let mut c = world(5, FailurePlan::default());
    run(&mut a, &marlas(), Selection::Argmax, true, &mut ()).unwrap();
    run(&mut b, &marlas(), Selection::Argmax, false, &mut ()).unwrap();
    run(&mut c, &marlas(), Selection::Argmax, false, &mut ()).unwrap();
    assert_eq!(a.trajectories(), b.trajectories());
    assert_eq!(a.summary("m", "f"), b.summary("m", "f"));
    assert_ne!(a.trajectories(), c.trajectories());
}

#[test]
fn communication_failure_cuts_every_link() {
    let plan = FailurePlan { comm_failure: Some(Outage { from_tick: 10, robots: None }), ..FailurePlan::default() };
    let mut w = world(1, plan);
    struct Links(Vec<usize>);
    impl Observer for Links {
        fn tick(&mut self, _w: &World, rec: &marlas_coordinator::world::TickRecord) {
            self.0.push(rec.links);
        }
    }
    let mut links = Links(Vec::new());
    let drops = run(&mut w, &marlas(), Selection::Argmax, false, &mut links).unwrap();
    assert!(links.0[10..].iter().all(|&l| l == 0), "{:?}", &links.0[10..]);
    assert!(links.0[..10].iter().any(|&l| l > 0));
    assert_eq!(drops.histories, 0);
}

#[test]
fn a_failed_robot_stops_and_the_rest_go_on() {
    let plan = FailurePlan {
        robot_failure: vec![RobotFailure { robot: 2, tick: 20, kind: FailureKind::Stop }],
        ..FailurePlan::default()
    };
    let mut w = world(2, plan);
    run(&mut w, &Controller::Greedy, Selection::Argmax, false, &mut ()).unwrap();
    assert_eq!(w.status()[2], Status::Failed(20));
    let t = &w.trajectories()[2];
    assert!(t[20..].iter().all(|&c| c == t[20]), "a stopped robot holds its cell");
    let s = w.summary("greedy", "f");
    assert_eq!(s.robots_finished, 4);
    assert_eq!(s.failed_robots, vec![2]);
    assert!(w.trajectories()[0][20..].windows(2).any(|p| p[0] != p[1]), "the others keep moving");
}

#[test]
fn learned_policy_beats_a_random_walk() {
    let mut total = [0.0; 2];
    for seed in 0..4 {
        for (k, c) in [marlas(), Controller::Random].iter().enumerate() {
            let mut w = world(seed, FailurePlan::default());
            run(&mut w, c, Selection::Argmax, false, &mut ()).unwrap();
            total[k] += w.summary("x", "f").discounted_reward;
        }
    }
    // Measured 3.82 with the shipped network; the margin (about 10%) leaves room for a retrained one.
    assert!(total[0] > 3.4 * total[1], "marlas {} vs random {}", total[0], total[1]);
}

/// The shipped network alone (stall guard off) loops on consumed cells in this episode: one robot
/// on the reef field from the row start, seed 28, found by `marlas evaluate --trials 40 --methods
/// marlas-noguard` (its `results.csv` lists the trials with a stalled robot). The stall guard takes
/// it out, and changes nothing in an episode where no robot loops. A retrained network loops
/// elsewhere or not at all: search again and update the seed.
#[test]
fn the_stall_guard_ends_a_networks_loops() {
    use marlas_shared::config::Rules;
    let marlas = Controller::from_name("marlas", None).unwrap();
    let reef = concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/data/andros_reef_lum_50.csv");
    let field = field::load_resampled(std::path::Path::new(reef), 30, 30).unwrap();
    // Under the marlas rules with exact tracking and the network alone (the loop was found so;
    // bounded tracking and the decision-time search take other paths here), with the guard (the
    // default) and without.
    let exact = Rules { forget: 0, search: 0.0, ..Rules::marlas() };
    let on = ModelConfig { rules: exact.clone(), ..ModelConfig::default() };
    let off = ModelConfig { rules: Rules { stall_guard: 0, ..exact }, ..ModelConfig::default() };
    let (_, stalled_off) = deploy(&marlas, &field, &off, &StartRule::Row, 28).unwrap();
    let (_, stalled_on) = deploy(&marlas, &field, &on, &StartRule::Row, 28).unwrap();
    assert_eq!((stalled_off, stalled_on), (1, 0));
    // Seed 0 has no loop: the guard never acts, so the episode is the same.
    let (a, sa) = deploy(&marlas, &field, &off, &StartRule::Row, 0).unwrap();
    let (b, sb) = deploy(&marlas, &field, &on, &StartRule::Row, 0).unwrap();
    assert_eq!((sa, sb), (0, 0));
    assert_eq!(a.discounted_reward, b.discounted_reward);
}
