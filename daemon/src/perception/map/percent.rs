//! A cell's log-odds as the percentage of occupancy that `<prefix>/map` carries,
//! `round(100 / (1 + e^−l))`, from a table rather than an `exp` and a `round` a cell.
//!
//! The export turns every known cell of the window into a percentage five times a
//! second, and the `exp` and the `round` (a libm call on the baseline x86-64 target)
//! were an eighth of the perception thread's time in `hapticd run` (12 % of the samples
//! of `perf record -t` of it, with the export's own loop). The percentage is a step function of the log-odds with 101 steps, and no step
//! is narrower than 0.04 in log-odds (where p(1 − p) is largest, at p = ½: a step of
//! 0.01 in p is 0.01 / ¼ in l). So the log-odds in [−[`SPAN`], [`SPAN`]] are cut into
//! buckets of 1/[`PER_UNIT`] (narrower than any step): each holds at most one step,
//! and the table keeps each bucket's percentage at its start and the first value of the
//! bucket where the next one begins, found once by bisection over the `f32` values
//! with the very formula. The table answers exactly what the formula answers
//! (`the_table_is_the_formula`); outside the buckets, and for a NaN, the formula
//! answers itself.

/// Half the span of log-odds the table covers; beyond it the percentage is 0 or 100
/// (100 / (1 + e^8) is 0.03).
pub const SPAN: f32 = 8.0;

/// Buckets per unit of log-odds.
pub const PER_UNIT: f32 = 64.0;

/// `round(100 / (1 + e^−l))` in [0, 100]: what the table answers.
pub fn formula(l: f32) -> i8 {
    (100.0 / (1.0 + (-l).exp())).round().clamp(0.0, 100.0) as i8
}

/// The first value of bucket `i`: exact in `f32` (a multiple of 1/64 near 0).
fn start(i: usize) -> f32 {
    -SPAN + i as f32 / PER_UNIT
}

/// The table (see the module); bucket `i` starts at [`start`]`(i)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Percent {
    /// The percentage at each bucket's start.
    base: Vec<i8>,
    /// The first value of each bucket with one more, or infinity where the bucket has
    /// no step.
    step: Vec<f32>,
}

/// The `f32` values in the order of their bits as integers: `key(a) < key(b)` iff
/// `a < b` (for finite `a`, `b`, with −0 before +0).
fn key(x: f32) -> i64 {
    let b = x.to_bits();
    if b & 0x8000_0000 != 0 {
        -i64::from(b & 0x7fff_ffff) - 1
    } else {
        i64::from(b)
    }
}

/// The inverse of [`key`].
fn value(k: i64) -> f32 {
    if k < 0 {
        f32::from_bits(((-(k + 1)) as u32) | 0x8000_0000)
    } else {
        f32::from_bits(k as u32)
    }
}

impl Percent {
    /// The table (1,024 buckets; built once per map).
    pub fn new() -> Self {
        let n = (2.0 * SPAN * PER_UNIT) as usize;
        let mut table = Self {
            base: Vec::with_capacity(n),
            step: Vec::with_capacity(n),
        };
        for i in 0..n {
            let (from, to) = (start(i), start(i + 1));
            let base = formula(from);
            // The last value of the bucket: one step at most, since no step is
            // narrower than a bucket.
            let last = key(to) - 1;
            let step = if formula(value(last)) == base {
                f32::INFINITY
            } else {
                // The first value with more: formula(lo) == base < formula(hi).
                let (mut lo, mut hi) = (key(from), last);
                while hi - lo > 1 {
                    let mid = lo + (hi - lo) / 2;
                    if formula(value(mid)) == base {
                        lo = mid;
                    } else {
                        hi = mid;
                    }
                }
                value(hi)
            };
            table.base.push(base);
            table.step.push(step);
        }
        table
    }

    /// `formula(l)`.
    #[inline]
    pub fn of(&self, l: f32) -> i8 {
        if !(-SPAN..SPAN).contains(&l) {
            return formula(l);
        }
        let last = self.base.len() - 1;
        // The bucket from the arithmetic, then set right where it rounded across an edge.
        let mut i = (((l + SPAN) * PER_UNIT) as usize).min(last);
        if l < start(i) {
            i -= 1;
        } else if i < last && l >= start(i + 1) {
            i += 1;
        }
        self.base[i] + i8::from(l >= self.step[i])
    }
}

impl Default for Percent {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_is_the_formula() {
        let t = Percent::new();
        let check = |l: f32| assert_eq!(t.of(l), formula(l), "l = {l:e} ({:#x})", l.to_bits());
        // Every value within 3,000 of each bucket's start and of each step, where a
        // rounding or an off-by-one would show.
        for (i, &step) in t.step.iter().enumerate() {
            for edge in [start(i), step].into_iter().filter(|e| e.is_finite()) {
                for d in -3_000..=3_000 {
                    check(value(key(edge) + d));
                }
            }
        }
        // A spread over the whole span and beyond.
        let mut x = 0x9e37_79b9_7f4a_7c15u64;
        for _ in 0..1_000_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            check((x >> 11) as f32 / (1u64 << 53) as f32 * 24.0 - 12.0);
        }
        for l in [
            0.0,
            -0.0,
            SPAN,
            -SPAN,
            f32::MAX,
            f32::MIN,
            f32::INFINITY,
            f32::NEG_INFINITY,
        ] {
            check(l);
        }
        assert_eq!(t.of(f32::NAN), formula(f32::NAN));
    }

    #[test]
    fn every_step_of_the_percentage_is_in_the_table() {
        let t = Percent::new();
        let steps = t.step.iter().filter(|s| s.is_finite()).count();
        // 0 at −8 and 100 at 8: a hundred steps in between.
        assert_eq!((formula(-SPAN), formula(SPAN)), (0, 100));
        assert_eq!(steps, 100);
    }

    #[test]
    fn the_bit_order_is_the_order_of_values() {
        let values = [-3.5f32, -1e-30, -0.0, 0.0, 1e-30, 0.5, 7.99];
        for w in values.windows(2) {
            assert!(key(w[0]) < key(w[1]), "{} {}", w[0], w[1]);
        }
        for v in values {
            assert_eq!(value(key(v)).to_bits(), v.to_bits());
        }
    }
}
