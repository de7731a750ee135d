//! The haptic loop's tick allocates nothing in steady state (SPEC §8.3, §14): a
//! counting global allocator watches 10,000 ticks, across a reload's cross-fade, stale
//! input and threats coming and going.

use hapticd::collision::threat::Threat;
use hapticd::config::{Config, LawKind};
use hapticd::haptics::tick::{HapticTick, LoopConfig, Snapshot};
use ipc_types::force::ForceSample;
use nalgebra::{Point2, Vector2};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

struct Counting;

thread_local! {
    /// Heap operations of this thread; other test threads do not count.
    static OPS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: every call is forwarded to the system allocator unchanged.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = OPS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        let _ = OPS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, size: usize) -> *mut u8 {
        let _ = OPS.try_with(|c| c.set(c.get() + 1));
        unsafe { System.realloc(ptr, layout, size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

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
        let mut t = (!(k / 50).is_multiple_of(5)).then_some(Threat {
            stamp_ns: frame,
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
        }
    };
    // Warm up, then count.
    for k in 0..100 {
        tick.tick(t0 + k * MS, 1e-3, &snapshot(k), &mut sample);
    }
    let before = OPS.with(Cell::get);
    let mut forces = 0.0;
    for k in 100..10_100 {
        if k == 3_000 {
            tick.reconfigure(zoned, t0 + k * MS);
        }
        tick.tick(t0 + k * MS, 1e-3, &snapshot(k), &mut sample);
        forces += f64::from(sample.magnitude_n);
    }
    let after = OPS.with(Cell::get);
    assert_eq!(after - before, 0, "heap operations during 10,000 ticks");
    // The ticks did real work: forces were produced.
    assert!(forces > 1_000.0, "{forces}");
    assert_eq!(sample.seq, 10_100);
}

#[test]
fn the_counter_counts() {
    let before = OPS.with(Cell::get);
    let v = std::hint::black_box(vec![1u8; 16]);
    drop(v);
    assert!(OPS.with(Cell::get) - before >= 2);
}
