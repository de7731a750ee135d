//! Shaping (SPEC §8.2): what stands between the law's raw force and the operator's
//! hand. A non-finite force becomes 0 with FAULT, the force is saturated to `f_max` and
//! slew-limited; [`device_force`] then turns the magnitude into the device's 3-vector.
//!
//! ```
//! use hapticd::haptics::shaping::Shaper;
//! use ipc_types::force::flags;
//! let mut shaper = Shaper::new(8.0, 200.0);
//! let s = shaper.shape(100.0, 0.001); // one 1 kHz tick
//! assert_eq!(s.flags, flags::SATURATED);
//! assert!((s.force - 0.2).abs() < 1e-12); // at most 200 N/s · 1 ms
//! ```

use crate::config::HapticsConfig;
use ipc_types::force::flags;
use nalgebra::Vector2;

/// Longest time step the slew limit honours (s): after a stall the force may move by at
/// most `slew · MAX_DT`, not by whatever the stall allowed.
pub const MAX_DT: f64 = 1.0;

/// One shaped force.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaped {
    /// Force magnitude (N), finite and within [0, f_max].
    pub force: f64,
    /// [`flags::SATURATED`] and [`flags::FAULT`], as they applied to this force.
    pub flags: u16,
}

/// Saturation and slew-rate limit, with the force of the previous tick as its state.
#[derive(Debug, Clone, PartialEq)]
pub struct Shaper {
    f_max: f64,
    slew: f64,
    last: f64,
}

impl Shaper {
    /// A shaper saturating at `f_max` (N) and slewing at most `slew` (N/s), starting at 0.
    ///
    /// Both come from a validated config; a value that is not finite and > 0 is taken
    /// as 0, which holds the force at 0, the safe side.
    pub fn new(f_max: f64, slew: f64) -> Self {
        let usable = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
        Self {
            f_max: usable(f_max),
            slew: usable(slew),
            last: 0.0,
        }
    }

    /// The shaper of `haptics.f_max` and `haptics.slew`.
    pub fn from_config(config: &HapticsConfig) -> Self {
        Self::new(config.f_max, config.slew)
    }

    /// Shapes the law's `raw` force (N), `dt` seconds after the previous call.
    ///
    /// A non-finite `raw` is a target of 0 with [`flags::FAULT`]; a `raw` above `f_max`
    /// is clipped to it with [`flags::SATURATED`], one below 0 is raised to 0. The output
    /// then moves towards that target by at most `slew · dt`, with `dt` capped at
    /// [`MAX_DT`]; a `dt` that is negative or not finite holds the previous output.
    pub fn shape(&mut self, raw: f64, dt: f64) -> Shaped {
        let (target, flags) = if !raw.is_finite() {
            (0.0, flags::FAULT)
        } else if raw > self.f_max {
            (self.f_max, flags::SATURATED)
        } else if raw > 0.0 {
            (raw, 0)
        } else {
            (0.0, 0)
        };
        let dt = if dt.is_finite() && dt > 0.0 {
            dt.min(MAX_DT)
        } else {
            0.0
        };
        let step = self.slew * dt;
        let change = (target - self.last).max(-step).min(step);
        // The clamp only undoes rounding: `last` is inside [0, f_max] unless a retune
        // lowered f_max, and then the force slews down to it rather than stepping.
        let force = (self.last + change).max(0.0).min(self.f_max.max(self.last));
        self.last = force;
        Shaped { force, flags }
    }

    /// Takes new limits (a configuration reload) and keeps the current output, so the
    /// force goes on without a step. The limits come from a validated configuration.
    pub fn retune(&mut self, f_max: f64, slew: f64) {
        let last = self.last;
        *self = Self::new(f_max, slew);
        self.last = last.max(0.0);
    }

    /// Forgets the previous force: the next output starts from 0.
    pub fn reset(&mut self) {
        self.last = 0.0;
    }

    /// The previous output (N), 0 after [`new`](Self::new) or [`reset`](Self::reset).
    pub fn last(&self) -> f64 {
        self.last
    }

    /// The saturation in use (N).
    pub fn f_max(&self) -> f64 {
        self.f_max
    }

    /// The slew-rate limit in use (N/s).
    pub fn slew(&self) -> f64 {
        self.slew
    }
}

/// The force vector for the device (N): `map · (−F·direction.x, −F·direction.y, 0)`.
///
/// SPEC §8.2: the force is −F along the unit direction in which the threat's contact
/// point moves, mapped from the base frame into the device's frame by the row-major
/// `map` (`haptics.device_map`). A non-finite `magnitude` or `direction`, or a result
/// that does not fit an `f32`, gives the zero vector, so no NaN reaches a sample.
pub fn device_force(magnitude: f64, direction: Vector2<f64>, map: &[[f64; 3]; 3]) -> [f32; 3] {
    if !(magnitude.is_finite() && direction.x.is_finite() && direction.y.is_finite()) {
        return [0.0; 3];
    }
    let (bx, by) = (-magnitude * direction.x, -magnitude * direction.y);
    let mut out = [0.0f32; 3];
    for (o, row) in out.iter_mut().zip(map) {
        // The base-frame z component is 0, so row[2] does not take part.
        *o = (row[0] * bx + row[1] * by) as f32;
    }
    if out.iter().all(|v| v.is_finite()) {
        out
    } else {
        [0.0; 3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12
    }

    #[test]
    fn within_limits_the_force_passes() {
        let mut s = Shaper::new(8.0, 200.0);
        let out = s.shape(3.0, 1.0);
        assert_eq!(
            out,
            Shaped {
                force: 3.0,
                flags: 0
            }
        );
        assert_eq!(s.last(), 3.0);
    }

    #[test]
    fn saturation_clips_and_flags() {
        let mut s = Shaper::new(8.0, 200.0);
        let out = s.shape(12.0, 1.0);
        assert_eq!(
            out,
            Shaped {
                force: 8.0,
                flags: flags::SATURATED
            }
        );
        // Exactly f_max is not saturated.
        assert_eq!(
            s.shape(8.0, 1.0),
            Shaped {
                force: 8.0,
                flags: 0
            }
        );
        // The flag marks the clipped target even while the slew holds the output lower.
        s.reset();
        let out = s.shape(12.0, 0.001);
        assert_eq!(out.flags, flags::SATURATED);
        assert!(close(out.force, 0.2));
    }

    #[test]
    fn negative_raw_is_zero() {
        let mut s = Shaper::new(8.0, 200.0);
        assert_eq!(
            s.shape(-5.0, 1.0),
            Shaped {
                force: 0.0,
                flags: 0
            }
        );
    }

    #[test]
    fn slew_limits_both_ways() {
        let mut s = Shaper::new(8.0, 200.0);
        // 200 N/s at 1 kHz: 0.2 N a tick.
        for n in 1..=10 {
            let out = s.shape(5.0, 0.001);
            assert!(
                close(out.force, 0.2 * f64::from(n)),
                "tick {n}: {}",
                out.force
            );
        }
        assert!(close(s.shape(5.0, 0.1).force, 5.0));
        assert!(close(s.shape(0.0, 0.005).force, 4.0));
        assert!(close(s.shape(0.0, 0.5).force, 0.0));
        assert_eq!(s.last(), 0.0);
    }

    #[test]
    fn bad_or_huge_dt() {
        let mut s = Shaper::new(8.0, 2.0);
        assert!(close(s.shape(1.0, 0.25).force, 0.5));
        for dt in [f64::NAN, -1.0, f64::NEG_INFINITY, 0.0, -0.0] {
            assert_eq!(s.shape(8.0, dt).force, 0.5, "dt {dt}");
        }
        // Capped at MAX_DT: one call moves 2 N/s · 1 s, not 2 N/s · 100 s.
        assert!(close(s.shape(8.0, 100.0).force, 2.5));
        assert!(close(s.shape(8.0, f64::INFINITY).force, 2.5));
    }

    #[test]
    fn non_finite_raw_is_a_fault_and_ramps_to_zero() {
        let mut s = Shaper::new(8.0, 200.0);
        s.shape(6.0, 1.0);
        for raw in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let out = s.shape(raw, 0.001);
            assert_eq!(out.flags, flags::FAULT, "raw {raw}");
            assert!(out.force.is_finite());
        }
        assert!(close(s.last(), 6.0 - 0.6));
        assert_eq!(
            s.shape(f64::NAN, 1.0),
            Shaped {
                force: 0.0,
                flags: flags::FAULT
            }
        );
    }

    #[test]
    fn reset_starts_from_zero() {
        let mut s = Shaper::new(8.0, 200.0);
        s.shape(7.0, 1.0);
        s.reset();
        assert_eq!(s.last(), 0.0);
        assert!(close(s.shape(7.0, 0.001).force, 0.2));
    }

    #[test]
    fn unusable_limits_hold_zero() {
        for (f_max, slew) in [
            (f64::NAN, 200.0),
            (-1.0, 200.0),
            (8.0, f64::NAN),
            (8.0, 0.0),
        ] {
            let mut s = Shaper::new(f_max, slew);
            assert_eq!(s.shape(5.0, 1.0).force, 0.0, "{f_max} {slew}");
        }
    }

    #[test]
    fn from_config_uses_f_max_and_slew() {
        let s = Shaper::from_config(&HapticsConfig::default());
        assert_eq!((s.f_max(), s.slew(), s.last()), (8.0, 200.0, 0.0));
    }

    #[test]
    fn device_force_pushes_against_the_motion() {
        let map = HapticsConfig::default().device_map;
        assert_eq!(
            device_force(2.0, Vector2::new(1.0, 0.0), &map),
            [-2.0, 0.0, 0.0]
        );
        let d = Vector2::new(0.6, -0.8);
        let f = device_force(5.0, d, &map);
        assert!((f[0] + 3.0).abs() < 1e-6 && (f[1] - 4.0).abs() < 1e-6 && f[2] == 0.0);
        // A map that swaps the axes and puts base y onto device z as well.
        let swap = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 2.0, 7.0]];
        assert_eq!(
            device_force(1.0, Vector2::new(0.0, 1.0), &swap),
            [-1.0, 0.0, -2.0]
        );
    }

    #[test]
    fn device_force_never_carries_nan() {
        let map = HapticsConfig::default().device_map;
        for d in [
            Vector2::new(f64::NAN, 0.0),
            Vector2::new(0.0, f64::INFINITY),
            Vector2::new(f64::NEG_INFINITY, f64::NAN),
        ] {
            assert_eq!(device_force(3.0, d, &map), [0.0; 3]);
        }
        assert_eq!(
            device_force(f64::NAN, Vector2::new(1.0, 0.0), &map),
            [0.0; 3]
        );
        // Finite in f64 but not in f32.
        assert_eq!(device_force(1e300, Vector2::new(1.0, 0.0), &map), [0.0; 3]);
        assert_eq!(device_force(0.0, Vector2::new(1.0, 0.0), &map), [0.0; 3]);
    }
}
