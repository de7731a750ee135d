//! Where in its beam a reading's obstacle is taken to be (SPEC §7.3).
//!
//! `axis` puts it on the beam axis, as the thesis did. `worst_case` lets it sit
//! anywhere on the cone's arc at the measured range, samples that arc, and keeps the
//! point that threatens soonest, so no reachable part of the arc is missed. The
//! free-space trim drops arc points that another sensor would have heard.

use super::threat::outranks;
use super::{Assessment, SweptPath};
use crate::config::{BeamPattern, BearingMode, Config, RankBy};
use crate::platform::{Platform, Sensor};
use nalgebra::{Isometry2, Point2};

/// One range reading of one sensor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Sensor number, 1 to 12.
    pub sensor: u8,
    /// Measured range (m).
    pub range_m: f64,
    /// When the reading was taken (CLOCK_MONOTONIC ns).
    pub stamp_ns: u64,
    /// Carries points of the base frame at the reading's time into the current base
    /// frame: the platform's own motion since then (dead reckoning, SPEC §5).
    pub carried: Isometry2<f64>,
}

impl Reading {
    /// A reading taken in the current base frame.
    pub fn new(sensor: u8, range_m: f64, stamp_ns: u64) -> Self {
        Self {
            sensor,
            range_m,
            stamp_ns,
            carried: Isometry2::identity(),
        }
    }
}

/// The obstacle behind one reading, judged against the path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// The reading it comes from.
    pub reading: Reading,
    /// The point of the beam taken as the obstacle (base frame, m).
    pub point: Point2<f64>,
    /// What the model says about that point.
    pub assessment: Assessment,
    /// The reading is at the minimum range: the obstacle touches the robot.
    pub touching: bool,
}

/// Quantisation margin of the free-space trim: 2 inches (m).
const TRIM_MARGIN: f64 = 2.0 * 0.0254;
/// A touching obstacle is placed this far outside the footprint's edge, on the axis (m).
const TOUCH_GAP: f64 = 1e-3;

/// How readings become obstacle points: `[collision]` and `[sonar]` in one place.
#[derive(Debug, Clone, PartialEq)]
pub struct BeamModel {
    /// `collision.bearing`.
    pub mode: BearingMode,
    /// `collision.rank`, also used to pick the worst point of an arc.
    pub rank: RankBy,
    /// Half-angle of the assumed pattern (rad).
    pub half_angle: f64,
    /// Half-angle of pattern A, within which a sensor reliably hears a target (rad).
    pub trim_half_angle: f64,
    /// Points sampled on the arc besides its two ends.
    pub arc_points: u32,
    /// `collision.free_space_trim`.
    pub free_space_trim: bool,
    /// Readings at or below this are touching (m).
    pub min_range: f64,
    /// Readings at or beyond this see nothing (m).
    pub max_range: f64,
}

impl BeamModel {
    /// The beam model of a configuration.
    pub fn from_config(config: &Config) -> Self {
        let (c, s) = (&config.collision, &config.sonar);
        Self {
            mode: c.bearing,
            rank: c.rank,
            half_angle: s.half_angle(s.pattern),
            trim_half_angle: s.half_angle(BeamPattern::A),
            arc_points: c.arc_points,
            free_space_trim: c.free_space_trim,
            min_range: s.min_range,
            max_range: s.max_range,
        }
    }

    /// The obstacle behind `reading`, or `None` when it sees nothing (at or beyond
    /// `max_range`, non-finite, or from a sensor the ring does not have). `others` are
    /// the other sensors' current valid readings, for the free-space trim; the
    /// reading's own sensor among them is ignored.
    pub fn obstacle<P: SweptPath>(
        &self,
        platform: &Platform,
        path: &P,
        reading: &Reading,
        others: &[Reading],
    ) -> Option<Obstacle> {
        let sensor = platform.sensor(reading.sensor)?;
        let d = reading.range_m;
        if !(d.is_finite() && d < self.max_range) {
            return None;
        }
        let carried = reading.carried;
        if d <= self.min_range {
            let point = carried * sensor.point_at(sensor.exit_m + TOUCH_GAP, 0.0);
            return Some(Obstacle {
                reading: *reading,
                point,
                assessment: path.assess(point),
                touching: true,
            });
        }
        let judge = |point: Point2<f64>| (point, path.assess(point));
        let axis = judge(carried * sensor.point_at(d, 0.0));
        let (point, assessment) = match self.mode {
            BearingMode::Axis => axis,
            BearingMode::WorstCase => {
                let n = self.arc_points + 2;
                let step = 2.0 * self.half_angle / f64::from(n - 1);
                let kept = (0..n)
                    .map(|k| carried * sensor.point_at(d, -self.half_angle + step * f64::from(k)))
                    .filter(|&q| {
                        !(self.free_space_trim && self.heard_elsewhere(platform, sensor, q, others))
                    })
                    .map(judge);
                kept.reduce(|best, next| {
                    if outranks(&next.1, &best.1, self.rank) {
                        next
                    } else {
                        best
                    }
                })
                .unwrap_or(axis)
            }
        };
        Some(Obstacle {
            reading: *reading,
            point,
            assessment,
            touching: false,
        })
    }

    /// Whether some other sensor would have heard an obstacle at `q` (current frame):
    /// it lies in that sensor's pattern-A cone as it was when it read, nearer than its
    /// reading less the quantisation margin.
    fn heard_elsewhere(
        &self,
        platform: &Platform,
        own: &Sensor,
        q: Point2<f64>,
        others: &[Reading],
    ) -> bool {
        // Squared forms of "nearer than the reading" and "within the cone", no sqrt.
        let cos2 = self.trim_half_angle.cos().powi(2);
        others.iter().any(|r| {
            let reach = r.range_m - TRIM_MARGIN;
            if r.sensor == own.id || reach.is_nan() || reach <= 0.0 {
                return false;
            }
            let Some(j) = platform.sensor(r.sensor) else {
                return false;
            };
            let to_q = r.carried.inverse_transform_point(&q) - j.mount();
            let dist2 = to_q.norm_squared();
            let along = to_q.dot(&j.axis());
            dist2 < reach * reach && along >= 0.0 && along * along >= dist2 * cos2
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{CollisionModel, Model, Twist};
    use crate::config::{ModelKind, SensorConfig};

    fn setup(mutate: impl FnOnce(&mut Config)) -> (Config, Platform, Model, BeamModel) {
        let mut config = Config::default();
        mutate(&mut config);
        let platform = Platform::from_config(&config);
        let model = Model::new(ModelKind::Exact, &platform);
        let beam = BeamModel::from_config(&config);
        (config, platform, model, beam)
    }

    fn reading(sensor: u8, range_m: f64) -> Reading {
        Reading::new(sensor, range_m, 0)
    }

    #[test]
    fn nothing_seen_is_no_obstacle() {
        let (_, platform, model, beam) = setup(|_| {});
        let path = model.path(&Twist::new(0.5, 0.0, 0.0));
        assert!(
            beam.obstacle(&platform, &path, &reading(8, 6.0), &[])
                .is_none()
        );
        assert!(
            beam.obstacle(&platform, &path, &reading(8, f64::NAN), &[])
                .is_none()
        );
        assert!(
            beam.obstacle(&platform, &path, &reading(13, 1.0), &[])
                .is_none()
        );
    }

    #[test]
    fn a_touching_reading_sits_at_the_edge() {
        let (_, platform, model, beam) = setup(|_| {});
        let toward = model.path(&Twist::new(0.3, 0.0, 0.0));
        let away = model.path(&Twist::new(-0.3, 0.0, 0.0));
        let r = reading(8, beam.min_range);
        let hit = beam.obstacle(&platform, &toward, &r, &[]).unwrap();
        assert!(hit.touching && hit.assessment.in_path);
        assert!(hit.assessment.path_length_m.unwrap() < 2e-3);
        let gone = beam.obstacle(&platform, &away, &r, &[]).unwrap();
        assert!(!gone.assessment.in_path);
    }

    #[test]
    fn worst_case_takes_the_soonest_point_of_the_arc() {
        let (_, platform, model, beam) = setup(|c| c.collision.free_space_trim = false);
        // Sensor 7 looks out at 30° from the front-left corner; going straight, only the
        // arc's edge at 0° lies in the path.
        let path = model.path(&Twist::new(0.5, 0.0, 0.0));
        let o = beam
            .obstacle(&platform, &path, &reading(7, 1.0), &[])
            .unwrap();
        assert!(o.assessment.in_path);
        let sensor = platform.sensor(7).unwrap();
        assert!((o.point - sensor.point_at(1.0, -beam.half_angle)).norm() < 1e-12);
        let axis = BeamModel {
            mode: BearingMode::Axis,
            ..beam
        };
        assert!(
            !axis
                .obstacle(&platform, &path, &reading(7, 1.0), &[])
                .unwrap()
                .assessment
                .in_path
        );
    }

    #[test]
    fn the_trim_drops_points_another_sensor_would_have_heard() {
        let (_, platform, model, beam) = setup(|_| {});
        let path = model.path(&Twist::new(0.5, 0.0, 0.0));
        // A corridor: the front-left sensor 7 (30°) hears the side wall 1 m out, so its
        // worst case puts a possible obstacle straight ahead of the left edge. Sensor 8
        // (15°, right of centre) looks through that spot and sees 3 m of free space.
        let readings = [reading(7, 1.0), reading(8, 3.0)];
        let untrimmed = BeamModel {
            free_space_trim: false,
            ..beam.clone()
        }
        .obstacle(&platform, &path, &readings[0], &readings)
        .unwrap();
        let trimmed = beam
            .obstacle(&platform, &path, &readings[0], &readings)
            .unwrap();
        assert!(untrimmed.assessment.in_path, "{untrimmed:?}");
        assert!(!trimmed.assessment.in_path, "{trimmed:?}");
        let eight = platform.sensor(8).unwrap();
        let v = untrimmed.point - eight.mount();
        assert!(v.norm() < 3.0 - TRIM_MARGIN);
        assert!(v.dot(&eight.axis()) >= v.norm() * beam.trim_half_angle.cos());
        // Had sensor 8 seen something nearer than that spot, nothing is ruled out.
        let blocked = [reading(7, 1.0), reading(8, 1.05)];
        let kept = beam
            .obstacle(&platform, &path, &blocked[0], &blocked)
            .unwrap();
        assert!(kept.assessment.in_path);
    }

    #[test]
    fn when_every_point_is_trimmed_the_axis_point_stays() {
        let (_, platform, model, beam) = setup(|c| {
            let s = |id| SensorConfig {
                id,
                x: 0.29,
                y: 0.0,
                heading_deg: 0.0,
                group: crate::config::FiringGroup::A,
            };
            c.platform.sensors = vec![s(1), s(2)];
            c.sonar.half_angle_c_deg = 5.0; // narrower than pattern A: the whole arc is heard by 2
        });
        let path = model.path(&Twist::new(0.5, 0.0, 0.0));
        let readings = [reading(1, 1.0), reading(2, 3.0)];
        let o = beam
            .obstacle(&platform, &path, &readings[0], &readings)
            .unwrap();
        assert!((o.point - Point2::new(1.29, 0.0)).norm() < 1e-12, "{o:?}");
    }
}
