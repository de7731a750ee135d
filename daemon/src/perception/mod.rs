//! Perception: range frames and twists in, the current obstacles and the threat out
//! (SPEC §5, §7.4).
//!
//! Readings are kept per sensor with the odometry pose they were taken at; on every
//! frame and every twist the obstacles are carried into the current base frame by dead
//! reckoning and judged again against the path of the current twist.

pub mod odometry;
pub mod stage;
pub mod store;

use crate::collision::bearing::{BeamModel, Reading};
use crate::collision::threat::{ObstacleSet, Threat, evaluate};
use crate::collision::{CollisionModel, Model, Twist};
use crate::config::{Config, MAX_SENSORS_IN_RING};
use crate::platform::Platform;
use crate::time::secs_to_ns;
use ipc_types::wire::RangeFrame;
use odometry::Odometry;
use store::ReadingStore;

/// The perception stage of one daemon.
#[derive(Debug, Clone)]
pub struct Perception {
    platform: Platform,
    model: Model,
    beam: BeamModel,
    store: ReadingStore,
    odometry: Odometry,
    readings: [Reading; MAX_SENSORS_IN_RING],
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
            store: ReadingStore::new(p.filter, secs_to_ns(p.stale_after)),
            odometry: Odometry::default(),
            readings: [Reading::new(0, 0.0, 0); MAX_SENSORS_IN_RING],
            obstacles: ObstacleSet::default(),
        }
    }

    /// Takes the reloadable parts of a new configuration: `[collision]`, `[sonar]` and
    /// `[perception]`. The platform needs a restart.
    pub fn reconfigure(&mut self, config: &Config) {
        self.model = Model::new(config.collision.model, &self.platform);
        self.beam = BeamModel::from_config(config);
        let p = &config.perception;
        self.store.reconfigure(p.filter, secs_to_ns(p.stale_after));
    }

    /// Takes a range frame that arrived at `arrival_ns`.
    pub fn take_frame(&mut self, frame: &RangeFrame, arrival_ns: u64) {
        let pose = self.odometry.pose_at(arrival_ns);
        self.store.take_frame(frame, arrival_ns, pose);
    }

    /// Takes a twist received at `stamp_ns`.
    pub fn take_twist(&mut self, twist: Twist, stamp_ns: u64) {
        self.odometry.update(twist, stamp_ns);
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
        let path = self.model.path(&self.odometry.twist());
        evaluate(
            &self.beam,
            &self.platform,
            &path,
            &self.readings[..n],
            &mut self.obstacles,
        )
    }

    /// The obstacles of the last evaluation.
    pub fn obstacles(&self) -> &ObstacleSet {
        &self.obstacles
    }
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
    fn stale_readings_are_dropped() {
        let mut p = Perception::new(&Config::default());
        p.take_twist(Twist::new(0.5, 0.0, 0.0), 1);
        p.take_frame(&wall_ahead(1.0), 1);
        assert!(p.evaluate(1).is_some());
        assert!(p.evaluate(1 + 300_000_001).is_none());
    }
}
