//! The loop side of the telemetry allocates nothing in steady state (SPEC §8.3,
//! §14): a counting global allocator watches `LoopRecorder::record` and `poll`,
//! swaps included, over 10,000 ticks after warm-up.
//!
//! Each thread counts only its own heap operations, so the test harness, the reporter
//! thread and the other tests do not disturb a count.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use hapticd::telemetry::heap_count::{CountingAllocator, heap_ops_in};
use hapticd::telemetry::{LoopRecorder, Metric, SharedRecorder, exchange};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

/// One tick's telemetry work, as the loop does it.
fn tick(rec: &mut LoopRecorder, i: u64) {
    rec.record(Metric::TickJitter, i % 50_000);
    rec.record(Metric::TickWork, 2_000 + i % 7);
    // Now and then a value beyond the histogram's top: clamped, not allocated for.
    let frame_to_force = if i.is_multiple_of(1_000) {
        u64::MAX
    } else {
        400_000
    };
    rec.record(Metric::FrameToForce, frame_to_force);
    rec.poll();
}

#[test]
fn the_counter_sees_allocations() {
    let n = heap_ops_in(|| drop(std::hint::black_box(Box::new(7u64))));
    assert_eq!(n, 2, "one alloc and one free");
}

#[test]
fn record_and_poll_with_swaps_never_allocate() {
    let (mut rec, mut rep) = exchange();
    // Warm-up: a few full swap rounds.
    for i in 0..1_000 {
        tick(&mut rec, i);
        if i.is_multiple_of(100) {
            rep.collect();
            rep.request();
        }
    }
    let swaps_before = rec.swaps();

    let mut ops = 0;
    for i in 0..10_000u64 {
        ops += heap_ops_in(|| tick(&mut rec, i));
        // The reporter's side, uncounted: every 100 ticks, take the full set and
        // send a fresh one, so the loop swaps about 100 times.
        if i.is_multiple_of(100) {
            rep.collect();
            rep.request();
        }
    }
    assert_eq!(ops, 0, "heap operations on the loop side");
    assert!(
        rec.swaps() - swaps_before >= 99,
        "swaps: {}",
        rec.swaps() - swaps_before
    );
    assert!(rec.active().clamped(Metric::FrameToForce) <= 1);
}

#[test]
fn no_allocation_with_a_concurrent_reporter_thread() {
    let (mut rec, mut rep) = exchange();
    let stop = Arc::new(AtomicBool::new(false));
    let reporter_stop = Arc::clone(&stop);
    let reporter = std::thread::spawn(move || {
        let mut collected = 0u64;
        while !reporter_stop.load(Ordering::Relaxed) {
            rep.request();
            std::thread::sleep(Duration::from_micros(200));
            if let Some(full) = rep.collect() {
                collected += full.total_count();
            }
        }
        collected
    });

    for i in 0..1_000 {
        tick(&mut rec, i);
    }
    let swaps_before = rec.swaps();
    let mut ops = 0;
    let mut i = 0u64;
    // 10,000 ticks at least, and until the reporter has swapped a few times even on
    // a loaded machine.
    while i < 10_000 || rec.swaps() - swaps_before < 5 {
        ops += heap_ops_in(|| tick(&mut rec, i));
        i += 1;
        if i.is_multiple_of(64) {
            std::thread::yield_now();
        }
    }
    stop.store(true, Ordering::Relaxed);
    let collected = reporter.join().expect("reporter thread");
    assert_eq!(ops, 0, "heap operations on the loop side");
    assert!(collected > 0);
}

#[test]
fn shared_recording_never_allocates() {
    let shared = SharedRecorder::new();
    let mut spare = SharedRecorder::spare();
    let ops = heap_ops_in(|| {
        for i in 0..10_000u64 {
            shared.record(Metric::SerialInterval, 49_000_000 + i);
            shared.record(Metric::FrameProcessing, 5_000 + i);
            if i.is_multiple_of(1_000) {
                shared.swap(&mut spare);
                spare.reset();
            }
        }
    });
    assert_eq!(ops, 0);
}
