//! Training specs: `marlas train --spec FILE`, a TOML file of training settings under their
//! field names in [`TrainArgs`] (the model keys and `[rules]` as in a run spec), which may chain
//! stages:
//!
//! ```toml
//! curriculum = "varied"      # outside the stages: every stage
//! lr = 1e-3
//!
//! [[stage]]                  # imitate the oracle
//! algo = "dagger"
//! epochs = 40
//!
//! [[stage]]                  # then fine-tune it with REINFORCE
//! epochs = 20
//! [stage.rules]
//! territory = 1.0
//! ```
//!
//! Each stage's settings are the defaults, overlaid with the keys outside the stages, then the
//! stage's own keys (tables such as `[rules]` merge key by key), then the flags typed on the
//! command line, then `--set`. Stage K > 1 starts from stage K - 1's best network (its
//! `policy.bin`), so it may not name an `init`. With stages, stage K writes to `OUT/stage-K/`
//! and the last stage's `policy.bin` and `final.bin` are copied to `OUT`; without, everything
//! goes to `OUT`. Either way `OUT/spec.toml` records the resolved settings: `marlas train --spec
//! OUT/spec.toml` trains the same network again.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use marlas_coordinator::spec::{SpecError, Typed, read_table, strict};

use super::TrainArgs;
use super::checkpoint::Checkpoint;

/// The stages of this command line: one unless its spec holds `[[stage]]` tables.
pub fn resolve(cli: &TrainArgs) -> Result<Vec<TrainArgs>, SpecError> {
    let base = to_table(&TrainArgs::defaults())?;
    let mine = to_table(cli)?;
    let (globals, stages, origin) = match &cli.spec {
        None => (mine.clone(), Vec::new(), "the command line".to_string()),
        Some(path) => {
            let origin = format!("training spec {}", path.display());
            let mut file = read_table(path, "training spec")?;
            let stages = match file.remove("stage") {
                None => Vec::new(),
                Some(toml::Value::Array(a)) if a.iter().all(toml::Value::is_table) => {
                    a.into_iter().filter_map(|v| v.as_table().cloned()).collect()
                }
                Some(other) => {
                    return Err(SpecError::Parse {
                        path: origin,
                        message: format!("stage must be [[stage]] tables, not a {}", other.type_str()),
                    });
                }
            };
            (file, stages, origin)
        }
    };
    if let Some(bad) = cli.set.iter().find(|s| s.split(['=', '.']).next().is_some_and(|k| k.trim() == "stage")) {
        return Err(SpecError::Parse {
            path: "--set".into(),
            message: format!("{bad}: --set applies to every stage; stages are set in the spec file"),
        });
    }
    let single = stages.is_empty();
    let stages = if single { vec![toml::Table::new()] } else { stages };
    let count = stages.len();
    let mut out = Vec::with_capacity(count);
    for (k, stage) in stages.into_iter().enumerate() {
        let at = if single { origin.clone() } else { format!("{origin}, stage {}", k + 1) };
        let mut table = base.clone();
        merge(&mut table, globals.clone());
        merge(&mut table, stage);
        if cli.spec.is_some() {
            overlay_typed(&mut table, &mine, &cli.typed);
        }
        marlas_shared::overlay::set_all(&mut table, &cli.set)?;
        if k > 0 && table.contains_key("init") {
            return Err(SpecError::Parse {
                path: at,
                message: "init: a later stage starts from the previous stage's policy.bin".into(),
            });
        }
        let mut args: TrainArgs = strict(table, &base, &at)?;
        args.resume = cli.resume.clone();
        args.quiet = cli.quiet;
        args.out = if single { cli.out.clone() } else { cli.out.join(format!("stage-{}", k + 1)) };
        if k > 0 {
            args.init = Some(out.last().map_or_else(PathBuf::new, |p: &TrainArgs| p.out.join("policy.bin")));
        }
        out.push(args);
    }
    Ok(out)
}

/// Trains every stage of the command line (checked, all of them, before any work) and writes
/// `OUT/spec.toml`; returns the last stage's final checkpoint.
pub fn train(cli: &TrainArgs) -> Result<Checkpoint> {
    let stages = resolve(cli)?;
    if stages.len() > 1 && cli.resume.is_some() {
        bail!("--resume continues one training run: resume a stage with --spec OUT/spec.toml's stage alone");
    }
    for (k, s) in stages.iter().enumerate() {
        super::prepare(s).with_context(|| stage_name(k, stages.len()))?;
    }
    std::fs::create_dir_all(&cli.out).with_context(|| format!("cannot create {}", cli.out.display()))?;
    let text = to_toml(&stages)?;
    marlas_shared::write_atomic(&cli.out.join("spec.toml"), text.as_bytes()).context("cannot write spec.toml")?;
    let mut last = None;
    for (k, s) in stages.iter().enumerate() {
        if stages.len() > 1 {
            eprintln!("{}: {}", stage_name(k, stages.len()), s.out.display());
        }
        last = Some(super::run(s).with_context(|| stage_name(k, stages.len()))?);
    }
    if let [.., final_stage] = &stages[..]
        && stages.len() > 1
    {
        for file in ["policy.bin", "final.bin"] {
            copy(&final_stage.out.join(file), &cli.out.join(file))?;
        }
    }
    Ok(last.expect("at least one stage"))
}

fn stage_name(k: usize, count: usize) -> String {
    if count > 1 { format!("stage {} of {count}", k + 1) } else { "training".into() }
}

fn copy(from: &Path, to: &Path) -> Result<()> {
    let bytes = std::fs::read(from).with_context(|| format!("cannot read {}", from.display()))?;
    marlas_shared::write_atomic(to, &bytes).with_context(|| format!("cannot write {}", to.display()))
}

/// The resolved stages as a training spec (a later stage's `init` is implied, so left out).
fn to_toml(stages: &[TrainArgs]) -> Result<String, SpecError> {
    let header = "# A MARLAS training run (docs/TRAINING.md): marlas train --spec THIS_FILE trains it again.\n";
    let mut tables = Vec::with_capacity(stages.len());
    for (k, s) in stages.iter().enumerate() {
        let mut t = to_table(s)?;
        if k > 0 {
            t.remove("init");
        }
        tables.push(t);
    }
    let doc = if let [one] = &tables[..] {
        one.clone()
    } else {
        toml::Table::from_iter([(
            "stage".to_string(),
            toml::Value::Array(tables.into_iter().map(Into::into).collect()),
        )])
    };
    Ok(header.to_string() + &toml::to_string(&doc).map_err(|e| SpecError::Write(e.to_string()))?)
}

fn to_table(args: &TrainArgs) -> Result<toml::Table, SpecError> {
    toml::Table::try_from(args).map_err(|e| SpecError::Write(e.to_string()))
}

/// `from`'s keys over `into`'s; a table over a table merges key by key.
fn merge(into: &mut toml::Table, from: toml::Table) {
    for (k, v) in from {
        match (into.get_mut(&k), v) {
            (Some(toml::Value::Table(a)), toml::Value::Table(b)) => merge(a, b),
            (_, v) => {
                into.insert(k, v);
            }
        }
    }
}

/// The flags typed on the command line over a spec's values (a flag left at its default does
/// not override the file).
fn overlay_typed(table: &mut toml::Table, mine: &toml::Table, typed: &Typed) {
    for key in typed.ids() {
        match mine.get(key) {
            Some(v) => {
                table.insert(key.to_string(), v.clone());
            }
            None if table.contains_key(key) => {
                table.remove(key);
            }
            None => {}
        }
    }
}

#[cfg(test)]
#[path = "spec_tests.rs"]
mod tests;
