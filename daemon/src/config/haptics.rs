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
    /// Its operator norm over the two columns that act ([`device_map_gain`]) must be at
    /// most 1, so the device force is never longer than the base force.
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
    /// Width beyond each bound over which the force passes from the nearer zone's to
    /// the farther one's (m; 0: it steps at the bound). See [`DEFAULT_ZONE_BLEND`].
    pub blend: f64,
    /// Zones, nearest first.
    pub zones: Vec<IncreasingLinearZone>,
}

impl Default for IncreasingLinearParams {
    fn default() -> Self {
        let z = |upto, k, c| IncreasingLinearZone { upto, k, c };
        Self {
            blend: DEFAULT_ZONE_BLEND,
            zones: vec![z(0.5, 1.0, 3.0), z(1.0, 0.5, 2.0), z(2.0, 0.25, 1.0)],
        }
    }
}

/// The zoned laws' default `blend` (m): the force passes from one zone's to the next
/// over the 0.2 m beyond the bound, rather than stepping at it (SPEC §8.2: the force
/// is a continuous function of the obstacles). The ramp is outside the bound, so the
/// force is never weaker than the steps give.
///
/// A step makes the force's error out of all proportion to the perception's. The
/// threat's path length is known to a few centimetres at best (the map's 5 cm cells,
/// the reading's 1-inch quantum, the arc an echo may come from), so with steps a
/// platform that the force stopped at a bound, its threat measured 1 cm short, feels
/// the whole step (2 N for the default staircase) above what the true distance gives,
/// for as long as it stands. Over a blend of width w the error is `step·e/w` instead:
/// 0.2 N for e = 2 cm under a 2 N step. Past the ramps the zones keep their own law;
/// 0 gives the thesis's steps.
pub const DEFAULT_ZONE_BLEND: f64 = 0.2;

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
    /// Width beyond each bound over which the force passes from the nearer step's to
    /// the farther one's (m; 0: it steps at the bound). See [`DEFAULT_ZONE_BLEND`].
    pub blend: f64,
    /// Steps, nearest first.
    pub zones: Vec<StaircaseZone>,
}

impl Default for StaircaseParams {
    fn default() -> Self {
        let z = |upto, force| StaircaseZone { upto, force };
        Self {
            c: 0.5,
            blend: DEFAULT_ZONE_BLEND,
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
        if self.device_map.iter().flatten().all(|x| x.is_finite()) {
            let gain = device_map_gain(&self.device_map);
            // Written so that a NaN (an overflow of a huge map) fails too.
            if !(0.0..=1.0 + DEVICE_MAP_ROUNDING).contains(&gain) {
                v.error(
                    format!("{key}.device_map"),
                    format!(
                        "lengthens a force by up to {gain:.6} (its largest singular value over \
                         the x and y columns); it must be at most 1, so that the device force \
                         is never longer than the base force f_max bounds. Each row's norm \
                         being at most 1 is not enough: rows (0.707, 0.707, 0) twice lengthen \
                         a diagonal force by 1.41"
                    ),
                );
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
        zone_blend(
            v,
            &format!("{key}.increasing_linear.blend"),
            self.increasing_linear.blend,
            zones.iter().map(|z| z.upto),
        );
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
        zone_blend(
            v,
            &format!("{k}.blend"),
            self.staircase.blend,
            zones.iter().map(|z| z.upto),
        );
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

/// How far above 1 [`device_map_gain`] may be, for maps written with rounded digits: a
/// rotation by 45° written as 0.70711 is 1 + 4.6·10⁻⁶. The shaper saturates the device
/// force to `f_max` anyway; this only keeps such a map from being refused.
pub const DEVICE_MAP_ROUNDING: f64 = 1e-5;

/// The most `device_map` lengthens a base-frame force: its operator norm (largest
/// singular value) over the x and y columns, the only ones that act since the base
/// force's z is 0.
///
/// The norm, not the rows' norms, is what bounds `|map · f| / |f|`: every row of
/// `[[a, a, 0], [a, a, 0], …]` with `a = 1/√2` has norm 1, yet it maps (a, a, 0) to
/// (1, 1, 0), √2 longer. With a 3×2 matrix A, it is the square root of the larger
/// eigenvalue of the 2×2 AᵀA, in closed form. Not finite for a map too large for it.
pub fn device_map_gain(map: &[[f64; 3]; 3]) -> f64 {
    let (mut a, mut b, mut c) = (0.0, 0.0, 0.0);
    for row in map {
        a += row[0] * row[0];
        b += row[0] * row[1];
        c += row[1] * row[1];
    }
    let half_diff = (a - c) / 2.0;
    ((a + c) / 2.0 + (half_diff * half_diff + b * b).sqrt()).sqrt()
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

/// A zoned law's `blend` must be finite, ≥ 0 and no wider than any zone but the first
/// (a ramp starts at a zone's inner bound and must end inside it). Unsorted bounds are
/// left to [`zone_bounds`].
fn zone_blend(v: &mut Validator, key: &str, blend: f64, bounds: impl Iterator<Item = f64>) {
    v.non_negative(key, blend);
    let bounds: Vec<f64> = bounds.collect();
    let narrowest = bounds
        .windows(2)
        .map(|w| w[1] - w[0])
        .fold(f64::INFINITY, f64::min);
    if blend.is_finite() && narrowest > 0.0 && blend > narrowest {
        v.error(
            key,
            format!(
                "{blend} m is wider than the narrowest zone after the first ({narrowest} m): \
                 the force's ramp from one zone to the next must end inside the zone it starts in"
            ),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn errors_of(device_map: [[f64; 3]; 3]) -> Vec<String> {
        let config = Config {
            haptics: HapticsConfig {
                device_map,
                ..HapticsConfig::default()
            },
            ..Config::default()
        };
        config.validate().iter().map(|e| e.to_string()).collect()
    }

    #[test]
    fn the_gain_is_the_operator_norm() {
        let a = std::f64::consts::FRAC_1_SQRT_2;
        let cases = [
            (HapticsConfig::default().device_map, 1.0),
            ([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], 1.0),
            ([[a, -a, 0.0], [a, a, 0.0], [0.0, 0.0, 0.0]], 1.0),
            // Every row of norm 1, and yet √2.
            ([[a, a, 0.0], [a, a, 0.0], [0.0, 0.0, 0.0]], 2f64.sqrt()),
            ([[100.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]], 100.0),
            ([[0.5, 0.0, 9.0], [0.0, 0.25, 9.0], [0.0, 0.0, 9.0]], 0.5),
            ([[0.0; 3]; 3], 0.0),
        ];
        for (map, gain) in cases {
            assert!(
                (device_map_gain(&map) - gain).abs() < 1e-12,
                "{map:?}: {}",
                device_map_gain(&map)
            );
        }
        assert!(!device_map_gain(&[[1e200, 0.0, 0.0], [0.0; 3], [0.0; 3]]).is_finite());
    }

    #[test]
    fn a_map_that_lengthens_the_force_is_refused_with_its_key() {
        let a = std::f64::consts::FRAC_1_SQRT_2;
        for map in [
            [[100.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]],
            [[1e39, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]],
            [[1e308, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]],
            [[a, a, 0.0], [a, a, 0.0], [0.0, 0.0, 0.0]],
            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.1, 0.0]],
        ] {
            let errors = errors_of(map);
            assert_eq!(errors.len(), 1, "{map:?}: {errors:?}");
            assert!(
                errors[0].contains("haptics.device_map") && errors[0].contains("at most 1"),
                "{errors:?}"
            );
        }
    }

    #[test]
    fn maps_that_do_not_lengthen_pass() {
        // 45°, written with five digits (clippy would have the constant; the point is
        // that a user does not write it).
        #[allow(clippy::approx_constant)]
        let r = 0.70711;
        for map in [
            HapticsConfig::default().device_map,
            [[r, -r, 0.0], [r, r, 0.0], [0.0, 0.0, 0.0]],
            [[0.0, 1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            [[0.5, 0.0, 0.0], [0.0, 0.5, 0.0], [0.0, 0.0, 0.0]],
            [[0.0; 3]; 3],
        ] {
            assert_eq!(errors_of(map), Vec::<String>::new(), "{map:?}");
        }
    }

    #[test]
    fn a_non_finite_entry_is_named_alone() {
        let mut map = HapticsConfig::default().device_map;
        map[1][2] = f64::NAN;
        let errors = errors_of(map);
        assert_eq!(errors.len(), 1, "{errors:?}");
        assert!(errors[0].contains("haptics.device_map[1][2]"), "{errors:?}");
    }

    fn blend_errors(staircase: f64, increasing_linear: f64) -> Vec<String> {
        let mut config = Config::default();
        config.haptics.staircase.blend = staircase;
        config.haptics.increasing_linear.blend = increasing_linear;
        config.validate().iter().map(|e| e.to_string()).collect()
    }

    #[test]
    fn a_blend_wider_than_a_zone_or_not_a_length_is_refused_with_its_key() {
        // The default zones after the first are 0.5 m (staircase) and 0.5, 1.0 m
        // (increasing_linear); the first zone may be narrower than the blend.
        assert!(blend_errors(0.5, 0.5).is_empty());
        assert!(blend_errors(0.0, 0.0).is_empty());
        let errors = blend_errors(0.6, 0.2);
        assert_eq!(errors.len(), 1, "{errors:?}");
        assert!(
            errors[0].contains("haptics.staircase.blend") && errors[0].contains("0.5 m"),
            "{errors:?}"
        );
        for bad in [-0.1, f64::NAN, f64::INFINITY] {
            let errors = blend_errors(0.2, bad);
            assert_eq!(errors.len(), 1, "{bad}: {errors:?}");
            assert!(
                errors[0].contains("haptics.increasing_linear.blend"),
                "{errors:?}"
            );
        }
        // A single zone has no zone after it: any finite blend fades it out.
        let mut config = Config::default();
        config.haptics.staircase.zones.truncate(1);
        config.haptics.staircase.blend = 3.0;
        assert!(config.validate().is_empty(), "{:?}", config.validate());
    }
}
