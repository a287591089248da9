//! The MARLAS world coordinator: ground truth (positions, the true field and its consumption),
//! rewards and collisions, noisy sensing, communication range, failure injection and metrics.
//! The world is a deterministic state machine ([`world::World`]); [`runtime`] is the
//! `marlas-coordinator` process around it (a Zenoh router, lockstep ticks, unplanned failures),
//! and [`output`], [`extras`] and [`plot`] write a run's folder ([`csv_rows`]: every CSV file).

pub mod csv_rows;
pub mod extras;
pub mod geo;
pub mod metrics;
pub mod output;
pub mod plan;
pub mod plot;
pub mod router;
pub mod runtime;
pub mod scenario;
pub mod spec;
pub mod view;
pub mod world;

pub use metrics::Summary;
pub use plan::FailurePlan;
pub use world::{Truth, World};
