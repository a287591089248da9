//! The policy file's envelope: what a file says about the network it holds, readable by every
//! crate (the coordinator reads a policy's rules to resolve a run; the network itself is
//! `marlas_agent::policy::Mlp`).
//!
//! Format (little-endian): magic `MARLASPL`, format version u16, then
//! - version 2: a u32 byte length and that many bytes of UTF-8 JSON, the [`Header`]
//!   (`{"layout":"basic","inputs":49,"rules":{"avoidance":"marlas",...}}`), then the network;
//! - version 1 (no header): the network directly. Such a file records no rules: it runs under
//!   the run's rules, by default [`Rules::marlas`].
//!
//! The network is the layer count u16, each layer's input and output sizes as u32, then every
//! layer's weights (row-major, input x output) followed by its biases, as f32.

use std::path::Path;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::Rules;

pub const MAGIC: &[u8; 8] = b"MARLASPL";
/// The version this build writes.
pub const FORMAT_VERSION: u16 = 2;
/// The largest header a file may carry (a header is a few hundred bytes).
pub const MAX_HEADER: usize = 64 * 1024;
/// The one input layout: 24 belief-map regions, 24 teammate-belief regions, the scale.
pub const LAYOUT: &str = "basic";
/// Its number of inputs (`marlas_agent::features::FEATURES`).
pub const INPUTS: usize = 49;
/// The largest policy file read (the MARLAS network is about 96 KB).
pub const MAX_FILE: u64 = 16 * 1024 * 1024;

/// What a policy file records about its network.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Header {
    /// The input layout's name ([`LAYOUT`]).
    pub layout: String,
    /// The number of inputs of that layout.
    pub inputs: usize,
    /// The rules the network was trained under; none for a file that does not say.
    pub rules: Option<Rules>,
}

#[derive(Debug, Error)]
pub enum PolicyError {
    #[error("cannot read policy file {path}: {error}")]
    Io { path: String, error: std::io::Error },
    #[error("policy file {path}: {problem}")]
    Format { path: String, problem: String },
}

/// A file's header (for a version-1 file, the one layout with no rules) and the bytes of its
/// network. `origin` names the file in errors.
pub fn split<'a>(bytes: &'a [u8], origin: &str) -> Result<(Header, &'a [u8]), PolicyError> {
    let bad = |problem: String| PolicyError::Format { path: origin.to_string(), problem };
    let magic_len = bytes.len().min(MAGIC.len());
    if bytes.is_empty() || bytes[..magic_len] != MAGIC[..magic_len] {
        return Err(bad("not a MARLAS policy file (missing MARLASPL magic)".into()));
    }
    if bytes.len() < 10 {
        return Err(bad(format!("truncated: the file ends after {} bytes, inside its header", bytes.len())));
    }
    match u16::from_le_bytes([bytes[8], bytes[9]]) {
        1 => Ok((Header { layout: LAYOUT.into(), inputs: INPUTS, rules: None }, &bytes[10..])),
        2 => {
            let Some(len) = bytes.get(10..14) else {
                return Err(bad(format!("truncated: the file ends after {} bytes, inside its header", bytes.len())));
            };
            let len = u32::from_le_bytes(len.try_into().expect("4 bytes")) as usize;
            if len > MAX_HEADER {
                return Err(bad(format!("header of {len} bytes, more than the {MAX_HEADER} a policy file may carry")));
            }
            let Some(text) = bytes.get(14..14 + len) else {
                return Err(bad(format!("truncated: the file ends inside its {len}-byte header")));
            };
            let header = parse_header(text).map_err(|e| bad(format!("header is not a policy header: {e}")))?;
            if header.layout != LAYOUT || header.inputs != INPUTS {
                return Err(bad(format!(
                    "input layout '{}' with {} inputs; this build runs layout '{LAYOUT}' with {} inputs",
                    header.layout, header.inputs, INPUTS
                )));
            }
            if let Some(r) = &header.rules {
                r.validate().map_err(|e| bad(format!("recorded rules: {e}")))?;
            }
            Ok((header, &bytes[14 + len..]))
        }
        v => Err(bad(format!("format version {v}, this build reads versions 1 and {FORMAT_VERSION}"))),
    }
}

/// Rules added after the format and off in a file that does not record them: such a file was
/// written before the rule existed, so it runs as it was trained and selected, without it.
pub const OFF_WHEN_UNRECORDED: [&str; 2] = ["forget", "search"];

/// A version-2 header; a recorded rules table's keys left out take the marlas values, except
/// [`OFF_WHEN_UNRECORDED`], which are off (0).
fn parse_header(text: &[u8]) -> Result<Header, serde_json::Error> {
    let mut value: serde_json::Value = serde_json::from_slice(text)?;
    if let Some(rules) = value.get_mut("rules").and_then(serde_json::Value::as_object_mut) {
        for key in OFF_WHEN_UNRECORDED {
            rules.entry(key).or_insert(serde_json::Value::from(0));
        }
    }
    serde_json::from_value(value)
}

/// A version-2 file of `network` (the layers, as [`split`] returns them) with `rules`.
pub fn join(rules: Option<&Rules>, network: &[u8]) -> Vec<u8> {
    let header = Header { layout: LAYOUT.into(), inputs: INPUTS, rules: rules.cloned() };
    let text = serde_json::to_vec(&header).expect("a header serialises");
    let mut out = Vec::with_capacity(14 + text.len() + network.len());
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(text.len() as u32).to_le_bytes());
    out.extend_from_slice(&text);
    out.extend_from_slice(network);
    out
}

/// The rules the policy file at `path` records (none for a file that does not say).
pub fn read_rules(path: &Path) -> Result<Option<Rules>, PolicyError> {
    let at = path.display().to_string();
    Ok(split(&read(path)?, &at)?.0.rules)
}

/// The bytes of the policy file at `path`, refusing one over [`MAX_FILE`] before reading it.
pub fn read(path: &Path) -> Result<Vec<u8>, PolicyError> {
    crate::limits::read_bounded(path, MAX_FILE, "a policy file")
        .map_err(|error| PolicyError::Io { path: path.display().to_string(), error })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_header_round_trips_and_a_version_one_file_has_no_rules() {
        let net = [3u8, 0, 1, 2, 3];
        let file = join(Some(&Rules::paper()), &net);
        let (h, rest) = split(&file, "p.bin").unwrap();
        assert_eq!((h.rules, rest), (Some(Rules::paper()), &net[..]));
        let mut v1 = MAGIC.to_vec();
        v1.extend_from_slice(&1u16.to_le_bytes());
        v1.extend_from_slice(&net);
        let (h, rest) = split(&v1, "old.bin").unwrap();
        assert_eq!((h.rules, h.layout.as_str(), rest), (None, LAYOUT, &net[..]));
        let (h, _) = split(&join(None, &net), "p.bin").unwrap();
        assert_eq!(h.rules, None);
    }

    #[test]
    fn rules_a_file_does_not_record_run_off_and_the_others_as_recorded() {
        let header = |rules: &str| {
            let text = format!(r#"{{"layout":"basic","inputs":49,"rules":{rules}}}"#);
            let mut out = MAGIC.to_vec();
            out.extend_from_slice(&2u16.to_le_bytes());
            out.extend_from_slice(&(text.len() as u32).to_le_bytes());
            out.extend_from_slice(text.as_bytes());
            split(&out, "p.bin").unwrap().0.rules.unwrap()
        };
        // Written before bounded tracking and the search existed: both off, the rest as recorded.
        let old = header(r#"{"avoidance":"marlas","territory":0.5,"act":"split","stall_guard":8}"#);
        assert_eq!((old.forget, old.search), (0, 0.0));
        assert_eq!((old.territory, old.stall_guard, old.search_depth), (0.5, 8, Rules::marlas().search_depth));
        // A key left out that is not one of them takes the marlas value.
        assert_eq!(header(r#"{"forget":25,"search":30}"#), Rules::marlas());
        // What a file records wins.
        let recorded = header(r#"{"forget":10,"search":4.5}"#);
        assert_eq!((recorded.forget, recorded.search), (10, 4.5));
    }

    #[test]
    fn bad_headers_are_refused_with_reasons() {
        let err = |b: &[u8]| split(b, "p.bin").unwrap_err().to_string();
        assert!(err(b"hello world!!").contains("missing MARLASPL magic"));
        assert!(err(&MAGIC[..5]).contains("truncated"));
        let good = join(Some(&Rules::marlas()), &[]);
        assert!(err(&good[..12]).contains("truncated"), "{}", err(&good[..12]));
        assert!(err(&good[..20]).contains("inside its"), "{}", err(&good[..20]));
        let mut v = good.clone();
        v[8] = 7;
        assert_eq!(err(&v), "policy file p.bin: format version 7, this build reads versions 1 and 2");
        let with_text = |text: &str| {
            let mut out = MAGIC.to_vec();
            out.extend_from_slice(&2u16.to_le_bytes());
            out.extend_from_slice(&(text.len() as u32).to_le_bytes());
            out.extend_from_slice(text.as_bytes());
            out
        };
        assert!(err(&with_text("{")).contains("header is not a policy header"));
        let e = err(&with_text(r#"{"layout":"claims","inputs":74,"rules":null}"#));
        assert!(e.contains("layout 'claims' with 74 inputs"), "{e}");
        let e = err(&with_text(r#"{"layout":"basic","inputs":49,"rules":{"territory":2.0}}"#));
        assert!(e.contains("recorded rules: rules.territory = 2 is out of range"), "{e}");
        let e = err(&with_text(r#"{"layout":"basic","inputs":49,"rules":{"avoid_on":"known"}}"#));
        assert!(e.contains("unknown field `avoid_on`"), "{e}");
        let mut huge = MAGIC.to_vec();
        huge.extend_from_slice(&2u16.to_le_bytes());
        huge.extend_from_slice(&u32::MAX.to_le_bytes());
        assert!(err(&huge).contains("more than the 65536"));
    }

    #[test]
    fn a_file_over_the_limit_is_refused_before_it_is_read() {
        let path = std::env::temp_dir().join(format!("marlas-policy-huge-{}.bin", std::process::id()));
        let f = std::fs::File::create(&path).unwrap();
        f.set_len(MAX_FILE + 1).unwrap(); // sparse: nothing written
        let e = read(&path).unwrap_err().to_string();
        assert!(
            e.contains(&path.display().to_string())
                && e.contains("more than 16.00 MiB, the most a policy file may hold"),
            "{e}"
        );
        f.set_len(MAX_FILE).unwrap();
        assert_eq!(read(&path).unwrap().len() as u64, MAX_FILE);
        let _ = std::fs::remove_file(&path);
    }
}
