//! The vocabulary both sides of MARLAS speak: grid geometry and the 8 actions, reward fields,
//! configuration, seeded random streams and (with the runtime) the wire protocol.

pub mod atomic;
#[cfg(feature = "net")]
pub mod auth;
pub mod config;
pub mod controller;
pub mod field;
pub mod geo;
pub mod grid;
pub mod limits;
pub mod net;
pub mod overlay;
pub mod policy_file;
pub mod protocol;
pub mod rng;
pub mod validate;
pub mod view;
pub mod walls;

pub use atomic::write_atomic;
pub use grid::{Action, Cell, Grid};
pub use walls::Walls;

/// This build's id: a hash of the sources that decide how robots and the world behave (see
/// `shared/build.rs`). Robots and the coordinator of one run must share it.
pub const BUILD_ID: &str = env!("MARLAS_BUILD_ID");

/// What `--version` prints for every MARLAS binary: the crate version and the build id.
pub const VERSION: &str = concat!(env!("CARGO_PKG_VERSION"), " (build ", env!("MARLAS_BUILD_ID"), ")");

/// [`BUILD_ID`] as a number, as the robots' Ready message carries it.
pub fn build_id() -> u64 {
    u64::from_str_radix(BUILD_ID, 16).unwrap_or(0)
}

/// A robot's identity: 0-based index in the team.
pub type RobotId = u16;
