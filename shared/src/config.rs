//! Model configuration: every number of the MARLAS model that the paper fixes or leaves open, and
//! the rules a learned policy is deployed under ([`Rules`]). Defaults are the paper's training
//! setting with the shipped policy's rules; the choices the paper leaves open are explained in
//! `docs/MODEL.md`.

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::grid::{Cell, Grid};
use crate::walls::Walls;

/// The numbers that the world and every robot must agree on. This struct is also the model half
/// of every run's flags and run spec (`marlas sim|run`, `marlas-coordinator`: flattened into
/// `RunArgs`), so a new model parameter is added here once: its field, its default in
/// [`Default`], its check in [`ModelConfig::validate`]; the spec key and the wire follow. Spec
/// keys are the field names. The numbers users vary are flags too (`--agents`, ...); the
/// paper's constants are spec keys only, set from the command line with `--set key=value`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::Args))]
pub struct ModelConfig {
    /// Number of robots N
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().agents))]
    pub agents: usize,
    /// Time budget H: the number of moves each robot makes
    #[cfg_attr(feature = "cli", arg(long, default_value_t = ModelConfig::default().horizon))]
    pub horizon: u32,
    /// Communication (and sensing, unless the spec key sense_radius says otherwise) radius d_cr in cells (Euclidean)
    #[cfg_attr(feature = "cli", arg(long, visible_alias = "radius", allow_hyphen_values = true,
        default_value_t = ModelConfig::default().comm_radius))]
    pub comm_radius: f64,
    /// History length l exchanged between robots
    #[cfg_attr(feature = "cli", arg(long, visible_alias = "history", default_value_t = ModelConfig::default().history_len))]
    pub history_len: usize,
    /// The rules a learned policy runs under: marlas (the shipped policy's) or paper (the
    /// paper's avoidance and inputs, argmax, no stall guard); a policy file that records its
    /// rules brings them itself (docs/MODEL.md, "Rules"; each rule is a spec key under [rules])
    #[cfg_attr(feature = "cli", arg(long, value_name = "PRESET", default_value = "marlas", value_parser = Rules::preset))]
    #[serde(default)]
    pub rules: Rules,
    /// Sensing radius for teammate detection (none: the communication radius, as in the paper;
    /// a resolved run always holds a value, see [`ModelConfig::resolved`])
    #[cfg_attr(feature = "cli", arg(skip))]
    pub sense_radius: Option<f64>,
    /// Per-cell probability that a cell inside the sensing disk reads "occupied" when it is not
    #[cfg_attr(feature = "cli", arg(skip = ModelConfig::default().false_positive))]
    pub false_positive: f64,
    /// Probability that a teammate inside the sensing disk is missed
    #[cfg_attr(feature = "cli", arg(skip = ModelConfig::default().false_negative))]
    pub false_negative: f64,
    /// Collision-avoidance range d_o in cells
    #[cfg_attr(feature = "cli", arg(skip = ModelConfig::default().avoid_radius))]
    pub avoid_radius: f64,
    /// Collision penalty beta_col (per other robot in the same cell)
    #[cfg_attr(feature = "cli", arg(skip = ModelConfig::default().beta_col))]
    pub beta_col: f64,
    /// Discount factor gamma
    #[cfg_attr(feature = "cli", arg(skip = ModelConfig::default().gamma))]
    pub gamma: f64,
    /// Training reward for entering a cell whose data is already consumed (the paper's "set to a
    /// negative value"); metrics never include it
    #[cfg_attr(feature = "cli", arg(skip = ModelConfig::default().revisit_penalty))]
    pub revisit_penalty: f64,
}

/// The rules a learned policy is trained and deployed under: what its inputs mean, how
/// collision avoidance treats its moves, how it picks a move. A policy file records the rules it
/// was trained under (`marlas_agent::policy`), and a run of that file takes them from it. Two
/// presets: [`Rules::marlas`] (the default, the shipped policy's) and [`Rules::paper`] (the
/// paper's setting). Spec keys under `[rules]`; keys left out take the marlas values.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Rules {
    /// Collision avoidance: marlas or paper ([`AvoidRule`]).
    pub avoidance: AvoidRule,
    /// Territory weight in [0, 1]: the policy's belief-map inputs count value a teammate reaches
    /// first (by straight-line distance from where it was last known) at this weight, and value
    /// it reaches as soon as the nearest teammate halfway to 1; 1 = off, the paper's inputs.
    pub territory: f64,
    /// Ticks a teammate's last history keeps its territory: a teammate not heard from for longer
    /// claims nothing.
    pub territory_stale: u32,
    /// How a deployed policy picks its move: split or argmax ([`ActRule`]); training samples.
    pub act: ActRule,
    /// The first ticks `act = "split"` applies to (argmax afterwards).
    pub act_ticks: u32,
    /// Stall-guard window in ticks, 0 = off: a robot whose last `stall_guard` cells all held no
    /// value in its belief, over at most half as many distinct cells, heads for the nearest
    /// valued cell (a deployment rule; training rollouts run without it).
    pub stall_guard: u32,
    /// Bounded teammate tracking, 0 = off (every teammate tracked exactly, the paper's): a
    /// teammate not heard from (no history, the start counting as one) for more than `forget`
    /// ticks is no longer tracked: its belief becomes the unknown prior, uniform over the
    /// passable cells, until its next history. Applies to every controller's brain.
    pub forget: u32,
    /// Decision-time search, 0 = off (the network alone, the paper's): the MARLAS policy's log
    /// probability of each move plus `search` times the value of the best `search_depth`-move
    /// sequence starting with it on the robot's own belief map (the lookahead planner's score,
    /// yielding cells teammates reach first), as a share of the most such a sequence could score.
    pub search: f64,
    /// The depth of the sequences `search` scores (1 to 5).
    pub search_depth: u32,
}

impl Default for Rules {
    fn default() -> Self {
        Self::marlas()
    }
}

impl Rules {
    /// The preset names `--rules` takes.
    pub const PRESETS: [&'static str; 2] = ["marlas", "paper"];

    /// The shipped policy's rules, the default.
    pub fn marlas() -> Self {
        Self {
            avoidance: AvoidRule::Marlas,
            territory: 0.5,
            territory_stale: 20,
            act: ActRule::Split,
            act_ticks: 20,
            stall_guard: 8,
            forget: 25,
            search: 30.0,
            search_depth: 3,
        }
    }

    /// The paper's rules: its collision avoidance, its inputs (no territory weight), argmax
    /// deployment, no stall guard, every teammate tracked exactly, the network alone (no search).
    pub fn paper() -> Self {
        Self {
            avoidance: AvoidRule::Paper,
            territory: 1.0,
            act: ActRule::Argmax,
            stall_guard: 0,
            forget: 0,
            search: 0.0,
            ..Self::marlas()
        }
    }

    /// The preset called `name` (`--rules`).
    pub fn preset(name: &str) -> Result<Self, String> {
        match name {
            "marlas" => Ok(Self::marlas()),
            "paper" => Ok(Self::paper()),
            other => Err(format!("unknown rules preset '{other}': use {}", one_of(&Self::PRESETS))),
        }
    }

    /// The rules as one line of spec keys (`avoidance = "marlas", territory = 0.5, ...`), for
    /// messages that compare two sets of rules.
    pub fn describe(&self) -> String {
        format!(
            "avoidance = \"{}\", territory = {}, territory_stale = {}, act = \"{}\", act_ticks = {}, stall_guard = {}, \
             forget = {}, search = {}, search_depth = {}",
            self.avoidance,
            self.territory,
            self.territory_stale,
            self.act,
            self.act_ticks,
            self.stall_guard,
            self.forget,
            self.search,
            self.search_depth
        )
    }

    /// Refuses rules that cannot work.
    pub fn validate(&self) -> Result<(), ConfigError> {
        check((0.0..=1.0).contains(&self.territory), "rules.territory", self.territory, "in [0, 1] (1 = off)")?;
        check(self.territory_stale <= 100_000, "rules.territory_stale", self.territory_stale, "at most 100000 ticks")?;
        check(self.act_ticks <= 100_000, "rules.act_ticks", self.act_ticks, "at most 100000 ticks")?;
        check(self.stall_guard <= 1000, "rules.stall_guard", self.stall_guard, "between 0 (off) and 1000 ticks")?;
        check(self.forget <= 100_000, "rules.forget", self.forget, "between 0 (off) and 100000 ticks")?;
        check((0.0..=100.0).contains(&self.search), "rules.search", self.search, "in [0, 100] (0 = off)")?;
        check((1..=5).contains(&self.search_depth), "rules.search_depth", self.search_depth, "between 1 and 5")
    }
}

/// Collision avoidance (`docs/MODEL.md`, "Collision avoidance"): within d_o of a teammate the
/// controller's move is replaced by the move best aligned with the repulsive force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum AvoidRule {
    /// Teammates are where the robot knows them to be: a teammate whose history of this tick
    /// arrived at the cell it ends on, any other where the sensor detected it on this tick and,
    /// within one move, on the previous one. A controller move that already points away from
    /// them stands. Avoidance picks only moves that leave the cell, and not onto a teammate
    /// within d_o unless no other move is left.
    Marlas,
    /// The paper's rule: every raw detection (false positives included) repels, every move is
    /// replaced while a teammate is within d_o, and any move not into a wall may be chosen
    /// (a move off the grid stays in the cell).
    Paper,
}

impl AvoidRule {
    /// Whether avoidance steers from known teammates (else from every raw detection).
    pub fn known_teammates(self) -> bool {
        self == AvoidRule::Marlas
    }

    /// Whether a controller move that points away from the teammates stands.
    pub fn keeps_moves_away(self) -> bool {
        self == AvoidRule::Marlas
    }

    /// Whether avoidance and the split rule pick only moves that leave the cell.
    pub fn leaving_only(self) -> bool {
        self == AvoidRule::Marlas
    }
}

/// How a deployed learned policy picks its move from its probabilities.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ActRule {
    /// The most probable allowed move every tick (the paper's deployment).
    Argmax,
    /// For the first `act_ticks` ticks, robots that know they share a cell (a teammate's history
    /// of this tick ends on it) take distinct moves: the one with the r-th lowest id among them
    /// takes its policy's (r+1)-th most probable allowed move, and collision avoidance does not
    /// replace it; argmax otherwise.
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

named_values!(AvoidRule, "avoidance rule", Marlas => "marlas", Paper => "paper");
named_values!(ActRule, "deployment rule", Argmax => "argmax", Split => "split");

impl Default for ModelConfig {
    fn default() -> Self {
        Self {
            agents: 5,
            horizon: 200,
            comm_radius: 10.0,
            history_len: 50,
            rules: Rules::marlas(),
            sense_radius: None,
            false_positive: 0.001,
            false_negative: 0.05,
            avoid_radius: 2.0,
            beta_col: -2.0,
            gamma: 0.9,
            revisit_penalty: -0.1,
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
        self.rules.validate()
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
        for a in [ActRule::Argmax, ActRule::Split] {
            assert_eq!(a.to_string().parse::<ActRule>(), Ok(a));
            // The name's spelling is the spec's (serde) spelling.
            assert_eq!(serde_json::to_string(&a).unwrap(), format!("\"{a}\""));
        }
        for a in [AvoidRule::Marlas, AvoidRule::Paper] {
            assert_eq!(a.to_string().parse::<AvoidRule>(), Ok(a));
            assert_eq!(serde_json::to_string(&a).unwrap(), format!("\"{a}\""));
        }
        assert_eq!("greedy".parse::<ActRule>(), Err("unknown deployment rule 'greedy': use argmax or split".into()));
        assert_eq!("x".parse::<AvoidRule>(), Err("unknown avoidance rule 'x': use marlas or paper".into()));
    }

    #[test]
    fn the_presets_and_their_names() {
        assert_eq!(Rules::preset("marlas"), Ok(Rules::default()));
        let paper = Rules::preset("paper").unwrap();
        assert_eq!(
            (paper.avoidance, paper.territory, paper.act, paper.stall_guard),
            (AvoidRule::Paper, 1.0, ActRule::Argmax, 0)
        );
        assert_eq!(Rules::preset("lab"), Err("unknown rules preset 'lab': use marlas or paper".into()));
        assert_eq!(
            Rules::marlas().describe(),
            "avoidance = \"marlas\", territory = 0.5, territory_stale = 20, act = \"split\", act_ticks = 20, stall_guard = 8, \
             forget = 25, search = 30, search_depth = 3"
        );
        // A [rules] table that names some keys takes the marlas values for the others; a
        // stranger is refused by name.
        let some: Rules = serde_json::from_str(r#"{"avoidance": "paper", "territory": 1.0}"#).unwrap();
        assert_eq!(some, Rules { avoidance: AvoidRule::Paper, territory: 1.0, ..Rules::marlas() });
        let e = serde_json::from_str::<Rules>(r#"{"avoid_on": "known"}"#).unwrap_err().to_string();
        assert!(e.contains("unknown field `avoid_on`"), "{e}");
    }

    #[test]
    fn defaults_are_valid_and_bad_values_refused() {
        let g = Grid::new(30, 30);
        ModelConfig::default().validate(g).unwrap();
        let bad = ModelConfig { comm_radius: -1.0, ..ModelConfig::default() };
        assert!(matches!(bad.validate(g), Err(ConfigError::OutOfRange { name: "comm_radius", .. })));
        let crowd = ModelConfig { agents: 10, ..ModelConfig::default() };
        assert_eq!(crowd.validate(Grid::new(3, 3)), Err(ConfigError::TooManyRobots { agents: 10, h: 3, w: 3 }));
        let with = |rules: Rules| ModelConfig { rules, ..ModelConfig::default() };
        for territory in [f64::NAN, -0.1, 1.5, f64::INFINITY] {
            let bad = with(Rules { territory, ..Rules::marlas() });
            assert!(
                matches!(bad.validate(g), Err(ConfigError::OutOfRange { name: "rules.territory", .. })),
                "{territory}"
            );
        }
        for territory in [0.0, 1.0] {
            with(Rules { territory, ..Rules::marlas() }).validate(g).unwrap();
        }
        with(Rules::paper()).validate(g).unwrap();
        let stale = with(Rules { territory_stale: 100_001, ..Rules::marlas() });
        assert!(matches!(stale.validate(g), Err(ConfigError::OutOfRange { name: "rules.territory_stale", .. })));
        let ticks = with(Rules { act_ticks: 100_001, ..Rules::marlas() });
        assert!(matches!(ticks.validate(g), Err(ConfigError::OutOfRange { name: "rules.act_ticks", .. })));
        let guard = with(Rules { stall_guard: 1001, ..Rules::marlas() });
        assert!(matches!(guard.validate(g), Err(ConfigError::OutOfRange { name: "rules.stall_guard", .. })));
        let forget = with(Rules { forget: 100_001, ..Rules::marlas() });
        assert!(matches!(forget.validate(g), Err(ConfigError::OutOfRange { name: "rules.forget", .. })));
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
