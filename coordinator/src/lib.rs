//! The MARLAS world coordinator: ground truth (positions, the true field and its consumption),
//! rewards and collisions, noisy sensing, communication range, failure injection and metrics.
//! The world is a deterministic state machine ([`world::World`]); [`runtime`] holds the lockstep
//! core around it (ticks, deadlines, unplanned failures) and, with the `net` feature, the
//! `marlas-coordinator` process (a Zenoh router) that drives it,
//! and [`output`], [`extras`], [`mission`] and [`plot`] write a run's folder ([`csv_rows`]: every
//! CSV file).

pub mod csv_rows;
pub mod extras;
pub mod geo;
pub mod metrics;
pub mod mission;
pub mod output;
pub mod plan;
pub mod plot;
#[cfg(feature = "net")]
pub mod router;
pub mod runtime;
pub mod scenario;
pub mod spec;
pub mod view;
pub mod world;

pub use metrics::Summary;
pub use plan::FailurePlan;
pub use world::{Truth, World};
