//! Stamps every binary with a build id: a hash of the sources that decide how a robot and the
//! world behave (shared, agent, coordinator, the shipped policies). `marlas run` refuses to start
//! children whose id differs from its own, and the coordinator refuses a robot of another build,
//! so a stale `marlas-agent` (say, after `cargo build -p marlas-launch`) cannot silently run
//! different code. FNV-1a, so the id is the same on every machine and toolchain.
//!
//! Only non-test code counts, so editing a test does not change the id: test-only files
//! (`*_tests.rs`, `*_props.rs`, `tests.rs`, `filter_reference.rs`, the project's one layout for
//! tests too long to sit inline) are skipped, and an inline `#[cfg(test)] mod tests` at the end of
//! a file is cut off.

use std::path::{Path, PathBuf};

const WATCHED: [&str; 4] = ["src", "../agent/src", "../agent/policies", "../coordinator/src"];

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    for e in entries.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "bin")
            || (p.extension().is_some_and(|x| x == "rs") && !test_only(&p))
        {
            out.push(p);
        }
    }
}

fn test_only(p: &Path) -> bool {
    let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
    name == "tests.rs" || name == "filter_reference.rs" || name.ends_with("_tests.rs") || name.ends_with("_props.rs")
}

/// The file without its trailing inline test module.
fn behaviour(bytes: Vec<u8>) -> Vec<u8> {
    const MARK: &[u8] = b"\n#[cfg(test)]\nmod tests {";
    match bytes.windows(MARK.len()).position(|w| w == MARK) {
        Some(at) => bytes[..at].to_vec(),
        None => bytes,
    }
}

fn main() {
    let root = PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let mut all = Vec::new();
    for d in WATCHED {
        println!("cargo:rerun-if-changed={d}");
        files(&root.join(d), &mut all);
    }
    all.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut eat = |bytes: &[u8]| {
        for &b in bytes {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    };
    for p in &all {
        let rel = p.strip_prefix(&root).unwrap_or(p);
        eat(rel.to_string_lossy().as_bytes());
        eat(&[0]);
        eat(&behaviour(std::fs::read(p).unwrap_or_default()));
        eat(&[0]);
    }
    println!("cargo:rustc-env=MARLAS_BUILD_ID={h:016x}");
}
