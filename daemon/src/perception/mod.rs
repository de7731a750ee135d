//! Perception: range frames and twists in, the current obstacles and the threat out
//! (SPEC §5, §7.4).
//!
//! `perception.mode = "map"` (the default) feeds every reading into the evidence map
//! ([`map`]), placed at its echo's time and pose; `"readings"` keeps each sensor's
//! latest reading with the odometry pose it arrived at and places its obstacle by the
//! bearings of [`bearing`] (the references). Either way, on every frame and every twist
//! the evidence is carried into the current base frame by dead reckoning and judged
//! again against the path of the current twist.
//!
//! The path is that of the measured twist, or, with `collision.predict_with`, of the
//! operator's intended twist (`<prefix>/command`, [`Perception::take_intent`]) while
//! it is fresh, or both, the worse threat of the two counting (issue 12 §2). The
//! collision models stay pure geometry: the choice of twist is made here.

pub mod bearing;
pub mod map;
pub mod odometry;
pub mod reading;
pub mod snapshot;
pub mod stage;
pub mod store;
pub mod threat;

use crate::collision::hold::Hold;
use crate::collision::{CollisionModel, Model, Twist};
use crate::config::{Config, MAX_SENSORS_IN_RING, ModelKind, PerceptionMode, PredictWith, RankBy};
use crate::platform::Platform;
use crate::time::secs_to_ns;
use bearing::{BeamModel, Evidence};
use ipc_types::wire::RangeFrame;
use ipc_types::wire::pulse::pulse_us_to_range_m;
use map::EvidenceMap;
use map::clock::ClockMap;
use odometry::Odometry;
use reading::Reading;
use store::ReadingStore;
use threat::{ObstacleSet, Threat, evaluate};

/// The perception stage of one daemon.
#[derive(Debug, Clone)]
pub struct Perception {
    platform: Platform,
    model: Model,
    beam: BeamModel,
    store: ReadingStore,
    odometry: Odometry,
    hold: Hold,
    readings: [Reading; MAX_SENSORS_IN_RING],
    history: [Reading; store::MAX_HISTORY],
    evidence: Evidence,
    obstacles: ObstacleSet,
    horizon_taper: f64,
    mode: PerceptionMode,
    map: EvidenceMap,
    clock: ClockMap,
    predict_with: PredictWith,
    /// The operator's newest accepted intended twist and when it was received.
    intent: Option<(Twist, u64)>,
    stale_after_ns: u64,
    /// The obstacles of the other path while `predict_with = "both"` judges two.
    other: ObstacleSet,
}

impl Perception {
    /// The perception stage of a (validated) configuration.
    pub fn new(config: &Config) -> Self {
        let p = &config.perception;
        Self {
            platform: Platform::from_config(config),
            model: Model::from_config(config),
            beam: BeamModel::from_config(config),
            store: ReadingStore::new(p.filter, secs_to_ns(p.stale_after), memory_ns(config)),
            odometry: Odometry::default(),
            hold: hold_of(config),
            readings: [Reading::new(0, 0.0, 0); MAX_SENSORS_IN_RING],
            history: [Reading::new(0, 0.0, 0); store::MAX_HISTORY],
            evidence: Evidence::default(),
            obstacles: ObstacleSet::default(),
            horizon_taper: config.collision.horizon_taper,
            mode: p.mode,
            map: EvidenceMap::new(config),
            clock: ClockMap::new(p.map.clock_window),
            predict_with: config.collision.predict_with,
            intent: None,
            stale_after_ns: secs_to_ns(p.stale_after),
            other: ObstacleSet::default(),
        }
    }

    /// Takes the reloadable parts of a new configuration: `[collision]`, `[sonar]` and
    /// `[perception]`. The platform needs a restart.
    pub fn reconfigure(&mut self, config: &Config) {
        self.model = Model::new(config.collision.model, &self.platform);
        let last_motion = self.hold;
        self.hold = hold_of(config);
        self.hold.keep_motion_of(&last_motion);
        self.beam = BeamModel::from_config(config);
        let p = &config.perception;
        self.store
            .reconfigure(p.filter, secs_to_ns(p.stale_after), memory_ns(config));
        self.mode = p.mode;
        self.map.reconfigure(config);
        self.horizon_taper = config.collision.horizon_taper;
        self.predict_with = config.collision.predict_with;
        self.stale_after_ns = secs_to_ns(p.stale_after);
    }

    /// Takes a range frame that arrived at `arrival_ns`.
    pub fn take_frame(&mut self, frame: &RangeFrame, arrival_ns: u64) {
        let pose = self.odometry.pose_at(arrival_ns);
        self.store.take_frame(frame, arrival_ns, pose);
        if self.mode == PerceptionMode::Map {
            self.map_frame(frame, arrival_ns, &pose);
        }
    }

    /// Feeds a frame's valid readings into the map, each at its echo: the trigger's
    /// host time plus half the pulse (the pulse lasts the sound's round trip, so the
    /// sound met the target half-way through it), and the sensor's pose then. Their
    /// bands now, their free sweeps at the next [`Self::settle`]
    /// ([`EvidenceMap::insert_deferred`]).
    fn map_frame(
        &mut self,
        frame: &RangeFrame,
        arrival_ns: u64,
        now_pose: &nalgebra::Isometry2<f64>,
    ) {
        let longest = (1..=ipc_types::wire::SENSOR_COUNT as u8)
            .filter(|&id| frame.is_present(id))
            .map(|id| u32::from(frame.widths_us[usize::from(id) - 1]))
            .max()
            .unwrap_or(0);
        let trigger_ns = self.clock.observe(frame.stamp_us, longest, arrival_ns);
        let platform = nalgebra::Point2::from(now_pose.translation.vector);
        for sensor in self.platform.sensors() {
            let Some(width) = frame.valid_width_us(sensor.id) else {
                continue;
            };
            let echo_ns = (trigger_ns + u64::from(width) * 500).min(arrival_ns);
            let then = self.odometry.pose_back_at(echo_ns);
            self.map.insert_deferred(
                sensor.id,
                pulse_us_to_range_m(width),
                echo_ns,
                &(then * sensor.pose),
                platform,
                then.rotation.angle(),
            );
        }
    }

    /// Takes a twist received at `stamp_ns`.
    pub fn take_twist(&mut self, twist: Twist, stamp_ns: u64) {
        self.odometry.update(twist, stamp_ns);
        self.hold.observe(&self.odometry.twist(), stamp_ns);
    }

    /// The twist in force.
    pub fn twist(&self) -> Twist {
        self.odometry.twist()
    }

    /// Takes the operator's intended twist (`<prefix>/command`), received at
    /// `stamp_ns`. It moves nothing (the dead reckoning follows the measured twist);
    /// it is the path predicted while `collision.predict_with` asks for it. Returns
    /// whether the threat may change by it, so a caller need not judge again under
    /// `predict_with = "measured"`.
    pub fn take_intent(&mut self, twist: Twist, stamp_ns: u64) -> bool {
        self.intent = twist.is_finite().then_some((twist, stamp_ns));
        self.predict_with != PredictWith::Measured
    }

    /// The intended twist was refused (`source.twist_limit`): the last accepted one is
    /// dropped, so the measured twist predicts until a sane one comes. Returns whether
    /// the threat may change by it.
    pub fn refuse_intent(&mut self) -> bool {
        self.intent = None;
        self.predict_with != PredictWith::Measured
    }

    /// The operator's intended twist, if one was received within
    /// `perception.stale_after` of `now_ns`.
    pub fn fresh_intent(&self, now_ns: u64) -> Option<Twist> {
        self.intent
            .filter(|&(_, t)| now_ns.saturating_sub(t) <= self.stale_after_ns)
            .map(|(twist, _)| twist)
    }

    /// Whether the frames taken since the last evaluation have free evidence still to
    /// sweep into the map ([`Self::settle`]); never outside `perception.mode = "map"`.
    pub fn unsettled(&self) -> bool {
        self.map.unsettled()
    }

    /// Sweeps the free evidence of the frames taken since the last settle into the
    /// map ([`EvidenceMap::settle`]); [`Self::evaluate`] does it first.
    pub fn settle(&mut self) {
        self.map.settle();
    }

    /// Judges every current reading at `now_ns` and returns the threat; the obstacles
    /// are in [`Self::obstacles`] afterwards. The path is that of the twist
    /// `collision.predict_with` asks for; with `"both"`, the obstacles are those of the
    /// path whose threat counts. The map is settled first.
    pub fn evaluate(&mut self, now_ns: u64) -> Option<Threat> {
        self.settle();
        let threat = self.judge_paths(now_ns);
        self.hold
            .engage(threat.is_some_and(|t| t.presence > 0.0), now_ns);
        threat
    }

    /// The threat as the map reads before it is settled: the bands of the frames
    /// taken since the last evaluation, without their free sweeps. Free evidence only
    /// takes threats away, so this threat is never later along the path than the
    /// settled one, to within a cell (an occupied cell is judged at its centre, an
    /// unknown arc point where it lies; [`EvidenceMap::insert_deferred`]); it is what
    /// the loop is handed first. It leaves the hold as it is (the settled evaluation
    /// tells it), and the obstacles are the early ones until then.
    pub fn evaluate_early(&mut self, now_ns: u64) -> Option<Threat> {
        self.judge_paths(now_ns)
    }

    /// [`Self::evaluate`], before the hold is told what it found.
    fn judge_paths(&mut self, now_ns: u64) -> Option<Threat> {
        let measured = self.odometry.twist();
        let intent = self.fresh_intent(now_ns);
        match (self.predict_with, intent) {
            (PredictWith::Measured, _) | (_, None) => self.evaluate_with(now_ns, &measured),
            (PredictWith::Intent, Some(i)) => self.evaluate_with(now_ns, &i),
            (PredictWith::Both, Some(i)) => {
                let by_measure = self.evaluate_with(now_ns, &measured);
                std::mem::swap(&mut self.obstacles, &mut self.other);
                let by_intent = self.evaluate_with(now_ns, &i);
                if worse(by_intent.as_ref(), by_measure.as_ref(), self.beam.rank) {
                    by_intent
                } else {
                    std::mem::swap(&mut self.obstacles, &mut self.other);
                    by_measure
                }
            }
        }
    }

    /// [`Self::evaluate`] along the path of `twist`.
    fn evaluate_with(&mut self, now_ns: u64, twist: &Twist) -> Option<Threat> {
        if self.mode == PerceptionMode::Map {
            return self.evaluate_map(now_ns, twist);
        }
        let now_pose = self.odometry.pose_at(now_ns).inverse();
        let n = self
            .store
            .current(now_ns, |then| now_pose * then, &mut self.readings);
        let m = self
            .store
            .history(now_ns, |then| now_pose * then, &mut self.history);
        self.evidence.fill(
            &self.platform,
            self.beam.min_range,
            &self.readings[..n],
            &self.history[..m],
        );
        let judged = self.hold.judge(twist, now_ns);
        let path = self.model.path(&judged.twist);
        let threat = evaluate(
            &self.beam,
            &self.platform,
            &path,
            &self.readings[..n],
            &self.evidence,
            &mut self.obstacles,
        );
        if judged.held {
            for o in self.obstacles.iter_mut() {
                judged.real_assessment(&mut o.assessment);
            }
        }
        threat.map(|t| self.present(t).with_real_time(&judged))
    }

    /// [`Self::evaluate`] on the evidence map.
    fn evaluate_map(&mut self, now_ns: u64, twist: &Twist) -> Option<Threat> {
        let pose = self.odometry.pose_at(now_ns);
        let judged = self.hold.judge(twist, now_ns);
        let path = self.model.path(&judged.twist);
        let reach = match self.model {
            crate::collision::Model::Exact(_) => {
                // No point of the footprint moves faster than |v| + |ω|·R, R the
                // farthest corner from the base origin.
                let t = &judged.twist;
                let corner = self
                    .platform
                    .footprint
                    .corners()
                    .iter()
                    .map(|c| c.coords.norm())
                    .fold(0.0, f64::max);
                let speed = t.vx.hypot(t.vy) + t.wz.abs() * corner;
                corner + speed * self.platform.horizon + self.beam.min_range
            }
            crate::collision::Model::Thesis(_) => f64::INFINITY,
        };
        let threat = self
            .map
            .evaluate(&path, now_ns, &pose, reach, &mut self.obstacles);
        if judged.held {
            for o in self.obstacles.iter_mut() {
                judged.real_assessment(&mut o.assessment);
            }
        }
        threat.map(|t| self.present(t).with_real_time(&judged))
    }

    /// A threat judged under the judged twist, with its presence (before its times
    /// become the real twist's: the judged twist's are continuous across the hold's
    /// threshold, the real ones are infinite at rest).
    fn present(&self, mut t: Threat) -> Threat {
        t.presence = threat::presence(t.ttc_s, self.platform.horizon, self.horizon_taper);
        t
    }

    /// The platform's pose in the odometry frame at `now_ns`, by dead reckoning.
    pub fn pose_at(&self, now_ns: u64) -> nalgebra::Isometry2<f64> {
        self.odometry.pose_at(now_ns)
    }

    /// The evidence map (empty unless `perception.mode = "map"`).
    pub fn map(&self) -> &EvidenceMap {
        &self.map
    }

    /// The obstacles of the last evaluation.
    pub fn obstacles(&self) -> &ObstacleSet {
        &self.obstacles
    }
}

/// Whether threat `a` is worse than `b`: there and `b` not, or sooner by `rank` (the
/// smaller time to collision or path length). A tie is not worse.
fn worse(a: Option<&Threat>, b: Option<&Threat>, rank: RankBy) -> bool {
    match (a, b) {
        (Some(_), None) => true,
        (None, _) => false,
        (Some(a), Some(b)) => {
            let key = |t: &Threat| match rank {
                RankBy::Ttc => t.ttc_s,
                RankBy::Path => t.path_length_m,
            };
            key(a) < key(b)
        }
    }
}

/// How long earlier readings are kept as free-space evidence: `collision.trim_memory`
/// when the trim is on.
fn memory_ns(config: &Config) -> u64 {
    let c = &config.collision;
    if c.free_space_trim && c.bearing == crate::config::BearingMode::WorstCase {
        secs_to_ns(c.trim_memory)
    } else {
        0
    }
}

/// The hold of a configuration: `collision.hold_distance` with the exact model; the
/// thesis model is kept as the spec gives it.
fn hold_of(config: &Config) -> Hold {
    let distance = match config.collision.model {
        ModelKind::Exact => config.collision.hold_distance,
        ModelKind::Thesis => 0.0,
    };
    Hold::new(
        distance / config.platform.horizon,
        config.platform.l1 + config.platform.l2,
        config.collision.speed_memory,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::wire::{GroupCount, pulse::range_m_to_pulse_us};

    /// The references: each sensor's latest reading placed by the bearings.
    fn readings_config() -> Config {
        let mut c = Config::default();
        c.perception.mode = PerceptionMode::Readings;
        c
    }

    fn wall_ahead(range_m: f64) -> RangeFrame {
        let mut f = RangeFrame::new(7, 0, 0, GroupCount::One);
        for id in 1..=12 {
            // Sensors 8 and 9 look ahead; the others see nothing.
            let r = if id == 8 || id == 9 { range_m } else { 6.4 };
            f.set_reading(id, range_m_to_pulse_us(r), true).unwrap();
        }
        f
    }

    #[test]
    fn a_wall_ahead_is_the_threat_when_driving_at_it() {
        let mut config = readings_config();
        config.collision.bearing = crate::config::BearingMode::Axis;
        let mut p = Perception::new(&config);
        p.take_twist(Twist::new(0.5, 0.0, 0.0), 1_000);
        p.take_frame(&wall_ahead(1.5), 1_000);
        let t = p.evaluate(1_000).expect("a threat");
        assert!(t.sensor == 8 || t.sensor == 9);
        let along = 1.5 * 15f64.to_radians().cos() + 0.29 - 0.293;
        assert!((t.path_length_m - along).abs() < 0.01, "{t:?}");
        // 0.2 s later, dead reckoning has carried the wall 0.1 m closer.
        let later = p.evaluate(200_001_000).expect("a threat");
        assert!(
            (later.path_length_m - (along - 0.1)).abs() < 0.01,
            "{later:?}"
        );
        // Backing away, the wall is no longer in the path.
        p.take_twist(Twist::new(-0.3, 0.0, 0.0), 200_001_000);
        assert!(p.evaluate(200_001_000).is_none());
        assert_eq!(p.obstacles().len(), 2);
    }

    #[test]
    fn at_rest_in_front_of_the_wall_it_keeps_pushing_until_the_platform_backs_off() {
        let mut p = Perception::new(&readings_config());
        p.take_twist(Twist::new(0.3, 0.0, 0.0), 1_000);
        p.take_frame(&wall_ahead(0.6), 1_000);
        let moving = p.evaluate(1_000).expect("a threat while driving at it");
        assert!(!moving.held && moving.approach_speed_mps > 0.29);
        // Stopped: the wall is judged along the last motion, with no speed.
        p.take_twist(Twist::default(), 2_000);
        p.take_frame(&wall_ahead(0.6), 2_000);
        let held = p.evaluate(2_000).expect("held");
        assert!(held.held);
        assert!((held.path_length_m - moving.path_length_m).abs() < 1e-9);
        assert_eq!(held.approach_speed_mps, 0.0);
        assert_eq!(held.ttc_s, f64::INFINITY);
        let o = p.obstacles().iter().find(|o| o.assessment.in_path).unwrap();
        assert_eq!(o.assessment.approach_speed_mps, Some(0.0));
        // Creeping at 1 cm/s: judged at the hold speed, real (slow) approach speed.
        p.take_twist(Twist::new(0.01, 0.0, 0.0), 3_000);
        let creeping = p.evaluate(3_000).expect("still in the path");
        assert!(creeping.held && (creeping.approach_speed_mps - 0.01).abs() < 1e-9);
        // Backing off a little releases it.
        p.take_twist(Twist::new(-0.02, 0.0, 0.0), 4_000);
        assert!(p.evaluate(4_000).is_none());
        p.take_twist(Twist::default(), 5_000);
        assert!(
            p.evaluate(5_000).is_none(),
            "the last motion was away from it"
        );
    }

    #[test]
    fn a_zero_hold_distance_and_the_thesis_model_do_not_hold() {
        let mut config = readings_config();
        config.collision.hold_distance = 0.0;
        let mut p = Perception::new(&config);
        p.take_twist(Twist::new(0.3, 0.0, 0.0), 1_000);
        p.take_frame(&wall_ahead(0.6), 1_000);
        assert!(p.evaluate(1_000).is_some());
        p.take_twist(Twist::default(), 2_000);
        assert!(
            p.evaluate(2_000).is_none(),
            "at rest nothing is in the path"
        );
        // The thesis model is the reference as the spec gives it: never held.
        config.collision.hold_distance = 0.5;
        config.collision.model = crate::config::ModelKind::Thesis;
        let mut hold = hold_of(&config);
        hold.observe(&Twist::new(0.3, 0.0, 0.0), 0);
        assert!(!hold.judge(&Twist::default(), 1_000).held);
        config.collision.model = crate::config::ModelKind::Exact;
        let mut hold = hold_of(&config);
        hold.observe(&Twist::new(0.3, 0.0, 0.0), 0);
        assert!(hold.judge(&Twist::default(), 1_000).held);
    }

    /// The references with `collision.predict_with` set, the wall 1.5 m ahead of the
    /// front sensors, the platform measured at `measured` and the operator asking for
    /// `intent`, both received at `t`.
    fn predicting(with: PredictWith, measured: Twist, intent: Twist, t: u64) -> Perception {
        let mut config = readings_config();
        config.collision.bearing = crate::config::BearingMode::Axis;
        config.collision.predict_with = with;
        let mut p = Perception::new(&config);
        p.take_twist(measured, t);
        let judged_again = p.take_intent(intent, t);
        assert_eq!(judged_again, with != PredictWith::Measured);
        p.take_frame(&wall_ahead(1.5), t);
        p
    }

    #[test]
    fn the_intent_predicts_while_fresh_and_the_measured_twist_after() {
        let (rest, ahead) = (Twist::default(), Twist::new(0.5, 0.0, 0.0));
        // Standing, never moved: the measured twist sees nothing in the path.
        assert!(
            predicting(PredictWith::Measured, rest, ahead, 1_000)
                .evaluate(1_000)
                .is_none()
        );
        // The operator pushes forward: the intent's path meets the wall at once.
        let mut p = predicting(PredictWith::Intent, rest, ahead, 1_000);
        let t = p.evaluate(1_000).expect("the wall in the intended path");
        assert!((t.approach_speed_mps - 0.5).abs() < 1e-9, "{t:?}");
        assert!(p.obstacles().iter().any(|o| o.assessment.in_path));
        // 0.3 s later (perception.stale_after) it still counts; after that the
        // measured twist predicts again, on a fresh frame.
        let later = 1_000 + 300_000_000;
        p.take_frame(&wall_ahead(1.5), later);
        assert_eq!(p.fresh_intent(later), Some(ahead));
        assert!(p.evaluate(later).is_some());
        p.take_frame(&wall_ahead(1.5), later + 1);
        assert_eq!(p.fresh_intent(later + 1), None);
        assert!(p.evaluate(later + 1).is_none());
        // A refused intent predicts nothing either.
        let mut p = predicting(PredictWith::Intent, rest, ahead, 1_000);
        assert!(p.refuse_intent());
        assert!(p.evaluate(1_000).is_none());
    }

    #[test]
    fn both_takes_the_worse_threat_of_the_two_paths() {
        let slow = Twist::new(0.35, 0.0, 0.0);
        let fast = Twist::new(0.6, 0.0, 0.0);
        let back = Twist::new(-0.3, 0.0, 0.0);
        let ttc = |with, measured, intent| {
            predicting(with, measured, intent, 1_000)
                .evaluate(1_000)
                .map(|t| t.ttc_s)
        };
        let by_measure = ttc(PredictWith::Measured, slow, fast).expect("measured path");
        let by_intent = ttc(PredictWith::Intent, slow, fast).expect("intended path");
        assert!(by_intent < by_measure, "{by_intent} {by_measure}");
        // The operator asks for more than the base does yet: the intent is worse.
        assert_eq!(ttc(PredictWith::Both, slow, fast), Some(by_intent));
        // The operator asks to back off while the base still moves ahead: the
        // measured path is worse, and its obstacles are the ones kept.
        assert_eq!(ttc(PredictWith::Intent, slow, back), None);
        let mut p = predicting(PredictWith::Both, slow, back, 1_000);
        assert_eq!(p.evaluate(1_000).map(|t| t.ttc_s), Some(by_measure));
        assert!(p.obstacles().iter().any(|o| o.assessment.in_path));
        // The same on the evidence map.
        let mut config = Config::default();
        config.collision.predict_with = PredictWith::Both;
        let mut m = Perception::new(&config);
        let (_, now) = drive_at_wall(&mut m);
        m.take_intent(Twist::new(0.8, 0.0, 0.0), now);
        let both = m.evaluate(now).expect("the wall");
        assert!((both.approach_speed_mps - 0.8).abs() < 1e-9, "{both:?}");
        m.take_intent(back, now);
        let both = m.evaluate(now).expect("the wall");
        assert!((both.approach_speed_mps - 0.3).abs() < 1e-9, "{both:?}");
    }

    #[test]
    fn stale_readings_are_dropped() {
        let mut p = Perception::new(&readings_config());
        p.take_twist(Twist::new(0.5, 0.0, 0.0), 1);
        p.take_frame(&wall_ahead(1.0), 1);
        assert!(p.evaluate(1).is_some());
        assert!(p.evaluate(1 + 300_000_001).is_none());
    }

    const MS: u64 = 1_000_000;

    /// A frame of the whole ring at firmware time `k`·100 ms: `ranges[i]` for sensor
    /// i + 1 (6.4 m: nothing seen).
    fn ring_frame(k: u64, ranges: &[f64; 12]) -> RangeFrame {
        let mut f = RangeFrame::new(k as u16, (k * 100_000) as u32, 0, GroupCount::One);
        for (i, &r) in ranges.iter().enumerate() {
            f.set_reading(i as u8 + 1, range_m_to_pulse_us(r), true)
                .unwrap();
        }
        f
    }

    /// Drives `frames` ring frames at 10 Hz into `p` under `twist`, each arriving 40 ms
    /// after its trigger, with `ranges(k)` as the ranges of frame k; returns the time of
    /// the last arrival.
    fn drive(
        p: &mut Perception,
        twist: Twist,
        frames: u64,
        ranges: impl Fn(u64) -> [f64; 12],
    ) -> u64 {
        let t0 = 1_000 * MS;
        let mut now = t0;
        for k in 0..frames {
            now = t0 + k * 100 * MS + 40 * MS;
            p.take_twist(twist, now - 10 * MS);
            p.take_frame(&ring_frame(k, &ranges(k)), now);
        }
        now
    }

    /// A wall 2 m ahead of the origin, heard by the two front sensors (8 and 9, at
    /// ±15°, 0.29 m forward), while the platform drives at it at 0.3 m/s for ten
    /// frames, so its range shrinks; returns the wall's x and the time of the last frame.
    fn drive_at_wall(p: &mut Perception) -> (f64, u64) {
        let wall_x = 2.0;
        let now = drive(p, Twist::new(0.3, 0.0, 0.0), 10, |k| {
            let x = 0.29 + 0.3 * (k as f64 * 0.1);
            let r = (wall_x - x) / 15f64.to_radians().cos();
            let mut v = [6.4; 12];
            v[7] = r;
            v[8] = r;
            v
        });
        (wall_x, now)
    }

    #[test]
    fn the_map_places_a_wall_ahead_at_its_distance_and_dead_reckons_it() {
        let mut p = Perception::new(&Config::default());
        let (wall_x, now) = drive_at_wall(&mut p);
        let t = p.evaluate(now).expect("the wall is a threat");
        // Where the front edge (0.293 m) is now, and the wall's distance from it.
        let front = 0.293 + 0.3 * ((now - 1_000 * MS) as f64 * 1e-9);
        let expect = wall_x - front;
        assert!((t.path_length_m - expect).abs() < 0.08, "{t:?} vs {expect}");
        assert!(t.sensor == 8 || t.sensor == 9, "{t:?}");
        // Half a second on without a frame, the wall has come 0.15 m closer (the
        // readings' arcs are stale by then, so only the occupied cells remain: within a
        // cell and the band of where the arcs put it).
        let later = p.evaluate(now + 500 * MS).expect("still a threat");
        assert!(
            (later.path_length_m - (t.path_length_m - 0.15)).abs() < 0.06,
            "{later:?}"
        );
        // Backing away: nothing in the path.
        p.take_twist(Twist::new(-0.3, 0.0, 0.0), now + 500 * MS);
        assert!(p.evaluate(now + 500 * MS).is_none());
    }

    #[test]
    fn the_exported_map_shows_the_wall_ahead_occupied_and_the_way_to_it_free() {
        let mut p = Perception::new(&Config::default());
        let (wall_x, now) = drive_at_wall(&mut p);
        let mut out = Box::new(ipc_types::map::MapSample::default());
        p.map().export(now, &p.pose_at(now), &mut out);
        assert_eq!((out.cols, out.rows), (161, 161));
        let pose = p.pose_at(now);
        assert!((f64::from(out.pose_x_m) - pose.translation.x).abs() < 1e-6);
        // Along the platform's axis: free cells before the wall, occupied ones at it.
        let (mut free_before, mut occupied_at) = (0, 0);
        for row in 0..usize::from(out.rows) {
            for col in 0..usize::from(out.cols) {
                let (x, y) = out.cell_in_base(col, row);
                let code = out.cell(col, row).unwrap();
                let ahead = f64::from(x) + pose.translation.x;
                if y.abs() > 0.1 || code == ipc_types::map::UNKNOWN {
                    continue;
                }
                if ahead > 0.6 && ahead < wall_x - 0.3 && code < 50 {
                    free_before += 1;
                }
                if (ahead - wall_x).abs() < 0.1 && code >= out.occupied_threshold {
                    occupied_at += 1;
                }
            }
        }
        assert!(free_before > 10, "{free_before}");
        assert!(occupied_at > 0, "{occupied_at}");
    }

    /// The 1.4 m corridor with rough walls, its sides 0.42 m from the side sensors: each
    /// sensor hears the nearer wall at the edge of its cone nearest to the wall's normal,
    /// the cone of a wall being pattern D's (40°, as the simulator hears it): the
    /// distance from the sensor to that wall over the sine of the edge's angle to it.
    /// The front and back pairs too, about a metre ahead and behind.
    fn corridor(_: u64) -> [f64; 12] {
        let c = Config::default();
        let d = c.sonar.half_angle_d_deg;
        let mut v = [6.4; 12];
        for (i, s) in c.platform.sensors.iter().enumerate() {
            // The wall on the side the beam leans to, and the edge nearest its normal.
            let (wall, normal) = if s.heading_deg.to_radians().sin() >= 0.0 {
                (0.7 - s.y, 90.0)
            } else {
                (0.7 + s.y, -90.0)
            };
            let off = (normal - s.heading_deg + 540.0) % 360.0 - 180.0;
            let edge = off.abs().min(d).copysign(off);
            let to_wall = (90.0 - (off - edge).abs()).to_radians().sin();
            v[i] = wall / to_wall;
        }
        v
    }

    /// The side and diagonal sensors hear their walls within half a metre; the map
    /// keeps those echoes out of the path. What it cannot clear is the front pair's
    /// horizon: they too hear the walls, a metre ahead at their cones' edges, so
    /// nothing beyond is seen, and the worst case over their arcs stays (SPEC §5.1:
    /// unknown cells on a current arc are judged), about 0.9 m along the path.
    #[test]
    fn in_the_corridor_the_map_keeps_the_side_walls_out_of_the_path() {
        let twist = Twist::new(0.5, 0.0, 0.0);
        let mut p = Perception::new(&Config::default());
        let now = drive(&mut p, twist, 30, corridor);
        let horizon = corridor(0)[7];
        assert!((1.0..1.05).contains(&horizon), "{horizon}");
        let threat = p.evaluate(now);
        assert!(
            threat.is_none_or(|t| [8, 9].contains(&t.sensor) && t.path_length_m > 0.85),
            "{threat:?}"
        );
        // The worst case without the trim puts a side cone's edge in the path.
        let mut config = readings_config();
        config.collision.free_space_trim = false;
        let mut r = Perception::new(&config);
        let now = drive(&mut r, twist, 30, corridor);
        let threat = r.evaluate(now);
        assert!(threat.is_some_and(|t| t.path_length_m < 0.5), "{threat:?}");
    }

    #[test]
    fn a_thin_post_ahead_heard_by_one_sensor_is_a_threat_at_once() {
        let twist = Twist::new(0.5, 0.0, 0.0);
        let mut p = Perception::new(&Config::default());
        // Open space for a second, then a post 1.5 m ahead of sensor 8, on its axis,
        // that only sensor 8 hears (a dowel is heard only near the axis).
        let now = drive(&mut p, twist, 10, |_| [6.4; 12]);
        assert!(p.evaluate(now).is_none());
        let mut v = [6.4; 12];
        v[7] = 1.5;
        let arrival = now + 100 * MS;
        p.take_twist(twist, arrival - 10 * MS);
        p.take_frame(&ring_frame(10, &v), arrival);
        let t = p
            .evaluate(arrival)
            .expect("the post, from its first reading");
        assert_eq!(t.sensor, 8);
    }

    #[test]
    fn someone_who_steps_away_disappears_and_the_rolling_window_forgets() {
        let mut p = Perception::new(&Config::default());
        // The platform drove forward, then stopped 0.4 m from someone in front of the
        // front sensors 8 and 9: the hold keeps them in the path.
        p.take_twist(Twist::new(0.3, 0.0, 0.0), 500 * MS);
        let mut v = [6.4; 12];
        v[7] = 0.4;
        v[8] = 0.4;
        let now = drive(&mut p, Twist::default(), 3, |_| v);
        assert!(p.evaluate(now).is_some_and(|t| t.held));
        let eight = *p.platform.sensor(8).unwrap();
        let point = p.odometry.pose_at(now) * eight.point_at(0.4, 0.0);
        let fresh = p.map().log_odds(point, now);
        let threshold = Config::default().perception.map.occupied_threshold as f32;
        assert!(fresh >= threshold, "{fresh}");
        // Unobserved, the evidence is kept (`unobserved_decay = inf`): heard near an
        // axis, it may be a thin post, and no reading has said it has gone. Only the
        // plain decay of the watch (stale_after) has taken its share.
        let kept = p.map().log_odds(point, now + 20_000 * MS);
        assert!(kept > 0.8 * fresh, "{kept} against {fresh}");
        // They step away: the front sensors see far again and clear the cells.
        let mut away = p.clone();
        let mut t = now;
        for k in 3..8 {
            t = 1_000 * MS + k * 100 * MS + 40 * MS;
            away.take_frame(&ring_frame(k, &[6.4; 12]), t);
        }
        assert!(away.evaluate(t).is_none());
        assert!(away.map().log_odds(point, t) < 0.0);
        // Driven 10 m on, the cell has scrolled out of the 8 m window: unknown.
        let mut q = p.clone();
        q.take_twist(Twist::new(0.5, 0.0, 0.0), now);
        let far = now + 20_000 * MS;
        q.take_twist(Twist::default(), far);
        q.take_frame(&ring_frame(40, &[6.4; 12]), far);
        assert_eq!(q.map().log_odds(point, far), 0.0);
    }

    /// The force the linear law gives, times the presence, for one obstacle point
    /// under `twist`, judged as the perception judges it (hold included).
    fn present_force(config: &Config, p: nalgebra::Point2<f64>, twist: Twist) -> f64 {
        use crate::collision::SweptPath;
        use crate::haptics::law::Law;
        let platform = Platform::from_config(config);
        let mut hold = hold_of(config);
        hold.observe(&Twist::new(0.3, 0.0, 0.0), 0);
        hold.observe(&twist, 1_000);
        let judged = hold.judge(&twist, 1_000);
        let path = Model::from_config(config).path(&judged.twist);
        let o = threat::Obstacle {
            reading: Reading::new(8, 1.0, 0),
            point: p,
            assessment: path.assess(p),
            touching: false,
        };
        let Some(t) = Threat::of(&o) else {
            return 0.0;
        };
        let presence = threat::presence(t.ttc_s, platform.horizon, config.collision.horizon_taper);
        let t = Threat { presence, ..t }.with_real_time(&judged);
        let law = Law::from_config(&config.haptics, platform.v_max);
        t.presence * law.force_for(Some((t.path_length_m, t.approach_speed_mps)))
    }

    proptest::proptest! {
        /// Nothing steps as an obstacle crosses the horizon or the hold's speed
        /// threshold: a 0.1 % change of speed about either crossing changes the force
        /// by little. Without the taper, the horizon crossing steps by c·v.
        #[test]
        fn the_force_does_not_step_at_the_horizon_or_the_hold_threshold(
            x in 0.45f64..4.0,
            y in -0.25f64..0.25,
            e in -1e-3f64..1e-3,
            at_hold in proptest::bool::ANY,
        ) {
            let config = Config::default();
            let p = nalgebra::Point2::new(x, y);
            let path = x - config.platform.front;
            // The speed at which the point is exactly at the horizon, or the hold's.
            let v0 = if at_hold {
                config.collision.hold_distance / config.platform.horizon
            } else {
                path / config.platform.horizon
            };
            let f = |v: f64| present_force(&config, p, Twist::new(v, 0.0, 0.0));
            let step = (f(v0 * (1.0 + e)) - f(v0)).abs();
            proptest::prop_assert!(step < 0.05, "step {step} N at v {v0}, x {x}");
        }
    }

    #[test]
    fn without_the_taper_the_force_steps_at_the_horizon() {
        let mut config = Config::default();
        config.collision.horizon_taper = 0.0;
        let p = nalgebra::Point2::new(2.5, 0.0);
        let v0 = (2.5 - 0.293) / config.platform.horizon;
        let inside = present_force(&config, p, Twist::new(v0 * 1.001, 0.0, 0.0));
        let outside = present_force(&config, p, Twist::new(v0 * 0.999, 0.0, 0.0));
        assert!(inside - outside > 0.5, "{inside} {outside}");
        config.collision.horizon_taper = 1.0;
        let tapered = present_force(&config, p, Twist::new(v0 * 1.001, 0.0, 0.0));
        assert!(tapered < 0.01, "{tapered}");
    }
}
