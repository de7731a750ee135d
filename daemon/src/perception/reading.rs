//! One range reading of one sensor, with the platform's motion since it was taken.

use nalgebra::Isometry2;

/// A reading within this of `sonar.min_range` is at the sensor's floor (m): a
/// millimetre, far below the inch the firmware's readings come in.
const FLOOR_SLACK_M: f64 = 1e-3;

/// Whether a reading of `range_m` is at the sensor's floor, `min_range`: anything
/// nearer reads the same (MB1000 datasheet: 6 in), so it says "something within
/// `min_range`", touches the platform, and vouches for no free space nearer.
pub fn at_floor(range_m: f64, min_range: f64) -> bool {
    range_m <= min_range + FLOOR_SLACK_M
}

/// One range reading of one sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Sensor number, 1 to 12.
    pub sensor: u8,
    /// Measured range (m).
    pub range_m: f64,
    /// When the reading was taken (CLOCK_MONOTONIC ns).
    pub stamp_ns: u64,
    /// Carries points of the base frame at the reading's time into the current base
    /// frame: the platform's own motion since then (dead reckoning, SPEC §5).
    pub carried: Isometry2<f64>,
}

impl Reading {
    /// A reading taken in the current base frame.
    pub fn new(sensor: u8, range_m: f64, stamp_ns: u64) -> Self {
        Self {
            sensor,
            range_m,
            stamp_ns,
            carried: Isometry2::identity(),
        }
    }
}
