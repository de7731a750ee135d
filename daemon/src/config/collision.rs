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
    }
}
