//! A run's scenario, from the command line: the field, the team, the model numbers, the starts,
//! the seed and the failure plan. `marlas sim`, `marlas run` and `marlas-coordinator` all take
//! these same flags (one clap struct, flattened into each), so the one-process and the
//! many-process runs of a configuration are the same run.

use std::path::PathBuf;

use clap::Args;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use marlas_shared::config::{ConfigError, ModelConfig, StartRule};
use marlas_shared::field::{self, FieldError, TimeVaryingMog};
use marlas_shared::geo::GeoRef;
use marlas_shared::rng::{Stream, stream};
use marlas_shared::{Cell, Grid, RobotId, limits};

use crate::plan::{FailureKind, FailurePlan, Outage, PlanError, RobotFailure};
use crate::world::{Truth, World};

/// The flags that define a run; also the body of a run spec (`crate::spec`), under the same
/// names.
#[derive(Debug, Clone, PartialEq, Args, Serialize, Deserialize)]
pub struct RunArgs {
    /// A run spec (TOML, docs/RUNTIME.md "Run specs"); flags typed on the command line override it
    #[arg(long)]
    #[serde(skip)]
    pub spec: Option<PathBuf>,
    /// Set any spec key, e.g. --set false_negative=0.1 --set rules.territory=1 (repeatable;
    /// applied after --spec and the other flags; the keys: docs/RUNTIME.md, "Run specs")
    #[arg(long = "set", value_name = "KEY=VALUE")]
    #[serde(skip)]
    pub set: Vec<String>,
    /// The flags typed on the command line, which override `--spec` (set by the binaries' main)
    #[arg(skip)]
    #[serde(skip)]
    pub typed: crate::spec::Typed,
    /// The true field: mog | cshape | diffusion | ridges | tvmog (changing mixture of Gaussians) | a .csv, .npy, .png or GeoTIFF (.tif) file
    #[arg(long, default_value = "mog")]
    pub field: String,
    /// Seed of generated fields (the default 30x30 mog with seed 7 is the training map)
    #[arg(long, default_value_t = field::TRAINING_SEED)]
    pub field_seed: u64,
    /// Grid size HxW (files are resampled to it by area averaging)
    #[arg(long, default_value = "30x30", value_name = "HxW", value_parser = parse_size)]
    #[serde(with = "size_text")]
    pub size: (usize, usize),
    /// The model numbers (N, H, d_cr, l, noise, d_o, beta_col, gamma, deployment rules): every
    /// field of `ModelConfig` is a flag and a spec key of its own name
    #[command(flatten)]
    #[serde(flatten)]
    pub model: ModelConfig,
    /// Start cells: random | corner | row | R,C (all robots) | R,C;R,C;... (one per robot)
    #[arg(long, default_value = "random")]
    pub start: String,
    /// Run seed: sensing noise, random starts and every robot's own draws derive from it
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// A failure plan (TOML; format in docs/RUNTIME.md, "Failure injection"; examples in docs/plans/)
    #[arg(long)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub failures: Option<PathBuf>,
    /// A failure plan given inline (a spec's `[plan]` table; a resolved spec inlines `failures`)
    #[arg(skip)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plan: Option<FailurePlan>,
    /// Communication fails for every robot from this tick (the paper's scenario two)
    #[arg(long)]
    pub comm_fail_at: Option<u32>,
    /// Teammate-position estimation stops from this tick (with --comm-fail-at: scenario three)
    #[arg(long)]
    pub estimation_fail_at: Option<u32>,
    /// Every robot hears every other every tick (the global-communication benchmark)
    #[arg(long)]
    pub global_comm: bool,
    /// Stop robot R at tick T (ROBOT@TICK; repeatable)
    #[arg(long = "fail", value_parser = parse_failure)]
    #[serde(with = "fail_text")]
    pub fail: Vec<(RobotId, u32)>,
    /// Give robots a fresh prior every this many ticks (a changing field)
    #[arg(long)]
    pub prior_every: Option<u32>,
    /// Side of the coarse grid for fresh priors
    #[arg(long)]
    pub prior_resolution: Option<usize>,
    /// Cell side in metres, for a field without georeference (with --origin): runs then write
    /// trajectories.geojson and waypoints.csv in WGS 84 (docs/MODEL.md, "Coordinates")
    #[arg(long, requires = "origin")]
    pub cell_size: Option<f64>,
    /// Longitude,latitude of the grid's north-west corner, for a field without georeference (with --cell-size)
    #[arg(long, requires = "cell_size", value_parser = marlas_shared::geo::parse_origin, allow_hyphen_values = true)]
    pub origin: Option<(f64, f64)>,
    /// Mission files and vehicle tracking (spec keys `missions`, `tick_period`, `[vehicle]`;
    /// docs/MODEL.md, "Missions and vehicles")
    #[arg(skip)]
    #[serde(flatten)]
    pub mission: crate::mission::MissionKeys,
    /// The lookahead controller's parameters (spec table `[lookahead]`)
    #[arg(skip)]
    #[serde(default)]
    pub lookahead: marlas_shared::controller::Lookahead,
    /// Refuse a run whose memory estimate exceeds this, e.g. 8G or 512M (default: half the
    /// physical memory; docs/RUNTIME.md, "Limits and validation")
    #[arg(long, value_parser = limits::parse_bytes)]
    pub max_memory: Option<u64>,
    /// Refuse a run whose ticks.jsonl and trajectories.csv would exceed this size [default: 1G]
    #[arg(long, value_parser = limits::parse_bytes)]
    pub max_output: Option<u64>,
}

impl RunArgs {
    /// Every flag at its default (the defaults live once, in the clap attributes).
    pub fn defaults() -> Self {
        use clap::FromArgMatches;
        let m = Self::augment_args(clap::Command::new("defaults")).get_matches_from(["defaults"]);
        // No input: the flags' own defaults always parse (tested by `defaults_are_the_training_setting`).
        Self::from_arg_matches(&m).expect("the flags' defaults parse")
    }

    /// `--max-memory`, or half the physical memory.
    pub fn memory_limit(&self) -> u64 {
        self.max_memory.unwrap_or_else(limits::default_max_memory)
    }

    /// `--max-output`, or [`limits::DEFAULT_MAX_OUTPUT`].
    pub fn output_limit(&self) -> u64 {
        self.max_output.unwrap_or(limits::DEFAULT_MAX_OUTPUT)
    }
}

fn parse_size(s: &str) -> Result<(usize, usize), String> {
    marlas_shared::grid::parse_size(s, 1..=4096, 1..=4096)
}

/// `size = "30x30"` in a spec, as on the command line.
mod size_text {
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(&(h, w): &(usize, usize), s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(&format!("{h}x{w}"))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<(usize, usize), D::Error> {
        super::parse_size(&String::deserialize(d)?).map_err(|e| D::Error::custom(format!("size {e}")))
    }
}

/// `fail = ["2@60"]` in a spec, as `--fail 2@60`.
mod fail_text {
    use marlas_shared::RobotId;
    use serde::{Deserialize, Deserializer, Serializer, de::Error};

    pub fn serialize<S: Serializer>(v: &[(RobotId, u32)], s: S) -> Result<S::Ok, S::Error> {
        s.collect_seq(v.iter().map(|(r, t)| format!("{r}@{t}")))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<(RobotId, u32)>, D::Error> {
        Vec::<String>::deserialize(d)?.iter().map(|e| super::parse_failure(e).map_err(D::Error::custom)).collect()
    }
}

fn parse_failure(s: &str) -> Result<(RobotId, u32), String> {
    let (r, t) = s.split_once('@').ok_or_else(|| format!("'{s}' is not ROBOT@TICK"))?;
    Ok((r.parse().map_err(|_| format!("'{s}': bad robot id"))?, t.parse().map_err(|_| format!("'{s}': bad tick"))?))
}

fn parse_cell(s: &str) -> Option<Cell> {
    let (r, c) = s.split_once(',')?;
    Some(Cell::new(r.trim().parse().ok()?, c.trim().parse().ok()?))
}

/// Why a scenario cannot run.
#[derive(Debug, Error)]
pub enum ScenarioError {
    #[error(transparent)]
    Field(#[from] FieldError),
    #[error("unknown field '{0}': use mog, cshape, diffusion, ridges, tvmog or a .csv/.npy/.png path")]
    UnknownField(String),
    #[error(transparent)]
    Config(#[from] ConfigError),
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error("start '{0}' is not random, corner, row, R,C or R,C;R,C;...")]
    Start(String),
    #[error("{0}")]
    Geo(String),
    #[error(transparent)]
    Limit(#[from] limits::TooBig),
    #[error(transparent)]
    Mission(#[from] crate::mission::MissionError),
}

/// A fully resolved run.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub truth: Truth,
    pub field_name: String,
    pub config: ModelConfig,
    pub starts: Vec<Cell>,
    pub seed: u64,
    pub plan: FailurePlan,
    /// Where the cells are on the Earth (a GeoTIFF's georeference, or --cell-size/--origin).
    pub geo: Option<GeoRef>,
    /// Mission files and vehicle tracking, when the spec asks for them.
    pub missions: Option<crate::mission::Missions>,
    /// The lookahead controller's parameters.
    pub lookahead: marlas_shared::controller::Lookahead,
}

impl Scenario {
    /// Resolves the flags, refusing bad values and settings over the memory or output limit
    /// before the field is built or loaded.
    pub fn from_args(a: &RunArgs) -> Result<Self, ScenarioError> {
        Self::from_args_with(a, truth_of)
    }

    /// [`Self::from_args`] with the true field from `truth` (given the flags and the grid), for
    /// callers that resolve many runs on one field (the experiments build it once per setting).
    pub fn from_args_with(
        a: &RunArgs,
        truth: impl FnOnce(&RunArgs, Grid) -> Result<(Truth, Option<GeoRef>), ScenarioError>,
    ) -> Result<Self, ScenarioError> {
        let (h, w) = a.size;
        let config = a.model.clone().resolved();
        let grid = Grid::new(h, w);
        config.validate(grid)?;
        a.lookahead.validate()?;
        limits::run_estimate(&config, grid).check(a.memory_limit())?;
        limits::output_estimate(&config).check(a.output_limit())?;
        let (truth, geo) = truth(a, grid)?;
        let missions = a.mission.resolve(geo.as_ref(), grid)?;
        let rule = match a.start.as_str() {
            "random" => StartRule::Random,
            "corner" => StartRule::Corner,
            "row" => StartRule::Row,
            s if s.contains(';') => StartRule::Given(
                s.split(';')
                    .map(parse_cell)
                    .collect::<Option<Vec<_>>>()
                    .ok_or_else(|| ScenarioError::Start(s.into()))?,
            ),
            s => StartRule::Given(vec![parse_cell(s).ok_or_else(|| ScenarioError::Start(s.into()))?; a.model.agents]),
        };
        let walls = match &truth {
            Truth::Static(f) => marlas_shared::Walls::of(f),
            Truth::Varying(_) => marlas_shared::Walls::none(grid),
        };
        let starts = rule.cells(&walls, a.model.agents, &mut stream(a.seed, Stream::Starts))?;
        let mut plan = match (&a.plan, &a.failures) {
            (Some(p), _) => p.clone(),
            (None, Some(p)) => FailurePlan::load(p)?,
            (None, None) => FailurePlan::default(),
        };
        if let Some(t) = a.comm_fail_at {
            plan.comm_failure = Some(Outage { from_tick: t, robots: None });
        }
        if let Some(t) = a.estimation_fail_at {
            plan.estimation_failure = Some(Outage { from_tick: t, robots: None });
        }
        plan.global_comm |= a.global_comm;
        plan.robot_failure.extend(a.fail.iter().map(|&(robot, tick)| RobotFailure {
            robot,
            tick,
            kind: FailureKind::Stop,
        }));
        if a.prior_every.is_some() || a.prior_resolution.is_some() {
            let p =
                plan.priors.get_or_insert(crate::plan::PriorSchedule { every: None, at: Vec::new(), resolution: None });
            p.every = a.prior_every.or(p.every);
            p.resolution = a.prior_resolution.or(p.resolution);
        }
        let origin = match (&a.plan, &a.failures) {
            (Some(_), _) => "in the run spec's [plan] table".to_string(),
            (None, Some(p)) => p.display().to_string(),
            (None, None) => "from the flags".to_string(),
        };
        plan.validate(a.model.agents, a.model.horizon, &origin)?;
        Ok(Self {
            truth,
            field_name: a.field.clone(),
            config,
            starts,
            seed: a.seed,
            plan,
            geo,
            missions,
            lookahead: a.lookahead,
        })
    }

    pub fn world(&self) -> World {
        World::new(self.truth.clone(), self.config.clone(), self.starts.clone(), self.seed, self.plan.clone())
            .with_lookahead(self.lookahead)
    }
}

/// The ground truth named by `--field` (a generator, `tvmog` or a file) and its georeference (the
/// file's own, or `--cell-size`/`--origin`). Files are refused over `--max-memory` before decoding.
pub fn truth_of(a: &RunArgs, grid: Grid) -> Result<(Truth, Option<GeoRef>), ScenarioError> {
    let (h, w) = (grid.h, grid.w);
    let mut geo = None;
    let truth = match a.field.as_str() {
        "tvmog" => Truth::Varying(TimeVaryingMog::new(h, w, field::TRAINING_COMPONENTS, a.field_seed)),
        name => match field::by_name(name, h, w, a.field_seed) {
            Some(f) => Truth::Static(f),
            None if name.contains('.') || name.contains('/') => {
                let (f, g) = field::load_resampled_geo_within(std::path::Path::new(name), h, w, a.memory_limit())?;
                geo = g;
                Truth::Static(f)
            }
            None => return Err(ScenarioError::UnknownField(name.to_string())),
        },
    };
    if let (Some(size), Some((lon, lat))) = (a.cell_size, a.origin) {
        if geo.is_some() {
            return Err(ScenarioError::Geo(format!(
                "{} has its own georeference: --cell-size and --origin are only for fields without one",
                a.field
            )));
        }
        geo = Some(GeoRef::local(size, lon, lat).map_err(ScenarioError::Geo)?);
    }
    Ok((truth, geo))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        run: RunArgs,
    }

    fn args(v: &[&str]) -> RunArgs {
        Cli::parse_from(std::iter::once("x").chain(v.iter().copied())).run
    }

    #[test]
    fn defaults_are_the_training_setting() {
        let s = Scenario::from_args(&args(&[])).unwrap();
        assert_eq!(s.config, ModelConfig::default().resolved());
        assert_eq!(RunArgs::defaults(), args(&[]));
        assert_eq!(RunArgs::defaults().model, ModelConfig::default());
        assert_eq!(s.starts.len(), 5);
    }

    #[test]
    fn bad_settings_are_refused_before_work() {
        let e = |v: &[&str]| Scenario::from_args(&args(v)).unwrap_err().to_string();
        assert!(e(&["--radius", "-1"]).contains("comm_radius"));
        assert!(e(&["--agents", "10", "--size", "3x3"]).contains("do not fit"));
        assert!(e(&["--field", "nope"]).contains("unknown field"));
        assert!(e(&["--field", "/no/such/map.csv"]).contains("/no/such/map.csv"));
        assert!(e(&["--start", "1,2;x"]).contains("start"));
        assert!(e(&["--fail", "9@3"]).contains("robot 9"));
        assert!(e(&["--cell-size", "0", "--origin", "6,49"]).contains("--cell-size 0"));
        assert!(e(&["--cell-size", "10", "--origin", "6,99"]).contains("latitude"));
    }

    #[test]
    fn cell_size_and_origin_georeference_a_plain_field() {
        let s = Scenario::from_args(&args(&["--cell-size", "50", "--origin", "-61.5,13.2"])).unwrap();
        let g = s.geo.expect("a local georeference");
        assert!(g.crs.is_wgs84());
        assert_eq!(g.at(0.0, 0.0), (-61.5, 13.2));
        assert!(Scenario::from_args(&args(&[])).unwrap().geo.is_none());
    }

    /// Each setting the hostile tester found is refused before anything is allocated, with the
    /// estimate and the flags to change (limits given explicitly, so the test is the same on any
    /// machine).
    #[test]
    fn settings_over_the_limits_name_the_flags_and_the_estimate() {
        let e = |v: &[&str]| Scenario::from_args(&args(v)).unwrap_err().to_string();
        let size = e(&["--size", "3000x3000", "--max-memory", "8G"]);
        assert!(size.contains("this run needs about") && size.contains("more than --max-memory 8.00 GiB"), "{size}");
        assert!(size.contains("mostly belief maps") && size.contains("lower --size and --history"), "{size}");
        let agents = e(&["--agents", "500", "--max-memory", "1G"]);
        assert!(agents.contains("--agents") && agents.contains("GiB"), "{agents}");
        let horizon = e(&["--horizon", "10000000"]);
        assert!(horizon.contains("lower --horizon and --agents"), "{horizon}");
        let out = e(&["--horizon", "3000000", "--max-memory", "1T"]);
        assert!(out.contains("of output, more than --max-output 1.00 GiB") && out.contains("ticks.jsonl"), "{out}");
        let disk = e(&["--size", "1000x1000", "--set", "sense_radius=1e9", "--agents", "2", "--max-memory", "100M"]);
        assert!(disk.contains("sensing disks") && disk.contains("sense_radius"), "{disk}");
    }

    #[test]
    fn a_huge_sensing_radius_is_clipped_to_the_grid() {
        let s = Scenario::from_args(&args(&["--set", "sense_radius=1e9"])).unwrap();
        let need = limits::run_estimate(&s.config, Grid::new(30, 30)).total();
        assert!(need < 64 << 20, "{}", limits::human(need));
    }

    /// A 1x1 grey PNG whose header is patched to declare `w` x `h` pixels (a few dozen bytes).
    fn declaring(w: u32, h: u32) -> Vec<u8> {
        let mut bytes = Vec::new();
        let mut enc = png::Encoder::new(&mut bytes, 1, 1);
        enc.set_color(png::ColorType::Grayscale);
        enc.write_header().unwrap().write_image_data(&[7]).unwrap();
        bytes[16..20].copy_from_slice(&w.to_be_bytes());
        bytes[20..24].copy_from_slice(&h.to_be_bytes());
        let crc = bytes[12..29].iter().fold(!0u32, |mut c, &b| {
            c ^= u32::from(b);
            for _ in 0..8 {
                c = if c & 1 != 0 { (c >> 1) ^ 0xEDB8_8320 } else { c >> 1 };
            }
            c
        });
        bytes[29..33].copy_from_slice(&(!crc).to_be_bytes());
        bytes
    }

    #[test]
    fn a_small_image_declaring_a_huge_size_is_refused_before_decoding() {
        let path = std::env::temp_dir().join(format!("marlas-huge-{}.png", std::process::id()));
        std::fs::write(&path, declaring(20000, 20000)).unwrap();
        let msg = Scenario::from_args(&args(&["--field", path.to_str().unwrap(), "--max-memory", "1G"]))
            .unwrap_err()
            .to_string();
        let _ = std::fs::remove_file(&path);
        assert!(
            msg.contains("a 20000x20000 image needs about") && msg.contains("more than --max-memory 1.00 GiB"),
            "{msg}"
        );
    }

    #[test]
    fn starts_and_flags() {
        let s =
            Scenario::from_args(&args(&["--start", "2,3", "--agents", "2", "--comm-fail-at", "20", "--fail", "1@5"]))
                .unwrap();
        assert_eq!(s.starts, vec![Cell::new(2, 3); 2]);
        assert_eq!(s.plan.comm_failure.unwrap().from_tick, 20);
        assert_eq!(s.plan.robot_failure.len(), 1);
    }
}
