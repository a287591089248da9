//! Model configuration: every number of the MARLAS model that the paper fixes or leaves open.
//! Defaults are the paper's training setting; the choices the paper leaves open are explained in
//! `docs/MODEL.md`.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::grid::{Cell, Grid};
use crate::walls::Walls;

/// The numbers that the world and every robot must agree on. This struct is also the model half
/// of every run's flags and run spec (`marlas sim|run`, `marlas-coordinator`: flattened into
/// `RunArgs`), so a new model parameter is added here once: its field, its default in
/// [`Default`], its check in [`ModelConfig::validate`]; the flag, the spec key and the wire
/// follow. Flags are the field names with `-`; spec keys are the field names.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct ModelConfig {
    /// Number of robots N
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().agents))]
    pub agents: usize,
    /// Time budget H: the number of moves each robot makes
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().horizon))]
    pub horizon: u32,
    /// Communication (and, unless --sense-radius, sensing) radius d_cr in cells (Euclidean)
    #[cfg_attr(feature = "cli", arg(long, visible_alias = "radius", allow_hyphen_values = true,
        default_value_t = ModelConfig::default().comm_radius))]
    pub comm_radius: f64,
    /// Sensing radius for teammate detection (none: the communication radius, as in the paper;
    /// a resolved run always holds a value, see [`ModelConfig::resolved`])
    #[cfg_attr(feature = "cli", arg(long, allow_hyphen_values = true))]
    pub sense_radius: Option<f64>,
    /// History length l exchanged between robots
    #[cfg_attr(feature = "cli", arg(long, visible_alias = "history", default_value_t = ModelConfig::default().history_len))]
    pub history_len: usize,
    /// Per-cell probability that a cell inside the sensing disk reads "occupied" when it is not
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().false_positive))]
    pub false_positive: f64,
    /// Probability that a teammate inside the sensing disk is missed
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().false_negative))]
    pub false_negative: f64,
    /// Collision-avoidance range d_o in cells
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().avoid_radius))]
    pub avoid_radius: f64,
    /// Where collision avoidance takes the teammates to be: known (a teammate whose history of
    /// this tick arrived is where that history ends; any other where the sensor detected it on
    /// this tick and, within one move, on the previous one) or detections (every raw sensor
    /// detection, false positives included: the rule before; docs/MODEL.md, "Collision avoidance")
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().avoid_on))]
    #[serde(default = "AvoidOn::before")]
    pub avoid_on: AvoidOn,
    /// When avoidance replaces the controller's move: unless-away (not when the move already
    /// points away from the teammates within d_o) or always (the paper's wording, the rule
    /// before; docs/MODEL.md, "Collision avoidance")
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().avoid_replace))]
    #[serde(default = "AvoidReplace::before")]
    pub avoid_replace: AvoidReplace,
    /// Which moves collision avoidance and the split rule choose among: leaving (only moves onto
    /// the neighbour they point at; avoidance's own move and its random escape also not into a
    /// cell where it places a teammate, unless no move is left; a controller move that
    /// --avoid-replace unless-away lets stand is not checked), strict (leaving, and the move
    /// unless-away lets stand must be one of that set too) or any (every move not into a wall,
    /// including a move off the grid, which stays: the rule before; docs/MODEL.md, "Collision
    /// avoidance")
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().avoid_moves))]
    #[serde(default = "AvoidMoves::before")]
    pub avoid_moves: AvoidMoves,
    /// Collision penalty beta_col (per other robot in the same cell)
    #[cfg_attr(feature = "cli", arg(long, allow_hyphen_values = true, default_value_t = ModelConfig::default().beta_col))]
    pub beta_col: f64,
    /// Discount factor gamma
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().gamma))]
    pub gamma: f64,
    /// Training reward for entering a cell whose data is already consumed (the paper's "set to a
    /// negative value"); metrics never include it
    #[cfg_attr(feature = "cli", arg(long, allow_hyphen_values = true,
        default_value_t = ModelConfig::default().revisit_penalty))]
    pub revisit_penalty: f64,
    /// Stall-guard window in ticks of the learned policies, 0 = off: a robot whose last
    /// `stall_guard` cells all held no value in its belief, over at most half as many distinct
    /// cells, heads for the nearest valued cell (docs/MODEL.md, "Stall guard"; a deployment rule,
    /// not the paper's; training rollouts run without it)
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().stall_guard))]
    pub stall_guard: u32,
    /// Depth d of the lookahead controller (8^d move sequences scored per decision, 1 to 5)
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().lookahead_depth))]
    pub lookahead_depth: u32,
    /// Deployment rule of the learned policies: argmax, sample or split (robots sharing a cell
    /// take distinct moves ranked by their policy, lower id first; docs/MODEL.md, "Deployment
    /// rule"); training rollouts always sample
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().act))]
    pub act: ActRule,
    /// The first ticks to which --act sample or split applies (argmax afterwards)
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().act_ticks))]
    pub act_ticks: u32,
    /// Territory weight of the MARLAS policy, in [0, 1]: its belief-map inputs count value a
    /// teammate is nearer to (under --territory-metric, from where that teammate was last known)
    /// at this weight, and value as near to it as to the nearest teammate halfway to 1; 1 = off,
    /// the paper's inputs (docs/MODEL.md, "Territory"; training rollouts use it too; the shipped
    /// policy was fine-tuned under the default)
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().territory))]
    #[serde(default = "territory_before")]
    pub territory: f64,
    /// Ticks a teammate's last history keeps its territory: a teammate not heard from for longer
    /// (out of range, failed, or never heard) claims nothing (docs/MODEL.md, "Territory")
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().territory_stale))]
    #[serde(default = "territory_stale_before")]
    pub territory_stale: u32,
    /// How the territory weight decides who reaches a cell first: line (straight-line distance,
    /// the travel time of a boat that is not held to the grid), moves (fewest 8-connected moves,
    /// the rule before) or moves-then-line (fewest moves, ties to the shorter line;
    /// docs/MODEL.md, "Territory")
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().territory_metric))]
    #[serde(default = "TerritoryMetric::before")]
    pub territory_metric: TerritoryMetric,
}

/// The staleness rule of runs whose spec predates it (their territory weight is 1, so unused).
fn territory_stale_before() -> u32 {
    ModelConfig::default().territory_stale
}

/// The territory weight of runs whose spec predates the choice: off.
fn territory_before() -> f64 {
    1.0
}

/// Where collision avoidance takes the teammates it steers away from (`docs/MODEL.md`,
/// "Collision avoidance").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AvoidOn {
    /// A teammate whose history of this tick arrived is at the cell that history ends on (its
    /// true cell); one not heard from this tick is where the sensor detected it on this tick
    /// and, within one move, on the previous tick (a 2-of-2 track confirmation).
    Known,
    /// This tick's sensor detections of every teammate, false positives included.
    Detections,
}

impl AvoidOn {
    /// The rule of runs whose spec predates the choice.
    fn before() -> Self {
        AvoidOn::Detections
    }
}

/// When collision avoidance replaces the controller's move (`docs/MODEL.md`, "Collision
/// avoidance").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AvoidReplace {
    /// Unless the move points away from the teammates within d_o (a positive component along
    /// the repulsive force) and none shares the cell.
    UnlessAway,
    /// Whenever a teammate is within d_o (the paper: "their actions generated from learned
    /// policy are replaced with a repulsive force").
    Always,
}

impl AvoidReplace {
    /// The rule of runs whose spec predates the choice.
    fn before() -> Self {
        AvoidReplace::Always
    }
}

/// How the territory weight decides who reaches a cell first (`docs/MODEL.md`, "Territory").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TerritoryMetric {
    /// Straight-line (Euclidean) distance; equal distances tie.
    Line,
    /// Fewest 8-connected moves (Chebyshev distance; the rule before 2026-12-17); equal counts tie.
    Moves,
    /// Fewest moves, and among equal counts the shorter straight line.
    MovesThenLine,
}

impl TerritoryMetric {
    /// The rule of runs whose spec predates the choice.
    fn before() -> Self {
        TerritoryMetric::Moves
    }
}

/// Which moves collision avoidance and the `split` deployment rule choose among (`docs/MODEL.md`,
/// "Collision avoidance").
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AvoidMoves {
    /// Moves that leave the cell (a move off the grid stays, so it is left out), and of those,
    /// for avoidance, none into a cell where a teammate is placed; when that leaves no move,
    /// every allowed move as under `Any`.
    Leaving,
    /// Every move not into a wall (the rule before 2026-12-17): at the grid's edge a move off
    /// the grid, which stays in the cell, can be chosen, so a robot in a corner is held there
    /// while a teammate is within d_o.
    Any,
    /// `Leaving`, and the controller's move that `AvoidReplace::UnlessAway` lets stand must be
    /// in the same set: a move that points away but off the grid, or onto a teammate within d_o,
    /// is replaced like any other.
    Strict,
}

impl AvoidMoves {
    /// The rule of runs whose spec predates the choice.
    fn before() -> Self {
        AvoidMoves::Any
    }
}

/// How a deployed learned policy picks its move from its probabilities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActRule {
    /// The most probable allowed move every tick (the paper's deployment).
    Argmax,
    /// For the first `act_ticks` ticks a draw from the policy (the robot's own seeded stream).
    Sample,
    /// For the first `act_ticks` ticks, robots that know they share a cell (a teammate's history
    /// of this tick ends on it) take distinct moves: the one with the r-th lowest id among them
    /// takes its policy's (r+1)-th most probable allowed move, and collision avoidance does not
    /// replace it. The default: it wins on the validation fields (`docs/TRAINING.md`).
    Split,
}

/// `FromStr` and `Display` of a setting's enum from one table of its values' names (the flag
/// and spec spelling, the same as the serde name); a refusal names the setting and the values.
macro_rules! named_values {
    ($ty:ident, $what:literal, $($variant:ident => $name:literal),+ $(,)?) => {
        impl std::str::FromStr for $ty {
            type Err = String;

            fn from_str(s: &str) -> Result<Self, Self::Err> {
                match s {
                    $($name => Ok($ty::$variant),)+
                    other => Err(format!("unknown {} '{other}': use {}", $what, one_of(&[$($name),+]))),
                }
            }
        }

        impl std::fmt::Display for $ty {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(match self {
                    $($ty::$variant => $name,)+
                })
            }
        }
    };
}

/// "a, b or c".
fn one_of(names: &[&str]) -> String {
    match names.split_last() {
        Some((last, [])) => last.to_string(),
        Some((last, rest)) => format!("{} or {last}", rest.join(", ")),
        None => String::new(),
    }
}

named_values!(AvoidOn, "avoidance source", Known => "known", Detections => "detections");
named_values!(TerritoryMetric, "territory metric", Line => "line", Moves => "moves", MovesThenLine => "moves-then-line");
named_values!(AvoidMoves, "avoidance move set", Leaving => "leaving", Any => "any", Strict => "strict");
named_values!(AvoidReplace, "avoidance replacement rule", UnlessAway => "unless-away", Always => "always");
named_values!(ActRule, "deployment rule", Argmax => "argmax", Sample => "sample", Split => "split");

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            agents: 5,
            horizon: 200,
            comm_radius: 10.0,
            sense_radius: None,
            history_len: 50,
            false_positive: 0.001,
            false_negative: 0.05,
            avoid_radius: 2.0,
            avoid_on: AvoidOn::Known,
            avoid_replace: AvoidReplace::UnlessAway,
            avoid_moves: AvoidMoves::Leaving,
            beta_col: -2.0,
            gamma: 0.9,
            revisit_penalty: -0.1,
            stall_guard: 8,
            lookahead_depth: 3,
            act: ActRule::Split,
            act_ticks: 20,
            territory: 0.5,
            territory_stale: 20,
            territory_metric: TerritoryMetric::Line,
        }
    }
}

/// A configuration value that cannot work.
#[derive(Debug, Error, PartialEq)]
pub enum ConfigError {
    #[error("{name} = {value} is out of range: {expected}")]
    OutOfRange { name: &'static str, value: String, expected: &'static str },
    #[error("{agents} robots do not fit on a {h}x{w} grid")]
    TooManyRobots { agents: usize, h: usize, w: usize },
    #[error("start cell {cell} of robot {robot} is outside the {h}x{w} grid")]
    StartOutside { robot: usize, cell: Cell, h: usize, w: usize },
    #[error("{given} start cells given for {agents} robots")]
    StartCount { given: usize, agents: usize },
    #[error("start cell {cell} of robot {robot} is a nodata cell (a wall no robot may enter)")]
    StartOnWall { robot: usize, cell: Cell },
    #[error("{agents} robots do not fit on the {cells} passable cells of the field")]
    TooFewPassable { agents: usize, cells: usize },
}

fn check(ok: bool, name: &'static str, value: impl ToString, expected: &'static str) -> Result<(), ConfigError> {
    if ok { Ok(()) } else { Err(ConfigError::OutOfRange { name, value: value.to_string(), expected }) }
}

impl ModelConfig {
    /// The sensing radius: `sense_radius`, or else the communication radius.
    pub fn sense_radius(&self) -> f64 {
        self.sense_radius.unwrap_or(self.comm_radius)
    }

    /// The configuration as a run holds it: the sensing radius made explicit, so that the world,
    /// every robot and `summary.json` see one number.
    pub fn resolved(mut self) -> Self {
        self.sense_radius = Some(self.sense_radius());
        self
    }

    /// Refuses settings that cannot work, before any work starts.
    pub fn validate(&self, grid: Grid) -> Result<(), ConfigError> {
        check(self.agents >= 1, "agents", self.agents, "at least 1")?;
        check(self.agents <= usize::from(u16::MAX), "agents", self.agents, "at most 65535")?;
        if self.agents > grid.cells() {
            return Err(ConfigError::TooManyRobots { agents: self.agents, h: grid.h, w: grid.w });
        }
        check(grid.h <= 4096 && grid.w <= 4096, "grid size", format!("{}x{}", grid.h, grid.w), "at most 4096x4096")?;
        check(self.horizon >= 1, "horizon", self.horizon, "at least 1")?;
        let finite_nonneg = |v: f64| v.is_finite() && v >= 0.0;
        check(finite_nonneg(self.comm_radius), "comm_radius", self.comm_radius, "a finite number >= 0")?;
        if let Some(r) = self.sense_radius {
            check(finite_nonneg(r), "sense_radius", r, "a finite number >= 0")?;
        }
        check(finite_nonneg(self.avoid_radius), "avoid_radius", self.avoid_radius, "a finite number >= 0")?;
        check((1..=255).contains(&self.history_len), "history_len", self.history_len, "between 1 and 255")?;
        check((0.0..0.5).contains(&self.false_positive), "false_positive", self.false_positive, "in [0, 0.5)")?;
        check((0.0..0.5).contains(&self.false_negative), "false_negative", self.false_negative, "in [0, 0.5)")?;
        check(self.beta_col.is_finite() && self.beta_col <= 0.0, "beta_col", self.beta_col, "a finite number <= 0")?;
        check(self.gamma > 0.0 && self.gamma <= 1.0, "gamma", self.gamma, "in (0, 1]")?;
        check(
            self.revisit_penalty.is_finite() && self.revisit_penalty <= 0.0,
            "revisit_penalty",
            self.revisit_penalty,
            "a finite number <= 0",
        )?;
        check(self.stall_guard <= 1000, "stall_guard", self.stall_guard, "between 0 (off) and 1000 ticks")?;
        check(
            (1..=5).contains(&self.lookahead_depth),
            "lookahead_depth",
            self.lookahead_depth,
            "between 1 and 5 moves",
        )?;
        check(self.act_ticks <= 100_000, "act_ticks", self.act_ticks, "at most 100000 ticks")?;
        check((0.0..=1.0).contains(&self.territory), "territory", self.territory, "in [0, 1] (1 = off)")?;
        check(self.territory_stale <= 100_000, "territory_stale", self.territory_stale, "at most 100000 ticks")?;
        Ok(())
    }
}

/// Where robots start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum StartRule {
    /// Distinct uniformly random cells, drawn from the run seed.
    Random,
    /// Every robot in the upper-left cell (the paper's deployments).
    Corner,
    /// Robot i at row 0, column 2i (wrapping to the next rows if the grid is narrow).
    Row,
    /// Given cells, one per robot.
    Given(Vec<Cell>),
}

impl StartRule {
    /// The start cells for `agents` robots on a grid with walls (nodata cells; `Walls::none` for
    /// a plain grid, `Walls::of` for a field). Without walls, `corner` is the upper-left cell,
    /// `row` puts robot i on cell 2i in row-major order and `random` draws distinct cells; with
    /// walls, `corner` is the passable cell nearest the upper-left corner (fewest moves, then
    /// row-major), `row` counts passable cells only, `random` draws among passable cells, and a
    /// given cell on a wall is refused (`docs/MODEL.md`, "Walls").
    pub fn cells(&self, walls: &Walls, agents: usize, rng: &mut crate::rng::Rng) -> Result<Vec<Cell>, ConfigError> {
        use rand::seq::index::sample;
        let grid = walls.grid();
        if !walls.any() {
            return self.cells_open(grid, agents, rng);
        }
        let open = walls.passable_cells();
        match self {
            StartRule::Corner => {
                let first = open.iter().min_by_key(|c| (c.row.max(c.col), c.row, c.col)).copied();
                Ok(vec![first.ok_or(ConfigError::TooFewPassable { agents, cells: 0 })?; agents])
            }
            StartRule::Row if open.is_empty() => Err(ConfigError::TooFewPassable { agents, cells: 0 }),
            StartRule::Row => Ok((0..agents).map(|i| open[(2 * i) % open.len()]).collect()),
            StartRule::Random => {
                if agents > open.len() {
                    return Err(ConfigError::TooFewPassable { agents, cells: open.len() });
                }
                Ok(sample(rng, open.len(), agents).into_iter().map(|k| open[k]).collect())
            }
            StartRule::Given(_) => {
                let cells = self.cells_open(grid, agents, rng)?;
                match cells.iter().position(|&c| !walls.passable(c)) {
                    Some(robot) => Err(ConfigError::StartOnWall { robot, cell: cells[robot] }),
                    None => Ok(cells),
                }
            }
        }
    }

    fn cells_open(&self, grid: Grid, agents: usize, rng: &mut crate::rng::Rng) -> Result<Vec<Cell>, ConfigError> {
        use rand::seq::index::sample;
        match self {
            StartRule::Corner => Ok(vec![Cell::new(0, 0); agents]),
            StartRule::Row => Ok((0..agents)
                .map(|i| {
                    let k = (2 * i) % grid.cells();
                    grid.cell_of(k)
                })
                .collect()),
            StartRule::Random => {
                if agents > grid.cells() {
                    return Err(ConfigError::TooManyRobots { agents, h: grid.h, w: grid.w });
                }
                Ok(sample(rng, grid.cells(), agents).into_iter().map(|k| grid.cell_of(k)).collect())
            }
            StartRule::Given(cells) => {
                if cells.len() != agents {
                    return Err(ConfigError::StartCount { given: cells.len(), agents });
                }
                for (robot, &cell) in cells.iter().enumerate() {
                    if !grid.contains(i64::from(cell.row), i64::from(cell.col)) {
                        return Err(ConfigError::StartOutside { robot, cell, h: grid.h, w: grid.w });
                    }
                }
                Ok(cells.clone())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn setting_values_print_as_they_parse_and_a_stranger_is_named() {
        for a in [ActRule::Argmax, ActRule::Sample, ActRule::Split] {
            assert_eq!(a.to_string().parse::<ActRule>(), Ok(a));
        }
        for a in [AvoidOn::Known, AvoidOn::Detections] {
            assert_eq!(a.to_string().parse::<AvoidOn>(), Ok(a));
        }
        for a in [AvoidReplace::UnlessAway, AvoidReplace::Always] {
            assert_eq!(a.to_string().parse::<AvoidReplace>(), Ok(a));
            // The flag's spelling is the spec's (serde) spelling.
            assert_eq!(serde_json::to_string(&a).unwrap(), format!("\"{a}\""));
        }
        for a in [TerritoryMetric::Line, TerritoryMetric::Moves, TerritoryMetric::MovesThenLine] {
            assert_eq!(a.to_string().parse::<TerritoryMetric>(), Ok(a));
            assert_eq!(serde_json::to_string(&a).unwrap(), format!("\"{a}\""));
        }
        for a in [AvoidMoves::Leaving, AvoidMoves::Any, AvoidMoves::Strict] {
            assert_eq!(a.to_string().parse::<AvoidMoves>(), Ok(a));
            assert_eq!(serde_json::to_string(&a).unwrap(), format!("\"{a}\""));
        }
        assert_eq!(
            "greedy".parse::<ActRule>(),
            Err("unknown deployment rule 'greedy': use argmax, sample or split".into())
        );
        assert_eq!("x".parse::<AvoidOn>(), Err("unknown avoidance source 'x': use known or detections".into()));
    }

    #[test]
    fn defaults_are_valid_and_bad_values_refused() {
        let g = Grid::new(30, 30);
        ModelConfig::default().validate(g).unwrap();
        let bad = ModelConfig { comm_radius: -1.0, ..ModelConfig::default() };
        assert!(matches!(bad.validate(g), Err(ConfigError::OutOfRange { name: "comm_radius", .. })));
        let crowd = ModelConfig { agents: 10, ..ModelConfig::default() };
        assert_eq!(crowd.validate(Grid::new(3, 3)), Err(ConfigError::TooManyRobots { agents: 10, h: 3, w: 3 }));
        for territory in [f64::NAN, -0.1, 1.5, f64::INFINITY] {
            let bad = ModelConfig { territory, ..ModelConfig::default() };
            assert!(matches!(bad.validate(g), Err(ConfigError::OutOfRange { name: "territory", .. })), "{territory}");
        }
        for territory in [0.0, 1.0] {
            ModelConfig { territory, ..ModelConfig::default() }.validate(g).unwrap();
        }
        let stale = ModelConfig { territory_stale: 100_001, ..ModelConfig::default() };
        assert!(matches!(stale.validate(g), Err(ConfigError::OutOfRange { name: "territory_stale", .. })));
    }

    #[test]
    fn start_rules() {
        let g = Grid::new(30, 30);
        let mut rng = crate::rng::stream(1, crate::rng::Stream::Starts);
        assert_eq!(
            StartRule::Row.cells(&Walls::none(g), 3, &mut rng).unwrap(),
            vec![Cell::new(0, 0), Cell::new(0, 2), Cell::new(0, 4)]
        );
        let r = StartRule::Random.cells(&Walls::none(g), 5, &mut rng).unwrap();
        let mut d = r.clone();
        d.sort();
        d.dedup();
        assert_eq!(d.len(), 5);
        assert!(StartRule::Given(vec![Cell::new(40, 0)]).cells(&Walls::none(g), 1, &mut rng).is_err());
    }

    #[test]
    fn start_rules_avoid_walls() {
        // A 4x4 field whose first row and first column are nodata.
        let nodata: Vec<bool> = (0..16).map(|k| k < 4 || k % 4 == 0).collect();
        let f = crate::field::Field::with_nodata(4, 4, vec![1.0; 16], nodata).unwrap();
        let walls = Walls::of(&f);
        let mut rng = crate::rng::stream(1, crate::rng::Stream::Starts);
        assert_eq!(StartRule::Corner.cells(&walls, 2, &mut rng).unwrap(), vec![Cell::new(1, 1); 2]);
        assert_eq!(StartRule::Row.cells(&walls, 2, &mut rng).unwrap(), vec![Cell::new(1, 1), Cell::new(1, 3)]);
        for _ in 0..20 {
            let r = StartRule::Random.cells(&walls, 9, &mut rng).unwrap();
            assert!(r.iter().all(|&c| walls.passable(c)), "{r:?}");
        }
        assert_eq!(
            StartRule::Random.cells(&walls, 10, &mut rng),
            Err(ConfigError::TooFewPassable { agents: 10, cells: 9 })
        );
        let e = StartRule::Given(vec![Cell::new(2, 2), Cell::new(0, 3)]).cells(&walls, 2, &mut rng).unwrap_err();
        assert_eq!(e.to_string(), "start cell (0,3) of robot 1 is a nodata cell (a wall no robot may enter)");
    }
}
