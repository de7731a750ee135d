//! Shaping (SPEC §8.2): what stands between the law's raw force and the operator's
//! hand. The driver applies the *vector*, so the shaping works on the vector the loop
//! publishes, in the device's frame:
//!
//! - a non-finite force, direction or map gives a target of 0 with FAULT;
//! - the target is `device_map · (−F·direction, 0)`, saturated to `f_max` in norm, so
//!   `f_max` bounds what is published whatever the map;
//! - with no usable direction (no threat, a contact point at rest) the target keeps the
//!   last direction, so a fading force never turns;
//! - the published vector moves towards the target by at most `slew · dt` in norm, so
//!   a change of threat turns it gradually and nothing steps;
//! - `magnitude` is the norm of the very `f32` vector published.
//!
//! ```
//! use hapticd::haptics::shaping::Shaper;
//! use ipc_types::force::flags;
//! use nalgebra::Vector2;
//! let identity = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]];
//! let mut shaper = Shaper::new(8.0, 200.0, identity);
//! let s = shaper.shape(100.0, Vector2::x(), 0.001); // one 1 kHz tick
//! assert_eq!(s.flags, flags::SATURATED);
//! assert!((s.magnitude - 0.2).abs() < 1e-6); // at most 200 N/s · 1 ms
//! assert!((s.force[0] + 0.2).abs() < 1e-6); // pushing against the motion
//! ```

use crate::config::HapticsConfig;
use ipc_types::force::flags;
use nalgebra::Vector2;

/// Longest time step the slew limit honours (s): after a stall the force may move by at
/// most `slew · MAX_DT`, not by whatever the stall allowed.
pub const MAX_DT: f64 = 1.0;

/// Largest saturation the shaper takes (N): far beyond any device, and small enough
/// that every force it publishes fits an `f32` with room to spare.
pub const F_MAX_LIMIT: f64 = 1e30;

/// A direction shorter than this is no direction (the contact point does not move).
const MIN_DIRECTION: f64 = 1e-9;

/// Relative rounding the device-frame saturation tolerates before it flags SATURATED:
/// `|map · u|` of a unit `u` under a map of norm 1 may come out a few ulps above 1.
const ROUNDING: f64 = 1e-9;

/// One shaped force, as it is published.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Shaped {
    /// Force in the device's frame (N), finite, of norm at most `f_max` (up to `f32`
    /// rounding).
    pub force: [f32; 3],
    /// The norm of `force` (N), computed from its `f32` components.
    pub magnitude: f32,
    /// [`flags::SATURATED`] and [`flags::FAULT`], as they applied to this force.
    pub flags: u16,
}

/// `haptics.device_map`, prepared for the tick: the two columns that act (the base
/// frame's z is 0), divided by their largest entry, so that no product with a unit
/// direction overflows however large the map is.
#[derive(Debug, Clone, Copy, PartialEq)]
struct DeviceMap {
    unit: [[f64; 2]; 3],
    scale: f64,
    /// Every entry of the map is finite.
    finite: bool,
}

impl DeviceMap {
    fn new(map: &[[f64; 3]; 3]) -> Self {
        let finite = map.iter().flatten().all(|v| v.is_finite());
        let scale = map
            .iter()
            .flat_map(|row| &row[..2])
            .fold(0.0f64, |m, v| m.max(v.abs()));
        let mut unit = [[0.0; 2]; 3];
        if finite && scale > 0.0 {
            for (u, row) in unit.iter_mut().zip(map) {
                *u = [row[0] / scale, row[1] / scale];
            }
        }
        Self {
            unit,
            scale: if finite { scale } else { 0.0 },
            finite,
        }
    }

    /// `map · (−m·u, 0)` for a unit `u` and `0 ≤ m ≤ f_max`, saturated to `f_max` in
    /// norm; and whether the saturation cut more than rounding.
    fn push(&self, m: f64, u: Vector2<f64>, f_max: f64) -> ([f64; 3], bool) {
        let mut v = [0.0; 3];
        for (o, row) in v.iter_mut().zip(&self.unit) {
            *o = -(row[0] * u.x + row[1] * u.y);
        }
        let n = norm(&v);
        if n == 0.0 || m == 0.0 {
            return ([0.0; 3], false);
        }
        // m ≤ f_max and n ≤ 2√3, so only the last product can overflow, to +∞,
        // which the saturation takes back to f_max.
        let length = (m * n) * self.scale;
        let saturated = length > f_max * (1.0 + ROUNDING);
        let scale = length.min(f_max) / n;
        (v.map(|c| c * scale), saturated)
    }
}

/// Euclidean norm of a 3-vector.
fn norm(v: &[f64; 3]) -> f64 {
    (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt()
}

/// Saturation and slew-rate limit of the force vector, with the vector published on
/// the previous tick and the last direction of a threat as its state.
#[derive(Debug, Clone, PartialEq)]
pub struct Shaper {
    f_max: f64,
    slew: f64,
    map: DeviceMap,
    /// The previous output, the `f32` components as published, widened.
    last: [f64; 3],
    /// The last usable threat direction (base frame, unit), kept for a force that has
    /// none of its own.
    direction: Option<Vector2<f64>>,
}

impl Shaper {
    /// A shaper saturating at `f_max` (N) and slewing at most `slew` (N/s), mapping the
    /// base frame into the device's by the row-major `device_map`, starting at 0.
    ///
    /// All come from a validated config; a limit that is not finite and > 0 is taken as
    /// 0, which holds the force at 0, the safe side; `f_max` is capped at
    /// [`F_MAX_LIMIT`]. A map with a non-finite entry gives FAULT and a target of 0 on
    /// every call; any finite map is accepted, the saturation bounds what it gives.
    pub fn new(f_max: f64, slew: f64, device_map: [[f64; 3]; 3]) -> Self {
        let usable = |v: f64| if v.is_finite() && v > 0.0 { v } else { 0.0 };
        Self {
            f_max: usable(f_max).min(F_MAX_LIMIT),
            slew: usable(slew),
            map: DeviceMap::new(&device_map),
            last: [0.0; 3],
            direction: None,
        }
    }

    /// The shaper of `haptics.f_max`, `haptics.slew` and `haptics.device_map`.
    pub fn from_config(config: &HapticsConfig) -> Self {
        Self::new(config.f_max, config.slew, config.device_map)
    }

    /// Shapes the law's `raw` force (N) along `direction`, the base-frame direction in
    /// which the threat's contact point moves, `dt` seconds after the previous call.
    ///
    /// A non-finite `raw` or `direction` is a target of 0 with [`flags::FAULT`]; a `raw`
    /// below 0 is 0; a target longer than `f_max` — before or after the device map — is
    /// cut to it with [`flags::SATURATED`]. A zero `direction` (no threat, a contact
    /// point at rest) takes the last usable one, so a fading force keeps its direction.
    /// The output then moves towards the target by at most `slew · dt` in norm, with
    /// `dt` capped at [`MAX_DT`]; a `dt` that is negative or not finite holds the
    /// previous output.
    pub fn shape(&mut self, raw: f64, direction: Vector2<f64>, dt: f64) -> Shaped {
        self.shape_capped(raw, direction, dt, false)
    }

    /// As [`shape`](Self::shape), but the output never grows longer than the previous
    /// one: for stale input, when nothing new justifies more force (SPEC §8.5).
    pub fn shape_falling(&mut self, raw: f64, direction: Vector2<f64>, dt: f64) -> Shaped {
        self.shape_capped(raw, direction, dt, true)
    }

    fn shape_capped(
        &mut self,
        raw: f64,
        direction: Vector2<f64>,
        dt: f64,
        falling: bool,
    ) -> Shaped {
        let mut f = 0;
        let mut m = if raw.is_finite() {
            raw.max(0.0)
        } else {
            f |= flags::FAULT;
            0.0
        };
        if m > self.f_max {
            f |= flags::SATURATED;
            m = self.f_max;
        }
        if !self.map.finite {
            f |= flags::FAULT;
            m = 0.0;
        }
        let length = direction.norm();
        let u = if !length.is_finite() {
            f |= flags::FAULT;
            None
        } else if length > MIN_DIRECTION {
            self.direction = Some(direction / length);
            self.direction
        } else {
            self.direction
        };
        let mut target = [0.0; 3];
        if let Some(u) = u {
            let (t, saturated) = self.map.push(m, u, self.f_max);
            target = t;
            if saturated {
                f |= flags::SATURATED;
            }
        }
        let before = norm(&self.last);
        if falling {
            // Both ends inside the ball of the previous length, so the whole step is.
            let n = norm(&target);
            if n > before {
                let k = before / n;
                target = target.map(|c| c * k);
            }
        }

        let dt = if dt.is_finite() && dt > 0.0 {
            dt.min(MAX_DT)
        } else {
            0.0
        };
        let step = self.slew * dt;
        let diff = [
            target[0] - self.last[0],
            target[1] - self.last[1],
            target[2] - self.last[2],
        ];
        let distance = norm(&diff);
        let out = if distance > step {
            // Straight towards the target: a fade to 0 keeps the direction, a change of
            // threat turns the vector through the chord, never by a jump.
            let k = step / distance;
            [
                self.last[0] + diff[0] * k,
                self.last[1] + diff[1] * k,
                self.last[2] + diff[2] * k,
            ]
        } else {
            target
        };
        // Every value here is within max(f_max, |last|) ≤ F_MAX_LIMIT: it fits an f32.
        let force = out.map(|c| c as f32);
        self.last = force.map(f64::from);
        Shaped {
            force,
            magnitude: norm(&self.last) as f32,
            flags: f,
        }
    }

    /// Takes new limits and map (a configuration reload) and keeps the current output
    /// and direction, so the force goes on without a step: after a lower `f_max` it
    /// slews down to it.
    pub fn retune(&mut self, f_max: f64, slew: f64, device_map: [[f64; 3]; 3]) {
        let (last, direction) = (self.last, self.direction);
        *self = Self::new(f_max, slew, device_map);
        self.last = last;
        self.direction = direction;
    }

    /// Forgets the previous force and direction: the next output starts from 0.
    pub fn reset(&mut self) {
        self.last = [0.0; 3];
        self.direction = None;
    }

    /// The previous output (N, device frame), 0 after [`new`](Self::new) or
    /// [`reset`](Self::reset).
    pub fn last(&self) -> [f32; 3] {
        self.last.map(|c| c as f32)
    }

    /// The norm of the previous output (N).
    pub fn last_magnitude(&self) -> f64 {
        norm(&self.last)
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

#[cfg(test)]
mod tests {
    use super::*;

    const IDENTITY: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]];

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-5
    }

    fn n32(v: [f32; 3]) -> f64 {
        norm(&v.map(f64::from))
    }

    fn dist(a: [f32; 3], b: [f32; 3]) -> f64 {
        norm(&[
            f64::from(a[0]) - f64::from(b[0]),
            f64::from(a[1]) - f64::from(b[1]),
            f64::from(a[2]) - f64::from(b[2]),
        ])
    }

    /// The sine of the angle between two vectors (0: same or opposite line).
    fn sin_angle(a: [f32; 3], b: [f32; 3]) -> f64 {
        let (a, b) = (a.map(f64::from), b.map(f64::from));
        let cross = [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ];
        norm(&cross) / (norm(&a) * norm(&b))
    }

    #[test]
    fn within_limits_the_force_passes_against_the_motion() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        let out = s.shape(3.0, Vector2::x(), 1.0);
        assert_eq!(
            out,
            Shaped {
                force: [-3.0, 0.0, 0.0],
                magnitude: 3.0,
                flags: 0
            }
        );
        assert_eq!(s.last(), [-3.0, 0.0, 0.0]);
        // A direction that is not of unit length is taken as its direction only.
        let out = s.shape(5.0, Vector2::new(0.3, -0.4), 1.0);
        assert!(close(f64::from(out.force[0]), -3.0) && close(f64::from(out.force[1]), 4.0));
        assert!(close(f64::from(out.magnitude), 5.0));
    }

    #[test]
    fn saturation_clips_and_flags() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        let out = s.shape(12.0, Vector2::x(), 1.0);
        assert_eq!((out.force, out.magnitude), ([-8.0, 0.0, 0.0], 8.0));
        assert_eq!(out.flags, flags::SATURATED);
        // Exactly f_max is not saturated.
        assert_eq!(s.shape(8.0, Vector2::x(), 1.0).flags, 0);
        // The flag marks the clipped target even while the slew holds the output lower.
        s.reset();
        let out = s.shape(12.0, Vector2::x(), 0.001);
        assert_eq!(out.flags, flags::SATURATED);
        assert!(close(f64::from(out.magnitude), 0.2));
    }

    #[test]
    fn negative_raw_is_zero() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        let out = s.shape(-5.0, Vector2::x(), 1.0);
        assert_eq!((out.force, out.magnitude, out.flags), ([0.0; 3], 0.0, 0));
    }

    #[test]
    fn slew_limits_both_ways() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        // 200 N/s at 1 kHz: 0.2 N a tick.
        for n in 1..=10 {
            let out = s.shape(5.0, Vector2::x(), 0.001);
            assert!(
                close(f64::from(out.magnitude), 0.2 * f64::from(n)),
                "tick {n}: {out:?}"
            );
        }
        assert!(close(s.shape(5.0, Vector2::x(), 0.1).magnitude.into(), 5.0));
        assert!(close(
            s.shape(0.0, Vector2::x(), 0.005).magnitude.into(),
            4.0
        ));
        assert!(close(s.shape(0.0, Vector2::x(), 0.5).magnitude.into(), 0.0));
        assert_eq!(s.last(), [0.0; 3]);
    }

    #[test]
    fn bad_or_huge_dt() {
        let mut s = Shaper::new(8.0, 2.0, IDENTITY);
        assert!(close(
            s.shape(1.0, Vector2::x(), 0.25).magnitude.into(),
            0.5
        ));
        for dt in [f64::NAN, -1.0, f64::NEG_INFINITY, 0.0, -0.0] {
            assert_eq!(s.shape(8.0, Vector2::x(), dt).magnitude, 0.5, "dt {dt}");
        }
        // Capped at MAX_DT: one call moves 2 N/s · 1 s, not 2 N/s · 100 s.
        assert!(close(
            s.shape(8.0, Vector2::x(), 100.0).magnitude.into(),
            2.5
        ));
        assert!(close(
            s.shape(8.0, Vector2::x(), f64::INFINITY).magnitude.into(),
            2.5
        ));
    }

    #[test]
    fn non_finite_raw_is_a_fault_and_ramps_to_zero() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        s.shape(6.0, Vector2::x(), 1.0);
        for raw in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let out = s.shape(raw, Vector2::x(), 0.001);
            assert_eq!(out.flags, flags::FAULT, "raw {raw}");
            assert!(out.force.iter().all(|c| c.is_finite()));
        }
        assert!(close(s.last_magnitude(), 6.0 - 0.6));
        let out = s.shape(f64::NAN, Vector2::x(), 1.0);
        assert_eq!(
            (out.force, out.magnitude, out.flags),
            ([0.0; 3], 0.0, flags::FAULT)
        );
    }

    #[test]
    fn non_finite_direction_is_a_fault_and_ramps_to_zero() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        s.shape(4.0, Vector2::x(), 1.0);
        for d in [
            Vector2::new(f64::NAN, 0.0),
            Vector2::new(0.0, f64::INFINITY),
            Vector2::new(f64::NEG_INFINITY, f64::NAN),
        ] {
            let out = s.shape(4.0, d, 0.001);
            assert_eq!(out.flags, flags::FAULT, "{d:?}");
            assert!(out.force.iter().all(|c| c.is_finite()) && out.force[1] == 0.0);
        }
        assert!(close(s.last_magnitude(), 4.0 - 0.6));
    }

    #[test]
    fn reset_starts_from_zero() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        s.shape(7.0, Vector2::x(), 1.0);
        s.reset();
        assert_eq!(s.last(), [0.0; 3]);
        assert!(close(
            s.shape(7.0, Vector2::x(), 0.001).magnitude.into(),
            0.2
        ));
        // The direction is forgotten too: with none given, nothing to push along.
        s.reset();
        assert_eq!(s.shape(7.0, Vector2::zeros(), 1.0).force, [0.0; 3]);
    }

    #[test]
    fn unusable_limits_hold_zero() {
        for (f_max, slew) in [
            (f64::NAN, 200.0),
            (-1.0, 200.0),
            (8.0, f64::NAN),
            (8.0, 0.0),
        ] {
            let mut s = Shaper::new(f_max, slew, IDENTITY);
            assert_eq!(
                s.shape(5.0, Vector2::x(), 1.0).magnitude,
                0.0,
                "{f_max} {slew}"
            );
        }
    }

    #[test]
    fn from_config_uses_f_max_slew_and_map() {
        let c = HapticsConfig::default();
        let s = Shaper::from_config(&c);
        assert_eq!((s.f_max(), s.slew(), s.last()), (8.0, 200.0, [0.0; 3]));
        assert_eq!(s.map, DeviceMap::new(&c.device_map));
    }

    #[test]
    fn the_map_takes_the_force_into_the_device_frame() {
        // Swaps x and y and puts base y onto device z too (norm √2: saturation applies
        // beyond 8/√2 N).
        let swap = [[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 7.0]];
        let mut s = Shaper::new(8.0, 200.0, swap);
        let out = s.shape(1.0, Vector2::y(), 1.0);
        assert_eq!(out.force, [-1.0, 0.0, -1.0]);
        assert!(close(out.magnitude.into(), 2f64.sqrt()));
        assert_eq!(out.flags, 0);
        // The base z column (row[2]) does not take part.
        let zero_z = [[1.0, 0.0, 5.0], [0.0, 1.0, 5.0], [0.0, 0.0, 5.0]];
        let mut s = Shaper::new(8.0, 200.0, zero_z);
        assert_eq!(s.shape(2.0, Vector2::x(), 1.0).force, [-2.0, 0.0, 0.0]);
    }

    #[test]
    fn any_finite_map_is_saturated_to_f_max() {
        // Issue 11: these maps published −455 N, 2.07e38 N and (0, 0, 0) with 4.26 N.
        for scale in [100.0, 1e39, 1e308, f64::MAX] {
            let map = [[scale, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]];
            let mut s = Shaper::new(8.0, 200.0, map);
            let mut out = s.shape(4.26, Vector2::new(0.8, 0.6), 0.001);
            for _ in 0..100 {
                let before = s.last();
                out = s.shape(4.26, Vector2::new(0.8, 0.6), 0.001);
                assert!(dist(out.force, before) <= 0.2 + 1e-6, "{scale}: {out:?}");
            }
            assert!(out.force.iter().all(|c| c.is_finite()), "{scale}: {out:?}");
            assert!(close(n32(out.force), 8.0), "{scale}: {out:?}");
            assert!(close(out.magnitude.into(), n32(out.force)));
            assert_eq!(out.flags, flags::SATURATED, "{scale}");
            assert!(
                out.force[0] < 0.0 && out.force[1] <= 0.0,
                "{scale}: {out:?}"
            );
        }
        // A map that shrinks the force never saturates it.
        let half = [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.0]];
        let out = Shaper::new(8.0, 200.0, half).shape(8.0, Vector2::x(), 1.0);
        assert_eq!((out.force, out.flags), ([-4.0, 0.0, 0.0], 0));
    }

    #[test]
    fn a_non_finite_map_is_a_fault_with_zero_force() {
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            for (r, c) in [(0, 0), (1, 1), (2, 2)] {
                let mut map = IDENTITY;
                map[r][c] = bad;
                let mut s = Shaper::new(8.0, 200.0, map);
                for _ in 0..10 {
                    let out = s.shape(4.0, Vector2::x(), 0.001);
                    assert_eq!(
                        (out.force, out.magnitude, out.flags),
                        ([0.0; 3], 0.0, flags::FAULT),
                        "{bad} at [{r}][{c}]"
                    );
                }
            }
        }
        // Retuned to such a map while pushing, the force ramps down, flagged, in line.
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        s.shape(4.0, Vector2::x(), 1.0);
        let mut map = IDENTITY;
        map[0][1] = f64::NAN;
        s.retune(8.0, 200.0, map);
        let out = s.shape(4.0, Vector2::x(), 0.001);
        assert_eq!(out.flags, flags::FAULT);
        assert!(close(out.force[0].into(), -3.8));
        let out = s.shape(4.0, Vector2::x(), 1.0);
        assert_eq!((out.force, out.magnitude), ([0.0; 3], 0.0));
    }

    #[test]
    fn a_force_that_ends_fades_along_its_last_direction() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        let d = Vector2::new(-0.6, 0.8);
        let pushing = s.shape(5.0, d, 1.0).force;
        // No threat: raw 0, and no direction of its own.
        let mut last = pushing;
        let mut ticks = 0;
        loop {
            let out = s.shape(0.0, Vector2::zeros(), 0.001);
            ticks += 1;
            assert!(
                dist(out.force, last) <= 0.2 + 1e-6,
                "{out:?} after {last:?}"
            );
            assert!(close(out.magnitude.into(), n32(out.force)));
            if out.magnitude == 0.0 {
                break;
            }
            assert!(sin_angle(out.force, pushing) < 1e-6, "{out:?}");
            assert!(out.force[0] > 0.0 && out.force[1] < 0.0, "{out:?}");
            last = out.force;
        }
        assert_eq!(ticks, 25);
        // A threat whose contact point stands still pushes along the last direction.
        s.shape(5.0, d, 1.0);
        let out = s.shape(3.0, Vector2::zeros(), 1.0);
        assert!(close(out.force[0].into(), 1.8) && close(out.force[1].into(), -2.4));
    }

    #[test]
    fn a_flipped_threat_turns_the_vector_gradually() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        s.shape(4.0, Vector2::x(), 1.0);
        assert_eq!(s.last(), [-4.0, 0.0, 0.0]);
        let mut last = s.last();
        let mut ticks = 0;
        while last != [4.0, 0.0, 0.0] {
            let out = s.shape(4.0, -Vector2::x(), 0.001);
            ticks += 1;
            assert!(
                dist(out.force, last) <= 0.2 + 1e-6,
                "{out:?} after {last:?}"
            );
            assert!(close(out.magnitude.into(), n32(out.force)));
            last = out.force;
            assert!(ticks <= 40, "{out:?}");
        }
        // 8 N of way at 0.2 N a tick, straight through 0.
        assert_eq!(ticks, 40);
        // A quarter turn goes along the chord, 4√2 N at 0.2 N a tick.
        let mut ticks = 0;
        while s.last() != [0.0, -4.0, 0.0] {
            let before = s.last();
            let out = s.shape(4.0, Vector2::y(), 0.001);
            assert!(dist(out.force, before) <= 0.2 + 1e-6);
            ticks += 1;
            assert!(ticks <= 30);
        }
        assert_eq!(ticks, (4.0 * 2f64.sqrt() / 0.2).ceil() as usize);
    }

    #[test]
    fn falling_never_lengthens_but_may_shorten_and_turn() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        s.shape(3.0, Vector2::x(), 1.0);
        for _ in 0..50 {
            let before = s.last_magnitude();
            let out = s.shape_falling(6.0, Vector2::new(1.0, 1.0), 0.001);
            assert!(
                f64::from(out.magnitude) <= before + 1e-6,
                "{out:?} after {before}"
            );
        }
        let out = s.shape_falling(1.0, Vector2::x(), 1.0);
        assert_eq!(out.force, [-1.0, 0.0, 0.0]);
    }

    #[test]
    fn retune_keeps_the_output_and_slews_to_a_lower_f_max() {
        let mut s = Shaper::new(8.0, 200.0, IDENTITY);
        s.shape(7.0, Vector2::x(), 1.0);
        s.retune(5.0, 100.0, IDENTITY);
        assert_eq!(s.last(), [-7.0, 0.0, 0.0]);
        let out = s.shape(7.0, Vector2::zeros(), 0.001);
        assert_eq!(out.flags, flags::SATURATED);
        assert!(close(out.magnitude.into(), 6.9));
        assert!(close(
            s.shape(7.0, Vector2::zeros(), 1.0).magnitude.into(),
            5.0
        ));
    }
}
