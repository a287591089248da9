//! Everything one MARLAS robot knows and does: teammate-position beliefs, its trajectory history
//! and what it learns from teammates' histories, its belief of the reward map, the multiresolution
//! features, the policy network, collision avoidance, and the brain that ties them into one step.
//!
//! This crate never depends on `marlas-coordinator`: a robot knows the world only through the
//! messages of `marlas_shared::protocol`.

pub mod act;
pub mod avoid;
pub mod baselines;
pub mod brain;
pub mod controller;
pub mod features;
pub mod filter;
pub mod grad;
pub mod guard;
pub mod map;
pub mod policy;
pub mod runtime;
pub mod search;
pub mod teammates;

pub use brain::{Brain, Controller, ControllerError, ControllerKind, Decision, Selection};
