//! Brute-force ground truth for the exact model: step the footprint along its path in
//! sub-millimetre steps and stop at the first step at which the obstacle point is
//! inside (SPEC §7.2).
//!
//! It is slow on purpose and shares no geometry with [`super::exact`]: each step
//! rotates the point afresh about the centre of rotation (or shifts it along the
//! velocity) and asks only [`Footprint::contains`].

use super::Twist;
use crate::platform::Footprint;
use nalgebra::{Point2, Rotation2};
use std::f64::consts::TAU;

/// The first step at which the point is inside the footprint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SweepHit {
    /// Time of that step (s).
    pub time_s: f64,
    /// Distance the point has travelled relative to the platform (m).
    pub path_length_m: f64,
}

/// Sweeps the path of `twist` for up to `t_max` seconds, moving the point at most
/// `step` metres relative to the platform per step. The first contact lies at most one
/// step before the returned one.
pub fn first_contact(
    footprint: &Footprint,
    twist: &Twist,
    p: Point2<f64>,
    t_max: f64,
    step: f64,
) -> Option<SweepHit> {
    if footprint.contains(p) {
        return Some(SweepHit {
            time_s: 0.0,
            path_length_m: 0.0,
        });
    }
    if twist.wz == 0.0 {
        let v = nalgebra::Vector2::new(twist.vx, twist.vy);
        let speed = v.norm();
        if speed == 0.0 {
            return None;
        }
        let dt = step / speed;
        let steps = (t_max / dt).ceil() as u64;
        return (1..=steps).find_map(|k| {
            let t = k as f64 * dt;
            footprint.contains(p - v * t).then_some(SweepHit {
                time_s: t,
                path_length_m: speed * t,
            })
        });
    }
    let centre = Point2::new(-twist.vy / twist.wz, twist.vx / twist.wz);
    let r = p - centre;
    let rho = r.norm();
    if rho == 0.0 {
        return None;
    }
    let rate = twist.wz.abs();
    let d_theta = (step / rho).min(1e-3);
    let theta_max = (rate * t_max).min(TAU + d_theta);
    let steps = (theta_max / d_theta).ceil() as u64;
    // In the platform's frame the point turns at −ω.
    let sense = -twist.wz.signum();
    (1..=steps).find_map(|k| {
        let theta = k as f64 * d_theta;
        let q = centre + Rotation2::new(sense * theta) * r;
        footprint.contains(q).then_some(SweepHit {
            time_s: theta / rate,
            path_length_m: rho * theta,
        })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const FOOT: Footprint = Footprint::THESIS;

    #[test]
    fn straight_ahead() {
        let hit = first_contact(
            &FOOT,
            &Twist::new(0.5, 0.0, 0.0),
            Point2::new(1.5, 0.0),
            5.0,
            1e-4,
        )
        .unwrap();
        assert!((hit.path_length_m - 1.207).abs() <= 1e-4);
    }

    #[test]
    fn out_of_reach() {
        let miss = first_contact(
            &FOOT,
            &Twist::new(0.5, 0.0, 0.0),
            Point2::new(1.5, 0.4),
            5.0,
            1e-4,
        );
        assert_eq!(miss, None);
        let spin = first_contact(
            &FOOT,
            &Twist::new(0.0, 0.0, 1.0),
            Point2::new(0.0, 0.6),
            10.0,
            1e-4,
        );
        assert_eq!(spin, None);
    }
}
