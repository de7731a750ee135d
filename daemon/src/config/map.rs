//! `perception.mode` and `[perception.map]`: which perception judges the path, and the
//! evidence map's grid, inverse sonar model, decay and clock mapping (SPEC §5.1).

use super::Validator;
use serde::{Deserialize, Serialize};

/// `perception.mode`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PerceptionMode {
    /// The evidence map of SPEC §5.1 (the default).
    Map,
    /// The per-reading bearings of SPEC §7.3, as `collision.bearing` and
    /// `collision.free_space_trim` set them: the references.
    Readings,
}

/// `[perception.map]`: the rolling log-odds grid around the platform.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MapConfig {
    /// Side of one cell (m).
    pub resolution: f64,
    /// Side of the square window around the platform (m).
    pub size: f64,
    /// Log-odds added to a cell on the band at the range, on the beam axis.
    pub occupied_evidence: f64,
    /// Log-odds added (a negative number) to a cell inside the cone before the range, on
    /// the beam axis.
    pub free_evidence: f64,
    /// Lowest log-odds a cell can hold.
    pub min_log_odds: f64,
    /// Highest log-odds a cell can hold.
    pub max_log_odds: f64,
    /// Log-odds at or above which a cell is occupied.
    pub occupied_threshold: f64,
    /// Log-odds at or below which a cell is free; between the two it is unknown.
    pub free_threshold: f64,
    /// Time constant of the decay of a watched cell towards unknown (s).
    pub decay: f64,
    /// Time constant of the decay of a cell that no current reading covers (s, at least
    /// `decay`; `inf`, the default: it does not fade until a cone covers it again). A
    /// cell untouched by any reading for `perception.stale_after` is unobserved. Equal
    /// to `decay`: the plain decay, as if every cell were watched. `inf` keeps a thin post
    /// that fell into the blind gap before the front corners (the course's chair and
    /// smooth 3-inch dowel are hit less, or not at all); a cell `big_echoes` marks big,
    /// or `off_axis_fades` off-axis, fades at `decay` all the same, so the ghost of a
    /// person who has gone does not stay before the platform.
    pub unobserved_decay: f64,
    /// Width of the band of occupied evidence behind the measured range (m): the range
    /// is the nearest echo, so the band starts there.
    pub band: f64,
    /// How sharply an echo's occupied evidence goes to the cells of its band that the
    /// map already holds likeliest occupied (conflict resolution, Moravec & Elfes 1985): a band
    /// cell takes (p / p_peak)^conflict of it, p the cell's probability of being
    /// occupied and p_peak that of the likeliest band cell; 0: every cell alike.
    pub conflict: f64,
    /// Whether pattern D's outer stripe, beyond `sonar.pattern`'s cone, clears what only
    /// a big target explains. Only a big target (the datasheet's board) is heard in the
    /// stripe, so an echo from it marks its band cells big; a later reading whose
    /// stripe looks past a big cell, short of its own range, would have heard it there,
    /// and adds free evidence to it (weighted by pattern D's γ). A cell raised from
    /// near an axis, where a thin post is heard, is not big, and the stripe leaves it.
    pub big_echoes: bool,
    /// Whether a cell that only echoes from beyond pattern A's cone have raised fades at
    /// `decay` once unobserved, rather than at `unobserved_decay`. An echo far off its
    /// axis is one point of a wide arc, which the echo's source may lie anywhere on; a
    /// target some echo heard within pattern A's cone (`sonar.half_angle_a_deg`, where
    /// even a quarter-inch dowel is heard, and the arc is narrowest) is located, and is
    /// kept. Every point around the platform lies within about half the ring's spacing
    /// of some sensor's axis, so a post that is approached is heard near an axis before
    /// it falls into a blind gap; the ghost an echo left far off its axis (a person who
    /// walked on) does not stand before the platform for good.
    pub off_axis_fades: bool,
    /// Whether an occupied cell is cleared only by free evidence from no farther off its
    /// sensor's axis than the widest class of the datasheet's beam patterns (within A,
    /// within B, within `sonar.pattern`, or pattern D's stripe) that an echo raised it
    /// from. A target heard at an angle is at least that big, and no more is known: a
    /// quarter-inch dowel heard only within pattern A's 10° is not heard by the 30° free
    /// cone's wider points, so they say nothing of it. Without it, a thin dowel near the
    /// edge of the path, once the platform nears it and it leaves every pattern-A cone,
    /// is cleared by the cones that still cover it and can no longer hear it, and is hit.
    pub heard_by_size: bool,
    /// Whether an occupied cell is cleared only by looks along about the way it was
    /// heard. A smooth surface echoes only where its normal from the sensor lies in the
    /// beam, so a cone that meets it more obliquely hears nothing and would clear a wall
    /// it passes through (Konolige's MURIEL, 1997). A cell keeps the direction of the
    /// look that last raised it; free evidence from a look more than pattern D's
    /// half-angle (`sonar.half_angle_d_deg`) away from it does not reach it while it is
    /// occupied (`perception/map/mod.rs`).
    pub specular: bool,
    /// Whether the unknown points of an echo's arc are checked against the other
    /// sensors' current readings. A point θ off the echo's axis can only have echoed
    /// from a target whose beam pattern reaches θ, and that target is heard by any
    /// sensor that sees the point at most θ off its own axis and no farther away; if
    /// such a sensor's reading is longer than that, by the band, the point is not
    /// judged as an unknown point of the arc (`perception/map/lookouts.rs`).
    pub cross_check: bool,
    /// Whether an occupied cell is judged where the current reading of the sensor that
    /// raised it puts the surface. A cell whose centre lies nearer to that sensor than
    /// the reading's range, by at most half a cell (the reading's arc crosses the cell),
    /// is judged on the arc, along the ray through its centre, rather than at its
    /// centre: the reading says nothing in its cone is nearer than its range, so what
    /// occupies the cell lies at the range. Without it a cell's quantisation put the
    /// obstacle up to half a cell short of the echo, which at the steep end of a law is
    /// newtons against the truth (`perception/map/mod.rs`, README).
    pub judge_at_range: bool,
    /// A reading at or beyond this range sees nothing and clears its cone out to it (m).
    pub reliable_range: f64,
    /// Range at which a reading's evidence has fallen to half its weight (m): far echoes
    /// are placed less surely than near ones.
    pub range_half_weight: f64,
    /// Span of firmware time over which the clock mapping takes one minimum of the
    /// frames' delays (s); the drift is fitted through the last few of them.
    pub clock_window: f64,
    /// How far a sensor must travel with its range unchanged for its echo to count as
    /// a surface it slides along, a wall beside the path heard at the cone's edge
    /// (m; 0: off). The points of such an echo's arc that the sensor was farther from
    /// then than its range take no occupied evidence and are not judged as unknown
    /// points of the arc (`perception/map/slide.rs`). Off by default: a wall fed at a
    /// constant range while the twist says the platform moves (`hapticd feed --wall`
    /// beside a moving base) reads exactly like it, and would not be felt after
    /// `slide_distance` of travel.
    pub slide_distance: f64,
    /// How far the range may wander and still count as unchanged, and how much
    /// farther than the old range a point must have been (m).
    pub slide_tolerance: f64,
    /// How far back a sensor's readings count for it (s; at most the 32 readings kept
    /// per sensor, 3.2 s at the firmware's default two groups).
    pub slide_window: f64,
    /// How far two readings' walls may differ and still be one wall, and how far from
    /// it a point of an arc that it explains may lie and still be the echo's source
    /// (m; 0: off). A reading whose echo another sensor's names the same wall along
    /// one of the platform's axes came from that wall: the rest of its arc takes no
    /// occupied evidence and is not judged as unknown points (`perception/map/walls.rs`).
    pub wall_tolerance: f64,
    /// Whether a reading no wall along the platform's axes explains may be explained by
    /// a straight wall at any angle that two other recent readings name too, within
    /// `wall_tolerance` (`perception/map/walls.rs`, `oblique`): two arcs always have
    /// common tangents, three agree only on a wall that is there (or on walls through
    /// one small target, which keep it on the arcs).
    pub oblique_walls: bool,
}

impl Default for MapConfig {
    fn default() -> Self {
        Self {
            resolution: 0.05,
            size: 8.0,
            occupied_evidence: 1.2,
            free_evidence: -0.6,
            min_log_odds: -2.0,
            max_log_odds: 3.0,
            occupied_threshold: 0.8,
            free_threshold: -0.4,
            decay: 2.0,
            unobserved_decay: f64::INFINITY,
            band: 0.1,
            conflict: 4.0,
            big_echoes: true,
            off_axis_fades: true,
            heard_by_size: true,
            specular: true,
            cross_check: true,
            judge_at_range: true,
            reliable_range: 4.0,
            range_half_weight: 4.0,
            clock_window: 2.0,
            slide_distance: 0.0,
            slide_tolerance: 0.05,
            slide_window: 2.0,
            wall_tolerance: 0.05,
            oblique_walls: true,
        }
    }
}

impl MapConfig {
    /// Cells along one side of the window (odd, so the platform sits in the centre
    /// cell).
    pub fn cells_per_side(&self) -> usize {
        let n = (self.size / self.resolution).round().max(1.0) as usize;
        n | 1
    }

    pub(super) fn validate(&self, v: &mut Validator, key: &str) {
        v.within(format!("{key}.resolution"), self.resolution, 0.01..=0.5);
        v.within(format!("{key}.size"), self.size, 1.0..=40.0);
        if self.resolution > 0.0 && self.size / self.resolution > 801.0 {
            v.error(
                format!("{key}.size"),
                format!(
                    "must be at most 801 cells per side, size / resolution (got {})",
                    self.size / self.resolution
                ),
            );
        }
        v.positive(format!("{key}.occupied_evidence"), self.occupied_evidence);
        if !(self.free_evidence.is_finite() && self.free_evidence < 0.0) {
            v.error(
                format!("{key}.free_evidence"),
                format!("must be finite and < 0 (got {})", self.free_evidence),
            );
        }
        if !(self.min_log_odds.is_finite() && self.min_log_odds < 0.0) {
            v.error(
                format!("{key}.min_log_odds"),
                format!("must be finite and < 0 (got {})", self.min_log_odds),
            );
        }
        v.positive(format!("{key}.max_log_odds"), self.max_log_odds);
        if !(self.occupied_threshold > 0.0 && self.occupied_threshold <= self.max_log_odds) {
            v.error(
                format!("{key}.occupied_threshold"),
                format!(
                    "must be > 0 and at most perception.map.max_log_odds ({}) (got {})",
                    self.max_log_odds, self.occupied_threshold
                ),
            );
        }
        if !(self.free_threshold < 0.0 && self.free_threshold >= self.min_log_odds) {
            v.error(
                format!("{key}.free_threshold"),
                format!(
                    "must be < 0 and at least perception.map.min_log_odds ({}) (got {})",
                    self.min_log_odds, self.free_threshold
                ),
            );
        }
        v.positive(format!("{key}.decay"), self.decay);
        let u = self.unobserved_decay;
        if u.is_nan() || u < self.decay {
            v.error(
                format!("{key}.unobserved_decay"),
                format!(
                    "must be at least perception.map.decay ({}) (got {u})",
                    self.decay
                ),
            );
        }
        v.positive(format!("{key}.band"), self.band);
        v.within(format!("{key}.conflict"), self.conflict, 0.0..=16.0);
        v.positive(format!("{key}.reliable_range"), self.reliable_range);
        v.positive(format!("{key}.range_half_weight"), self.range_half_weight);
        v.positive(format!("{key}.clock_window"), self.clock_window);
        v.within(
            format!("{key}.slide_distance"),
            self.slide_distance,
            0.0..=5.0,
        );
        v.within(
            format!("{key}.slide_tolerance"),
            self.slide_tolerance,
            0.0..=1.0,
        );
        v.within(format!("{key}.slide_window"), self.slide_window, 0.0..=10.0);
        v.within(
            format!("{key}.wall_tolerance"),
            self.wall_tolerance,
            0.0..=1.0,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn errors(m: &MapConfig) -> Vec<String> {
        let mut v = Validator::default();
        m.validate(&mut v, "perception.map");
        v.into_errors().into_iter().map(|e| e.key).collect()
    }

    #[test]
    fn the_defaults_are_valid_and_centred() {
        let m = MapConfig::default();
        assert!(errors(&m).is_empty(), "{:?}", errors(&m));
        assert_eq!(m.cells_per_side(), 161);
    }

    #[test]
    fn bad_values_name_their_key() {
        let m = MapConfig {
            resolution: 0.0,
            free_evidence: 0.5,
            occupied_threshold: 4.0,
            free_threshold: -3.0,
            decay: f64::NAN,
            slide_distance: -0.1,
            slide_tolerance: f64::INFINITY,
            slide_window: f64::NAN,
            ..MapConfig::default()
        };
        assert_eq!(
            errors(&m),
            [
                "perception.map.resolution",
                "perception.map.free_evidence",
                "perception.map.occupied_threshold",
                "perception.map.free_threshold",
                "perception.map.decay",
                "perception.map.slide_distance",
                "perception.map.slide_tolerance",
                "perception.map.slide_window",
            ]
        );
        let forgetful = MapConfig {
            unobserved_decay: 1.0,
            ..MapConfig::default()
        };
        assert_eq!(errors(&forgetful), ["perception.map.unobserved_decay"]);
        let nan = MapConfig {
            unobserved_decay: f64::NAN,
            ..MapConfig::default()
        };
        assert_eq!(errors(&nan), ["perception.map.unobserved_decay"]);
        // Equal to decay: the plain decay, valid.
        let plain = MapConfig {
            unobserved_decay: MapConfig::default().decay,
            ..MapConfig::default()
        };
        assert!(errors(&plain).is_empty());
        // The default keeps an unobserved cell: a slower decay alone is valid.
        assert_eq!(MapConfig::default().unobserved_decay, f64::INFINITY);
        let slower = MapConfig {
            decay: 5.0,
            ..MapConfig::default()
        };
        assert!(errors(&slower).is_empty());
        // But not slower than the unobserved decay.
        let crossed = MapConfig {
            decay: 5.0,
            unobserved_decay: 3.0,
            ..MapConfig::default()
        };
        assert_eq!(errors(&crossed), ["perception.map.unobserved_decay"]);
        let huge = MapConfig {
            resolution: 0.01,
            size: 40.0,
            ..MapConfig::default()
        };
        assert_eq!(errors(&huge), ["perception.map.size"]);
    }
}
