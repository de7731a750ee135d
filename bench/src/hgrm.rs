//! Reads the daemon's HdrHistogram interval log (`hapticd run --hgrm`) back: every
//! interval of one tag, merged into one histogram.

use anyhow::{Context, Result};
use base64::Engine as _;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::Deserializer;
use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
use std::path::Path;

/// Every interval tagged `tag` in the log at `path`, merged (ns).
pub fn merged(path: &Path, tag: &str) -> Result<Histogram<u64>> {
    let bytes = std::fs::read(path).with_context(|| format!("read {}", path.display()))?;
    let mut total = crate::stats::histogram();
    for entry in IntervalLogIterator::new(&bytes) {
        let entry = entry.map_err(|e| anyhow::anyhow!("{}: {e:?}", path.display()))?;
        let LogEntry::Interval(i) = entry else {
            continue;
        };
        if i.tag().map(|t| t.as_str()) != Some(tag) {
            continue;
        }
        let raw = base64::engine::general_purpose::STANDARD
            .decode(i.encoded_histogram())
            .context("interval histogram is not base64")?;
        let h: Histogram<u64> = Deserializer::new()
            .deserialize(&mut raw.as_slice())
            .map_err(|e| anyhow::anyhow!("interval histogram: {e:?}"))?;
        total
            .add(&h)
            .map_err(|e| anyhow::anyhow!("merge {tag}: {e:?}"))?;
    }
    Ok(total)
}
