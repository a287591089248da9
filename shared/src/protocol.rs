//! The wire protocol: every message that crosses a process boundary, in one module per direction,
//! and the one `encode`/`decode` pair that names postcard. Every message travels inside an
//! [`Envelope`] carrying [`PROTOCOL_VERSION`]; `decode` refuses another version with a readable
//! error and rejects trailing bytes. The in-process simulator passes these same values.

use serde::{Deserialize, Serialize, de::DeserializeOwned};
use thiserror::Error;

use crate::RobotId;
use crate::grid::{Cell, Grid};

/// Bumped whenever the encoding of any message changes (golden-byte tests pin it).
pub const PROTOCOL_VERSION: u16 = 11;

/// What every payload on the wire is: the version, then the message.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Envelope<T> {
    pub version: u16,
    pub body: T,
}

/// A payload that cannot be accepted.
#[derive(Debug, Error, PartialEq)]
pub enum DecodeError {
    #[error("empty payload")]
    Empty,
    #[error("protocol version {found} received, this build speaks version {expected}")]
    Version { found: u16, expected: u16 },
    #[error("malformed payload: {0}")]
    Malformed(String),
    #[error("{0} trailing bytes after the message")]
    Trailing(usize),
}

/// Encodes a message with the current protocol version.
pub fn encode<T: Serialize>(body: &T) -> Vec<u8> {
    let env = Envelope { version: PROTOCOL_VERSION, body };
    postcard::to_stdvec(&env).expect("postcard serialisation of protocol types cannot fail")
}

/// Decodes a message, checking the version first so a newer peer gets a clear refusal.
pub fn decode<T: DeserializeOwned>(bytes: &[u8]) -> Result<T, DecodeError> {
    if bytes.is_empty() {
        return Err(DecodeError::Empty);
    }
    let (version, _) = postcard::take_from_bytes::<u16>(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::Version { found: version, expected: PROTOCOL_VERSION });
    }
    let (env, rest) =
        postcard::take_from_bytes::<Envelope<T>>(bytes).map_err(|e| DecodeError::Malformed(e.to_string()))?;
    if !rest.is_empty() {
        return Err(DecodeError::Trailing(rest.len()));
    }
    Ok(env.body)
}

/// Messages from the world coordinator to one robot.
pub mod coordinator_to_agent {
    use super::*;
    use crate::config::ModelConfig;
    use crate::field::Field;

    /// Everything a robot is told once, before the first tick.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct Setup {
        pub run_seed: u64,
        pub config: ModelConfig,
        /// The prior reward map F every robot starts from (the world keeps its own truth).
        pub prior: Field,
        /// Every robot's start cell, indexed by robot id.
        pub starts: Vec<Cell>,
        /// The controller every robot runs (`marlas`, `greedy`, ...).
        pub controller: String,
        /// The lookahead controller's parameters.
        pub lookahead: crate::controller::Lookahead,
    }

    /// The noisy detections of one teammate inside the observer's sensing disk.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct Detection {
        pub robot: RobotId,
        pub cells: Vec<Cell>,
    }

    /// What a robot learns from the world at the start of a tick.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct Observation {
        pub tick: u32,
        /// The robot's own cell (from its own localisation).
        pub own: Cell,
        /// Detections per teammate, sorted by robot id; teammates with no detection are absent.
        pub detections: Vec<Detection>,
        /// Teammates this robot may exchange histories with this tick, sorted.
        pub links: Vec<RobotId>,
        /// Whether teammate-position estimation runs this tick (off in the paper's scenario three).
        pub estimation: bool,
        /// A fresh prior map, given at some ticks of a changing field.
        pub new_prior: Option<Field>,
    }

    /// Why a robot must stop.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
    pub enum StopReason {
        /// The episode reached its horizon.
        Finished,
        /// The failure plan stops this robot: it halts and falls silent.
        Failed,
        /// The coordinator is shutting down early.
        Aborted,
    }

    /// The histories the world delivers to a robot for one tick: those of every teammate it
    /// linked the robot with that sent one in time, sorted by sender. The world is the radio
    /// channel: a robot sends its history once a tick, and the world hands it to the teammates
    /// within range, one message per receiver.
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct Heard {
        pub tick: u32,
        pub histories: Vec<super::agent_to_agent::HistoryMsg>,
    }

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub enum WorldMsg {
        Setup(Box<Setup>),
        Observe(Observation),
        Stop(StopReason),
        Heard(Heard),
    }
}

/// Messages from a robot to the world coordinator.
pub mod agent_to_coordinator {
    use super::*;

    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub enum AgentMsg {
        /// The robot has its setup and is ready for tick 0; `build` is its `crate::build_id()`,
        /// which the coordinator checks against its own.
        Ready { robot: RobotId, build: u64 },
        /// The robot's action for `tick` (an index into `Action::ALL`).
        Act { robot: RobotId, tick: u32, action: u8 },
    }
}

/// Messages between robots.
pub mod agent_to_agent {
    use super::*;

    /// A robot's last positions, sent once a tick to the world, which delivers it to the
    /// teammates it links the robot with ([`super::coordinator_to_agent::Heard`]).
    #[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
    pub struct HistoryMsg {
        pub sender: RobotId,
        pub tick: u32,
        pub history: CompactHistory,
    }
}

/// A trajectory in compact form: the oldest cell, then one 3-bit code per move (the 8 actions
/// of [`crate::grid::Action`]), packed little-endian; a move that stayed in place is marked in an
/// optional stay bitmap (empty when the robot always moved, which is the usual case). For l = 50
/// this is 4 + 1 + 19 bytes, plus 7 when any stay occurred.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CompactHistory {
    pub start: Cell,
    pub moves: u16,
    pub codes: Vec<u8>,
    pub stays: Vec<u8>,
}

/// Why a compact history is not a trajectory on this grid.
#[derive(Debug, Error, PartialEq)]
pub enum HistoryError {
    #[error("history has {moves} moves but only {bytes} code bytes")]
    Truncated { moves: u16, bytes: usize },
    #[error("history leaves the {h}x{w} grid at move {step}")]
    OffGrid { step: usize, h: usize, w: usize },
    #[error("history stay bitmap has {found} bytes, expected 0 or {expected}")]
    StayMask { found: usize, expected: usize },
}

impl CompactHistory {
    /// Encodes consecutive 8-connected (or repeated) positions. Positions further apart are a
    /// caller bug and are encoded as a stay.
    pub fn encode(positions: &[Cell]) -> Self {
        let start = positions.first().copied().unwrap_or(Cell::new(0, 0));
        let moves = positions.len().saturating_sub(1);
        let mut codes = vec![0u8; (moves * 3).div_ceil(8)];
        let mut stays = vec![0u8; moves.div_ceil(8)];
        let mut any_stay = false;
        for (k, pair) in positions.windows(2).enumerate() {
            let dr = i64::from(pair[1].row) - i64::from(pair[0].row);
            let dc = i64::from(pair[1].col) - i64::from(pair[0].col);
            let code = crate::grid::Action::ALL.iter().position(|a| a.delta() == (dr, dc));
            match code {
                Some(c) => put_bits(&mut codes, k * 3, c as u8),
                None => {
                    any_stay = true;
                    stays[k / 8] |= 1 << (k % 8);
                }
            }
        }
        if !any_stay {
            stays.clear();
        }
        Self { start, moves: moves as u16, codes, stays }
    }

    /// Decodes the positions, checking every one lies on `grid`.
    pub fn decode(&self, grid: Grid) -> Result<Vec<Cell>, HistoryError> {
        let moves = usize::from(self.moves);
        if self.codes.len() < (moves * 3).div_ceil(8) {
            return Err(HistoryError::Truncated { moves: self.moves, bytes: self.codes.len() });
        }
        if !self.stays.is_empty() && self.stays.len() != moves.div_ceil(8) {
            return Err(HistoryError::StayMask { found: self.stays.len(), expected: moves.div_ceil(8) });
        }
        let off = |step| HistoryError::OffGrid { step, h: grid.h, w: grid.w };
        if !grid.contains(i64::from(self.start.row), i64::from(self.start.col)) {
            return Err(off(0));
        }
        let mut out = Vec::with_capacity(moves + 1);
        let mut cur = self.start;
        out.push(cur);
        for k in 0..moves {
            let stay = !self.stays.is_empty() && self.stays[k / 8] & (1 << (k % 8)) != 0;
            if !stay {
                let (dr, dc) = crate::grid::Action::ALL[usize::from(get_bits(&self.codes, k * 3))].delta();
                let (r, c) = (i64::from(cur.row) + dr, i64::from(cur.col) + dc);
                if !grid.contains(r, c) {
                    return Err(off(k + 1));
                }
                cur = Cell::new(r as u16, c as u16);
            }
            out.push(cur);
        }
        Ok(out)
    }
}

fn put_bits(buf: &mut [u8], bit: usize, code: u8) {
    for i in 0..3 {
        if code & (1 << i) != 0 {
            buf[(bit + i) / 8] |= 1 << ((bit + i) % 8);
        }
    }
}

fn get_bits(buf: &[u8], bit: usize) -> u8 {
    (0..3).fold(0, |acc, i| acc | (((buf[(bit + i) / 8] >> ((bit + i) % 8)) & 1) << i))
}

#[cfg(test)]
mod tests {
    use super::agent_to_agent::HistoryMsg;
    use super::agent_to_coordinator::AgentMsg;
    use super::coordinator_to_agent::{Heard, WorldMsg};
    use super::*;

    fn walk() -> Vec<Cell> {
        let g = Grid::new(30, 30);
        let mut cur = Cell::new(5, 5);
        let mut out = vec![cur];
        for k in 0..50 {
            cur = g.step(cur, crate::grid::Action::ALL[(k * 5 + k / 3) % 8]);
            out.push(cur);
        }
        out
    }

    #[test]
    fn history_round_trips_and_is_compact() {
        let g = Grid::new(30, 30);
        let path = walk();
        let h = CompactHistory::encode(&path);
        assert_eq!(h.decode(g).unwrap(), path);
        let msg = HistoryMsg { sender: 3, tick: 60, history: h };
        let bytes = encode(&msg);
        assert!(bytes.len() <= 30, "history of 50 moves took {} bytes", bytes.len());
        assert_eq!(decode::<HistoryMsg>(&bytes).unwrap(), msg);
    }

    #[test]
    fn history_with_stays_round_trips() {
        let g = Grid::new(4, 4);
        let path = vec![Cell::new(0, 0), Cell::new(0, 0), Cell::new(1, 1), Cell::new(1, 1), Cell::new(0, 1)];
        let h = CompactHistory::encode(&path);
        assert_eq!(h.stays.len(), 1);
        assert_eq!(h.decode(g).unwrap(), path);
    }

    #[test]
    fn forged_histories_are_refused() {
        let g = Grid::new(4, 4);
        let h = CompactHistory { start: Cell::new(0, 0), moves: 2, codes: vec![0], stays: vec![] };
        assert_eq!(h.decode(g), Err(HistoryError::OffGrid { step: 1, h: 4, w: 4 }));
        let t = CompactHistory { start: Cell::new(0, 0), moves: 40, codes: vec![0], stays: vec![] };
        assert!(matches!(t.decode(g), Err(HistoryError::Truncated { .. })));
    }

    #[test]
    fn golden_bytes() {
        // Pin the wire: changing these bytes is a protocol change (bump PROTOCOL_VERSION).
        let act = AgentMsg::Act { robot: 2, tick: 300, action: 5 };
        assert_eq!(encode(&act), vec![11, 1, 2, 172, 2, 5]);
        let hist = HistoryMsg {
            sender: 1,
            tick: 2,
            history: CompactHistory::encode(&[Cell::new(1, 1), Cell::new(0, 1), Cell::new(0, 2)]),
        };
        assert_eq!(encode(&hist), vec![11, 1, 2, 1, 1, 2, 1, 16, 0]);
        let heard = WorldMsg::Heard(Heard { tick: 2, histories: vec![hist] });
        assert_eq!(encode(&heard), vec![11, 3, 2, 1, 1, 2, 1, 1, 2, 1, 16, 0]);
    }

    #[test]
    fn golden_bytes_of_a_prior_with_nodata() {
        // The prior map carries its nodata cells (walls) to every robot.
        use super::coordinator_to_agent::{Observation, WorldMsg};
        let prior = crate::field::Field::with_nodata(1, 2, vec![0.5, 7.0], vec![false, true]).unwrap();
        let obs = WorldMsg::Observe(Observation {
            tick: 0,
            own: Cell::new(0, 0),
            detections: vec![],
            links: vec![],
            estimation: true,
            new_prior: Some(prior),
        });
        let mut want = vec![11, 1, 0, 0, 0, 0, 0, 1, 1, 1, 2, 2];
        want.extend_from_slice(&0.5f64.to_le_bytes());
        want.extend_from_slice(&0.0f64.to_le_bytes());
        want.extend_from_slice(&[2, 0, 1]);
        assert_eq!(encode(&obs), want);
        assert_eq!(decode::<WorldMsg>(&want).unwrap(), obs);
    }

    #[test]
    fn the_setup_carries_the_rules() {
        use super::coordinator_to_agent::{Setup, WorldMsg};
        use crate::config::{ActRule, ModelConfig, Rules};
        let with = |rules: Rules| ModelConfig { rules, ..ModelConfig::default() };
        let configs = [
            with(Rules::marlas()),
            with(Rules::paper()),
            with(Rules { territory: 0.0, territory_stale: 7, ..Rules::marlas() }),
            with(Rules { act: ActRule::Argmax, act_ticks: 3, stall_guard: 0, ..Rules::paper() }),
        ];
        for config in configs {
            let setup = Setup {
                run_seed: 1,
                config,
                prior: crate::field::Field::new(2, 2, vec![1.0; 4]).unwrap(),
                starts: vec![Cell::new(0, 0)],
                controller: "marlas".into(),
                lookahead: crate::controller::Lookahead { depth: 2 },
            };
            let msg = WorldMsg::Setup(Box::new(setup));
            assert_eq!(decode::<WorldMsg>(&encode(&msg)).unwrap(), msg);
        }
    }

    #[test]
    fn wrong_version_garbage_and_trailing_bytes_are_refused() {
        let mut bytes = encode(&AgentMsg::Ready { robot: 1, build: 7 });
        bytes[0] = PROTOCOL_VERSION as u8 + 1; // a version this build does not speak
        let found = PROTOCOL_VERSION + 1;
        assert_eq!(decode::<AgentMsg>(&bytes), Err(DecodeError::Version { found, expected: PROTOCOL_VERSION }));
        assert!(matches!(decode::<AgentMsg>(&[PROTOCOL_VERSION as u8, 200, 200, 200]), Err(DecodeError::Malformed(_))));
        let mut ok = encode(&AgentMsg::Ready { robot: 1, build: 7 });
        ok.push(0);
        assert_eq!(decode::<AgentMsg>(&ok), Err(DecodeError::Trailing(1)));
        assert_eq!(decode::<AgentMsg>(&[]), Err(DecodeError::Empty));
    }
}
