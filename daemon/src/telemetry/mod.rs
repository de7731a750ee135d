//! Telemetry: the counters and latency histograms of a running daemon (SPEC §10).
//!
//! The 1 kHz loop records into a [`LoopRecorder`], the ingest and perception threads
//! into a shared [`SharedRecorder`]; a [`Reporter`] thread gathers both every
//! `report_every`, logs one line, yields a [`StatsSnapshot`] for `hapticd/stats`,
//! optionally writes an [`HgrmLog`], and prints a summary table at shutdown.

pub mod counters;
pub mod exchange;
pub mod heap_count;
pub mod hgrm;
pub mod histograms;
pub mod report;
pub mod shared;
pub mod snapshot;

pub use counters::Counters;
pub use exchange::{LoopRecorder, ReporterSide, exchange};
pub use hgrm::HgrmLog;
pub use histograms::{HistogramSet, Metric};
pub use report::{Report, Reporter};
pub use shared::SharedRecorder;
pub use snapshot::{CounterSnapshot, MetricStats, StatsSnapshot};
