//! Time stamps: `CLOCK_MONOTONIC` in nanoseconds, the one clock of every stamp in
//! hapticd and in its samples (SPEC: "Time stamps are CLOCK_MONOTONIC nanoseconds").

/// Nanoseconds in a second.
pub const NS_PER_S: u64 = 1_000_000_000;

/// Now, on `CLOCK_MONOTONIC` (ns). A vDSO call: no system call on Linux x86-64.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * NS_PER_S + ts.tv_nsec as u64
}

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
    fn monotonic_never_goes_back() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a && a > 0);
    }

    #[test]
    fn seconds_convert() {
        assert_eq!(secs_to_ns(0.3), 300_000_000);
        assert_eq!(secs_to_ns(-1.0), 0);
        assert_eq!(secs_to_ns(f64::NAN), 0);
    }
}
