//! When a team's pair-wise overlap accrues: the metric of `docs/MODEL.md` ("Metrics") over the
//! trajectories cut at tick 10, 20, 50, 100 and H, beside the share of the discounted reward
//! collected by then (`docs/MODEL.md`, "Metrics"):
//!
//! ```sh
//! cargo run --release -p marlas-launch --example overlap -- \
//!     --field cshape --start corner --comm-radius 8.2 --trials 40 [--controller independent]
//! ```
//!
//! Every `marlas sim` flag applies; trial k runs seed k. With gamma = 0.9 the reward is all but
//! decided by tick 50, while the overlap of a 30x30 field keeps growing as robots cross consumed
//! ground: the cut shows whether a team overlaps while it collects or afterwards.

use anyhow::Result;
use clap::Parser;
use marlas_agent::Selection;
use marlas_coordinator::World;
use marlas_coordinator::metrics::pairwise_overlap;
use marlas_coordinator::scenario::{RunArgs, Scenario};
use marlas_coordinator::world::TickRecord;
use marlas_launch::episode::{self, Observer};
use marlas_launch::stats::mean_ci;

#[derive(Parser)]
struct Args {
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    robots: marlas_launch::sim::ControllerArgs,
    /// Trials (seeds 0 to trials - 1)
    #[arg(long, default_value_t = 40)]
    trials: u64,
}

/// The team's discounted reward after each tick.
#[derive(Default)]
struct Discounted(Vec<f64>);

impl Observer for Discounted {
    fn tick(&mut self, _w: &World, rec: &TickRecord) {
        self.0.push(rec.discounted_total);
    }
}

fn main() -> Result<()> {
    let args = Args::parse();
    let controller = args.robots.build()?;
    let horizon = args.run.model.horizon as usize;
    let cuts: Vec<usize> = [10, 20, 50, 100].into_iter().filter(|&c| c < horizon).chain([horizon]).collect();
    // overlap[c][trial], reward_share[c][trial]
    let mut overlap = vec![Vec::new(); cuts.len()];
    let mut share = vec![Vec::new(); cuts.len()];
    for seed in 0..args.trials {
        let mut run = args.run.clone();
        run.seed = seed;
        let mut world = Scenario::from_args(&run)?.world();
        let mut rec = Discounted::default();
        episode::run(&mut world, &controller, Selection::Argmax, false, &mut rec)
            .map_err(|e| anyhow::anyhow!("the robots refused the setup: {e}"))?;
        let total = rec.0.last().copied().unwrap_or(0.0).max(f64::MIN_POSITIVE);
        for (k, &c) in cuts.iter().enumerate() {
            // Trajectories hold the start cell, then one cell per tick.
            let cut: Vec<_> = world.trajectories().iter().map(|t| t[..(c + 1).min(t.len())].to_vec()).collect();
            overlap[k].push(pairwise_overlap(world.grid(), &cut));
            share[k].push(rec.0.get(c - 1).copied().unwrap_or(0.0) / total);
        }
    }
    println!("{} over {} trials (mean ± 95% CI)", controller.name(), args.trials);
    for (k, c) in cuts.iter().enumerate() {
        let ((o, oh), (s, sh)) = (mean_ci(&overlap[k]), mean_ci(&share[k]));
        println!(
            "first {c:3} ticks: pair-wise overlap {o:6.2} ± {oh:5.2}, share of the discounted reward {s:.3} ± {sh:.3}"
        );
    }
    Ok(())
}
