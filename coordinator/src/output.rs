//! A run's output folder: `summary.json`, `ticks.jsonl` (flushed every tick, so a crash loses at
//! most the tick in flight), `trajectories.csv` (tick, robot, row, col) and `run.png`. Whole files
//! are written to a temporary name and renamed, so a reader never sees half a file.
//!
//! One run writes a folder at a time ([`OutputDir`]): it holds a lock on `<out>/.marlas.lock`
//! (a second run on the same folder fails at once), removes the previous run's outputs before it
//! writes anything, and marks itself unfinished in `runtime.json` until it ends. A failed run
//! leaves `runtime.json` saying why and its partial `ticks.jsonl`, never results of its own or of
//! an earlier run. A new output file is one more write into the folder [`write_final`] is given;
//! the folder keeps track of it by itself (`<out>/.outputs` lists the last run's files).

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use crate::Summary;
use crate::world::TickRecord;
use anyhow::{Context, Result, bail};
use marlas_shared::field::Field;
use marlas_shared::{Cell, write_atomic};

/// Creates `path` as a new file: fails if anything is there, a symbolic link included.
pub fn create_new(path: &Path) -> std::io::Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    std::fs::OpenOptions::new().write(true).create_new(true).custom_flags(libc::O_NOFOLLOW).open(path)
}

/// Opens (or creates) `path` for writing without following a symbolic link there and without
/// blocking on a FIFO; refuses anything but a regular file.
fn open_plain(path: &Path) -> Result<File> {
    use std::os::unix::fs::OpenOptionsExt;
    let f = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path);
    let f = match f {
        Err(e) if e.raw_os_error() == Some(libc::ELOOP) => bail!(
            "{} is a symbolic link: a run never writes through links; remove it or choose another --out",
            path.display()
        ),
        // A FIFO without a reader (O_NONBLOCK), or a folder.
        Err(e) if matches!(e.raw_os_error(), Some(libc::ENXIO | libc::EISDIR)) => {
            bail!("{} is not a regular file; remove it or choose another --out", path.display())
        }
        r => r.with_context(|| format!("cannot create {}", path.display()))?,
    };
    if !f.metadata().with_context(|| format!("cannot read {}", path.display()))?.is_file() {
        bail!("{} is not a regular file; remove it or choose another --out", path.display());
    }
    Ok(f)
}

/// Refuses a folder that is, or holds, a symbolic link: a run writes only plain files of its
/// own, so a link planted where a run's file goes (`ticks.jsonl` pointing at someone's file in a
/// shared temporary folder) is never written through. Nothing is refused for a folder that does
/// not exist yet.
pub fn check_no_links(dir: &Path) -> Result<()> {
    match std::fs::symlink_metadata(dir) {
        Ok(m) if m.file_type().is_symlink() => bail!(
            "output folder {} is a symbolic link: a run never writes through links; give the folder it points to",
            dir.display()
        ),
        Ok(m) if !m.is_dir() => bail!("output folder {} is not a folder", dir.display()),
        Ok(_) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(()),
        Err(e) => return Err(e).with_context(|| format!("cannot read output folder {}", dir.display())),
    }
    let entries = std::fs::read_dir(dir).with_context(|| format!("cannot list {}", dir.display()))?;
    for e in entries {
        let e = e.with_context(|| format!("cannot list {}", dir.display()))?;
        if e.file_type().with_context(|| format!("cannot read {}", e.path().display()))?.is_symlink() {
            bail!(
                "output folder {} holds a symbolic link, {}: a run never writes through links; remove it or \
                 choose another --out",
                dir.display(),
                e.file_name().to_string_lossy()
            );
        }
    }
    Ok(())
}

const LOCK: &str = ".marlas.lock";
const MANIFEST: &str = ".outputs";
/// What a failed run keeps: how far it got, and why it stopped.
const KEPT_ON_FAILURE: [&str; 2] = ["ticks.jsonl", "runtime.json"];
/// The outputs of runs from before the manifest existed.
const LEGACY: [&str; 5] = ["summary.json", "ticks.jsonl", "trajectories.csv", "run.png", "runtime.json"];
const UNFINISHED: &str = "the run has not finished: it is running, or it was killed before it could say why";

/// An output folder held by one run: see the module documentation.
#[derive(Debug)]
pub struct OutputDir {
    dir: PathBuf,
    /// The names in the folder that are not this run's (the user's own files).
    before: Vec<String>,
    _lock: File,
}

/// Whether another run holds `dir` (for launchers that check before starting processes).
/// Also refuses a folder that holds symbolic links ([`check_no_links`]).
pub fn check_free(dir: &Path) -> Result<()> {
    check_no_links(dir)?;
    if std::fs::symlink_metadata(dir.join(LOCK)).is_ok() {
        lock(&open_plain(&dir.join(LOCK))?, dir)?;
    }
    Ok(())
}

fn lock(f: &File, dir: &Path) -> Result<()> {
    match f.try_lock() {
        Ok(()) => Ok(()),
        Err(std::fs::TryLockError::WouldBlock) => {
            let pid = read_plain(&dir.join(LOCK)).unwrap_or_default();
            bail!(
                "output folder {} is in use by another run (process {}); wait for it to end or choose another --out",
                dir.display(),
                pid.trim()
            )
        }
        Err(std::fs::TryLockError::Error(e)) => {
            Err(e).with_context(|| format!("cannot lock {}", dir.join(LOCK).display()))
        }
    }
}

impl OutputDir {
    /// Takes the folder for this run: creates it, locks it (failing at once if another run
    /// holds it), removes the previous run's outputs and marks the run as not finished.
    pub fn open(dir: &Path) -> Result<Self> {
        check_no_links(dir)?;
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create output folder {}", dir.display()))?;
        check_no_links(dir)?;
        let path = dir.join(LOCK);
        let mut f = open_plain(&path)?;
        lock(&f, dir)?;
        f.set_len(0)
            .and_then(|()| writeln!(f, "{}", std::process::id()))
            .with_context(|| format!("cannot write {}", path.display()))?;
        let previous = match read_plain(&dir.join(MANIFEST)) {
            Ok(text) => text.lines().map(str::to_string).collect(),
            Err(_) => LEGACY.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        };
        for name in previous.iter().filter(|n| plain(n)) {
            remove(&dir.join(name))?;
        }
        remove(&dir.join(MANIFEST))?;
        let mut out = Self { dir: dir.to_path_buf(), before: Vec::new(), _lock: f };
        out.before = out.names()?;
        write_atomic(&out.dir.join("runtime.json"), status_json(UNFINISHED).as_bytes())?;
        Ok(out)
    }

    /// The folder the run writes into.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// The run succeeded: records its files (a `runtime.json` it did not write goes).
    pub fn commit(self) -> Result<()> {
        if self.unfinished_marker() {
            remove(&self.dir.join("runtime.json"))?;
        }
        let ours = self.ours()?;
        self.record(&ours)
    }

    /// The run failed: removes its results but its partial `ticks.jsonl`, and leaves
    /// `runtime.json` (the one the run wrote, or a short one saying `reason`).
    pub fn fail(self, reason: &str) -> Result<()> {
        if self.unfinished_marker() {
            write_atomic(&self.dir.join("runtime.json"), status_json(reason).as_bytes())?;
        }
        let mut kept = Vec::new();
        for name in self.ours()? {
            if KEPT_ON_FAILURE.contains(&name.as_str()) {
                kept.push(name);
            } else {
                remove(&self.dir.join(&name))?;
            }
        }
        self.record(&kept)
    }

    /// Whether `runtime.json` is not one the run wrote: still the "not finished" marker, or not
    /// a plain file (gone, or a link planted during the run).
    fn unfinished_marker(&self) -> bool {
        read_plain(&self.dir.join("runtime.json")).ok().is_none_or(|b| b == status_json(UNFINISHED))
    }

    fn names(&self) -> Result<Vec<String>> {
        let entries = std::fs::read_dir(&self.dir).with_context(|| format!("cannot list {}", self.dir.display()))?;
        let mut names = Vec::new();
        for e in entries {
            let name = e.with_context(|| format!("cannot list {}", self.dir.display()))?.file_name();
            names.push(name.to_string_lossy().into_owned());
        }
        names.retain(|n| plain(n) && !n.ends_with(".tmp"));
        names.sort();
        Ok(names)
    }

    /// The files this run wrote: whatever is new since it opened the folder.
    fn ours(&self) -> Result<Vec<String>> {
        Ok(self.names()?.into_iter().filter(|n| !self.before.contains(n)).collect())
    }

    fn record(self, names: &[String]) -> Result<()> {
        let manifest: String = names.iter().map(|n| format!("{n}\n")).collect();
        Ok(write_atomic(&self.dir.join(MANIFEST), manifest.as_bytes())?)
    }
}

/// A name the folder may hold as an output: no path separators, not one of its own dot-files.
fn plain(name: &str) -> bool {
    !name.is_empty() && !name.starts_with('.') && !name.contains(['/', '\\'])
}

/// Reads a file the run wrote, never through a symbolic link.
fn read_plain(path: &Path) -> std::io::Result<String> {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    let mut f = std::fs::OpenOptions::new().read(true).custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK).open(path)?;
    if !f.metadata()?.is_file() {
        return Err(std::io::Error::other("not a regular file"));
    }
    let mut s = String::new();
    f.read_to_string(&mut s)?;
    Ok(s)
}

fn remove(path: &Path) -> Result<()> {
    match std::fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(e).with_context(|| format!("cannot remove the old output {}", path.display()))
        }
        _ => Ok(()),
    }
}

/// The `runtime.json` of a run that did not complete (the coordinator writes a fuller one).
fn status_json(reason: &str) -> String {
    serde_json::to_string_pretty(&serde_json::json!({ "completed": false, "aborted": reason })).expect("json") + "\n"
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
        remove(&path)?;
        let f = create_new(&path).with_context(|| format!("cannot create {}", path.display()))?;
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

/// One line of `trajectories.csv`: where robot `robot` is at tick `tick`.
#[derive(Debug, Default, serde::Serialize)]
pub struct TrajectoryRow {
    pub tick: usize,
    pub robot: usize,
    pub row: u16,
    pub col: u16,
}

/// The rows of `trajectories.csv`, tick by tick and robot by robot.
pub fn trajectory_rows(trajectories: &[Vec<Cell>]) -> impl Iterator<Item = TrajectoryRow> + '_ {
    let ticks = trajectories.iter().map(Vec::len).max().unwrap_or(0);
    (0..ticks).flat_map(move |tick| {
        trajectories.iter().enumerate().filter_map(move |(robot, traj)| {
            traj.get(tick).map(|c| TrajectoryRow { tick, robot, row: c.row, col: c.col })
        })
    })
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
    crate::csv_rows::write(&dir.join("trajectories.csv"), trajectory_rows(trajectories))?;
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

/// A progress line on standard error for long runs: nothing during the first 10 s, then at
/// most one line every 10 s with the tick, the elapsed time and an estimate of the time left.
pub struct Progress {
    label: &'static str,
    horizon: u32,
    start: std::time::Instant,
    next: std::time::Duration,
}

impl Progress {
    const EVERY: std::time::Duration = std::time::Duration::from_secs(10);

    pub fn new(label: &'static str, horizon: u32) -> Self {
        Self { label, horizon, start: std::time::Instant::now(), next: Self::EVERY }
    }

    /// `done` ticks of the horizon are done; prints when a line is due.
    pub fn tick(&mut self, done: u32) {
        let elapsed = self.start.elapsed();
        if elapsed < self.next || done == 0 {
            return;
        }
        self.next = elapsed + Self::EVERY;
        eprintln!("{}", self.line(done, elapsed.as_secs_f64()));
    }

    fn line(&self, done: u32, secs: f64) -> String {
        let left = secs / f64::from(done) * f64::from(self.horizon.saturating_sub(done));
        let pct = 100.0 * f64::from(done) / f64::from(self.horizon.max(1));
        format!(
            "{}: tick {done}/{} ({pct:.1} %), {} elapsed, about {} left",
            self.label,
            self.horizon,
            clock(secs),
            clock(left)
        )
    }
}

fn clock(secs: f64) -> String {
    let s = secs.round() as u64;
    match s {
        0..60 => format!("{s} s"),
        60..3600 => format!("{} min {} s", s / 60, s % 60),
        _ => format!("{} h {} min", s / 3600, s % 3600 / 60),
    }
}

#[cfg(test)]
#[path = "output_tests.rs"]
mod tests;
