//! The controllers: how a robot picks its action before collision avoidance (`docs/MODEL.md`,
//! "Controllers"), by name ([`ControllerKind`]) or with an already-loaded network, and the
//! rules a learned one's policy file records.

use std::sync::Arc;

use marlas_shared::RobotId;
use marlas_shared::controller::ControllerKind;
use marlas_shared::protocol::coordinator_to_agent::Setup;
use thiserror::Error;

use crate::brain::SetupError;
use crate::policy::Mlp;

/// How a robot picks its action before collision avoidance: the controller's parameters and,
/// for the planners, the state one robot keeps between ticks (fresh when a [`Brain`] starts).
#[derive(Debug, Clone)]
pub enum Controller {
    /// The learned MARLAS policy.
    Marlas(Arc<Mlp>),
    /// The MARLAS network with its 24 teammate-belief inputs zeroed and the belief map read as
    /// if alone (estimation and histories unchanged): how much the policy uses the teammate
    /// channel.
    Blind(Arc<Mlp>),
    /// The paper's "independently trained" baseline: a policy trained as a single robot, run
    /// without teammate-position estimation; its belief map learns only from the full
    /// trajectory histories it receives, and its teammate features are zero as in training.
    Independent(Arc<Mlp>),
    /// Move to the best-valued neighbouring cell of the belief map (ties broken at random).
    Greedy,
    /// A uniform random walk.
    Random,
    /// DARP area division planned once from the prior and all starts, then a coverage path of
    /// the robot's region; greedy once the path is done (`crate::baselines`). The path is
    /// planned when the brain starts.
    Darp(Arc<crate::baselines::DarpPlanner>, Option<crate::baselines::PathFollower>),
    /// Maxima search on the robot's own belief map (`crate::baselines::maxima`).
    Maxima(crate::baselines::Maxima),
    /// Depth-d lookahead on the belief map, yielding cells teammates reach first
    /// (`crate::baselines::lookahead`; d = the Setup's `lookahead.depth`).
    Lookahead(crate::baselines::lookahead::Scratch),
}

impl Controller {
    pub fn name(&self) -> &'static str {
        self.kind().name()
    }
}

/// A controller that cannot be built.
#[derive(Debug, Error)]
pub enum ControllerError {
    #[error(transparent)]
    Unknown(#[from] marlas_shared::controller::UnknownController),
    #[error(transparent)]
    Policy(#[from] crate::policy::PolicyError),
}

impl Controller {
    /// The controller called `name`; the learned ones use the policy at `policy` or the shipped one.
    pub fn from_name(name: &str, policy: Option<&std::path::Path>) -> Result<Self, ControllerError> {
        Self::of(name.parse()?, policy)
    }

    /// The controller `kind`; the learned ones use the policy at `policy` (read only for them) or
    /// the shipped one.
    pub fn of(kind: ControllerKind, policy: Option<&std::path::Path>) -> Result<Self, ControllerError> {
        let learned =
            matches!(kind, ControllerKind::Marlas | ControllerKind::MarlasBlind | ControllerKind::Independent);
        let policy = match policy {
            Some(p) if learned => Some(Arc::new(Mlp::load(p)?)),
            _ => None,
        };
        Ok(Self::with_policy(kind, policy))
    }

    /// The controller `kind` with an already-loaded network: the learned ones use `policy` or the
    /// shipped one (embedded, so this reads no file).
    pub fn with_policy(kind: ControllerKind, policy: Option<Arc<Mlp>>) -> Self {
        let net = |shipped: fn() -> Mlp| policy.clone().unwrap_or_else(|| Arc::new(shipped()));
        match kind {
            ControllerKind::Marlas => Controller::Marlas(net(crate::policy::shipped)),
            ControllerKind::MarlasBlind => Controller::Blind(net(crate::policy::shipped)),
            ControllerKind::Independent => Controller::Independent(net(crate::policy::shipped_independent)),
            ControllerKind::Greedy => Controller::Greedy,
            ControllerKind::Random => Controller::Random,
            ControllerKind::Darp => Controller::Darp(Arc::new(crate::baselines::DarpPlanner::default()), None),
            ControllerKind::Maxima => Controller::Maxima(Default::default()),
            ControllerKind::Lookahead => Controller::Lookahead(Default::default()),
        }
    }

    /// Fresh per-robot state for robot `id` of this setup: DARP plans its path, the other
    /// planners start empty.
    pub(crate) fn start(&mut self, id: RobotId, setup: &Setup) -> Result<(), SetupError> {
        match self {
            Controller::Darp(planner, path) => *path = Some(crate::baselines::PathFollower::darp(planner, id, setup)?),
            Controller::Maxima(m) => *m = Default::default(),
            Controller::Lookahead(scratch) => *scratch = Default::default(),
            _ => {}
        }
        Ok(())
    }

    /// The rules its policy file records (none for a baseline or a file that does not say).
    pub fn rules(&self) -> Option<&marlas_shared::config::Rules> {
        match self {
            Controller::Marlas(net) | Controller::Blind(net) | Controller::Independent(net) => net.rules.as_ref(),
            _ => None,
        }
    }

    /// Refuses to run a policy under other rules than its file records (the robot process's
    /// check of the world's Setup; in-process callers may measure a policy under changed rules
    /// on purpose, e.g. without its stall guard).
    pub fn check_rules(&self, run: &marlas_shared::config::Rules) -> Result<(), SetupError> {
        match self.rules() {
            Some(trained) if trained != run => {
                Err(SetupError::Rules { trained: trained.describe(), run: run.describe() })
            }
            _ => Ok(()),
        }
    }

    /// What kind of controller this is.
    pub fn kind(&self) -> ControllerKind {
        match self {
            Controller::Marlas(_) => ControllerKind::Marlas,
            Controller::Blind(_) => ControllerKind::MarlasBlind,
            Controller::Independent(_) => ControllerKind::Independent,
            Controller::Greedy => ControllerKind::Greedy,
            Controller::Random => ControllerKind::Random,
            Controller::Darp(..) => ControllerKind::Darp,
            Controller::Maxima(_) => ControllerKind::Maxima,
            Controller::Lookahead(_) => ControllerKind::Lookahead,
        }
    }
}
