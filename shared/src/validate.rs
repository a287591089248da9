//! Every message from the network checked against the run before it reaches `Brain` or `World`,
//! one function per message and direction, so the brain and the world keep their invariants
//! (cells on the grid, teammates that exist, ticks in sequence) without re-checking.
//!
//! The checks are what the world's own messages always satisfy (`coordinator::World` is the
//! reference): an observation's cell is on the grid and at most one move from the robot's last
//! cell (its start cell at tick 0), its tick is the next one and before the horizon, its links
//! and detections name real teammates (never the robot itself) in strictly increasing order,
//! every detected cell lies inside the sensing disk around the robot, and a fresh prior has the
//! run's grid. A history comes from a teammate, with exactly as many code bytes as its moves
//! need. Each refusal has a short counter name ([`Invalid::reason`]) and a message saying what
//! was wrong. The checks on the coordinator's side (act payloads) are in
//! `coordinator::runtime::intake`, on top of [`agent_msg`].

use thiserror::Error;

use crate::RobotId;
use crate::config::ModelConfig;
use crate::grid::{Cell, Grid};
use crate::protocol::CompactHistory;
use crate::protocol::agent_to_agent::HistoryMsg;
use crate::protocol::agent_to_coordinator::AgentMsg;
use crate::protocol::coordinator_to_agent::{Observation, Setup};

/// The longest controller name a setup may carry.
pub const MAX_CONTROLLER_NAME: usize = 64;

/// Why a message does not fit the run.
#[derive(Debug, Clone, Error, PartialEq)]
pub enum Invalid {
    #[error("observation for tick {tick}, expected tick {expected}")]
    Tick { tick: u32, expected: u32 },
    #[error("observation for tick {tick}, but the horizon is {horizon}")]
    PastHorizon { tick: u32, horizon: u32 },
    #[error("own cell {cell} is off the {h}x{w} grid")]
    OwnOffGrid { cell: Cell, h: usize, w: usize },
    #[error("own cell {cell} is more than one move from the last cell {last}")]
    Teleport { cell: Cell, last: Cell },
    #[error("link to robot {robot}, which is not a teammate in a team of {agents}")]
    BadLink { robot: RobotId, agents: usize },
    #[error("links are not strictly increasing")]
    UnsortedLinks,
    #[error("detection of robot {robot}, which is not a teammate in a team of {agents}")]
    BadDetection { robot: RobotId, agents: usize },
    #[error("detections are not strictly increasing by robot")]
    UnsortedDetections,
    #[error("detection of robot {robot} names cell {cell}, outside the sensing disk of radius {radius} around {own}")]
    DetectionOutside { robot: RobotId, cell: Cell, own: Cell, radius: f64 },
    #[error("detection of robot {robot} has cells that are not strictly increasing")]
    UnsortedCells { robot: RobotId },
    #[error("fresh prior is {h}x{w}, the run's grid is {gh}x{gw}")]
    PriorGrid { h: usize, w: usize, gh: usize, gw: usize },
    #[error("history from robot {sender}, which is not a teammate in a team of {agents}")]
    Sender { sender: RobotId, agents: usize },
    #[error(
        "history of {moves} moves carries {codes} code bytes and {stays} stay bytes, expected {need} and 0 or {stay_need}"
    )]
    HistorySize { moves: u16, codes: usize, stays: usize, need: usize, stay_need: usize },
    #[error("message names robot {robot}, not a robot of a team of {agents}")]
    Robot { robot: RobotId, agents: usize },
    #[error("action {action} is not one of the 8 actions")]
    Action { action: u8 },
    #[error("setup: {0}")]
    Setup(String),
}

impl Invalid {
    /// The counter this refusal is counted under.
    pub fn reason(&self) -> &'static str {
        match self {
            Invalid::Tick { .. } => "wrong_tick_observation",
            Invalid::PastHorizon { .. } => "observation_past_horizon",
            Invalid::OwnOffGrid { .. } => "own_cell_off_grid",
            Invalid::Teleport { .. } => "own_cell_teleport",
            Invalid::BadLink { .. } | Invalid::UnsortedLinks => "bad_links",
            Invalid::BadDetection { .. } | Invalid::UnsortedDetections => "bad_detections",
            Invalid::DetectionOutside { .. } | Invalid::UnsortedCells { .. } => "bad_detection_cells",
            Invalid::PriorGrid { .. } => "bad_prior",
            Invalid::Sender { .. } => "unknown_sender",
            Invalid::HistorySize { .. } => "malformed_history",
            Invalid::Robot { .. } => "unknown_robot",
            Invalid::Action { .. } => "bad_action",
            Invalid::Setup(_) => "bad_setup",
        }
    }
}

/// What a robot knows about its run once it has its setup: enough to check every message.
#[derive(Debug, Clone)]
pub struct RunView {
    pub me: RobotId,
    pub grid: Grid,
    pub agents: usize,
    pub horizon: u32,
    pub sense_radius: f64,
}

impl RunView {
    pub fn new(me: RobotId, grid: Grid, cfg: &ModelConfig) -> Self {
        Self { me, grid, agents: cfg.agents, horizon: cfg.horizon, sense_radius: cfg.sense_radius() }
    }

    fn on_grid(&self, c: Cell) -> bool {
        self.grid.contains(i64::from(c.row), i64::from(c.col))
    }

    fn teammate(&self, r: RobotId) -> bool {
        r != self.me && usize::from(r) < self.agents
    }
}

/// A setup a robot can run with: a valid configuration for the prior's grid, one start cell on
/// the grid per robot, a known robot id and a short controller name. (`Field` refuses a
/// malformed prior when it is decoded.)
pub fn setup(me: RobotId, s: &Setup) -> Result<(), Invalid> {
    let grid = s.prior.grid();
    s.config.validate(grid).map_err(|e| Invalid::Setup(e.to_string()))?;
    if usize::from(me) >= s.config.agents {
        return Err(Invalid::Setup(format!("robot {me} is not in a team of {}", s.config.agents)));
    }
    if s.starts.len() != s.config.agents {
        return Err(Invalid::Setup(format!("{} start cells for {} robots", s.starts.len(), s.config.agents)));
    }
    if let Some(c) = s.starts.iter().find(|c| !grid.contains(i64::from(c.row), i64::from(c.col))) {
        return Err(Invalid::Setup(format!("start cell {c} is off the {}x{} grid", grid.h, grid.w)));
    }
    if s.controller.len() > MAX_CONTROLLER_NAME {
        return Err(Invalid::Setup(format!("controller name of {} bytes", s.controller.len())));
    }
    Ok(())
}

/// An observation that can be the robot's next: tick `expected`, own cell on the grid and at
/// most one move from `last` (the cell of the previous observation, or the start cell).
pub fn observation(run: &RunView, obs: &Observation, expected: u32, last: Cell) -> Result<(), Invalid> {
    if obs.tick != expected {
        return Err(Invalid::Tick { tick: obs.tick, expected });
    }
    if obs.tick >= run.horizon {
        return Err(Invalid::PastHorizon { tick: obs.tick, horizon: run.horizon });
    }
    let own = obs.own;
    if !run.on_grid(own) {
        return Err(Invalid::OwnOffGrid { cell: own, h: run.grid.h, w: run.grid.w });
    }
    increasing(&obs.links, Invalid::UnsortedLinks)?;
    if let Some(&robot) = obs.links.iter().find(|&&r| !run.teammate(r)) {
        return Err(Invalid::BadLink { robot, agents: run.agents });
    }
    let robots: Vec<RobotId> = obs.detections.iter().map(|d| d.robot).collect();
    increasing(&robots, Invalid::UnsortedDetections)?;
    for d in &obs.detections {
        if !run.teammate(d.robot) {
            return Err(Invalid::BadDetection { robot: d.robot, agents: run.agents });
        }
        increasing(&d.cells, Invalid::UnsortedCells { robot: d.robot })?;
        let r = run.sense_radius;
        let inside = |c: Cell| {
            let (dr, dc) = (i64::from(c.row) - i64::from(own.row), i64::from(c.col) - i64::from(own.col));
            ((dr * dr + dc * dc) as f64) <= r * r || own.distance(c) <= r
        };
        if let Some(&cell) = d.cells.iter().find(|&&c| !run.on_grid(c) || !inside(c)) {
            return Err(Invalid::DetectionOutside { robot: d.robot, cell, own, radius: r });
        }
    }
    let far = |a: u16, b: u16| a.abs_diff(b) > 1;
    if far(own.row, last.row) || far(own.col, last.col) || (obs.tick == 0 && own != last) {
        return Err(Invalid::Teleport { cell: own, last });
    }
    match &obs.new_prior {
        Some(p) if p.grid() != run.grid => {
            Err(Invalid::PriorGrid { h: p.h(), w: p.w(), gh: run.grid.h, gw: run.grid.w })
        }
        _ => Ok(()),
    }
}

fn increasing<T: Ord>(v: &[T], err: Invalid) -> Result<(), Invalid> {
    if v.windows(2).all(|p| p[0] < p[1]) { Ok(()) } else { Err(err) }
}

/// A history from a real teammate whose encoding has exactly the bytes its moves need (the
/// brain then decodes it against the grid and checks its tick, link and length).
pub fn history(run: &RunView, msg: &HistoryMsg) -> Result<(), Invalid> {
    if !run.teammate(msg.sender) {
        return Err(Invalid::Sender { sender: msg.sender, agents: run.agents });
    }
    history_size(&msg.history)
}

/// A history encoding with exactly the bytes its moves need.
pub fn history_size(h: &CompactHistory) -> Result<(), Invalid> {
    let moves = usize::from(h.moves);
    let (need, stay_need) = ((moves * 3).div_ceil(8), moves.div_ceil(8));
    if h.codes.len() != need || !(h.stays.is_empty() || h.stays.len() == stay_need) {
        return Err(Invalid::HistorySize {
            moves: h.moves,
            codes: h.codes.len(),
            stays: h.stays.len(),
            need,
            stay_need,
        });
    }
    Ok(())
}

/// A message from a robot of a team of `agents`, with a valid action; the key it came on, the
/// tick and the robot's standing are the coordinator's to check.
pub fn agent_msg(msg: &AgentMsg, agents: usize) -> Result<(), Invalid> {
    let robot = match *msg {
        AgentMsg::Ready { robot, .. } | AgentMsg::Act { robot, .. } => robot,
    };
    if usize::from(robot) >= agents {
        return Err(Invalid::Robot { robot, agents });
    }
    match *msg {
        AgentMsg::Act { action, .. } if usize::from(action) >= crate::Action::COUNT => Err(Invalid::Action { action }),
        _ => Ok(()),
    }
}

#[cfg(test)]
#[path = "validate_tests.rs"]
mod tests;
