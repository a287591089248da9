//! A simulated vehicle tracking each robot's plan, and `tracking.csv`: per robot, for the
//! smoothed and the raw grid path, how far the executed path strays (cross-track error), how
//! far it falls behind the schedule (lag), and how many of the planned cells it passes through.
//!
//! The tracker (docs/MODEL.md, "Missions and vehicles"): pure pursuit with a lookahead of one
//! turning radius `R` aims at the point `R` metres ahead of the vehicle's own progress along the
//! path, and turns with the curvature that reaches it (`2 sin(alpha) / distance`), clipped to
//! `1 / R`. Speed follows the schedule: waypoint k is due at `tick_k * tick_period`, and between
//! waypoints the due arc length grows linearly; the vehicle runs at top speed while behind it and
//! at the leg's scheduled speed otherwise. Steps of `R / (16 * speed)` seconds (under 1/16 of
//! the lookahead); the vehicle stops when it reaches the end or 10 minutes after it could have.

use std::collections::BTreeSet;
use std::f64::consts::{PI, TAU};
use std::path::Path as FsPath;

use anyhow::Result;
use marlas_shared::{Cell, Grid};

use super::path::{Path, TURN_MARGIN, dist};
use super::{Frame, Missions, Vehicle};
use crate::csv_rows::Fixed;

/// Which path the vehicle tracked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind {
    Smoothed,
    Raw,
}

impl Kind {
    pub fn name(self) -> &'static str {
        match self {
            Kind::Smoothed => "smoothed",
            Kind::Raw => "raw",
        }
    }
}

/// One vehicle run along one path.
#[derive(Clone)]
pub struct Track {
    pub robot: usize,
    pub kind: Kind,
    /// Distinct cells of the plan, and how many of them the executed path passed through.
    pub planned_cells: usize,
    pub cells_passed: usize,
    pub cross_track_mean: f64,
    pub cross_track_max: f64,
    /// Seconds behind the schedule: the most at any waypoint, and at the last.
    pub lag_max: f64,
    pub lag_end: f64,
    /// Length of the path tracked, metres.
    pub length: f64,
    /// The executed path in metres, thinned to points at least a fortieth of a cell apart.
    pub executed: Vec<(f64, f64)>,
}

impl std::fmt::Debug for Track {
    /// The figures, without the executed path's points.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "robot {} {}: {}/{} cells, cross-track {:.2}/{:.2} m, lag {:.1}/{:.1} s, {:.1} m",
            self.robot,
            self.kind.name(),
            self.cells_passed,
            self.planned_cells,
            self.cross_track_mean,
            self.cross_track_max,
            self.lag_max,
            self.lag_end,
            self.length
        )
    }
}

/// When each waypoint is due: `tick * period`.
fn due(ticks: &[usize], period: f64) -> Vec<f64> {
    ticks.iter().map(|&t| t as f64 * period).collect()
}

/// The due arc length at time `t`, and the scheduled speed of the leg `t` is in.
fn schedule(path: &Path, due: &[f64], t: f64) -> (f64, f64) {
    let k = due.partition_point(|&d| d <= t);
    if k == 0 {
        return (0.0, 0.0);
    }
    if k >= due.len() {
        return (path.length(), 0.0);
    }
    let (t0, t1) = (due[k - 1], due[k]);
    let (s0, s1) = (path.at_waypoint[k - 1], path.at_waypoint[k]);
    let v = (s1 - s0) / (t1 - t0).max(f64::MIN_POSITIVE);
    (s0 + v * (t - t0), v)
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

/// The simulation's running sums.
struct Sums {
    cross_sum: f64,
    cross_max: f64,
    steps: u64,
    passed: BTreeSet<Cell>,
    reached: Vec<f64>,
    executed: Vec<(f64, f64)>,
}

/// Drives the vehicle along `path` on schedule `due` (see the module doc).
fn drive(path: &Path, due: &[f64], v: &Vehicle, frame: &Frame, grid: Grid) -> Sums {
    let look = v.turn_radius;
    let dt = look / (16.0 * v.speed);
    let end = path.length();
    let limit = due.last().copied().unwrap_or(0.0) + end / v.speed + 600.0;
    let thin = frame.longest_move() / 40.0;
    let (mut pos, mut heading, mut s, mut t) = (path.at(0.0), path.heading(0.0), 0.0, 0.0);
    let mut sums = Sums {
        cross_sum: 0.0,
        cross_max: 0.0,
        steps: 0,
        passed: BTreeSet::new(),
        reached: vec![f64::NAN; due.len()],
        executed: vec![pos],
    };
    let tol = v.speed * dt;
    let mut next = 0;
    loop {
        // Progress only advances: where a raw path turns back onto itself, the leg behind
        // must not be taken for the one ahead.
        let (d, at) = path.nearest(pos, s, s + 2.0 * look + 4.0 * tol);
        s = s.max(at);
        sums.cross_sum += d;
        sums.cross_max = sums.cross_max.max(d);
        sums.steps += 1;
        if let Some(c) = frame.cell(pos.0, pos.1, grid) {
            sums.passed.insert(c);
        }
        while next < due.len() && s >= path.at_waypoint[next] - tol {
            sums.reached[next] = t;
            next += 1;
        }
        if s >= end - tol || t > limit {
            break;
        }
        let target = path.at(s + look);
        let gap = dist(pos, target).max(tol);
        let alpha = wrap((target.1 - pos.1).atan2(target.0 - pos.0) - heading);
        // A target behind (a plan that turns back) gets the tightest turn towards it: pure
        // pursuit's own curvature would vanish as the target comes straight behind.
        let curvature = if alpha.cos() < 0.0 {
            alpha.signum() / look
        } else {
            (2.0 * alpha.sin() / gap).clamp(-1.0 / look, 1.0 / look)
        };
        let (due_s, leg_speed) = schedule(path, due, t);
        let speed = if s < due_s { v.speed } else { leg_speed.min(v.speed) };
        heading += speed * curvature * dt;
        pos = (pos.0 + speed * heading.cos() * dt, pos.1 + speed * heading.sin() * dt);
        t += dt;
        if dist(*sums.executed.last().unwrap_or(&pos), pos) >= thin {
            sums.executed.push(pos);
        }
    }
    sums.executed.push(pos);
    sums
}

/// One robot's plan tracked along one kind of path.
pub fn track(robot: usize, trajectory: &[Cell], m: &Missions, v: &Vehicle, kind: Kind, grid: Grid) -> Track {
    let points = crate::geo::waypoints(trajectory);
    let centres: Vec<(f64, f64)> = points.iter().map(|&(_, c)| m.frame.centre(c)).collect();
    let ticks: Vec<usize> = points.iter().map(|&(t, _)| t).collect();
    let path = match kind {
        Kind::Smoothed => Path::smoothed(&centres, v.turn_radius * TURN_MARGIN),
        Kind::Raw => Path::raw(&centres),
    };
    let due = due(&ticks, m.tick_period);
    let sums = drive(&path, &due, v, &m.frame, grid);
    let planned: BTreeSet<Cell> = points.iter().map(|&(_, c)| c).collect();
    let lags: Vec<f64> = sums
        .reached
        .iter()
        .zip(&due)
        .map(|(&r, &d)| if r.is_nan() { f64::INFINITY } else { (r - d).max(0.0) })
        .collect();
    Track {
        robot,
        kind,
        planned_cells: planned.len(),
        cells_passed: planned.intersection(&sums.passed).count(),
        cross_track_mean: sums.cross_sum / sums.steps.max(1) as f64,
        cross_track_max: sums.cross_max,
        lag_max: lags.iter().copied().fold(0.0, f64::max),
        lag_end: lags.last().copied().unwrap_or(0.0),
        length: path.length(),
        executed: sums.executed,
    }
}

/// Every robot, smoothed then raw.
pub fn track_all(trajectories: &[Vec<Cell>], m: &Missions, v: &Vehicle, grid: Grid) -> Vec<Track> {
    let mut out = Vec::new();
    for (robot, traj) in trajectories.iter().enumerate() {
        for kind in [Kind::Smoothed, Kind::Raw] {
            out.push(track(robot, traj, m, v, kind, grid));
        }
    }
    out
}

/// One line of `tracking.csv`.
#[derive(Debug, Default, serde::Serialize)]
pub struct TrackRow {
    pub robot: usize,
    pub path: &'static str,
    pub planned_cells: usize,
    pub cells_passed: usize,
    pub cell_fraction: Fixed,
    pub cross_track_mean_m: Fixed,
    pub cross_track_max_m: Fixed,
    pub lag_max_s: Fixed,
    pub lag_end_s: Fixed,
    pub length_m: Fixed,
}

pub fn rows(tracks: &[Track]) -> Vec<TrackRow> {
    tracks
        .iter()
        .map(|t| TrackRow {
            robot: t.robot,
            path: t.kind.name(),
            planned_cells: t.planned_cells,
            cells_passed: t.cells_passed,
            cell_fraction: Fixed(t.cells_passed as f64 / t.planned_cells.max(1) as f64, 4),
            cross_track_mean_m: Fixed(t.cross_track_mean, 2),
            cross_track_max_m: Fixed(t.cross_track_max, 2),
            lag_max_s: Fixed(t.lag_max, 1),
            lag_end_s: Fixed(t.lag_end, 1),
            length_m: Fixed(t.length, 1),
        })
        .collect()
}

/// Writes `tracking.csv`.
pub fn write(dir: &FsPath, tracks: &[Track]) -> Result<()> {
    crate::csv_rows::write(&dir.join("tracking.csv"), rows(tracks))
}

#[cfg(test)]
#[path = "track_tests.rs"]
mod tests;
