//! Perception: range frames and twists in, the current obstacles and the threat out
//! (SPEC §5, §7.4).
//!
//! Readings are kept per sensor with the odometry pose they were taken at; on every
//! frame and every twist the obstacles are carried into the current base frame by dead
//! reckoning and judged again against the path of the current twist.

pub mod bearing;
pub mod odometry;
pub mod reading;
pub mod snapshot;
pub mod stage;
pub mod store;
pub mod threat;

use crate::collision::hold::Hold;
use crate::collision::{CollisionModel, Model, Twist};
use crate::config::{Config, MAX_SENSORS_IN_RING};
use crate::platform::Platform;
use crate::time::secs_to_ns;
use bearing::{BeamModel, Evidence};
use ipc_types::wire::RangeFrame;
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
    }

    /// Takes a range frame that arrived at `arrival_ns`.
    pub fn take_frame(&mut self, frame: &RangeFrame, arrival_ns: u64) {
        let pose = self.odometry.pose_at(arrival_ns);
        self.store.take_frame(frame, arrival_ns, pose);
    }

    /// Takes a twist received at `stamp_ns`.
    pub fn take_twist(&mut self, twist: Twist, stamp_ns: u64) {
        self.odometry.update(twist, stamp_ns);
        self.hold.observe(&self.odometry.twist());
    }

    /// The twist in force.
    pub fn twist(&self) -> Twist {
        self.odometry.twist()
    }

    /// Judges every current reading at `now_ns` and returns the threat; the obstacles
    /// are in [`Self::obstacles`] afterwards.
    pub fn evaluate(&mut self, now_ns: u64) -> Option<Threat> {
        let now_pose = self.odometry.pose_at(now_ns).inverse();
        let n = self
            .store
            .current(now_ns, |then| now_pose * then, &mut self.readings);
        let m = self
            .store
            .history(now_ns, |then| now_pose * then, &mut self.history);
        self.evidence
            .fill(&self.platform, &self.readings[..n], &self.history[..m]);
        let judged = self.hold.judge(&self.odometry.twist());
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
        threat.map(|t| t.with_real_time(&judged))
    }

    /// The obstacles of the last evaluation.
    pub fn obstacles(&self) -> &ObstacleSet {
        &self.obstacles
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
        crate::config::ModelKind::Exact => config.collision.hold_distance,
        crate::config::ModelKind::Thesis => 0.0,
    };
    Hold::new(
        distance / config.platform.horizon,
        config.platform.l1 + config.platform.l2,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::wire::{GroupCount, pulse::range_m_to_pulse_us};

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
        let mut config = Config::default();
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
        let mut p = Perception::new(&Config::default());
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
        let mut config = Config::default();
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
        hold.observe(&Twist::new(0.3, 0.0, 0.0));
        assert!(!hold.judge(&Twist::default()).held);
        config.collision.model = crate::config::ModelKind::Exact;
        let mut hold = hold_of(&config);
        hold.observe(&Twist::new(0.3, 0.0, 0.0));
        assert!(hold.judge(&Twist::default()).held);
    }

    #[test]
    fn stale_readings_are_dropped() {
        let mut p = Perception::new(&Config::default());
        p.take_twist(Twist::new(0.5, 0.0, 0.0), 1);
        p.take_frame(&wall_ahead(1.0), 1);
        assert!(p.evaluate(1).is_some());
        assert!(p.evaluate(1 + 300_000_001).is_none());
    }
}
