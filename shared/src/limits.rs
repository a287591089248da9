//! Resource limits: what a run would take, estimated from its settings before anything large is
//! allocated, and refused with a message naming the flags to change when it exceeds the limit.
//!
//! Memory (`--max-memory`, default half the physical memory from `/proc/meminfo`, or 4 GiB where
//! that cannot be read) covers, per robot, the teammate filters ((N-1) grids; under bounded
//! tracking, `rules.forget` = T, (N-1) squares of the side a belief reaches in T + 1 ticks), the
//! belief map (l + 4 grids), the sensing-disk scratch and, in the worst case of no contact for
//! the whole horizon (or for T + 1 + l ticks), every teammate's sensor readings; for the world, its grids, the trajectories, the pair-wise
//! overlap sets and the run picture. `marlas sim` and `marlas run` hold the world and all N brains
//! on one machine, so they check the sum; an agent checks its own brain when its setup arrives.
//! Output (`--max-output`, default 1 GiB) is the size of `ticks.jsonl` and `trajectories.csv`.
//! Estimates are upper bounds within a small factor of what the structures hold, so the measured
//! peak stays below them (docs/RUNTIME.md, "Limits and validation").

use thiserror::Error;

use crate::config::ModelConfig;
use crate::grid::{Disk, Grid};

const GIB: u64 = 1 << 30;

/// The memory limit when the physical memory cannot be read.
pub const FALLBACK_MAX_MEMORY: u64 = 4 * GIB;

/// The default limit on the size of a run's output files.
pub const DEFAULT_MAX_OUTPUT: u64 = GIB;

/// The most a settings file (a run spec, a `summary.json` read as one, a failure plan) may hold.
/// The largest real ones are a few kilobytes (a summary of 10 000 robots about 300 KB); the
/// limit keeps a huge or endless file (`/dev/zero`) from being read and parsed at all.
pub const MAX_SETTINGS_FILE: u64 = 4 << 20;

/// Reads a settings file of at most [`MAX_SETTINGS_FILE`] bytes as text: a larger one (or one
/// that never ends) is refused before its contents are parsed, after reading at most one byte
/// past the limit.
pub fn read_settings(path: &std::path::Path) -> std::io::Result<String> {
    let bytes = read_bounded(path, MAX_SETTINGS_FILE, "a settings file")?;
    String::from_utf8(bytes)
        .map_err(|e| std::io::Error::new(std::io::ErrorKind::InvalidData, format!("the file is not UTF-8 text ({e})")))
}

/// Reads a file of at most `max` bytes; a larger one (or one that never ends) is refused
/// (`InvalidData`, naming `what` the file is) after reading at most one byte past the limit.
pub fn read_bounded(path: &std::path::Path, max: u64, what: &str) -> std::io::Result<Vec<u8>> {
    use std::io::Read;
    let f = std::fs::File::open(path)?;
    let too_big = || {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("the file holds more than {}, the most {what} may hold", human(max)),
        )
    };
    if f.metadata()?.len() > max {
        return Err(too_big());
    }
    let mut bytes = Vec::new();
    f.take(max + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > max {
        return Err(too_big());
    }
    Ok(bytes)
}

/// Physical memory in bytes (`MemTotal` of `/proc/meminfo`), if it can be read.
pub fn physical_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemTotal:"))?;
    let kib: u64 = line.trim_start_matches("MemTotal:").trim().trim_end_matches("kB").trim().parse().ok()?;
    kib.checked_mul(1024)
}

/// The default `--max-memory`: half the physical memory, or [`FALLBACK_MAX_MEMORY`].
pub fn default_max_memory() -> u64 {
    physical_memory().map_or(FALLBACK_MAX_MEMORY, |b| b / 2)
}

/// Parses a size: bytes, or a number with K, M, G or T (powers of 1024; "GiB", "GB" and "g" alike).
pub fn parse_bytes(s: &str) -> Result<u64, String> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let value: f64 = num.parse().map_err(|_| format!("'{s}' is not a size such as 2G, 512M or 1000000"))?;
    let shift = match unit.trim().to_ascii_lowercase().trim_end_matches('b').trim_end_matches('i') {
        "" => 0,
        "k" => 10,
        "m" => 20,
        "g" => 30,
        "t" => 40,
        _ => return Err(format!("'{s}': unknown unit '{unit}' (use K, M, G or T)")),
    };
    let bytes = value * (1u64 << shift) as f64;
    if !bytes.is_finite() || bytes < 1.0 || bytes > u64::MAX as f64 {
        return Err(format!("'{s}' is not a size of at least 1 byte"));
    }
    Ok(bytes as u64)
}

/// A size for people: "1.50 GiB", "12.0 MiB", "512 B".
pub fn human(bytes: u64) -> String {
    let units = [("TiB", 40), ("GiB", 30), ("MiB", 20), ("KiB", 10)];
    for (name, shift) in units {
        if bytes >= 1 << shift {
            return format!("{:.2} {name}", bytes as f64 / (1u64 << shift) as f64);
        }
    }
    format!("{bytes} B")
}

/// One item of an estimate: what it is, the flags that set its size, and its bytes.
#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    pub what: &'static str,
    pub flags: &'static str,
    pub bytes: u64,
}

/// What something would take, item by item.
#[derive(Debug, Clone, PartialEq)]
pub struct Estimate {
    /// "this run", "robot 3", ...
    pub scope: String,
    /// "memory" or "output".
    pub resource: &'static str,
    /// The flag that sets the limit.
    pub limit_flag: &'static str,
    pub parts: Vec<Part>,
}

/// An estimate over its limit: the message names the estimate, its largest part, the flags
/// that set it and the limit's flag.
#[derive(Debug, Clone, Error, PartialEq)]
#[error("{message}")]
pub struct TooBig {
    pub message: String,
    pub need_bytes: u64,
}

impl Estimate {
    pub fn total(&self) -> u64 {
        self.parts.iter().fold(0u64, |a, p| a.saturating_add(p.bytes))
    }

    /// Refuses the estimate if its total exceeds `limit` bytes.
    pub fn check(&self, limit: u64) -> Result<(), TooBig> {
        let total = self.total();
        if total <= limit {
            return Ok(());
        }
        let top = self.parts.iter().max_by_key(|p| p.bytes).expect("an estimate over a limit has parts");
        let detail = self
            .parts
            .iter()
            .map(|p| format!("{} {} ({})", p.what, human(p.bytes), p.flags))
            .collect::<Vec<_>>()
            .join(", ");
        let (scope, resource, flag) = (&self.scope, self.resource, self.limit_flag);
        let (what, flags) = (top.what, top.flags);
        Err(TooBig {
            message: format!(
                "{scope} needs about {} of {resource}, more than {flag} {}: mostly {what} ({}, set by {flags}); \
                 lower {flags}, or raise {flag} if the machine has room (estimate: {detail})",
                human(total),
                human(limit),
                human(top.bytes)
            ),
            need_bytes: total,
        })
    }
}

fn mul(factors: &[u64]) -> u64 {
    factors.iter().fold(1u64, |a, &f| a.saturating_mul(f))
}

/// One robot's brain: filters, belief map, sensing scratch and (worst case) sensor readings.
pub fn brain_parts(cfg: &ModelConfig, grid: Grid) -> Vec<Part> {
    let cells = grid.cells() as u64;
    let mates = (cfg.agents as u64).saturating_sub(1);
    // The disk's cells around one centre: never more than the grid, however large the radius.
    let disk = (Disk::new(cfg.sense_radius(), grid).len() as u64).min(cells);
    let fp_cells = (disk as f64 * cfg.false_positive).ceil() as u64 + 1;
    let sat = mul(&[grid.h as u64 + 1, grid.w as u64 + 1, 8]);
    // Under bounded tracking (rules.forget = T) a tracked teammate was heard from at most T + 1
    // ticks ago, so its belief spreads over at most a (2T + 3)-cell square, stored on a frame
    // with a margin (20 cells in all); its readings span at most T + 1 + l ticks.
    let forget = u64::from(cfg.rules.forget);
    let (per_mate, read_ticks) = match forget {
        0 => (cells, u64::from(cfg.horizon) + 1),
        t => ((2 * t + 23).pow(2).min(cells), (t + 1 + cfg.history_len as u64).min(u64::from(cfg.horizon) + 1)),
    };
    vec![
        Part {
            what: "teammate filters",
            flags: "--agents, --size and rules.forget",
            bytes: mul(&[mates + 2, per_mate, 4]),
        },
        Part {
            what: "belief maps",
            flags: "--size and --history",
            bytes: mul(&[cfg.history_len as u64 + 5, cells, 4]).saturating_add(sat),
        },
        Part { what: "sensing disks", flags: "sense_radius (or --radius) and --size", bytes: mul(&[disk, 16]) },
        Part {
            what: "sensor readings",
            flags: "--horizon and --agents",
            bytes: mul(&[mates, read_ticks, 40 + 4 * fp_cells]),
        },
    ]
}

/// One robot's brain, as an agent process checks it.
pub fn brain_estimate(cfg: &ModelConfig, grid: Grid) -> Estimate {
    Estimate {
        scope: "this robot".into(),
        resource: "memory",
        limit_flag: "--max-memory",
        parts: brain_parts(cfg, grid),
    }
}

/// A whole run on one machine: the world and N brains (`marlas sim`, `marlas run`).
pub fn run_estimate(cfg: &ModelConfig, grid: Grid) -> Estimate {
    let cells = grid.cells() as u64;
    let n = cfg.agents as u64;
    let ticks = u64::from(cfg.horizon) + 1;
    let mut parts: Vec<Part> =
        brain_parts(cfg, grid).into_iter().map(|p| Part { bytes: p.bytes.saturating_mul(n), ..p }).collect();
    parts.push(Part { what: "world grids", flags: "--size", bytes: mul(&[cells, 48]) });
    parts.push(Part { what: "trajectories", flags: "--horizon and --agents", bytes: mul(&[n, ticks, 4 + 8 + 24]) });
    parts.push(Part { what: "overlap sets", flags: "--agents and --size", bytes: mul(&[n, cells]) });
    parts.push(Part { what: "run picture", flags: "--size", bytes: mul(&[cells.max(1 << 20), 8]) });
    Estimate { scope: "this run".into(), resource: "memory", limit_flag: "--max-memory", parts }
}

/// The output files whose size grows with the run: `ticks.jsonl` and `trajectories.csv`.
pub fn output_estimate(cfg: &ModelConfig) -> Estimate {
    let n = cfg.agents as u64;
    let ticks = u64::from(cfg.horizon);
    // A tick record is about 150 bytes plus 2 x 22 per robot (data and reward); a trajectory
    // line "tick,robot,row,col" about 20.
    Estimate {
        scope: "this run".into(),
        resource: "output",
        limit_flag: "--max-output",
        parts: vec![
            Part { what: "ticks.jsonl", flags: "--horizon and --agents", bytes: mul(&[ticks, 150 + 44 * n]) },
            Part { what: "trajectories.csv", flags: "--horizon and --agents", bytes: mul(&[ticks + 1, n, 20]) },
        ],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn settings_files_over_the_limit_are_refused_unread() {
        let path = std::env::temp_dir().join(format!("marlas-settings-{}.toml", std::process::id()));
        std::fs::write(&path, "a = 1\n").unwrap();
        assert_eq!(read_settings(&path).unwrap(), "a = 1\n");
        std::fs::File::create(&path).unwrap().set_len(MAX_SETTINGS_FILE + 1).unwrap();
        let e = read_settings(&path).unwrap_err().to_string();
        assert_eq!(e, "the file holds more than 4.00 MiB, the most a settings file may hold");
        std::fs::File::create(&path).unwrap().set_len(MAX_SETTINGS_FILE).unwrap();
        assert_eq!(read_settings(&path).unwrap().len() as u64, MAX_SETTINGS_FILE, "the limit itself is allowed");
        std::fs::write(&path, [0xff, 0xfe]).unwrap();
        assert!(read_settings(&path).unwrap_err().to_string().contains("not UTF-8"));
        std::fs::remove_file(&path).unwrap();
        // A file that never ends (its size says 0) is cut off one byte past the limit.
        let t = std::time::Instant::now();
        assert!(read_settings(std::path::Path::new("/dev/zero")).unwrap_err().to_string().contains("more than"));
        assert!(t.elapsed() < std::time::Duration::from_secs(5), "{:?}", t.elapsed());
    }

    #[test]
    fn sizes_parse_and_print() {
        assert_eq!(parse_bytes("1000"), Ok(1000));
        assert_eq!(parse_bytes("2G"), Ok(2 << 30));
        assert_eq!(parse_bytes("1.5GiB"), Ok(3 << 29));
        assert_eq!(parse_bytes("512m"), Ok(512 << 20));
        assert!(parse_bytes("lots").is_err() && parse_bytes("3X").is_err() && parse_bytes("0").is_err());
        assert_eq!(human(3 << 29), "1.50 GiB");
        assert_eq!(human(100), "100 B");
    }

    #[test]
    fn the_default_is_half_the_machine() {
        let d = default_max_memory();
        match physical_memory() {
            Some(p) => assert_eq!(d, p / 2),
            None => assert_eq!(d, FALLBACK_MAX_MEMORY),
        }
    }

    #[test]
    fn the_training_setting_is_small_and_an_excess_names_its_flags() {
        let cfg = ModelConfig::default();
        let g = Grid::new(30, 30);
        assert!(run_estimate(&cfg, g).total() < 64 << 20, "{}", human(run_estimate(&cfg, g).total()));
        assert!(output_estimate(&cfg).total() < 1 << 20);
        let big = ModelConfig { agents: 500, ..cfg };
        let e = run_estimate(&big, g).check(1 << 30).unwrap_err().to_string();
        assert!(e.contains("more than --max-memory 1.00 GiB") && e.contains("--agents"), "{e}");
    }

    #[test]
    fn bounded_tracking_bounds_the_filters_not_the_belief_map() {
        // N = 500 on 300x300 from random starts peaks at 7.9 GiB (docs/PERFORMANCE.md).
        let g = Grid::new(300, 300);
        let cfg = ModelConfig { agents: 500, ..ModelConfig::default() };
        assert_eq!(cfg.rules.forget, 25);
        let exact = ModelConfig { rules: crate::config::Rules { forget: 0, ..cfg.rules.clone() }, ..cfg.clone() };
        let (bounded, full) = (run_estimate(&cfg, g).total(), run_estimate(&exact, g).total());
        assert!(bounded > 8 * GIB && bounded < 20 * GIB, "{}", human(bounded));
        assert!(full > 90 * GIB, "{}", human(full));
        let filters = |c: &ModelConfig| brain_parts(c, g)[0].bytes;
        assert_eq!(filters(&cfg), 501 * 73 * 73 * 4);
        assert_eq!(filters(&exact), 501 * 90_000 * 4);
        // On a small grid a belief's square is the grid.
        assert_eq!(brain_parts(&cfg, Grid::new(30, 30))[0].bytes, brain_parts(&exact, Grid::new(30, 30))[0].bytes);
    }
}
