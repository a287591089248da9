//! The controllers by name: what `--controller`, a run spec's `controller` key, the experiments
//! and the wire's `Setup` call them. One enum, so clap lists and checks the names, serde reads
//! and writes them, and no name is matched by hand elsewhere.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A controller name that no robot knows.
#[derive(Debug, Clone, Error, PartialEq, Eq)]
#[error("unknown controller '{0}': use marlas, marlas-blind, independent, darp, maxima, lookahead, greedy or random")]
pub struct UnknownController(pub String);

/// Every controller a robot can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
pub enum ControllerKind {
    /// The learned MARLAS policy (the shipped one unless a policy file is given)
    Marlas,
    /// The MARLAS policy with its teammate-belief inputs zeroed
    MarlasBlind,
    /// The single-robot policy trained alone
    Independent,
    /// DARP partitions with coverage paths
    Darp,
    /// Maxima search
    Maxima,
    /// Depth-d planner on the robot's belief map, yielding cells teammates reach first
    Lookahead,
    /// The best neighbouring cell
    Greedy,
    /// A uniformly random allowed move
    Random,
}

impl ControllerKind {
    /// Every controller, in the order tables list them.
    pub const ALL: [ControllerKind; 8] = [
        ControllerKind::Marlas,
        ControllerKind::MarlasBlind,
        ControllerKind::Independent,
        ControllerKind::Darp,
        ControllerKind::Maxima,
        ControllerKind::Lookahead,
        ControllerKind::Greedy,
        ControllerKind::Random,
    ];

    /// The name on the command line, in specs and on the wire.
    pub fn name(self) -> &'static str {
        match self {
            ControllerKind::Marlas => "marlas",
            ControllerKind::MarlasBlind => "marlas-blind",
            ControllerKind::Independent => "independent",
            ControllerKind::Darp => "darp",
            ControllerKind::Maxima => "maxima",
            ControllerKind::Lookahead => "lookahead",
            ControllerKind::Greedy => "greedy",
            ControllerKind::Random => "random",
        }
    }

    /// The controller called `name`.
    pub fn from_name(name: &str) -> Result<Self, UnknownController> {
        Self::ALL.into_iter().find(|k| k.name() == name).ok_or_else(|| UnknownController(name.to_string()))
    }

    /// Whether it runs a learned policy (and so takes a policy file).
    pub fn learned(self) -> bool {
        matches!(self, ControllerKind::Marlas | ControllerKind::MarlasBlind | ControllerKind::Independent)
    }
}

/// The lookahead planner's parameters: the run spec's `[lookahead]` table
/// (`--set lookahead.depth=4`), carried to every robot in the Setup.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Lookahead {
    /// Depth d: 8^d move sequences scored per decision, 1 to 5.
    pub depth: u32,
}

impl Default for Lookahead {
    fn default() -> Self {
        Self { depth: 3 }
    }
}

impl Lookahead {
    /// Refuses a depth the planner cannot afford.
    pub fn validate(&self) -> Result<(), crate::config::ConfigError> {
        if (1..=5).contains(&self.depth) {
            Ok(())
        } else {
            Err(crate::config::ConfigError::OutOfRange {
                name: "lookahead.depth",
                value: self.depth.to_string(),
                expected: "between 1 and 5 moves",
            })
        }
    }
}

impl std::str::FromStr for ControllerKind {
    type Err = UnknownController;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::from_name(s)
    }
}

impl std::fmt::Display for ControllerKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// serde, `FromStr` and the wire name agree on every name (clap's ValueEnum is checked in
    /// marlas-agent, which builds each controller).
    #[test]
    fn every_name_means_the_same_everywhere() {
        for k in ControllerKind::ALL {
            assert_eq!(serde_json::to_string(&k).unwrap(), format!("\"{}\"", k.name()), "serde");
            assert_eq!(k.name().parse::<ControllerKind>(), Ok(k));
            assert_eq!(k.to_string(), k.name());
        }
        let e = "nope".parse::<ControllerKind>().unwrap_err().to_string();
        assert!(e.contains("unknown controller 'nope'"), "{e}");
    }
}
