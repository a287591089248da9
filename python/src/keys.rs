//! Python keyword arguments as a run spec: every key is a run-spec key (docs/RUNTIME.md, "Run
//! specs"), `spec=` names a spec file they override, exactly as `marlas sim --spec FILE --set
//! KEY=VALUE` does: the keys become `--set` assignments of their values written as TOML.

use std::path::PathBuf;

use marlas_coordinator::scenario::RunArgs;
use marlas_coordinator::spec::{RunSpec, SpecError};
use marlas_shared::controller::ControllerKind;
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};

use crate::MarlasError;

/// The run spec of `keys` (a dict of keyword arguments), refused with a message naming the key
/// or file. `what` names the caller in messages (`marlas.sim`, `marlas.parallel_env`);
/// `controller`, when given, is the controller whatever the keys or the file say.
pub fn spec_of(keys: &Bound<'_, PyDict>, what: &str, controller: Option<ControllerKind>) -> PyResult<RunSpec> {
    let mut spec_file = None;
    let mut sets = Vec::new();
    for (k, v) in keys.iter() {
        let key: String = k.extract().map_err(|_| MarlasError::new_err(format!("{what}: keys are names")))?;
        if key == "spec" {
            spec_file = Some(path_of(&v).map_err(|e| MarlasError::new_err(format!("{what}: spec: {e}")))?);
            continue;
        }
        assignments(&key, &v, &mut sets).map_err(|e| MarlasError::new_err(format!("{what}: {e}")))?;
    }
    if let Some(kind) = controller {
        sets.push(format!("controller=\"{kind}\""));
    }
    let resolve = |spec: Option<PathBuf>| {
        let run = RunArgs { spec, set: sets.clone(), ..RunArgs::defaults() };
        RunSpec::resolve(&run, ControllerKind::Marlas, None)
    };
    // The keys on their own first, so that a bad key is named as the caller's, not the file's.
    resolve(None).map_err(|e| refusal(&e, what))?;
    match spec_file {
        None => resolve(None),
        Some(file) => resolve(Some(file)),
    }
    .map_err(|e| refusal(&e, what))
}

/// The error of a spec that does not resolve, in the caller's words.
fn refusal(e: &SpecError, what: &str) -> PyErr {
    let text = match e {
        SpecError::Unknown { path, keys } if path == "the command line" => {
            format!("{what}: unknown key(s) {keys} (the keys are the run-spec keys, docs/RUNTIME.md \"Run specs\")")
        }
        _ => format!("{what}: {e}")
            .replace("the command line", "the keyword arguments")
            .replace("--set asks", "the keyword arguments ask")
            .replace("--set ", ""),
    };
    MarlasError::new_err(text)
}

/// A path: a str or an os.PathLike.
fn path_of(v: &Bound<'_, PyAny>) -> Result<PathBuf, String> {
    if let Ok(s) = v.extract::<String>() {
        return Ok(PathBuf::from(s));
    }
    if v.hasattr("__fspath__").unwrap_or(false) {
        let s = v.call_method0("__fspath__").and_then(|p| p.extract::<String>()).map_err(|e| e.to_string())?;
        return Ok(PathBuf::from(s));
    }
    Err(format!("expected a path (str or os.PathLike), got {}", type_name(v)))
}

fn type_name(v: &Bound<'_, PyAny>) -> String {
    v.get_type().name().map(|n| n.to_string()).unwrap_or_else(|_| "an object".into())
}

/// `key=value` assignments for one keyword argument: a dict walks into the table of its key
/// (`rules={"avoidance": "paper"}` is `rules.avoidance="paper"`); None leaves the key out.
fn assignments(key: &str, v: &Bound<'_, PyAny>, out: &mut Vec<String>) -> Result<(), String> {
    if key.is_empty() || key.contains('=') || key.split('.').any(|p| p.trim().is_empty()) {
        return Err(format!("'{key}' is not a key (keys are names, or names joined by '.')"));
    }
    if v.is_none() {
        return Ok(());
    }
    if let Ok(d) = v.cast::<PyDict>() {
        for (k, inner) in d.iter() {
            let k: String = k.extract().map_err(|_| format!("{key}: the keys of a table are names"))?;
            assignments(&format!("{key}.{k}"), &inner, out)?;
        }
        return Ok(());
    }
    let value = toml_of(key, v)?;
    out.push(format!("{key}={value}"));
    Ok(())
}

/// A Python value as the TOML value of `key`: bool, int, float, str, os.PathLike, lists and
/// tuples of these, dicts as inline tables; `size` also takes an (H, W) pair.
fn toml_of(key: &str, v: &Bound<'_, PyAny>) -> Result<toml::Value, String> {
    let bad =
        || format!("{key} = {}: {} is not a spec value", v.repr().map_or("?".into(), |r| r.to_string()), type_name(v));
    if v.is_instance_of::<PyBool>() {
        return Ok(toml::Value::Boolean(v.extract().map_err(|_| bad())?));
    }
    if v.is_instance_of::<PyInt>() {
        let i: i64 = v.extract().map_err(|_| format!("{key}: {} does not fit a 64-bit integer", v))?;
        return Ok(toml::Value::Integer(i));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract().map_err(|_| bad())?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(toml::Value::String(v.extract().map_err(|_| bad())?));
    }
    if key == "size"
        && let Ok((h, w)) = v.extract::<(i64, i64)>()
    {
        return Ok(toml::Value::String(format!("{h}x{w}")));
    }
    if v.is_instance_of::<PyList>() || v.is_instance_of::<PyTuple>() {
        let items = v.try_iter().map_err(|_| bad())?;
        let mut out = Vec::new();
        for item in items {
            out.push(toml_of(key, &item.map_err(|_| bad())?)?);
        }
        return Ok(toml::Value::Array(out));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, inner) in d.iter() {
            let k: String = k.extract().map_err(|_| format!("{key}: the keys of a table are names"))?;
            let value = toml_of(&format!("{key}.{k}"), &inner)?;
            t.insert(k, value);
        }
        return Ok(toml::Value::Table(t));
    }
    if let Ok(p) = path_of(v) {
        return Ok(toml::Value::String(p.display().to_string()));
    }
    // numpy scalars and the like: their Python value.
    if let Ok(item) = v.call_method0("item")
        && !item.is(v)
        && (item.is_instance_of::<PyInt>() || item.is_instance_of::<PyFloat>() || item.is_instance_of::<PyBool>())
    {
        return toml_of(key, &item);
    }
    Err(bad())
}
