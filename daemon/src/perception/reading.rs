//! One range reading of one sensor, with the platform's motion since it was taken.

use nalgebra::Isometry2;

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
