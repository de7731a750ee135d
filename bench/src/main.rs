//! `hapticd-bench`: runs every benchmark of SPEC §14 side by side with its reference
//! and writes `BENCHMARKS.md` (`all`), or one benchmark (its subcommand). Progress
//! goes to stderr, the results table to stdout.
//!
//! It runs the `hapticd` binary next to itself (`target/release/hapticd`, so build
//! it first with `cargo build -p hapticd --release`), or `$HAPTICD_BIN`.

use anyhow::Result;
use clap::{Parser, Subcommand};
use hapticd::telemetry::heap_count::{CountingAllocator, heap_ops};
use hapticd_bench::child::{self, Poll};
use hapticd_bench::report::{self, Facts, Row, RunInfo, Section};
use hapticd_bench::{
    Ctx, cost, fuzz, jitter, latency, processing, progress, remote, scene, shm_udp, soak,
};
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

/// Counts this thread's heap operations, for the haptic tick's row.
#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[derive(Parser)]
#[command(
    name = "hapticd-bench",
    about = "hapticd's benchmarks, side by side with reference tools"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
    /// Short durations (a few minutes for `all`); the file says so.
    #[arg(long, global = true)]
    quick: bool,
    /// Seconds of the jitter benchmark per side (hapticd, cyclictest) and condition
    /// (idle, loaded), in 30 rounds (2 with --quick); default 600, or 20 with --quick.
    #[arg(long, global = true)]
    jitter_secs: Option<u32>,
    /// Only one part of the jitter benchmark: `interleaved` (A B B A, the goal rows) or
    /// `side-by-side` (both loops at once on one CPU: whose the stalls are).
    #[arg(long, global = true, value_enum)]
    jitter_only: Option<JitterPart>,
    /// Only one condition of the jitter benchmark: `idle` (no added load) or `loaded`
    /// (stress-ng on the other core); default both.
    #[arg(long, global = true, value_enum)]
    jitter_condition: Option<JitterCondition>,
    /// Seconds of the soak (default 600, or 60 with --quick).
    #[arg(long, global = true)]
    soak_secs: Option<f64>,
    /// Streams of the decoder fuzz (default 10,000,000).
    #[arg(long, global = true)]
    fuzz_streams: Option<u64>,
    /// Seed of the decoder fuzz.
    #[arg(long, global = true, default_value_t = 0x00C0_FFEE)]
    seed: u64,
    /// Where `all` writes its report (default: BENCHMARKS.md at the repository root).
    #[arg(long, global = true)]
    out: Option<PathBuf>,
}

/// A condition of the jitter benchmark.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum JitterCondition {
    Idle,
    Loaded,
}

/// A part of the jitter benchmark.
#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum JitterPart {
    Interleaved,
    SideBySide,
}

#[derive(Subcommand)]
enum Cmd {
    /// Every benchmark; writes BENCHMARKS.md.
    All,
    /// Tick jitter against cyclictest, idle and with stress-ng on the other core.
    Jitter,
    /// Range frame to force sample across processes.
    Latency,
    /// Processing per frame and frames per second.
    Processing,
    /// Shared memory against UDP on loopback.
    ShmVsUdp,
    /// The daemon's CPU share and resident memory.
    Cost,
    /// The soak with every failure of SPEC §13.
    Soak,
    /// The decoder over millions of random and mutated streams.
    Fuzz,
    /// Robot frame to operator force over Zenoh on loopback, beside the local figure,
    /// and the clock-offset error.
    Remote,
    /// The runner's own child processes (used by shm-vs-udp and latency).
    #[command(hide = true)]
    Child {
        #[command(subcommand)]
        mode: ChildMode,
    },
}

#[derive(Subcommand)]
enum ChildMode {
    /// Publishes ForceSamples at 1 kHz.
    Pub {
        #[arg(long)]
        transport: String,
        #[arg(long, default_value = "")]
        prefix: String,
        #[arg(long, default_value = "")]
        domain: String,
        #[arg(long)]
        count: u64,
        #[arg(long, default_value_t = 0)]
        port: u16,
        /// Run under SCHED_FIFO.
        #[arg(long)]
        fifo: bool,
    },
    /// Receives them and prints the latency histogram.
    Sub {
        #[arg(long)]
        transport: String,
        #[arg(long)]
        poll: String,
        #[arg(long, default_value = "")]
        prefix: String,
        #[arg(long, default_value = "")]
        domain: String,
        #[arg(long)]
        count: u64,
        /// Run under SCHED_FIFO.
        #[arg(long)]
        fifo: bool,
    },
    /// Prints the percentiles of a base64 histogram (`hist …` lines of `sub`).
    Hist {
        /// The histogram.
        b64: String,
    },
    /// Watches <prefix>/force for new range_seq values.
    ForceWatch {
        #[arg(long)]
        poll: String,
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        domain: String,
        #[arg(long)]
        secs: f64,
        /// Run under SCHED_FIFO.
        #[arg(long)]
        fifo: bool,
    },
}

fn child_main(mode: ChildMode) -> Result<()> {
    hapticd::ipc::init_logging();
    match mode {
        ChildMode::Pub {
            transport,
            prefix,
            domain,
            count,
            port,
            fifo,
        } => child::publisher(
            &prefix,
            &domain,
            (transport == "udp").then_some(port),
            count,
            1000.0,
            fifo,
        ),
        ChildMode::Sub {
            transport,
            poll,
            prefix,
            domain,
            count,
            fifo,
        } => child::subscriber(
            &prefix,
            &domain,
            transport == "udp",
            count,
            Poll::parse(&poll)?,
            count as f64 / 1000.0 + 10.0,
            fifo,
        ),
        ChildMode::Hist { b64 } => {
            let h = hapticd_bench::stats::from_base64(&b64)?;
            println!("{}", hapticd_bench::stats::Pcts::of(&h).us());
            Ok(())
        }
        ChildMode::ForceWatch {
            poll,
            prefix,
            domain,
            secs,
            fifo,
        } => child::force_watch(&prefix, &domain, Poll::parse(&poll)?, secs, fifo),
    }
}

fn fuzz_section(streams: u64, seed: u64) -> Section {
    progress(format!("fuzz: {streams} streams, seed {seed:#x}"));
    let r = fuzz::run(streams, seed, |n| progress(format!("fuzz: {n} streams")));
    let s = r.stats;
    Section {
        title: "Decoder fuzz".into(),
        rows: vec![Row::new(
            format!("decoder fuzz, {} random and mutated streams", r.streams),
            format!(
                "{} panics, {} oracle failures; {:.2} M streams/s, {:.0} MB/s",
                r.panics,
                r.oracle_failures,
                r.streams_per_s() / 1e6,
                r.mb_per_s()
            ),
            "—",
            "—",
            "0 panics (SPEC §4, §13)",
            r.panics == 0 && r.oracle_failures == 0,
            "the decoder panicked or misdecoded a valid stream",
        )],
        notes: vec![
            format!(
                "One long-lived `Decoder` fed {} streams ({:.1} MB) back to back, each under \
                 `catch_unwind`, in {:.1} s on one thread, seed {:#x}: {} valid (a 0x00 first, then \
                 1-4 encoded messages of every type with random fields, which must decode to exactly \
                 those messages), {} mutated (1-3 of: bit flips, byte overwrite, truncation at either \
                 end, inserted or deleted runs, an inserted or removed 0x00, splicing with another \
                 stream), {} random (uniform, zero-heavy, or delimiter-free overlong).",
                r.streams,
                r.bytes as f64 / 1e6,
                r.seconds,
                r.seed,
                r.valid_streams,
                r.mutated_streams,
                r.random_streams
            ),
            format!(
                "Decoder counters: {} frames accepted; rejected {} COBS, {} CRC, {} length, {} \
                 overlong, {} version, {} unknown type, {} field; {} empty.",
                s.accepted,
                s.cobs,
                s.crc,
                s.length,
                s.overlong,
                s.version,
                s.unknown_type,
                s.field,
                s.empty
            ),
        ],
        commands: vec![format!(
            "cargo run -p hapticd-bench --release -- fuzz --fuzz-streams {streams} --seed {seed:#x}"
        )],
    }
}

fn failed(title: &str, e: &anyhow::Error) -> Section {
    progress(format!("{title}: FAILED: {e:#}"));
    Section {
        title: title.into(),
        rows: vec![Row::new(
            title,
            "not measured",
            "—",
            "—",
            "see SPEC §14",
            false,
            format!("the benchmark failed: {e:#}"),
        )],
        ..Section::default()
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Cmd::Child { mode } = cli.command {
        return match child_main(mode) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("hapticd-bench child: {e:#}");
                ExitCode::FAILURE
            }
        };
    }
    hapticd::ipc::init_logging();
    let ctx = Ctx {
        hapticd: scene::hapticd_bin(),
        self_exe: std::env::current_exe().unwrap_or_else(|_| PathBuf::from("hapticd-bench")),
        quick: cli.quick,
        facts: Facts::default(),
    };
    let quick = cli.quick;
    let soak_secs = cli.soak_secs.unwrap_or(if quick { 60.0 } else { 600.0 });
    let fuzz_streams = cli.fuzz_streams.unwrap_or(10_000_000);
    let jitter_secs = cli.jitter_secs;
    let jitter_only = cli.jitter_only;
    let jitter_condition = cli.jitter_condition;
    let args: Vec<String> = std::env::args().skip(1).collect();
    let command = format!("cargo run -p hapticd-bench --release -- {}", args.join(" "));
    let started = Instant::now();
    progress(format!("hapticd: {}", ctx.hapticd.display()));

    type Bench<'a> = (&'a str, Box<dyn Fn(&Ctx) -> Result<Section> + 'a>);
    let soak_command =
        format!("cargo run -p hapticd-bench --release -- soak --soak-secs {soak_secs}");
    let benches: Vec<Bench> = vec![
        (
            "jitter",
            Box::new(|c: &Ctx| {
                let mut o = jitter::Options::new(quick, jitter_secs);
                o.interleaved = jitter_only != Some(JitterPart::SideBySide);
                o.side_by_side = jitter_only != Some(JitterPart::Interleaved);
                o.conditions = match jitter_condition {
                    Some(JitterCondition::Idle) => &[false],
                    Some(JitterCondition::Loaded) => &[true],
                    None => &[false, true],
                };
                jitter::run(c, o)
            }),
        ),
        (
            "latency",
            Box::new(|c: &Ctx| latency::run(c, latency::Options::new(quick))),
        ),
        (
            "processing",
            Box::new(|c: &Ctx| {
                processing::run(c, processing::Options::new(quick), Some(&heap_ops))
            }),
        ),
        (
            "shm-vs-udp",
            Box::new(|c: &Ctx| shm_udp::run(c, shm_udp::Options::new(quick))),
        ),
        (
            "cost",
            Box::new(|c: &Ctx| cost::run(c, cost::Options::new(quick))),
        ),
        (
            "soak",
            Box::new(|c: &Ctx| {
                let o = soak::Options::new(&c.hapticd, soak_secs);
                let r = soak::run(&o, progress)?;
                Ok(soak::section(&r, &o, &soak_command))
            }),
        ),
        (
            "fuzz",
            Box::new(|_: &Ctx| Ok(fuzz_section(fuzz_streams, cli.seed))),
        ),
        (
            "remote",
            Box::new(|c: &Ctx| remote::run(c, remote::Options::new(quick))),
        ),
    ];
    let wanted: Option<&str> = match cli.command {
        Cmd::All => None,
        Cmd::Jitter => Some("jitter"),
        Cmd::Latency => Some("latency"),
        Cmd::Processing => Some("processing"),
        Cmd::ShmVsUdp => Some("shm-vs-udp"),
        Cmd::Cost => Some("cost"),
        Cmd::Soak => Some("soak"),
        Cmd::Fuzz => Some("fuzz"),
        Cmd::Remote => Some("remote"),
        Cmd::Child { .. } => None,
    };
    let mut sections = Vec::new();
    for (name, bench) in &benches {
        if wanted.is_some_and(|w| w != *name) {
            continue;
        }
        progress(format!("== {name}"));
        let watch = hapticd_bench::machine::Disturbance::start();
        let mut section = bench(&ctx).unwrap_or_else(|e| failed(name, &e));
        section.notes.push(watch.finish());
        sections.push(section);
    }
    print!("{}", report::table(&sections));
    let out = match (&cli.out, wanted) {
        (Some(p), _) => Some(p.clone()),
        (None, None) => Some(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../BENCHMARKS.md")),
        (None, Some(_)) => None,
    };
    if let Some(out) = out {
        let run = RunInfo {
            command,
            quick,
            hapticd: ctx.hapticd.clone(),
            seconds: started.elapsed().as_secs_f64(),
        };
        let text = report::render(&run, &ctx.facts, &sections);
        match std::fs::write(&out, text) {
            Ok(()) => progress(format!("wrote {}", out.display())),
            Err(e) => {
                eprintln!("cannot write {}: {e}", out.display());
                return ExitCode::FAILURE;
            }
        }
    }
    let missed = sections
        .iter()
        .flat_map(|s| &s.rows)
        .filter(|r| matches!(r.verdict, report::Verdict::Missed(_)))
        .count();
    progress(format!(
        "done in {:.0} s: {missed} goals missed",
        started.elapsed().as_secs_f64()
    ));
    ExitCode::SUCCESS
}
