//! The bound is above every method on random small fields, and the oracle beats a random walk.

use marlas_agent::{Controller, Selection};
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::world::{Truth, World};
use marlas_shared::Walls;
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::{self, Field};
use marlas_shared::rng::{Stream, stream};
use rand::Rng as _;

use super::*;
use crate::episode;

fn random_field(seed: u64, h: usize, w: usize) -> Field {
    let mut rng = stream(seed, Stream::Field);
    let data: Vec<f64> =
        (0..h * w).map(|_| if rng.random::<f64>() < 0.3 { rng.random::<f64>() } else { 0.0 }).collect();
    Field::new(h, w, data).unwrap()
}

fn setting(seed: u64) -> (Truth, ModelConfig, Vec<marlas_shared::Cell>) {
    let f =
        if seed.is_multiple_of(2) { random_field(seed, 8, 9) } else { field::mixture_of_gaussians(10, 10, 3, seed) };
    let cfg =
        ModelConfig { agents: 3, horizon: 25, comm_radius: 4.0, sense_radius: Some(4.0), ..ModelConfig::default() };
    let rule = if seed.is_multiple_of(3) { StartRule::Corner } else { StartRule::Random };
    let starts = rule.cells(&Walls::of(&f), 3, &mut stream(seed, Stream::Starts)).unwrap();
    (Truth::Static(f), cfg, starts)
}

fn brain_reward(name: &str, seed: u64) -> f64 {
    let (truth, cfg, starts) = setting(seed);
    let mut w = World::new(truth, cfg, starts, seed, FailurePlan::default());
    let c = Controller::from_name(name, None).unwrap();
    episode::run(&mut w, &c, Selection::Argmax, false, &mut ()).unwrap();
    w.summary(name, "t").discounted_reward
}

fn oracle_reward(seed: u64) -> f64 {
    let (truth, cfg, starts) = setting(seed);
    let gamma = cfg.gamma;
    let mut w = World::new(truth, cfg, starts, seed, FailurePlan::default());
    run(&mut w, gamma, DEPTH, &mut ());
    w.summary("oracle", "t").discounted_reward
}

#[test]
fn the_bound_is_above_every_method() {
    for seed in 0..6 {
        let (truth, cfg, starts) = setting(seed);
        let bound = upper_bound(&truth, &cfg, &starts);
        assert!(bound > 0.0);
        for name in ["marlas", "marlas-blind", "independent", "greedy", "random", "darp", "maxima", "lookahead"] {
            let r = brain_reward(name, seed);
            assert!(r <= bound + 1e-9, "{name} seed {seed}: {r} > bound {bound}");
        }
        let o = oracle_reward(seed);
        assert!(o <= bound + 1e-9, "oracle seed {seed}: {o} > bound {bound}");
    }
}

#[test]
fn the_bound_is_tight_for_one_robot_on_a_line() {
    // One robot at the west end of a 1x5 strip of ones: it can take one new cell per move.
    let f = Field::new(1, 5, vec![1.0; 5]).unwrap();
    let cfg = ModelConfig { agents: 1, horizon: 3, gamma: 0.5, ..ModelConfig::default() };
    let b = upper_bound(&Truth::Static(f), &cfg, &[marlas_shared::Cell::new(0, 0)]);
    assert!((b - 1.75).abs() < 1e-12, "{b}");
}

#[test]
fn the_oracle_beats_random() {
    let (mut o, mut r) = (0.0, 0.0);
    for seed in 0..6 {
        o += oracle_reward(seed);
        r += brain_reward("random", seed);
    }
    // Measured 2.54 (both deterministic for these seeds); 5% margin.
    assert!(o > 2.4 * r, "oracle {o} vs random {r}");
}
