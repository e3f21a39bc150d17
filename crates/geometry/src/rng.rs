//! Seeded random number generation.
//!
//! Every random function of the project takes a `seed: u64` and builds its generator here, so
//! that results are reproducible across runs, machines and thread counts.

use rand::SeedableRng;

/// The project's random generator: ChaCha8, portable and reproducible.
pub type Rng = rand_chacha::ChaCha8Rng;

/// A generator for `seed`.
pub fn seeded(seed: u64) -> Rng {
    Rng::seed_from_u64(seed)
}

/// A generator for the `stream`-th independent stream of `seed` (for parallel chunks: the result
/// does not depend on how work is scheduled across threads).
pub fn stream(seed: u64, stream: u64) -> Rng {
    let mut rng = Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}
