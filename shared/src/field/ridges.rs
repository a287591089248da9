//! Curved ridges: a generated family shaped like survey features that are lines rather than
//! blobs (a reef crest, a front, a channel edge). The paper's c-shape is a field of this kind
//! (one arc of fixed shape); the seeded ones here have other centres, radii, spans and widths, and
//! the validation settings use seeds whose fields are far from it.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::Field;

/// One ridge: a circular arc in unit coordinates (x east, y south) with a Gaussian cross-section.
#[derive(Debug, Clone, PartialEq)]
struct Arc {
    cx: f64,
    cy: f64,
    radius: f64,
    /// Direction of the arc's midpoint from its centre, in radians.
    mid: f64,
    /// Half the angle the arc spans.
    half_span: f64,
    sigma: f64,
    weight: f64,
}

impl Arc {
    fn random(rng: &mut ChaCha8Rng) -> Arc {
        Arc {
            cx: rng.random_range(0.2..0.8),
            cy: rng.random_range(0.2..0.8),
            radius: rng.random_range(0.15..0.4),
            mid: rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
            half_span: rng.random_range(std::f64::consts::FRAC_PI_4..0.75 * std::f64::consts::PI),
            sigma: rng.random_range(0.04..0.09),
            weight: rng.random_range(0.5..1.5),
        }
    }

    /// Distance from (x, y) to the arc: to the circle where the angle is within the span, else to
    /// the nearer end.
    fn distance(&self, x: f64, y: f64) -> f64 {
        let (dx, dy) = (x - self.cx, y - self.cy);
        let angle = dy.atan2(dx) - self.mid;
        // The offset from the midpoint's direction, folded into [-pi, pi].
        let off = (angle + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI;
        if off.abs() <= self.half_span {
            return ((dx * dx + dy * dy).sqrt() - self.radius).abs();
        }
        let end = |a: f64| {
            let (ex, ey) = (self.cx + self.radius * a.cos(), self.cy + self.radius * a.sin());
            ((x - ex).powi(2) + (y - ey).powi(2)).sqrt()
        };
        end(self.mid + self.half_span).min(end(self.mid - self.half_span))
    }
}

/// `count` curved ridges: circular arcs with centres in the middle 60% of the map, radii 0.15-0.4
/// and spans of 90-270 degrees, Gaussian cross-sections of sigma 0.04-0.09 and weights in
/// [0.5, 1.5), summed and normalized to max 1 (all zero if `count` is 0). Lengths are in units of
/// the map's width across and its height down, so on a map that is not square the arcs are
/// stretched into ellipses. Deterministic given `seed`. Panics if `h` or `w` is 0.
pub fn ridges(h: usize, w: usize, count: usize, seed: u64) -> Field {
    assert!(h > 0 && w > 0, "ridges: empty shape {h}x{w}");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let arcs: Vec<Arc> = (0..count).map(|_| Arc::random(&mut rng)).collect();
    let mut data = Vec::with_capacity(h * w);
    for r in 0..h {
        for c in 0..w {
            let x = (c as f64 + 0.5) / w as f64;
            let y = (r as f64 + 0.5) / h as f64;
            data.push(arcs.iter().map(|a| a.weight * (-0.5 * (a.distance(x, y) / a.sigma).powi(2)).exp()).sum());
        }
    }
    Field::from_generated(h, w, data).normalized()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Cell;

    #[test]
    fn an_arc_is_high_on_its_span_and_low_past_its_ends() {
        // A half circle of radius 0.3 about the centre, opening to the east (midpoint due west).
        let a = Arc {
            cx: 0.5,
            cy: 0.5,
            radius: 0.3,
            mid: std::f64::consts::PI,
            half_span: std::f64::consts::FRAC_PI_2,
            sigma: 0.05,
            weight: 1.0,
        };
        assert!(a.distance(0.2, 0.5) < 1e-12, "west, on the spine");
        assert!((a.distance(0.5, 0.2) - 0.0).abs() < 1e-12, "north end, on the spine");
        assert!((a.distance(0.5, 0.5) - 0.3).abs() < 1e-12, "centre");
        // Due east is past both ends (0.5, 0.2) and (0.5, 0.8): sqrt(0.3^2 + 0.3^2) away.
        assert!((a.distance(0.8, 0.5) - 0.18f64.sqrt()).abs() < 1e-12);
        // The angle folds across -pi/pi: just south and north of due west are both on the span.
        assert!(a.distance(0.2, 0.5001) < 1e-3 && a.distance(0.2, 0.4999) < 1e-3);
    }

    #[test]
    fn ridges_are_seeded_normalized_and_line_shaped() {
        let f = ridges(30, 30, 2, 1001);
        assert_eq!(f, ridges(30, 30, 2, 1001));
        assert_ne!(f, ridges(30, 30, 2, 1002));
        assert!((f.max() - 1.0).abs() < 1e-12 && f.data().iter().all(|&v| v >= 0.0));
        // Thin features: most of the map is low, unlike a mixture of broad bumps.
        let low = f.data().iter().filter(|&&v| v < 0.1).count();
        // Measured 608 of 900; about 5% margin.
        assert!(low > 580, "{low} of 900 cells below 0.1");
        assert_eq!(ridges(4, 5, 0, 1), Field::zeros(4, 5));
        assert!(f.get(Cell::new(0, 0)).is_finite());
    }
}
