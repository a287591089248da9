//! The networked robot's lockstep logic with no IO: it turns decoded-or-not payloads, teammate
//! liveliness and the passing of a deadline into what to publish. It reads no clock and no file:
//! every call is handed the time, and the core is handed the loaded policy network. The Zenoh
//! loop (`super::session`) only moves bytes, reads the clock and loads the policy file, so this
//! file is where the runtime's rules live and are tested:
//!
//! - every message is checked against the run by `marlas_shared::validate` first (an
//!   observation only for the next tick, 0, 1, 2, ... with none skipped, its cell on the grid and
//!   one move from the last, its links and detections naming real teammates; a history only
//!   from a real teammate); a setup whose memory estimate exceeds the robot's limit is refused;
//! - the robot puts its own history once a tick; the world, which is the radio channel, hands
//!   it to the teammates it linked the robot with, and hands this robot its linked teammates'
//!   histories in one `Heard` message (`coordinator/src/runtime/relay.rs`); a history in it is
//!   used only for the tick in progress, from a linked teammate, once; anything else is counted
//!   and dropped;
//! - the robot decides when its `Heard` arrives (at once with no link), or when the history
//!   deadline passes without it, and always before it observes the following tick (so the brain
//!   never skips a `decide`).

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::{Duration, Instant};

use marlas_shared::net::{AgentStats, Member, bump, decode_reason};
use marlas_shared::protocol::agent_to_agent::HistoryMsg;
use marlas_shared::protocol::coordinator_to_agent::{Heard, Observation, Setup, StopReason, WorldMsg};
use marlas_shared::protocol::{decode, encode};
use marlas_shared::validate::{self, Invalid, RunView};
use marlas_shared::{Cell, RobotId, limits};

use crate::brain::{Brain, Controller, ControllerKind, Reject, Selection};
use crate::policy::Mlp;

/// Something the IO layer must do.
#[derive(Debug, Clone, PartialEq)]
pub enum Out {
    /// Tell the coordinator this robot has its setup.
    Ready,
    /// Put these encoded `HistoryMsg` bytes on this robot's history key, for the world to hand
    /// to the teammates it linked the robot with.
    History(Vec<u8>),
    /// Send the action (an index into `Action::ALL`) for `tick`.
    Act { tick: u32, action: u8 },
    /// The world ordered a stop.
    Stop(StopReason),
    /// The robot cannot go on (one line, for the exit message).
    Fatal(String),
}

struct Pending {
    tick: u32,
    links: Vec<RobotId>,
    got: BTreeSet<RobotId>,
    deadline: Instant,
}

/// One robot between the network and its brain.
pub struct AgentCore {
    id: RobotId,
    /// The network the learned controllers run (None: the shipped ones).
    policy: Option<Arc<Mlp>>,
    history_wait: Duration,
    brain: Option<Brain>,
    next_tick: u32,
    pending: Option<Pending>,
    world_seen: bool,
    /// Since when the coordinator's token is gone, and how long to wait for it to come back.
    world_gone: Option<Instant>,
    coordinator_grace: Duration,
    /// Until the first observation, the coordinator may be gone until then (a session that
    /// dropped during startup reconnects by itself).
    startup_until: Option<Instant>,
    stats: AgentStats,
    /// The run as the setup describes it, and the cell of the last accepted observation.
    view: Option<RunView>,
    last: Cell,
    max_memory: u64,
}

/// How many refusals of one kind are logged as warnings before the rest go to debug level.
const WARN_FIRST: u64 = 10;

impl AgentCore {
    /// Robot `id`; the learned controllers run `policy` (already loaded; None: the shipped
    /// network), whichever the setup names.
    pub fn new(id: RobotId, policy: Option<Arc<Mlp>>, history_wait: Duration) -> Self {
        Self {
            id,
            policy,
            history_wait,
            brain: None,
            next_tick: 0,
            pending: None,
            world_seen: false,
            world_gone: None,
            coordinator_grace: Duration::ZERO,
            startup_until: None,
            stats: AgentStats { robot: id, ..AgentStats::default() },
            view: None,
            last: Cell::new(0, 0),
            max_memory: limits::FALLBACK_MAX_MEMORY,
        }
    }

    /// Refuses setups whose memory estimate for this robot exceeds `bytes` (default
    /// [`limits::FALLBACK_MAX_MEMORY`]; the binary passes `--max-memory`).
    pub fn with_max_memory(mut self, bytes: u64) -> Self {
        self.max_memory = bytes;
        self
    }

    /// Counts a message that does not fit the run; the first few of each kind are warnings.
    fn refuse(&mut self, what: &str, e: &Invalid) {
        let reason = e.reason();
        bump(&mut self.stats.dropped, reason);
        if self.stats.dropped[reason] <= WARN_FIRST {
            tracing::warn!(robot = self.id, reason, "{what} dropped: {e}");
        } else {
            tracing::debug!(robot = self.id, reason, "{what} dropped: {e}");
        }
    }

    /// How long the coordinator's token may be gone before the robot gives up (zero: at once).
    /// A robot frozen past the lease loses its link, and with it the coordinator's token; when
    /// it resumes, its session reconnects and the coordinator tells it whether it still counts.
    pub fn with_coordinator_grace(mut self, grace: Duration) -> Self {
        self.coordinator_grace = grace;
        self
    }

    /// Before its first observation the robot waits for a coordinator whose token is gone until
    /// `until` (its startup deadline), not only the grace: its own session may have dropped and
    /// be reconnecting, and the coordinator waits for it until its own startup deadline.
    pub fn with_startup_deadline(mut self, until: Instant) -> Self {
        self.startup_until = Some(until);
        self
    }

    pub fn has_setup(&self) -> bool {
        self.brain.is_some()
    }

    /// The team size, once the setup is accepted.
    pub fn team_size(&self) -> Option<usize> {
        self.view.as_ref().map(|v| v.agents)
    }

    pub fn stats(&self) -> &AgentStats {
        &self.stats
    }

    /// When the tick in progress must be decided even if histories are missing.
    pub fn deadline(&self) -> Option<Instant> {
        self.pending.as_ref().map(|p| p.deadline)
    }

    /// A payload on this robot's world key.
    pub fn on_world(&mut self, bytes: &[u8], now: Instant, out: &mut Vec<Out>) {
        let msg = match decode::<WorldMsg>(bytes) {
            Ok(m) => m,
            Err(e) => {
                tracing::debug!(robot = self.id, error = %e, "world payload dropped");
                return bump(&mut self.stats.dropped, decode_reason(&e));
            }
        };
        match msg {
            WorldMsg::Setup(setup) => self.on_setup(&setup, out),
            WorldMsg::Observe(obs) => self.on_observe(obs, now, out),
            WorldMsg::Stop(reason) => out.push(Out::Stop(reason)),
            WorldMsg::Heard(heard) => self.on_heard(&heard, out),
        }
    }

    fn on_setup(&mut self, setup: &Setup, out: &mut Vec<Out>) {
        if self.brain.is_some() {
            // The coordinator repeats the setup until it hears Ready; answer again before the
            // first tick, ignore it afterwards.
            if self.next_tick == 0 && self.pending.is_none() {
                out.push(Out::Ready);
            } else {
                bump(&mut self.stats.dropped, "setup_after_start");
            }
            return;
        }
        if let Err(e) = validate::setup(self.id, setup) {
            return out.push(Out::Fatal(format!("setup refused: {e}")));
        }
        let need = limits::brain_estimate(&setup.config, setup.prior.grid());
        if let Err(e) = need.check(self.max_memory) {
            return out.push(Out::Fatal(format!("setup refused: {e}")));
        }
        let controller = match setup.controller.parse::<ControllerKind>() {
            Ok(kind) => Controller::with_policy(kind, self.policy.clone()),
            Err(e) => return out.push(Out::Fatal(format!("setup refused: {e}"))),
        };
        if let Err(e) = controller.check_rules(&setup.config.rules) {
            return out.push(Out::Fatal(format!("setup refused: {e}")));
        }
        match Brain::new(self.id, setup, controller, Selection::Argmax) {
            Ok(b) => {
                self.view = Some(RunView::new(self.id, setup.prior.grid(), &setup.config));
                self.last = setup.starts[usize::from(self.id)];
                self.brain = Some(b);
                out.push(Out::Ready);
            }
            Err(e) => out.push(Out::Fatal(format!("setup refused: {e}"))),
        }
    }

    fn on_observe(&mut self, obs: Observation, now: Instant, out: &mut Vec<Out>) {
        let Some(view) = &self.view else {
            return bump(&mut self.stats.dropped, "observation_before_setup");
        };
        if let Err(e) = validate::observation(view, &obs, self.next_tick, self.last) {
            return self.refuse("observation", &e);
        }
        // The coordinator moved on without our action: decide the old tick now (its action
        // arrives late and is dropped there) so the brain's tick sequence stays whole.
        if self.pending.is_some() {
            self.decide(out);
        }
        let brain = self.brain.as_mut().expect("checked above");
        if let Some(h) = brain.observe(&obs) {
            let bytes = encode(&h);
            self.stats.histories_sent += 1;
            self.stats.history_bytes_sent += bytes.len() as u64;
            out.push(Out::History(bytes));
        }
        self.next_tick = obs.tick + 1;
        self.last = obs.own;
        self.pending =
            Some(Pending { tick: obs.tick, links: obs.links, got: BTreeSet::new(), deadline: now + self.history_wait });
        // With no link there is nothing to hear this tick.
        if self.pending.as_ref().is_some_and(|p| p.links.is_empty()) {
            self.decide(out);
        }
    }

    /// The world's delivery of the linked teammates' histories for a tick: each is checked and
    /// used, then the robot decides (the world sends one per tick, with what arrived in time).
    fn on_heard(&mut self, heard: &Heard, out: &mut Vec<Out>) {
        if self.pending.as_ref().is_none_or(|p| p.tick != heard.tick) {
            return bump(&mut self.stats.dropped, "wrong_tick_heard");
        }
        for msg in &heard.histories {
            let Some(view) = &self.view else { return };
            match validate::history(view, msg) {
                Ok(()) => self.accept(msg),
                Err(e) => self.refuse("history", &e),
            }
        }
        self.decide(out);
    }

    fn accept(&mut self, msg: &HistoryMsg) {
        let (Some(brain), Some(p)) = (self.brain.as_mut(), self.pending.as_mut()) else {
            return;
        };
        match brain.receive(msg) {
            Ok(()) => {
                p.got.insert(msg.sender);
                self.stats.histories_accepted += 1;
            }
            Err(r) => {
                tracing::debug!(robot = self.id, reason = %r, "history refused");
                bump(&mut self.stats.dropped, reject_reason(&r));
            }
        }
    }

    /// A liveliness token appeared or went, at `now`.
    pub fn on_alive(&mut self, member: Member, alive: bool, now: Instant, out: &mut Vec<Out>) {
        match member {
            Member::World if alive => {
                self.world_seen = true;
                self.world_gone = None;
            }
            Member::World if self.coordinator_grace.is_zero() && self.startup_until.is_none() => {
                out.push(Out::Fatal("the coordinator disappeared".into()));
            }
            Member::World => self.world_gone = self.world_gone.or(Some(now)),
            // Teammates come and go through the world, which stops waiting for a lost one (the
            // session watches only the coordinator's token).
            Member::Robot(_) => {}
        }
    }

    /// Whether the coordinator's token has been seen (a robot may start before it).
    pub fn world_seen(&self) -> bool {
        self.world_seen
    }

    /// When the robot gives up on a coordinator whose token is gone, if it is.
    pub fn coordinator_deadline(&self) -> Option<Instant> {
        let after_grace = self.world_gone? + self.coordinator_grace;
        let started = self.next_tick > 0 || self.pending.is_some();
        Some(match self.startup_until {
            Some(until) if !started => after_grace.max(until),
            _ => after_grace,
        })
    }

    /// The coordinator's grace passed: if it is still gone, the robot cannot go on.
    pub fn on_coordinator_timeout(&mut self, now: Instant, out: &mut Vec<Out>) {
        if self.coordinator_deadline().is_some_and(|d| now >= d) {
            let ms = self.world_gone.map_or(0, |t| now.saturating_duration_since(t).as_millis());
            out.push(Out::Fatal(format!("the coordinator disappeared (gone for {ms} ms)")));
        }
    }

    /// The history deadline passed: decide with what arrived.
    pub fn on_deadline(&mut self, now: Instant, out: &mut Vec<Out>) {
        if self.pending.as_ref().is_some_and(|p| now >= p.deadline) {
            self.decide(out);
        }
    }

    /// What this robot believes now (its belief map and teammate guesses), for the debug stream.
    pub fn belief_frame(&self, tick: u32) -> Option<marlas_shared::view::BeliefFrame> {
        let brain = self.brain.as_ref()?;
        let grid = brain.walls().grid();
        let values: Vec<f64> = brain.belief_map().iter().map(|&v| f64::from(v)).collect();
        let walls: Vec<bool> = (0..grid.cells()).map(|k| !brain.walls().passable_index(k)).collect();
        Some(marlas_shared::view::BeliefFrame {
            robot: self.id,
            tick,
            h: grid.h.min(usize::from(u16::MAX)) as u16,
            w: grid.w.min(usize::from(u16::MAX)) as u16,
            levels: marlas_shared::view::levels(&values, Some(&walls)),
            teammates: brain.teammate_guesses(),
        })
    }

    fn decide(&mut self, out: &mut Vec<Out>) {
        let (Some(brain), Some(p)) = (self.brain.as_mut(), self.pending.take()) else {
            return;
        };
        if p.got.len() < p.links.len() {
            self.stats.histories_missing += 1;
            let missing: Vec<RobotId> = p.links.iter().copied().filter(|l| !p.got.contains(l)).collect();
            tracing::warn!(robot = self.id, tick = p.tick, ?missing, "deciding without histories");
        }
        let d = brain.decide();
        self.stats.ticks_decided += 1;
        out.push(Out::Act { tick: p.tick, action: d.action.index() as u8 });
    }
}

/// The counter name of a history the brain refused.
fn reject_reason(r: &Reject) -> &'static str {
    match r {
        Reject::UnknownSender(_) => "unknown_sender",
        Reject::WrongTick { .. } => "wrong_tick_history",
        Reject::NotLinked(_) => "not_linked",
        Reject::Malformed { .. } => "malformed_history",
        Reject::TooLong { .. } => "history_too_long",
        Reject::Duplicate(_) => "duplicate_history",
        Reject::NoTick(_) => "history_before_tick",
    }
}

#[cfg(test)]
#[path = "lockstep_tests.rs"]
mod tests;

#[cfg(test)]
#[path = "lockstep_props.rs"]
mod props;
