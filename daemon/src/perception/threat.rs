//! The threat: of all obstacles in the path, the one the haptics push back on
//! (SPEC §7.4), and the fixed-capacity set of every obstacle of a frame.

use super::bearing::{BeamModel, Evidence};
use super::reading::Reading;
use crate::collision::hold::Judged;
use crate::collision::{Assessment, SweptPath};
use crate::config::{MAX_SENSORS_IN_RING, RankBy};
use crate::platform::Platform;
use nalgebra::{Point2, Vector2};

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

/// The obstacle in the path that comes first.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Threat {
    /// Distance the hitting point travels before contact (m).
    pub path_length_m: f64,
    /// Time to collision (s).
    pub ttc_s: f64,
    /// Speed of approach (m/s).
    pub approach_speed_mps: f64,
    /// Where the contact happens (base frame, m).
    pub contact: Point2<f64>,
    /// Unit direction in which the contact point moves; zero when it does not move.
    pub direction: Vector2<f64>,
    /// The obstacle point itself (base frame, m).
    pub point: Point2<f64>,
    /// The sensor the reading came from.
    pub sensor: u8,
    /// Time stamp of that reading (CLOCK_MONOTONIC ns).
    pub stamp_ns: u64,
    /// The obstacle touches or is inside the footprint.
    pub in_contact: bool,
    /// Judged along the direction the platform moves or last moved, at the hold speed,
    /// because it is (nearly) at rest (`collision.hold_speed`); the time to collision
    /// and approach speed are still those of the real twist.
    pub held: bool,
    /// How fully the threat is in the path, from 0 to 1: 1 well inside the horizon,
    /// falling continuously to 0 where it leaves it, so that the force does not step
    /// as an obstacle crosses the horizon (SPEC §8.2). The haptic loop scales the
    /// law's force by it.
    pub presence: f64,
}

impl Threat {
    /// The threat of an obstacle in the path, or `None` when it is not in the path or
    /// its numbers are missing.
    pub fn of(obstacle: &Obstacle) -> Option<Self> {
        let a = &obstacle.assessment;
        if !a.in_path {
            return None;
        }
        Some(Self {
            path_length_m: a.path_length_m?,
            ttc_s: a.ttc_s?,
            approach_speed_mps: a.approach_speed_mps?,
            contact: a.contact?,
            direction: a.direction.unwrap_or_else(Vector2::zeros),
            point: obstacle.point,
            sensor: obstacle.reading.sensor,
            stamp_ns: obstacle.reading.stamp_ns,
            in_contact: a.inside || (obstacle.touching && a.path_length_m? <= 0.01),
            held: false,
            presence: 1.0,
        })
    }

    /// Gives a threat judged under the hold's twist `judged` the real twist's time to
    /// collision and approach speed, and marks it held.
    pub fn with_real_time(mut self, judged: &Judged) -> Self {
        if judged.held {
            let mut a = Assessment {
                ttc_s: Some(self.ttc_s),
                approach_speed_mps: Some(self.approach_speed_mps),
                ..Assessment::NEVER
            };
            judged.real_assessment(&mut a);
            self.ttc_s = a.ttc_s.unwrap_or(self.ttc_s);
            self.approach_speed_mps = a.approach_speed_mps.unwrap_or(self.approach_speed_mps);
            self.held = true;
        }
        self
    }
}

/// How fully a threat of time to collision `ttc_s` (under the judged twist) is in the
/// path of horizon `horizon_s`: 0 at the horizon, rising smoothly (smoothstep, so with
/// no kink either) to 1 at `taper_s` nearer, and 1 from there on. A taper of 0 gives 1
/// for anything in the path, the step the taper removes.
pub fn presence(ttc_s: f64, horizon_s: f64, taper_s: f64) -> f64 {
    let taper = taper_s.min(horizon_s);
    if taper.is_nan() || taper <= 0.0 {
        return 1.0;
    }
    if ttc_s.is_nan() {
        return 0.0;
    }
    let u = ((horizon_s - ttc_s) / taper).clamp(0.0, 1.0);
    u * u * (3.0 - 2.0 * u)
}

/// Whether `a` comes before `b`: in the path first, then the smaller time to collision
/// or path length; a missing number ranks last.
pub fn outranks(a: &Assessment, b: &Assessment, rank: RankBy) -> bool {
    let key = |x: &Assessment| {
        let k = match rank {
            RankBy::Ttc => x.ttc_s,
            RankBy::Path => x.path_length_m,
        };
        k.filter(|v| !v.is_nan()).unwrap_or(f64::INFINITY)
    };
    match (a.in_path, b.in_path) {
        (true, false) => true,
        (false, true) => false,
        _ => key(a) < key(b),
    }
}

/// Every obstacle of one frame, at most one per sensor, without touching the heap.
#[derive(Debug, Clone, Copy)]
pub struct ObstacleSet {
    items: [Option<Obstacle>; MAX_SENSORS_IN_RING],
    len: usize,
}

impl Default for ObstacleSet {
    fn default() -> Self {
        Self {
            items: [None; MAX_SENSORS_IN_RING],
            len: 0,
        }
    }
}

impl ObstacleSet {
    /// Empties the set.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Adds an obstacle; returns `false` when the set is full.
    pub fn push(&mut self, obstacle: Obstacle) -> bool {
        match self.items.get_mut(self.len) {
            Some(slot) => {
                *slot = Some(obstacle);
                self.len += 1;
                true
            }
            None => false,
        }
    }

    /// The obstacles, in the order of their readings.
    pub fn iter(&self) -> impl Iterator<Item = &Obstacle> {
        self.items[..self.len].iter().flatten()
    }

    /// The obstacles, mutably.
    pub fn iter_mut(&mut self) -> impl Iterator<Item = &mut Obstacle> {
        self.items[..self.len].iter_mut().flatten()
    }

    /// How many obstacles the set holds.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The threat among them: the obstacle in the path that ranks first; ties go to
    /// the lower sensor number.
    pub fn threat(&self, rank: RankBy) -> Option<Threat> {
        self.iter()
            .filter(|o| o.assessment.in_path)
            .reduce(|best, o| {
                let better = outranks(&o.assessment, &best.assessment, rank)
                    || (!outranks(&best.assessment, &o.assessment, rank)
                        && o.reading.sensor < best.reading.sensor);
                if better { o } else { best }
            })
            .and_then(Threat::of)
    }
}

/// Judges every reading of a frame against a path and returns the threat; `out` holds
/// every obstacle afterwards. `readings` are the sensors' current valid readings,
/// `evidence` what the free-space trim takes as free space (see [`Evidence`]).
pub fn evaluate<P: SweptPath>(
    beam: &BeamModel,
    platform: &Platform,
    path: &P,
    readings: &[Reading],
    evidence: &Evidence,
    out: &mut ObstacleSet,
) -> Option<Threat> {
    out.clear();
    for reading in readings {
        if let Some(obstacle) = beam.obstacle(platform, path, reading, evidence) {
            out.push(obstacle);
        }
    }
    out.threat(beam.rank)
}
