//! Telemetry: the counters and latency histograms of a running daemon (SPEC §10).

pub mod counters;

pub use counters::Counters;
