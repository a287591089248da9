//! `--set key=value`: one generic override of a spec's keys from the command line, for the
//! options that are spec keys only. The value is read as a TOML value (`3`, `0.25`, `true`,
//! `"x"`, `[1, 2]`) and, when it is not one, taken as a string (`--set act=argmax`); a dotted key
//! walks into tables (`--set rules.avoidance=paper`), creating the ones that are missing. The
//! overlay knows no schema: the spec that reads the table afterwards refuses an unknown key by
//! name, as it refuses one in a file.

use thiserror::Error;

/// A `--set` that cannot be applied.
#[derive(Debug, Error, PartialEq)]
pub enum OverlayError {
    #[error("--set {0}: expected key=value")]
    NoEquals(String),
    #[error("--set {0}: empty key (keys are names separated by '.', e.g. rules.avoidance)")]
    EmptyKey(String),
    #[error("--set {assignment}: {key} is not a table of keys (its value is of type {kind})")]
    NotATable { assignment: String, key: String, kind: &'static str },
}

/// The key path and the value of one `key=value`.
pub fn parse(assignment: &str) -> Result<(Vec<String>, toml::Value), OverlayError> {
    let Some((key, value)) = assignment.split_once('=') else {
        return Err(OverlayError::NoEquals(assignment.to_string()));
    };
    let path: Vec<String> = key.split('.').map(|s| s.trim().to_string()).collect();
    if path.iter().any(String::is_empty) {
        return Err(OverlayError::EmptyKey(assignment.to_string()));
    }
    let value = value.trim();
    let parsed = format!("v = {value}").parse::<toml::Table>().ok().and_then(|mut t| t.remove("v"));
    Ok((path, parsed.unwrap_or_else(|| toml::Value::String(value.to_string()))))
}

/// Applies one `key=value` to `table`.
pub fn set(table: &mut toml::Table, assignment: &str) -> Result<(), OverlayError> {
    let (path, value) = parse(assignment)?;
    let (last, parents) = path.split_last().expect("split gives at least one segment");
    let mut at = table;
    for (depth, key) in parents.iter().enumerate() {
        let slot = at.entry(key.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
        at = match slot {
            toml::Value::Table(t) => t,
            other => {
                return Err(OverlayError::NotATable {
                    assignment: assignment.to_string(),
                    key: path[..=depth].join("."),
                    kind: other.type_str(),
                });
            }
        };
    }
    at.insert(last.clone(), value);
    Ok(())
}

/// Applies every `key=value` in order (a later one wins).
pub fn set_all<S: AsRef<str>>(table: &mut toml::Table, assignments: &[S]) -> Result<(), OverlayError> {
    assignments.iter().try_for_each(|a| set(table, a.as_ref()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(text: &str) -> toml::Table {
        text.parse().unwrap()
    }

    #[test]
    fn values_are_toml_and_otherwise_strings() {
        let mut t = toml::Table::new();
        set_all(&mut t, &["a=3", "b = 0.25", "c=true", "d=\"x y\"", "e=[1, 2]", "f=argmax", "g=", "h=a=b"]).unwrap();
        let want = table("a = 3\nb = 0.25\nc = true\nd = \"x y\"\ne = [1, 2]\nf = \"argmax\"\ng = \"\"\nh = \"a=b\"");
        assert_eq!(t, want);
    }

    #[test]
    fn dotted_keys_walk_into_tables_and_a_later_value_wins() {
        let mut t = table("seed = 1\n[rules]\nterritory = 0.5");
        set_all(&mut t, &["rules.avoidance=paper", "new.deep.key=2", "seed=4", "seed=5"]).unwrap();
        assert_eq!(t, table("seed = 5\n[rules]\nterritory = 0.5\navoidance = \"paper\"\n[new.deep]\nkey = 2"));
    }

    #[test]
    fn bad_assignments_are_refused_naming_them() {
        let mut t = table("seed = 1");
        assert_eq!(set(&mut t, "seed"), Err(OverlayError::NoEquals("seed".into())));
        assert_eq!(set(&mut t, "=3"), Err(OverlayError::EmptyKey("=3".into())));
        assert_eq!(set(&mut t, " =3"), Err(OverlayError::EmptyKey(" =3".into())));
        assert_eq!(set(&mut t, "rules..x=3"), Err(OverlayError::EmptyKey("rules..x=3".into())));
        let e = set(&mut t, "seed.x=3").unwrap_err();
        assert_eq!(e, OverlayError::NotATable { assignment: "seed.x=3".into(), key: "seed".into(), kind: "integer" });
        assert_eq!(e.to_string(), "--set seed.x=3: seed is not a table of keys (its value is of type integer)");
        assert_eq!(t, table("seed = 1"), "a refused --set changes nothing");
    }
}
