//! `hapticd/stats`: the daemon's loop statistics, once per `report_every` (SPEC §10).

use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// Percentiles of one latency histogram over the last interval (ns).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("hapticd::Percentiles")]
pub struct Percentiles {
    /// Values recorded in the interval.
    pub count: u64,
    /// Median (ns).
    pub p50_ns: u64,
    /// 99th percentile (ns).
    pub p99_ns: u64,
    /// 99.9th percentile (ns).
    pub p999_ns: u64,
    /// Largest value (ns).
    pub max_ns: u64,
}

/// The histograms, in the order of [`LoopStats::histograms`].
pub const HISTOGRAM_NAMES: [&str; 5] = [
    "tick_jitter",
    "tick_work",
    "frame_to_force",
    "frame_processing",
    "serial_interval",
];

/// `rt` bit: SCHED_FIFO was granted to the haptic loop.
pub const RT_FIFO: u8 = 1 << 0;
/// `rt` bit: `mlockall` succeeded.
pub const RT_MLOCK: u8 = 1 << 1;
/// `rt` bit: the loop is pinned to a CPU.
pub const RT_PINNED: u8 = 1 << 2;

/// Counters since start and the last interval's histograms.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("hapticd::LoopStats")]
pub struct LoopStats {
    /// When the statistics were taken (CLOCK_MONOTONIC ns).
    pub stamp_ns: u64,
    /// Haptic loop ticks since start.
    pub ticks: u64,
    /// Periods missed and skipped.
    pub missed_ticks: u64,
    /// Range frames accepted.
    pub frames_accepted: u64,
    /// Range frames rejected, all kinds.
    pub frames_rejected: u64,
    /// Rejected by CRC.
    pub rejected_crc: u64,
    /// Rejected by length (or overlong).
    pub rejected_length: u64,
    /// Rejected by protocol version.
    pub rejected_version: u64,
    /// Rejected by COBS encoding.
    pub rejected_cobs: u64,
    /// Serial reconnects.
    pub reconnects: u64,
    /// Stale events.
    pub stale_events: u64,
    /// Range frames dropped because the perception's queue was full.
    pub frames_dropped: u64,
    /// Twists refused as not finite or beyond `source.twist_limit` × v_max.
    pub twists_refused: u64,
    /// Commands (the operator's intent on `<prefix>/command`) refused likewise.
    pub commands_refused: u64,
    /// Tick jitter, tick work, frame to force, frame processing, serial interval.
    pub histograms: [Percentiles; 5],
    /// [`RT_FIFO`], [`RT_MLOCK`] and [`RT_PINNED`] bits.
    pub rt: u8,
    /// 1 while the serial link is up.
    pub serial_up: u8,
    /// Padding, always 0.
    pub reserved: [u8; 6],
    /// On the operator's station (`remote.role = "operator"`): the robot's clock minus
    /// this one (ns), as the link's clock filter estimates it from the exchange of
    /// least round trip; 0 elsewhere, and before the first exchange.
    pub link_offset_ns: i64,
    /// The round trip of that exchange (ns); 0 where there is no link clock.
    pub link_rtt_ns: u64,
}
