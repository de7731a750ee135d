//! The hapticd benchmarks: every figure of SPEC §14 measured side by side with a
//! reference run in the same invocation, and the failure rows of SPEC §13 exercised
//! under load. `src/main.rs` is the runner (`hapticd-bench all` writes
//! `BENCHMARKS.md`); each benchmark is one module here, so the CI test
//! (`tests/bench_short.rs`) can call the soak and the fuzz directly.
//!
//! The plumbing, in the order of the data's way:
//! - [`scene`]: a pseudo-terminal, a configuration with its own iceoryx2 prefix and
//!   domain, `hapticd run` and `hapticd listen` as child processes;
//! - [`source`]: what feeds the daemon (today frames written to the pseudo-terminal
//!   and a twist publisher; the simulator later);
//! - [`stats`], [`hgrm`], [`procfs`]: histograms, the daemon's interval log, `/proc`;
//! - [`trace`]: the kernel's tracefs account of each late wake-up, for the jitter's
//!   stall attribution, and [`harness`]: the benchmark's own threads pinned off the
//!   measured CPU;
//! - [`report`], [`machine`]: the rows and the machine facts of `BENCHMARKS.md`.
//!
//! The benchmarks: [`jitter`], [`latency`], [`processing`], [`shm_udp`], [`cost`],
//! [`soak`], [`fuzz`], [`remote`] (robot and operator over Zenoh); [`child`] holds the modes in which the runner runs itself as
//! a publisher or subscriber process.

#![warn(missing_docs)]

pub mod child;
pub mod cost;
pub mod fuzz;
pub mod harness;
pub mod hgrm;
pub mod interrupts;
pub mod jitter;
pub mod latency;
pub mod machine;
pub mod processing;
pub mod procfs;
pub mod remote;
pub mod report;
pub mod scene;
pub mod shm_udp;
pub mod soak;
pub mod source;
pub mod stats;
pub mod trace;

use hapticd::perception::reading::Reading;
use std::path::PathBuf;

/// What every benchmark of one invocation shares.
#[derive(Debug)]
pub struct Ctx {
    /// The `hapticd` binary under test.
    pub hapticd: PathBuf,
    /// The runner itself, started again as a child process.
    pub self_exe: PathBuf,
    /// Short durations.
    pub quick: bool,
    /// What the daemons said about their real-time grants.
    pub facts: report::Facts,
}

/// A full ring of twelve readings as the platform sees a cluttered room: a wall ahead
/// and to the left, a post to the front right, open space behind, one sensor seeing
/// nothing (beyond max range).
pub fn cluttered_frame() -> [Reading; 12] {
    std::array::from_fn(|i| {
        Reading::new(
            i as u8 + 1,
            CLUTTERED_RANGES_M[i],
            2_000_000_000 + 1_000_000 * i as u64,
        )
    })
}

/// What the trim's memory holds behind [`cluttered_frame`] when the platform has driven
/// straight at 0.5 m/s: each sensor's earlier readings (as many as the store keeps,
/// spread over the default 1 s memory) of the same static scene, ranges as now, the
/// sensor further back.
pub fn cluttered_history() -> Vec<Reading> {
    use hapticd::perception::store::HISTORY;
    let spacing_s = 1.0 / HISTORY as f64;
    (1..=HISTORY)
        .flat_map(|k| {
            let back_s = spacing_s * k as f64;
            cluttered_frame().map(|r| Reading {
                carried: nalgebra::Isometry2::translation(-0.5 * back_s, 0.0),
                stamp_ns: (r.stamp_ns + 2_000_000_000).saturating_sub((back_s * 1e9) as u64),
                ..r
            })
        })
        .collect()
}

/// The ranges of [`cluttered_frame`], by sensor id − 1 (m).
pub const CLUTTERED_RANGES_M: [f64; 12] =
    [2.4, 3.1, 2.8, 1.9, 0.9, 1.2, 1.1, 1.6, 1.4, 0.8, 6.4, 2.2];

/// Progress on stderr, one line, prefixed so it stands out from child output.
pub fn progress(msg: impl std::fmt::Display) {
    eprintln!("[bench] {msg}");
}
