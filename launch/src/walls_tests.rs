//! No robot ever enters a nodata cell: every controller, 20 seeds, on the real Luxembourg
//! GeoTIFF (46% nodata outside the country), through the same episode loop `marlas sim` runs.

use marlas_agent::{Brain, Controller, Decision, Selection};
use marlas_coordinator::world::{TickRecord, Truth, World};
use marlas_shared::config::{ModelConfig, StartRule};
use marlas_shared::field::{self, Field};
use marlas_shared::rng::{Stream, stream};
use marlas_shared::{RobotId, Walls};

use crate::episode;

/// Checks every decision and every position against the walls.
#[derive(Default)]
struct Watch {
    decisions: u64,
    into_wall: u64,
    on_wall: u64,
    corrections: u32,
}

impl episode::Observer for Watch {
    fn decision(&mut self, _robot: RobotId, brain: &Brain, d: &Decision) {
        self.decisions += 1;
        if !brain.walls().allows(brain.own(), d.action) {
            self.into_wall += 1;
        }
        self.corrections = self.corrections.max(brain.wall_corrections());
    }

    fn tick(&mut self, world: &World, _rec: &TickRecord) {
        self.on_wall += world.positions().iter().filter(|&&p| !world.walls().passable(p)).count() as u64;
    }
}

fn lux() -> Field {
    field::load_resampled(&field::shared_data("lux_elev_wgs84.tif"), 30, 30).unwrap_or_else(|e| panic!("{e:#}"))
}

/// Every controller `from_name` knows.
const CONTROLLERS: [&str; 8] =
    ["marlas", "marlas-blind", "independent", "greedy", "random", "darp", "maxima", "lookahead"];

#[test]
fn no_controller_ever_enters_a_nodata_cell() {
    let f = lux();
    let walls = Walls::of(&f);
    assert!(walls.any());
    let cfg = ModelConfig { horizon: 120, ..ModelConfig::default() };
    let mut ran = Vec::new();
    for name in CONTROLLERS {
        let Ok(controller) = Controller::from_name(name, None) else {
            continue;
        };
        let mut watch = Watch::default();
        for seed in 0..20 {
            let starts = StartRule::Random.cells(&walls, 5, &mut stream(seed, Stream::Starts)).unwrap();
            let mut w = World::new(Truth::Static(f.clone()), cfg.clone(), starts, seed, Default::default());
            episode::run(&mut w, &controller, Selection::Argmax, false, &mut watch).unwrap();
            for t in w.trajectories() {
                assert!(t.iter().all(|&c| walls.passable(c)), "{name} seed {seed}: a trajectory crosses a wall");
            }
            assert!(w.summary(name, "lux").collected > 0.0, "{name} seed {seed} collected nothing");
        }
        assert_eq!(watch.decisions, 20 * 5 * 120, "{name}");
        assert_eq!((watch.into_wall, watch.on_wall), (0, 0), "{name}: moves into or onto nodata cells");
        // The brains' own masks do the work: the last safety net never fired (a controller added
        // without a mask is still kept out of walls by it, and by the world).
        assert_eq!(watch.corrections, 0, "{name}: the controller chose a wall move itself");
        ran.push(name);
    }
    assert_eq!(ran.len(), CONTROLLERS.len(), "ran {ran:?}");
}

#[test]
fn the_sampled_policy_renormalises_over_passable_moves() {
    // Training-style sampling must also stay out of walls.
    let f = lux();
    let walls = Walls::of(&f);
    let cfg = ModelConfig { horizon: 60, ..ModelConfig::default() };
    let controller = Controller::from_name("marlas", None).unwrap();
    let mut watch = Watch::default();
    for seed in 0..5 {
        let starts = StartRule::Random.cells(&walls, 5, &mut stream(seed, Stream::Starts)).unwrap();
        let mut w = World::new(Truth::Static(f.clone()), cfg.clone(), starts, seed, Default::default());
        episode::run(&mut w, &controller, Selection::Sample, false, &mut watch).unwrap();
    }
    assert_eq!((watch.into_wall, watch.on_wall, watch.corrections), (0, 0, 0));
}
