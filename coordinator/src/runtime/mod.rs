//! The world on the network. [`lockstep::CoordinatorCore`] holds the run's rules (handshake,
//! deadlines, what is accepted from the network, lost robots, the stop) with no IO: it is handed
//! the time and every payload, so it builds without a network stack. With the `net` feature,
//! `session` is the Zenoh process around it ([`run`]).

pub mod faults;
pub mod intake;
pub mod lockstep;
pub mod relay;
#[cfg(feature = "net")]
mod session;

#[cfg(feature = "net")]
pub use session::{CoordinatorArgs, Finished, run, stop_signal};
