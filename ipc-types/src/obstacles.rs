//! `hapticd/obstacles`: every obstacle the daemon sees, with its in-path flag and
//! numbers, published at frame rate (SPEC §7.4, §9). Fixed capacity, no heap types.

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Most obstacles in one sample: one per sensor.
pub const MAX_OBSTACLES: usize = 12;

/// One obstacle, in the base frame at the time of the sample.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hapticd::Obstacle")]
pub struct Obstacle {
    /// Sensor that saw it, 1 to 12.
    pub sensor: u8,
    /// 1 when it is in the path within the horizon, else 0.
    pub in_path: u8,
    /// 1 when it touches or is inside the footprint, else 0.
    pub in_contact: u8,
    /// Padding, always 0.
    pub reserved: u8,
    /// The measured range (m).
    pub range_m: f32,
    /// The point taken as the obstacle, forward (m).
    pub x_m: f32,
    /// The point taken as the obstacle, left (m).
    pub y_m: f32,
    /// Path length to first contact (m), or −1 when it is never reached.
    pub path_length_m: f32,
    /// Time to collision (s), or −1 when it is never reached.
    pub ttc_s: f32,
}

/// Every obstacle of one evaluation.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hapticd::ObstacleSet")]
pub struct ObstacleSet {
    /// Evaluation number.
    pub seq: u64,
    /// When the evaluation was made (CLOCK_MONOTONIC ns).
    pub stamp_ns: u64,
    /// Sequence number of the newest range frame used.
    pub range_seq: u32,
    /// How many entries of `obstacles` are filled.
    pub count: u32,
    /// The obstacles; entries past `count` are zero.
    pub obstacles: [Obstacle; MAX_OBSTACLES],
}

impl ObstacleSet {
    /// The filled entries.
    pub fn as_slice(&self) -> &[Obstacle] {
        &self.obstacles[..(self.count as usize).min(MAX_OBSTACLES)]
    }
}
