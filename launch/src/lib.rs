//! The `marlas` command line as a library: the in-process episode loop and `sim`, `train`,
//! `evaluate`, `experiment` (with the centralised oracle baseline and the statistics behind its
//! confidence intervals) and, with the `net` feature, `run`, which launches the coordinator and
//! agent processes, and `watch`. Without it the crate links no network stack.

pub use marlas_coordinator::plot::chart;
pub mod episode;
pub mod evaluate;
pub mod experiment;
pub mod oracle;
pub mod progress;
#[cfg(feature = "net")]
pub mod routers;
#[cfg(feature = "net")]
pub mod run;
pub mod sim;
pub mod stall;
pub mod stats;
pub mod train;
#[cfg(feature = "net")]
pub mod watch;

#[cfg(test)]
mod geo_tests;
#[cfg(test)]
mod rasters_tests;
#[cfg(test)]
mod walls_tests;
