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
    merged_trimmed(path, tag, 0)
}

/// The intervals tagged `tag` in the log at `path`, merged (ns), less the first `trim`
/// and the last `trim` of them: the daemon's start and stop, when only the time
/// between counts.
pub fn merged_trimmed(path: &Path, tag: &str, trim: usize) -> Result<Histogram<u64>> {
    let bytes = std::fs::read(path).with_context(|| format!("read {}", path.display()))?;
    let mut tagged = Vec::new();
    for entry in IntervalLogIterator::new(&bytes) {
        let entry = entry.map_err(|e| anyhow::anyhow!("{}: {e:?}", path.display()))?;
        let LogEntry::Interval(i) = entry else {
            continue;
        };
        if i.tag().map(|t| t.as_str()) != Some(tag) {
            continue;
        }
        tagged.push(i.encoded_histogram().to_owned());
    }
    let keep = tagged.len().saturating_sub(2 * trim);
    let mut total = crate::stats::histogram();
    for encoded in tagged.iter().skip(trim).take(keep) {
        let raw = base64::engine::general_purpose::STANDARD
            .decode(encoded)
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
