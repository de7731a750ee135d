//! Shared inputs of the hapticd benchmarks: realistic frames of readings, so every
//! benchmark measures the same work.

use hapticd::collision::bearing::Reading;

/// A full ring of twelve readings as the platform sees a cluttered room: a wall ahead
/// and to the left, a post to the front right, open space behind, one sensor seeing
/// nothing (beyond max range).
pub fn cluttered_frame() -> [Reading; 12] {
    let ranges = [2.4, 3.1, 2.8, 1.9, 0.9, 1.2, 1.1, 1.6, 1.4, 0.8, 6.4, 2.2];
    std::array::from_fn(|i| Reading::new(i as u8 + 1, ranges[i], 1_000_000 * i as u64))
}
