//! `[platform]` and `[sonar]`: the thesis platform's geometry, kinematics and sensor
//! ring (SPEC §3), and the MB1000's range limits and beam patterns (SPEC §4).

use super::Validator;
use serde::{Deserialize, Serialize};

/// `[platform]`: the footprint, the kinematics and the sensor poses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlatformConfig {
    /// Centre of rotation to front edge, h1 (m).
    pub front: f64,
    /// Centre of rotation to back edge, h2 (m).
    pub back: f64,
    /// Platform width, w (m); the sides are at y = ±w/2.
    pub width: f64,
    /// Mecanum wheel radius, R (m).
    pub wheel_radius: f64,
    /// Wheel geometry l1 (m).
    pub l1: f64,
    /// Wheel geometry l2 (m).
    pub l2: f64,
    /// Maximum wheel speed (rad/s); v_max = wheel_speed_max · wheel_radius.
    pub wheel_speed_max: f64,
    /// Minimum warning time (s): obstacles reachable within it are in the path.
    pub horizon: f64,
    /// The sensor ring, one entry per sensor.
    pub sensors: Vec<SensorConfig>,
}

/// The firing group of a sensor in the default two-group mode (SPEC §3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FiringGroup {
    /// Fires first.
    A,
    /// Fires second.
    B,
}

/// `[[platform.sensors]]`: one sensor's mount point and beam heading.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorConfig {
    /// Sensor number, 1 to 12, as printed on the platform.
    pub id: u8,
    /// Mount point, forward of the centre of rotation (m).
    pub x: f64,
    /// Mount point, left of the centre of rotation (m).
    pub y: f64,
    /// Beam axis heading, counter-clockwise from +x (degrees); the thesis's θ is 90° − this.
    pub heading_deg: f64,
    /// Firing group in the two-group mode.
    pub group: FiringGroup,
}

impl Default for PlatformConfig {
    fn default() -> Self {
        let s = |id, x, y, heading_deg, group| SensorConfig {
            id,
            x,
            y,
            heading_deg,
            group,
        };
        use FiringGroup::{A, B};
        Self {
            front: 0.293,
            back: 0.422,
            width: 0.566,
            wheel_radius: 0.125,
            l1: 0.3,
            l2: 0.139,
            wheel_speed_max: 6.635,
            horizon: 5.0,
            sensors: vec![
                s(1, -0.42, -0.28, -150.0, A),
                s(2, -0.42, 0.13, -165.0, B),
                s(3, -0.42, -0.13, 165.0, A),
                s(4, -0.42, 0.28, 150.0, B),
                s(5, 0.24, 0.28, 135.0, A),
                s(6, -0.37, 0.28, 45.0, B),
                s(7, 0.29, 0.28, 30.0, A),
                s(8, 0.29, -0.13, 15.0, B),
                s(9, 0.29, 0.13, -15.0, A),
                s(10, 0.29, -0.28, -30.0, B),
                s(11, -0.37, -0.28, -45.0, A),
                s(12, 0.24, -0.28, -135.0, B),
            ],
        }
    }
}

/// The most sensors a ring may have; fixed-capacity buffers are sized by it.
pub const MAX_SENSORS: usize = 12;

impl PlatformConfig {
    pub(super) fn validate(&self, v: &mut Validator, key: &str) {
        v.positive(format!("{key}.front"), self.front);
        v.positive(format!("{key}.back"), self.back);
        v.positive(format!("{key}.width"), self.width);
        v.positive(format!("{key}.wheel_radius"), self.wheel_radius);
        v.non_negative(format!("{key}.l1"), self.l1);
        v.non_negative(format!("{key}.l2"), self.l2);
        v.positive(format!("{key}.wheel_speed_max"), self.wheel_speed_max);
        v.positive(format!("{key}.horizon"), self.horizon);
        if self.sensors.is_empty() || self.sensors.len() > MAX_SENSORS {
            v.error(
                format!("{key}.sensors"),
                format!(
                    "must list 1 to {MAX_SENSORS} sensors (got {})",
                    self.sensors.len()
                ),
            );
        }
        for (i, s) in self.sensors.iter().enumerate() {
            let k = format!("{key}.sensors[{i}]");
            if !(1..=MAX_SENSORS as u8).contains(&s.id) {
                v.error(
                    format!("{k}.id"),
                    format!("must be 1 to {MAX_SENSORS} (got {})", s.id),
                );
            } else if self.sensors[..i].iter().any(|o| o.id == s.id) {
                v.error(
                    format!("{k}.id"),
                    format!("sensor {} is listed twice", s.id),
                );
            }
            v.finite(format!("{k}.x"), s.x);
            v.finite(format!("{k}.y"), s.y);
            v.within(format!("{k}.heading_deg"), s.heading_deg, -360.0..=360.0);
        }
    }
}

/// The MB1000 beam patterns of the datasheet, by the target that defines them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BeamPattern {
    /// 6.1 mm dowel: the narrow cone in which a sensor reliably hears a target.
    A,
    /// 1 cm dowel.
    B,
    /// 8.9 cm dowel: the widest cone, about 2.4 m wide at 2.1 m.
    C,
}

/// `[sonar]`: the sensors' range limits and beam cones.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SonarConfig {
    /// Nearest reading (m): 6 in. A reading here is an obstacle touching the robot.
    pub min_range: f64,
    /// A reading at or beyond this (m) means "no obstacle".
    pub max_range: f64,
    /// The beam pattern assumed for the worst-case bearing.
    pub pattern: BeamPattern,
    /// Half-angle of pattern A (degrees).
    pub half_angle_a_deg: f64,
    /// Half-angle of pattern B (degrees).
    pub half_angle_b_deg: f64,
    /// Half-angle of pattern C (degrees).
    pub half_angle_c_deg: f64,
    /// Half-angle of pattern D, the datasheet's 11-inch board (degrees): the cone of
    /// large targets (walls, boxes): the simulator's (SPEC §11.1), and the widest cone an
    /// echo may come from, which the evidence map's band and arcs span (SPEC §5.1).
    pub half_angle_d_deg: f64,
}

impl Default for SonarConfig {
    fn default() -> Self {
        Self {
            min_range: 0.1524,
            max_range: 6.0,
            pattern: BeamPattern::C,
            half_angle_a_deg: 10.0,
            half_angle_b_deg: 15.0,
            half_angle_c_deg: 30.0,
            half_angle_d_deg: 40.0,
        }
    }
}

impl SonarConfig {
    /// Half-angle of a beam pattern (rad).
    pub fn half_angle(&self, pattern: BeamPattern) -> f64 {
        match pattern {
            BeamPattern::A => self.half_angle_a_deg,
            BeamPattern::B => self.half_angle_b_deg,
            BeamPattern::C => self.half_angle_c_deg,
        }
        .to_radians()
    }

    pub(super) fn validate(&self, v: &mut Validator, key: &str) {
        v.positive(format!("{key}.min_range"), self.min_range);
        v.positive(format!("{key}.max_range"), self.max_range);
        if self.min_range.is_finite()
            && self.max_range.is_finite()
            && self.min_range >= self.max_range
        {
            v.error(
                format!("{key}.max_range"),
                format!("must be greater than sonar.min_range ({})", self.min_range),
            );
        }
        for (name, value) in [
            ("half_angle_a_deg", self.half_angle_a_deg),
            ("half_angle_b_deg", self.half_angle_b_deg),
            ("half_angle_c_deg", self.half_angle_c_deg),
            ("half_angle_d_deg", self.half_angle_d_deg),
        ] {
            if !(value > 0.0 && value < 90.0) {
                v.error(
                    format!("{key}.{name}"),
                    format!("must lie in (0, 90) degrees (got {value})"),
                );
            }
        }
        // The patterns are nested by target size: a target that is heard at some angle
        // is heard at any smaller one.
        for (name, wider, narrower, than) in [
            (
                "half_angle_b_deg",
                self.half_angle_b_deg,
                self.half_angle_a_deg,
                "a",
            ),
            (
                "half_angle_c_deg",
                self.half_angle_c_deg,
                self.half_angle_b_deg,
                "b",
            ),
            (
                "half_angle_d_deg",
                self.half_angle_d_deg,
                self.half_angle_c_deg,
                "c",
            ),
        ] {
            if wider < narrower {
                v.error(
                    format!("{key}.{name}"),
                    format!("must be at least half_angle_{than}_deg ({narrower}): the patterns are nested"),
                );
            }
        }
    }
}
