//! The whole loop in one process and in simulated time: simulator → wire bytes → the
//! real [`Decoder`] → [`Perception`] → the real [`HapticTick`] → force sample → the
//! virtual operator → twist → simulator. One [`ClosedLoop::tick`] is one period of the
//! haptic loop (`rt.rate_hz`). Nothing reads the wall clock, so a run is exactly
//! repeatable, and it answers the thesis's question for a scenario: is the collision
//! prevented?
//!
//! With [`ClosedLoop::with_oracle`] every tick also asks the [`Oracle`] what the force
//! should have been, from the true world, pose and twist after the step, so the sample
//! and the verdict of one tick describe the same instant.
//!
//! The operator's intended twist (before the base's acceleration limit) reaches the
//! perception at 100 Hz, as `hapticd-omega` publishes it on `<prefix>/command`, so the
//! course runs `collision.predict_with` through the same interface as the daemon.
//!
//! Simulated time starts at 0; the pipeline sees it shifted by [`EPOCH_NS`], because
//! the haptic loop takes a stamp of 0 to mean "never".
//!
//! ```
//! use hapticd::config::Config;
//! use hapticd::sim::{closed_loop::ClosedLoop, scenario::Scenario};
//! let config = Config::default();
//! let mut run = ClosedLoop::new(&Scenario::builtin("wall_head_on").unwrap(), &config).unwrap();
//! let outcome = run.run();
//! assert!(!outcome.collided && outcome.peak_force_n > 0.0, "{outcome:?}");
//! ```

use super::operator::Operator;
use super::oracle::{Oracle, Verdict};
use super::scenario::Scenario;
use super::{SimError, Simulator};
use crate::config::Config;
use crate::haptics::tick::{HapticTick, LoopConfig};
use crate::perception::Perception;
use crate::perception::snapshot::Snapshot;
use crate::perception::stage::PerceptionStage;
use ipc_types::force::ForceSample;
use ipc_types::wire::{DecodeStats, Decoder, Message};

/// What the pipeline's clock reads at simulated time 0 (ns).
pub const EPOCH_NS: u64 = 1_000_000_000;

/// How often the operator's intended twist reaches the perception (ns): the 100 Hz of
/// `hapticd-omega`'s rate control on `<prefix>/command`.
pub const INTENT_PERIOD_NS: u64 = 10_000_000;

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// The scenario's name.
    pub scenario: String,
    /// The platform hit something.
    pub collided: bool,
    /// The platform reached the goal.
    pub goal_reached: bool,
    /// Simulated time at the end (s).
    pub time_s: f64,
    /// When it reached the goal (s).
    pub goal_s: Option<f64>,
    /// When it hit (s).
    pub collision_s: Option<f64>,
    /// How fast it hit: the speed of the footprint point that touched (m/s).
    pub impact_speed_mps: Option<f64>,
    /// Smallest gap between footprint and obstacles (m).
    pub min_clearance_m: f64,
    /// Ground covered (m).
    pub distance_m: f64,
    /// Largest force magnitude sent (N).
    pub peak_force_n: f64,
    /// Time with a threat in the path (s).
    pub threat_s: f64,
    /// Legs of the course done, and how many there are.
    pub legs: (usize, usize),
    /// RANGE frames decoded.
    pub frames: u64,
    /// Frames the decoder rejected (none expected).
    pub rejected: u64,
}

/// The simulator, the operator and the daemon's pipeline, wired together.
#[derive(Debug)]
pub struct ClosedLoop {
    sim: Simulator,
    operator: Operator,
    decoder: Decoder,
    stage: PerceptionStage,
    tick: HapticTick,
    snapshot: Snapshot,
    sample: ForceSample,
    period_ns: u64,
    feedback: bool,
    oracle: Option<Oracle>,
    verdict: Verdict,
    peak_force_n: f64,
    threat_ticks: u64,
    frames: u64,
    next_intent_ns: u64,
}

impl ClosedLoop {
    /// The loop of `scenario` under a (validated) configuration: its collision model,
    /// bearing, law, `[sim]` and operator.
    pub fn new(scenario: &Scenario, config: &Config) -> Result<Self, SimError> {
        Ok(Self {
            sim: Simulator::new(scenario, config)?,
            operator: Operator::new(scenario, config),
            decoder: Decoder::new(),
            stage: {
                let mut stage = PerceptionStage::new(config);
                stage.link(true);
                stage
            },
            tick: HapticTick::new(LoopConfig::from_config(config)),
            snapshot: Snapshot::default(),
            sample: ForceSample::default(),
            period_ns: config.rt.period_ns().max(1),
            feedback: true,
            oracle: None,
            verdict: Verdict::default(),
            peak_force_n: 0.0,
            threat_ticks: 0,
            frames: 0,
            next_intent_ns: 0,
        })
    }

    /// The same loop with the operator feeling no force (the pipeline still runs):
    /// what happens without haptic feedback.
    pub fn without_feedback(mut self) -> Self {
        self.feedback = false;
        self
    }

    /// The same loop with the oracle judging every tick (under the same configuration's
    /// hold, law and saturation): [`Self::verdict`].
    pub fn with_oracle(mut self, config: &Config) -> Self {
        self.oracle = Some(Oracle::new(config));
        self
    }

    /// One period of the haptic loop: the operator acts on the last sample, the
    /// simulator moves, frames and the twist go through the pipeline, and the tick
    /// makes the next sample.
    pub fn tick(&mut self) -> &ForceSample {
        let felt = if self.feedback {
            self.sample
        } else {
            ForceSample::default()
        };
        let command = self
            .operator
            .command(self.sim.time_ns(), &self.sim.pose(), &felt);
        let step = self.sim.step(self.period_ns, command);
        let now = EPOCH_NS + step.time_ns;
        let Self {
            decoder,
            stage,
            frames,
            ..
        } = self;
        let mut changed = false;
        for f in step.frames() {
            let arrival = EPOCH_NS + f.at_ns;
            decoder.feed(f.bytes(), |m| {
                if let Ok(Message::Range(frame)) = m {
                    stage.frame(&frame, arrival);
                    *frames += 1;
                    changed = true;
                }
            });
        }
        if step.twist_due {
            stage.twist(step.twist, now);
            changed = true;
        }
        if step.time_ns >= self.next_intent_ns {
            self.next_intent_ns = step.time_ns + INTENT_PERIOD_NS;
            // Judged again only when `collision.predict_with` uses the intent, so the
            // measured prediction runs exactly as without it.
            changed |= stage.intent(self.operator.intent(), now);
        }
        if changed {
            self.snapshot = stage.evaluate(now);
        }
        let dt = step.advanced_ns as f64 * 1e-9;
        self.tick.tick(now, dt, &self.snapshot, &mut self.sample);
        if let Some(oracle) = &mut self.oracle {
            self.verdict = oracle.judge(self.sim.world(), &self.sim.pose(), &self.sim.twist(), now);
        }
        self.peak_force_n = self.peak_force_n.max(f64::from(self.sample.magnitude_n));
        self.threat_ticks += u64::from(self.snapshot.threat.is_some());
        &self.sample
    }

    /// Whether the run is over: the simulator is finished, or the operator is done
    /// and the platform at rest.
    pub fn over(&self) -> bool {
        let t = self.sim.twist();
        self.sim.finished() || (self.operator.done() && t.vx == 0.0 && t.vy == 0.0 && t.wz == 0.0)
    }

    /// Ticks until the run is over and says how it ended.
    pub fn run(&mut self) -> Outcome {
        while !self.over() {
            self.tick();
        }
        self.outcome()
    }

    /// How the run stands.
    pub fn outcome(&self) -> Outcome {
        let s = |ns: u64| ns as f64 * 1e-9;
        let stats: DecodeStats = self.decoder.stats();
        Outcome {
            scenario: self.sim.scenario().name.clone(),
            collided: self.sim.collided(),
            goal_reached: self.sim.goal_reached(),
            time_s: s(self.sim.time_ns()),
            goal_s: self.sim.goal_ns().map(s),
            collision_s: self.sim.collision_ns().map(s),
            impact_speed_mps: self.sim.impact_speed_mps(),
            min_clearance_m: self.sim.min_clearance_m(),
            distance_m: self.sim.distance_m(),
            peak_force_n: self.peak_force_n,
            threat_s: s(self.threat_ticks * self.period_ns),
            legs: (self.operator.leg(), self.sim.scenario().course.len()),
            frames: self.frames,
            rejected: stats.rejected(),
        }
    }

    /// The simulator.
    pub fn sim(&self) -> &Simulator {
        &self.sim
    }

    /// The operator.
    pub fn operator(&self) -> &Operator {
        &self.operator
    }

    /// The perception stage, with the obstacles of its last evaluation.
    pub fn perception(&self) -> &Perception {
        self.stage.perception()
    }

    /// What the haptic loop was last handed.
    pub fn snapshot(&self) -> &Snapshot {
        &self.snapshot
    }

    /// The oracle's verdict on the last tick; no threat and no force without
    /// [`Self::with_oracle`].
    pub fn verdict(&self) -> &Verdict {
        &self.verdict
    }

    /// The newest force sample.
    pub fn sample(&self) -> &ForceSample {
        &self.sample
    }
}
