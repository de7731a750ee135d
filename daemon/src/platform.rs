//! The platform as the collision models see it: its footprint, its kinematic limits and
//! one rigid pose per sensor, built once from `[platform]` (SPEC §3).
//!
//! The base frame is at the centre of rotation, x forward, y left (REP-103).
//!
//! ```
//! use hapticd::{config::Config, platform::Platform};
//! let platform = Platform::from_config(&Config::default());
//! let p = platform.reading_point(7, 1.0).unwrap(); // sensor 7 looks out at 30°
//! assert!((p.x - (0.29 + 30f64.to_radians().cos())).abs() < 1e-12);
//! ```

use crate::config::{Config, FiringGroup, MAX_SENSORS_IN_RING};
use nalgebra::{Isometry2, Point2, Vector2};

/// The rectangle x ∈ [−back, front], y ∈ [−half_width, half_width].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Footprint {
    /// Centre of rotation to front edge (m).
    pub front: f64,
    /// Centre of rotation to back edge (m), positive.
    pub back: f64,
    /// Half the platform width (m).
    pub half_width: f64,
}

impl Footprint {
    /// The thesis platform's footprint (SPEC §3), the defaults of `[platform]`.
    pub const THESIS: Self = Self {
        front: 0.293,
        back: 0.422,
        half_width: 0.283,
    };

    /// Whether `p` lies inside or on the boundary.
    pub fn contains(&self, p: Point2<f64>) -> bool {
        (-self.back..=self.front).contains(&p.x)
            && (-self.half_width..=self.half_width).contains(&p.y)
    }

    /// The nearest (0 when inside) and the farthest distance of the rectangle from `c`.
    pub fn reach(&self, c: Point2<f64>) -> (f64, f64) {
        let dx = (-self.back - c.x).max(0.0).max(c.x - self.front);
        let dy = (-self.half_width - c.y).max(0.0).max(c.y - self.half_width);
        let far_x = (c.x + self.back).abs().max((self.front - c.x).abs());
        let far_y = (c.y + self.half_width)
            .abs()
            .max((self.half_width - c.y).abs());
        (dx.hypot(dy), far_x.hypot(far_y))
    }

    /// The four corners, counter-clockwise from front-left.
    pub fn corners(&self) -> [Point2<f64>; 4] {
        [
            Point2::new(self.front, self.half_width),
            Point2::new(-self.back, self.half_width),
            Point2::new(-self.back, -self.half_width),
            Point2::new(self.front, -self.half_width),
        ]
    }

    /// Distance from `origin` along the unit vector `dir` to where the ray leaves the
    /// rectangle, or 0 when `origin` is outside it.
    pub fn exit_distance(&self, origin: Point2<f64>, dir: Vector2<f64>) -> f64 {
        if !self.contains(origin) {
            return 0.0;
        }
        let axis = |o: f64, d: f64, lo: f64, hi: f64| {
            if d > 0.0 {
                (hi - o) / d
            } else if d < 0.0 {
                (lo - o) / d
            } else {
                f64::INFINITY
            }
        };
        axis(origin.x, dir.x, -self.back, self.front).min(axis(
            origin.y,
            dir.y,
            -self.half_width,
            self.half_width,
        ))
    }
}

/// One sensor: its number, its pose in the base frame and where its beam leaves the
/// footprint.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensor {
    /// Sensor number, 1 to 12.
    pub id: u8,
    /// Mount point and beam heading: a reading `d` is the point `pose * (d, 0)`.
    pub pose: Isometry2<f64>,
    /// Firing group in the two-group mode.
    pub group: FiringGroup,
    /// Distance along the beam axis from the mount point to the footprint's edge (m);
    /// mount points sit a few millimetres inside the outline.
    pub exit_m: f64,
}

impl Sensor {
    /// Mount point in the base frame.
    pub fn mount(&self) -> Point2<f64> {
        Point2::from(self.pose.translation.vector)
    }

    /// Unit vector of the beam axis in the base frame.
    pub fn axis(&self) -> Vector2<f64> {
        self.pose.rotation * Vector2::x()
    }

    /// The base-frame point at range `d` and angle `bearing` off the axis (rad).
    pub fn point_at(&self, d: f64, bearing: f64) -> Point2<f64> {
        let (s, c) = bearing.sin_cos();
        self.pose * Point2::new(d * c, d * s)
    }
}

/// The platform: footprint, kinematic limits and sensor ring.
#[derive(Debug, Clone, PartialEq)]
pub struct Platform {
    /// The footprint rectangle.
    pub footprint: Footprint,
    /// l1 + l2 (m), the wheel geometry of the thesis's radius relation.
    pub wheel_base: f64,
    /// Top speed, wheel_speed_max · wheel_radius (m/s).
    pub v_max: f64,
    /// Minimum warning time (s).
    pub horizon: f64,
    sensors: [Option<Sensor>; MAX_SENSORS_IN_RING],
}

impl Platform {
    /// Builds the platform of a (validated) configuration.
    pub fn from_config(config: &Config) -> Self {
        let p = &config.platform;
        let footprint = Footprint {
            front: p.front,
            back: p.back,
            half_width: p.width / 2.0,
        };
        let mut sensors = [None; MAX_SENSORS_IN_RING];
        for s in &p.sensors {
            let Some(slot) = sensors.get_mut(usize::from(s.id).wrapping_sub(1)) else {
                continue;
            };
            let pose = Isometry2::new(Vector2::new(s.x, s.y), s.heading_deg.to_radians());
            let mut sensor = Sensor {
                id: s.id,
                pose,
                group: s.group,
                exit_m: 0.0,
            };
            sensor.exit_m = footprint.exit_distance(sensor.mount(), sensor.axis());
            *slot = Some(sensor);
        }
        Self {
            footprint,
            wheel_base: p.l1 + p.l2,
            v_max: p.wheel_speed_max * p.wheel_radius,
            horizon: p.horizon,
            sensors,
        }
    }

    /// The sensor with number `id`, if the ring has it.
    pub fn sensor(&self, id: u8) -> Option<&Sensor> {
        self.sensors
            .get(usize::from(id).wrapping_sub(1))
            .and_then(Option::as_ref)
    }

    /// Every sensor of the ring, in order of number.
    pub fn sensors(&self) -> impl Iterator<Item = &Sensor> {
        self.sensors.iter().flatten()
    }

    /// The base-frame point of a reading `d` on sensor `id`'s beam axis.
    pub fn reading_point(&self, id: u8, d: f64) -> Option<Point2<f64>> {
        self.sensor(id).map(|s| s.point_at(d, 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reach_is_the_nearest_and_farthest_distance() {
        let f = Footprint {
            front: 1.0,
            back: 1.0,
            half_width: 0.5,
        };
        assert_eq!(f.reach(Point2::new(0.0, 0.0)), (0.0, 1.25f64.sqrt()));
        let (near, far) = f.reach(Point2::new(3.0, 2.5));
        assert!((near - 8f64.sqrt()).abs() < 1e-12);
        assert!((far - (16.0f64 + 9.0).sqrt()).abs() < 1e-12);
        assert_eq!(f.reach(Point2::new(0.0, -2.0)).0, 1.5);
    }

    #[test]
    fn thesis_platform_numbers() {
        let p = Platform::from_config(&Config::default());
        assert!((p.v_max - 0.829_375).abs() < 1e-12);
        assert!((p.wheel_base - 0.439).abs() < 1e-12);
        assert_eq!(p.sensors().count(), 12);
    }

    #[test]
    fn every_mount_is_on_or_inside_the_outline_and_looks_out() {
        let p = Platform::from_config(&Config::default());
        for s in p.sensors() {
            assert!(p.footprint.contains(s.mount()), "sensor {}", s.id);
            assert!(
                s.exit_m < 0.01,
                "sensor {} exits after {} m",
                s.id,
                s.exit_m
            );
            let beyond = s.point_at(s.exit_m + 1e-6, 0.0);
            assert!(!p.footprint.contains(beyond), "sensor {}", s.id);
        }
    }

    #[test]
    fn a_reading_becomes_a_base_frame_point() {
        let p = Platform::from_config(&Config::default());
        // Sensor 1 at (−0.42, −0.28) looks out at −150°.
        let q = p.reading_point(1, 2.0).unwrap();
        let phi = (-150f64).to_radians();
        assert!((q.x - (-0.42 + 2.0 * phi.cos())).abs() < 1e-12);
        assert!((q.y - (-0.28 + 2.0 * phi.sin())).abs() < 1e-12);
        assert!(p.reading_point(13, 1.0).is_none());
        assert!(p.reading_point(0, 1.0).is_none());
    }
}
