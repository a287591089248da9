//! `RunSpec`: the one description of a run, as a TOML file. It holds every flag of
//! [`RunArgs`] (field, team, model numbers, start, seed, failures) plus the controller and the
//! policy file, under the flags' own names (`field_seed`, `comm_fail_at`, ...), so a spec and a
//! command line say the same things in the same words:
//!
//! ```toml
//! field = "cshape"
//! size = "40x40"
//! agents = 8
//! start = "corner"
//! seed = 3
//! controller = "lookahead"
//! fail = ["2@60"]
//! ```
//!
//! Keys left out take the flags' defaults; an unknown key is refused by name. On the command
//! line `--spec FILE` comes first and every flag typed after it overrides the file's value
//! (`marlas sim --spec a.toml --seed 4`). The resolved spec, with a plan file's contents inlined
//! as `[plan]`, is written as `spec.toml` into every run's output folder and embedded in its
//! `summary.json`, so `marlas sim --spec out/x/spec.toml` (or `.../summary.json`) re-runs that
//! result exactly; `marlas run` hands the coordinator a spec file instead of rebuilding its flags.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use clap::{ArgMatches, parser::ValueSource};
use serde::{Deserialize, Serialize};
use thiserror::Error;

use marlas_shared::config::Rules;
use marlas_shared::controller::ControllerKind;

use crate::plan::{FailurePlan, PlanError};
use crate::scenario::RunArgs;

/// A run: the scenario flags and what the robots run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunSpec {
    #[serde(flatten)]
    pub run: RunArgs,
    /// The controller every robot runs.
    pub controller: ControllerKind,
    /// Policy weights for the learned controllers (none: the shipped policy).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub policy: Option<PathBuf>,
}

#[derive(Debug, Error)]
pub enum SpecError {
    #[error("cannot read the {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("{path}: {message}")]
    Parse { path: String, message: String },
    #[error("{path}: unknown key(s) {keys} (the keys are the flags' names with '_', e.g. comm_radius)")]
    Unknown { path: String, keys: String },
    #[error(transparent)]
    Plan(#[from] PlanError),
    #[error("cannot write the run spec: {0}")]
    Write(String),
    #[error(transparent)]
    Set(#[from] marlas_shared::overlay::OverlayError),
    #[error(transparent)]
    Policy(#[from] marlas_shared::policy_file::PolicyError),
    #[error(
        "{policy} was trained under rules {trained}; {by} asks for {asked} (leave the rules out to run it as trained)"
    )]
    Rules { policy: String, trained: String, by: String, asked: String },
}

/// The flags a person typed on the command line (clap ids, which are the field names): they
/// override a spec file. Defaults and absent flags do not.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Typed(BTreeSet<String>);

impl Typed {
    /// The flags given explicitly in `m` (a subcommand's matches hold its flattened flags).
    pub fn from_matches(m: &ArgMatches) -> Self {
        let ids = m.ids().filter(|id| matches!(m.value_source(id.as_str()), Some(ValueSource::CommandLine)));
        Self(ids.map(|id| id.as_str().to_string()).collect())
    }

    /// The ids of the flags typed.
    pub fn ids(&self) -> impl Iterator<Item = &str> {
        self.0.iter().map(String::as_str)
    }

    /// No flag typed (a struct built in code, not parsed).
    pub fn none() -> Self {
        Self::default()
    }
}

impl RunSpec {
    /// The spec of this command line: `--spec FILE` (if given) overlaid with the flags typed
    /// (`run.typed`), then `--set` overrides, then a plan file (`--failures` or `failures` in the
    /// spec) inlined as `plan`, then the rules of the policy file (see [`RunSpec::adopt_rules`]).
    pub fn resolve(run: &RunArgs, controller: ControllerKind, policy: Option<&Path>) -> Result<Self, SpecError> {
        let typed = &run.typed;
        let given = Self { run: run.clone(), controller, policy: policy.map(Path::to_path_buf) };
        let mut asked = None;
        let (mut table, origin) = match &run.spec {
            None => (to_table(&given)?, "the command line".to_string()),
            Some(path) => {
                let file = read_table(path, "run spec")?;
                if file.contains_key("rules") {
                    asked = Some(format!("run spec {}", path.display()));
                }
                let mut table = defaults()?;
                table.extend(file);
                let mine = to_table(&given)?;
                for key in &typed.0 {
                    match mine.get(key) {
                        Some(v) => table.insert(key.clone(), v.clone()),
                        None => table.remove(key),
                    };
                }
                (table, format!("run spec {}", path.display()))
            }
        };
        if typed.0.contains("rules") {
            asked = Some("--rules".into());
        }
        if run.set.iter().any(|s| marlas_shared::overlay::parse(s).is_ok_and(|(path, _)| path[0] == "rules")) {
            asked = Some("--set".into());
        }
        marlas_shared::overlay::set_all(&mut table, &run.set)?;
        table.remove("spec");
        let mut spec = from_table(table, &origin)?;
        spec.run.spec = None;
        spec.run.typed = Typed::none();
        spec.run.set.clear();
        if let Some(file) = spec.run.failures.take() {
            // Checked here, while its file can still be named in the message.
            let plan = FailurePlan::load(&file)?;
            plan.validate(spec.run.model.agents, spec.run.model.horizon, &file.display().to_string())?;
            spec.run.plan = Some(plan);
        }
        if spec.run.plan.as_ref().is_some_and(|p| *p == FailurePlan::default()) {
            // A plan that injects nothing is no plan: the same run, the same spec.
            spec.run.plan = None;
        }
        spec.adopt_rules(asked.as_deref())?;
        Ok(spec)
    }

    /// A learned controller runs under the rules its policy file records (the shipped policies
    /// record [`Rules::marlas`]): they replace the spec's, unless the rules were asked for
    /// explicitly (`asked` names by what: `--rules`, `--set`, a run spec's `[rules]`) and
    /// differ, which is refused naming both. A policy file that records no rules (format
    /// version 1) runs under the spec's rules.
    pub fn adopt_rules(&mut self, asked: Option<&str>) -> Result<(), SpecError> {
        if !self.controller.learned() {
            return Ok(());
        }
        let recorded = match &self.policy {
            Some(p) => marlas_shared::policy_file::read_rules(p)?,
            None => Some(Rules::marlas()),
        };
        let Some(recorded) = recorded else { return Ok(()) };
        if recorded == self.run.model.rules {
            return Ok(());
        }
        match asked {
            None => {
                self.run.model.rules = recorded;
                Ok(())
            }
            Some(by) => Err(SpecError::Rules {
                policy: self.policy.as_ref().map_or("the shipped policy".into(), |p| format!("policy {}", p.display())),
                trained: recorded.describe(),
                by: by.to_string(),
                asked: self.run.model.rules.describe(),
            }),
        }
    }

    /// Reads a spec file as it is (defaults for the keys it leaves out; no overlay).
    pub fn load(path: &Path) -> Result<Self, SpecError> {
        from_table(file_over_defaults(path)?, &format!("run spec {}", path.display()))
    }

    /// The spec as TOML text.
    pub fn to_toml(&self) -> Result<String, SpecError> {
        let header = "# A MARLAS run (docs/RUNTIME.md, \"Run specs\"): marlas sim --spec THIS_FILE re-runs it.\n";
        Ok(header.to_string() + &toml::to_string(&to_table(self)?).map_err(|e| SpecError::Write(e.to_string()))?)
    }

    /// Writes the spec to `path` (atomically).
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        Ok(marlas_shared::write_atomic(path, self.to_toml()?.as_bytes())?)
    }
}

/// Every flag's default, as a table (the defaults live once, in the clap attributes).
fn defaults() -> Result<toml::Table, SpecError> {
    to_table(&RunSpec { run: RunArgs::defaults(), controller: ControllerKind::Marlas, policy: None })
}

/// A spec file's keys over every default.
fn file_over_defaults(path: &Path) -> Result<toml::Table, SpecError> {
    let mut table = defaults()?;
    table.extend(read_table(path, "run spec")?);
    Ok(table)
}

fn to_table(s: &RunSpec) -> Result<toml::Table, SpecError> {
    toml::Table::try_from(s).map_err(|e| SpecError::Write(e.to_string()))
}

/// A spec file's keys: TOML, or JSON (a `summary.json`, whose `spec` object is the run's spec).
/// `what` names the file in errors ("run spec", "training spec").
pub fn read_table(path: &Path, what: &str) -> Result<toml::Table, SpecError> {
    let at = format!("{what} {}", path.display());
    let text = marlas_shared::limits::read_settings(path).map_err(|error| SpecError::Io { path: at.clone(), error })?;
    if path.extension().is_some_and(|e| e.eq_ignore_ascii_case("json")) {
        return json_table(&text).map_err(|message| SpecError::Parse { path: at, message });
    }
    text.parse::<toml::Table>().map_err(|e| SpecError::Parse { path: at, message: e.to_string() })
}

/// The spec in a JSON text: its `spec` object if it has one (a summary), else the whole object.
/// JSON's nulls are keys left out, as in TOML.
fn json_table(text: &str) -> Result<toml::Table, String> {
    fn drop_nulls(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                m.retain(|_, v| !v.is_null());
                m.values_mut().for_each(drop_nulls);
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(drop_nulls),
            _ => {}
        }
    }
    let mut value: serde_json::Value = serde_json::from_str(text).map_err(|e| e.to_string())?;
    let summary = value.get("discounted_reward").is_some();
    let mut spec = match value.get_mut("spec") {
        Some(s) => s.take(),
        None if summary => {
            return Err("this summary.json holds no spec (written before summaries embedded theirs; use the spec.toml beside it)".into());
        }
        None => value,
    };
    drop_nulls(&mut spec);
    match toml::Value::try_from(spec).map_err(|e| e.to_string())? {
        toml::Value::Table(t) => Ok(t),
        other => Err(format!("a run spec is an object, not {}", other.type_str())),
    }
}

fn from_table(table: toml::Table, path: &str) -> Result<RunSpec, SpecError> {
    strict(table, &defaults()?, path)
}

/// Deserializes a spec table, refusing keys that no field took (flattened structs cannot deny
/// them) and naming the key whose value does not parse. `base` is every key at its default; `path`
/// names the spec in errors.
pub fn strict<T: Serialize + serde::de::DeserializeOwned>(
    table: toml::Table,
    base: &toml::Table,
    path: &str,
) -> Result<T, SpecError> {
    let keys: BTreeSet<String> = table.keys().cloned().collect();
    let parse = |t: toml::Table| toml::Value::Table(t).try_into::<T>();
    let spec = match parse(table.clone()) {
        Ok(s) => s,
        Err(e) => {
            // Name the key: the first one that fails on its own over the defaults.
            let culprit = table.iter().find(|&(k, v)| {
                let mut t = base.clone();
                t.insert(k.clone(), v.clone());
                parse(t).is_err()
            });
            let message = match culprit {
                Some((k, v)) => format!("key {k} = {v}: {}", e.to_string().trim()),
                None => e.to_string().trim().to_string(),
            };
            return Err(SpecError::Parse { path: path.to_string(), message });
        }
    };
    let known: BTreeSet<String> =
        toml::Table::try_from(&spec).map_err(|e| SpecError::Write(e.to_string()))?.keys().cloned().collect();
    let unknown: Vec<&str> = keys.difference(&known).map(String::as_str).filter(|k| *k != "spec").collect();
    if !unknown.is_empty() {
        return Err(SpecError::Unknown { path: path.to_string(), keys: unknown.join(", ") });
    }
    Ok(spec)
}

#[cfg(test)]
#[path = "spec_tests.rs"]
mod tests;
