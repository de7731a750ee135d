//! Time stamps: `CLOCK_MONOTONIC` in nanoseconds, the one clock of every stamp in
//! hapticd and in its samples (SPEC: "Time stamps are CLOCK_MONOTONIC nanoseconds").

pub use ipc_types::rt::{NS_PER_S, monotonic_ns};

/// Seconds to nanoseconds, saturating; negative or NaN gives 0.
pub fn secs_to_ns(s: f64) -> u64 {
    if s > 0.0 {
        (s * 1e9).min(u64::MAX as f64) as u64
    } else {
        0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seconds_convert() {
        assert_eq!(secs_to_ns(0.3), 300_000_000);
        assert_eq!(secs_to_ns(-1.0), 0);
        assert_eq!(secs_to_ns(f64::NAN), 0);
    }
}
