//! The benchmarks' correctness runs, CI-sized (SPEC §13, §14): a short soak of the
//! daemon under every failure at once, and the serial decoder over a million random
//! and mutated streams. Timing is never asserted here (it belongs to `bench/`); only
//! what must hold: no panic, no sample lost at a driver beyond its restarts, resident
//! memory growth under 1 MB, every counter reported. The long runs are
//! `cargo run -p hapticd-bench --release -- soak` (10 min) and `-- fuzz` (10 million
//! streams); see BENCHMARKS.md.

mod support;

use hapticd_bench::{fuzz, soak};

/// Seconds of the CI soak: long enough for several of every scheduled failure.
const SOAK_SECS: f64 = 25.0;

/// Streams of the CI fuzz.
const FUZZ_STREAMS: u64 = 1_000_000;

#[test]
fn a_short_soak_under_every_failure_keeps_its_promises() {
    let options = soak::Options::new(&support::hapticd_bin(), SOAK_SECS);
    let report = soak::run(&options, |line| eprintln!("{line}")).expect("the soak runs");
    let section = soak::section(
        &report,
        &options,
        "cargo test -p hapticd-e2e --test bench_short",
    );
    println!("{}", hapticd_bench::report::table(&[section]));
    let problems = report.problems();
    assert!(
        problems.is_empty(),
        "soak problems:\n{}",
        problems.join("\n")
    );
    // What the soak provoked shows in the counters, by kind.
    assert!(report.drivers >= 5, "{} drivers", report.drivers);
    assert!(report.samples > 10_000, "{} samples", report.samples);
    assert!(report.counter("rejected_crc").unwrap() + report.counter("rejected_cobs").unwrap() > 0);
    assert!(report.counter("rejected_overlong").unwrap() > 0);
    assert!(report.counter("reloads").unwrap() >= 2);
    assert!(report.counter("reloads_rejected").unwrap() >= 1);
    assert!(report.counter("reconnects").unwrap() >= 1);
    assert!(report.counter("stale_events").unwrap() >= 1);
    assert!(report.counter("ticks").unwrap() > 0);
    assert!(
        report.rss_growth_kb() < 1024,
        "RSS grew {} kB",
        report.rss_growth_kb()
    );
}

#[test]
fn a_million_random_and_mutated_streams_never_panic_the_decoder() {
    let r = fuzz::run(FUZZ_STREAMS, 0x00C0_FFEE, |n| {
        eprintln!("fuzz: {n} streams")
    });
    println!(
        "fuzz: {} streams ({} valid, {} mutated, {} random), {} bytes, {} panics, {} oracle failures, {:.0} streams/s",
        r.streams,
        r.valid_streams,
        r.mutated_streams,
        r.random_streams,
        r.bytes,
        r.panics,
        r.oracle_failures,
        r.streams_per_s()
    );
    assert_eq!(r.streams, FUZZ_STREAMS);
    assert_eq!(r.panics, 0, "the decoder panicked");
    assert_eq!(
        r.oracle_failures, 0,
        "a valid stream did not decode to its messages"
    );
    let s = r.stats;
    assert!(
        s.accepted > 0 && s.cobs > 0 && s.crc > 0 && s.length > 0 && s.overlong > 0,
        "{s:?}"
    );
}
