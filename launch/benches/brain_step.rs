//! Benchmark of one brain step (observe, receive the linked teammates' histories, decide: filters,
//! belief map, features, policy, avoidance) for one robot, on one core. Prints the figures:
//! `cargo bench -p marlas-launch --bench brain_step`.

use std::time::Instant;

use marlas_agent::{Brain, Controller, Selection};
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::world::{Truth, World};
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field;
use marlas_shared::protocol::coordinator_to_agent::WorldMsg;
use marlas_shared::rng::{Stream, stream};

fn bench(h: usize, agents: usize, history: usize, episodes: u64) {
    let f = field::mixture_of_gaussians(h, h, 6, 7);
    let cfg = ModelConfig { agents, history_len: history, ..ModelConfig::default() };
    let controller = Controller::from_name("marlas", None).expect("shipped policy");
    let mut samples: Vec<f64> = Vec::new();
    for seed in 0..episodes {
        let starts = StartRule::Random.cells(f.grid(), agents, &mut stream(seed, Stream::Starts)).expect("fits");
        let mut world = World::new(Truth::Static(f.clone()), cfg.clone(), starts, seed, FailurePlan::default());
        let setup = world.setup("marlas");
        let mut brains: Vec<Brain> = (0..agents as u16)
            .map(|i| Brain::new(i, &setup, controller.clone(), Selection::Argmax).expect("setup"))
            .collect();
        while !world.done() {
            let msgs = world.messages();
            // Everything one robot does in a tick, timed per robot: observe, then its share of
            // receives, then decide. Histories are produced first so receive has its input.
            let mut outs = Vec::new();
            let mut per = vec![0.0f64; agents];
            for (i, m) in &msgs {
                if let WorldMsg::Observe(o) = m {
                    let t = Instant::now();
                    let out = brains[usize::from(*i)].observe(o);
                    per[usize::from(*i)] += t.elapsed().as_secs_f64();
                    if let Some(hm) = out {
                        outs.push((o.links.clone(), hm));
                    }
                }
            }
            for (links, hm) in &outs {
                for &j in links {
                    let t = Instant::now();
                    let _ = brains[usize::from(j)].receive(hm);
                    per[usize::from(j)] += t.elapsed().as_secs_f64();
                }
            }
            let mut actions = vec![None; agents];
            for (i, b) in brains.iter_mut().enumerate() {
                let t = Instant::now();
                actions[i] = Some(b.decide().action);
                per[i] += t.elapsed().as_secs_f64();
            }
            samples.extend(per);
            world.step(&actions);
        }
    }
    samples.sort_by(|a, b| a.total_cmp(b));
    let n = samples.len();
    let mean = samples.iter().sum::<f64>() / n as f64;
    let q = |p: f64| samples[((n as f64 - 1.0) * p) as usize] * 1e6;
    println!(
        "brain step {h}x{h} N={agents} l={history}: mean {:.1} us, median {:.1} us, p99 {:.1} us, max {:.1} us ({n} steps)",
        mean * 1e6,
        q(0.5),
        q(0.99),
        q(1.0)
    );
}

fn main() {
    // Criterion-style filters are not needed: two fixed settings from the issue.
    bench(30, 5, 50, 20);
    bench(80, 20, 50, 3);
}
