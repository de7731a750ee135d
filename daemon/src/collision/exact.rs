//! The exact model (SPEC §7.2): the first contact between the footprint and an obstacle
//! point, in closed form, for a twist held constant over the horizon.
//!
//! In the platform's frame a fixed obstacle point p circles the instantaneous centre of
//! rotation c = (−v_y/ω, v_x/ω) at the rate −ω. Intersecting that circle with the four
//! edges of the footprint gives every rotation at which p crosses the outline; the
//! smallest is the first contact. The path length is the arc ρ·θ that the hitting
//! point of the platform travels, measured from that point and not from the line
//! through the centre as the thesis does. Straight motion is the same rule with a ray,
//! used where the radius is so large that the two agree to well under a micrometre.

use super::{Assessment, Bound, CollisionModel, SweptPath, Twist};
use crate::platform::Footprint;
use nalgebra::{Point2, Vector2};
use std::f64::consts::TAU;

/// Beyond this radius of motion (m) the arc is treated as a straight line. Over the
/// few metres of a horizon, arc and chord then differ by less than x²/(2R) ≈ 10 µm.
pub const STRAIGHT_RADIUS: f64 = 1.0e6;

/// The exact model for one footprint.
#[derive(Debug, Clone, PartialEq)]
pub struct ExactModel {
    /// The footprint rectangle.
    pub footprint: Footprint,
    /// Obstacles reachable within this time (s) are in the path.
    pub horizon: f64,
}

impl ExactModel {
    /// The exact model of a footprint and warning time.
    pub fn new(footprint: Footprint, horizon: f64) -> Self {
        Self { footprint, horizon }
    }
}

/// How the platform moves under one twist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Motion {
    /// Not moving, or a non-finite twist: nothing is in the path.
    Stationary,
    /// Translation only (or a radius beyond [`STRAIGHT_RADIUS`]).
    Straight {
        /// Velocity of the platform (m/s).
        velocity: Vector2<f64>,
    },
    /// Rotation about the instantaneous centre.
    Arc {
        /// The instantaneous centre of rotation in the base frame.
        centre: Point2<f64>,
        /// The yaw rate (rad/s), non-zero.
        wz: f64,
        /// Nearest and farthest distance of the footprint from the centre (m).
        reach: (f64, f64),
    },
}

/// The exact model's prepared path for one twist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExactPath {
    /// The motion over the horizon.
    pub motion: Motion,
    /// The footprint.
    pub footprint: Footprint,
    /// The warning time (s).
    pub horizon: f64,
    twist: Twist,
}

impl CollisionModel for ExactModel {
    type Path = ExactPath;

    fn path(&self, twist: &Twist) -> ExactPath {
        let velocity = Vector2::new(twist.vx, twist.vy);
        let speed = velocity.norm();
        let motion = if !twist.is_finite() || (speed == 0.0 && twist.wz == 0.0) {
            Motion::Stationary
        } else if speed > twist.wz.abs() * STRAIGHT_RADIUS {
            Motion::Straight { velocity }
        } else {
            let centre = Point2::new(-twist.vy / twist.wz, twist.vx / twist.wz);
            Motion::Arc {
                centre,
                wz: twist.wz,
                reach: self.footprint.reach(centre),
            }
        };
        ExactPath {
            motion,
            footprint: self.footprint,
            horizon: self.horizon,
            twist: *twist,
        }
    }
}

impl ExactPath {
    /// Velocity of the platform point `q` in the base frame, v + ω × q.
    pub fn point_velocity(&self, q: Point2<f64>) -> Vector2<f64> {
        let t = &self.twist;
        Vector2::new(t.vx - t.wz * q.y, t.vy + t.wz * q.x)
    }

    fn contact(&self, p: Point2<f64>, contact: Point2<f64>, time: f64, speed: f64) -> Assessment {
        let v = self.point_velocity(contact);
        let norm = v.norm();
        Assessment {
            in_path: time <= self.horizon,
            path_length_m: Some(speed * time),
            ttc_s: Some(time),
            approach_speed_mps: Some(speed),
            contact: Some(contact),
            direction: (norm > 0.0).then(|| v / norm),
            inside: time == 0.0 && self.footprint.contains(p),
        }
    }

    fn straight(&self, p: Point2<f64>, velocity: Vector2<f64>) -> Assessment {
        // p(t) = p − v·t; the times at which it is inside each slab of the rectangle.
        let f = &self.footprint;
        let slab = |p: f64, v: f64, lo: f64, hi: f64| -> Option<(f64, f64)> {
            if v == 0.0 {
                (lo..=hi)
                    .contains(&p)
                    .then_some((f64::NEG_INFINITY, f64::INFINITY))
            } else {
                let (a, b) = ((p - hi) / v, (p - lo) / v);
                Some((a.min(b), a.max(b)))
            }
        };
        let (Some((x0, x1)), Some((y0, y1))) = (
            slab(p.x, velocity.x, -f.back, f.front),
            slab(p.y, velocity.y, -f.half_width, f.half_width),
        ) else {
            return Assessment::NEVER;
        };
        let (enter, exit) = (x0.max(y0), x1.min(y1));
        if enter > exit || exit < 0.0 {
            return Assessment::NEVER;
        }
        let time = enter.max(0.0);
        self.contact(p, p - velocity * time, time, velocity.norm())
    }

    fn arc(&self, p: Point2<f64>, centre: Point2<f64>, wz: f64, reach: (f64, f64)) -> Assessment {
        let r = p - centre;
        let rho = r.norm();
        let rate = wz.abs();
        if self.footprint.contains(p) {
            return self.contact(p, p, 0.0, rho * rate);
        }
        // A circle that passes wholly inside the outline's nearest point to the centre,
        // or wholly outside its farthest corner, never meets it.
        if !(reach.0 <= rho && rho <= reach.1) {
            return Assessment::NEVER;
        }
        // p's angle about the centre falls at the rate ω. For a crossing point u (taken
        // from the centre, |u| = ρ) the rotation θ that carries r onto u has
        // ρ²·cos θ = u·r and ρ²·sin θ = sign(ω)·(u × r). Candidates are ordered by a
        // pseudo-angle monotone in θ ∈ [0, 2π), so only the first needs an atan2.
        let sense = wz.signum();
        let mut best: Option<(f64, Vector2<f64>, f64, f64)> = None;
        let mut consider = |u: Vector2<f64>| {
            let cos = u.dot(&r);
            let sin = sense * (u.x * r.y - u.y * r.x);
            let scale = rho * rho;
            let pseudo = if sin >= 0.0 {
                1.0 - cos / scale
            } else {
                3.0 + cos / scale
            };
            if best.is_none_or(|(b, ..)| pseudo < b) {
                best = Some((pseudo, u, sin, cos));
            }
        };
        let f = &self.footprint;
        // Vertical edges x = const over y ∈ [−w/2, w/2], horizontal ones the other way.
        for (edge, lo, hi, vertical) in [
            (f.front, -f.half_width, f.half_width, true),
            (-f.back, -f.half_width, f.half_width, true),
            (f.half_width, -f.back, f.front, false),
            (-f.half_width, -f.back, f.front, false),
        ] {
            let (c_across, c_along) = if vertical {
                (centre.x, centre.y)
            } else {
                (centre.y, centre.x)
            };
            let d = edge - c_across;
            // ρ² − d², factored for precision at large radii.
            let disc = (rho - d) * (rho + d);
            if disc.is_nan() || disc < 0.0 {
                continue;
            }
            let h = disc.sqrt();
            for offset in [-h, h] {
                if (lo..=hi).contains(&(c_along + offset)) {
                    consider(if vertical {
                        Vector2::new(d, offset)
                    } else {
                        Vector2::new(offset, d)
                    });
                }
            }
        }
        let Some((_, u, sin, cos)) = best else {
            return Assessment::NEVER;
        };
        let theta = sin.atan2(cos).rem_euclid(TAU);
        let mut a = self.contact(p, centre + u, theta / rate, rho * rate);
        a.path_length_m = Some(rho * theta);
        a
    }
}

impl SweptPath for ExactPath {
    fn assess(&self, p: Point2<f64>) -> Assessment {
        if !(p.x.is_finite() && p.y.is_finite()) {
            return Assessment::NEVER;
        }
        match self.motion {
            Motion::Stationary => Assessment::NEVER,
            Motion::Straight { velocity } => self.straight(p, velocity),
            Motion::Arc { centre, wz, reach } => self.arc(p, centre, wz, reach),
        }
    }

    /// Straight: a point in the path is a footprint point carried along `v·t`, t in
    /// [0, horizon], so it lies within the distance from the segment's middle of the
    /// farthest corner at either end of it. On an arc: within the farthest corner's distance
    /// of the centre (`reach.1`; a point farther is never met, and the footprint lies
    /// inside it).
    fn bound(&self) -> Option<Bound> {
        Some(match self.motion {
            Motion::Stationary => Bound {
                centre: Point2::origin(),
                radius: 0.0,
            },
            Motion::Straight { velocity } => {
                // The swept region is the footprint carried along the segment, a convex
                // polygon whose vertices are the corners at either end: the farthest of
                // them from the segment's middle bounds it.
                let half = velocity * (self.horizon / 2.0);
                let radius = self
                    .footprint
                    .corners()
                    .iter()
                    .flat_map(|c| [(c.coords + half).norm(), (c.coords - half).norm()])
                    .fold(0.0, f64::max);
                Bound {
                    centre: Point2::from(half),
                    radius,
                }
            }
            Motion::Arc { centre, reach, .. } => Bound {
                centre,
                radius: reach.1,
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const FOOT: Footprint = Footprint::THESIS;

    fn assess(vx: f64, vy: f64, wz: f64, x: f64, y: f64) -> Assessment {
        ExactModel::new(FOOT, 5.0)
            .path(&Twist::new(vx, vy, wz))
            .assess(Point2::new(x, y))
    }

    #[test]
    fn straight_ahead_is_measured_from_the_front_edge() {
        let a = assess(0.5, 0.0, 0.0, 1.5, 0.1);
        assert!(a.in_path);
        assert!((a.path_length_m.unwrap() - 1.207).abs() < 1e-12);
        assert!((a.ttc_s.unwrap() - 1.207 / 0.5).abs() < 1e-12);
        assert_eq!(a.approach_speed_mps, Some(0.5));
        assert!((a.contact.unwrap() - Point2::new(FOOT.front, 0.1)).norm() < 1e-12);
        assert_eq!(a.direction, Some(Vector2::x()));
    }

    #[test]
    fn reverse_meets_the_back_edge() {
        let a = assess(-0.4, 0.0, 0.0, -1.422, -0.2);
        assert!(a.in_path);
        assert!((a.path_length_m.unwrap() - 1.0).abs() < 1e-12);
        assert_eq!(a.direction, Some(-Vector2::x()));
    }

    #[test]
    fn beyond_the_horizon_keeps_its_numbers() {
        let a = assess(0.2, 0.0, 0.0, 2.0, 0.0);
        assert!(!a.in_path);
        assert!((a.ttc_s.unwrap() - (2.0 - 0.293) / 0.2).abs() < 1e-12);
    }

    #[test]
    fn beside_the_path_is_never_reached() {
        assert_eq!(assess(0.5, 0.0, 0.0, 1.5, 0.5), Assessment::NEVER);
        assert_eq!(assess(0.5, 0.0, 0.0, -1.5, 0.0), Assessment::NEVER);
    }

    #[test]
    fn sideways_motion_counts() {
        let a = assess(0.0, 0.3, 0.0, 0.0, 1.283);
        assert!(a.in_path);
        assert!((a.path_length_m.unwrap() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn spinning_in_place_reaches_a_point_by_the_corner() {
        // A point at radius 0.45 m, less than the corner radii (0.408 front, 0.506 back):
        // only the rear corners sweep it.
        let p = Point2::new(0.0, -0.45);
        let a = ExactModel::new(FOOT, 5.0)
            .path(&Twist::new(0.0, 0.0, 1.0))
            .assess(p);
        assert!(a.in_path);
        let contact = a.contact.unwrap();
        assert!((contact.coords.norm() - 0.45).abs() < 1e-12);
        assert!(
            (contact.y + FOOT.half_width).abs() < 1e-12 || (contact.x + FOOT.back).abs() < 1e-12
        );
        // Turning left, the point moves clockwise in the platform frame and meets the
        // side edge y = −w/2 behind the centre: angle from −90° to atan2(−0.283, x<0).
        let phi = (-FOOT.half_width).atan2(-(0.45f64.powi(2) - FOOT.half_width.powi(2)).sqrt());
        let theta = (-std::f64::consts::FRAC_PI_2 - phi).rem_euclid(TAU);
        assert!(
            (a.path_length_m.unwrap() - 0.45 * theta).abs() < 1e-12,
            "{a:?}"
        );
    }

    #[test]
    fn inside_is_contact_now_and_standing_still_is_nothing() {
        let a = assess(0.3, 0.0, 0.2, 0.1, 0.1);
        assert!(a.inside && a.in_path);
        assert_eq!(a.path_length_m, Some(0.0));
        assert_eq!(assess(0.0, 0.0, 0.0, 0.1, 0.1), Assessment::NEVER);
        assert_eq!(assess(f64::NAN, 0.0, 0.0, 1.0, 0.0), Assessment::NEVER);
        assert_eq!(assess(0.3, 0.0, 0.0, f64::INFINITY, 0.0), Assessment::NEVER);
    }

    #[test]
    fn arc_and_ray_agree_where_they_meet() {
        let r = STRAIGHT_RADIUS;
        let (v, p) = (0.5, Point2::new(1.5, 0.05));
        let model = ExactModel::new(FOOT, 5.0);
        let just_arc = model.path(&Twist::new(v, 0.0, v / (r * 0.999))).assess(p);
        let just_ray = model.path(&Twist::new(v, 0.0, v / (r * 1.001))).assess(p);
        assert!(matches!(
            model.path(&Twist::new(v, 0.0, v / (r * 0.999))).motion,
            Motion::Arc { .. }
        ));
        assert!(matches!(
            model.path(&Twist::new(v, 0.0, v / (r * 1.001))).motion,
            Motion::Straight { .. }
        ));
        let gap = (just_arc.path_length_m.unwrap() - just_ray.path_length_m.unwrap()).abs();
        assert!(gap < 1e-6, "{gap}");
    }

    proptest::proptest! {
        /// No point outside a path's bound is in the path: random twists (straight,
        /// arcs of every radius, spins, standing still) and points around the platform,
        /// about the bound's edge, or where a corner of the footprint gets to within the
        /// horizon (the farthest points of the path, where a bound too tight fails).
        #[test]
        fn every_point_in_the_path_lies_within_its_bound(
            vx in -1.5f64..1.5,
            vy in -1.5f64..1.5,
            wz in -3.0f64..3.0,
            kind in 0u8..5,
            x in -8.0f64..8.0,
            y in -8.0f64..8.0,
            mode in 0u8..3,
            s in 0.5f64..1.5,
            phi in 0.0f64..TAU,
            corner in 0usize..4,
            // The ends of the horizon, where the farthest points are, or between.
            u in proptest::prop_oneof![proptest::strategy::Just(0.0), proptest::strategy::Just(0.999), 0.0f64..0.999],
        ) {
            // Straight, spinning in place, a sideways arc, nearly straight (an arc a
            // kilometre or more across, or beyond the straight radius), or any twist.
            let twist = match kind {
                0 => Twist::new(vx, vy, 0.0),
                1 => Twist::new(0.0, 0.0, wz),
                2 => Twist::new(0.0, vy, wz),
                3 => Twist::new(vx, vy, vx.abs().max(0.01) * wz.signum() * 1e-5 * (1.0 + wz.abs() * 33.0)),
                _ => Twist::new(vx, vy, wz),
            };
            let path = ExactModel::new(FOOT, 5.0).path(&twist);
            let bound = path.bound().expect("the exact model bounds its paths");
            let c = FOOT.corners()[corner];
            let p = match (mode, path.motion) {
                (1, _) => bound.centre + bound.radius * s * Vector2::new(phi.cos(), phi.sin()),
                // The corner where the footprint has it after u of the horizon.
                (2, Motion::Straight { velocity }) => c + velocity * (5.0 * u),
                (2, Motion::Arc { centre, wz, .. }) => {
                    let turn = nalgebra::Rotation2::new(wz * 5.0 * u);
                    centre + turn * (c - centre)
                }
                _ => Point2::new(x, y),
            };
            if path.assess(p).in_path {
                // Within rounding of the disc's own size.
                let margin = 1e-9 * (1.0 + bound.radius);
                proptest::prop_assert!(bound.holds(p, margin), "{p:?} in the path of {twist:?}, outside {bound:?}");
            }
        }
    }
}
