//! The paper's reaction-diffusion test field: a real Gray-Scott simulation, area-averaged down.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use super::Field;

/// Gray-Scott parameters used by [`reaction_diffusion`] (a "mitosis" spot regime).
pub mod gray_scott {
    /// Diffusion rate of U (the substrate).
    pub const DU: f64 = 0.16;
    /// Diffusion rate of V (the activator; its concentration is the field).
    pub const DV: f64 = 0.08;
    /// Feed rate.
    pub const F: f64 = 0.035;
    /// Kill rate.
    pub const K: f64 = 0.065;
    /// Explicit Euler step; stable because 4 * DU * DT < 1.
    pub const DT: f64 = 1.0;
    /// Minimum side of the (square, periodic) simulation grid.
    pub const SIM_SIZE: usize = 100;
    /// Number of Euler steps.
    pub const STEPS: usize = 4000;
    /// Number of seeded square perturbations.
    pub const SEEDS: usize = 12;
    /// Side of each perturbation square, in simulation cells.
    pub const SEED_SIDE: usize = 8;
}

/// A real Gray-Scott simulation, resampled to `h` x `w`.
///
/// Starts from U = 1, V = 0 on a periodic `max(100, h, w)` square grid, with
/// [`gray_scott::SEEDS`] seeded squares set to U = 0.5, V = 0.25 (plus 1% noise), runs
/// [`gray_scott::STEPS`] explicit Euler steps with a 5-point Laplacian and the parameters in
/// [`gray_scott`], then area-averages V to `h` x `w` and normalizes to max 1.
/// Panics if `h` or `w` is 0.
pub fn reaction_diffusion(h: usize, w: usize, seed: u64) -> Field {
    use gray_scott::*;
    assert!(h > 0 && w > 0, "reaction_diffusion: empty shape {h}x{w}");
    let n = SIM_SIZE.max(h).max(w);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut u = vec![1.0; n * n];
    let mut v = vec![0.0; n * n];
    for _ in 0..SEEDS {
        let (r0, c0) = (rng.random_range(0..n), rng.random_range(0..n));
        for dr in 0..SEED_SIDE {
            for dc in 0..SEED_SIDE {
                let i = (r0 + dr) % n * n + (c0 + dc) % n;
                u[i] = 0.5 + 0.01 * rng.random_range(-1.0..1.0);
                v[i] = 0.25 + 0.01 * rng.random_range(-1.0..1.0);
            }
        }
    }
    // Neighbour indices for the periodic boundary, computed once so the inner loop is branch-free.
    let up: Vec<usize> = (0..n).map(|r| (r + n - 1) % n).collect();
    let down: Vec<usize> = (0..n).map(|r| (r + 1) % n).collect();
    let (mut u2, mut v2) = (u.clone(), v.clone());
    for _ in 0..STEPS {
        for r in 0..n {
            let (ru, rr, rd) = (up[r] * n, r * n, down[r] * n);
            for c in 0..n {
                let (cl, cr) = (up[c], down[c]);
                let i = rr + c;
                let (uc, vc) = (u[i], v[i]);
                let lap_u = u[ru + c] + u[rd + c] + u[rr + cl] + u[rr + cr] - 4.0 * uc;
                let lap_v = v[ru + c] + v[rd + c] + v[rr + cl] + v[rr + cr] - 4.0 * vc;
                let uvv = uc * vc * vc;
                u2[i] = uc + DT * (DU * lap_u - uvv + F * (1.0 - uc));
                v2[i] = vc + DT * (DV * lap_v + uvv - (F + K) * vc);
            }
        }
        std::mem::swap(&mut u, &mut u2);
        std::mem::swap(&mut v, &mut v2);
    }
    Field::from_generated(n, n, v).resample(h, w).normalized()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn variance(v: &[f64]) -> f64 {
        let mean = v.iter().sum::<f64>() / v.len() as f64;
        v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64
    }

    #[test]
    fn field_gray_scott_forms_a_pattern() {
        let start = std::time::Instant::now();
        let a = reaction_diffusion(30, 30, 3);
        eprintln!("reaction_diffusion took {:?}", start.elapsed());
        assert!((a.max() - 1.0).abs() < 1e-12 && a.data().iter().all(|&v| v >= 0.0));
        // Measured 0.0749; about 7% margin.
        assert!(variance(a.data()) > 0.07, "variance {}", variance(a.data()));
        // A pattern, not a single blob: many cells well above and well below the mean.
        let high = a.data().iter().filter(|&&v| v > 0.6).count();
        let low = a.data().iter().filter(|&&v| v < 0.3).count();
        assert!(high > 30 && low > 30, "high {high}, low {low}");
        assert_eq!(a, reaction_diffusion(30, 30, 3));
        assert_ne!(a, reaction_diffusion(30, 30, 4));
    }
}
