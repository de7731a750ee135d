//! `[haptics]`: the force law, its parameters and the shaping after it (SPEC §8).

use super::Validator;
use serde::{Deserialize, Serialize};

/// `haptics.law`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LawKind {
    /// `F = k·max(0, engage − x) + c·ẋ`.
    Linear,
    /// `F = (e^(c·ẋ) − 1) + (e^(k/x) − 1)`.
    Exponential,
    /// Zones with `F = c_i·ẋ + k_i/x`.
    IncreasingLinear,
    /// Zones of constant force, `F = A_i·(1 + c·ẋ/v_max)`.
    Staircase,
}

/// `[haptics]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct HapticsConfig {
    /// The law in use.
    pub law: LawKind,
    /// Saturation (N). An omega.3 gives about 12 N.
    pub f_max: f64,
    /// Slew-rate limit (N/s), so the hand never feels a step.
    pub slew: f64,
    /// Cross-fade when the law is swapped at run time (s).
    pub crossfade: f64,
    /// Fade to zero when the ranges or the twist go stale (s).
    pub fade: f64,
    /// Base frame to device frame, row-major 3×3; the force is `map · (−F·direction, 0)`.
    pub device_map: [[f64; 3]; 3],
    /// `[haptics.linear]`.
    pub linear: LinearParams,
    /// `[haptics.exponential]`.
    pub exponential: ExponentialParams,
    /// `[haptics.increasing_linear]`.
    pub increasing_linear: IncreasingLinearParams,
    /// `[haptics.staircase]`.
    pub staircase: StaircaseParams,
}

impl Default for HapticsConfig {
    fn default() -> Self {
        Self {
            law: LawKind::Linear,
            f_max: 8.0,
            slew: 200.0,
            crossfade: 0.05,
            fade: 0.2,
            device_map: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]],
            linear: LinearParams::default(),
            exponential: ExponentialParams::default(),
            increasing_linear: IncreasingLinearParams::default(),
            staircase: StaircaseParams::default(),
        }
    }
}

/// `[haptics.linear]`: a virtual spring that engages at `engage`, and a damper.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinearParams {
    /// Path length at which the spring engages (m).
    pub engage: f64,
    /// Spring stiffness (N/m).
    pub k: f64,
    /// Damping (N·s/m).
    pub c: f64,
}

impl Default for LinearParams {
    fn default() -> Self {
        Self {
            engage: 2.0,
            k: 4.0,
            c: 2.0,
        }
    }
}

/// `[haptics.exponential]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ExponentialParams {
    /// Distance gain (m): the `k` of `e^(k/x)`.
    pub k: f64,
    /// Speed gain (s/m): the `c` of `e^(c·ẋ)`.
    pub c: f64,
}

impl Default for ExponentialParams {
    fn default() -> Self {
        Self { k: 0.5, c: 1.0 }
    }
}

/// One zone of `increasing_linear`, reaching up to `upto`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IncreasingLinearZone {
    /// Upper bound of the zone's path length (m).
    pub upto: f64,
    /// Distance gain (N·m): the `k_i` of `k_i/x`.
    pub k: f64,
    /// Speed gain (N·s/m).
    pub c: f64,
}

/// `[haptics.increasing_linear]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct IncreasingLinearParams {
    /// Zones, nearest first.
    pub zones: Vec<IncreasingLinearZone>,
}

impl Default for IncreasingLinearParams {
    fn default() -> Self {
        let z = |upto, k, c| IncreasingLinearZone { upto, k, c };
        Self {
            zones: vec![z(0.5, 1.0, 3.0), z(1.0, 0.5, 2.0), z(2.0, 0.25, 1.0)],
        }
    }
}

/// One step of `staircase`, reaching up to `upto`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaircaseZone {
    /// Upper bound of the zone's path length (m).
    pub upto: f64,
    /// Force at rest in this zone, A_i (N).
    pub force: f64,
}

/// `[haptics.staircase]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct StaircaseParams {
    /// Speed scaling: at v_max the force is `A_i·(1 + c)`.
    pub c: f64,
    /// Steps, nearest first.
    pub zones: Vec<StaircaseZone>,
}

impl Default for StaircaseParams {
    fn default() -> Self {
        let z = |upto, force| StaircaseZone { upto, force };
        Self {
            c: 0.5,
            zones: vec![z(0.5, 6.0), z(1.0, 4.0), z(1.5, 2.0), z(2.0, 1.0)],
        }
    }
}

/// Most zones a law may have; the law keeps them in a fixed-size array.
pub const MAX_ZONES: usize = 16;

impl HapticsConfig {
    pub(super) fn validate(&self, v: &mut Validator, key: &str) {
        v.positive(format!("{key}.f_max"), self.f_max);
        v.positive(format!("{key}.slew"), self.slew);
        v.non_negative(format!("{key}.crossfade"), self.crossfade);
        v.positive(format!("{key}.fade"), self.fade);
        for (r, row) in self.device_map.iter().enumerate() {
            for (c, value) in row.iter().enumerate() {
                v.finite(format!("{key}.device_map[{r}][{c}]"), *value);
            }
        }
        let k = format!("{key}.linear");
        v.non_negative(format!("{k}.engage"), self.linear.engage);
        v.non_negative(format!("{k}.k"), self.linear.k);
        v.non_negative(format!("{k}.c"), self.linear.c);
        let k = format!("{key}.exponential");
        v.non_negative(format!("{k}.k"), self.exponential.k);
        v.non_negative(format!("{k}.c"), self.exponential.c);

        let k = format!("{key}.increasing_linear.zones");
        let zones = &self.increasing_linear.zones;
        zone_bounds(v, &k, zones.iter().map(|z| z.upto));
        for (i, z) in zones.iter().enumerate() {
            v.non_negative(format!("{k}[{i}].k"), z.k);
            v.non_negative(format!("{k}[{i}].c"), z.c);
            if i > 0 && (z.k > zones[i - 1].k || z.c > zones[i - 1].c) {
                v.error(
                    format!("{k}[{i}]"),
                    "gains must not grow away from the obstacle (k and c of a zone at most \
                     those of the zone before it), or the force would rise with distance",
                );
            }
        }

        let k = format!("{key}.staircase");
        v.non_negative(format!("{k}.c"), self.staircase.c);
        let zones = &self.staircase.zones;
        zone_bounds(v, &format!("{k}.zones"), zones.iter().map(|z| z.upto));
        for (i, z) in zones.iter().enumerate() {
            v.non_negative(format!("{k}.zones[{i}].force"), z.force);
            if i > 0 && z.force > zones[i - 1].force {
                v.error(
                    format!("{k}.zones[{i}].force"),
                    "must not exceed the force of the zone before it, or the force would rise \
                     with distance",
                );
            }
        }
    }
}

/// Zone bounds must be positive, finite and strictly ascending, and few enough to fit.
fn zone_bounds(v: &mut Validator, key: &str, bounds: impl ExactSizeIterator<Item = f64>) {
    if bounds.len() == 0 || bounds.len() > MAX_ZONES {
        v.error(
            key,
            format!("must hold 1 to {MAX_ZONES} zones (got {})", bounds.len()),
        );
    }
    let mut previous: Option<f64> = None;
    for (i, upto) in bounds.enumerate() {
        v.positive(format!("{key}[{i}].upto"), upto);
        // Written so that a NaN bound fails too.
        if let Some(p) = previous
            && upto.partial_cmp(&p) != Some(std::cmp::Ordering::Greater)
        {
            v.error(
                format!("{key}[{i}].upto"),
                format!("zones must be sorted by strictly ascending upto ({upto} after {p})"),
            );
        }
        previous = Some(upto);
    }
}
