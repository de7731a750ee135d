//! Percentiles of latency histograms (ns), and their transport between processes as
//! base64 V2 HdrHistograms.

use anyhow::{Context, Result};
use base64::Engine as _;
use hdrhistogram::Histogram;
use hdrhistogram::serialization::{Deserializer, Serializer, V2Serializer};

/// A histogram for values from 1 ns to 60 s, three significant digits.
pub fn histogram() -> Histogram<u64> {
    // The bounds are constants that HdrHistogram accepts.
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

/// Records `v` (ns), clamped into the histogram's range.
pub fn record(h: &mut Histogram<u64>, v: u64) {
    let _ = h.record(v.clamp(1, h.high()));
}

/// The percentiles this report uses (ns).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pcts {
    /// Values.
    pub count: u64,
    /// Median.
    pub p50: f64,
    /// 99th percentile.
    pub p99: f64,
    /// 99.9th percentile.
    pub p999: f64,
    /// Largest value.
    pub max: f64,
}

impl Pcts {
    /// The percentiles of `h`.
    pub fn of(h: &Histogram<u64>) -> Self {
        if h.is_empty() {
            return Self::default();
        }
        Self {
            count: h.len(),
            p50: h.value_at_quantile(0.5) as f64,
            p99: h.value_at_quantile(0.99) as f64,
            p999: h.value_at_quantile(0.999) as f64,
            max: h.max() as f64,
        }
    }

    /// `p50 / p99 / p99.9 / max` in µs, one decimal.
    pub fn us(&self) -> String {
        format!(
            "{:.1} / {:.1} / {:.1} / {:.1} µs",
            self.p50 / 1e3,
            self.p99 / 1e3,
            self.p999 / 1e3,
            self.max / 1e3
        )
    }
}

/// `a / b`, or NaN when `b` is 0.
pub fn ratio(a: f64, b: f64) -> f64 {
    if b > 0.0 { a / b } else { f64::NAN }
}

/// A histogram as one line of base64 (V2, uncompressed).
pub fn to_base64(h: &Histogram<u64>) -> String {
    let mut raw = Vec::new();
    // Serialising into a Vec cannot fail for a well-formed histogram.
    let _ = V2Serializer::new().serialize(h, &mut raw);
    base64::engine::general_purpose::STANDARD.encode(raw)
}

/// The histogram of [`to_base64`].
pub fn from_base64(s: &str) -> Result<Histogram<u64>> {
    let raw = base64::engine::general_purpose::STANDARD
        .decode(s.trim())
        .context("histogram is not base64")?;
    Deserializer::new()
        .deserialize(&mut raw.as_slice())
        .map_err(|e| anyhow::anyhow!("histogram does not decode: {e:?}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histograms_cross_as_base64() {
        let mut h = histogram();
        for v in 1..=1000 {
            record(&mut h, v * 1000);
        }
        let back = from_base64(&to_base64(&h)).unwrap();
        assert_eq!(back.len(), 1000);
        assert_eq!(Pcts::of(&back), Pcts::of(&h));
        assert!((Pcts::of(&h).p50 - 500_000.0).abs() < 1_000.0);
    }
}
