//! The perception stage as the daemon's thread and the offline runs (replay, course)
//! both drive it: inputs in, the snapshot for the haptic loop out.

use super::Perception;
use super::snapshot::Snapshot;
use crate::collision::Twist;
use crate::config::Config;
use ipc_types::wire::RangeFrame;

/// Perception plus what the loop needs to judge staleness.
#[derive(Debug, Clone)]
pub struct PerceptionStage {
    perception: Perception,
    snapshot: Snapshot,
}

impl PerceptionStage {
    /// A stage of a (validated) configuration, link down, no inputs yet.
    pub fn new(config: &Config) -> Self {
        Self {
            perception: Perception::new(config),
            snapshot: Snapshot::default(),
        }
    }

    /// A range frame that arrived at `arrival_ns`.
    pub fn frame(&mut self, frame: &RangeFrame, arrival_ns: u64) {
        self.perception.take_frame(frame, arrival_ns);
        self.snapshot.frame_seq = u32::from(frame.seq);
        self.snapshot.frame_arrival_ns = arrival_ns;
        self.snapshot.link_up = true;
    }

    /// A twist received at `received_ns`.
    pub fn twist(&mut self, twist: Twist, received_ns: u64) {
        self.perception.take_twist(twist, received_ns);
        self.snapshot.twist_ns = received_ns;
        self.snapshot.twist_refused = false;
    }

    /// A twist was refused (`source.twist_limit`): the dead reckoning never sees it,
    /// the last accepted twist ages towards stale, and the loop says FAULT until an
    /// accepted one comes.
    pub fn twist_refused(&mut self) {
        self.snapshot.twist_refused = true;
    }

    /// The operator's intended twist (`<prefix>/command`) received at `received_ns`.
    /// Returns whether the threat may change by it (`collision.predict_with` is not
    /// `"measured"`), that is whether it is worth judging again.
    pub fn intent(&mut self, twist: Twist, received_ns: u64) -> bool {
        self.perception.take_intent(twist, received_ns)
    }

    /// The intended twist was refused (`source.twist_limit`): the measured twist
    /// predicts until a sane one comes; no FAULT, the platform's own twist is fine.
    /// Returns whether the threat may change by it.
    pub fn intent_refused(&mut self) -> bool {
        self.perception.refuse_intent()
    }

    /// The serial link came up or went down.
    pub fn link(&mut self, up: bool) {
        self.snapshot.link_up = up;
    }

    /// Takes the reloadable parts of a new configuration.
    pub fn reconfigure(&mut self, config: &Config) {
        self.perception.reconfigure(config);
    }

    /// The snapshot for the loop before the map is settled, if the frames taken since
    /// the last evaluation left free evidence to sweep: their echoes judged at `now_ns`
    /// ([`Perception::evaluate_early`]). The caller hands it over, then calls
    /// [`Self::settle`] and [`Self::evaluate`]; `None` when there is nothing to settle
    /// (the evaluation alone is as quick).
    pub fn evaluate_early(&mut self, now_ns: u64) -> Option<Snapshot> {
        if !self.perception.unsettled() {
            return None;
        }
        self.snapshot.threat = self.perception.evaluate_early(now_ns);
        self.snapshot.evaluated_ns = now_ns;
        Some(self.snapshot)
    }

    /// Sweeps the free evidence still waiting into the map ([`Perception::settle`]);
    /// [`Self::evaluate`] does it first if it has not been done.
    pub fn settle(&mut self) {
        self.perception.settle();
    }

    /// Judges everything again at `now_ns` (the map settled first) and returns the
    /// snapshot for the loop.
    pub fn evaluate(&mut self, now_ns: u64) -> Snapshot {
        self.snapshot.threat = self.perception.evaluate(now_ns);
        self.snapshot.evaluated_ns = now_ns;
        self.snapshot
    }

    /// The perception of the last evaluation (its obstacles).
    pub fn perception(&self) -> &Perception {
        &self.perception
    }
}

#[cfg(test)]
mod tests {
    use super::PerceptionStage;
    use crate::collision::Twist;
    use crate::config::{Config, PerceptionMode};
    use ipc_types::wire::{GroupCount, RangeFrame, pulse::range_m_to_pulse_us};

    const MS: u64 = 1_000_000;

    /// The whole ring in one frame: sensors 8 and 9, which look ahead, hear a wall at
    /// `ahead_m`, and the other ten read nothing, so clear their cones.
    fn wall_ahead(seq: u16, ahead_m: f64) -> RangeFrame {
        let mut f = RangeFrame::new(seq, u32::from(seq) * 50_000, 0, GroupCount::One);
        for id in 1..=12 {
            let r = if id == 8 || id == 9 { ahead_m } else { 6.4 };
            f.set_reading(id, range_m_to_pulse_us(r), true).unwrap();
        }
        f
    }

    #[test]
    fn a_wall_first_heard_is_handed_over_before_the_frame_is_settled() {
        let mut stage = PerceptionStage::new(&Config::default());
        let mut now = 1_000 * MS;
        stage.twist(Twist::new(0.3, 0.0, 0.0), now);
        // Nothing ahead, then the wall.
        for seq in 1..=4 {
            stage.frame(&wall_ahead(seq, 6.4), now);
            assert!(stage.evaluate_early(now).is_some(), "the clear cones wait");
            assert!(stage.evaluate(now).threat.is_none());
            assert!(
                stage.evaluate_early(now).is_none(),
                "nothing left to settle"
            );
            now += 50 * MS;
            stage.twist(Twist::new(0.3, 0.0, 0.0), now);
        }
        stage.frame(&wall_ahead(5, 1.5), now);
        let early = stage.evaluate_early(now).expect("unsettled").threat;
        let early = early.expect("the wall, from its echoes alone");
        assert!(early.sensor == 8 || early.sensor == 9, "{early:?}");
        let settled = stage.evaluate(now).threat.expect("still the wall");
        // The free sweeps take threats away or leave them: the settled threat is no
        // nearer (within a cell's diagonal: an occupied cell is judged at its centre,
        // an unknown arc point where it lies).
        assert!(
            settled.path_length_m >= early.path_length_m - 0.05 * std::f64::consts::SQRT_2,
            "{early:?} then {settled:?}"
        );
    }

    #[test]
    fn the_references_have_nothing_to_settle() {
        let mut config = Config::default();
        config.perception.mode = PerceptionMode::Readings;
        let mut stage = PerceptionStage::new(&config);
        stage.twist(Twist::new(0.3, 0.0, 0.0), 1_000 * MS);
        stage.frame(&wall_ahead(1, 1.5), 1_000 * MS);
        assert!(stage.evaluate_early(1_000 * MS).is_none());
        assert!(stage.evaluate(1_000 * MS).threat.is_some());
    }
}
