//! Benchmark of training throughput at the paper's defaults (N = 5, M = 40, H = 200, 30x30):
//! robot-steps per second of rollout and seconds per epoch (rollouts + gradient + Adam), on all
//! cores. Prints the figures: `cargo bench -p marlas-launch --bench train_epoch`.

use std::sync::Arc;
use std::time::Instant;

use marlas_agent::grad::Adam;
use marlas_agent::policy::Mlp;
use marlas_launch::train::rollout::rollout;
use marlas_launch::train::{Credit, epoch_gradient};
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field;
use marlas_shared::rng::{Stream, stream};
use rayon::prelude::*;

fn main() {
    let cfg = ModelConfig::default();
    let f = field::training_field();
    let mut net = Mlp::init(&Mlp::shape(), &mut stream(1, Stream::Init));
    let mut adam = Adam::new(&net, 3e-3);
    let (m, epochs) = (40u32, 5u32);
    let (mut roll_s, mut grad_s) = (0.0, 0.0);
    for epoch in 0..epochs {
        let shared = Arc::new(net.clone());
        let t = Instant::now();
        let rollouts: Vec<_> =
            (0..m).into_par_iter().map(|i| rollout(&shared, &f, &cfg, &StartRule::Random, 1, epoch, i)).collect();
        roll_s += t.elapsed().as_secs_f64();
        let t = Instant::now();
        let g = epoch_gradient(&net, &rollouts, cfg.gamma, Credit::Individual);
        adam.step(&mut net, &g);
        grad_s += t.elapsed().as_secs_f64();
    }
    let steps = f64::from(epochs * m) * cfg.agents as f64 * f64::from(cfg.horizon);
    println!("threads: {}", rayon::current_num_threads());
    println!(
        "rollout: {:.0} robot-steps/s ({:.3} s per epoch of {m} rollouts)",
        steps / roll_s,
        roll_s / f64::from(epochs)
    );
    println!("gradient + Adam: {:.3} s per epoch", grad_s / f64::from(epochs));
    println!("epoch (without validation): {:.3} s", (roll_s + grad_s) / f64::from(epochs));
}
