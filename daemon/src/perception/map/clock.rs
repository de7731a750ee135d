//! The firmware's clock mapped to the host's (SPEC §5.1): readings are placed at the
//! time their echo was taken, not at the frame's arrival.
//!
//! The firmware stamps each frame with `micros()` at the group's trigger; the host
//! stamps its arrival. `arrival − trigger` is the host clock's offset plus a delay that
//! varies from frame to frame (the pulses, the serial line, the scheduler) but never
//! falls below its floor, so its minimum over a window is the offset plus that floor,
//! the standard one-way estimate of network time sync. A frame goes out once its
//! longest pulse has ended (the firmware's `ring.h`), so the frame's longest pulse is
//! taken off the delay before the minimum: what remains is the offset plus the line's
//! transfer time. One minimum is taken per `clock_window` of firmware time; a line
//! through the last [`WINDOWS`] minima gives the offset and the drift of the
//! Arduino's oscillator (ppm against the host's), so the mapping stays right between
//! minima. A frame whose delay falls below the line lowers it at once.

/// Window minima the drift is fitted through.
pub const WINDOWS: usize = 8;

/// One window's smallest delay: at firmware time `fw_s`, `delay_s`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Minimum {
    fw_s: f64,
    delay_s: f64,
}

/// The running estimate of host time from firmware time.
#[derive(Debug, Clone, PartialEq)]
pub struct ClockMap {
    window_s: f64,
    /// The first frame's firmware time, unwrapped (µs); times are relative to it.
    origin_us: Option<u64>,
    /// The previous frame's raw stamp and the wraps of the 32-bit µs counter so far.
    last_raw_us: u32,
    wraps: u64,
    /// The window being filled: its start (firmware s) and its minimum so far.
    window_start_s: f64,
    current: Option<Minimum>,
    /// Completed windows' minima, oldest overwritten first.
    done: [Minimum; WINDOWS],
    done_len: usize,
    done_next: usize,
    /// The fitted line: delay = offset + drift · fw (s, s/s).
    offset_s: f64,
    drift: f64,
    /// The host time of the first frame's arrival (ns): host times are relative to it.
    host_origin_ns: u64,
}

impl ClockMap {
    /// A mapping that takes one minimum per `window_s` of firmware time.
    pub fn new(window_s: f64) -> Self {
        Self {
            window_s,
            origin_us: None,
            last_raw_us: 0,
            wraps: 0,
            window_start_s: 0.0,
            current: None,
            done: [Minimum::default(); WINDOWS],
            done_len: 0,
            done_next: 0,
            offset_s: 0.0,
            drift: 0.0,
            host_origin_ns: 0,
        }
    }

    /// Forgets everything (the firmware restarted: its clock starts again).
    pub fn reset(&mut self) {
        *self = Self::new(self.window_s);
    }

    /// Takes a frame stamped `stamp_us` by the firmware whose longest pulse lasted
    /// `longest_pulse_us`, arrived at `arrival_ns`, and returns the host time of its
    /// trigger (ns), never later than the arrival.
    pub fn observe(&mut self, stamp_us: u32, longest_pulse_us: u32, arrival_ns: u64) -> u64 {
        let fw_s = self.firmware_s(stamp_us, arrival_ns);
        let host_s = arrival_ns.saturating_sub(self.host_origin_ns) as f64 * 1e-9;
        let delay_s = host_s - fw_s - f64::from(longest_pulse_us) * 1e-6;
        if fw_s - self.window_start_s >= self.window_s {
            if let Some(m) = self.current.take() {
                self.done[self.done_next] = m;
                self.done_next = (self.done_next + 1) % WINDOWS;
                self.done_len = (self.done_len + 1).min(WINDOWS);
                self.fit();
            }
            self.window_start_s = fw_s;
        }
        if self.current.is_none_or(|m| delay_s < m.delay_s) {
            self.current = Some(Minimum { fw_s, delay_s });
        }
        if self.done_len < 2 {
            // No drift yet: the smallest delay seen is the offset.
            let least = self.done[..self.done_len]
                .iter()
                .chain(self.current.iter())
                .map(|m| m.delay_s)
                .fold(f64::INFINITY, f64::min);
            self.offset_s = least;
            self.drift = 0.0;
        }
        let on_line = self.offset_s + self.drift * fw_s;
        let trigger_s = fw_s + on_line.min(delay_s);
        let trigger_ns = self.host_origin_ns as f64 + trigger_s * 1e9;
        (trigger_ns.max(0.0).round() as u64).min(arrival_ns)
    }

    /// The host time (ns) of firmware time `stamp_us` plus `after_us`, on the current
    /// estimate; call after [`Self::observe`] of the same frame.
    pub fn host_ns(&self, stamp_us: u32, after_us: u32) -> u64 {
        let Some(origin) = self.origin_us else {
            return 0;
        };
        let mut unwrapped = self.wraps * (1u64 << 32) + u64::from(stamp_us);
        if stamp_us > self.last_raw_us {
            // A stamp from before the last wrap.
            unwrapped = unwrapped.saturating_sub(1u64 << 32);
        }
        let fw_s = (unwrapped as f64 - origin as f64 + f64::from(after_us)) * 1e-6;
        let t = self.host_origin_ns as f64 + (fw_s + self.offset_s + self.drift * fw_s) * 1e9;
        t.max(0.0).round() as u64
    }

    /// The drift of the firmware's clock against the host's, as fitted (s/s; positive:
    /// the firmware runs slow).
    pub fn drift(&self) -> f64 {
        self.drift
    }

    /// Firmware seconds since the first frame, unwrapping the 32-bit µs counter. A
    /// stamp that jumps back by less than half the counter's span is taken as the
    /// firmware restarting: the mapping starts again.
    fn firmware_s(&mut self, stamp_us: u32, arrival_ns: u64) -> f64 {
        let Some(origin) = self.origin_us else {
            self.origin_us = Some(u64::from(stamp_us));
            self.last_raw_us = stamp_us;
            self.host_origin_ns = arrival_ns;
            return 0.0;
        };
        if stamp_us < self.last_raw_us {
            if self.last_raw_us - stamp_us > u32::MAX / 2 {
                self.wraps += 1;
            } else {
                self.reset();
                return self.firmware_s(stamp_us, arrival_ns);
            }
        }
        self.last_raw_us = stamp_us;
        let unwrapped = self.wraps * (1u64 << 32) + u64::from(stamp_us);
        (unwrapped - origin) as f64 * 1e-6
    }

    /// Least squares through the completed windows' minima.
    fn fit(&mut self) {
        let pts = &self.done[..self.done_len];
        let n = pts.len() as f64;
        if pts.len() < 2 {
            return;
        }
        let mx = pts.iter().map(|m| m.fw_s).sum::<f64>() / n;
        let my = pts.iter().map(|m| m.delay_s).sum::<f64>() / n;
        let sxx: f64 = pts.iter().map(|m| (m.fw_s - mx).powi(2)).sum();
        let sxy: f64 = pts.iter().map(|m| (m.fw_s - mx) * (m.delay_s - my)).sum();
        if sxx > 0.0 {
            self.drift = sxy / sxx;
            self.offset_s = my - self.drift * mx;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stream from firmware whose clock runs `ppm` slow: trigger every 50 ms of its
    /// own time, frame out `pulse` µs after the trigger, then a delay of 3 ms plus a
    /// jitter of up to 4 ms (a fixed pseudo-random sequence). Returns the worst error
    /// of the mapped trigger time after the first `settle` frames (ns).
    fn worst_error(ppm: f64, frames: u64, settle: u64) -> (f64, ClockMap) {
        let mut map = ClockMap::new(2.0);
        let host_offset_ns = 5_000_000_000u64;
        let start_us: u32 = u32::MAX - 3_000_000; // wraps after 3 s
        let mut seed = 12345u64;
        let mut worst = 0.0f64;
        for k in 0..frames {
            let own_us = k * 50_000;
            let stamp = start_us.wrapping_add(own_us as u32);
            let true_trigger_ns = host_offset_ns as f64 + own_us as f64 * 1e3 * (1.0 + ppm * 1e-6);
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let jitter_ns = (seed >> 33) as f64 / (1u64 << 31) as f64 * 4e6;
            let pulse_us = 2_000 + (k % 7) as u32 * 5_000;
            let arrival = true_trigger_ns + f64::from(pulse_us) * 1e3 + 3e6 + jitter_ns;
            let got = map.observe(stamp, pulse_us, arrival as u64);
            if k >= settle {
                // The floor of the delay (3 ms) cannot be seen; it is the mapping's bias.
                worst = worst.max((got as f64 - 3e6 - true_trigger_ns).abs());
            }
        }
        (worst, map)
    }

    #[test]
    fn the_trigger_time_is_found_under_jitter_and_a_wrapping_counter() {
        let (worst, _) = worst_error(0.0, 2_000, 200);
        assert!(worst < 0.5e6, "worst error {worst} ns");
    }

    #[test]
    fn a_drifting_clock_is_followed() {
        // 200 ppm: 20 µs per 100 ms, 2 ms after 10 s, 20 ms over the 100 s run.
        let (worst, map) = worst_error(200.0, 2_000, 400);
        assert!(worst < 0.6e6, "worst error {worst} ns");
        assert!(
            (map.drift() - 200e-6).abs() < 30e-6,
            "drift {}",
            map.drift()
        );
        // Without the drift, the offset alone would be 2 ms wrong 10 s after its minimum.
    }

    #[test]
    fn the_mapped_time_is_never_after_the_arrival_and_a_restart_resets() {
        let mut map = ClockMap::new(2.0);
        assert_eq!(map.observe(1_000, 500, 10_000_000), 10_000_000 - 500_000);
        let t = map.observe(51_000, 500, 60_000_000);
        assert_eq!(t, 60_000_000 - 500_000);
        assert_eq!(map.host_ns(51_000, 500), 60_000_000);
        // The firmware restarts: its clock jumps back; the mapping starts again there.
        let t = map.observe(2_000, 0, 70_000_000);
        assert_eq!(t, 70_000_000);
    }
}
