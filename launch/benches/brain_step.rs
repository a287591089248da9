//! Benchmark of one brain step (observe, receive the linked teammates' histories, decide: filters,
//! belief map, features, policy, avoidance) for one robot, on one core. Prints the figures:
//! `cargo bench -p marlas-launch --bench brain_step`.
//!
//! Each robot's step is timed `BENCH_REPEAT` times (default 3) on fresh copies of its brain as it
//! was before the tick, and the fastest copy counts: on a busy machine a step that the scheduler
//! interrupts would otherwise show up as a slow step, and p99 would measure the machine's load.
//! `BENCH_REPEAT=1` times each step once; `BENCH_ONLY=30` or `BENCH_ONLY=80` runs one setting;
//! `BENCH_TERRITORY=1` runs the paper's inputs instead of the default territory weight,
//! `BENCH_FORGET=T` sets bounded teammate tracking (`rules.forget`; 0 = exact), `BENCH_SEARCH=L`
//! the decision-time search's weight (`rules.search`; 0 = the network alone). The
//! episodes themselves run once, untimed. The copy made just before each timed step also evicts
//! from cache whatever else a brain holds (checkpoints), so memory held costs here.

use std::time::Instant;

use marlas_agent::{Brain, Controller, Selection};
use marlas_coordinator::plan::FailurePlan;
use marlas_coordinator::world::{Truth, World};
use marlas_shared::Walls;
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field;
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::coordinator_to_agent::{Observation, WorldMsg};
use marlas_shared::rng::{Stream, stream};

/// The fastest of `repeat` runs of robot `before`'s whole step on copies of it.
fn time_step(before: &Brain, obs: &Observation, inbox: &[&HistoryMsg], repeat: usize) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeat {
        let mut b = before.clone();
        let t = Instant::now();
        let _ = b.observe(obs);
        for hm in inbox {
            let _ = b.receive(hm);
        }
        let _ = b.decide();
        best = best.min(t.elapsed().as_secs_f64());
    }
    best
}

fn bench(h: usize, agents: usize, history: usize, episodes: u64, repeat: usize) {
    let f = field::mixture_of_gaussians(h, h, 6, 7);
    let mut cfg = ModelConfig { agents, history_len: history, ..ModelConfig::default() };
    if let Some(w) = std::env::var("BENCH_TERRITORY").ok().and_then(|v| v.parse().ok()) {
        cfg.rules.territory = w;
    }
    if let Some(t) = std::env::var("BENCH_FORGET").ok().and_then(|v| v.parse().ok()) {
        cfg.rules.forget = t;
    }
    if let Some(l) = std::env::var("BENCH_SEARCH").ok().and_then(|v| v.parse().ok()) {
        cfg.rules.search = l;
    }
    let controller = Controller::from_name("marlas", None).expect("shipped policy");
    let mut samples: Vec<f64> = Vec::new();
    for seed in 0..episodes {
        let starts = StartRule::Random.cells(&Walls::of(&f), agents, &mut stream(seed, Stream::Starts)).expect("fits");
        let mut world = World::new(Truth::Static(f.clone()), cfg.clone(), starts, seed, FailurePlan::default());
        let setup = world.setup("marlas");
        let mut brains: Vec<Brain> = (0..agents as u16)
            .map(|i| Brain::new(i, &setup, controller.clone(), Selection::Argmax).expect("setup"))
            .collect();
        while !world.done() {
            let msgs = world.messages();
            let before = brains.clone();
            // The tick itself, untimed: observe, deliver the histories, decide.
            let mut observations: Vec<Option<&Observation>> = vec![None; agents];
            let mut outs = Vec::new();
            for (i, m) in &msgs {
                if let WorldMsg::Observe(o) = m {
                    observations[usize::from(*i)] = Some(o);
                    if let Some(hm) = brains[usize::from(*i)].observe(o) {
                        outs.push((o.links.clone(), hm));
                    }
                }
            }
            let mut inboxes: Vec<Vec<&HistoryMsg>> = vec![Vec::new(); agents];
            for (links, hm) in &outs {
                for &j in links {
                    let _ = brains[usize::from(j)].receive(hm);
                    inboxes[usize::from(j)].push(hm);
                }
            }
            let actions: Vec<_> = brains.iter_mut().map(|b| Some(b.decide().action)).collect();
            // Everything one robot does in that tick, timed per robot on copies.
            for (i, obs) in observations.iter().enumerate() {
                if let Some(o) = obs {
                    samples.push(time_step(&before[i], o, &inboxes[i], repeat));
                }
            }
            world.step(&actions);
        }
    }
    samples.sort_by(|a, b| a.total_cmp(b));
    let n = samples.len();
    let mean = samples.iter().sum::<f64>() / n as f64;
    let q = |p: f64| samples[((n as f64 - 1.0) * p) as usize] * 1e6;
    println!(
        "brain step {h}x{h} N={agents} l={history}: mean {:.1} us, median {:.1} us, p99 {:.1} us \
         (p99/mean {:.2}), max {:.1} us ({n} steps, best of {repeat})",
        mean * 1e6,
        q(0.5),
        q(0.99),
        q(0.99) / (mean * 1e6),
        q(1.0)
    );
}

fn main() {
    let repeat = std::env::var("BENCH_REPEAT").ok().and_then(|v| v.parse().ok()).unwrap_or(3usize).max(1);
    // Criterion-style filters are not needed: two fixed settings from the issue (`BENCH_ONLY=30`
    // or `BENCH_ONLY=80` runs one of them).
    let only = std::env::var("BENCH_ONLY").unwrap_or_default();
    if only.is_empty() || only == "30" {
        bench(30, 5, 50, 20, repeat);
    }
    if only.is_empty() || only == "80" {
        bench(80, 20, 50, 3, repeat);
    }
}
