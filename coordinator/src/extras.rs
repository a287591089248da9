//! The optional outputs of a run, beside the ones `output::write_final` writes: `run.gif` (with
//! `--gif`) and, when the field has a georeference, `trajectories.geojson` and `waypoints.csv`
//! (`crate::geo`), and what the spec's mission keys ask for (`crate::mission`: mission files,
//! `tracking.csv`, `tracking.png`). `marlas sim` and the coordinator call [`write`] after
//! `write_final`.

use std::path::Path;

use crate::scenario::Scenario;
use crate::world::World;
use anyhow::{Context, Result};
use clap::Args;

/// The animation flags of `sim`, `run` and the coordinator.
#[derive(Debug, Clone, Default, Args)]
pub struct GifArgs {
    /// Also write run.gif, the run picture growing over the episode (opt-in: it makes a default
    /// sim about 14 times slower, see README)
    #[arg(long)]
    pub gif: bool,
    /// A run.gif frame every this many ticks
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u32).range(1..))]
    pub gif_every: u32,
}

impl GifArgs {
    /// The flags again, for a child process.
    pub fn flags(&self) -> Vec<String> {
        if self.gif { vec!["--gif".into(), format!("--gif-every={}", self.gif_every)] } else { Vec::new() }
    }
}

/// Writes the optional outputs of a finished run of `scenario` into `dir`.
pub fn write(dir: &Path, world: &World, scenario: &Scenario, gif: &GifArgs, title: &str) -> Result<()> {
    crate::geo::write(dir, world, scenario.geo.as_ref())?;
    if let Some(m) = &scenario.missions {
        crate::mission::write(dir, world, m)?;
    }
    if gif.gif {
        let path = dir.join("run.gif");
        crate::plot::render_gif(world.field(), world.trajectories(), title, gif.gif_every as usize, &path)
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
