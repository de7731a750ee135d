//! Shared pieces of the library's integration tests.

#![allow(dead_code)]

/// A small, seeded, reproducible generator (the simulator's SplitMix64), so the
/// random cases are the same on every machine and every run.
pub struct Rng(hapticd::sim::rng::SplitMix64);

impl Rng {
    /// A generator from a seed.
    pub fn new(seed: u64) -> Self {
        Self(hapticd::sim::rng::SplitMix64::new(seed))
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.0.uniform()
    }

    /// +1 or −1 with equal odds.
    pub fn sign(&mut self) -> f64 {
        if self.0.next_u64() & 1 == 0 {
            1.0
        } else {
            -1.0
        }
    }

    /// One of `n` choices.
    pub fn pick(&mut self, n: u64) -> u64 {
        self.0.next_u64() % n
    }
}
