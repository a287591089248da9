//! Integration tests that start the real `marlas`, `marlas-coordinator` and `marlas-agent`
//! binaries (build them first: `cargo build --workspace --bins`), one test binary with a module
//! per topic.

mod builds;
mod crashes;
mod docker;
mod equivalence;
mod experiments;
mod failures;
mod foreign;
mod missions;
mod outputs;
mod python;
mod routers;
mod security;
mod spec;
mod support;
mod two_runs;
mod validation;
mod watch;
