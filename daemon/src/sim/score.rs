//! A run scored against the truth (SPEC §11.2): on every tick the force delivered to
//! the operator is compared with the [oracle's](super::oracle), and the chatter of the
//! delivered force is measured.
//!
//! - **Phantom** ticks: delivered > oracle + [`MARGIN_N`].
//! - **Missed** ticks: delivered < oracle − [`MARGIN_N`] while the oracle's time to
//!   collision is under [`MISSED_TTC_S`].
//! - **Onsets**: the delivered force rising through [`ONSET_N`] after it has let go:
//!   fallen to [`RELEASE_N`] or below (at the start, it has). A Schmitt trigger, as any
//!   count of edges in a noisy signal is: a force that hovers at the onset level
//!   crosses it on every ripple of a few hundredths of a newton, and those are not
//!   onsets the hand feels; a force that lets go and comes back is one each time.
//! - **Approaches**: each stretch of positive oracle force is one approach; stretches
//!   less than [`GRACE_S`] apart are one. An onset counts for the approach in progress,
//!   for one that ended less than [`GRACE_S`] before or that begins less than
//!   [`GRACE_S`] after it (the sonar sees an obstacle a little earlier or later than
//!   the truth); any other onset is a stray onset, with no approach to answer.
//! - **Power above 5 Hz**: the mean square (N²) of the delivered force after a
//!   second-order Butterworth high-pass at [`HIGH_PASS_HZ`] (the bilinear-transform
//!   biquad of R. Bristow-Johnson's "Audio EQ Cookbook", Q = 1/√2) at the tick rate,
//!   from rest. A force that rises once and holds gives a little (its edges); a pulse
//!   train gives much more.
//! - **Mean force**, and whether the oracle's force was 0 on every tick of the run.

use super::oracle::Verdict;
use serde::Serialize;

/// How far the delivered force may be from the oracle's before the tick counts as
/// phantom or missed (N), SPEC §11.2.
pub const MARGIN_N: f64 = 1.0;
/// A missed force counts only while the oracle's time to collision is below this (s).
pub const MISSED_TTC_S: f64 = 2.0;
/// A force onset is the delivered force rising through this (N).
pub const ONSET_N: f64 = 0.5;
/// A force that has risen through [`ONSET_N`] has let go once it falls to this (N):
/// half the onset level.
pub const RELEASE_N: f64 = 0.5 * ONSET_N;
/// Onsets and approaches less than this apart belong together (s).
pub const GRACE_S: f64 = 0.5;
/// Corner frequency of the chatter measure's high-pass (Hz).
pub const HIGH_PASS_HZ: f64 = 5.0;

/// The score of one run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Score {
    /// Ticks scored.
    pub ticks: u64,
    /// Share of the ticks with phantom force (%).
    pub phantom_pct: f64,
    /// Share of the ticks with missed force (%).
    pub missed_pct: f64,
    /// Delivered force onsets per minute of the run.
    pub onsets_per_min: f64,
    /// Delivered force onsets in all.
    pub onsets: u32,
    /// The oracle's approaches.
    pub approaches: u32,
    /// Most delivered onsets in one approach.
    pub max_onsets_per_approach: u32,
    /// Onsets with no approach near them.
    pub stray_onsets: u32,
    /// Mean square of the delivered force above [`HIGH_PASS_HZ`] (N²).
    pub hf_power_n2: f64,
    /// Mean delivered force (N).
    pub mean_force_n: f64,
    /// Mean oracle force (N).
    pub oracle_mean_force_n: f64,
    /// The oracle's force was 0 on every tick of this run.
    pub oracle_silent: bool,
}

/// Second-order high-pass, direct form I.
#[derive(Debug, Clone, Copy, PartialEq)]
struct HighPass {
    b: [f64; 3],
    a: [f64; 2],
    x: [f64; 2],
    y: [f64; 2],
}

impl HighPass {
    /// Butterworth (Q = 1/√2) at `f0` Hz for a sample rate `fs` Hz (RBJ cookbook HPF).
    fn new(f0: f64, fs: f64) -> Self {
        let w0 = std::f64::consts::TAU * f0 / fs;
        let alpha = w0.sin() / (2.0 * std::f64::consts::FRAC_1_SQRT_2);
        let cos = w0.cos();
        let a0 = 1.0 + alpha;
        Self {
            b: [
                (1.0 + cos) / 2.0 / a0,
                -(1.0 + cos) / a0,
                (1.0 + cos) / 2.0 / a0,
            ],
            a: [-2.0 * cos / a0, (1.0 - alpha) / a0],
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }

    fn step(&mut self, x: f64) -> f64 {
        let y = self.b[0] * x + self.b[1] * self.x[0] + self.b[2] * self.x[1]
            - self.a[0] * self.y[0]
            - self.a[1] * self.y[1];
        self.x = [x, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }
}

/// Scores a run tick by tick.
#[derive(Debug, Clone)]
pub struct Scorer {
    period_s: f64,
    ticks: u64,
    phantom: u64,
    missed: u64,
    sum_force: f64,
    sum_oracle: f64,
    sum_hf2: f64,
    high_pass: HighPass,
    /// Whether the force has let go ([`RELEASE_N`]) since the last onset.
    armed: bool,
    onsets: u32,
    approaches: u32,
    in_approach: u32,
    max_per_approach: u32,
    stray: u32,
    /// Tick of the last positive oracle force.
    oracle_last: Option<u64>,
    /// Onsets waiting for an approach, and the tick of the first of them.
    pending: Option<(u32, u64)>,
    grace_ticks: u64,
}

impl Scorer {
    /// A scorer for ticks of `period_s` seconds.
    pub fn new(period_s: f64) -> Self {
        let period_s = if period_s.is_finite() && period_s > 0.0 {
            period_s
        } else {
            1e-3
        };
        Self {
            period_s,
            ticks: 0,
            phantom: 0,
            missed: 0,
            sum_force: 0.0,
            sum_oracle: 0.0,
            sum_hf2: 0.0,
            high_pass: HighPass::new(HIGH_PASS_HZ, 1.0 / period_s),
            armed: true,
            onsets: 0,
            approaches: 0,
            in_approach: 0,
            max_per_approach: 0,
            stray: 0,
            oracle_last: None,
            pending: None,
            grace_ticks: (GRACE_S / period_s).round() as u64,
        }
    }

    /// Takes one tick: the force delivered (N) and the oracle's verdict.
    pub fn tick(&mut self, delivered_n: f64, oracle: &Verdict) {
        let k = self.ticks;
        self.ticks += 1;
        let f = if delivered_n.is_finite() {
            delivered_n
        } else {
            0.0
        };
        let o = oracle.force_n;
        self.sum_force += f;
        self.sum_oracle += o;
        let hf = self.high_pass.step(f);
        self.sum_hf2 += hf * hf;
        if f > o + MARGIN_N {
            self.phantom += 1;
        }
        let soon = oracle.threat.is_some_and(|t| t.ttc_s < MISSED_TTC_S);
        if f < o - MARGIN_N && soon {
            self.missed += 1;
        }
        // Approaches: a positive oracle force opens one unless one was open within
        // the grace.
        let open_before = self
            .oracle_last
            .is_some_and(|last| k.saturating_sub(last) <= self.grace_ticks);
        if o > 0.0 {
            if !open_before {
                self.close_approach();
                self.approaches += 1;
                self.in_approach = 0;
                if let Some((n, first)) = self.pending.take() {
                    if k.saturating_sub(first) <= self.grace_ticks {
                        self.in_approach += n;
                    } else {
                        self.stray += n;
                    }
                }
            }
            self.oracle_last = Some(k);
        }
        if let Some((n, first)) = self.pending
            && k.saturating_sub(first) > self.grace_ticks
        {
            self.stray += n;
            self.pending = None;
        }
        if f <= RELEASE_N {
            self.armed = true;
        }
        if self.armed && f > ONSET_N {
            self.armed = false;
            self.onsets += 1;
            let open = self
                .oracle_last
                .is_some_and(|last| k.saturating_sub(last) <= self.grace_ticks);
            if open {
                self.in_approach += 1;
            } else {
                self.pending = Some(self.pending.map_or((1, k), |(n, first)| (n + 1, first)));
            }
        }
    }

    fn close_approach(&mut self) {
        self.max_per_approach = self.max_per_approach.max(self.in_approach);
    }

    /// The score so far.
    pub fn score(&self) -> Score {
        let n = self.ticks.max(1) as f64;
        let minutes = self.ticks as f64 * self.period_s / 60.0;
        let stray = self.stray + self.pending.map_or(0, |(n, _)| n);
        Score {
            ticks: self.ticks,
            phantom_pct: 100.0 * self.phantom as f64 / n,
            missed_pct: 100.0 * self.missed as f64 / n,
            onsets_per_min: if minutes > 0.0 {
                f64::from(self.onsets) / minutes
            } else {
                0.0
            },
            onsets: self.onsets,
            approaches: self.approaches,
            max_onsets_per_approach: self.max_per_approach.max(if self.approaches > 0 {
                self.in_approach
            } else {
                0
            }),
            stray_onsets: stray,
            hf_power_n2: self.sum_hf2 / n,
            mean_force_n: self.sum_force / n,
            oracle_mean_force_n: self.sum_oracle / n,
            oracle_silent: self.sum_oracle == 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::threat::Threat;
    use nalgebra::{Point2, Vector2};

    fn verdict(force_n: f64, ttc_s: f64) -> Verdict {
        Verdict {
            threat: (force_n > 0.0).then_some(Threat {
                path_length_m: 1.0,
                ttc_s,
                approach_speed_mps: 0.5,
                contact: Point2::origin(),
                direction: Vector2::x(),
                point: Point2::origin(),
                sensor: 0,
                stamp_ns: 0,
                in_contact: false,
                held: false,
                presence: 1.0,
            }),
            force_n,
        }
    }

    #[test]
    fn phantom_and_missed_are_shares_of_the_ticks() {
        let mut s = Scorer::new(1e-3);
        for k in 0..1000 {
            let (delivered, oracle) = match k {
                0..100 => (2.0, verdict(0.0, 0.0)),   // phantom
                100..150 => (0.0, verdict(3.0, 1.0)), // missed, ttc 1 s
                150..200 => (0.0, verdict(3.0, 3.0)), // below, but ttc 3 s: not missed
                200..300 => (3.5, verdict(3.0, 1.0)), // within 1 N
                _ => (0.0, verdict(0.0, 0.0)),
            };
            s.tick(delivered, &oracle);
        }
        let score = s.score();
        assert_eq!(score.ticks, 1000);
        assert!((score.phantom_pct - 10.0).abs() < 1e-12);
        assert!((score.missed_pct - 5.0).abs() < 1e-12);
        assert!(!score.oracle_silent);
    }

    #[test]
    fn one_rise_per_approach_and_a_pulse_train() {
        // 10 s at 1 kHz: the oracle pushes from 2 s to 4 s and from 6 s to 8 s. The
        // delivered force rises once, 0.1 s late, in the first approach, and pulses at
        // 2 Hz through the second.
        let mut s = Scorer::new(1e-3);
        for k in 0..10_000u64 {
            let o = if (2000..4000).contains(&k) || (6000..8000).contains(&k) {
                2.0
            } else {
                0.0
            };
            let pulse = (6000..8000).contains(&k) && (k / 250) % 2 == 0;
            let f = if (2100..4100).contains(&k) || pulse {
                2.0
            } else {
                0.0
            };
            s.tick(f, &verdict(o, 1.5));
        }
        let score = s.score();
        assert_eq!(score.approaches, 2);
        assert_eq!(score.onsets, 1 + 4);
        assert_eq!(score.max_onsets_per_approach, 4);
        assert_eq!(score.stray_onsets, 0);
        assert!((score.onsets_per_min - 5.0 / (10.0 / 60.0)).abs() < 1e-9);
        // The pulse train carries more power above 5 Hz than the single rise.
        let mut single = Scorer::new(1e-3);
        for k in 0..10_000u64 {
            single.tick(
                if (2100..4100).contains(&k) { 2.0 } else { 0.0 },
                &verdict(0.0, 0.0),
            );
        }
        assert!(score.hf_power_n2 > 2.0 * single.score().hf_power_n2);
    }

    #[test]
    fn a_force_that_hovers_at_the_onset_level_comes_on_once_and_one_that_lets_go_twice() {
        // The oracle pushes from 1 s to 9 s. The delivered force rises to 0.5 N and
        // ripples ±0.05 N about it at 20 Hz for 3 s (crossing 0.5 N 60 times), dips to
        // 0.3 N and comes back (it has not let go), then falls to 0.2 N and rises again.
        let mut s = Scorer::new(1e-3);
        for k in 0..10_000u64 {
            let t = k as f64 / 1000.0;
            let o = if (1.0..9.0).contains(&t) { 1.0 } else { 0.0 };
            let f = match t {
                t if t < 1.0 => 0.5 * t,
                t if t < 4.0 => 0.5 + 0.05 * (std::f64::consts::TAU * 20.0 * t).sin(),
                t if t < 5.0 => 0.3,
                t if t < 6.0 => 0.6,
                t if t < 7.0 => 0.2,
                _ => 0.6,
            };
            s.tick(f, &verdict(o, 1.5));
        }
        let score = s.score();
        assert_eq!(score.approaches, 1);
        assert_eq!((score.onsets, score.max_onsets_per_approach), (2, 2));
    }

    #[test]
    fn an_onset_far_from_any_approach_is_stray_and_a_silent_oracle_is_silent() {
        let mut s = Scorer::new(1e-3);
        for k in 0..3000u64 {
            let f = if (1000..1200).contains(&k) { 1.0 } else { 0.0 };
            s.tick(f, &verdict(0.0, 0.0));
        }
        let score = s.score();
        assert_eq!(
            (score.onsets, score.approaches, score.stray_onsets),
            (1, 0, 1)
        );
        assert!(score.oracle_silent);
        assert!((score.mean_force_n - 200.0 / 3000.0).abs() < 1e-12);
    }

    #[test]
    fn the_high_pass_blocks_a_constant_force() {
        let mut hp = HighPass::new(HIGH_PASS_HZ, 1000.0);
        let mut y = 0.0;
        for _ in 0..5000 {
            y = hp.step(3.0);
        }
        assert!(y.abs() < 1e-9, "{y}");
        // And passes a 50 Hz tone nearly whole (the gain at 10 f0 is 1/√(1 + 10⁻⁴)).
        let mut hp = HighPass::new(HIGH_PASS_HZ, 1000.0);
        let (mut sum, n) = (0.0, 10_000);
        for k in 0..n {
            let x = (std::f64::consts::TAU * 50.0 * k as f64 / 1000.0).sin();
            let y = hp.step(x);
            if k >= 1000 {
                sum += y * y;
            }
        }
        let ms = sum / f64::from(n - 1000);
        assert!((ms - 0.5).abs() < 0.01, "{ms}");
    }
}
