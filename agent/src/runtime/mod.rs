//! The robot on the network. [`lockstep::AgentCore`] is its lockstep logic with no IO and no
//! clock (it is handed the time and its controller), so it builds without a network stack; with
//! the `net` feature, `session` is the Zenoh process around it ([`run`]).

pub mod lockstep;
#[cfg(feature = "net")]
mod session;

#[cfg(feature = "net")]
pub use session::{AgentArgs, AgentError, Outcome, run};
