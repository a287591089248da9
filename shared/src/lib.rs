//! The vocabulary both sides of MARLAS speak: grid geometry and the 8 actions, reward fields,
//! configuration, seeded random streams and (with the runtime) the wire protocol.

pub mod config;
pub mod field;
pub mod grid;
pub mod net;
pub mod protocol;
pub mod rng;

pub use grid::{Action, Cell, Grid};

/// A robot's identity: 0-based index in the team.
pub type RobotId = u16;
