//! `marlas sim`: one episode in one process, with the same flags and outputs as `marlas run`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use marlas_agent::{Controller, Selection};
use marlas_coordinator::Summary;
use marlas_coordinator::scenario::{RunArgs, Scenario};

use crate::episode::{self, Observer};
use marlas_coordinator::output::{self, TickLog};

#[derive(Debug, Clone, Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunArgs,
    /// Controller every robot runs: marlas | greedy | random
    #[arg(long, default_value = "marlas")]
    pub controller: String,
    /// Policy weights for the marlas controller (default: the shipped policy)
    #[arg(long)]
    pub policy: Option<PathBuf>,
    /// Output folder
    #[arg(long, default_value = "out/sim")]
    pub out: PathBuf,
}

struct Log(TickLog, Option<anyhow::Error>);

impl Observer for Log {
    fn tick(&mut self, _w: &marlas_coordinator::World, rec: &marlas_coordinator::world::TickRecord) {
        if self.1.is_none() {
            if let Err(e) = self.0.write(rec) {
                self.1 = Some(e);
            }
        }
    }
}

/// Runs the episode and writes the output folder; returns the summary.
pub fn run(args: &SimArgs) -> Result<Summary> {
    let scenario = Scenario::from_args(&args.run)?;
    let controller = Controller::from_name(&args.controller, args.policy.as_deref())?;
    let mut world = scenario.world();
    let mut log = Log(TickLog::create(&args.out)?, None);
    episode::run(&mut world, &controller, Selection::Argmax, true, &mut log).context("robots refused the setup")?;
    if let Some(e) = log.1 {
        return Err(e);
    }
    let summary = world.summary(controller.name(), &scenario.field_name);
    let title = format!(
        "{} on {} - N={} seed {}",
        controller.name(),
        scenario.field_name,
        scenario.config.agents,
        scenario.seed
    );
    output::write_final(&args.out, &summary, world.field(), world.trajectories(), &title)?;
    Ok(summary)
}
