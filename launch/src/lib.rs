//! The `marlas` command line as a library: the in-process simulator, output files and plots
//! (training, experiments and process launching join as they arrive).

pub mod episode;
pub mod evaluate;
pub mod experiment;
pub mod oracle;
pub mod run;
pub mod sim;
pub mod stats;
pub mod train;
pub mod watch;

#[cfg(test)]
mod geo_tests;
#[cfg(test)]
mod walls_tests;
