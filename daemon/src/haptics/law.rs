//! The force laws of SPEC §8.1: the raw force (N) for a threat at path length x (m)
//! approaching at ẋ (m/s), before shaping. A [`Law`] is built once from a validated
//! `[haptics]` and evaluated on the 1 kHz tick, so it keeps its zones in fixed arrays.
//!
//! ```
//! use hapticd::config::{HapticsConfig, LawKind};
//! use hapticd::haptics::law::Law;
//! let config = HapticsConfig { law: LawKind::Linear, ..HapticsConfig::default() };
//! let law = Law::from_config(&config, 0.83);
//! assert_eq!(law.force(1.0, 0.5), 4.0 * 1.0 + 2.0 * 0.5); // k·(engage − x) + c·ẋ
//! assert_eq!(law.force_for(None), 0.0);
//! ```

use crate::config::{HapticsConfig, LawKind};
use ipc_types::force::LawId;

pub use crate::config::MAX_ZONES;

/// Shortest path length the laws divide by (m), so `k/x` stays finite at contact.
pub const MIN_DISTANCE_M: f64 = 1e-6;

/// Largest exponent the exponential law raises e to: e^700 ≈ 1e304, so even the sum of
/// its two terms stays finite for any finite input.
pub const MAX_EXPONENT: f64 = 700.0;

/// Up to [`MAX_ZONES`] zones, nearest first, without a heap.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Zones<T: Copy> {
    items: [T; MAX_ZONES],
    len: usize,
}

impl<T: Copy> Zones<T> {
    /// Takes the first [`MAX_ZONES`] zones; validation refuses more.
    fn new(empty: T, zones: impl Iterator<Item = T>) -> Self {
        let mut items = [empty; MAX_ZONES];
        let mut len = 0;
        for (slot, zone) in items.iter_mut().zip(zones) {
            *slot = zone;
            len += 1;
        }
        Self { items, len }
    }

    fn as_slice(&self) -> &[T] {
        &self.items[..self.len]
    }
}

/// One zone of `increasing_linear`: `F = c·ẋ + k/x` for x up to `upto`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct RampZone {
    upto: f64,
    k: f64,
    c: f64,
}

/// One step of `staircase`: `F = force·(1 + speed_gain·ẋ)` for x up to `upto`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Step {
    upto: f64,
    force: f64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Kind {
    Linear {
        engage: f64,
        k: f64,
        c: f64,
    },
    Exponential {
        k: f64,
        c: f64,
    },
    IncreasingLinear {
        /// The width over which one zone's force passes to the next (m).
        blend: f64,
        zones: Zones<RampZone>,
    },
    Staircase {
        /// `c / v_max` (s/m).
        speed_gain: f64,
        /// The width over which one step's force passes to the next (m).
        blend: f64,
        zones: Zones<Step>,
    },
}

/// One of the four force laws of SPEC §8.1 with its parameters, ready for the tick.
///
/// Evaluating it never allocates, locks or panics.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Law {
    kind: Kind,
}

impl Law {
    /// Builds the law `config.law` names, with its parameters from `config`.
    ///
    /// `config` is expected to be validated. `v_max` is the platform's top speed (m/s,
    /// [`Platform::v_max`](crate::platform::Platform::v_max)), used only by
    /// `staircase`; a `v_max` that is not finite and > 0 drops staircase's speed term
    /// rather than dividing by it.
    pub fn from_config(config: &HapticsConfig, v_max: f64) -> Self {
        let kind = match config.law {
            LawKind::Linear => {
                let p = &config.linear;
                Kind::Linear {
                    engage: p.engage,
                    k: p.k,
                    c: p.c,
                }
            }
            LawKind::Exponential => {
                let p = &config.exponential;
                Kind::Exponential { k: p.k, c: p.c }
            }
            LawKind::IncreasingLinear => {
                let empty = RampZone {
                    upto: 0.0,
                    k: 0.0,
                    c: 0.0,
                };
                let zones = config.increasing_linear.zones.iter().map(|z| RampZone {
                    upto: z.upto,
                    k: z.k,
                    c: z.c,
                });
                Kind::IncreasingLinear {
                    blend: config.increasing_linear.blend,
                    zones: Zones::new(empty, zones),
                }
            }
            LawKind::Staircase => {
                let p = &config.staircase;
                let speed_gain = if v_max.is_finite() && v_max > 0.0 {
                    p.c / v_max
                } else {
                    0.0
                };
                let empty = Step {
                    upto: 0.0,
                    force: 0.0,
                };
                let zones = p.zones.iter().map(|z| Step {
                    upto: z.upto,
                    force: z.force,
                });
                Kind::Staircase {
                    speed_gain,
                    blend: p.blend,
                    zones: Zones::new(empty, zones),
                }
            }
        };
        Self { kind }
    }

    /// Which law this is, as carried in every force sample.
    pub fn id(&self) -> LawId {
        match self.kind {
            Kind::Linear { .. } => LawId::Linear,
            Kind::Exponential { .. } => LawId::Exponential,
            Kind::IncreasingLinear { .. } => LawId::IncreasingLinear,
            Kind::Staircase { .. } => LawId::Staircase,
        }
    }

    /// The raw force (N, ≥ 0, before shaping) for a threat at path length `x` (m)
    /// approaching at `xdot` (m/s).
    ///
    /// A negative `x` counts as 0 (contact) and a negative `xdot` as 0 (not
    /// approaching). A NaN input gives NaN and an infinite one may give a non-finite
    /// force: the [shaper](super::shaping::Shaper) turns those into 0 with FAULT.
    pub fn force(&self, x: f64, xdot: f64) -> f64 {
        if x.is_nan() || xdot.is_nan() {
            return f64::NAN;
        }
        let x = x.max(0.0);
        let xdot = xdot.max(0.0);
        match &self.kind {
            // SPEC §8.1 `linear`: the thesis's spring-damper, a spring engaging at
            // `engage` plus a damper on the approach speed.
            Kind::Linear { engage, k, c } => k * (engage - x).max(0.0) + c * xdot,
            // SPEC §8.1 `exponential`: the thesis's e^(c·ẋ) + e^(k/x), shifted down by
            // 1 per term so that F → 0 far away and at rest. exp_m1 is e^a − 1 without
            // the cancellation near 0.
            Kind::Exponential { k, c } => {
                exp_m1_clamped(c * xdot) + exp_m1_clamped(k / x.max(MIN_DISTANCE_M))
            }
            // SPEC §8.1 `increasing_linear`: zone i covers x_{i-1} < x ≤ x_i (zone 0
            // reaches down to contact); nothing beyond the last zone.
            Kind::IncreasingLinear { blend, zones } => zoned(
                zones.as_slice(),
                |z| z.upto,
                *blend,
                x,
                |z| z.c * xdot + z.k / x.max(MIN_DISTANCE_M),
            ),
            // SPEC §8.1 `staircase`: A_i·(1 + c·ẋ/v_max), like a parking sensor;
            // nothing beyond the last step.
            Kind::Staircase {
                speed_gain,
                blend,
                zones,
            } => zoned(
                zones.as_slice(),
                |z| z.upto,
                *blend,
                x,
                |z| z.force * (1.0 + speed_gain * xdot),
            ),
        }
    }

    /// The raw force for `Some((x, xdot))` as [`force`](Self::force), and exactly 0
    /// when there is no threat (`None`), whatever the law (SPEC §8.1).
    pub fn force_for(&self, threat: Option<(f64, f64)>) -> f64 {
        match threat {
            Some((x, xdot)) => self.force(x, xdot),
            None => 0.0,
        }
    }
}

/// A zoned law at `x` (≥ 0): the force `own` gives for the zone x lies in (the first
/// whose `upto` x does not exceed; beyond the last, 0), except within `blend` beyond a
/// bound, where it passes linearly from the nearer zone's force to its own, both taken
/// at x (SPEC §8.2: continuous in x).
///
/// With zone i's own force `f_i(x)`, beyond the bound u that closes zone i − 1 the
/// force is `f_{i-1}(x) − t·(f_{i-1}(x) − f_i(x))` with `t = (x − u) / blend`, so it
/// meets the nearer zone's force at the bound and its own at `u + blend`. The ramp lies
/// outside the bound, never inside it: the force is never weaker than the steps
/// would give, only stronger, up to `blend` farther out. Validation keeps `blend`
/// within every zone but the first, so a ramp ends inside the zone it starts in; and
/// with the forces not growing away from the obstacle (also validated) the force
/// falls with x along the ramp as the zones' own forces do.
fn zoned<Z>(
    zones: &[Z],
    upto: impl Fn(&Z) -> f64,
    blend: f64,
    x: f64,
    own: impl Fn(&Z) -> f64,
) -> f64 {
    let i = zones
        .iter()
        .position(|z| x <= upto(z))
        .unwrap_or(zones.len());
    let here = zones.get(i).map_or(0.0, &own);
    if blend > 0.0
        && let Some(nearer) = i.checked_sub(1).and_then(|j| zones.get(j))
    {
        let beyond = x - upto(nearer);
        if beyond < blend {
            let near = own(nearer);
            return near - beyond / blend * (near - here);
        }
    }
    here
}

/// e^a − 1 with `a` capped at [`MAX_EXPONENT`]; a NaN `a` stays NaN (unlike `f64::min`,
/// which would turn it into the cap and hide the fault).
fn exp_m1_clamped(a: f64) -> f64 {
    if a > MAX_EXPONENT {
        MAX_EXPONENT.exp_m1()
    } else {
        a.exp_m1()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Config, IncreasingLinearZone, StaircaseZone};
    use crate::platform::Platform;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() <= 1e-12 * b.abs().max(1.0)
    }

    fn law(kind: LawKind) -> Law {
        let config = HapticsConfig {
            law: kind,
            ..HapticsConfig::default()
        };
        let v_max = Platform::from_config(&Config::default()).v_max;
        Law::from_config(&config, v_max)
    }

    #[test]
    fn ids_follow_the_config() {
        assert_eq!(law(LawKind::Linear).id(), LawId::Linear);
        assert_eq!(law(LawKind::Exponential).id(), LawId::Exponential);
        assert_eq!(law(LawKind::IncreasingLinear).id(), LawId::IncreasingLinear);
        assert_eq!(law(LawKind::Staircase).id(), LawId::Staircase);
    }

    #[test]
    fn linear_at_default_parameters() {
        // engage 2 m, k 4 N/m, c 2 N·s/m.
        let l = law(LawKind::Linear);
        assert!(close(l.force(1.0, 0.5), 4.0 + 1.0));
        assert!(close(l.force(1.5, 0.0), 2.0));
        assert!(close(l.force(0.0, 0.0), 8.0));
        assert_eq!(l.force(2.0, 0.0), 0.0);
        assert_eq!(l.force(2.5, 0.0), 0.0);
        // The damper acts beyond the spring's reach too.
        assert!(close(l.force(2.5, 0.3), 0.6));
    }

    #[test]
    fn exponential_at_default_parameters() {
        // k 0.5 m, c 1 s/m.
        let l = law(LawKind::Exponential);
        assert!(close(l.force(0.5, 0.0), std::f64::consts::E - 1.0));
        let both = (std::f64::consts::E - 1.0) + (0.5f64.exp() - 1.0);
        assert!(close(l.force(1.0, 1.0), both));
        assert!(close(l.force(0.25, 0.0), 2f64.exp() - 1.0));
        // Far away and at rest: nothing.
        assert_eq!(l.force(f64::INFINITY, 0.0), 0.0);
        assert!(l.force(1e9, 0.0) < 1e-9);
    }

    #[test]
    fn exponential_stays_finite_at_contact_and_at_speed() {
        let l = law(LawKind::Exponential);
        let cap = MAX_EXPONENT.exp_m1();
        assert!(close(l.force(0.0, 0.0), cap));
        assert!(close(l.force(-1.0, 0.0), cap));
        assert!(close(l.force(1e-300, 0.0), cap));
        let worst = l.force(0.0, f64::MAX);
        assert!(worst.is_finite() && close(worst, 2.0 * cap), "{worst}");
    }

    #[test]
    fn increasing_linear_at_default_parameters() {
        // Zones (upto, k, c): (0.5, 1, 3), (1.0, 0.5, 2), (2.0, 0.25, 1).
        let l = law(LawKind::IncreasingLinear);
        assert!(close(l.force(0.25, 0.5), 3.0 * 0.5 + 1.0 / 0.25));
        assert!(close(l.force(0.75, 1.0), 2.0 + 0.5 / 0.75));
        assert!(close(l.force(1.5, 0.2), 0.2 + 0.25 / 1.5));
        // Contact uses the floor distance.
        assert!(close(l.force(0.0, 0.0), 1.0 / MIN_DISTANCE_M));
    }

    #[test]
    fn increasing_linear_zone_bounds_belong_to_the_nearer_zone() {
        // The thesis's steps; with the default blend see
        // `a_blended_increasing_linear_meets_each_zone_at_the_blend_ends`.
        let l = blended(LawKind::IncreasingLinear, 0.0);
        assert!(close(l.force(0.5, 0.0), 1.0 / 0.5));
        assert!(close(l.force(0.5, 1.0), 3.0 + 2.0));
        assert!(close(l.force(1.0, 1.0), 2.0 + 0.5));
        assert!(close(l.force(2.0, 0.0), 0.125));
        assert!(close(l.force(2.0, 1.0), 1.125));
        // Just past a bound the next zone's gains apply.
        let after = f64::from_bits(0.5f64.to_bits() + 1);
        assert!(close(l.force(after, 0.0), 0.5 / after));
    }

    #[test]
    fn increasing_linear_beyond_the_last_zone_is_zero() {
        let l = blended(LawKind::IncreasingLinear, 0.0);
        assert_eq!(l.force(2.000_001, 5.0), 0.0);
        // With the default blend, beyond the last zone and its ramp.
        let l = law(LawKind::IncreasingLinear);
        assert!(l.force(2.1, 5.0) > 0.0);
        assert_eq!(l.force(2.200_001, 5.0), 0.0);
        assert_eq!(l.force(100.0, 5.0), 0.0);
        assert_eq!(l.force(f64::INFINITY, 5.0), 0.0);
    }

    #[test]
    fn staircase_at_default_parameters() {
        // c 0.5; steps (upto, A): (0.5, 6), (1.0, 4), (1.5, 2), (2.0, 1).
        let v_max = Platform::from_config(&Config::default()).v_max;
        let l = law(LawKind::Staircase);
        assert!(close(l.force(0.3, 0.0), 6.0));
        assert!(close(l.force(0.7, v_max), 4.0 * 1.5));
        assert!(close(l.force(1.2, v_max / 2.0), 2.0 * 1.25));
        assert!(close(l.force(0.0, 0.0), 6.0));
    }

    /// The law of `kind` with its defaults but `blend` (m) on its zones.
    fn blended(kind: LawKind, blend: f64) -> Law {
        let mut config = HapticsConfig {
            law: kind,
            ..HapticsConfig::default()
        };
        config.staircase.blend = blend;
        config.increasing_linear.blend = blend;
        Law::from_config(&config, Platform::from_config(&Config::default()).v_max)
    }

    /// The default law of `kind` gives at least the thesis's steps from 1 cm to 2.5 m.
    fn never_weaker_than_its_steps(kind: LawKind) {
        let (l, steps) = (law(kind), blended(kind, 0.0));
        for i in 1..=250 {
            let x = f64::from(i) * 0.01;
            assert!(
                l.force(x, 0.3) >= steps.force(x, 0.3),
                "{kind:?} weaker at {x}"
            );
        }
    }

    #[test]
    fn staircase_bounds_and_beyond_without_a_blend() {
        // The thesis's steps: each bound belongs to the zone it closes.
        let l = blended(LawKind::Staircase, 0.0);
        assert!(close(l.force(0.5, 0.0), 6.0));
        assert!(close(l.force(1.0, 0.0), 4.0));
        assert!(close(l.force(1.5, 0.0), 2.0));
        assert!(close(l.force(2.0, 0.0), 1.0));
        assert_eq!(l.force(2.000_001, 0.0), 0.0);
        assert_eq!(l.force(2.5, 1.0), 0.0);
    }

    #[test]
    fn the_default_staircase_passes_from_step_to_step_over_its_blend() {
        // Blend 0.2 m: each step keeps its force up to its bound and the next step's
        // starts 0.2 m beyond it, the force linear in between; beyond the last bound it
        // reaches 0 at 2.2 m. Never weaker than the thesis's steps.
        let l = law(LawKind::Staircase);
        assert!(close(l.force(0.5, 0.0), 6.0));
        assert!(close(l.force(0.6, 0.0), 5.0));
        assert!(close(l.force(0.7, 0.0), 4.0));
        assert!(close(l.force(1.0, 0.0), 4.0));
        assert!(close(l.force(1.05, 0.0), 3.5));
        assert!(close(l.force(1.1, 0.0), 3.0));
        assert!(close(l.force(1.2, 0.0), 2.0));
        assert!(close(l.force(2.0, 0.0), 1.0));
        assert!(close(l.force(2.1, 0.0), 0.5));
        assert_eq!(l.force(2.2, 0.0), 0.0);
        assert_eq!(l.force(2.5, 1.0), 0.0);
        // The speed scaling applies to both steps alike.
        let v_max = Platform::from_config(&Config::default()).v_max;
        assert!(close(l.force(1.1, v_max), 3.0 * 1.5));
        never_weaker_than_its_steps(LawKind::Staircase);
    }

    #[test]
    fn a_blended_increasing_linear_meets_each_zone_at_the_blend_ends() {
        // Zones (upto, k, c): (0.5, 1, 3), (1.0, 0.5, 2), (2.0, 0.25, 1).
        let l = law(LawKind::IncreasingLinear);
        let own = |k: f64, c: f64, x: f64, v: f64| c * v + k / x;
        assert!(close(l.force(0.5, 0.3), own(1.0, 3.0, 0.5, 0.3)));
        assert!(close(l.force(0.7, 0.3), own(0.5, 2.0, 0.7, 0.3)));
        let mid = (own(1.0, 3.0, 0.6, 0.3) + own(0.5, 2.0, 0.6, 0.3)) / 2.0;
        assert!(close(l.force(0.6, 0.3), mid));
        assert!(close(l.force(2.0, 0.0), own(0.25, 1.0, 2.0, 0.0)));
        assert!(close(l.force(2.1, 0.0), own(0.25, 1.0, 2.1, 0.0) / 2.0));
        assert_eq!(l.force(2.2, 0.0), 0.0);
        // Without the blend it steps at 0.5 m, as the thesis's zones do.
        let steps = blended(LawKind::IncreasingLinear, 0.0);
        assert!(close(steps.force(0.5, 0.3), own(1.0, 3.0, 0.5, 0.3)));
        assert!(close(
            steps.force(0.500_001, 0.3),
            own(0.5, 2.0, 0.500_001, 0.3)
        ));
        never_weaker_than_its_steps(LawKind::IncreasingLinear);
    }

    #[test]
    fn a_blended_law_has_no_step_and_never_rises_with_distance() {
        for kind in [LawKind::Staircase, LawKind::IncreasingLinear] {
            let l = law(kind);
            let mut last = l.force(0.0, 0.2);
            for i in 1..=30_000 {
                let x = f64::from(i) * 1e-4;
                let f = l.force(x, 0.2);
                // Away from contact (where k/x is steep by design) the steepest either
                // gets is a blend's ramp, its steps of 1–2 N over 0.2 m plus k/x's own
                // slope: under 25 N/m, so under 2.5 mN per 0.1 mm. A step of 1 N is not.
                if x >= 0.3 {
                    assert!(last - f < 2.5e-3, "{kind:?} steps at {x}: {last} -> {f}");
                }
                assert!(f <= last + 1e-12, "{kind:?} rises at {x}: {last} -> {f}");
                last = f;
            }
        }
    }

    #[test]
    fn staircase_without_a_usable_v_max_drops_the_speed_term() {
        let config = HapticsConfig {
            law: LawKind::Staircase,
            ..HapticsConfig::default()
        };
        for v_max in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let l = Law::from_config(&config, v_max);
            assert!(close(l.force(0.3, 1.0), 6.0), "v_max {v_max}");
        }
    }

    #[test]
    fn negative_inputs_are_clamped_to_zero() {
        for kind in [
            LawKind::Linear,
            LawKind::Exponential,
            LawKind::IncreasingLinear,
            LawKind::Staircase,
        ] {
            let l = law(kind);
            assert_eq!(l.force(-0.5, 0.3), l.force(0.0, 0.3), "{kind:?}");
            assert_eq!(l.force(0.7, -2.0), l.force(0.7, 0.0), "{kind:?}");
        }
    }

    #[test]
    fn no_threat_is_zero_and_nan_is_reported() {
        for kind in [
            LawKind::Linear,
            LawKind::Exponential,
            LawKind::IncreasingLinear,
            LawKind::Staircase,
        ] {
            let l = law(kind);
            assert_eq!(l.force_for(None), 0.0, "{kind:?}");
            assert_eq!(l.force_for(Some((1.0, 0.2))), l.force(1.0, 0.2), "{kind:?}");
            assert!(l.force(f64::NAN, 0.0).is_nan(), "{kind:?}");
            assert!(l.force(1.0, f64::NAN).is_nan(), "{kind:?}");
        }
    }

    #[test]
    fn zone_capacity_matches_the_config_limit() {
        let ramp = |n: usize| {
            (0..n)
                .map(|i| IncreasingLinearZone {
                    upto: 0.1 * (i + 1) as f64,
                    k: 1.0,
                    c: 1.0,
                })
                .collect::<Vec<_>>()
        };
        let mut config = Config::default();
        config.haptics.law = LawKind::IncreasingLinear;
        config.haptics.increasing_linear.zones = ramp(MAX_ZONES);
        config.haptics.increasing_linear.blend = 0.0;
        assert!(config.validate().is_empty(), "{:?}", config.validate());
        let l = Law::from_config(&config.haptics, 1.0);
        assert!(close(l.force(0.1 * MAX_ZONES as f64, 0.0), 1.0 / 1.6));
        config.haptics.increasing_linear.zones = ramp(MAX_ZONES + 1);
        assert!(!config.validate().is_empty());
    }

    #[test]
    fn a_single_step_staircase() {
        let config = HapticsConfig {
            law: LawKind::Staircase,
            staircase: crate::config::StaircaseParams {
                c: 0.0,
                blend: 0.0,
                zones: vec![StaircaseZone {
                    upto: 1.0,
                    force: 3.0,
                }],
            },
            ..HapticsConfig::default()
        };
        let l = Law::from_config(&config, 1.0);
        assert_eq!(l.force(1.0, 9.0), 3.0);
        assert_eq!(l.force(1.1, 9.0), 0.0);
    }
}
