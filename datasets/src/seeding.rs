//! Seeded random streams: every random choice of a scene comes from a
//! ChaCha8 stream named by the user's seed, a purpose and an index, so equal
//! seeds give equal scenes whatever the order frames are rendered in.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// What a random stream is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Purpose {
    /// The camera intrinsics of a sequence.
    Intrinsics = 1,
    /// The table texture of a sequence.
    Table = 2,
    /// The targets, clutter, occluders, camera pose and lighting of a frame.
    Scene = 3,
    /// The sample jitter and sensor noise of a frame.
    Sensor = 4,
    /// Where hand-stuck markers really sit on their squares.
    Placement = 5,
    /// A simulated motion-capture stream's noise and dropouts.
    Mocap = 6,
    /// Band-coloured clutter beside the band board.
    BandClutter = 7,
    /// Where a gripper pulls the band, per shape.
    BandPull = 8,
}

/// A uniform draw in `[low, high]` that tolerates an empty range.
pub(crate) fn uniform(rng: &mut ChaCha8Rng, (low, high): (f64, f64)) -> f64 {
    if high > low {
        rng.gen_range(low..=high)
    } else {
        low
    }
}

/// The stream for `purpose` and `index` under `seed`.
pub(crate) fn stream(seed: u64, purpose: Purpose, index: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(((purpose as u64) << 56) | (index & ((1 << 56) - 1)));
    rng
}
