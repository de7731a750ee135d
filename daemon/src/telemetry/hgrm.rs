//! The HdrHistogram interval log (`--hgrm`): one tagged, deflate-compressed V2
//! histogram per metric per report interval, in the format that HdrHistogram's
//! `HistogramLogProcessor` and hdrhistogram-rs's `IntervalLogIterator` read.
//!
//! Values are in ns. Interval timestamps are seconds since the log's `BaseTime`, the
//! wall-clock moment the log was created. Every interval is flushed as it is written,
//! so a killed daemon leaves a readable log.

use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;
use std::time::{Duration, SystemTime};

use hdrhistogram::serialization::V2DeflateSerializer;
use hdrhistogram::serialization::interval_log::{
    IntervalLogWriterBuilder, IntervalLogWriterError, Tag,
};

use super::histograms::{HistogramSet, Metric};
use crate::time::monotonic_ns;

/// The column legend the Java `HistogramLogWriter` writes after its headers.
const LEGEND: &str =
    "\"StartTimestamp\",\"Interval_Length\",\"Interval_Max\",\"Interval_Compressed_Histogram\"\n";

/// An open interval log.
pub struct HgrmLog<W: Write = BufWriter<File>> {
    out: W,
    serializer: V2DeflateSerializer,
    /// The `CLOCK_MONOTONIC` time (ns) of the log's BaseTime.
    base_ns: u64,
}

impl HgrmLog<BufWriter<File>> {
    /// Creates (or truncates) the log at `path` and writes its headers, with the
    /// BaseTime and StartTime set to now.
    pub fn create(path: impl AsRef<Path>) -> io::Result<Self> {
        let file = File::create(path)?;
        Self::new(BufWriter::new(file), monotonic_ns(), SystemTime::now())
    }
}

impl<W: Write> HgrmLog<W> {
    /// Writes the headers to `out`: comments, the format version, StartTime and
    /// BaseTime (both `base_time`, which is the same moment as `base_ns` on
    /// `CLOCK_MONOTONIC`) and the legend.
    pub fn new(mut out: W, base_ns: u64, base_time: SystemTime) -> io::Result<Self> {
        let mut serializer = V2DeflateSerializer::new();
        IntervalLogWriterBuilder::new()
            .add_comment("hapticd telemetry: values in ns, one tag per histogram")
            .add_comment("[Histogram log format version 1.3]")
            .with_start_time(base_time)
            .with_base_time(base_time)
            .begin_log_with(&mut out, &mut serializer)?;
        out.write_all(LEGEND.as_bytes())?;
        out.flush()?;
        Ok(Self {
            out,
            serializer,
            base_ns,
        })
    }

    /// Writes one interval: a histogram tagged with its metric's name for every
    /// metric `set` holds (empty ones included), from `start_ns` to `end_ns`
    /// (`CLOCK_MONOTONIC`); then flushes.
    pub fn write_interval(
        &mut self,
        start_ns: u64,
        end_ns: u64,
        set: &HistogramSet,
    ) -> io::Result<()> {
        let start = Duration::from_nanos(start_ns.saturating_sub(self.base_ns));
        let length = Duration::from_nanos(end_ns.saturating_sub(start_ns));
        // A builder with no headers writes nothing; it only lends its writer.
        let mut log =
            IntervalLogWriterBuilder::new().begin_log_with(&mut self.out, &mut self.serializer)?;
        for metric in Metric::ALL {
            let Some(hist) = set.get(metric) else {
                continue;
            };
            log.write_histogram(hist, start, length, Tag::new(metric.name()))
                .map_err(|e| match e {
                    IntervalLogWriterError::IoError(e) => e,
                    IntervalLogWriterError::SerializeError(e) => {
                        io::Error::other(format!("{metric} histogram: {e}"))
                    }
                })?;
        }
        self.out.flush()
    }

    /// The underlying writer.
    pub fn into_inner(self) -> W {
        self.out
    }
}

impl<W: Write> std::fmt::Debug for HgrmLog<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HgrmLog")
            .field("base_ns", &self.base_ns)
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hdrhistogram::Histogram;
    use hdrhistogram::serialization::Deserializer;
    use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};

    fn base64_decode(s: &str) -> Vec<u8> {
        use base64::Engine as _;
        base64::engine::general_purpose::STANDARD
            .decode(s)
            .expect("the log's histograms are base64")
    }

    struct Parsed {
        start_time: Option<Duration>,
        base_time: Option<Duration>,
        /// (tag, start s, length s, max column, histogram)
        intervals: Vec<(String, f64, f64, f64, Histogram<u64>)>,
    }

    fn parse(bytes: &[u8]) -> Parsed {
        let mut p = Parsed {
            start_time: None,
            base_time: None,
            intervals: Vec::new(),
        };
        for entry in IntervalLogIterator::new(bytes) {
            match entry.expect("the log parses") {
                LogEntry::StartTime(t) => p.start_time = Some(t),
                LogEntry::BaseTime(t) => p.base_time = Some(t),
                LogEntry::Interval(i) => {
                    let raw = base64_decode(i.encoded_histogram());
                    let hist: Histogram<u64> = Deserializer::new()
                        .deserialize(&mut raw.as_slice())
                        .expect("the histogram decodes");
                    p.intervals.push((
                        i.tag()
                            .expect("every interval is tagged")
                            .as_str()
                            .to_owned(),
                        i.start_timestamp().as_secs_f64(),
                        i.duration().as_secs_f64(),
                        i.max(),
                        hist,
                    ));
                }
            }
        }
        p
    }

    fn temp_path(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("hapticd-{}-{name}.hlog", std::process::id()))
    }

    #[test]
    fn a_written_log_is_read_back_by_the_interval_log_reader() {
        let path = temp_path("read-back");
        let base_ns = monotonic_ns();
        let mut first = HistogramSet::all();
        for us in 1..=1_000u64 {
            first.record(Metric::TickJitter, us * 1_000);
        }
        first.record(Metric::SerialInterval, 49_000_000);
        first.record(Metric::SerialInterval, 51_000_000);
        let mut second = HistogramSet::all();
        second.record(Metric::TickWork, 7_777);
        second.record(Metric::FrameToForce, u64::MAX);

        {
            // The log's base is the test's own clock reading, so the interval times
            // are exact however loaded the machine is.
            let file = BufWriter::new(File::create(&path).expect("create"));
            let mut log = HgrmLog::new(file, base_ns, SystemTime::now()).expect("headers");
            log.write_interval(base_ns, base_ns + 1_000_000_000, &first)
                .expect("write");
            log.write_interval(base_ns + 1_000_000_000, base_ns + 2_500_000_000, &second)
                .expect("write");
            // Dropped without an explicit close: the flushes must be enough.
            std::mem::forget(log);
        }
        let bytes = std::fs::read(&path).expect("read back");
        let _ = std::fs::remove_file(&path);
        let text = String::from_utf8_lossy(&bytes);
        assert!(
            text.contains("#[Histogram log format version 1.3]"),
            "{text}"
        );
        assert!(text.contains("\"StartTimestamp\""), "{text}");

        let p = parse(&bytes);
        assert!(p.start_time.is_some() && p.start_time == p.base_time);
        assert_eq!(p.intervals.len(), 2 * Metric::COUNT);

        let tags: Vec<&str> = p.intervals.iter().map(|i| i.0.as_str()).collect();
        let names: Vec<&str> = Metric::ALL.iter().map(|m| m.name()).collect();
        assert_eq!(tags[..Metric::COUNT], names[..]);
        assert_eq!(tags[Metric::COUNT..], names[..]);

        for (k, (tag, start, length, max, hist)) in p.intervals.iter().enumerate() {
            let (set, t0, len) = if k < Metric::COUNT {
                (&first, 0.0, 1.0)
            } else {
                (&second, 1.0, 1.5)
            };
            let metric = Metric::ALL[k % Metric::COUNT];
            assert_eq!(tag, metric.name());
            let want = set.get(metric).expect("held");
            assert!((start - t0).abs() < 0.002, "{tag} start {start}");
            assert!((length - len).abs() < 0.002, "{tag} length {length}");
            assert_eq!(hist.len(), want.len(), "{tag} count");
            assert_eq!(hist.max(), want.max(), "{tag} max");
            assert!(
                (max - want.max() as f64).abs() < 1.0,
                "{tag} max column {max}"
            );
            assert_eq!(hist.value_at_quantile(0.5), want.value_at_quantile(0.5));
        }
        let jitter = &p.intervals[Metric::TickJitter.index()].4;
        assert_eq!(jitter.len(), 1_000);
        assert!(jitter.max().abs_diff(1_000_000) <= 1_000);
        let clamped = &p.intervals[Metric::COUNT + Metric::FrameToForce.index()].4;
        assert_eq!(clamped.len(), 1);
        assert!(clamped.max() >= 60_000_000_000);
    }

    #[test]
    fn only_held_metrics_are_written() {
        let mut set = HistogramSet::new(&Metric::SHARED);
        set.record(Metric::FrameProcessing, 3_000);
        let mut log = HgrmLog::new(Vec::new(), 0, SystemTime::now()).expect("headers");
        log.write_interval(5, 10, &set).expect("write");
        let p = parse(&log.into_inner());
        let tags: Vec<&str> = p.intervals.iter().map(|i| i.0.as_str()).collect();
        assert_eq!(tags, ["frame_processing", "serial_interval"]);
        assert_eq!(p.intervals[0].4.len(), 1);
        assert_eq!(p.intervals[1].4.len(), 0);
    }

    #[test]
    fn an_unwritable_path_is_an_error() {
        let err = HgrmLog::create("/nonexistent-dir/for/sure/x.hlog").expect_err("no such dir");
        assert_eq!(err.kind(), io::ErrorKind::NotFound);
    }
}
