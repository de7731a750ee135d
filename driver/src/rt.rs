//! Real-time helpers of the driver's loop: the daemon's own, written once in
//! [`ipc_types::rt`] (the one crate of this workspace a driver links), plus the
//! driver's seconds-to-nanoseconds of its validated config.

pub use ipc_types::rt::*;

/// Seconds as nanoseconds (a validated, finite, non-negative value).
pub fn secs_to_ns(s: f64) -> u64 {
    (s * 1e9).round() as u64
}
