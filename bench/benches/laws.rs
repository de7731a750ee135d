//! The cost of one tick's force: each of the four laws of SPEC §8.1 followed by the
//! shaping of §8.2, over a synthetic 1 kHz approach to an obstacle.
//!
//! Run with `cargo bench -p hapticd-bench --bench laws`; throughput is per tick.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use hapticd::config::{Config, HapticsConfig, LawKind};
use hapticd::haptics::{Law, Shaper};
use hapticd::platform::Platform;
use nalgebra::Vector2;
use std::hint::black_box;

/// Ticks in one sweep: four seconds at 1 kHz.
const TICKS: usize = 4000;
/// The tick period (s).
const DT: f64 = 0.001;

/// (path length m, approach speed m/s) of one tick: the platform closes in from 3 m
/// (beyond every default zone) to 2 cm, speeding up and braking, with a few readings
/// past the obstacle's edge (negative) and at rest.
fn approach(v_max: f64) -> Vec<(f64, f64)> {
    (0..TICKS)
        .map(|i| {
            let t = i as f64 / TICKS as f64;
            let x = 3.0 - 2.98 * t + 0.05 * (40.0 * t).sin();
            let xdot =
                v_max * (std::f64::consts::PI * t).sin().abs() * (1.0 - 0.3 * (25.0 * t).cos());
            match i % 500 {
                0 => (-0.01, xdot),
                250 => (x, 0.0),
                _ => (x, xdot),
            }
        })
        .collect()
}

fn laws(c: &mut Criterion) {
    let config = Config::default();
    let v_max = Platform::from_config(&config).v_max;
    let inputs = approach(v_max);
    let mut group = c.benchmark_group("law_and_shaping");
    group.throughput(Throughput::Elements(TICKS as u64));
    for (name, law) in [
        ("linear", LawKind::Linear),
        ("exponential", LawKind::Exponential),
        ("increasing_linear", LawKind::IncreasingLinear),
        ("staircase", LawKind::Staircase),
    ] {
        let haptics = HapticsConfig {
            law,
            ..config.haptics.clone()
        };
        // Built from an opaque config, so the parameters cannot be folded into the code.
        let law = Law::from_config(black_box(&haptics), black_box(v_max));
        let mut shaper = Shaper::from_config(black_box(&haptics));
        group.bench_function(name, |b| {
            b.iter(|| {
                shaper.reset();
                let mut total = 0.0f32;
                let mut flags = 0u16;
                for &(x, xdot) in black_box(inputs.as_slice()) {
                    let raw = law.force(black_box(x), black_box(xdot));
                    let shaped = shaper.shape(raw, Vector2::x(), DT);
                    total += shaped.magnitude;
                    flags |= shaped.flags;
                }
                black_box((total, flags))
            });
        });
    }
    group.finish();
}

criterion_group!(benches, laws);
criterion_main!(benches);
