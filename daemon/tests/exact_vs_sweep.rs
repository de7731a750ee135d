//! The exact model against the brute-force sweep on thousands of seeded random cases
//! (SPEC §7.2), and the continuity of its path length as the radius grows.

mod common;

use common::Rng;
use hapticd::collision::exact::ExactModel;
use hapticd::collision::sweep;
use hapticd::collision::{CollisionModel, SweptPath, Twist};
use hapticd::platform::Footprint;
use nalgebra::Point2;

const FOOT: Footprint = Footprint::THESIS;
const HORIZON: f64 = 5.0;
const V_MAX: f64 = 0.8294;
/// The sweep moves the point at most this far per step (m).
const STEP: f64 = 2.5e-4;
/// Agreement required between model and sweep (m).
const TOL: f64 = 1e-3;

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
enum Kind {
    Turning,
    Spinning,
    Sideways,
    RearCorner,
    Straight,
    HugeRadius,
}

/// A forward or reverse speed and a yaw rate for a radius drawn log-uniformly in
/// [1 cm, 10 km].
fn turning(rng: &mut Rng) -> Twist {
    let v = rng.sign() * rng.range(0.05, V_MAX);
    let radius = 10f64.powf(rng.range(-2.0, 4.0));
    Twist::new(v, 0.0, rng.sign() * v.abs() / radius)
}

/// Anywhere within 4 m half the time; otherwise near where a point of the outline will
/// be after up to 6 s of the motion, so that hits, near misses and contacts on both
/// sides of the horizon are all common.
fn point_for(rng: &mut Rng, twist: &Twist) -> Point2<f64> {
    if rng.pick(2) == 0 {
        return Point2::new(rng.range(-4.0, 4.0), rng.range(-4.0, 4.0));
    }
    let (f, b, w) = (FOOT.front, FOOT.back, FOOT.half_width);
    let q = match rng.pick(4) {
        0 => Point2::new(f, rng.range(-w, w)),
        1 => Point2::new(-b, rng.range(-w, w)),
        2 => Point2::new(rng.range(-b, f), w),
        _ => Point2::new(rng.range(-b, f), -w),
    };
    let t = rng.range(0.0, 6.0);
    let moved = if twist.wz == 0.0 {
        q + nalgebra::Vector2::new(twist.vx, twist.vy) * t
    } else {
        let centre = Point2::new(-twist.vy / twist.wz, twist.vx / twist.wz);
        centre + nalgebra::Rotation2::new(twist.wz * t) * (q - centre)
    };
    moved + nalgebra::Vector2::new(rng.range(-0.1, 0.1), rng.range(-0.1, 0.1))
}

fn case(rng: &mut Rng, kind: Kind) -> (Twist, Point2<f64>) {
    match kind {
        Kind::Turning => {
            let t = turning(rng);
            (t, point_for(rng, &t))
        }
        Kind::Spinning => {
            let wz = rng.sign() * rng.range(0.1, 2.0);
            let r = rng.range(0.05, 1.2);
            let a = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
            (
                Twist::new(0.0, 0.0, wz),
                Point2::new(r * a.cos(), r * a.sin()),
            )
        }
        Kind::Sideways => {
            let t = Twist::new(
                rng.range(-V_MAX, V_MAX),
                rng.range(-0.5, 0.5),
                rng.sign() * rng.range(0.0, 1.5),
            );
            (t, point_for(rng, &t))
        }
        Kind::RearCorner => {
            // Turning forwards or backwards with a tight radius; the point sits beside a
            // rear corner, on the side that swings outwards.
            let v = rng.sign() * rng.range(0.1, V_MAX);
            let radius = rng.range(0.2, 3.0);
            let wz = rng.sign() * v.abs() / radius;
            let outside = -(v * wz).signum();
            let p = Point2::new(
                rng.range(-FOOT.back - 0.15, -FOOT.back + 0.25),
                outside * rng.range(FOOT.half_width, FOOT.half_width + 0.25),
            );
            (Twist::new(v, 0.0, wz), p)
        }
        Kind::Straight => {
            let t = Twist::new(rng.range(-V_MAX, V_MAX), rng.range(-0.3, 0.3), 0.0);
            (t, point_for(rng, &t))
        }
        Kind::HugeRadius => {
            let v = rng.sign() * rng.range(0.2, V_MAX);
            let radius = 10f64.powf(rng.range(2.0, 4.0));
            let ahead = v.signum() * rng.range(0.5, 3.5);
            let p = Point2::new(ahead, rng.range(-0.4, 0.4));
            (Twist::new(v, 0.0, rng.sign() * v.abs() / radius), p)
        }
    }
}

#[test]
fn exact_model_matches_the_sweep_on_random_cases() {
    let kinds = [
        Kind::Turning,
        Kind::Spinning,
        Kind::Sideways,
        Kind::RearCorner,
        Kind::Straight,
        Kind::HugeRadius,
    ];
    let model = ExactModel::new(FOOT, HORIZON);
    let mut rng = Rng::new(0x4861_7074_6963_6421);
    let mut counts = std::collections::BTreeMap::new();
    let mut quadrants = [0usize; 4];
    let (mut hits, mut in_path, mut boundary) = (0, 0, 0);
    for i in 0..6000 {
        let kind = kinds[i % kinds.len()];
        let (twist, p) = case(&mut rng, kind);
        *counts.entry(kind).or_insert(0) += 1;
        if twist.vx != 0.0 && twist.wz != 0.0 {
            let q = match (twist.vx > 0.0, twist.wz > 0.0) {
                (true, true) => 0,
                (false, false) => 1,
                (false, true) => 2,
                (true, false) => 3,
            };
            quadrants[q] += 1;
        }
        let exact = model.path(&twist).assess(p);
        // Sweep a little past the horizon so path lengths can be compared across it.
        let t_max = HORIZON * 1.05;
        let truth = sweep::first_contact(&FOOT, &twist, p, t_max, STEP);
        let speed_at = |t: f64| {
            // Distance the point travels relative to the platform in time t.
            let v = (twist.vx.powi(2) + twist.vy.powi(2)).sqrt();
            if twist.wz == 0.0 {
                v * t
            } else {
                let centre = Point2::new(-twist.vy / twist.wz, twist.vx / twist.wz);
                (p - centre).norm() * twist.wz.abs() * t
            }
        };
        let ctx = || format!("case {i} {kind:?} {twist:?} p={p:?} exact={exact:?} sweep={truth:?}");
        match truth {
            Some(hit) => {
                hits += 1;
                let got = exact
                    .path_length_m
                    .unwrap_or_else(|| panic!("no contact: {}", ctx()));
                assert!((got - hit.path_length_m).abs() <= TOL, "path: {}", ctx());
            }
            None => {
                // Not reached within t_max: the model may only place it beyond.
                if let Some(got) = exact.path_length_m {
                    assert!(got >= speed_at(t_max) - TOL, "sweep saw none: {}", ctx());
                }
            }
        }
        let truth_in_path = truth.is_some_and(|h| h.time_s <= HORIZON);
        let near_boundary = truth
            .map(|h| h.path_length_m)
            .or(exact.path_length_m)
            .is_some_and(|l| (l - speed_at(HORIZON)).abs() <= TOL);
        if near_boundary {
            boundary += 1;
        } else {
            assert_eq!(exact.in_path, truth_in_path, "in path: {}", ctx());
        }
        in_path += usize::from(truth_in_path);
    }
    // The cases must really cover what they claim to.
    assert!(counts.values().all(|&n| n >= 900), "{counts:?}");
    assert!(quadrants.iter().all(|&n| n >= 500), "{quadrants:?}");
    eprintln!(
        "{counts:?} quadrants {quadrants:?} hits {hits} in path {in_path} boundary {boundary}"
    );
    assert!(
        hits >= 2000 && in_path >= 1800,
        "hits {hits}, in path {in_path}"
    );
    assert!(boundary < 60, "{boundary} cases within 1 mm of the horizon");
}

#[test]
fn path_length_ahead_is_continuous_from_10_m_to_10_km() {
    let model = ExactModel::new(FOOT, HORIZON);
    let p = Point2::new(1.5, 0.0);
    let v = 0.5;
    let n = 4000;
    let lengths: Vec<f64> = (0..=n)
        .map(|k| {
            let radius = 10f64 * 1000f64.powf(k as f64 / n as f64);
            let a = model.path(&Twist::new(v, 0.0, v / radius)).assess(p);
            a.path_length_m.expect("a point ahead is always reached")
        })
        .collect();
    for w in lengths.windows(2) {
        assert!(w[1] <= w[0], "not monotonic: {} then {}", w[0], w[1]);
        assert!(w[0] - w[1] <= 1e-3, "jump of {} m", w[0] - w[1]);
    }
    // Going straight, the front edge is 1.207 m away.
    assert!((lengths[n] - (1.5 - FOOT.front)).abs() < 1e-3);
    assert!(lengths[0] > lengths[n]);
}
