//! A run's output folder: `summary.json`, `ticks.jsonl` (flushed every tick, so a crash loses at
//! most the tick in flight), `trajectories.csv` (tick, robot, row, col) and `run.png`. Whole files
//! are written to a temporary name and renamed, so a reader never sees half a file.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::Summary;
use crate::world::TickRecord;
use anyhow::{Context, Result};
use marlas_shared::Cell;
use marlas_shared::field::Field;

/// Writes `bytes` to `path` atomically (temporary file, then rename).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let tmp = path.with_extension("tmp");
    std::fs::write(&tmp, bytes).with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot rename {} to {}", tmp.display(), path.display()))
}

/// The streaming per-tick log.
pub struct TickLog {
    out: BufWriter<File>,
    path: PathBuf,
}

impl TickLog {
    pub fn create(dir: &Path) -> Result<Self> {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create output folder {}", dir.display()))?;
        let path = dir.join("ticks.jsonl");
        let f = File::create(&path).with_context(|| format!("cannot create {}", path.display()))?;
        Ok(Self { out: BufWriter::new(f), path })
    }

    pub fn write(&mut self, rec: &TickRecord) -> Result<()> {
        serde_json::to_writer(&mut self.out, rec)?;
        self.out.write_all(b"\n")?;
        self.out.flush().with_context(|| format!("cannot write {}", self.path.display()))
    }
}

pub fn summary_json(summary: &Summary) -> String {
    let mut s = serde_json::to_string_pretty(summary).expect("summary serialises");
    s.push('\n');
    s
}

pub fn trajectories_csv(trajectories: &[Vec<Cell>]) -> String {
    let mut s = String::from("tick,robot,row,col\n");
    let ticks = trajectories.iter().map(Vec::len).max().unwrap_or(0);
    for t in 0..ticks {
        for (i, traj) in trajectories.iter().enumerate() {
            if let Some(c) = traj.get(t) {
                s.push_str(&format!("{t},{i},{},{}\n", c.row, c.col));
            }
        }
    }
    s
}

/// Writes the final files of a run.
pub fn write_final(
    dir: &Path,
    summary: &Summary,
    field: &Field,
    trajectories: &[Vec<Cell>],
    title: &str,
) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create output folder {}", dir.display()))?;
    write_atomic(&dir.join("summary.json"), summary_json(summary).as_bytes())?;
    write_atomic(&dir.join("trajectories.csv"), trajectories_csv(trajectories).as_bytes())?;
    let png = dir.join("run.png");
    crate::plot::render_run(field, trajectories, title, &png)
        .with_context(|| format!("cannot write {}", png.display()))?;
    Ok(())
}

/// The short metrics table printed at the end of a run.
pub fn table(summary: &Summary) -> String {
    let mut s = String::new();
    let rows = [
        ("discounted reward", format!("{:.4}", summary.discounted_reward)),
        ("  std across robots", format!("{:.4}", summary.discounted_reward_std)),
        ("pair-wise overlap", format!("{:.2} cells", summary.pairwise_overlap)),
        ("overlap percentage", format!("{:.2} %", summary.overlap_percentage)),
        ("coverage", format!("{:.2} %", 100.0 * summary.coverage)),
        ("comm volume", format!("{:.1}", summary.comm_volume)),
        ("robots finished", format!("{} of {}", summary.robots_finished, summary.robots)),
    ];
    for (k, v) in rows {
        s.push_str(&format!("{k:<22} {v}\n"));
    }
    s
}
