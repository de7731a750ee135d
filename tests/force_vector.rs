//! The force vector as a driver sees it (SPEC §8.2, issue 10 item 4): `hapticd run` on
//! the shipped configuration and its simulator, and this test reads `<prefix>/force`
//! through iceoryx2 as a driver does, checking every pair of samples it receives:
//!
//! - the vector moved by at most `slew` times the time between their stamps, so
//!   nothing steps (samples the test missed count by their time);
//! - its norm is `magnitude_n` and at most `f_max`; nothing is NaN;
//! - from one sample without a threat to the next the vector keeps its direction and
//!   only shrinks.
//!
//! It runs two worlds. The corridor is where the issue saw the vector drop to zero in one
//! tick; it now seldom pushes there (its side walls are no longer threats), so it is
//! read for a few seconds of steady driving. In `person_steps_in` a person steps into
//! the path, the platform stops before them, and they step out again while it pushes:
//! a threat that ends at full force, and the world is read until several
//! have ended and their fade-outs were followed sample by sample.

mod support;

use hapticd::ipc::Ipc;
use ipc_types::force::{ForceSample, flags};
use std::time::Duration;
use support::daemon::Scene;

/// The shipped configuration's limits, which the test runs on.
const F_MAX: f64 = 8.0;
const SLEW: f64 = 200.0;
/// Relative rounding of the `f32` force.
const ROUNDING: f64 = 2e-6;
/// Threat ends to see, pairs of their fade-outs to follow, and samples to read at least.
const FADES: usize = 3;
const FADING_PAIRS: usize = 10;
const SAMPLES: usize = 3_000;
/// Give up after this many samples (a minute and a half of the loop) rather than read
/// forever: in four runs `person_steps_in` had its third fade after 27 s (three times)
/// and 45 s (once).
const MOST: usize = 90_000;

fn norm(v: [f32; 3]) -> f64 {
    v.iter().map(|&c| f64::from(c).powi(2)).sum::<f64>().sqrt()
}

fn dist(a: [f32; 3], b: [f32; 3]) -> f64 {
    let d = [0, 1, 2].map(|i| f64::from(a[i]) - f64::from(b[i]));
    (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
}

/// What the pairs of samples showed.
#[derive(Debug, Default)]
struct Seen {
    samples: usize,
    /// Pairs that were not consecutive (the test's own scheduling).
    gaps: usize,
    /// A pushing sample followed by one without a threat.
    fades: usize,
    /// Pairs without a threat, both pushing: the fade's direction was checked.
    fading_pairs: usize,
    strongest: f64,
    /// Largest move of the vector per second between two samples (N/s).
    fastest: f64,
}

fn check_pair(a: &ForceSample, b: &ForceSample, seen: &mut Seen) {
    assert!(b.seq > a.seq, "seq went back: {a:?} -> {b:?}");
    if b.seq != a.seq + 1 {
        seen.gaps += 1;
    }
    assert!(
        b.force_n.iter().all(|c| c.is_finite()) && b.magnitude_n.is_finite(),
        "{b:?}"
    );
    let m = norm(b.force_n);
    assert!(
        (m - f64::from(b.magnitude_n)).abs() <= ROUNDING * m.max(1.0),
        "|force_n| = {m} but magnitude_n = {}: {b:?}",
        b.magnitude_n
    );
    assert!(m <= F_MAX * (1.0 + ROUNDING), "{m} N over f_max: {b:?}");
    let dt = b.stamp_ns.saturating_sub(a.stamp_ns) as f64 * 1e-9;
    let moved = dist(b.force_n, a.force_n);
    assert!(
        moved <= SLEW * dt + ROUNDING * F_MAX * (b.seq - a.seq) as f64,
        "the vector moved {moved} N in {dt} s: {a:?} -> {b:?}"
    );
    if dt > 0.0 {
        seen.fastest = seen.fastest.max(moved / dt);
    }
    let before = norm(a.force_n);
    if b.has(flags::NO_THREAT) && !a.has(flags::NO_THREAT) && before > 0.1 {
        seen.fades += 1;
    }
    if b.has(flags::NO_THREAT) && a.has(flags::NO_THREAT) {
        assert!(
            m <= before + ROUNDING * F_MAX,
            "no threat and rising: {a:?} -> {b:?}"
        );
        if m > 1e-3 && before > 1e-3 {
            let unit = |v: [f32; 3], n: f64| v.map(|c| (f64::from(c) / n) as f32);
            let turned = dist(unit(b.force_n, m), unit(a.force_n, before));
            assert!(turned < 1e-3, "fading turned by {turned}: {a:?} -> {b:?}");
            seen.fading_pairs += 1;
        }
    }
    seen.strongest = seen.strongest.max(m);
}

/// Runs the shipped configuration on `scenario` and reads its force until `enough`.
fn drive(tag: &str, scenario: &str, enough: impl Fn(&Seen) -> bool) -> Seen {
    let scene = Scene::new(tag);
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../config.toml")).unwrap();
    for (key, value) in [("f_max = ", F_MAX), ("slew = ", SLEW)] {
        assert!(
            shipped.contains(&format!("{key}{value:.1}")),
            "the shipped config's {key}{value} changed"
        );
    }
    assert!(shipped.contains("scenario = \"corridor\""));
    let text = shipped
        .replace(
            "prefix = \"hapticd\"",
            &format!("prefix = \"{}\"", scene.prefix),
        )
        .replace("domain = \"\"", &format!("domain = \"{}\"", scene.domain))
        .replace(
            "scenario = \"corridor\"",
            &format!("scenario = \"{scenario}\""),
        );
    let config = scene.dir.join("shipped.toml");
    std::fs::write(&config, text).unwrap();
    let daemon = scene.daemon(&config, &[]);
    daemon.log.wait_for("the simulator starting", |l| {
        l.contains("simulator: scenario")
    });

    let ipc = Ipc::open(&scene.prefix, &scene.domain, "test-driver").expect("driver node");
    let force = ipc.force_subscriber().expect("force subscriber");
    let mut seen = Seen::default();
    let mut last: Option<ForceSample> = None;
    let mut idle = 0u32;
    while seen.samples < SAMPLES || !enough(&seen) {
        assert!(seen.samples < MOST, "{scenario}: not enough seen: {seen:?}");
        let mut got = false;
        while let Some(sample) = force.receive().expect("receive a force sample") {
            let s = *sample;
            if let Some(a) = &last {
                check_pair(a, &s, &mut seen);
            }
            last = Some(s);
            seen.samples += 1;
            got = true;
        }
        idle = if got { 0 } else { idle + 1 };
        assert!(
            idle < 30_000,
            "{scenario}: no force sample for 30 s: {seen:?}"
        );
        std::thread::sleep(Duration::from_millis(1));
    }
    eprintln!("{scenario}: {seen:?}");
    seen
}

#[test]
fn a_driver_reading_the_force_sees_a_continuous_vector() {
    // The world: steady driving down the clear corridor, every pair checked.
    drive("fvec", "corridor", |_| true);
    // Threats that end at full force: the vector fades along its last direction. The
    // person leaves about 9 s in, while the platform stands before them pushing back at
    // 2.5–2.8 N (three runs: 2.56, 2.76 and 2.56 N), and their next step-ins follow.
    let seen = drive("fvsp", "person_steps_in", |s| {
        s.fades >= FADES && s.fading_pairs >= FADING_PAIRS
    });
    assert!(seen.strongest > 0.5, "{seen:?}");
}
