//! The five latency histograms of SPEC §10, in nanoseconds, allocated up front.
//!
//! A [`HistogramSet`] never allocates after construction: auto-resize is off, and a
//! value above [`HIGHEST_NS`] is recorded as `HIGHEST_NS` and counted as clamped.

use std::fmt;

use hdrhistogram::Histogram;

use crate::time::NS_PER_S;

/// Lowest value a histogram tells apart from 0 (ns).
pub const LOWEST_NS: u64 = 1;
/// Highest value a histogram holds (ns); larger values are clamped to it and counted.
pub const HIGHEST_NS: u64 = 60 * NS_PER_S;
/// Significant decimal digits kept at every magnitude.
pub const SIGNIFICANT_DIGITS: u8 = 3;

/// What a histogram measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Metric {
    /// Tick wake-up jitter: actual minus scheduled wake-up.
    TickJitter,
    /// Work done in one tick, from wake-up to the published sample.
    TickWork,
    /// From a range frame's stamp to the first force sample that used it.
    FrameToForce,
    /// Processing of one range frame, from its arrival to the first snapshot handed to
    /// the loop that holds it (with the map, its echoes, before its free sweeps).
    FrameProcessing,
    /// Interval between two serial range frames.
    SerialInterval,
}

impl Metric {
    /// How many metrics there are.
    pub const COUNT: usize = 5;
    /// Every metric, in report order ([`Metric::index`] order).
    pub const ALL: [Metric; Metric::COUNT] = [
        Metric::TickJitter,
        Metric::TickWork,
        Metric::FrameToForce,
        Metric::FrameProcessing,
        Metric::SerialInterval,
    ];
    /// The metrics the 1 kHz loop records (through a
    /// [`LoopRecorder`](super::exchange::LoopRecorder)).
    pub const LOOP: [Metric; 3] = [Metric::TickJitter, Metric::TickWork, Metric::FrameToForce];
    /// The metrics the ingest and perception threads record (through a
    /// [`SharedRecorder`](super::shared::SharedRecorder)).
    pub const SHARED: [Metric; 2] = [Metric::FrameProcessing, Metric::SerialInterval];

    /// Position in [`Metric::ALL`], and in every per-metric array.
    #[inline]
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The snake_case name used in reports and as the interval-log tag.
    pub const fn name(self) -> &'static str {
        match self {
            Metric::TickJitter => "tick_jitter",
            Metric::TickWork => "tick_work",
            Metric::FrameToForce => "frame_to_force",
            Metric::FrameProcessing => "frame_processing",
            Metric::SerialInterval => "serial_interval",
        }
    }
}

impl fmt::Display for Metric {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// One metric's histogram and how many of its values were clamped.
#[derive(Debug, Clone)]
struct Track {
    hist: Histogram<u64>,
    clamped: u64,
}

impl Track {
    fn new() -> Self {
        // The bounds are constants that satisfy every precondition of
        // `new_with_bounds`, so this cannot fail whatever the input.
        let mut hist = Histogram::new_with_bounds(LOWEST_NS, HIGHEST_NS, SIGNIFICANT_DIGITS)
            .expect("constant histogram bounds are valid");
        hist.auto(false);
        Self { hist, clamped: 0 }
    }
}

/// One histogram per metric it holds, all allocated by [`HistogramSet::new`].
///
/// A set may hold only some metrics (the loop's set holds [`Metric::LOOP`]), so that
/// no thread carries memory for histograms it never records. Recording a metric the
/// set does not hold is counted in [`HistogramSet::unheld`], never lost silently.
#[derive(Debug, Clone)]
pub struct HistogramSet {
    tracks: [Option<Track>; Metric::COUNT],
    unheld: u64,
}

impl HistogramSet {
    /// A set holding `metrics`, every histogram allocated now (about 220 KiB each).
    pub fn new(metrics: &[Metric]) -> Self {
        let mut tracks: [Option<Track>; Metric::COUNT] = Default::default();
        for m in metrics {
            tracks[m.index()] = Some(Track::new());
        }
        Self { tracks, unheld: 0 }
    }

    /// A set holding every metric.
    pub fn all() -> Self {
        Self::new(&Metric::ALL)
    }

    /// Whether this set holds a histogram for `metric`.
    pub fn holds(&self, metric: Metric) -> bool {
        self.tracks[metric.index()].is_some()
    }

    /// Records one value (ns). Never allocates; a value above [`HIGHEST_NS`] is
    /// recorded as `HIGHEST_NS` and counted as clamped.
    #[inline]
    pub fn record(&mut self, metric: Metric, ns: u64) {
        match &mut self.tracks[metric.index()] {
            Some(track) => {
                let value = if ns > HIGHEST_NS {
                    track.clamped += 1;
                    HIGHEST_NS
                } else {
                    ns
                };
                track.hist.saturating_record(value);
            }
            None => self.unheld += 1,
        }
    }

    /// The histogram of `metric`, if this set holds it.
    pub fn get(&self, metric: Metric) -> Option<&Histogram<u64>> {
        self.tracks[metric.index()].as_ref().map(|t| &t.hist)
    }

    /// Values of `metric` recorded above [`HIGHEST_NS`] and clamped to it.
    pub fn clamped(&self, metric: Metric) -> u64 {
        self.tracks[metric.index()]
            .as_ref()
            .map_or(0, |t| t.clamped)
    }

    /// Values recorded for metrics this set does not hold, or that could not be
    /// merged into it; always 0 in a correctly wired daemon.
    pub fn unheld(&self) -> u64 {
        self.unheld
    }

    /// Values recorded in all histograms.
    pub fn total_count(&self) -> u64 {
        self.tracks.iter().flatten().map(|t| t.hist.len()).sum()
    }

    /// Empties every histogram and counter, keeping the allocation.
    pub fn reset(&mut self) {
        for track in self.tracks.iter_mut().flatten() {
            track.hist.reset();
            track.clamped = 0;
        }
        self.unheld = 0;
    }

    /// Adds everything `other` holds into this set. A metric this set does not hold
    /// is counted in [`HistogramSet::unheld`]. Does not allocate.
    pub fn merge_from(&mut self, other: &HistogramSet) {
        self.unheld += other.unheld;
        for (mine, theirs) in self.tracks.iter_mut().zip(&other.tracks) {
            let Some(theirs) = theirs else { continue };
            match mine {
                Some(mine) => {
                    mine.clamped += theirs.clamped;
                    // Same bounds on both sides, so this cannot fail; count it if it did.
                    if mine.hist.add(&theirs.hist).is_err() {
                        self.unheld += theirs.hist.len();
                    }
                }
                None => self.unheld += theirs.hist.len(),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(actual: u64, expected: u64) -> bool {
        // 3 significant digits: a value is reported within 1/1000 of itself.
        (actual as f64 - expected as f64).abs() <= expected as f64 * 1e-3
    }

    #[test]
    fn names_are_distinct_snake_case_tags() {
        for (i, m) in Metric::ALL.iter().enumerate() {
            assert_eq!(m.index(), i);
            assert!(m.name().chars().all(|c| c.is_ascii_lowercase() || c == '_'));
            assert_eq!(m.to_string(), m.name());
        }
        let mut names: Vec<_> = Metric::ALL.iter().map(|m| m.name()).collect();
        names.dedup();
        assert_eq!(names.len(), Metric::COUNT);
        assert_eq!(Metric::TickJitter.name(), "tick_jitter");
    }

    #[test]
    fn loop_and_shared_split_all_metrics() {
        let mut both: Vec<_> = Metric::LOOP
            .iter()
            .chain(&Metric::SHARED)
            .copied()
            .collect();
        both.sort();
        assert_eq!(both, Metric::ALL);
    }

    #[test]
    fn percentiles_of_known_data() {
        let mut set = HistogramSet::all();
        // 1 µs ..= 10 ms in 1 µs steps: p50 = 5 ms, p99 = 9.9 ms, p99.9 = 9.99 ms.
        for us in 1..=10_000u64 {
            set.record(Metric::TickWork, us * 1_000);
        }
        let h = set.get(Metric::TickWork).expect("held");
        assert_eq!(h.len(), 10_000);
        assert!(close(h.value_at_quantile(0.5), 5_000_000));
        assert!(close(h.value_at_quantile(0.99), 9_900_000));
        assert!(close(h.value_at_quantile(0.999), 9_990_000));
        assert!(close(h.max(), 10_000_000));
        assert_eq!(set.total_count(), 10_000);
        assert_eq!(set.clamped(Metric::TickWork), 0);
    }

    #[test]
    fn values_above_the_top_are_clamped_and_counted() {
        let mut set = HistogramSet::new(&Metric::LOOP);
        set.record(Metric::TickJitter, 1_000);
        set.record(Metric::TickJitter, HIGHEST_NS);
        set.record(Metric::TickJitter, HIGHEST_NS + 1);
        set.record(Metric::TickJitter, u64::MAX);
        let h = set.get(Metric::TickJitter).expect("held");
        assert_eq!(h.len(), 4, "nothing is dropped");
        assert_eq!(set.clamped(Metric::TickJitter), 2);
        assert!(close(h.max(), HIGHEST_NS));
        assert!(h.max() < u64::MAX / 2);
        assert_eq!(set.clamped(Metric::TickWork), 0);
    }

    #[test]
    fn zero_is_recorded() {
        let mut set = HistogramSet::new(&[Metric::TickJitter]);
        set.record(Metric::TickJitter, 0);
        assert_eq!(set.get(Metric::TickJitter).map(|h| h.len()), Some(1));
    }

    #[test]
    fn unheld_metrics_are_counted_not_lost() {
        let mut set = HistogramSet::new(&Metric::LOOP);
        assert!(!set.holds(Metric::SerialInterval));
        assert!(set.get(Metric::SerialInterval).is_none());
        set.record(Metric::SerialInterval, 5);
        assert_eq!(set.unheld(), 1);
        assert_eq!(set.total_count(), 0);
    }

    #[test]
    fn merge_adds_counts_and_clamps_and_reset_empties() {
        let mut a = HistogramSet::new(&Metric::LOOP);
        let mut b = HistogramSet::new(&Metric::SHARED);
        a.record(Metric::TickWork, 2_000);
        a.record(Metric::TickWork, u64::MAX);
        b.record(Metric::SerialInterval, 49_000_000);
        let mut all = HistogramSet::all();
        all.merge_from(&a);
        all.merge_from(&b);
        all.merge_from(&a);
        assert_eq!(all.get(Metric::TickWork).map(|h| h.len()), Some(4));
        assert_eq!(all.clamped(Metric::TickWork), 2);
        assert_eq!(all.get(Metric::SerialInterval).map(|h| h.len()), Some(1));
        assert_eq!(all.unheld(), 0);

        let mut only_loop = HistogramSet::new(&Metric::LOOP);
        only_loop.merge_from(&b);
        assert_eq!(only_loop.unheld(), 1);

        all.reset();
        assert_eq!(all.total_count(), 0);
        assert_eq!(all.clamped(Metric::TickWork), 0);
        assert_eq!(all.get(Metric::TickWork).map(|h| h.max()), Some(0));
    }
}
