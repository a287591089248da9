//! `marlas sim`: one episode in one process, with the same flags and outputs as `marlas run`.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use marlas_agent::{Controller, ControllerKind, Selection};
use marlas_coordinator::Summary;
use marlas_coordinator::scenario::{RunArgs, Scenario};
use marlas_coordinator::spec::RunSpec;

use crate::episode::{self, Observer};
use marlas_coordinator::output::{self, OutputDir, Progress, TickLog};

/// Which controller the robots run, for `marlas sim` and `marlas run` alike.
#[derive(Debug, Clone, Args)]
pub struct ControllerArgs {
    /// Controller every robot runs
    #[arg(long, value_enum, default_value_t = ControllerKind::Marlas)]
    pub controller: ControllerKind,
    /// Policy weights for the learned controllers (default: the shipped policy)
    #[arg(long)]
    pub policy: Option<PathBuf>,
}

impl ControllerArgs {
    /// The controller, refusing an unknown name or a policy file that does not load.
    pub fn build(&self) -> Result<Controller> {
        Ok(Controller::of(self.controller, self.policy.as_deref())?)
    }
}

#[derive(Debug, Clone, Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub run: RunArgs,
    #[command(flatten)]
    pub robots: ControllerArgs,
    /// Output folder
    #[arg(long, default_value = "out/sim")]
    pub out: PathBuf,
    #[command(flatten)]
    pub gif: marlas_coordinator::extras::GifArgs,
}

struct Log(TickLog, Option<anyhow::Error>, Progress);

impl Observer for Log {
    fn tick(&mut self, _w: &marlas_coordinator::World, rec: &marlas_coordinator::world::TickRecord) {
        if self.1.is_none() {
            self.1 = self.0.write(rec).err();
        }
        self.2.tick(rec.tick + 1);
    }
}

/// Runs the episode and writes the output folder; returns the summary. Refusals of the flags
/// come before the folder is touched; a failure after that leaves `runtime.json` saying why.
pub fn run(args: &SimArgs) -> Result<Summary> {
    let spec = RunSpec::resolve(&args.run, args.robots.controller, args.robots.policy.as_deref())?;
    let scenario = Scenario::from_args(&spec.run)?;
    let controller = ControllerArgs { controller: spec.controller, policy: spec.policy.clone() }.build()?;
    let dir = OutputDir::open(&args.out)?;
    match episode_into(&scenario, &controller, &spec, &args.gif, dir.path()).and_then(|summary| {
        spec.write(&dir.path().join("spec.toml"))?;
        Ok(summary)
    }) {
        Ok(summary) => dir.commit().map(|()| summary),
        Err(e) => {
            dir.fail(&format!("{e:#}"))?;
            Err(e)
        }
    }
}

fn episode_into(
    scenario: &Scenario,
    controller: &Controller,
    spec: &RunSpec,
    gif: &marlas_coordinator::extras::GifArgs,
    out: &std::path::Path,
) -> Result<Summary> {
    let mut world = scenario.world();
    let progress = Progress::new("sim", scenario.config.horizon);
    let mut log = Log(TickLog::create(out)?, None, progress);
    episode::run(&mut world, controller, Selection::Argmax, true, &mut log).context("robots refused the setup")?;
    if let Some(e) = log.1 {
        return Err(e);
    }
    let mut summary = world.summary(controller.name(), &scenario.field_name);
    summary.spec = Some(spec.clone());
    let title = format!(
        "{} on {} - N={} seed {}",
        controller.name(),
        scenario.field_name,
        scenario.config.agents,
        scenario.seed
    );
    output::write_final(out, &summary, world.field(), world.trajectories(), &title)?;
    marlas_coordinator::extras::write(out, &world, scenario, gif, &title)?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        sim: SimArgs,
    }

    fn sim(out: &std::path::Path, extra: &[&str]) -> Summary {
        let mut v = vec!["x", "--horizon", "40", "--out", out.to_str().unwrap()];
        v.extend_from_slice(extra);
        run(&Cli::parse_from(v).sim).unwrap()
    }

    #[test]
    fn writes_the_four_outputs_byte_identically_for_a_seed() {
        let base = std::env::temp_dir().join(format!("marlas-sim-{}", std::process::id()));
        let (a, b) = (base.join("a"), base.join("b"));
        sim(&a, &["--seed", "3"]);
        sim(&b, &["--seed", "3"]);
        for f in ["summary.json", "trajectories.csv"] {
            assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
        }
        let summary: serde_json::Value =
            serde_json::from_slice(&std::fs::read(a.join("summary.json")).unwrap()).unwrap();
        for k in [
            "discounted_reward",
            "discounted_reward_std",
            "pairwise_overlap",
            "overlap_percentage",
            "coverage",
            "comm_volume",
            "config",
            "seed",
        ] {
            assert!(summary.get(k).is_some(), "summary.json has {k}");
        }
        assert_eq!(std::fs::read_to_string(a.join("ticks.jsonl")).unwrap().lines().count(), 40);
        let csv = std::fs::read_to_string(a.join("trajectories.csv")).unwrap();
        assert_eq!(csv.lines().count(), 1 + 41 * 5);
        assert!(std::fs::read(a.join("run.png")).unwrap().starts_with(b"\x89PNG"));
    }

    #[test]
    fn size_is_height_by_width_and_its_errors_name_the_flag() {
        assert_eq!(Cli::parse_from(["x", "--size", "12x34"]).sim.run.size, (12, 34));
        let sim = Cli::try_parse_from(["x", "--size", "30"]).err().expect("refused").to_string();
        assert!(sim.contains("--size") && sim.contains("'30' is not HxW"), "{sim}");
    }

    #[test]
    fn bad_inputs_are_refused_with_the_reason() {
        let out = std::env::temp_dir().join(format!("marlas-sim-bad-{}", std::process::id()));
        let args = |v: &[&str]| {
            let mut all = vec!["x", "--out", out.to_str().unwrap()];
            all.extend_from_slice(v);
            Cli::parse_from(all).sim
        };
        let e = |v: &[&str]| format!("{:#}", run(&args(v)).unwrap_err());
        let unknown = Cli::try_parse_from(["x", "--controller", "nope"]).err().expect("refused").to_string();
        assert!(unknown.contains("invalid value 'nope'") && unknown.contains("marlas-blind"), "{unknown}");
        assert!(e(&["--policy", "/no/policy.bin"]).contains("/no/policy.bin"));
        let bad = out.with_extension("csv");
        std::fs::write(&bad, "1,2\n3\n").unwrap();
        let msg = e(&["--field", bad.to_str().unwrap()]);
        assert!(msg.contains("ragged") && msg.contains(bad.to_str().unwrap()), "{msg}");
    }
}
