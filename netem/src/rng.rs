//! Seeding: one user seed gives each impairment its own independent ChaCha8 stream.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Which impairment a stream feeds. Each has its own stream so that changing one impairment
/// leaves the draws of the others unchanged (common random numbers across a sweep).
#[derive(Debug, Clone, Copy)]
pub(crate) enum Stream {
    Jitter = 0,
    Loss = 1,
    Duplicate = 2,
    Reorder = 3,
}

/// The ChaCha8 generator for `stream` under `seed`.
pub(crate) fn stream_rng(seed: u64, stream: Stream) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream as u64);
    rng
}

/// An independent-looking seed for sub-model `index` of `seed` (SplitMix64 finaliser).
pub fn derive_seed(seed: u64, index: u64) -> u64 {
    let mut z = seed.wrapping_add(index.wrapping_add(1).wrapping_mul(0x9E37_79B9_7F4A_7C15));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
