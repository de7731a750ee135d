//! The delay between attempts to reopen a lost port: doubling from `reopen_min` up
//! to `reopen_max`.

use crate::time::secs_to_ns;
use std::time::Duration;

/// The shortest delay, whatever the config says, so a zero or NaN can never make
/// the reopen loop spin.
const FLOOR: Duration = Duration::from_millis(1);

/// The longest delay, whatever the config says, so a huge `reopen_max` cannot
/// overflow a deadline.
const CEILING: Duration = Duration::from_secs(3600);

/// Exponential backoff: [`Backoff::next_delay`] gives `min`, `2·min`, `4·min`, …,
/// capped at `max`, until [`Backoff::reset`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Backoff {
    min: Duration,
    max: Duration,
    next: Duration,
}

impl Backoff {
    /// A backoff between `min` and `max`; `max` below `min` is raised to `min`, and
    /// both are kept within 1 ms to 1 h.
    pub fn new(min: Duration, max: Duration) -> Self {
        let min = min.clamp(FLOOR, CEILING);
        let max = max.clamp(min, CEILING);
        Self {
            min,
            max,
            next: min,
        }
    }

    /// A backoff from `serial.reopen_min` and `serial.reopen_max` (s).
    pub fn from_secs(min_s: f64, max_s: f64) -> Self {
        Self::new(
            Duration::from_nanos(secs_to_ns(min_s)),
            Duration::from_nanos(secs_to_ns(max_s)),
        )
    }

    /// The delay before the next attempt; each call doubles the one after, up to
    /// the maximum.
    pub fn next_delay(&mut self) -> Duration {
        let delay = self.next;
        self.next = self.next.saturating_mul(2).min(self.max);
        delay
    }

    /// Starts again from the minimum, after a successful open.
    pub fn reset(&mut self) {
        self.next = self.min;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MS: Duration = Duration::from_millis(1);

    #[test]
    fn doubles_up_to_the_cap_and_resets() {
        let mut b = Backoff::new(100 * MS, 1000 * MS);
        let got: Vec<_> = (0..6).map(|_| b.next_delay()).collect();
        assert_eq!(got, [100, 200, 400, 800, 1000, 1000].map(|n| n * MS));
        b.reset();
        assert_eq!(b.next_delay(), 100 * MS);
    }

    #[test]
    fn config_seconds_and_bad_values() {
        let mut b = Backoff::from_secs(0.1, 2.0);
        assert_eq!(b.next_delay(), 100 * MS);
        let mut b = Backoff::from_secs(f64::NAN, -1.0);
        assert_eq!(b.next_delay(), FLOOR);
        assert_eq!(b.next_delay(), FLOOR);
        let mut b = Backoff::from_secs(1e300, f64::INFINITY);
        assert_eq!(b.next_delay(), CEILING);
        assert_eq!(b.next_delay(), CEILING);
        let mut b = Backoff::new(50 * MS, 10 * MS);
        assert_eq!(b.next_delay(), 50 * MS);
        assert_eq!(b.next_delay(), 50 * MS);
    }
}
