//! The failure plan: which communication, estimation and robot failures the world injects, and
//! when it hands robots a fresh prior. Read from TOML (`--failures PLAN.toml`) or built from flags.
//!
//! ```toml
//! global_comm = false              # every robot hears every other every tick (benchmark)
//! [comm_failure]                   # the paper's scenario two
//! from_tick = 20
//! robots = [0, 3]                  # omit for all robots
//! [estimation_failure]             # scenario three (with comm_failure)
//! from_tick = 20
//! [[robot_failure]]
//! robot = 1
//! tick = 20
//! kind = "stop"                    # or "kill": `marlas run` SIGKILLs the process
//! [priors]                         # a changing field: a fresh low-resolution prior
//! every = 100
//! resolution = 6                   # the prior is area-averaged to 6x6, then spread back
//! ```

use serde::{Deserialize, Serialize};
use thiserror::Error;

use marlas_shared::RobotId;

#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FailurePlan {
    #[serde(default)]
    pub global_comm: bool,
    pub comm_failure: Option<Outage>,
    pub estimation_failure: Option<Outage>,
    #[serde(default)]
    pub robot_failure: Vec<RobotFailure>,
    pub priors: Option<PriorSchedule>,
}

/// Something that stops working from a tick on, for all robots or the listed ones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Outage {
    pub from_tick: u32,
    pub robots: Option<Vec<RobotId>>,
}

impl Outage {
    pub fn hits(&self, robot: RobotId, tick: u32) -> bool {
        tick >= self.from_tick && self.robots.as_ref().is_none_or(|r| r.contains(&robot))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FailureKind {
    /// The world tells the robot to stop; it halts and falls silent.
    Stop,
    /// The robot's process is killed with SIGKILL (by `marlas run`); in-process, same as stop.
    Kill,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotFailure {
    pub robot: RobotId,
    pub tick: u32,
    pub kind: FailureKind,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PriorSchedule {
    /// Give a fresh prior every this many ticks (none if absent).
    pub every: Option<u32>,
    /// And at these ticks.
    #[serde(default)]
    pub at: Vec<u32>,
    /// Side of the coarse grid the prior is averaged to (the "low-resolution" prior); absent
    /// means full resolution.
    pub resolution: Option<usize>,
}

impl PriorSchedule {
    pub fn due(&self, tick: u32) -> bool {
        tick > 0 && (self.every.is_some_and(|e| e > 0 && tick.is_multiple_of(e)) || self.at.contains(&tick))
    }
}

/// The largest `[priors] resolution`: a grid side is a `u16` row or column count.
pub const MAX_RESOLUTION: usize = u16::MAX as usize;

#[derive(Debug, Error)]
pub enum PlanError {
    #[error("cannot read failure plan {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("failure plan {path} is not valid: {message}")]
    Parse { path: String, message: String },
    #[error("failure plan names robot {robot}, but the team has {agents} robots")]
    UnknownRobot { robot: RobotId, agents: usize },
    /// An entry that can never take effect, or repeats another; `origin` is the plan file (or
    /// the flags), `entry` names the entry as the TOML does.
    #[error("failure plan {origin}: {entry}: {problem}")]
    Entry { origin: String, entry: String, problem: String },
}

impl FailurePlan {
    pub fn from_toml(text: &str, origin: &str) -> Result<Self, PlanError> {
        toml::from_str(text).map_err(|e| PlanError::Parse { path: origin.to_string(), message: e.to_string() })
    }

    pub fn load(path: &std::path::Path) -> Result<Self, PlanError> {
        let text = marlas_shared::limits::read_settings(path)
            .map_err(|error| PlanError::Io { path: path.display().to_string(), error })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// Refuses robots outside the team, entries at or after the horizon (they would never
    /// happen), a robot failing twice and repeated robots or ticks; `origin` names the plan in
    /// messages (its file, or "from the flags").
    pub fn validate(&self, agents: usize, horizon: u32, origin: &str) -> Result<(), PlanError> {
        let outages = self.comm_failure.iter().chain(&self.estimation_failure);
        let named =
            outages.flat_map(|o| o.robots.iter().flatten().copied()).chain(self.robot_failure.iter().map(|f| f.robot));
        for robot in named {
            if usize::from(robot) >= agents {
                return Err(PlanError::UnknownRobot { robot, agents });
            }
        }
        self.validate_entries(horizon).map_err(|(entry, problem)| PlanError::Entry {
            origin: origin.to_string(),
            entry,
            problem,
        })
    }

    fn validate_entries(&self, horizon: u32) -> Result<(), (String, String)> {
        let late = |tick: u32| {
            format!(
                "tick {tick} is not before the horizon {horizon} (ticks run 0 to {}), so it never happens",
                horizon.saturating_sub(1)
            )
        };
        for (name, outage) in [("comm_failure", &self.comm_failure), ("estimation_failure", &self.estimation_failure)] {
            let Some(o) = outage else { continue };
            if o.from_tick >= horizon {
                return Err((format!("[{name}] from_tick"), late(o.from_tick)));
            }
            if let Some(r) = o.robots.as_ref().and_then(|r| first_repeat(r)) {
                return Err((format!("[{name}] robots"), format!("robot {r} is listed twice")));
            }
        }
        let mut seen: Vec<(RobotId, usize)> = Vec::new();
        for (k, f) in self.robot_failure.iter().enumerate() {
            let entry = format!("[[robot_failure]] entry {} (robot {} at tick {})", k + 1, f.robot, f.tick);
            if f.tick >= horizon {
                return Err((entry, late(f.tick)));
            }
            if let Some(&(_, first)) = seen.iter().find(|(r, _)| *r == f.robot) {
                return Err((entry, format!("robot {} already fails in entry {}", f.robot, first + 1)));
            }
            seen.push((f.robot, k));
        }
        if let Some(p) = &self.priors {
            if let Some(r) = p.resolution.filter(|r| !(1..=MAX_RESOLUTION).contains(r)) {
                return Err((
                    "[priors] resolution".into(),
                    format!("{r} is not between 1 and {MAX_RESOLUTION} (cells a side; a grid side is at most that)"),
                ));
            }
            if let Some(e) = p.every.filter(|&e| e == 0 || e >= horizon) {
                let problem = match e {
                    0 => "0 is not a number of ticks (leave every out for no periodic prior)".to_string(),
                    _ => format!("every {e} ticks is not before the horizon {horizon}, so it never happens"),
                };
                return Err(("[priors] every".into(), problem));
            }
            if let Some(&t) = p.at.iter().find(|&&t| t >= horizon) {
                return Err(("[priors] at".into(), late(t)));
            }
            if let Some(t) = first_repeat(&p.at) {
                return Err(("[priors] at".into(), format!("tick {t} is listed twice")));
            }
        }
        Ok(())
    }

    /// The scheduled failure of `robot` at exactly `tick`, if any.
    pub fn failure_at(&self, robot: RobotId, tick: u32) -> Option<FailureKind> {
        self.robot_failure.iter().find(|f| f.robot == robot && f.tick == tick).map(|f| f.kind)
    }
}

/// The first value that occurs twice.
fn first_repeat<T: PartialEq + Copy>(v: &[T]) -> Option<T> {
    v.iter().enumerate().find(|(i, x)| v[..*i].contains(x)).map(|(_, x)| *x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_documented_example() {
        let text = r#"
            global_comm = false
            [comm_failure]
            from_tick = 20
            robots = [0, 3]
            [estimation_failure]
            from_tick = 20
            [[robot_failure]]
            robot = 1
            tick = 20
            kind = "kill"
            [priors]
            every = 100
            resolution = 6
        "#;
        let p = FailurePlan::from_toml(text, "plan.toml").unwrap();
        assert!(p.comm_failure.as_ref().unwrap().hits(3, 20));
        assert!(!p.comm_failure.as_ref().unwrap().hits(1, 20));
        assert!(p.estimation_failure.as_ref().unwrap().hits(1, 25));
        assert_eq!(p.failure_at(1, 20), Some(FailureKind::Kill));
        assert!(p.priors.as_ref().unwrap().due(200) && !p.priors.as_ref().unwrap().due(0));
        p.validate(5, 200, "plan.toml").unwrap();
        assert!(matches!(p.validate(3, 200, "plan.toml"), Err(PlanError::UnknownRobot { robot: 3, agents: 3 })));
    }

    #[test]
    fn duplicates_and_ticks_past_the_horizon_name_the_file_and_entry() {
        let e = |text: &str| {
            FailurePlan::from_toml(text, "p.toml").unwrap().validate(5, 100, "p.toml").unwrap_err().to_string()
        };
        let twice = "[[robot_failure]]\nrobot = 1\ntick = 5\nkind = \"stop\"\n\
                     [[robot_failure]]\nrobot = 1\ntick = 9\nkind = \"kill\"\n";
        assert_eq!(
            e(twice),
            "failure plan p.toml: [[robot_failure]] entry 2 (robot 1 at tick 9): robot 1 already fails in entry 1"
        );
        let late = e("[[robot_failure]]\nrobot = 0\ntick = 100\nkind = \"stop\"\n");
        assert!(
            late.starts_with("failure plan p.toml: [[robot_failure]] entry 1") && late.contains("horizon 100"),
            "{late}"
        );
        assert!(e("[comm_failure]\nfrom_tick = 300\n").contains("[comm_failure] from_tick"));
        assert!(e("[estimation_failure]\nfrom_tick = 3\nrobots = [2, 2]\n").contains("robot 2 is listed twice"));
        assert!(e("[priors]\nat = [5, 5]\n").contains("tick 5 is listed twice"));
        assert!(e("[priors]\nat = [500]\n").contains("[priors] at"));
    }

    #[test]
    fn every_plan_number_is_bounded() {
        let e = |text: &str| {
            FailurePlan::from_toml(text, "p.toml").unwrap().validate(5, 100, "p.toml").unwrap_err().to_string()
        };
        let huge = e("[priors]\nresolution = 99999999999\n");
        assert!(huge.contains("[priors] resolution: 99999999999 is not between 1 and 65535"), "{huge}");
        assert!(e("[priors]\nresolution = 0\n").contains("[priors] resolution: 0 is not between 1"));
        assert!(e("[priors]\nevery = 0\n").contains("[priors] every: 0 is not a number of ticks"));
        assert!(e("[priors]\nevery = 100\n").contains("every 100 ticks is not before the horizon 100"));
        // Past u32 or negative: refused by the parser, naming the key.
        for text in [
            "[priors]\nevery = 4294967296\n",
            "[comm_failure]\nfrom_tick = -1\n",
            "[[robot_failure]]\nrobot = 70000\ntick = 1\nkind = \"stop\"\n",
        ] {
            let err = FailurePlan::from_toml(text, "p.toml").unwrap_err().to_string();
            assert!(err.contains("p.toml"), "{err}");
        }
        let ok = FailurePlan::from_toml("[priors]\nevery = 99\nresolution = 65535\n", "p.toml").unwrap();
        ok.validate(5, 100, "p.toml").unwrap();
    }

    #[test]
    fn a_missing_plan_file_names_the_os_error_once() {
        let e = FailurePlan::load(std::path::Path::new("/no/plan.toml")).unwrap_err();
        let chain = format!("{:#}", anyhow::Error::from(e));
        assert_eq!(chain.matches("No such file").count(), 1, "{chain}");
    }

    #[test]
    fn typos_are_refused_with_the_file_name() {
        let e = FailurePlan::from_toml("[comm_failure]\nfrom_tik = 3\n", "bad.toml").unwrap_err().to_string();
        assert!(e.contains("bad.toml") && e.contains("from_tik"), "{e}");
    }
}

#[cfg(test)]
mod shipped_plans {
    use super::*;

    #[test]
    fn every_plan_in_docs_parses_and_validates() {
        let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/plans");
        let mut n = 0;
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_some_and(|e| e == "toml") {
                FailurePlan::load(&path).unwrap().validate(5, 200, "docs plan").unwrap();
                n += 1;
            }
        }
        assert!(n >= 5, "found {n} plans");
    }
}
