//! `[collision]`: which model decides what is in the path, where in the beam the
//! obstacle is assumed to be, and how the threat is ranked (SPEC §7).

use super::Validator;
use serde::{Deserialize, Serialize};

/// `collision.model`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelKind {
    /// The thesis reference model, SPEC §7.1, errors included.
    Thesis,
    /// First contact of the footprint, in closed form, SPEC §7.2.
    Exact,
}

/// `collision.bearing`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BearingMode {
    /// The obstacle sits on the beam axis (the thesis's assumption).
    Axis,
    /// The obstacle may sit anywhere on the cone's arc at the measured range.
    WorstCase,
}

/// `collision.rank`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RankBy {
    /// Smallest time to collision first.
    Ttc,
    /// Smallest path length first.
    Path,
}

/// `collision.predict_with`: which twist the path is predicted with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PredictWith {
    /// The measured twist (`<prefix>/twist`, or the simulator's), what the platform does.
    Measured,
    /// The operator's intended twist (`<prefix>/command`), what it is asked to do; the
    /// measured one while the intent is stale (`perception.stale_after`) or refused.
    Intent,
    /// Both paths, and the worse threat of the two (the smaller time to collision or
    /// path length, by `collision.rank`); the measured one alone while the intent is
    /// stale.
    Both,
}

/// `collision.trim_cone`: which cone of sensor j rules out a point of sensor i's arc.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum TrimCone {
    /// The cone of the narrowest pattern that reaches the point's bearing in i's beam.
    /// i hears a target that far off its axis only if the target is at least that
    /// pattern's size, and j hears such a target within the same pattern's cone.
    #[serde(rename = "matched")]
    Matched,
    /// Always pattern A, the narrow cone in which j reliably hears any target (the
    /// spec's literal rule; it leaves the phantom ahead of a 1.4 m corridor).
    A,
    /// Always pattern B.
    B,
    /// Always pattern C.
    C,
}

/// `[collision]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CollisionConfig {
    /// The collision model.
    pub model: ModelKind,
    /// Where in the beam the obstacle is assumed to be.
    pub bearing: BearingMode,
    /// How the threat is chosen among the obstacles in the path.
    pub rank: RankBy,
    /// Points sampled on the worst-case arc, besides its two ends.
    pub arc_points: u32,
    /// Drop worst-case arc points that another sensor would have heard.
    pub free_space_trim: bool,
    /// The other sensor's cone the trim tests a point against.
    pub trim_cone: TrimCone,
    /// How long earlier readings still count as free space for the trim (s; 0: only
    /// the current ones), against echoes that were already there when they were taken.
    pub trim_memory: f64,
    /// How near along the path an obstacle stays in it when the platform slows down
    /// or stops (m; 0 turns the hold off). Below `hold_distance / horizon` (m/s of the
    /// fastest wheel) the exact model judges the path as if the platform moved at that
    /// speed, in the direction it moves or last moved, so an obstacle it was pushing
    /// towards keeps pushing back while it stands in front of it.
    pub hold_distance: f64,
    /// Time constant of the hold's speed memory (s; 0: none): a platform that slows
    /// down is judged at no less than the last speed it reached, faded by
    /// `exp(−age / speed_memory)` over the time it moves with no threat within the
    /// horizon (one that stands, or has a threat within the horizon, keeps that speed),
    /// so an operator who eases off in answer to a force keeps feeling it instead of a
    /// pulse train (`collision/hold.rs`).
    pub speed_memory: f64,
    /// The last part of the horizon over which a threat's presence rises from 0 to 1
    /// (s of time to collision under the judged twist; 0: it steps), so the force does
    /// not step when an obstacle crosses the horizon (SPEC §8.2).
    pub horizon_taper: f64,
    /// Which twist the path is predicted with: `measured` (default), `intent` or `both`.
    pub predict_with: PredictWith,
}

/// Most points on a worst-case arc, so the per-frame work stays bounded.
pub const MAX_ARC_POINTS: u32 = 254;

impl Default for CollisionConfig {
    fn default() -> Self {
        Self {
            model: ModelKind::Exact,
            bearing: BearingMode::WorstCase,
            rank: RankBy::Ttc,
            arc_points: 15,
            free_space_trim: true,
            trim_cone: TrimCone::Matched,
            trim_memory: 1.0,
            hold_distance: 0.5,
            speed_memory: 2.0,
            horizon_taper: 1.0,
            predict_with: PredictWith::Measured,
        }
    }
}

impl CollisionConfig {
    pub(super) fn validate(&self, v: &mut Validator, key: &str) {
        if self.arc_points > MAX_ARC_POINTS {
            v.error(
                format!("{key}.arc_points"),
                format!("must be at most {MAX_ARC_POINTS} (got {})", self.arc_points),
            );
        }
        v.non_negative(format!("{key}.hold_distance"), self.hold_distance);
        v.within(format!("{key}.trim_memory"), self.trim_memory, 0.0..=10.0);
        v.within(format!("{key}.speed_memory"), self.speed_memory, 0.0..=60.0);
        v.within(
            format!("{key}.horizon_taper"),
            self.horizon_taper,
            0.0..=60.0,
        );
    }
}
