//! The thesis reference model (SPEC §7.1): the 2018 thesis's collision area and path
//! length, reproduced exactly, simplifications and errors included.
//!
//! The radius of motion comes from v_x alone (the wheels are assumed to turn at full
//! speed); the area is an annulus sector about the centre of rotation; the path
//! length is the arc `|θ|·r` from the line through that centre. Its errors are what
//! [`super::exact`] corrects, and the tests show both side by side.

use super::{Assessment, CollisionModel, SweptPath, Twist};
use crate::platform::Platform;
use nalgebra::{Point2, Vector2};
use std::f64::consts::{PI, TAU};

/// Margin by which θ_max stays short of θ_min when the area would close a full circle.
const FULL_CIRCLE_MARGIN: f64 = 0.01;

/// The thesis model for one platform.
#[derive(Debug, Clone, PartialEq)]
pub struct ThesisModel {
    /// h1: centre of rotation to front edge (m).
    pub front: f64,
    /// h2: centre of rotation to back edge (m).
    pub back: f64,
    /// w: platform width (m).
    pub width: f64,
    /// l1 + l2 (m).
    pub wheel_base: f64,
    /// v_max (m/s).
    pub v_max: f64,
    /// t: warning time (s).
    pub horizon: f64,
}

/// The thesis's quadrant of motion (by the signs of v_x and ω_z).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quadrant {
    /// v_x > 0, ω_z > 0: forward, turning left; centre at +y.
    Q1 = 1,
    /// v_x < 0, ω_z < 0: backward; centre at +y.
    Q2 = 2,
    /// v_x < 0, ω_z > 0: backward; centre at −y.
    Q3 = 3,
    /// v_x > 0, ω_z < 0: forward, turning right; centre at −y.
    Q4 = 4,
}

impl Quadrant {
    /// The quadrant of a twist; `None` when v_x = 0 (the thesis has no motion then).
    /// The thesis leaves ω_z = 0 undefined; it is taken as positive here, which picks
    /// the left-hand circle its radius relation always implies.
    pub fn of(vx: f64, wz: f64) -> Option<Self> {
        let left = wz >= 0.0 || wz.is_nan();
        if vx > 0.0 {
            Some(if left { Self::Q1 } else { Self::Q4 })
        } else if vx < 0.0 {
            Some(if left { Self::Q3 } else { Self::Q2 })
        } else {
            None
        }
    }

    /// The quadrant with number 1 to 4.
    pub fn from_number(n: u8) -> Option<Self> {
        match n {
            1 => Some(Self::Q1),
            2 => Some(Self::Q2),
            3 => Some(Self::Q3),
            4 => Some(Self::Q4),
            _ => None,
        }
    }

    /// Whether the platform moves forward (quadrants 1 and 4).
    pub fn forward(self) -> bool {
        matches!(self, Self::Q1 | Self::Q4)
    }

    /// Whether the centre of rotation is on the left, at (0, +r_cor) (quadrants 1 and 2).
    pub fn centre_left(self) -> bool {
        matches!(self, Self::Q1 | Self::Q2)
    }
}

/// The collision area of one twist, and how the thesis judges points against it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisArea {
    /// Quadrant of motion.
    pub quadrant: Quadrant,
    /// Radius of motion (m).
    pub r_cor: f64,
    /// Inner radius of the area (m).
    pub r_min: f64,
    /// Outer radius of the area (m).
    pub r_max: f64,
    /// Angle where the area starts behind the platform (rad).
    pub theta_min: f64,
    /// Angle the platform reaches within the horizon (rad), limited short of a full circle.
    pub theta_max: f64,
    /// |v_x| (m/s), from which the thesis's own rotation rate |v_x|/r_cor follows.
    pub speed: f64,
}

/// Where the thesis puts a point: its radius and angle about the centre of rotation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisPolar {
    /// Distance from the centre of rotation (m).
    pub radius: f64,
    /// Angle from the line through the centre, by the thesis's tables (rad).
    pub angle: f64,
}

impl ThesisModel {
    /// The thesis model of `platform`.
    pub fn new(platform: &Platform) -> Self {
        let f = platform.footprint;
        Self {
            front: f.front,
            back: f.back,
            width: 2.0 * f.half_width,
            wheel_base: platform.wheel_base,
            v_max: platform.v_max,
            horizon: platform.horizon,
        }
    }

    /// r_cor = |v_x|·(l1+l2) / (v_max − |v_x|). At or beyond v_max the relation has no
    /// finite answer; the radius is then infinite.
    pub fn r_cor(&self, vx: f64) -> f64 {
        let v = vx.abs();
        if v >= self.v_max {
            f64::INFINITY
        } else {
            v * self.wheel_base / (self.v_max - v)
        }
    }

    /// |v_x| = r_cor·v_max / (r_cor + l1 + l2), the inverse of [`Self::r_cor`].
    pub fn speed_for(&self, r_cor: f64) -> f64 {
        r_cor * self.v_max / (r_cor + self.wheel_base)
    }

    /// The collision area of a twist; `None` when the platform does not translate
    /// (v_x = 0, or a non-finite input), where the thesis has no area.
    pub fn area(&self, vx: f64, wz: f64) -> Option<ThesisArea> {
        if !vx.is_finite() || wz.is_nan() {
            return None;
        }
        let quadrant = Quadrant::of(vx, wz)?;
        let r_cor = self.r_cor(vx);
        r_cor
            .is_finite()
            .then(|| self.area_at(r_cor, quadrant, vx.abs()))
    }

    /// The collision area for a given radius and quadrant, with v_x from the radius
    /// relation (the thesis's second table).
    pub fn area_for_radius(&self, r_cor: f64, quadrant: Quadrant) -> Option<ThesisArea> {
        (r_cor.is_finite() && r_cor > 0.0)
            .then(|| self.area_at(r_cor, quadrant, self.speed_for(r_cor)))
    }

    fn area_at(&self, r_cor: f64, quadrant: Quadrant, speed: f64) -> ThesisArea {
        let (h1, h2, w) = (self.front, self.back, self.width);
        let r_min = (r_cor - w / 2.0).max(0.0);
        let r_max = (h2 * h2 + (r_cor + w / 2.0).powi(2)).sqrt();
        let sweep = speed * self.horizon / r_cor;
        let (theta_min, theta_max) = if quadrant.forward() {
            let theta_min = TAU - (h2 / r_max).asin();
            let theta_max = if sweep > theta_min {
                theta_min - FULL_CIRCLE_MARGIN
            } else {
                sweep
            };
            (theta_min, theta_max)
        } else {
            let r_p3 = ((r_cor + w / 2.0).powi(2) + h1 * h1).sqrt();
            let theta_min = -TAU + (h1 / r_p3).asin();
            let theta_max = if sweep > theta_min.abs() {
                theta_min + FULL_CIRCLE_MARGIN
            } else {
                -sweep
            };
            (theta_min, theta_max)
        };
        ThesisArea {
            quadrant,
            r_cor,
            r_min,
            r_max,
            theta_min,
            theta_max,
            speed,
        }
    }
}

impl ThesisArea {
    /// The radius and angle of a point, from the thesis's expressions a–f and its two
    /// tables (quadrant of motion by obstacle quadrant, for r_cor > |y| and r_cor < |y|).
    pub fn polar(&self, p: Point2<f64>) -> ThesisPolar {
        let (x, y, r) = (p.x, p.y, self.r_cor);
        let (ax, ay) = (x.abs(), y.abs());
        let a = (x * x + (r - ay).powi(2)).sqrt();
        let b = (x * x + (ay - r).powi(2)).sqrt();
        let c = (x * x + (ay + r).powi(2)).sqrt();
        let d = (ax / (r - ay)).atan();
        let e = (ax / (ay - r)).atan();
        let f = (ax / (ay + r)).atan();
        // Obstacle quadrant, counter-clockwise from x > 0, y > 0; points on an axis
        // go to the quadrant on their counter-clockwise side.
        let q = match (x >= 0.0, y >= 0.0) {
            (true, true) => 1,
            (false, true) => 2,
            (false, false) => 3,
            (true, false) => 4,
        };
        let near = r > ay;
        // The obstacle is on the same side as the centre of rotation.
        let same_side = (q <= 2) == self.quadrant.centre_left();
        let radius = match (same_side, near) {
            (true, true) => a,
            (true, false) => b,
            (false, _) => c,
        };
        use Quadrant::*;
        let angle = match (self.quadrant, near, q) {
            (Q1, true, 1) => d,
            (Q1, true, 2) => TAU - d,
            (Q1, false, 1) => PI - e,
            (Q1, false, 2) => PI + e,
            (Q1, _, 3) => TAU - f,
            (Q1, _, _) => f,
            (Q2, true, 1) => -TAU + d,
            (Q2, true, 2) => -d,
            (Q2, false, 1) => -PI - e,
            (Q2, false, 2) => -PI + e,
            (Q2, _, 3) => -f,
            (Q2, _, _) => -TAU + f,
            (Q3, _, 1) => -TAU + f,
            (Q3, _, 2) => -f,
            (Q3, true, 3) => -d,
            (Q3, true, _) => -TAU + d,
            (Q3, false, 3) => -PI + e,
            (Q3, false, _) => -PI - e,
            (Q4, _, 1) => f,
            (Q4, _, 2) => TAU - f,
            (Q4, true, 3) => TAU - d,
            (Q4, true, _) => d,
            (Q4, false, 3) => PI + e,
            (Q4, false, _) => PI - e,
        };
        ThesisPolar { radius, angle }
    }

    /// The thesis's "in the area" test, with "or" where its text prints "and" (the area
    /// wraps through 0, and its own tables follow "or").
    pub fn in_area(&self, polar: ThesisPolar) -> bool {
        let ThesisPolar { radius, angle } = polar;
        let in_ring = self.r_min < radius && radius < self.r_max;
        let in_sector = if self.quadrant.forward() {
            angle < self.theta_max || angle > self.theta_min
        } else {
            angle > self.theta_max || angle < self.theta_min
        };
        in_ring && in_sector
    }

    /// The thesis's path length, l = |θ|·r: an arc that starts on the line through the
    /// centre of rotation.
    pub fn path_length(polar: ThesisPolar) -> f64 {
        polar.angle.abs() * polar.radius
    }

    /// The centre of rotation in the base frame.
    pub fn centre(&self) -> Point2<f64> {
        let sign = if self.quadrant.centre_left() {
            1.0
        } else {
            -1.0
        };
        Point2::new(0.0, sign * self.r_cor)
    }

    /// The thesis's rotation rate, |v_x|/r_cor (rad/s), implied by θ_max = |v_x|·t/r_cor.
    pub fn rate(&self) -> f64 {
        self.speed / self.r_cor
    }
}

/// The thesis model's prepared path: an area, or nothing when the platform stands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ThesisPath(pub Option<ThesisArea>);

impl SweptPath for ThesisPath {
    /// Judges a point as the thesis does. The thesis has no time to collision; the one
    /// given here is implied by its own kinematics, |θ| over the rate |v_x|/r_cor, and
    /// the contact is the obstacle point itself (the thesis does not say which part of
    /// the platform hits).
    fn assess(&self, p: Point2<f64>) -> Assessment {
        let Some(area) = &self.0 else {
            return Assessment::NEVER;
        };
        let polar = area.polar(p);
        let rate = area.rate();
        let path = ThesisArea::path_length(polar);
        // The platform turns counter-clockwise about a left-hand centre going forward,
        // so the platform point at p moves along ±(ẑ × (p − c)).
        let turn = if area.quadrant.forward() == area.quadrant.centre_left() {
            1.0
        } else {
            -1.0
        };
        let r = p - area.centre();
        let direction = Vector2::new(-r.y, r.x) * turn;
        let norm = direction.norm();
        Assessment {
            in_path: area.in_area(polar),
            path_length_m: path.is_finite().then_some(path),
            ttc_s: Some(polar.angle.abs() / rate).filter(|t| t.is_finite()),
            approach_speed_mps: Some(polar.radius * rate).filter(|v| v.is_finite()),
            contact: Some(p),
            direction: (norm > 0.0).then(|| direction / norm),
            inside: false,
        }
    }
}

impl CollisionModel for ThesisModel {
    type Path = ThesisPath;

    fn path(&self, twist: &Twist) -> ThesisPath {
        ThesisPath(self.area(twist.vx, twist.wz))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn model() -> ThesisModel {
        ThesisModel::new(&Platform::from_config(&Config::default()))
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn first_table_in_every_quadrant() {
        let m = model();
        for (vx, wz, forward) in [
            (0.4, 0.4, true),
            (0.4, -0.4, true),
            (-0.4, -0.4, false),
            (-0.4, 0.4, false),
        ] {
            let a = m.area(vx, wz).unwrap();
            assert!(close(a.r_cor, 0.4090, 0.002), "{a:?}");
            assert!(close(a.r_min, 0.1260, 0.002), "{a:?}");
            assert!(close(a.r_max, 0.8105, 0.002), "{a:?}");
            let (tmin, tmax) = if forward {
                (5.7356, 4.8904)
            } else {
                (-5.8826, -4.8904)
            };
            assert!(close(a.theta_min, tmin, 0.01), "{a:?}");
            assert!(close(a.theta_max, tmax, 0.01), "{a:?}");
        }
    }

    #[test]
    #[allow(clippy::approx_constant)] // −6.280 is the thesis table's θ_min, not −τ
    fn second_table_by_radius() {
        let m = model();
        // r_cor, r_min, r_max, θ_min fwd, θ_max fwd, θ_min bwd, θ_max bwd
        let rows = [
            (0.01, 0.0, 0.514, 5.319, 5.309, -5.498, -5.488),
            (0.3, 0.017, 0.720, 5.657, 5.611, -5.817, -5.611),
            (1.0, 0.717, 1.350, 5.965, 2.882, -6.059, -2.882),
            (10.0, 9.717, 10.291, 6.242, 0.397, -6.255, -0.397),
            (100.0, 99.717, 100.284, 6.279, 0.041, -6.280, -0.041),
        ];
        for (r, rmin, rmax, fmin, fmax, bmin, bmax) in rows {
            let fwd = m.area_for_radius(r, Quadrant::Q1).unwrap();
            let bwd = m.area_for_radius(r, Quadrant::Q2).unwrap();
            for a in [&fwd, &bwd] {
                assert!(close(a.r_min, rmin, 0.002), "{a:?}");
                assert!(close(a.r_max, rmax, 0.002), "{a:?}");
            }
            assert!(close(fwd.theta_min, fmin, 0.01), "{fwd:?}");
            assert!(close(fwd.theta_max, fmax, 0.01), "{fwd:?}");
            assert!(close(bwd.theta_min, bmin, 0.01), "{bwd:?}");
            assert!(close(bwd.theta_max, bmax, 0.01), "{bwd:?}");
        }
        let q4 = m.area_for_radius(2.0, Quadrant::Q4).unwrap();
        assert!(close(q4.r_min, 1.717, 0.002));
        assert!(close(q4.r_max, 2.321, 0.002));
        assert!(close(q4.theta_min, 6.100, 0.01));
        assert!(close(q4.theta_max, 1.700, 0.01));
    }

    /// The point at `angle` and `radius` about a quadrant-4 centre, in the thesis's
    /// convention (angle from the line through the centre, towards +x).
    fn q4_point(area: &ThesisArea, angle: f64, radius: f64) -> Point2<f64> {
        Point2::new(radius * angle.sin(), radius * angle.cos() - area.r_cor)
    }

    #[test]
    fn path_lengths_at_r_cor_2_in_quadrant_4() {
        let area = model().area_for_radius(2.0, Quadrant::Q4).unwrap();
        let angle = area.theta_max - 0.01;
        let radii = [
            area.r_min + 0.01,
            (area.r_min + area.r_max) / 2.0,
            area.r_max - 0.01,
        ];
        let expected = [2.919, 3.413, 3.907];
        for (radius, want) in radii.into_iter().zip(expected) {
            let polar = area.polar(q4_point(&area, angle, radius));
            assert!(close(polar.radius, radius, 1e-9), "{polar:?}");
            assert!(close(polar.angle, angle, 1e-9), "{polar:?}");
            assert!(area.in_area(polar));
            assert!(close(ThesisArea::path_length(polar), want, 0.002));
        }
        let path = ThesisPath(Some(area));
        let nearest = radii
            .iter()
            .map(|&r| {
                path.assess(q4_point(&area, angle, r))
                    .path_length_m
                    .unwrap()
            })
            .fold(f64::INFINITY, f64::min);
        assert!(close(nearest, 2.919, 0.002));
    }

    #[test]
    fn angles_follow_the_rotation_about_the_centre() {
        // In every quadrant the table's angle is the rotation (signed by the thesis's
        // convention: negative backwards) that carries the line through the centre onto
        // the point, for points on either side and beyond the centre.
        let m = model();
        for q in [Quadrant::Q1, Quadrant::Q2, Quadrant::Q3, Quadrant::Q4] {
            let area = m.area_for_radius(1.0, q).unwrap();
            let c = area.centre();
            for p in [
                (0.5, 0.3),
                (-0.5, 0.3),
                (-0.5, -0.3),
                (0.5, -0.3),
                (0.4, 1.7),
                (0.4, -1.7),
                (-0.4, 1.7),
                (-0.4, -1.7),
            ] {
                let p = Point2::new(p.0, p.1);
                let polar = area.polar(p);
                assert!(close(polar.radius, (p - c).norm(), 1e-12));
                // Rotate the origin's ray from c by the angle, in the platform's sense.
                let sense = if q.forward() == q.centre_left() {
                    1.0
                } else {
                    -1.0
                };
                let rot = nalgebra::Rotation2::new(sense * polar.angle.abs());
                let start = (Point2::origin() - c).normalize();
                let reached = c + rot * start * polar.radius;
                assert!((reached - p).norm() < 1e-9, "{q:?} {p:?} {polar:?}");
                if q.forward() {
                    assert!((0.0..TAU).contains(&polar.angle));
                } else {
                    assert!((-TAU..=0.0).contains(&polar.angle));
                }
            }
        }
    }

    #[test]
    fn standing_still_has_no_area() {
        let m = model();
        assert!(m.area(0.0, 0.5).is_none());
        assert!(m.area(f64::NAN, 0.5).is_none());
        assert_eq!(
            m.path(&Twist::new(0.0, 0.0, 1.0))
                .assess(Point2::new(0.5, 0.0)),
            Assessment::NEVER
        );
    }
}
