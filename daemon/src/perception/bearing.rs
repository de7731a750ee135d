//! Where in its beam a reading's obstacle is taken to be (SPEC §7.3).
//!
//! `axis` puts it on the beam axis, as the thesis did. `worst_case` lets it sit
//! anywhere on the cone's arc at the measured range, samples that arc, and keeps the
//! point that threatens soonest, so no reachable part of the arc is missed. The
//! free-space trim drops arc points that another sensor would have heard.

use super::reading::{Reading, at_floor};
use super::store::HISTORY;
use super::threat::{Obstacle, outranks};
use crate::collision::{Assessment, SweptPath};
use crate::config::{
    BeamPattern, BearingMode, Config, MAX_SENSORS_IN_RING, RankBy, SonarConfig, TrimCone,
};
use crate::platform::{Platform, Sensor};
use nalgebra::{Point2, Vector2};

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
    /// The other sensors' cones of the free-space trim: `(up_to, cos²)` by ascending
    /// `up_to`; a point `|β|` off its own sensor's axis is tested against the cone of
    /// the first entry with `|β| ≤ up_to`, of squared cosine `cos²` (`collision.trim_cone`).
    pub trim_cones: [(f64, f64); 3],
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
            trim_cones: trim_cones(c.trim_cone, s),
            arc_points: c.arc_points,
            free_space_trim: c.free_space_trim,
            min_range: s.min_range,
            max_range: s.max_range,
        }
    }

    /// The obstacle behind `reading`, or `None` when it sees nothing (at or beyond
    /// `max_range`, non-finite, or from a sensor the ring does not have).
    ///
    /// For the free-space trim, `evidence` holds the sensors' current valid readings
    /// and their earlier ones within the trim's memory; the reading's own sensor is
    /// never evidence against itself. An earlier reading counts only against an echo
    /// that was already there when it was taken (see [`Self::evidence_since`]).
    pub fn obstacle<P: SweptPath>(
        &self,
        platform: &Platform,
        path: &P,
        reading: &Reading,
        evidence: &Evidence,
    ) -> Option<Obstacle> {
        let sensor = platform.sensor(reading.sensor)?;
        let d = reading.range_m;
        if !(d.is_finite() && d < self.max_range) {
            return None;
        }
        let carried = reading.carried;
        if at_floor(d, self.min_range) {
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
                // Only the cones that can reach the arc at all, and whose time counts.
                let mut near = Candidates::default();
                if self.free_space_trim {
                    let since = self.evidence_since(sensor, reading, evidence);
                    near.fill(evidence, sensor.id, carried * sensor.mount(), d, since);
                }
                // The arc's directions by rotating one step at a time: two sin_cos per
                // reading instead of one per point.
                let frame = carried * sensor.pose;
                let (s0, c0) = (-self.half_angle).sin_cos();
                let (ss, cs) = step.sin_cos();
                let mut dir = (c0, s0);
                // The best point that is not trimmed. Only a point that would beat the
                // best so far needs the trim's test, so most points never take it.
                let mut best: Option<(Point2<f64>, Assessment)> = None;
                for k in 0..n {
                    let bearing = -self.half_angle + step * f64::from(k);
                    let next = judge(frame * Point2::new(d * dir.0, d * dir.1));
                    dir = (dir.0 * cs - dir.1 * ss, dir.0 * ss + dir.1 * cs);
                    if best.is_some_and(|b| !outranks(&next.1, &b.1, self.rank)) {
                        continue;
                    }
                    if self.free_space_trim
                        && self.heard_elsewhere(next.0, bearing, evidence, &near)
                    {
                        continue;
                    }
                    best = Some(next);
                }
                best.unwrap_or(axis)
            }
        };
        Some(Obstacle {
            reading: *reading,
            point,
            assessment,
            touching: false,
        })
    }

    /// The squared cosine of the trim cone for a point `bearing` off its sensor's axis.
    pub fn trim_cos2(&self, bearing: f64) -> f64 {
        let b = bearing.abs();
        let cones = &self.trim_cones;
        cones
            .iter()
            .find(|(up_to, _)| b <= *up_to)
            .unwrap_or(&cones[cones.len() - 1])
            .1
    }

    /// From when earlier readings are evidence against `reading`'s echo (ns).
    ///
    /// Free space seen at some time rules out only an obstacle that was already there
    /// then. Walking back through the sensor's own earlier readings, each must be no
    /// farther than the current range plus the distance the sensor has moved since (and
    /// the quantisation margin): a static echo source cannot have been farther. The
    /// first reading that was farther, or saw nothing, means the echo is new, or moved
    /// in; evidence from before the oldest consistent reading does not count. Someone
    /// stepping in front of the platform is therefore judged on current readings only.
    pub fn evidence_since(&self, sensor: &Sensor, reading: &Reading, evidence: &Evidence) -> u64 {
        let mount_now = reading.carried * sensor.mount();
        let mut own = [(0u64, 0.0f64, Point2::origin()); HISTORY];
        let mut n = 0;
        for c in evidence.earlier_of(reading.sensor) {
            if n < own.len() {
                own[n] = (c.stamp_ns, c.range_m, c.mount);
                n += 1;
            }
        }
        let own = &mut own[..n];
        if !own.is_sorted_by(|a, b| a.0 >= b.0) {
            own.sort_unstable_by_key(|o| std::cmp::Reverse(o.0));
        }
        let mut since = reading.stamp_ns;
        for &(stamp, range, mount) in own.iter() {
            let moved = (mount_now - mount).norm();
            let consistent =
                range < self.max_range && range <= reading.range_m + moved + TRIM_MARGIN;
            if !consistent {
                break;
            }
            since = stamp;
        }
        since
    }

    /// Whether some other sensor would have heard an obstacle at `q` (current frame),
    /// `bearing` off its own sensor's axis: it lies in one of the `near` cones as that
    /// sensor was when it read, nearer than its reading less the quantisation margin.
    fn heard_elsewhere(
        &self,
        q: Point2<f64>,
        bearing: f64,
        evidence: &Evidence,
        near: &Candidates,
    ) -> bool {
        // Squared forms of "nearer than the reading" and "within the cone", no sqrt.
        let cos2 = self.trim_cos2(bearing);
        let cones = evidence.cones();
        near.indices().iter().any(|&i| {
            let c = &cones[usize::from(i)];
            let to_q = q - c.mount;
            let dist2 = to_q.norm_squared();
            if dist2 >= c.reach2 {
                return false;
            }
            let along = to_q.dot(&c.axis);
            along >= 0.0 && along * along >= dist2 * cos2
        })
    }
}

/// The cones of the evidence that may rule out points of one reading's arc.
struct Candidates {
    indices: [u8; MAX_EVIDENCE],
    len: usize,
}

impl Default for Candidates {
    fn default() -> Self {
        Self {
            indices: [0; MAX_EVIDENCE],
            len: 0,
        }
    }
}

impl Candidates {
    /// The cones of other sensors than `own` that count from `since_ns` (current ones
    /// always) and reach the circle of radius `d` about `mount`, where the arc lies.
    fn fill(&mut self, evidence: &Evidence, own: u8, mount: Point2<f64>, d: f64, since_ns: u64) {
        self.len = 0;
        for (i, c) in evidence.cones().iter().enumerate() {
            if c.sensor == own || !(c.current || c.stamp_ns >= since_ns) {
                continue;
            }
            let reach = d + c.reach;
            if (c.mount - mount).norm_squared() < reach * reach {
                // MAX_EVIDENCE ≤ 256, so every index fits.
                self.indices[self.len] = i as u8;
                self.len += 1;
            }
        }
    }

    fn indices(&self) -> &[u8] {
        &self.indices[..self.len]
    }
}

/// One reading as evidence of free space, in the current base frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cone {
    /// The sensor that read.
    pub sensor: u8,
    /// When it read (CLOCK_MONOTONIC ns).
    pub stamp_ns: u64,
    /// What it read (m).
    pub range_m: f64,
    /// Where the sensor was (current base frame).
    pub mount: Point2<f64>,
    /// Where it looked (unit, current base frame).
    pub axis: Vector2<f64>,
    /// The range it vouches for: the reading less the quantisation margin (m).
    pub reach: f64,
    /// Its square.
    pub reach2: f64,
    /// One of the current readings, not an earlier one.
    pub current: bool,
}

/// Most cones [`Evidence`] holds: every sensor's current reading and its history.
pub const MAX_EVIDENCE: usize = MAX_SENSORS_IN_RING * (1 + HISTORY);
const _: () = assert!(MAX_EVIDENCE <= 256, "candidate indices are u8");

/// What the free-space trim may take as evidence in one evaluation: every reading's
/// cone carried into the current base frame once, so each test of a point is a few
/// multiplications. Fixed capacity, no heap.
#[derive(Debug, Clone)]
pub struct Evidence {
    cones: [Cone; MAX_EVIDENCE],
    len: usize,
}

impl Default for Evidence {
    fn default() -> Self {
        let none = Cone {
            sensor: 0,
            stamp_ns: 0,
            range_m: 0.0,
            mount: Point2::origin(),
            axis: Vector2::x(),
            reach: 0.0,
            reach2: 0.0,
            current: false,
        };
        Self {
            cones: [none; MAX_EVIDENCE],
            len: 0,
        }
    }
}

impl Evidence {
    /// The evidence of the current readings `current` and the earlier ones `earlier`,
    /// of sensors whose floor is `min_range` (`sonar.min_range`).
    pub fn of(
        platform: &Platform,
        min_range: f64,
        current: &[Reading],
        earlier: &[Reading],
    ) -> Self {
        let mut e = Self::default();
        e.fill(platform, min_range, current, earlier);
        e
    }

    /// Replaces the evidence with that of `current` and `earlier`; readings of
    /// sensors the ring does not have, nearer than the margin, or at the sensor's floor
    /// `min_range` (which say "something within it", [`at_floor`]) vouch for nothing.
    pub fn fill(
        &mut self,
        platform: &Platform,
        min_range: f64,
        current: &[Reading],
        earlier: &[Reading],
    ) {
        self.len = 0;
        let tagged = current
            .iter()
            .map(|r| (r, true))
            .chain(earlier.iter().map(|r| (r, false)));
        for (r, is_current) in tagged {
            let reach = r.range_m - TRIM_MARGIN;
            let Some(j) = platform.sensor(r.sensor) else {
                continue;
            };
            if reach.is_nan()
                || reach <= 0.0
                || at_floor(r.range_m, min_range)
                || self.len == MAX_EVIDENCE
            {
                continue;
            }
            self.cones[self.len] = Cone {
                sensor: r.sensor,
                stamp_ns: r.stamp_ns,
                range_m: r.range_m,
                mount: r.carried * j.mount(),
                axis: r.carried * j.axis(),
                reach,
                reach2: reach * reach,
                current: is_current,
            };
            self.len += 1;
        }
    }

    /// The cones.
    pub fn cones(&self) -> &[Cone] {
        &self.cones[..self.len]
    }

    /// The earlier (not current) cones of one sensor.
    fn earlier_of(&self, sensor: u8) -> impl Iterator<Item = &Cone> {
        self.cones()
            .iter()
            .filter(move |c| c.sensor == sensor && !c.current)
    }
}

/// The trim cones of `collision.trim_cone` under `[sonar]`'s patterns.
///
/// `matched`: a sensor hears a target `β` off its axis only if the target is at least
/// the size of the narrowest pattern whose cone reaches `β`; another sensor hears that
/// target anywhere in its own cone of the same pattern. A point near the axis may be a
/// thin dowel (pattern A); a point at the edge of the wide cone must be a big target.
fn trim_cones(cone: TrimCone, sonar: &SonarConfig) -> [(f64, f64); 3] {
    let entry = |p: BeamPattern| (sonar.half_angle(p), sonar.half_angle(p).cos().powi(2));
    let fixed = |p: BeamPattern| [(f64::INFINITY, entry(p).1); 3];
    match cone {
        TrimCone::Matched => {
            let mut cones = [BeamPattern::A, BeamPattern::B, BeamPattern::C].map(entry);
            cones.sort_by(|a, b| a.0.total_cmp(&b.0));
            // Past the widest cone (only by rounding) the widest applies.
            cones[2].0 = f64::INFINITY;
            cones
        }
        TrimCone::A => fixed(BeamPattern::A),
        TrimCone::B => fixed(BeamPattern::B),
        TrimCone::C => fixed(BeamPattern::C),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::collision::{CollisionModel, Model, Twist};
    use crate::config::{ModelKind, SensorConfig};
    use nalgebra::Isometry2;

    fn setup(mutate: impl FnOnce(&mut Config)) -> (Config, Platform, Model, BeamModel) {
        let mut config = Config::default();
        mutate(&mut config);
        let platform = Platform::from_config(&config);
        let model = Model::new(ModelKind::Exact, &platform);
        let beam = BeamModel::from_config(&config);
        (config, platform, model, beam)
    }

    /// `beam`'s obstacle behind `r` with `current` and `earlier` readings as evidence.
    fn judge<P: SweptPath>(
        beam: &BeamModel,
        platform: &Platform,
        path: &P,
        r: &Reading,
        current: &[Reading],
        earlier: &[Reading],
    ) -> Option<Obstacle> {
        beam.obstacle(
            platform,
            path,
            r,
            &Evidence::of(platform, beam.min_range, current, earlier),
        )
    }

    fn reading(sensor: u8, range_m: f64) -> Reading {
        Reading::new(sensor, range_m, 0)
    }

    #[test]
    fn nothing_seen_is_no_obstacle() {
        let (_, platform, model, beam) = setup(|_| {});
        let path = model.path(&Twist::new(0.5, 0.0, 0.0));
        assert!(judge(&beam, &platform, &path, &reading(8, 6.0), &[], &[]).is_none());
        assert!(judge(&beam, &platform, &path, &reading(8, f64::NAN), &[], &[]).is_none());
        assert!(judge(&beam, &platform, &path, &reading(13, 1.0), &[], &[]).is_none());
    }

    #[test]
    fn a_touching_reading_sits_at_the_edge() {
        let (_, platform, model, beam) = setup(|_| {});
        let toward = model.path(&Twist::new(0.3, 0.0, 0.0));
        let away = model.path(&Twist::new(-0.3, 0.0, 0.0));
        let r = reading(8, beam.min_range);
        let hit = judge(&beam, &platform, &toward, &r, &[], &[]).unwrap();
        assert!(hit.touching && hit.assessment.in_path);
        assert!(hit.assessment.path_length_m.unwrap() < 2e-3);
        let gone = judge(&beam, &platform, &away, &r, &[], &[]).unwrap();
        assert!(!gone.assessment.in_path);
    }

    #[test]
    fn worst_case_takes_the_soonest_point_of_the_arc() {
        let (_, platform, model, beam) = setup(|c| c.collision.free_space_trim = false);
        // Sensor 7 looks out at 30° from the front-left corner; going straight, only the
        // arc's edge at 0° lies in the path.
        let path = model.path(&Twist::new(0.5, 0.0, 0.0));
        let o = judge(&beam, &platform, &path, &reading(7, 1.0), &[], &[]).unwrap();
        assert!(o.assessment.in_path);
        let sensor = platform.sensor(7).unwrap();
        assert!((o.point - sensor.point_at(1.0, -beam.half_angle)).norm() < 1e-12);
        let axis = BeamModel {
            mode: BearingMode::Axis,
            ..beam
        };
        assert!(
            !judge(&axis, &platform, &path, &reading(7, 1.0), &[], &[])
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
        .obstacle(
            &platform,
            &path,
            &readings[0],
            &Evidence::of(&platform, beam.min_range, &readings, &[]),
        )
        .unwrap();
        let trimmed = judge(&beam, &platform, &path, &readings[0], &readings, &[]).unwrap();
        assert!(untrimmed.assessment.in_path, "{untrimmed:?}");
        assert!(!trimmed.assessment.in_path, "{trimmed:?}");
        let eight = platform.sensor(8).unwrap();
        let v = untrimmed.point - eight.mount();
        assert!(v.norm() < 3.0 - TRIM_MARGIN);
        // The spot is at the edge of sensor 7's pattern-C cone, so sensor 8's C cone
        // applies (matched); it is even inside sensor 8's pattern-A cone.
        assert!(v.dot(&eight.axis()) >= v.norm() * beam.trim_cos2(0.0).sqrt());
        // Had sensor 8 seen something nearer than that spot, nothing is ruled out.
        let blocked = [reading(7, 1.0), reading(8, 1.05)];
        let kept = judge(&beam, &platform, &path, &blocked[0], &blocked, &[]).unwrap();
        assert!(kept.assessment.in_path);
    }

    /// The readings of the 1.4 m corridor scenario, 0.42 m each side: sensor 7 hears
    /// the left wall at the edge of its cone (0.42 m / sin 60°), sensor 8 the left wall
    /// at 45° (0.83 m / sin 45°), rounded down to whole inches as the MB1000 does.
    fn corridor_readings() -> [Reading; 2] {
        let inches = |m: f64| (m / 0.0254).floor() * 0.0254;
        [
            reading(7, inches(0.42 / 60f64.to_radians().sin())),
            reading(8, inches(0.83 / 45f64.to_radians().sin())),
        ]
    }

    #[test]
    fn the_matched_trim_clears_the_corridors_phantom_and_pattern_a_does_not() {
        let (_, platform, model, beam) = setup(|_| {});
        assert_eq!(
            beam.trim_cones,
            trim_cones(TrimCone::Matched, &Config::default().sonar)
        );
        let path = model.path(&Twist::new(0.5, 0.0, 0.0));
        let readings = corridor_readings();
        // Sensor 7's arc at 0.48 m reaches 3 mm into the path, 0.48 m ahead of the front
        // edge. Sensor 8 looks through that spot with its pattern-C cone (the spot is
        // 25.5° off its axis) and heard nothing nearer than 1.17 m; a target big enough
        // for sensor 7 to hear at its cone's edge would have been heard by 8.
        let matched = judge(&beam, &platform, &path, &readings[0], &readings, &[]).unwrap();
        assert!(!matched.assessment.in_path, "{matched:?}");
        // Pattern A alone (the spec's literal rule) leaves the phantom straight ahead.
        let pattern_a = BeamModel {
            trim_cones: trim_cones(TrimCone::A, &Config::default().sonar),
            ..beam.clone()
        };
        let phantom = judge(&pattern_a, &platform, &path, &readings[0], &readings, &[]).unwrap();
        assert!(phantom.assessment.in_path, "{phantom:?}");
        assert!((phantom.assessment.path_length_m.unwrap() - 0.48).abs() < 0.01);
    }

    #[test]
    fn a_reading_at_the_sensors_floor_vouches_for_no_free_space() {
        let (_, platform, _, beam) = setup(|_| {});
        // A point 5 cm out along sensor 9's axis: a reading of 0.5 m vouches that
        // nothing is there; one at the 6 in floor says only "something within 6 in".
        let nine = platform.sensor(9).unwrap();
        let q = nine.point_at(0.05, 0.0);
        for (range, free) in [(0.5, true), (beam.min_range, false)] {
            let evidence = Evidence::of(&platform, beam.min_range, &[reading(9, range)], &[]);
            let mut near = Candidates::default();
            // As seen by another sensor's reading (the cone's own sensor is excluded).
            near.fill(&evidence, 8, nine.mount(), 0.05, u64::MAX);
            assert_eq!(
                beam.heard_elsewhere(q, 0.0, &evidence, &near),
                free,
                "{range}"
            );
        }
    }

    #[test]
    fn the_matched_trim_keeps_a_thin_target_near_the_axis() {
        let (_, platform, _, beam) = setup(|_| {});
        // Sensor 9 (−15°) reads 2.0 m. Its axis point may be a thin dowel, which sensor
        // 8 (15°) hears only within its pattern-A cone; the point is 22.6° off 8's axis,
        // inside its C cone but outside its A and B cones, so sensor 8 reading 3 m rules
        // nothing there out.
        let nine = platform.sensor(9).unwrap();
        let eight = platform.sensor(8).unwrap();
        let q = nine.point_at(2.0, 0.0);
        let off = (q - eight.mount())
            .normalize()
            .dot(&eight.axis())
            .acos()
            .to_degrees();
        assert!((15.0..30.0).contains(&off), "{off}");
        let readings = [reading(9, 2.0), reading(8, 3.0)];
        let now = Evidence::of(&platform, beam.min_range, &readings, &[]);
        let mut near = Candidates::default();
        near.fill(&now, nine.id, nine.mount(), 2.0, u64::MAX);
        assert!(!beam.heard_elsewhere(q, 0.0, &now, &near));
        // The same spot at the edge of a cone, where only big targets are heard, is
        // ruled out by the C cone.
        assert!(beam.heard_elsewhere(q, beam.half_angle, &now, &near));
    }

    /// A reading taken `back` metres behind the current pose, `age_ns` ago (now = 1 s).
    fn earlier(sensor: u8, range_m: f64, back: f64, age_ns: u64) -> Reading {
        Reading {
            carried: Isometry2::translation(-back, 0.0),
            ..Reading::new(sensor, range_m, 1_000_000_000 - age_ns)
        }
    }

    #[test]
    fn earlier_free_space_clears_a_phantom_only_for_an_echo_that_was_already_there() {
        let (_, platform, model, beam) = setup(|_| {});
        let path = model.path(&Twist::new(0.3, 0.0, 0.0));
        // In a doorway: sensor 7 hears the jamb beside the front-left corner at 0.226 m,
        // so its worst case puts a point 3 mm inside the path straight ahead. No sensor
        // looks there now; sensor 8 looked through that spot 0.5 s ago, 0.25 m back, and
        // heard 4.4 m of free space.
        let now = 1_000_000_000;
        let current = [Reading::new(7, 0.226, now), Reading::new(8, 4.4, now)];
        let alone = judge(&beam, &platform, &path, &current[0], &current, &[]).unwrap();
        assert!(alone.assessment.in_path, "{alone:?}");
        // Sensor 7 heard the jamb then too (0.35 m from 0.25 m back): the echo was there,
        // so the free space seen then rules the phantom out.
        let history = [
            earlier(8, 4.4, 0.25, 500_000_000),
            earlier(7, 0.35, 0.25, 500_000_000),
        ];
        let sensor = platform.sensor(7).unwrap();
        assert_eq!(
            beam.evidence_since(
                sensor,
                &current[0],
                &Evidence::of(&platform, beam.min_range, &current, &history)
            ),
            now - 500_000_000
        );
        let cleared = judge(&beam, &platform, &path, &current[0], &current, &history).unwrap();
        assert!(!cleared.assessment.in_path, "{cleared:?}");
        // Had sensor 7 heard nothing then, its echo is new (someone stepped in): only the
        // current readings count and the point stays in the path.
        let moved_in = [
            earlier(8, 4.4, 0.25, 500_000_000),
            earlier(7, 4.0, 0.25, 500_000_000),
        ];
        assert_eq!(
            beam.evidence_since(
                sensor,
                &current[0],
                &Evidence::of(&platform, beam.min_range, &current, &moved_in)
            ),
            now
        );
        let kept = judge(&beam, &platform, &path, &current[0], &current, &moved_in).unwrap();
        assert!(kept.assessment.in_path, "{kept:?}");
        // A far reading is consistent only up to the distance moved: 0.9 m then from
        // 0.25 m back cannot be the same echo as 0.226 m now.
        let farther = [earlier(7, 0.9, 0.25, 500_000_000)];
        assert_eq!(
            beam.evidence_since(
                sensor,
                &current[0],
                &Evidence::of(&platform, beam.min_range, &current, &farther)
            ),
            now
        );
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
        let o = judge(&beam, &platform, &path, &readings[0], &readings, &[]).unwrap();
        assert!((o.point - Point2::new(1.29, 0.0)).norm() < 1e-12, "{o:?}");
    }
}
