//! Seeded random streams. Every random draw in MARLAS comes from a stream derived from the run
//! seed and a named purpose, so a run is reproducible whether it is one process or many.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

pub use rand_chacha::ChaCha8Rng as Rng;

/// What a random stream is for. Each purpose (and robot) gets an independent stream.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stream {
    /// The world's sensor noise.
    Sensing,
    /// Random start cells.
    Starts,
    /// One robot's own draws: stochastic policy, random tie-breaks, collision escapes.
    Robot(u16),
    /// Field generation.
    Field,
    /// Training: one rollout of an epoch.
    Rollout { epoch: u32, index: u32 },
    /// Network initialisation.
    Init,
}

impl Stream {
    fn tag(self) -> (u64, u64) {
        match self {
            Stream::Sensing => (1, 0),
            Stream::Starts => (2, 0),
            Stream::Robot(id) => (3, u64::from(id)),
            Stream::Field => (4, 0),
            Stream::Rollout { epoch, index } => (5, (u64::from(epoch) << 32) | u64::from(index)),
            Stream::Init => (6, 0),
        }
    }
}

/// SplitMix64 finaliser: a cheap, well-mixed 64-bit hash.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The stream for `purpose` under run seed `seed`. ChaCha8 is portable: the same seed gives the
/// same numbers on every platform and in every version of this crate.
pub fn stream(seed: u64, purpose: Stream) -> Rng {
    let (kind, id) = purpose.tag();
    let s = mix(mix(mix(seed) ^ kind) ^ id);
    ChaCha8Rng::seed_from_u64(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::Rng as _;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(7, Stream::Robot(1)).random();
        let b: u64 = stream(7, Stream::Robot(1)).random();
        let c: u64 = stream(7, Stream::Robot(2)).random();
        let d: u64 = stream(8, Stream::Robot(1)).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
