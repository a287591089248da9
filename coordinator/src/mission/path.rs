//! A robot's plan as a path in metres with a schedule: the raw grid path (straight legs through
//! cell centres, with corners no vehicle with a turning radius can take) and the smoothed one
//! (Dubins paths between the cell centres, docs/MODEL.md "Missions and vehicles"), both as
//! polylines with their arc lengths, and the arc length each waypoint sits at.

use super::dubins::{Dubins, bisector};

/// How much wider than the vehicle's smallest turn the smoothed path turns, so the tracker has
/// curvature in hand to correct its errors.
pub const TURN_MARGIN: f64 = 1.5;

/// A polyline with cumulative arc lengths, and where along it each waypoint is.
#[derive(Debug, Clone)]
pub struct Path {
    pub points: Vec<(f64, f64)>,
    /// `cum[i]`: arc length from the start to `points[i]`.
    pub cum: Vec<f64>,
    /// Arc length of each waypoint (cell centre) of the plan.
    pub at_waypoint: Vec<f64>,
}

impl Path {
    fn from_points(points: Vec<(f64, f64)>, at_waypoint: Vec<f64>) -> Path {
        let mut cum = Vec::with_capacity(points.len());
        let mut s = 0.0;
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                s += dist(points[i - 1], *p);
            }
            cum.push(s);
        }
        Path { points, cum, at_waypoint }
    }

    /// Straight legs through the waypoints.
    pub fn raw(waypoints: &[(f64, f64)]) -> Path {
        let mut at = Vec::with_capacity(waypoints.len());
        let mut s = 0.0;
        for (i, p) in waypoints.iter().enumerate() {
            if i > 0 {
                s += dist(waypoints[i - 1], *p);
            }
            at.push(s);
        }
        Path::from_points(waypoints.to_vec(), at)
    }

    /// Dubins paths of radius `r` through every waypoint, each crossed along the bisector of
    /// its two legs (across the leg where the plan turns back), sampled every `r / 8` metres.
    pub fn smoothed(waypoints: &[(f64, f64)], r: f64) -> Path {
        let n = waypoints.len();
        if n < 2 {
            return Path::raw(waypoints);
        }
        let heading = |k: usize| {
            let (a, b) = (waypoints[k.saturating_sub(1)], waypoints[(k + 1).min(n - 1)]);
            if k == 0 || k == n - 1 { (b.1 - a.1).atan2(b.0 - a.0) } else { bisector(a, waypoints[k], b) }
        };
        let step = r / 8.0;
        let mut points = vec![waypoints[0]];
        let mut at = vec![0.0];
        let mut s = 0.0;
        for k in 1..n {
            let (a, b) = (waypoints[k - 1], waypoints[k]);
            let piece = Dubins::shortest((a.0, a.1, heading(k - 1)), (b.0, b.1, heading(k)), r);
            let len = piece.length();
            let pieces = (len / step).ceil().max(1.0) as usize;
            for i in 1..=pieces {
                let p = piece.at(len * i as f64 / pieces as f64);
                points.push((p.0, p.1));
            }
            // The sampled length, so `at` agrees with `cum` (chords are a hair shorter than arcs).
            for w in points.len() - pieces - 1..points.len() - 1 {
                s += dist(points[w], points[w + 1]);
            }
            at.push(s);
        }
        Path::from_points(points, at)
    }

    pub fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// The index of the segment holding arc length `s` (clamped).
    fn segment(&self, s: f64) -> usize {
        let i = self.cum.partition_point(|&c| c <= s);
        i.saturating_sub(1).min(self.points.len().saturating_sub(2))
    }

    /// The point at arc length `s` (clamped to the path).
    pub fn at(&self, s: f64) -> (f64, f64) {
        if self.points.len() < 2 {
            return self.points.first().copied().unwrap_or((0.0, 0.0));
        }
        let i = self.segment(s);
        let (a, b) = (self.points[i], self.points[i + 1]);
        let l = self.cum[i + 1] - self.cum[i];
        let u = if l > 0.0 { ((s - self.cum[i]) / l).clamp(0.0, 1.0) } else { 0.0 };
        (a.0 + u * (b.0 - a.0), a.1 + u * (b.1 - a.1))
    }

    /// The heading of the path at arc length `s`.
    pub fn heading(&self, s: f64) -> f64 {
        if self.points.len() < 2 {
            return 0.0;
        }
        let i = self.segment(s);
        let (a, b) = (self.points[i], self.points[i + 1]);
        (b.1 - a.1).atan2(b.0 - a.0)
    }

    /// The point of the path between arc lengths `from` and `to` nearest to `p`: (distance, arc
    /// length). Only that stretch is searched, so a path that doubles back is not jumped across.
    pub fn nearest(&self, p: (f64, f64), from: f64, to: f64) -> (f64, f64) {
        if self.points.len() < 2 {
            return (dist(p, self.at(0.0)), 0.0);
        }
        let (lo, hi) = (self.segment(from), self.segment(to));
        let mut best = (f64::INFINITY, from);
        for i in lo..=hi {
            let (a, b) = (self.points[i], self.points[i + 1]);
            let (dx, dy) = (b.0 - a.0, b.1 - a.1);
            let l2 = dx * dx + dy * dy;
            let u = if l2 > 0.0 { (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / l2).clamp(0.0, 1.0) } else { 0.0 };
            let q = (a.0 + u * dx, a.1 + u * dy);
            let d = dist(p, q);
            if d < best.0 {
                best = (d, self.cum[i] + u * (self.cum[i + 1] - self.cum[i]));
            }
        }
        best
    }
}

pub fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    (b.0 - a.0).hypot(b.1 - a.1)
}

#[cfg(test)]
mod tests {
    use super::*;

    const L: [(f64, f64); 4] = [(0.0, 0.0), (250.0, 0.0), (250.0, 250.0), (0.0, 250.0)];

    #[test]
    fn the_smoothed_path_passes_every_waypoint_and_never_turns_tighter_than_its_radius() {
        let r = 15.0;
        let p = Path::smoothed(&L, r);
        for (k, w) in L.iter().enumerate() {
            assert!(dist(p.at(p.at_waypoint[k]), *w) < 1e-6, "waypoint {k}");
        }
        assert!(p.length() > Path::raw(&L).length() && p.length() < Path::raw(&L).length() * 1.1);
        // The turn between two consecutive chords is at most their length over r (plus sampling).
        for i in 1..p.points.len() - 1 {
            let (h0, h1) = (p.heading(p.cum[i - 1]), p.heading(p.cum[i]));
            let turn = (h1 - h0).sin().atan2((h1 - h0).cos()).abs();
            let chord = p.cum[i + 1] - p.cum[i];
            assert!(turn <= chord / r * 1.01 + 1e-9, "at {i}: {turn} over {chord}");
        }
    }

    #[test]
    fn a_path_that_turns_back_loops_and_nearest_keeps_to_its_stretch() {
        let back = [(0.0, 0.0), (250.0, 0.0), (0.0, 0.0)];
        let p = Path::smoothed(&back, 15.0);
        assert!(dist(p.at(p.at_waypoint[1]), (250.0, 0.0)) < 1e-6);
        // Near the start, searched only on the way back, the nearest point is on the way back.
        let (d, s) = p.nearest((10.0, 0.0), p.at_waypoint[1], p.length());
        assert!(s > p.at_waypoint[1] && d < 31.0, "{d} at {s}");
        let raw = Path::raw(&back);
        assert_eq!(raw.nearest((100.0, 3.0), 0.0, 250.0), (3.0, 100.0));
        assert_eq!(raw.at(400.0), (100.0, 0.0));
    }
}
