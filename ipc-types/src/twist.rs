//! `hapticd/twist`: the platform's velocity, published by the base controller (SPEC §6).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// The platform's twist in its own frame (REP-103: x forward, y left, z up).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("hapticd::TwistSample")]
pub struct TwistSample {
    /// When the twist was measured (CLOCK_MONOTONIC ns); informative, the daemon
    /// judges staleness by when it received the sample.
    pub stamp_ns: u64,
    /// Forward speed (m/s).
    pub vx_mps: f64,
    /// Leftward speed (m/s).
    pub vy_mps: f64,
    /// Yaw rate, counter-clockwise (rad/s).
    pub wz_radps: f64,
}
