//! The coordinator's rules with no IO: [`CoordinatorCore`] owns the [`World`], the intake and
//! fault state and the phase of the run, takes the network's events (a liveliness token, a
//! payload on an act or stats key, a deadline reached, a stop asked for) with the time they
//! happened, and pushes what to do as [`Out`] values. The Zenoh loop in [`super`] only moves
//! bytes and sleeps until [`CoordinatorCore::deadline`], so this file is where the runtime's
//! rules live and are tested (`lockstep_tests.rs`):
//!
//! - startup: a robot whose token appears is sent the setup once; only if it has not answered
//!   Ready [`RESEND_FIRST`] later is it sent again, then after twice that, at most
//!   [`SETUP_SENDS`] times per connection (a setup is a few hundred kilobytes on a large grid,
//!   and a robot on a loaded machine takes seconds to build its brain and answer); a robot whose
//!   token goes before the start (a dropped session) is waited for again, and one not ready by the startup deadline is marked failed (cause `startup`) while
//!   the rest start; with `strict`, a robot leaving or not ready in time aborts the run, as
//!   does a Ready from another build or no robot ready at all;
//! - ticks: each live robot gets its message of [`World::messages`]; the histories the robots
//!   put are handed to their linked teammates by [`Relay`] (one `Heard` per receiver, by the
//!   history wait at the latest); the actions of this tick are taken from the active robots until all arrived or the deadline passed (a robot that
//!   misses it holds its cell); a stale or future act, a second act, a Ready after the start
//!   are counted and dropped; lost robots are handled by [`Faults`];
//! - the end: the robots still running are told `Stop(Finished)`, the failed ones still
//!   connected `Stop(Failed)`, and the run waits up to [`FINISH_WAIT`] for them to report and go;
//!   a lost robot that is connected then (one resumed from a freeze near the end) is told again
//!   every [`super::faults::RETELL`] and waited for too, so it hears it failed before the
//!   coordinator's token goes.
//!
//! At most one tick is applied per call: when a tick has no robot to wait for, the core is due
//! at once ([`CoordinatorCore::deadline`] is in the past), so the adapter gets to look at its
//! stop signal between ticks.

use std::time::{Duration, Instant};

use thiserror::Error;

use marlas_shared::net::{self, Counts, Member, bump};
use marlas_shared::protocol::coordinator_to_agent::{StopReason, WorldMsg};
use marlas_shared::protocol::encode;
use marlas_shared::view::ViewFrame;
use marlas_shared::{Action, RobotId};

use super::faults::{Faults, Verdict};
use super::intake::{self, Intake, Lost, RuntimeReport, TickTimes};
use super::relay::Relay;
use crate::plan::{FailureKind, FailurePlan};
use crate::world::{TickRecord, World};
use startup::Startup;

#[path = "lockstep_startup.rs"]
mod startup;

/// How long after sending the setup to a connected robot the coordinator sends it again if the
/// robot has not answered Ready (the robot subscribes before it declares its token, so this is
/// only a safety net); the wait doubles after each send.
pub const RESEND_FIRST: Duration = Duration::from_secs(2);
/// How many times the setup is sent to one robot per connection (its token appearing again, a
/// session that dropped and reconnected, starts the count again).
pub const SETUP_SENDS: u32 = 4;
/// How long the end of the run waits for the robots to report their stats and leave.
pub const FINISH_WAIT: Duration = Duration::from_secs(3);

/// The run's settings the rules need (from `CoordinatorArgs`).
#[derive(Debug, Clone)]
pub struct Settings {
    pub run: String,
    pub controller: String,
    pub deadline_ms: u64,
    /// How long after a tick's start the robots' histories are waited for before each robot is
    /// handed what arrived.
    pub history_wait_ms: u64,
    pub startup_timeout_ms: u64,
    pub max_missed: u32,
    pub strict: bool,
}

/// Why a run cannot go on.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum Fatal {
    #[error("aborted: {0}")]
    Shutdown(String),
    #[error(
        "startup: robots {missing:?} of {agents} were not ready within {millis} ms (connected: {connected:?}; run '{run}')"
    )]
    NotReady { missing: Vec<usize>, agents: usize, millis: u64, connected: Vec<usize>, run: String },
    #[error("startup: robot {0} left before the run started")]
    LeftBeforeStart(RobotId),
    #[error(
        "startup: robot {robot} runs marlas-agent build {build:016x}, this coordinator is build {}: they were built \
         from different sources and would not run the same model; rebuild both (`cargo build --release --workspace \
         --bins`, or the image)",
        marlas_shared::BUILD_ID
    )]
    WrongBuild { robot: RobotId, build: u64 },
    #[error("a robot was lost at tick {tick} ({why}) and --strict is set")]
    Strict { tick: u32, why: &'static str },
}

/// Something the IO layer must do, in the order given.
#[derive(Debug, Clone)]
pub enum Out {
    /// Put the run's setup ([`CoordinatorCore::setup_bytes`]) on this robot's world key.
    Setup(RobotId),
    /// Put this message on this robot's world key.
    Send(RobotId, WorldMsg),
    /// A tick was applied: append `record` to `ticks.jsonl`, put it (JSON) on the metrics key,
    /// and `frame` on the watch stream.
    Tick { record: TickRecord, frame: ViewFrame },
    /// The run is over and every robot was told: write the outputs.
    Finished,
    /// The run cannot go on; the robots still connected were told `Stop(Aborted)` just before.
    Abort(Fatal),
}

struct Tick {
    t: u32,
    started: Instant,
    until: Instant,
    waiting: Vec<bool>,
    actions: Vec<Option<Action>>,
    relay: Relay,
}

enum Phase {
    /// Before [`CoordinatorCore::start`].
    Idle,
    Startup(Startup),
    Ticking(Tick),
    /// The horizon is reached; waiting for the robots told to stop to report and leave.
    Finishing {
        until: Instant,
        told: Vec<RobotId>,
    },
    /// Finished or aborted: nothing more happens.
    Over,
}

/// The coordinator between the network and the world.
pub struct CoordinatorCore {
    s: Settings,
    world: World,
    n: usize,
    setup: Vec<u8>,
    alive: Vec<bool>,
    faults: Faults,
    counts: Counts,
    report: RuntimeReport,
    phase: Phase,
    opened: Option<Instant>,
    ticks_started: Option<Instant>,
    times: Vec<f64>,
}

impl CoordinatorCore {
    pub fn new(world: World, plan: &FailurePlan, s: Settings) -> Self {
        let n = world.positions().len();
        let kill_entries = plan.robot_failure.iter().filter(|f| f.kind == FailureKind::Kill).count();
        let report = RuntimeReport {
            run: s.run.clone(),
            agents: n,
            horizon: world.horizon(),
            deadline_millis: s.deadline_ms,
            kill_entries,
            ..RuntimeReport::default()
        };
        Self {
            setup: encode(&WorldMsg::Setup(Box::new(world.setup(&s.controller)))),
            faults: Faults::new(n, plan, s.strict, s.max_missed),
            alive: vec![false; n],
            counts: Counts::new(),
            phase: Phase::Idle,
            opened: None,
            ticks_started: None,
            times: Vec::new(),
            s,
            world,
            n,
            report,
        }
    }

    /// The encoded setup every robot gets.
    pub fn setup_bytes(&self) -> &[u8] {
        &self.setup
    }

    pub fn world(&self) -> &World {
        &self.world
    }

    /// Whether robot `i`'s liveliness token is present.
    pub fn is_alive(&self, i: RobotId) -> bool {
        self.alive.get(usize::from(i)) == Some(&true)
    }

    /// Payloads refused so far, by reason.
    pub fn counts(&self) -> &Counts {
        &self.counts
    }

    /// The report so far (the adapter adds the completion and the process figures).
    pub fn report(&self) -> &RuntimeReport {
        &self.report
    }

    /// The report with the refusal counts moved in.
    pub fn into_report(mut self) -> RuntimeReport {
        self.report.dropped = std::mem::take(&mut self.counts);
        self.report
    }

    /// Whether the run finished or was aborted.
    pub fn is_over(&self) -> bool {
        matches!(self.phase, Phase::Over)
    }

    /// Starts waiting for the robots: `opened` is when the session was opened (for
    /// `startup_seconds`), `now` starts the startup timeout. Robots already seen get the setup.
    pub fn start(&mut self, opened: Instant, now: Instant, out: &mut Vec<Out>) {
        self.opened = Some(opened);
        let mut st = Startup {
            until: now + Duration::from_millis(self.s.startup_timeout_ms),
            sent: vec![false; self.n],
            sends: vec![0; self.n],
            resend_at: vec![None; self.n],
            ready: vec![false; self.n],
        };
        self.report.setup_bytes = self.setup.len() as u64;
        for i in 0..self.n {
            if self.alive[i] {
                st.send(i, now, &mut self.report, out);
            }
        }
        self.phase = Phase::Startup(st);
    }

    /// When the adapter must call [`Self::on_deadline`] (if nothing else happens first); a time
    /// in the past means at once.
    pub fn deadline(&self) -> Option<Instant> {
        match &self.phase {
            Phase::Idle | Phase::Over => None,
            Phase::Startup(st) => Some(st.next_resend().map_or(st.until, |t| t.min(st.until))),
            Phase::Ticking(tk) if !tk.waiting.contains(&true) => Some(tk.started),
            Phase::Ticking(tk) => Some(tk.relay.deadline().map_or(tk.until, |d| d.min(tk.until))),
            Phase::Finishing { until, .. } => {
                Some(self.faults.next_retell(&self.alive).map_or(*until, |t| t.min(*until)))
            }
        }
    }

    /// A liveliness token under the run's key `key` appeared (`put`) or went.
    pub fn on_alive(&mut self, key: &str, put: bool, now: Instant, out: &mut Vec<Out>) {
        let i = match net::parse_alive(&self.s.run, key) {
            Some(Member::Robot(i)) if usize::from(i) < self.n => i,
            Some(Member::World) => return,
            _ => return bump(&mut self.counts, "foreign_token"),
        };
        self.alive[usize::from(i)] = put;
        let r = if put { self.joined(i, now, out) } else { self.left(i, now, out) };
        self.settle(r, out);
    }

    /// A payload on key `key` under the run's act keys.
    pub fn on_act(&mut self, key: &str, bytes: &[u8], now: Instant, out: &mut Vec<Out>) {
        let msg = intake::act_payload(&self.s.run, key, bytes, self.n, &mut self.counts);
        let r = match msg {
            Some(m) => self.intake(m, now, out),
            None => Ok(()),
        };
        self.settle(r, out);
    }

    /// A payload on key `key` under the run's history keys.
    pub fn on_history(&mut self, key: &str, bytes: &[u8], out: &mut Vec<Out>) {
        let Phase::Ticking(tk) = &mut self.phase else {
            return bump(&mut self.counts, "history_out_of_tick");
        };
        let mut heard = Vec::new();
        tk.relay.on_payload(&self.s.run, key, bytes, &mut self.counts, &mut heard);
        self.send_heard(heard, out);
    }

    /// A payload on key `key` under the run's stats keys.
    pub fn on_stats(&mut self, key: &str, bytes: &[u8], out: &mut Vec<Out>) {
        if let Some(s) = intake::stats_payload(&self.s.run, key, bytes, self.n, &mut self.counts) {
            self.report.agent_stats.insert(s.robot, s);
        }
        self.settle(Ok(()), out);
    }

    /// [`Self::deadline`] passed (the adapter may call it early; then nothing happens).
    pub fn on_deadline(&mut self, now: Instant, out: &mut Vec<Out>) {
        let r = match &mut self.phase {
            Phase::Startup(st) if now >= st.until => self.startup_deadline(now, out),
            Phase::Startup(st) => {
                for i in 0..self.n {
                    let due = st.resend_at[i].is_some_and(|t| now >= t);
                    if due && !st.ready[i] && self.alive[i] {
                        st.send(i, now, &mut self.report, out);
                    }
                }
                Ok(())
            }
            Phase::Ticking(tk) if !tk.waiting.contains(&true) => self.step(now, out),
            Phase::Ticking(tk) if tk.relay.deadline().is_some_and(|d| now >= d) => {
                let mut heard = Vec::new();
                tk.relay.give_up(&mut heard);
                let late = now >= tk.until;
                self.send_heard(heard, out);
                if late { self.missed_deadline(now, out) } else { Ok(()) }
            }
            Phase::Ticking(tk) if now >= tk.until => self.missed_deadline(now, out),
            Phase::Finishing { until, .. } if now >= *until => {
                tracing::warn!("some robots did not report and leave within 3 s of the stop");
                self.phase = Phase::Over;
                out.push(Out::Finished);
                Ok(())
            }
            Phase::Finishing { .. } => {
                self.retell_failed(now, out);
                Ok(())
            }
            _ => Ok(()),
        };
        self.settle(r, out);
    }

    /// The process is asked to stop (a signal, the launcher gone). Before the end of the run
    /// the robots are told `Stop(Aborted)` and the run aborts; while finishing it is ignored.
    pub fn on_shutdown(&mut self, why: String, out: &mut Vec<Out>) {
        if matches!(self.phase, Phase::Idle | Phase::Startup(_) | Phase::Ticking(_)) {
            self.settle(Err(Fatal::Shutdown(why)), out);
        }
    }

    /// Tells every connected robot `Stop(Aborted)` and ends the run (the adapter's own errors).
    pub fn abort(&mut self, out: &mut Vec<Out>) {
        for i in 0..self.n as RobotId {
            if self.alive[usize::from(i)] {
                out.push(Out::Send(i, WorldMsg::Stop(StopReason::Aborted)));
            }
        }
        self.phase = Phase::Over;
    }

    /// After every event: a fatal error aborts; while finishing, the run ends once every robot
    /// told to stop has reported and left, and no lost robot is connected any more.
    fn settle(&mut self, r: Result<(), Fatal>, out: &mut Vec<Out>) {
        if let Err(f) = r {
            self.abort(out);
            return out.push(Out::Abort(f));
        }
        if let Phase::Finishing { told, .. } = &self.phase {
            let stats = &self.report.agent_stats;
            let left = told.iter().all(|i| !self.alive[usize::from(*i)] && stats.contains_key(i));
            if left && !self.faults.lost_connected(&self.alive) {
                self.phase = Phase::Over;
                out.push(Out::Finished);
            }
        }
    }

    pub(super) fn start_ticks(&mut self, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        let ready = (0..self.n).filter(|&i| self.world.is_active(i as RobotId)).count();
        tracing::info!(robots = ready, "every robot ready");
        self.report.startup_seconds = self.opened.map_or(0.0, |o| now.duration_since(o).as_secs_f64());
        self.ticks_started = Some(now);
        self.begin_tick(now, out)
    }

    fn joined(&mut self, i: RobotId, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        match &mut self.phase {
            Phase::Startup(st) if !st.sent[usize::from(i)] => {
                tracing::info!(robot = i, "robot connected");
                st.send(usize::from(i), now, &mut self.report, out);
            }
            Phase::Ticking(_) | Phase::Finishing { .. } if self.faults.rejoined(i) => {
                tracing::info!(robot = i, "a lost robot is back: telling it that it failed");
                self.retell_failed(now, out);
            }
            _ => {}
        }
        Ok(())
    }

    fn left(&mut self, i: RobotId, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        match &mut self.phase {
            Phase::Startup(_) if self.s.strict => Err(Fatal::LeftBeforeStart(i)),
            Phase::Startup(st) => {
                // Its session dropped (a refused handshake, a lease missed on a loaded machine):
                // its session reconnects by itself, and it gets the setup again when it is back.
                tracing::warn!(robot = i, "robot left before the run started; waiting for it to come back");
                st.forget(usize::from(i));
                self.report.left_before_start += 1;
                Ok(())
            }
            Phase::Ticking(tk) => {
                tk.waiting[usize::from(i)] = false;
                self.lose(i, out)?;
                self.step_if_complete(now, out)
            }
            _ => Ok(()),
        }
    }

    fn intake(&mut self, m: Intake, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        match (&mut self.phase, m) {
            (Phase::Startup(st), Intake::Ready { robot, build }) if st.sent[usize::from(robot)] => {
                if build != marlas_shared::build_id() {
                    return Err(Fatal::WrongBuild { robot, build });
                }
                st.ready[usize::from(robot)] = true;
                if !st.ready.contains(&false) {
                    self.start_ticks(now, out)?;
                }
            }
            (Phase::Idle | Phase::Startup(_), _) => bump(&mut self.counts, "act_before_start"),
            (Phase::Ticking(tk), Intake::Act { robot, tick, action }) => {
                let r = usize::from(robot);
                if tick != tk.t {
                    bump(&mut self.counts, "wrong_tick_act");
                } else if !tk.waiting[r] {
                    bump(&mut self.counts, "unexpected_act");
                } else {
                    tk.actions[r] = Some(action);
                    tk.waiting[r] = false;
                    self.faults.acted(robot);
                    self.report.acts_accepted += 1;
                    self.step_if_complete(now, out)?;
                }
            }
            (Phase::Ticking(_), Intake::Ready { .. }) => bump(&mut self.counts, "ready_after_start"),
            (Phase::Finishing { .. } | Phase::Over, _) => {}
        }
        Ok(())
    }

    /// Publishes tick `t`'s messages and starts waiting for the active robots' actions; at the
    /// horizon, starts the end of the run instead.
    fn begin_tick(&mut self, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        if self.world.done() {
            self.begin_finish(now, out);
            return Ok(());
        }
        let t = self.world.tick();
        for (i, msg) in self.world.messages() {
            if self.alive[usize::from(i)] && !self.faults.withhold(i, t, &msg) {
                out.push(Out::Send(i, msg));
            }
        }
        self.retell_failed(now, out);
        let waiting = (0..self.n).map(|i| self.world.is_active(i as RobotId)).collect();
        let receives = |j: RobotId| self.alive[usize::from(j)] && self.world.is_active(j);
        let wait = now + Duration::from_millis(self.s.history_wait_ms);
        let relay = Relay::new(t, self.world.grid(), self.world.history_len(), self.world.links(), receives, wait);
        self.phase = Phase::Ticking(Tick {
            t,
            started: now,
            until: now + Duration::from_millis(self.s.deadline_ms),
            waiting,
            actions: vec![None; self.n],
            relay,
        });
        // Robots already known to be gone are not waited for.
        for i in 0..self.n {
            let Phase::Ticking(tk) = &mut self.phase else { break };
            if tk.waiting[i] && !self.alive[i] {
                tk.waiting[i] = false;
                self.lose(i as RobotId, out)?;
            }
        }
        Ok(())
    }

    /// Applies the tick once no robot is awaited any more (after an act or a robot leaving); a
    /// tick that starts with nobody to wait for is applied by [`Self::on_deadline`].
    fn step_if_complete(&mut self, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        match &self.phase {
            Phase::Ticking(tk) if !tk.waiting.contains(&true) => self.step(now, out),
            _ => Ok(()),
        }
    }

    fn step(&mut self, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        let Phase::Ticking(tk) = &mut self.phase else { return Ok(()) };
        let (t, started, actions) = (tk.t, tk.started, std::mem::take(&mut tk.actions));
        let record = self.world.step(&actions);
        self.report.missed_actions += record.missed.len() as u64;
        out.push(Out::Tick { record, frame: crate::view::frame(&self.world) });
        self.report.ticks_done = t + 1;
        self.times.push(now.duration_since(started).as_secs_f64() * 1e3);
        self.begin_tick(now, out)
    }

    /// The robots still awaited at the deadline hold their cells; beyond `--max-missed` in a
    /// row, they are lost.
    fn missed_deadline(&mut self, now: Instant, out: &mut Vec<Out>) -> Result<(), Fatal> {
        let Phase::Ticking(tk) = &self.phase else { return Ok(()) };
        let late: Vec<usize> = (0..self.n).filter(|&i| tk.waiting[i]).collect();
        tracing::warn!(tick = tk.t, robots = ?late, "robots missed the deadline");
        for &r in &late {
            let verdict = self.faults.missed(r as RobotId, self.world.tick());
            self.apply(verdict, "it missed too many deadlines in a row")?;
        }
        self.retell_failed(now, out);
        self.step(now, out)
    }

    /// A robot's token vanished: it fails from this tick on (or, `--strict`, the run aborts),
    /// and its teammates stop waiting for its history.
    fn lose(&mut self, robot: RobotId, out: &mut Vec<Out>) -> Result<(), Fatal> {
        let verdict = self.faults.token_gone(robot, self.world.tick(), self.world.is_active(robot));
        self.apply(verdict, "its liveliness token disappeared")?;
        if let Phase::Ticking(tk) = &mut self.phase {
            let mut heard = Vec::new();
            tk.relay.lost(robot, &mut heard);
            self.send_heard(heard, out);
        }
        Ok(())
    }

    fn send_heard(
        &mut self,
        heard: Vec<(RobotId, marlas_shared::protocol::coordinator_to_agent::Heard)>,
        out: &mut Vec<Out>,
    ) {
        self.report.histories_relayed += heard.iter().map(|(_, h)| h.histories.len() as u64).sum::<u64>();
        out.extend(heard.into_iter().map(|(j, h)| Out::Send(j, WorldMsg::Heard(h))));
    }

    fn apply(&mut self, (verdict, lost): (Verdict, Option<Lost>), why: &'static str) -> Result<(), Fatal> {
        let tick = self.world.tick();
        match (verdict, lost) {
            (Verdict::Abort, _) => return Err(Fatal::Strict { tick, why }),
            (Verdict::Fail, Some(l)) => {
                tracing::warn!(robot = l.robot, tick, "robot gone: {why}; it fails from this tick on");
                self.world.mark_failed(l.robot);
                self.report.robots_lost.push(l);
            }
            (_, Some(l)) => self.report.robots_lost.push(l),
            (_, None) => {}
        }
        Ok(())
    }

    /// A lost robot that is connected (frozen and resumed, or late on every deadline) is told
    /// `Stop(Failed)`, so it leaves cleanly instead of waiting for a world that moved on.
    fn retell_failed(&mut self, now: Instant, out: &mut Vec<Out>) {
        for i in self.faults.due_for_stop(&self.alive, now) {
            out.push(Out::Send(i, WorldMsg::Stop(StopReason::Failed)));
        }
    }

    /// Tells the robots still running that the episode is over and the failed ones still
    /// connected (a planned kill not executed, a resumed robot) that they failed, then waits
    /// (briefly) for the told ones to report and leave: a Stop must not be lost in a closing
    /// session, and a token's undeclaration can overtake the stats put just before it.
    fn begin_finish(&mut self, now: Instant, out: &mut Vec<Out>) {
        let secs = self.ticks_started.map_or(0.0, |s| now.duration_since(s).as_secs_f64());
        self.report.ticks_seconds = secs;
        self.report.ticks_per_second = self.times.len() as f64 / secs.max(1e-9);
        self.report.tick_millis = TickTimes::of(&self.times);
        let mut told = Vec::new();
        for i in 0..self.n as RobotId {
            if !self.alive[usize::from(i)] {
                continue;
            }
            if self.world.is_active(i) {
                out.push(Out::Send(i, WorldMsg::Stop(StopReason::Finished)));
                told.push(i);
            } else {
                out.push(Out::Send(i, WorldMsg::Stop(StopReason::Failed)));
                self.faults.told(i, now);
            }
        }
        self.phase = Phase::Finishing { until: now + FINISH_WAIT, told };
    }
}

#[cfg(test)]
#[path = "lockstep_tests.rs"]
mod tests;

#[cfg(test)]
#[path = "lockstep_props.rs"]
mod props;
