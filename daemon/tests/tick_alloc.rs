//! The haptic loop's tick allocates nothing in steady state (SPEC §8.3, §14): a
//! counting global allocator watches 10,000 ticks, across a reload's cross-fade, stale
//! input and threats coming and going, turning and fading at the horizon. And the
//! tick's publish reaches the allocator only where the loop's recycling is off: under
//! it, as the daemon's binary installs it (`hapticd::rt::heap`), the counter counts what
//! still reaches the system allocator.

use hapticd::config::{Config, LawKind};
use hapticd::haptics::tick::{HapticTick, LoopConfig};
use hapticd::ipc::{Ipc, Preloaned, receive_newest};
use hapticd::perception::snapshot::Snapshot;
use hapticd::perception::threat::Threat;
use hapticd::rt::heap::{Recycle, Recycling};
use hapticd::telemetry::heap_count::{CountingAllocator, heap_ops, heap_ops_in};
use ipc_types::force::ForceSample;
use nalgebra::{Point2, Vector2};

#[global_allocator]
static GLOBAL: Recycling<CountingAllocator> = Recycling(CountingAllocator);

const MS: u64 = 1_000_000;

#[test]
fn ten_thousand_ticks_allocate_nothing() {
    let mut config = Config::default();
    let linear = LoopConfig::from_config(&config);
    config.haptics.law = LawKind::IncreasingLinear;
    let zoned = LoopConfig::from_config(&config);
    let mut tick = HapticTick::new(linear);
    let mut sample = ForceSample::default();
    let threat = Threat {
        path_length_m: 1.5,
        ttc_s: 3.0,
        approach_speed_mps: 0.5,
        contact: Point2::new(0.293, 0.0),
        direction: Vector2::x(),
        point: Point2::new(1.8, 0.0),
        sensor: 8,
        stamp_ns: 0,
        in_contact: false,
        held: false,
        presence: 1.0,
    };
    let t0 = 1_000 * MS;
    let snapshot = |k: u64| {
        let now = t0 + k * MS;
        // A new frame every 50 ms; a threat in four of five of them; the inputs stop
        // between ticks 6,000 and 7,000 (stale, fade); a NaN path once.
        let frame = now - (k % 50) * MS;
        let fresh = !(6_000..7_000).contains(&k);
        // Each frame's threat points another way and fades in and out at the horizon,
        // so the vector shaper turns and keeps directions.
        let angle = (k / 50) as f64 * 0.7;
        let mut t = (!(k / 50).is_multiple_of(5)).then_some(Threat {
            stamp_ns: frame,
            direction: Vector2::new(angle.cos(), angle.sin()),
            presence: ((k / 50) % 4) as f64 / 3.0,
            ..threat
        });
        if k == 8_000 {
            t = Some(Threat {
                path_length_m: f64::NAN,
                stamp_ns: frame,
                ..threat
            });
        }
        Snapshot {
            threat: t,
            evaluated_ns: frame,
            frame_seq: (k / 50) as u32,
            frame_arrival_ns: if fresh { frame } else { t0 + 5_999 * MS },
            twist_ns: if fresh { now } else { t0 + 5_999 * MS },
            link_up: true,
            // Now and then a refused twist, so the FAULT path is counted too.
            twist_refused: k % 1000 < 10,
            link_rx_ns: 0,
        }
    };
    // Warm up, then count.
    for k in 0..100 {
        tick.tick(t0 + k * MS, 1e-3, &snapshot(k), &mut sample);
    }
    let before = heap_ops();
    let mut forces = 0.0;
    for k in 100..10_100 {
        if k == 3_000 {
            tick.reconfigure(zoned, t0 + k * MS);
        }
        tick.tick(t0 + k * MS, 1e-3, &snapshot(k), &mut sample);
        forces += f64::from(sample.magnitude_n);
    }
    let after = heap_ops();
    assert_eq!(after - before, 0, "heap operations during 10,000 ticks");
    // The ticks did real work: forces were produced.
    assert!(forces > 1_000.0, "{forces}");
    assert_eq!(sample.seq, 10_100);
}

#[test]
fn the_counter_counts() {
    let before = heap_ops();
    let v = std::hint::black_box(vec![1u8; 16]);
    drop(v);
    assert!(heap_ops() - before >= 2);
}

#[test]
fn the_publish_reaches_the_allocator_only_without_the_loops_recycling() {
    // A domain of this test's own: nothing else sees its services, and iceoryx2
    // removes them when the ports and the node drop; only the domain's management
    // segment stays, and the guard removes it.
    let domain = format!("tickalloc{}", std::process::id());
    let _domain = DomainGuard(domain.clone());
    let ipc = Ipc::open(&format!("{domain}/hapticd"), &domain, "tick-alloc").expect("node");
    let subscriber = ipc.force_subscriber().expect("subscriber");
    let mut publisher = Preloaned::new(ipc.force_publisher().expect("publisher"));
    let mut seq = 0u64;
    // What the loop does on each tick: send the loaned sample, loan the next.
    let mut publish = |n: u32| {
        for _ in 0..n {
            seq += 1;
            let sample = ForceSample {
                seq,
                ..ForceSample::default()
            };
            publisher.send(sample).expect("sent");
            publisher.prepare();
        }
    };
    publish(100);
    // iceoryx2 0.10 allocates on each loan (an `Rc` per sample, freed by the send): one
    // allocation and one free per publish. Should an upgrade stop that, this says so,
    // and `hapticd::rt::heap` can go.
    let plain = heap_ops_in(|| publish(1_000));
    assert!(plain >= 2_000, "{plain} heap operations in 1,000 publishes");
    // With the loop's recycling on, none reaches the allocator after the first.
    let recycled = {
        let _recycling = Recycle::on_this_thread();
        publish(10);
        heap_ops_in(|| publish(10_000))
    };
    assert_eq!(recycled, 0, "heap operations in 10,000 recycled publishes");
    // The samples went out: the subscriber holds the last.
    let last = receive_newest(&subscriber)
        .expect("receive")
        .expect("a sample");
    assert_eq!(last.seq, 100 + 1_000 + 10 + 10_000);
}

/// Removes what iceoryx2 keeps of a domain after its last node.
struct DomainGuard(String);

impl Drop for DomainGuard {
    fn drop(&mut self) {
        hapticd::ipc::remove_domain(&self.0);
    }
}
