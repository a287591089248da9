//! Synthetic reward fields: the paper's mixture-of-Gaussians training map, the c-shape, a
//! time-varying mixture for online adaptation, and `by_name` over all generators (the
//! Gray-Scott one is in `diffusion`).
//!
//! Everything is deterministic given its seed: randomness comes only from
//! `ChaCha8Rng::seed_from_u64(seed)`, which is portable across platforms and releases.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::{Field, reaction_diffusion};

/// Side of the default training map (the paper trains on 30 x 30).
pub const TRAINING_SIZE: usize = 30;
/// Number of Gaussians in the default training map.
pub const TRAINING_COMPONENTS: usize = 6;
/// Seed of the default training map; changing it changes every trained policy.
pub const TRAINING_SEED: u64 = 7;

/// Component std devs are drawn uniformly from this range, as a fraction of the grid side.
const SIGMA_FRACTION: (f64, f64) = (0.06, 0.18);
/// Component weights are drawn uniformly from this range (all positive).
const WEIGHT_RANGE: (f64, f64) = (0.5, 1.5);

/// One Gaussian bump, in cell coordinates (row, col of cell centres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Bump {
    row: f64,
    col: f64,
    sigma_row: f64,
    sigma_col: f64,
    weight: f64,
}

impl Bump {
    fn random(h: usize, w: usize, rng: &mut ChaCha8Rng) -> Bump {
        let s = rng.random_range(SIGMA_FRACTION.0..SIGMA_FRACTION.1);
        Bump {
            row: rng.random_range(0.0..1.0) * (h - 1) as f64,
            col: rng.random_range(0.0..1.0) * (w - 1) as f64,
            // Per-axis scaling keeps the bumps round on square grids (the paper's case) and
            // proportionate on rectangular ones.
            sigma_row: s * h as f64,
            sigma_col: s * w as f64,
            weight: rng.random_range(WEIGHT_RANGE.0..WEIGHT_RANGE.1),
        }
    }

    fn at(&self, r: f64, c: f64, weight: f64) -> f64 {
        let dr = (r - self.row) / self.sigma_row;
        let dc = (c - self.col) / self.sigma_col;
        weight * (-0.5 * (dr * dr + dc * dc)).exp()
    }
}

/// Sums the bumps (with the given weights) over an `h` x `w` grid and normalizes to max 1.
fn render(h: usize, w: usize, bumps: &[Bump], weights: &[f64]) -> Field {
    let mut data = vec![0.0; h * w];
    for (b, &wt) in bumps.iter().zip(weights) {
        for r in 0..h {
            for c in 0..w {
                data[r * w + c] += b.at(r as f64, c as f64, wt);
            }
        }
    }
    Field::from_generated(h, w, data).normalized()
}

/// Sum of `components` Gaussians with means uniform over the grid, std devs between 0.06 and 0.18
/// of the grid side and weights in [0.5, 1.5), normalized to max 1 (all zero if `components` is
/// 0). This is the paper's training field. Panics if `h` or `w` is 0.
pub fn mixture_of_gaussians(h: usize, w: usize, components: usize, seed: u64) -> Field {
    assert!(h > 0 && w > 0, "mixture_of_gaussians: empty shape {h}x{w}");
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let bumps: Vec<Bump> = (0..components).map(|_| Bump::random(h, w, &mut rng)).collect();
    let weights: Vec<f64> = bumps.iter().map(|b| b.weight).collect();
    render(h, w, &bumps, &weights)
}

/// The fixed default training map: `mixture_of_gaussians(30, 30, 6, 7)`.
pub fn training_field() -> Field {
    mixture_of_gaussians(TRAINING_SIZE, TRAINING_SIZE, TRAINING_COMPONENTS, TRAINING_SEED)
}

/// The paper's synthetic "c-shape": a thick C-shaped ridge, opening to the east, low elsewhere.
///
/// In unit coordinates (x east, y south, both in [0, 1]) the ridge's spine is the circle of radius
/// 0.3 about the centre, minus the arc within 45 degrees of due east. The value is a Gaussian of
/// the distance to that spine (sigma 0.07), so the cross-section is smooth and the ends of the C
/// are rounded. Normalized to max 1. Panics if `h` or `w` is 0.
pub fn cshape(h: usize, w: usize) -> Field {
    assert!(h > 0 && w > 0, "cshape: empty shape {h}x{w}");
    const RADIUS: f64 = 0.3;
    const SIGMA: f64 = 0.07;
    const HALF_OPENING: f64 = std::f64::consts::FRAC_PI_4;
    let (end_x, end_y) = (RADIUS * HALF_OPENING.cos(), RADIUS * HALF_OPENING.sin());
    let mut data = Vec::with_capacity(h * w);
    for r in 0..h {
        for c in 0..w {
            let x = (c as f64 + 0.5) / w as f64 - 0.5;
            let y = (r as f64 + 0.5) / h as f64 - 0.5;
            let dist = if y.atan2(x).abs() >= HALF_OPENING {
                ((x * x + y * y).sqrt() - RADIUS).abs()
            } else {
                // Inside the opening the nearest spine point is one of the two arc ends.
                let dx = x - end_x;
                ((dx * dx + (y - end_y).powi(2)).min(dx * dx + (y + end_y).powi(2))).sqrt()
            };
            data.push((-0.5 * (dist / SIGMA).powi(2)).exp());
        }
    }
    Field::from_generated(h, w, data).normalized()
}

/// One component's motion and weight oscillation in a [`TimeVaryingMog`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Mover {
    bump: Bump,
    /// Velocity in cells per tick.
    v_row: f64,
    v_col: f64,
    /// Weight at tick t: `bump.weight * (1 + amp * sin(2 pi t / period + phase))`.
    amp: f64,
    period: f64,
    phase: f64,
}

/// A mixture of Gaussians whose means move at constant seeded velocities (reflecting off the
/// grid edges) and whose weights oscillate slowly: the paper's dynamic field.
///
/// Each mean moves at 0.05 to 0.2 grid sides per 100 ticks (the paper refreshes the prior every
/// 100 ticks); each weight oscillates by 20-50% with a period of 200-800 ticks. `at` is a closed
/// form, so any tick can be evaluated directly and repeatably.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TimeVaryingMog {
    h: usize,
    w: usize,
    movers: Vec<Mover>,
}

impl TimeVaryingMog {
    /// Panics if `h` or `w` is 0.
    pub fn new(h: usize, w: usize, components: usize, seed: u64) -> Self {
        assert!(h > 0 && w > 0, "TimeVaryingMog: empty shape {h}x{w}");
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let side = h.max(w) as f64;
        let movers = (0..components)
            .map(|_| {
                let bump = Bump::random(h, w, &mut rng);
                let speed = rng.random_range(0.0005..0.002) * side;
                let heading = rng.random_range(0.0..std::f64::consts::TAU);
                Mover {
                    bump,
                    v_row: speed * heading.sin(),
                    v_col: speed * heading.cos(),
                    amp: rng.random_range(0.2..0.5),
                    period: rng.random_range(200.0..800.0),
                    phase: rng.random_range(0.0..std::f64::consts::TAU),
                }
            })
            .collect();
        TimeVaryingMog { h, w, movers }
    }

    /// The field at `tick`, normalized to max 1.
    pub fn at(&self, tick: u32) -> Field {
        let t = f64::from(tick);
        let mut bumps = Vec::with_capacity(self.movers.len());
        let mut weights = Vec::with_capacity(self.movers.len());
        for m in &self.movers {
            let mut b = m.bump.clone();
            b.row = reflect(m.bump.row + m.v_row * t, (self.h - 1) as f64);
            b.col = reflect(m.bump.col + m.v_col * t, (self.w - 1) as f64);
            let phase = std::f64::consts::TAU * t / m.period + m.phase;
            weights.push(m.bump.weight * (1.0 + m.amp * phase.sin()));
            bumps.push(b);
        }
        render(self.h, self.w, &bumps, &weights)
    }
}

/// Folds an unbounded coordinate into [0, len] as if it bounced off both ends (a triangle wave).
fn reflect(x: f64, len: f64) -> f64 {
    if len <= 0.0 {
        return 0.0;
    }
    let m = x.rem_euclid(2.0 * len);
    if m > len { 2.0 * len - m } else { m }
}

/// Number of arcs of the named generator "ridges".
pub const RIDGES: usize = 3;

/// A named generator: "mog" (6 components), "cshape" (seed ignored), "diffusion" or "ridges"
/// (3 arcs); also
/// "c-shape", "reaction-diffusion" and "gray-scott". `None` for an unknown name or an empty shape.
pub fn by_name(name: &str, h: usize, w: usize, seed: u64) -> Option<Field> {
    if h == 0 || w == 0 {
        return None;
    }
    match name {
        "mog" => Some(mixture_of_gaussians(h, w, TRAINING_COMPONENTS, seed)),
        "cshape" | "c-shape" => Some(cshape(h, w)),
        "diffusion" | "reaction-diffusion" | "gray-scott" => Some(reaction_diffusion(h, w, seed)),
        "ridges" => Some(super::ridges(h, w, RIDGES, seed)),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::Cell;

    fn check_unit(f: &Field) {
        assert!((f.max() - 1.0).abs() < 1e-12, "max {}", f.max());
        assert!(f.data().iter().all(|&v| v >= 0.0));
    }

    fn variance(f: &Field) -> f64 {
        let n = f.data().len() as f64;
        let mean = f.sum() / n;
        f.data().iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n
    }

    #[test]
    fn field_mog_deterministic_and_seeded() {
        let a = mixture_of_gaussians(30, 30, 6, 1);
        assert_eq!(a, mixture_of_gaussians(30, 30, 6, 1));
        assert_ne!(a, mixture_of_gaussians(30, 30, 6, 2));
        check_unit(&a);
        // Measured 0.0478; about 6% margin.
        assert!(variance(&a) > 0.045, "variance {}", variance(&a));
        let t = training_field();
        assert_eq!((t.h(), t.w()), (30, 30));
        assert_eq!(t, mixture_of_gaussians(30, 30, 6, 7));
        check_unit(&t);
        assert_eq!(mixture_of_gaussians(4, 5, 0, 1), Field::zeros(4, 5));
    }

    #[test]
    fn field_cshape_high_on_arc_low_in_opening() {
        let f = cshape(30, 30);
        check_unit(&f);
        assert_eq!(f, cshape(30, 30));
        let at = |r, c| f.get(Cell::new(r, c));
        // Spine radius 0.3 * 30 = 9 cells from the centre (14.5, 14.5).
        // Measured: 0.9727 on each arc, 0.0067 in the opening, 0.0004 at the centre, 3e-7 in the
        // corner; each bound is within a factor of 4 of its figure.
        assert!(at(15, 5) > 0.97, "west arc {}", at(15, 5));
        assert!(at(5, 15) > 0.97, "north arc {}", at(5, 15));
        assert!(at(24, 15) > 0.97, "south arc {}", at(24, 15));
        assert!(at(15, 24) < 0.01, "east opening {}", at(15, 24));
        assert!(at(15, 15) < 0.001, "centre {}", at(15, 15));
        assert!(at(0, 0) < 1e-6, "corner {}", at(0, 0));
    }

    #[test]
    fn field_time_varying_mog_moves() {
        let m = TimeVaryingMog::new(30, 30, 5, 11);
        let f0 = m.at(0);
        check_unit(&f0);
        assert_eq!(f0, TimeVaryingMog::new(30, 30, 5, 11).at(0));
        assert_ne!(f0, TimeVaryingMog::new(30, 30, 5, 12).at(0));
        let f100 = m.at(100);
        check_unit(&f100);
        let change: f64 = f0.data().iter().zip(f100.data()).map(|(a, b)| (a - b).abs()).sum();
        // Measured 119.8 (summed over 900 cells); about 8% margin.
        assert!(change > 110.0, "field barely changed: {change}");
        // Far in the future the means are still on the grid, so the field is still well defined.
        check_unit(&m.at(1_000_000));
    }

    #[test]
    fn field_reflect_bounces() {
        assert_eq!(reflect(3.0, 10.0), 3.0);
        assert_eq!(reflect(12.0, 10.0), 8.0);
        assert_eq!(reflect(-2.0, 10.0), 2.0);
        assert_eq!(reflect(23.0, 10.0), 3.0);
        assert_eq!(reflect(5.0, 0.0), 0.0);
    }

    #[test]
    fn field_by_name() {
        assert_eq!(by_name("cshape", 10, 12, 0), Some(cshape(10, 12)));
        assert_eq!(by_name("mog", 10, 10, 5), Some(mixture_of_gaussians(10, 10, 6, 5)));
        assert_eq!(by_name("ridges", 10, 10, 5), Some(super::super::ridges(10, 10, RIDGES, 5)));
        assert!(by_name("nope", 10, 10, 0).is_none());
        assert!(by_name("mog", 0, 10, 0).is_none());
    }
}
