//! Pulse widths of the MaxBotix LV-MaxSonar-EZ0 (MB1000) to ranges and back.
//!
//! The sensor's pulse-width output is 147 µs per inch (datasheet), and an inch is
//! 25.4 mm, so one µs of pulse is 0.0254 / 147 m ≈ 0.173 mm. It reads 6 to 254 in;
//! anything nearer than 6 in reads as 6 in.

/// Pulse width per inch of range.
pub const US_PER_INCH: f64 = 147.0;

/// Metres per inch.
pub const M_PER_INCH: f64 = 0.0254;

/// The shortest pulse the sensor gives: 6 in (0.152 m), the reading of anything
/// nearer too.
pub const MIN_PULSE_US: u16 = 6 * 147;

/// The longest pulse the sensor gives: 254 in (6.45 m); "nothing seen" reads near it.
pub const MAX_PULSE_US: u16 = 254 * 147;

/// The range in metres that a pulse of `width_us` µs stands for.
pub fn pulse_us_to_range_m(width_us: u16) -> f64 {
    f64::from(width_us) / US_PER_INCH * M_PER_INCH
}

/// The pulse width in µs the sensor would give at `range_m` metres, rounded to the
/// nearest µs and saturated to `0..=u16::MAX` (NaN gives 0). For simulators; it
/// does not clamp to the sensor's 6–254 in.
pub fn range_m_to_pulse_us(range_m: f64) -> u16 {
    // `as` saturates and maps NaN to 0.
    (range_m / M_PER_INCH * US_PER_INCH).round() as u16
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn datasheet_points() {
        assert!((pulse_us_to_range_m(MIN_PULSE_US) - 0.1524).abs() < 1e-12);
        assert!((pulse_us_to_range_m(MAX_PULSE_US) - 6.4516).abs() < 1e-12);
        assert!((pulse_us_to_range_m(147) - 0.0254).abs() < 1e-12);
        assert_eq!(pulse_us_to_range_m(0), 0.0);
    }

    #[test]
    fn round_trip_within_half_a_microsecond() {
        for width in [0, 1, MIN_PULSE_US, 1000, 14_700, MAX_PULSE_US, u16::MAX] {
            assert_eq!(range_m_to_pulse_us(pulse_us_to_range_m(width)), width);
        }
    }

    #[test]
    fn inverse_saturates() {
        assert_eq!(range_m_to_pulse_us(f64::NAN), 0);
        assert_eq!(range_m_to_pulse_us(-1.0), 0);
        assert_eq!(range_m_to_pulse_us(1e9), u16::MAX);
        assert_eq!(range_m_to_pulse_us(f64::INFINITY), u16::MAX);
    }
}
