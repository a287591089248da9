//! `--set key=value`: the one command-line override of any spec key, run specs and training
//! specs alike (as Hydra users know it). The key is a spec key, dotted for a key inside a table
//! (`rules.territory`, `lookahead.depth`); the value is a TOML value (`0.7`, `true`,
//! `"paper"`, `[1, 2]`), and a bare word that is not one is taken as a string (`act=argmax`).
//! Whether the key exists is the spec's own check (unknown keys are refused by name).

use thiserror::Error;

/// An override that cannot be applied.
#[derive(Debug, Error, PartialEq)]
pub enum SetError {
    #[error("--set {0}: expected KEY=VALUE, e.g. --set gamma=0.95")]
    NoEquals(String),
    #[error("--set {0}: the key is empty or has an empty part")]
    EmptyKey(String),
    #[error("--set {given}: {key} is {kind}, not a table, so it has no key {part}")]
    NotATable { given: String, key: String, kind: &'static str, part: String },
}

/// Parses `key=value` into the key's parts and the value.
pub fn parse(given: &str) -> Result<(Vec<String>, toml::Value), SetError> {
    let (key, value) = given.split_once('=').ok_or_else(|| SetError::NoEquals(given.to_string()))?;
    let parts: Vec<String> = key.trim().split('.').map(|p| p.trim().to_string()).collect();
    if parts.iter().any(String::is_empty) {
        return Err(SetError::EmptyKey(given.to_string()));
    }
    let value = value.trim();
    let parsed = format!("v = {value}").parse::<toml::Table>().ok().and_then(|mut t| t.remove("v"));
    Ok((parts, parsed.unwrap_or_else(|| toml::Value::String(value.to_string()))))
}

/// Applies each `key=value` of `sets` to `table` in turn (a later one wins), making the tables
/// a dotted key goes through where they are missing.
pub fn apply(table: &mut toml::Table, sets: &[String]) -> Result<(), SetError> {
    for given in sets {
        let (parts, value) = parse(given)?;
        let (last, path) = parts.split_last().expect("a key has at least one part");
        let mut at = &mut *table;
        let mut walked = String::new();
        for part in path {
            if !walked.is_empty() {
                walked.push('.');
            }
            walked.push_str(part);
            let next = at.entry(part.clone()).or_insert_with(|| toml::Value::Table(toml::Table::new()));
            at = match next {
                toml::Value::Table(t) => t,
                other => {
                    return Err(SetError::NotATable {
                        given: given.clone(),
                        key: walked,
                        kind: other.type_str(),
                        part: last.clone(),
                    });
                }
            };
        }
        at.insert(last.clone(), value);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_toml_or_else_strings_and_dotted_keys_reach_into_tables() {
        let mut t: toml::Table = "seed = 1\n[rules]\nact = \"split\"\n".parse().unwrap();
        let sets = ["seed=4", "rules.territory = 0.7", "rules.act=argmax", "lookahead.depth=2", "fail=[\"2@60\"]"];
        apply(&mut t, &sets.map(String::from)).unwrap();
        let want: toml::Table =
            "seed = 4\nfail = [\"2@60\"]\n[rules]\nact = \"argmax\"\nterritory = 0.7\n[lookahead]\ndepth = 2\n"
                .parse()
                .unwrap();
        assert_eq!(t, want);
        // A later override of the same key wins; a quoted string stays a string.
        apply(&mut t, &["seed=5".into(), "seed=\"6\"".into()]).unwrap();
        assert_eq!(t["seed"], toml::Value::String("6".into()));
    }

    #[test]
    fn malformed_overrides_are_refused_by_name() {
        let mut t: toml::Table = "seed = 1".parse().unwrap();
        let one = |s: &str, t: &mut toml::Table| apply(t, &[s.to_string()]).unwrap_err().to_string();
        assert_eq!(one("seed", &mut t), "--set seed: expected KEY=VALUE, e.g. --set gamma=0.95");
        assert_eq!(one("=3", &mut t), "--set =3: the key is empty or has an empty part");
        assert_eq!(one("rules..act=x", &mut t), "--set rules..act=x: the key is empty or has an empty part");
        assert_eq!(one("seed.x=1", &mut t), "--set seed.x=1: seed is integer, not a table, so it has no key x");
        assert_eq!(t, "seed = 1".parse().unwrap(), "a refused override changes nothing it had not reached");
    }
}
