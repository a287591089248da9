//! Dubins paths: the shortest path between two poses (point and heading) for a vehicle moving
//! forward with curvature at most `1 / r`. It is one of six words of three segments, each a left
//! turn (L), a right turn (R) or a straight (S): LSL, RSR, LSR, RSL, RLR, LRL (Dubins 1957;
//! the closed forms of Shkel and Lumelsky 2001, in the normalised frame where the start is the
//! origin, the goal is at distance `d = D / r` on the x axis, and headings are `alpha`, `beta`).

use std::f64::consts::{PI, TAU};

/// A pose: position (metres) and heading (radians, counter-clockwise from east).
pub type Pose = (f64, f64, f64);

#[derive(Debug, Clone, Copy, PartialEq)]
enum Seg {
    L,
    S,
    R,
}

/// One Dubins path: its start, radius, word and the three segment lengths in units of `r`.
#[derive(Debug, Clone, Copy)]
pub struct Dubins {
    start: Pose,
    r: f64,
    word: [Seg; 3],
    len: [f64; 3],
}

/// Rounding slack of the closed forms: a word whose discriminant is zero (a path that is one
/// turn, or touches a circle) must not be lost to a last-bit error.
const EPS: f64 = 1e-9;

fn mod2pi(a: f64) -> f64 {
    a.rem_euclid(TAU)
}

/// The segment lengths of `word` between normalised headings, when that word exists.
fn word_lengths(word: [Seg; 3], d: f64, alpha: f64, beta: f64) -> Option<[f64; 3]> {
    use Seg::*;
    let (sa, sb, ca, cb) = (alpha.sin(), beta.sin(), alpha.cos(), beta.cos());
    let cab = (alpha - beta).cos();
    match word {
        [L, S, L] => {
            let p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sa - sb);
            let t = (cb - ca).atan2(d + sa - sb);
            (p2 >= -EPS).then(|| [mod2pi(t - alpha), p2.max(0.0).sqrt(), mod2pi(beta - t)])
        }
        [R, S, R] => {
            let p2 = 2.0 + d * d - 2.0 * cab + 2.0 * d * (sb - sa);
            let t = (ca - cb).atan2(d - sa + sb);
            (p2 >= -EPS).then(|| [mod2pi(alpha - t), p2.max(0.0).sqrt(), mod2pi(t - beta)])
        }
        [L, S, R] => {
            let p2 = -2.0 + d * d + 2.0 * cab + 2.0 * d * (sa + sb);
            (p2 >= -EPS).then(|| {
                let p = p2.max(0.0).sqrt();
                let t = (-ca - cb).atan2(d + sa + sb) - (-2.0f64).atan2(p);
                [mod2pi(t - alpha), p, mod2pi(t - beta)]
            })
        }
        [R, S, L] => {
            let p2 = -2.0 + d * d + 2.0 * cab - 2.0 * d * (sa + sb);
            (p2 >= -EPS).then(|| {
                let p = p2.max(0.0).sqrt();
                let t = (ca + cb).atan2(d - sa - sb) - 2.0f64.atan2(p);
                [mod2pi(alpha - t), p, mod2pi(beta - t)]
            })
        }
        [R, L, R] => {
            let c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sa - sb)) / 8.0;
            (c.abs() <= 1.0 + EPS).then(|| {
                let phi = (ca - cb).atan2(d - sa + sb);
                let p = mod2pi(TAU - c.clamp(-1.0, 1.0).acos());
                let t = mod2pi(alpha - phi + mod2pi(p / 2.0));
                [t, p, mod2pi(alpha - beta - t + p)]
            })
        }
        [L, R, L] => {
            let c = (6.0 - d * d + 2.0 * cab + 2.0 * d * (sb - sa)) / 8.0;
            (c.abs() <= 1.0 + EPS).then(|| {
                let phi = (ca - cb).atan2(d + sa - sb);
                let p = mod2pi(TAU - c.clamp(-1.0, 1.0).acos());
                let t = mod2pi(-alpha - phi + p / 2.0);
                [t, p, mod2pi(beta - alpha - t + p)]
            })
        }
        _ => None,
    }
}

impl Dubins {
    /// The shortest path from `a` to `b` with turning radius `r` (> 0).
    pub fn shortest(a: Pose, b: Pose, r: f64) -> Dubins {
        use Seg::*;
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let d = dx.hypot(dy) / r;
        let phi = if d > 0.0 { dy.atan2(dx) } else { 0.0 };
        let (alpha, beta) = (mod2pi(a.2 - phi), mod2pi(b.2 - phi));
        let words = [[L, S, L], [R, S, R], [L, S, R], [R, S, L], [R, L, R], [L, R, L]];
        let mut best: Option<([Seg; 3], [f64; 3])> = None;
        for w in words {
            if let Some(len) = word_lengths(w, d, alpha, beta) {
                let total: f64 = len.iter().sum();
                if best.is_none_or(|(_, l)| total < l.iter().sum::<f64>()) {
                    best = Some((w, len));
                }
            }
        }
        // LSL or RSR always exists (their discriminant is a sum of squares), so best is set.
        let (word, len) = best.unwrap_or(([S, S, S], [d, 0.0, 0.0]));
        Dubins { start: a, r, word, len }
    }

    /// The length in metres.
    pub fn length(&self) -> f64 {
        self.len.iter().sum::<f64>() * self.r
    }

    /// The pose at arc length `s` metres from the start (clamped to the path).
    pub fn at(&self, s: f64) -> Pose {
        let mut left = (s / self.r).clamp(0.0, self.len.iter().sum());
        let (mut x, mut y, mut th) = (0.0, 0.0, self.start.2);
        for (seg, &l) in self.word.iter().zip(&self.len) {
            let u = left.min(l);
            match seg {
                Seg::L => {
                    x += (th + u).sin() - th.sin();
                    y += -(th + u).cos() + th.cos();
                    th += u;
                }
                Seg::R => {
                    x += -(th - u).sin() + th.sin();
                    y += (th - u).cos() - th.cos();
                    th -= u;
                }
                Seg::S => {
                    x += th.cos() * u;
                    y += th.sin() * u;
                }
            }
            left -= u;
        }
        (self.start.0 + x * self.r, self.start.1 + y * self.r, th)
    }
}

/// The heading a path through `prev -> here -> next` has at `here`: the bisector of the two
/// legs, or across the leg when the path turns back (`PI / 2` to the left).
pub fn bisector(prev: (f64, f64), here: (f64, f64), next: (f64, f64)) -> f64 {
    let unit = |a: (f64, f64), b: (f64, f64)| {
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        let n = dx.hypot(dy).max(f64::MIN_POSITIVE);
        (dx / n, dy / n)
    };
    let (i, o) = (unit(prev, here), unit(here, next));
    let (sx, sy) = (i.0 + o.0, i.1 + o.1);
    if sx.hypot(sy) < 1e-9 { i.1.atan2(i.0) + PI / 2.0 } else { sy.atan2(sx) }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: Pose, b: Pose) -> bool {
        let dth = (a.2 - b.2).sin().abs() + ((a.2 - b.2).cos() - 1.0).abs();
        (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6 && dth < 1e-6
    }

    /// Every path ends at its goal pose, is never shorter than the straight line, and is the
    /// straight line when the goal lies ahead with the same heading.
    #[test]
    fn paths_reach_their_goal_poses() {
        let mut checked = 0;
        for i in 0..12 {
            for j in 0..12 {
                for (gx, gy) in [(250.0, 0.0), (250.0, 250.0), (0.0, -250.0), (15.0, 3.0), (-250.0, 250.0)] {
                    let a = (10.0, -5.0, f64::from(i) * TAU / 12.0);
                    let b = (10.0 + gx, -5.0 + gy, f64::from(j) * TAU / 12.0);
                    let p = Dubins::shortest(a, b, 15.0);
                    assert!(close(p.at(0.0), a), "{a:?}");
                    assert!(close(p.at(p.length()), b), "{a:?} -> {b:?}: {:?} {:?}", p.at(p.length()), p.word);
                    assert!(p.length() >= f64::hypot(gx, gy) - 1e-9);
                    checked += 1;
                }
            }
        }
        assert_eq!(checked, 720);
        let straight = Dubins::shortest((0.0, 0.0, 0.3), (250.0 * 0.3f64.cos(), 250.0 * 0.3f64.sin(), 0.3), 10.0);
        assert!((straight.length() - 250.0).abs() < 1e-9);
    }

    #[test]
    fn a_quarter_circle_is_a_left_turn_of_its_radius() {
        // From the origin heading east to (r, r) heading north: a quarter circle, length pi r / 2.
        let p = Dubins::shortest((0.0, 0.0, 0.0), (10.0, 10.0, PI / 2.0), 10.0);
        assert!((p.length() - PI * 5.0).abs() < 1e-9, "{}", p.length());
        let mid = p.at(p.length() / 2.0);
        assert!((mid.0.hypot(mid.1 - 10.0) - 10.0).abs() < 1e-9, "on the circle about (0, r)");
    }

    #[test]
    fn bisectors_halve_turns_and_cross_reversals() {
        let h = bisector((0.0, 0.0), (1.0, 0.0), (1.0, 1.0));
        assert!((h - PI / 4.0).abs() < 1e-12);
        let back = bisector((0.0, 0.0), (1.0, 0.0), (0.0, 0.0));
        assert!((back - PI / 2.0).abs() < 1e-12);
        assert!(bisector((0.0, 0.0), (1.0, 0.0), (2.0, 0.0)).abs() < 1e-12);
    }
}
