//! The processes of a run and what the launcher knows of them: the [`Fleet`] (killed and reaped
//! on every exit path), the coordinator's and the robots' health, and how a child's exit is told.

use std::path::Path;
use std::process::{Child, ExitStatus};
use std::time::{Duration, Instant};

/// The child processes of a run; whatever is still running when this is dropped is killed and
/// reaped, so no exit path (error, `?`, panic unwinding) leaves an orphan.
pub struct Fleet {
    pub(super) coordinator: Option<Child>,
    /// Keeps the coordinator's standard input open; dropping it tells the coordinator to abort.
    pub(super) coordinator_stdin: Option<std::process::ChildStdin>,
    pub(super) agents: Vec<Option<Child>>,
}

impl Fleet {
    /// Closes the coordinator's standard input (it then tells the robots `Stop(Aborted)`, writes
    /// `runtime.json` and exits), gives everyone `grace` to leave, then kills and reaps the rest.
    pub(super) fn stop_all(&mut self, grace: Duration) {
        self.coordinator_stdin = None;
        let until = Instant::now() + grace;
        let running = |c: &mut Option<Child>| c.as_mut().is_some_and(|c| matches!(c.try_wait(), Ok(None)));
        while Instant::now() < until && (running(&mut self.coordinator) || self.agents.iter_mut().any(running)) {
            std::thread::sleep(Duration::from_millis(10));
        }
        for c in self.agents.iter_mut().chain(std::iter::once(&mut self.coordinator)) {
            if let Some(mut child) = c.take() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

impl Drop for Fleet {
    fn drop(&mut self) {
        self.stop_all(Duration::ZERO);
    }
}

/// How long the coordinator's token may be gone, mid-run, while its process still runs, before
/// the launcher reports the coordinator as frozen or unreachable.
pub(super) const COORDINATOR_GRACE: Duration = Duration::from_secs(1);

/// The same before the first tick: on a loaded machine the launcher's own session can drop and
/// reconnect during startup, which hides the coordinator's token from it for a while; the
/// coordinator itself waits for its robots this long (its startup deadline).
pub(super) const STARTUP_GRACE: Duration = Duration::from_secs(30);

/// How long robots still running after the coordinator finished well get to leave before they
/// are killed: less than the robots' own grace for a vanished coordinator (`marlas-agent
/// --coordinator-grace-ms`, 1500), after which a robot gives up with an error.
pub(super) const LEAVE_AFTER_END: Duration = Duration::from_millis(500);

/// What the launcher knows of the run's progress and of the coordinator, to tell a robot's
/// failure from the coordinator's.
#[derive(Debug, Clone, Copy)]
pub(super) struct Watch {
    pub(super) horizon: u32,
    pub(super) ticks_done: u32,
    /// Since when the coordinator's liveliness token is gone.
    pub(super) world_gone: Option<Instant>,
    pub(super) strict: bool,
}

impl Watch {
    pub(super) fn world(&mut self, alive: bool) {
        self.world_gone = if alive { None } else { self.world_gone.or(Some(Instant::now())) };
    }

    /// The coordinator's token vanished before the last tick and, `COORDINATOR_GRACE` later, its
    /// process still runs: it is frozen (SIGSTOP) or unreachable, and the run cannot go on.
    pub(super) fn coordinator_lost(&self, fleet: &Fleet) -> Option<anyhow::Error> {
        let gone = self.world_gone?;
        let grace = if self.ticks_done == 0 { STARTUP_GRACE } else { COORDINATOR_GRACE };
        if self.ticks_done >= self.horizon || gone.elapsed() < grace {
            return None;
        }
        let pid = fleet.coordinator.as_ref()?.id();
        Some(anyhow::anyhow!(
            "the coordinator (pid {pid}) stopped responding at tick {}: its liveliness token vanished {:.1} s ago \
             and the process is {}",
            self.ticks_done,
            gone.elapsed().as_secs_f64(),
            process_state(pid)
        ))
    }
}

/// Reaps robots that exited. A robot that failed on its own (not killed by the plan) is marked
/// failed by the world, which noticed its token vanish, and the run goes on; with `--strict` it
/// is an error, blamed on the coordinator if the coordinator's token is gone too (robots give up
/// when the coordinator disappears).
pub(super) fn reap_agents(fleet: &mut Fleet, killed: &[bool], watch: &Watch) -> Option<anyhow::Error> {
    for (i, slot) in fleet.agents.iter_mut().enumerate() {
        let Some(st) = slot.as_mut().and_then(|c| c.try_wait().ok().flatten()) else {
            continue;
        };
        *slot = None;
        if st.success() || killed[i] {
            continue;
        }
        if !watch.strict {
            eprintln!(
                "marlas run: robot {i} exited outside the plan ({}) near tick {}; the world marks it failed",
                describe(st),
                watch.ticks_done
            );
            continue;
        }
        if watch.world_gone.is_some() {
            return Some(anyhow::anyhow!(
                "the coordinator disappeared near tick {} (robot {i} then gave up: {})",
                watch.ticks_done,
                describe(st)
            ));
        }
        return Some(anyhow::anyhow!("robot {i} failed ({}) and --strict is set", describe(st)));
    }
    None
}

/// Kills (and reaps) the robots whose process is stopped (SIGSTOP): they cannot leave.
pub(super) fn kill_frozen(fleet: &mut Fleet) {
    for slot in &mut fleet.agents {
        if slot.as_ref().is_some_and(|c| process_state(c.id()).starts_with("stopped"))
            && let Some(mut c) = slot.take()
        {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A process's state from `/proc/<pid>/stat`, in words.
fn process_state(pid: u32) -> String {
    let stat = std::fs::read_to_string(Path::new("/proc").join(pid.to_string()).join("stat")).unwrap_or_default();
    let state = stat.rsplit_once(')').and_then(|(_, rest)| rest.trim_start().chars().next());
    match state {
        Some('T') => "stopped (SIGSTOP or a debugger)".into(),
        Some('t') => "stopped by a debugger".into(),
        Some('Z') | None => "gone".into(),
        Some('D') => "waiting on the disk".into(),
        Some(c) => format!("running (state {c}) but unreachable"),
    }
}

pub(super) fn describe(st: ExitStatus) -> String {
    use std::os::unix::process::ExitStatusExt;
    match (st.code(), st.signal()) {
        (Some(c), _) => format!("exit code {c}"),
        (None, Some(s)) => format!("signal {s}"),
        _ => st.to_string(),
    }
}

/// Whether `path` names a process that is still running (for tests and diagnostics).
pub fn process_alive(pid: u32) -> bool {
    let stat = std::fs::read_to_string(Path::new("/proc").join(pid.to_string()).join("stat"));
    // A zombie ("Z") has exited; it only waits for its parent to reap it.
    stat.is_ok_and(|s| s.rsplit_once(')').is_some_and(|(_, rest)| !rest.trim_start().starts_with('Z')))
}
