//! How often the controller's move was replaced (by collision avoidance, or the stall guard of
//! the learned policies), tick by tick, and whether a teammate was really within d_o when it was (`docs/MODEL.md`, "Collision avoidance"):
//!
//! ```sh
//! cargo run --release -p marlas-launch --example avoidance -- \
//!     --field ../shared/data/andros_reef_lum_50.csv --size 80x80 --agents 20 --start corner \
//!     --trials 6 [--rules paper] [--controller independent]
//! ```
//!
//! Every `marlas sim` flag applies; trial k runs seed k. Prints the mean discounted reward and
//! coverage, then per 10 ticks the share of decisions replaced, split into those with a teammate
//! within d_o (true positions) and those without (avoidance pushing away from nobody, or the
//! stall guard).

use anyhow::Result;
use clap::Parser;
use marlas_agent::Selection;
use marlas_agent::brain::{Brain, Decision};
use marlas_coordinator::World;
use marlas_coordinator::scenario::{RunArgs, Scenario};
use marlas_launch::episode::{self, Observer};
use marlas_shared::{Action, RobotId};

#[derive(Parser)]
struct Args {
    #[command(flatten)]
    run: RunArgs,
    #[command(flatten)]
    robots: marlas_launch::sim::ControllerArgs,
    /// Trials (seeds 0 to trials - 1)
    #[arg(long, default_value_t = 10)]
    trials: u64,
}

/// Per 10-tick bucket: decisions, replaced with a teammate within d_o, replaced with none.
type Bucket = [u64; 3];

struct Count {
    avoid_radius: f64,
    replaced: Vec<bool>,
    buckets: Vec<Bucket>,
}

impl Observer for Count {
    fn decision(&mut self, robot: RobotId, _brain: &Brain, d: &Decision) {
        let i = usize::from(robot);
        if self.replaced.len() <= i {
            self.replaced.resize(i + 1, false);
        }
        self.replaced[i] = !d.from_policy;
    }

    fn steer(&mut self, world: &World, actions: &mut [Option<Action>]) {
        let t = world.tick() as usize / 10;
        if self.buckets.len() <= t {
            self.buckets.resize(t + 1, [0; 3]);
        }
        let pos = world.positions();
        for (i, _) in actions.iter().enumerate().filter(|(_, a)| a.is_some()) {
            self.buckets[t][0] += 1;
            if self.replaced.get(i).copied().unwrap_or(false) {
                let near = pos.iter().enumerate().any(|(j, p)| j != i && pos[i].distance(*p) <= self.avoid_radius);
                self.buckets[t][if near { 1 } else { 2 }] += 1;
            }
        }
    }
}

fn main() -> Result<()> {
    let args = Args::parse();
    let controller = args.robots.build()?;
    let mut count = Count { avoid_radius: args.run.model.avoid_radius, replaced: vec![], buckets: vec![] };
    let (mut reward, mut coverage) = (0.0, 0.0);
    for seed in 0..args.trials {
        let mut run = args.run.clone();
        run.seed = seed;
        let mut world = Scenario::from_args(&run)?.world();
        episode::run(&mut world, &controller, Selection::Argmax, false, &mut count)
            .map_err(|e| anyhow::anyhow!("the robots refused the setup: {e}"))?;
        let summary = world.summary(controller.name(), "avoidance");
        reward += summary.discounted_reward;
        coverage += summary.coverage;
    }
    let n = args.trials.max(1) as f64;
    println!("{}: mean discounted reward {:.3}, coverage {:.3}", controller.name(), reward / n, coverage / n);
    let pct = |k: u64, all: u64| 100.0 * k as f64 / all.max(1) as f64;
    for (t, b) in count.buckets.iter().enumerate() {
        println!(
            "ticks {:3}-{:3}: replaced {:5.1}% (teammate within d_o {:5.1}%, none {:5.1}%)",
            t * 10,
            t * 10 + 9,
            pct(b[1] + b[2], b[0]),
            pct(b[1], b[0]),
            pct(b[2], b[0])
        );
    }
    Ok(())
}
