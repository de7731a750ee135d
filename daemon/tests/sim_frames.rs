//! The simulated firmware: real wire frames that the real decoder takes, one group
//! every 49 ms, ranges taken at the trigger, and the same bytes for the same seed.

use hapticd::collision::Twist;
use hapticd::config::Config;
use hapticd::platform::Platform;
use hapticd::sim::firmware::EmittedFrame;
use hapticd::sim::scenario::{Leg, Scenario};
use hapticd::sim::world::{Shape, World};
use hapticd::sim::{MAX_FRAMES_PER_STEP, Simulator};
use ipc_types::wire::pulse::pulse_us_to_range_m;
use ipc_types::wire::{Decoder, GroupCount, Message, RangeFrame};
use nalgebra::{Isometry2, Point2};

const MS: u64 = 1_000_000;

/// A wall across the path 3 m ahead, and posts about, so every sensor has something.
fn scenario() -> Scenario {
    let world = World::new(vec![
        Shape::segment(Point2::new(3.0, -3.0), Point2::new(3.0, 3.0)),
        Shape::post(Point2::new(0.0, 1.5), 0.1),
        Shape::post(Point2::new(0.0, -1.5), 0.1),
        Shape::post(Point2::new(-2.0, 0.5), 0.1),
    ]);
    Scenario::from_parts(
        "frames",
        Isometry2::identity(),
        world,
        vec![Leg::Drive(Point2::new(2.0, 0.0))],
        60.0,
    )
}

/// Runs `ms` steps of 1 ms under `twist` and collects every frame.
fn run(config: &Config, ms: u64, twist: Twist) -> (Simulator, Vec<EmittedFrame>) {
    let mut sim = Simulator::new(&scenario(), config).unwrap();
    let mut frames = Vec::new();
    for _ in 0..ms {
        let step = sim.step(MS, twist);
        frames.extend(step.frames().copied());
    }
    (sim, frames)
}

fn decode(frames: &[EmittedFrame]) -> (Vec<RangeFrame>, Decoder) {
    let mut decoder = Decoder::new();
    let mut out = Vec::new();
    for f in frames {
        decoder.feed(f.bytes(), |m| match m {
            Ok(Message::Range(r)) => out.push(r),
            other => panic!("{other:?}"),
        });
    }
    (out, decoder)
}

/// The default configuration with the firmware's clock in step with the host's.
fn in_step() -> Config {
    let mut config = Config::default();
    config.sim.clock_error_ppm = 0.0;
    config
}

#[test]
fn two_groups_alternate_every_49_ms_and_decode() {
    let config = in_step();
    let (_, frames) = run(&config, 2000, Twist::default());
    let (decoded, decoder) = decode(&frames);
    assert_eq!(decoded.len(), frames.len());
    assert_eq!(decoder.stats().rejected(), 0);
    // 30 bytes of six sensors at 115200 8N1 take 30 · 86.805 µs on the line.
    let line_ns = 30 * 86_805;
    assert_eq!(frames[0].bytes().len(), 30);
    assert_eq!(frames.len() as u64, (2000 * MS - line_ns) / (49 * MS));
    for (k, (f, d)) in frames.iter().zip(&decoded).enumerate() {
        let k = k as u64;
        assert_eq!(*d, f.frame, "frame {k}");
        assert_eq!(u64::from(d.seq), k);
        assert_eq!(f.trigger_ns, 49 * MS * k);
        assert_eq!(f.at_ns, 49 * MS * (k + 1) + line_ns);
        assert_eq!(u64::from(d.stamp_us), 49_000 * k);
        assert_eq!(d.group_count, GroupCount::Two);
        assert_eq!(u64::from(d.group), k % 2);
        // Group A holds the odd sensors, group B the even ones (SPEC §3).
        let mask = if k.is_multiple_of(2) {
            0b0101_0101_0101
        } else {
            0b1010_1010_1010
        };
        assert_eq!(d.present_mask, mask, "frame {k}");
        assert_eq!(d.valid_mask, mask, "frame {k}");
    }
}

#[test]
fn other_group_counts_split_by_id_modulo_n() {
    for groups in [1u8, 3, 4, 6, 12] {
        let mut config = Config::default();
        config.serial.groups = groups;
        let (_, frames) = run(&config, 1500, Twist::default());
        let (decoded, _) = decode(&frames);
        for (k, d) in decoded.iter().enumerate() {
            let g = (k % usize::from(groups)) as u8;
            assert_eq!(d.group, g);
            assert_eq!(d.group_count.get(), groups);
            for id in 1..=12u8 {
                assert_eq!(
                    d.is_present(id),
                    (id - 1) % groups == g,
                    "{groups} groups, sensor {id}"
                );
            }
        }
    }
}

#[test]
fn a_new_group_count_applies_from_the_next_cycle() {
    let mut sim = Simulator::new(&scenario(), &Config::default()).unwrap();
    let mut frames = Vec::new();
    for t in 0..1000 {
        if t == 60 {
            // After group 1 of the first cycle fired at 49 ms; the next cycle starts at
            // 98 ms.
            sim.set_groups(GroupCount::Three);
        }
        frames.extend(sim.step(MS, Twist::default()).frames().copied());
    }
    let groups: Vec<(u8, u8)> = frames
        .iter()
        .map(|f| (f.frame.group_count.get(), f.frame.group))
        .collect();
    assert_eq!(
        &groups[..6],
        &[(2, 0), (2, 1), (3, 0), (3, 1), (3, 2), (3, 0)]
    );
}

#[test]
fn ranges_are_taken_at_the_trigger() {
    let config = Config::default();
    let platform = Platform::from_config(&config);
    let v = 0.5;
    let (_, frames) = run(&config, 2000, Twist::new(v, 0.0, 0.0));
    for f in frames.iter().filter(|f| f.frame.is_present(9)) {
        // Sensor 9 at (0.29, 0.13) looks 15° right; the wall at x = 3 in front of it.
        let x = v * f.trigger_ns as f64 * 1e-9;
        let s9 = platform.sensor(9).unwrap();
        // Its cone spans −45°..15° and has a ray at 0°, square to the wall: the
        // wall's distance from the mount at the trigger is the reading.
        let truth = 3.0 - x - s9.mount().x;
        let got = pulse_us_to_range_m(f.frame.valid_width_us(9).unwrap());
        assert!(
            (got - truth).abs() <= 0.0127 + 1e-9,
            "at {}: {got} vs {truth}",
            f.trigger_ns
        );
    }
}

#[test]
fn the_same_seed_gives_the_same_bytes() {
    let bytes = |seed: u64| {
        let mut config = Config::default();
        config.sim.seed = seed;
        config.sim.noise_m = 0.02;
        config.sim.dropout = 0.1;
        let (_, frames) = run(&config, 3000, Twist::new(0.3, 0.0, 0.2));
        frames
            .iter()
            .flat_map(|f| f.bytes().to_vec())
            .collect::<Vec<u8>>()
    };
    let a = bytes(7);
    assert_eq!(a, bytes(7));
    assert_ne!(a, bytes(8));
    // Dropouts show as invalid sensors in the frames.
    let mut config = Config::default();
    config.sim.dropout = 0.5;
    let (_, frames) = run(&config, 1000, Twist::default());
    let invalid: u32 = frames
        .iter()
        .map(|f| (f.frame.present_mask & !f.frame.valid_mask).count_ones())
        .sum();
    assert!(invalid > 20, "{invalid}");
    for f in &frames {
        for id in 1..=12u8 {
            if f.frame.is_present(id) && !f.frame.is_valid(id) {
                assert_eq!(f.frame.widths_us[usize::from(id) - 1], 0);
            }
        }
    }
}

#[test]
fn a_long_step_carries_its_frames_and_ends_early_when_full() {
    let mut sim = Simulator::new(&scenario(), &Config::default()).unwrap();
    let step = sim.step(200 * MS, Twist::default());
    assert_eq!(step.advanced_ns, 200 * MS);
    assert_eq!(step.frames().count(), 4); // at 51.6, 100.6, 149.6 and 198.6 ms
    let step = sim.step(10_000 * MS, Twist::default());
    assert_eq!(step.frames().count(), MAX_FRAMES_PER_STEP);
    assert!(step.advanced_ns < 10_000 * MS);
    assert_eq!(sim.time_ns(), step.time_ns);
    // Nothing is lost: the frames go on from where the full step stopped.
    let next = sim.step(49 * MS, Twist::default());
    let last_seq = step.frames().last().unwrap().frame.seq;
    assert_eq!(next.frames().next().unwrap().frame.seq, last_seq + 1);
}

#[test]
fn the_twist_is_published_every_twist_period() {
    let mut sim = Simulator::new(&scenario(), &Config::default()).unwrap();
    let due: Vec<u64> = (0..100)
        .filter_map(|_| {
            let s = sim.step(MS, Twist::new(0.2, 0.0, 0.1));
            s.twist_due.then_some(s.time_ns / MS)
        })
        .collect();
    assert_eq!(due, vec![1, 20, 40, 60, 80, 100]);
    let s = sim.step(MS, Twist::new(0.2, 0.0, 0.1));
    let sample = s.twist_sample();
    assert_eq!(
        (sample.vx_mps, sample.wz_radps, sample.stamp_ns),
        (0.2, 0.1, 101 * MS)
    );
}

#[test]
fn a_slow_arduino_clock_stretches_the_frames_on_the_host_but_not_its_stamps() {
    // 1000 ppm slow: every 49 ms of the firmware lasts 49.049 ms on the host.
    let mut config = in_step();
    config.sim.clock_error_ppm = 1000.0;
    let (_, frames) = run(&config, 2000, Twist::default());
    let (decoded, _) = decode(&frames);
    let line_ns = 30 * 86_805;
    for (k, (f, d)) in frames.iter().zip(&decoded).enumerate() {
        let k = k as u64;
        // Its own stamp says 49 ms per group (at its 4 µs resolution) ...
        assert_eq!(u64::from(d.stamp_us), 49_000 * k, "frame {k}");
        // ... the host sees each group 49 µs later than the one before.
        assert_eq!(f.trigger_ns, 49_049_000 * k, "frame {k}");
        let sent = 49 * MS * (k + 1) + line_ns;
        assert_eq!(f.at_ns, (sent as f64 * 1.001).round() as u64, "frame {k}");
    }
}

#[test]
fn with_the_default_clock_error_frames_arrive_at_every_phase_of_the_tick() {
    // What the daemon's 1 ms tick sees: with the clocks in step every frame arrives at
    // the same instant of a tick, so each waits the same part of it; with the default
    // 100 ppm the phase sweeps the whole tick within 20 s, as with a real board.
    let phases = |config: &Config| {
        let (_, frames) = run(config, 20_000, Twist::default());
        let mut buckets = std::collections::BTreeSet::new();
        for f in &frames {
            buckets.insert((f.at_ns % MS) / (MS / 10));
        }
        buckets.len()
    };
    assert!(Config::default().sim.clock_error_ppm > 0.0);
    assert_eq!(phases(&Config::default()), 10);
    assert_eq!(phases(&in_step()), 1);
}
