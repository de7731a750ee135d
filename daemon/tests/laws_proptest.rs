//! Property tests of the force laws and their shaping (SPEC §8.1, §8.2): for every law,
//! with its default parameters and with random valid ones, the shaped force is finite
//! and within [0, f_max] whatever comes in, no threat is exactly 0, the raw force never
//! rises with distance, a zoned law with a blend is continuous in the distance, and the
//! slew limit always holds. The shaper is the vector one,
//! fed a fixed direction here; `vector_proptest.rs` turns the direction as well.

use hapticd::config::{
    Config, ExponentialParams, HapticsConfig, IncreasingLinearParams, IncreasingLinearZone,
    LawKind, LinearParams, StaircaseParams, StaircaseZone,
};
use hapticd::haptics::law::{Law, MAX_ZONES};
use hapticd::haptics::shaping::Shaper;
use hapticd::platform::Platform;
use ipc_types::force::flags;
use nalgebra::Vector2;
use proptest::collection::vec;
use proptest::prelude::*;
use proptest::sample::select;

const KINDS: [LawKind; 4] = [
    LawKind::Linear,
    LawKind::Exponential,
    LawKind::IncreasingLinear,
    LawKind::Staircase,
];

/// Any float, with the special values mixed in often (`any::<f64>()` alone never gives
/// NaN or an infinity).
fn any_input() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => any::<f64>(),
        1 => Just(f64::NAN),
        1 => Just(f64::INFINITY),
        1 => Just(f64::NEG_INFINITY),
        3 => 0.0..10.0,
        1 => -10.0..0.0,
        1 => 0.0..1e-5,
        1 => Just(0.0),
        1 => Just(-0.0),
        1 => Just(f64::MAX),
        1 => Just(f64::MIN_POSITIVE),
    ]
}

/// A threat as the loop would pass it: none, or (path length, approach speed).
fn threat() -> impl Strategy<Value = Option<(f64, f64)>> {
    proptest::option::of((any_input(), any_input()))
}

/// A time step: mostly around the 1 kHz tick, sometimes anything.
fn dt() -> impl Strategy<Value = f64> {
    prop_oneof![
        2 => Just(0.001),
        2 => 0.0..0.01,
        1 => 0.0..3.0,
        2 => any_input(),
    ]
}

/// A gain ≥ 0: realistic, zero, or very large.
fn gain() -> impl Strategy<Value = f64> {
    prop_oneof![4 => 0.0..20.0, 1 => Just(0.0), 1 => 0.0..1e6]
}

/// How much a gain keeps from one zone to the next one out: ≤ 1, so gains never grow
/// outward (a float times a factor ≤ 1 never rounds above the float).
fn keep() -> impl Strategy<Value = f64> {
    prop_oneof![3 => 0.0..=1.0, 1 => Just(1.0), 1 => Just(0.0)]
}

/// `n` strictly ascending positive zone bounds.
fn bounds(n: usize) -> impl Strategy<Value = Vec<f64>> {
    vec(0.01..1.0f64, n).prop_map(|steps| {
        steps
            .iter()
            .scan(0.0, |upto, step| {
                *upto += step;
                Some(*upto)
            })
            .collect()
    })
}

/// A zoned law's `blend` for `uptos`: none (the thesis's steps), or a share of the
/// narrowest zone after the first, as validation allows (of 1 m with a single zone).
fn blend(uptos: &[f64], share: f64) -> f64 {
    let narrowest = uptos.windows(2).map(|w| w[1] - w[0]).fold(1.0, f64::min);
    share * narrowest
}

/// Any valid share: none (the thesis's steps) as often as not.
fn blend_share() -> BoxedStrategy<f64> {
    prop_oneof![1 => Just(0.0), 2 => 0.05..=1.0, 1 => Just(1.0)].boxed()
}

/// A share > 0: a blend there is.
fn some_blend() -> BoxedStrategy<f64> {
    (0.05..=1.0f64).boxed()
}

/// Gains that start at `first` and shrink by `keep` factors.
fn shrinking(first: f64, keep: &[f64]) -> Vec<f64> {
    let mut g = first;
    keep.iter()
        .map(|k| {
            let now = g;
            g *= k;
            now
        })
        .collect()
}

/// Random valid `increasing_linear` zones, with a blend of a `share` of what
/// validation allows.
fn increasing_linear(share: BoxedStrategy<f64>) -> impl Strategy<Value = IncreasingLinearParams> {
    (1..=MAX_ZONES)
        .prop_flat_map(move |n| {
            (
                bounds(n),
                gain(),
                gain(),
                vec(keep(), n),
                vec(keep(), n),
                share.clone(),
            )
        })
        .prop_map(|(uptos, k0, c0, keep_k, keep_c, share)| {
            let ks = shrinking(k0, &keep_k);
            let cs = shrinking(c0, &keep_c);
            let zones = (0..uptos.len())
                .map(|i| IncreasingLinearZone {
                    upto: uptos[i],
                    k: ks[i],
                    c: cs[i],
                })
                .collect();
            IncreasingLinearParams {
                blend: blend(&uptos, share),
                zones,
            }
        })
}

/// Random valid `staircase` steps, with a blend of a `share` of what validation allows.
fn staircase(share: BoxedStrategy<f64>) -> impl Strategy<Value = StaircaseParams> {
    (1..=MAX_ZONES)
        .prop_flat_map(move |n| (bounds(n), gain(), gain(), vec(keep(), n), share.clone()))
        .prop_map(|(uptos, c, a0, keep_a, share)| {
            let forces = shrinking(a0, &keep_a);
            let zones = uptos
                .iter()
                .zip(forces)
                .map(|(&upto, force)| StaircaseZone { upto, force })
                .collect();
            StaircaseParams {
                c,
                blend: blend(&uptos, share),
                zones,
            }
        })
}

/// A random valid zoned law (`increasing_linear` or `staircase`), its blend a `share`
/// of what validation allows.
fn zoned(share: BoxedStrategy<f64>) -> impl Strategy<Value = HapticsConfig> {
    prop_oneof![
        increasing_linear(share.clone()).prop_map(|increasing_linear| HapticsConfig {
            law: LawKind::IncreasingLinear,
            increasing_linear,
            ..HapticsConfig::default()
        }),
        staircase(share).prop_map(|staircase| HapticsConfig {
            law: LawKind::Staircase,
            staircase,
            ..HapticsConfig::default()
        }),
    ]
}

/// A random valid zoned law with a blend > 0.
fn blended() -> impl Strategy<Value = HapticsConfig> {
    zoned(some_blend())
}

/// A random valid `[haptics]` for one of the four laws.
fn random_haptics() -> impl Strategy<Value = HapticsConfig> {
    let limits = (
        prop_oneof![0.1..50.0, Just(8.0)],
        prop_oneof![1.0..5000.0, Just(200.0)],
    );
    let law = prop_oneof![
        1 => (0.0..5.0, gain(), gain()).prop_map(|(engage, k, c)| HapticsConfig {
            law: LawKind::Linear,
            linear: LinearParams { engage, k, c },
            ..HapticsConfig::default()
        }),
        1 => (gain(), gain()).prop_map(|(k, c)| HapticsConfig {
            law: LawKind::Exponential,
            exponential: ExponentialParams { k, c },
            ..HapticsConfig::default()
        }),
        // Two of the four laws, so as often as each of the others.
        2 => zoned(blend_share()),
    ];
    (law, limits).prop_map(|(h, (f_max, slew))| HapticsConfig { f_max, slew, ..h })
}

/// A law set-up to test: the `[haptics]` and the platform's v_max. One in three is a
/// law with its shipped default parameters on the thesis platform.
fn setup() -> impl Strategy<Value = (HapticsConfig, f64)> {
    let default_v_max = Platform::from_config(&Config::default()).v_max;
    prop_oneof![
        1 => select(KINDS.to_vec()).prop_map(move |law| {
            (HapticsConfig { law, ..HapticsConfig::default() }, default_v_max)
        }),
        2 => (random_haptics(), prop_oneof![0.1..5.0, Just(default_v_max)]),
    ]
}

/// Relative rounding of the published `f32` force.
const F32_ROUNDING: f64 = 1e-6;

/// `f_max`, with the rounding of the `f32` force that is published.
fn limit(haptics: &HapticsConfig) -> f64 {
    haptics.f_max * (1.0 + F32_ROUNDING)
}

/// The law and a fresh shaper, after checking the generator made a valid config.
fn build(haptics: &HapticsConfig, v_max: f64) -> Result<(Law, Shaper), TestCaseError> {
    let config = Config {
        haptics: haptics.clone(),
        ..Config::default()
    };
    let errors = config.validate();
    prop_assert!(
        errors.is_empty(),
        "generator made an invalid config: {errors:?}"
    );
    Ok((
        Law::from_config(haptics, v_max),
        Shaper::from_config(haptics),
    ))
}

/// The distances at which the active law changes its formula: the zone bounds, and
/// the ends of their blends.
fn breaks(haptics: &HapticsConfig) -> Vec<f64> {
    let (bounds, blend) = zone_bounds(haptics);
    match haptics.law {
        LawKind::Linear => vec![haptics.linear.engage],
        LawKind::Exponential => vec![],
        _ => bounds.iter().flat_map(|&u| [u, u + blend]).collect(),
    }
}

/// A zoned law's bounds and blend (none for the others).
fn zone_bounds(haptics: &HapticsConfig) -> (Vec<f64>, f64) {
    match haptics.law {
        LawKind::IncreasingLinear => {
            let p = &haptics.increasing_linear;
            (p.zones.iter().map(|z| z.upto).collect(), p.blend)
        }
        LawKind::Staircase => {
            let p = &haptics.staircase;
            (p.zones.iter().map(|z| z.upto).collect(), p.blend)
        }
        _ => (vec![], 0.0),
    }
}

/// The most a zone's own formula falls from `a` to `b` (only `increasing_linear`'s
/// k/x moves; a staircase's step is flat).
fn own_change(haptics: &HapticsConfig, a: f64, b: f64) -> f64 {
    match haptics.law {
        LawKind::IncreasingLinear => haptics
            .increasing_linear
            .zones
            .iter()
            .map(|z| z.k / a.max(1e-6) - z.k / b)
            .fold(0.0, f64::max),
        _ => 0.0,
    }
}

/// A path length for the monotonicity test: realistic, tiny, or on the floor.
fn distance() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => 0.0..10.0,
        1 => 0.0..1e-5,
        1 => 1e-12..1e-3,
        1 => Just(1e-6),
        1 => Just(0.0),
    ]
}

fn speed() -> impl Strategy<Value = f64> {
    prop_oneof![4 => 0.0..3.0, 1 => Just(0.0), 1 => 0.0..100.0]
}

/// One input to the shaper: a raw number, or the law's force for a threat.
#[derive(Debug, Clone)]
enum Input {
    Raw(f64),
    Threat(Option<(f64, f64)>),
}

fn input() -> impl Strategy<Value = Input> {
    prop_oneof![
        any_input().prop_map(Input::Raw),
        (0.0..100.0).prop_map(Input::Raw),
        threat().prop_map(Input::Threat),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(3000))]

    #[test]
    fn shaped_force_is_finite_and_within_limits(
        (haptics, v_max) in setup(),
        steps in vec((threat(), dt()), 1..64),
    ) {
        let (law, mut shaper) = build(&haptics, v_max)?;
        for (threat, dt) in steps {
            let raw = law.force_for(threat);
            let out = shaper.shape(raw, Vector2::x(), dt);
            let force = f64::from(out.magnitude);
            prop_assert!(force.is_finite(), "{threat:?} gave {out:?}");
            prop_assert!((0.0..=limit(&haptics)).contains(&force), "{threat:?} gave {out:?}");
            prop_assert_eq!(out.flags & flags::FAULT != 0, !raw.is_finite(), "raw {}", raw);
            prop_assert_eq!(out.flags & flags::SATURATED != 0, raw.is_finite() && raw > haptics.f_max);
        }
    }

    #[test]
    fn no_threat_is_exactly_zero(
        (haptics, v_max) in setup(),
        before in vec((threat(), dt()), 0..16),
        dt in dt(),
    ) {
        let (law, mut shaper) = build(&haptics, v_max)?;
        prop_assert_eq!(law.force_for(None), 0.0);
        let mut fresh = shaper.clone();
        let out = fresh.shape(law.force_for(None), Vector2::x(), dt);
        prop_assert_eq!((out.force, out.magnitude, out.flags), ([0.0; 3], 0.0, 0));

        // Whatever came before, with no threat the force slews down to exactly 0.
        for (threat, dt) in before {
            shaper.shape(law.force_for(threat), Vector2::x(), dt);
        }
        let ticks = (haptics.f_max / haptics.slew).ceil() as usize + 1;
        for _ in 0..ticks {
            let out = shaper.shape(law.force_for(None), Vector2::x(), 1.0);
            prop_assert_eq!(out.flags, 0);
        }
        prop_assert_eq!(shaper.last_magnitude(), 0.0);
    }

    #[test]
    fn raw_force_never_rises_with_distance(
        (haptics, v_max) in setup(),
        a in distance(),
        b in distance(),
        xdot in speed(),
    ) {
        let (law, _) = build(&haptics, v_max)?;
        let (near, far) = if a <= b { (a, b) } else { (b, a) };
        let (f_near, f_far) = (law.force(near, xdot), law.force(far, xdot));
        prop_assert!(f_near.is_finite() && f_far.is_finite(), "{f_near} {f_far}");
        prop_assert!(f_near >= f_far, "F({near}) = {f_near} < F({far}) = {f_far} at {xdot} m/s");
    }

    #[test]
    fn raw_force_never_rises_across_zone_bounds(
        (haptics, v_max) in setup(),
        xdot in speed(),
    ) {
        let (law, _) = build(&haptics, v_max)?;
        for upto in breaks(&haptics) {
            // The floats just below, at and just above the bound.
            let below = if upto > 0.0 { f64::from_bits(upto.to_bits() - 1) } else { 0.0 };
            let above = f64::from_bits(upto.to_bits() + 1);
            let f = [law.force(below, xdot), law.force(upto, xdot), law.force(above, xdot)];
            prop_assert!(f[0] >= f[1] && f[1] >= f[2], "around {upto} at {xdot} m/s: {f:?}");
        }
    }

    #[test]
    fn a_blended_zoned_law_is_continuous_at_its_bounds(
        haptics in blended(),
        v_max in prop_oneof![0.1..5.0, Just(Platform::from_config(&Config::default()).v_max)],
        xdot in 0.0..3.0f64,
    ) {
        // SPEC §8.2: the force is a continuous function of the obstacles. Across a
        // bound the floats just below and just above give the same force (to its
        // rounding, and what the zone's own k/x moves in one float); and along the
        // ramp beyond it the slope is the ramp's, the step over the blend, plus the
        // zones' own.
        let (bounds, blend) = zone_bounds(&haptics);
        prop_assert!(blend > 0.0);
        let (law, _) = build(&haptics, v_max)?;
        for (j, &u) in bounds.iter().enumerate() {
            let below = f64::from_bits(u.to_bits() - 1);
            let above = f64::from_bits(u.to_bits() + 1);
            let (a, b) = (law.force(below, xdot), law.force(above, xdot));
            // The rounding is of the forces the ramp below u was computed from: at most
            // the force where it began, at the bound before u.
            let began = j.checked_sub(1).map_or(0.0, |i| law.force(bounds[i], xdot));
            let scale = a.abs().max(b.abs()).max(began).max(1.0);
            prop_assert!((a - b).abs() <= 1e-9 * scale, "across {u}: {a} then {b}");
            // The middle fifth of the ramp: the change is at most a fifth of the ramp's
            // whole fall, plus what the zones' own formulas move there (once in the
            // nearer zone, twice in the gap between the two).
            let (near, far) = (law.force(u + 0.4 * blend, xdot), law.force(u + 0.6 * blend, xdot));
            let (start, end) = (law.force(u, xdot), law.force(u + blend, xdot));
            prop_assert!(
                near - far <= (start - end) * 0.2 + 1e-9 * scale
                    + 3.0 * own_change(&haptics, u + 0.4 * blend, u + 0.6 * blend),
                "beyond {u} (blend {blend}): {near} -> {far}, the ramp {start} -> {end}"
            );
        }
    }

    #[test]
    fn a_blended_zoned_law_is_never_weaker_than_its_steps(
        haptics in blended(),
        v_max in prop_oneof![0.1..5.0, Just(Platform::from_config(&Config::default()).v_max)],
        x in distance(),
        xdot in speed(),
    ) {
        // The ramps lie beyond the bounds: the blend only ever adds force.
        let (law, _) = build(&haptics, v_max)?;
        let mut steps = haptics.clone();
        steps.increasing_linear.blend = 0.0;
        steps.staircase.blend = 0.0;
        let (stepped, _) = build(&steps, v_max)?;
        let (f, g) = (law.force(x, xdot), stepped.force(x, xdot));
        prop_assert!(f >= g * (1.0 - 1e-12), "at {x} m, {xdot} m/s: {f} < steps {g}");
    }

    #[test]
    fn slew_is_never_exceeded(
        (haptics, v_max) in setup(),
        steps in vec((input(), dt()), 1..128),
    ) {
        let (law, mut shaper) = build(&haptics, v_max)?;
        for (input, dt) in steps {
            let raw = match input {
                Input::Raw(raw) => raw,
                Input::Threat(threat) => law.force_for(threat),
            };
            let before = shaper.last_magnitude();
            let out = shaper.shape(raw, Vector2::x(), dt);
            let force = f64::from(out.magnitude);
            let allowed = if dt.is_finite() && dt > 0.0 { haptics.slew * dt } else { 0.0 };
            prop_assert!(
                (force - before).abs() <= allowed + F32_ROUNDING * haptics.f_max.max(1.0),
                "{before} -> {force} with raw {raw}, dt {dt}"
            );
            prop_assert!((0.0..=limit(&haptics)).contains(&force));
            prop_assert_eq!(shaper.last(), out.force);
        }
    }
}
