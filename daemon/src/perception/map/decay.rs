//! The map's decay towards unknown, `exp(−age / decay)`, as one multiplication per cell.
//!
//! A cell's age is the time since the reading that last touched it, and every reading
//! has its own echo time: the cells one reading meets were last touched by a hundred or
//! more earlier readings, so their ages are all different, and an `exp` per age was
//! most of a frame's cost. So a cell keeps, instead of the time t_c of its last
//! evidence, its **weight** w_c = exp((t_c − E)/τ) against an epoch E, and the factor
//! of its age at t is
//!
//! ```text
//! exp(−(t − t_c)/τ) = w_c · exp(−(t − E)/τ)
//! ```
//!
//! where exp(−(t − E)/τ) is taken once per reading, or once per look at the map, and
//! the factor is capped at 1 (a reading placed before a cell's last evidence does not
//! make it younger). A later evidence has the larger weight, so a cell's newest evidence
//! is the largest of the weights it was given. The weights are `f32`, so the factor is
//! exact to about 1e−7 of itself. The epoch moves up to the newest reading whenever that
//! is [`REBASE`] time constants past it, scaling every weight by the same factor, so a
//! weight stays within `e^±REBASE`, well inside `f32`'s range; a weight that underflows
//! to 0 is evidence decayed below any threshold.
//!
//! A cell is watched while readings keep covering it: every reading whose cone covers a
//! cell touches it, so a cell untouched for longer than `perception.stale_after` (the
//! watch) is in no current cone: it is **unobserved** from then on, and what it holds
//! has not been looked at again. It then fades at `perception.map.unobserved_decay`
//! instead (by default the same as `decay`), like nav2's obstacle layer, which keeps an
//! obstacle until a ray clears it, and the spatio-temporal voxel layer, which clears
//! only inside the sensor's frustum. The factor of an age a is
//!
//! ```text
//! exp(−min(a, watch)/τ − max(a − watch, 0)/τ_u)
//! ```
//!
//! still one function of the age: with x = exp(−a/τ) and x_w = exp(−watch/τ), it is x
//! while x ≥ x_w, and x_w · (x / x_w)^(τ/τ_u) beyond (x_w with τ_u infinite). A cone
//! that covers the cell again adds its own evidence: free evidence clears it.

/// Time constants between two moves of the epoch.
const REBASE: f64 = 30.0;

/// The largest exponent taken (`f32` reaches e^88): a look long before the epoch (a
/// clock that went back) reads every cell as new rather than overflowing.
const MAX_EXPONENT: f64 = 80.0;

/// The decay's time constants, watch and epoch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Decay {
    decay_ns: f64,
    epoch_ns: u64,
    /// How long a watched cell can go untouched (ns).
    watch_ns: u64,
    /// The time constant once it is unobserved (ns, ≥ `decay_ns`, may be infinite).
    unobserved_ns: f64,
}

/// The decay as seen at one moment: the factor of any cell's weight.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Look {
    /// exp(−(t − E)/τ).
    inverse: f32,
    /// exp(−watch/τ): the factor at which a cell becomes unobserved.
    watched: f32,
    /// τ/τ_u: 1 for the plain decay, 0 for an unobserved cell that does not fade.
    power: f32,
}

impl Look {
    /// The decay factor of a cell of weight `w`, at most 1: `exp(−age / decay)` while it
    /// is watched, then at the unobserved rate.
    pub fn factor(self, w: f32) -> f32 {
        let x = self.plain_factor(w);
        // The plain decay first: the same for every cell of a look, so well predicted.
        if self.power == 1.0 || x >= self.watched {
            x
        } else {
            // 0^0 = 1: a weight gone to 0 keeps what it held when it does not fade.
            self.watched * (x / self.watched).powf(self.power)
        }
    }

    /// Log-odds `l` of a cell of weight `w`, decayed to this moment at the plain decay,
    /// watched or not.
    pub fn plain(self, l: f32, w: f32) -> f32 {
        l * self.plain_factor(w)
    }

    /// `exp(−age / decay)` of a cell of weight `w`, at most 1.
    fn plain_factor(self, w: f32) -> f32 {
        // Not `min`, whose guard against NaN costs on every swept point: the weights
        // and the inverse are finite.
        let x = w * self.inverse;
        if x > 1.0 { 1.0 } else { x }
    }

    /// Log-odds `l` of a cell of weight `w`, decayed to this moment.
    pub fn apply(self, l: f32, w: f32) -> f32 {
        l * self.factor(w)
    }

    /// Log-odds `l` of a cell of weight `w`, decayed to this moment: at the plain decay
    /// if `plain` ([`Self::plain`]), else as [`Self::apply`], the same numbers. Where
    /// an unobserved cell does not fade (`power` 0, the default) or fades at the plain
    /// rate (1), the factor is the plain one raised to a floor (`exp(−watch/τ)`, or
    /// none), so the cell's kind only picks the floor: no branch on it, where a swept
    /// point's cell is plain about as often as not.
    #[inline(always)]
    pub fn apply_or_plain(self, l: f32, w: f32, plain: bool) -> f32 {
        if self.power == 0.0 || self.power == 1.0 {
            let x = self.plain_factor(w);
            let floor = if plain || self.power == 1.0 {
                0.0
            } else {
                self.watched
            };
            l * if x > floor { x } else { floor }
        } else if plain {
            self.plain(l, w)
        } else {
            self.apply(l, w)
        }
    }
}

impl Decay {
    /// The decay of time constant `decay_ns` (ns, > 0) while watched, a cell untouched
    /// for `watch_ns` being unobserved and fading at `unobserved_ns` (≥ `decay_ns`, may
    /// be infinite); its epoch at time 0.
    pub fn new(decay_ns: f64, watch_ns: u64, unobserved_ns: f64) -> Self {
        Self {
            decay_ns,
            epoch_ns: 0,
            watch_ns,
            unobserved_ns,
        }
    }

    /// The time constant while watched (ns).
    pub fn decay_ns(&self) -> f64 {
        self.decay_ns
    }

    /// Takes a new watch and unobserved time constant (they change no weight).
    pub fn set_unobserved(&mut self, watch_ns: u64, unobserved_ns: f64) {
        self.watch_ns = watch_ns;
        self.unobserved_ns = unobserved_ns;
    }

    /// (t − E)/τ.
    fn exponent(&self, t_ns: u64) -> f64 {
        (i128::from(t_ns) - i128::from(self.epoch_ns)) as f64 / self.decay_ns
    }

    /// The weight of evidence taken at `t_ns`: exp((t − E)/τ).
    pub fn weight(&self, t_ns: u64) -> f32 {
        self.exponent(t_ns).min(MAX_EXPONENT).exp() as f32
    }

    /// exp(−(t − E)/τ): what every weight is multiplied by to be seen at `t_ns`.
    fn inverse(&self, t_ns: u64) -> f32 {
        (-self.exponent(t_ns)).min(MAX_EXPONENT).exp() as f32
    }

    /// The decay as seen at `now_ns`.
    pub fn look(&self, now_ns: u64) -> Look {
        Look {
            inverse: self.inverse(now_ns),
            watched: (-(self.watch_ns as f64) / self.decay_ns).exp() as f32,
            power: if self.unobserved_ns == self.decay_ns {
                1.0
            } else {
                (self.decay_ns / self.unobserved_ns) as f32
            },
        }
    }

    /// Before evidence taken at `t_ns` is weighed: when `t_ns` is [`REBASE`] time
    /// constants past the epoch, the epoch moves to it and every weight in `weights` is
    /// scaled to the new epoch.
    pub fn rebase<'a>(&mut self, t_ns: u64, weights: impl Iterator<Item = &'a mut f32>) {
        if self.exponent(t_ns) < REBASE {
            return;
        }
        let scale = self.inverse(t_ns);
        self.epoch_ns = t_ns;
        for w in weights {
            *w *= scale;
        }
    }

    /// Takes a new time constant at `now_ns` (the newest evidence), re-expressing every
    /// weight in `weights` so the ages they tell are kept. The epoch moves to `now_ns`
    /// first, so every weight is at most about 1 and its power cannot overflow (a
    /// shorter time constant raises it to a power above 1): w' = (w · e^−(now−E)/τ)^(τ/τ').
    pub fn retime<'a>(
        &mut self,
        decay_ns: f64,
        now_ns: u64,
        weights: impl Iterator<Item = &'a mut f32>,
    ) {
        let scale = self.inverse(now_ns);
        let power = (self.decay_ns / decay_ns) as f32;
        self.epoch_ns = now_ns;
        self.decay_ns = decay_ns;
        for w in weights {
            if *w > 0.0 {
                *w = (*w * scale).powf(power);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TAU: f64 = 2e9;
    const WATCH: u64 = 300_000_000;

    /// The factor of evidence of `then_ns`, seen at `now_ns`, with the decay rebased
    /// to `then_ns` as the map would be.
    fn factor(d: &mut Decay, then_ns: u64, now_ns: u64) -> f32 {
        let mut w = [d.weight(then_ns)];
        d.rebase(then_ns, w.iter_mut());
        d.look(now_ns).factor(d.weight(then_ns).max(w[0]))
    }

    #[test]
    fn the_factor_is_the_exponential_of_the_age() {
        let mut d = Decay::new(TAU, WATCH, TAU);
        let mut x = 12_345u64;
        let mut then = 0u64;
        for _ in 0..20_000 {
            x = x.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1);
            // Readings 0–100 ms apart, looked at up to 10 s later: a day's worth.
            then += (x >> 44) % 100_000_000;
            let age = (x >> 20) % 10_000_000_000;
            let got = f64::from(factor(&mut d, then, then + age));
            let want = (-(age as f64) / TAU).exp();
            assert!(
                (got - want).abs() <= 1e-6 * want + 1e-30,
                "age {age}: {got} against {want}"
            );
        }
    }

    #[test]
    fn a_reading_placed_before_the_last_evidence_does_not_make_it_younger() {
        let d = Decay::new(TAU, WATCH, TAU);
        let w = d.weight(5_000_000_000);
        assert_eq!(d.look(4_000_000_000).factor(w), 1.0);
        assert_eq!(d.look(5_000_000_000).factor(w), 1.0);
    }

    #[test]
    fn rebasing_keeps_every_age() {
        let mut d = Decay::new(TAU, WATCH, TAU);
        let times = [1_000_000_000u64, 30_000_000_000, 59_000_000_000];
        let mut weights = times.map(|t| d.weight(t));
        let later = 61_000_000_000;
        let before: Vec<f32> = weights.iter().map(|&w| d.look(later).factor(w)).collect();
        d.rebase(later, weights.iter_mut());
        assert_eq!(d.epoch_ns, later, "61 s is past 30 time constants of 2 s");
        for (i, &w) in weights.iter().enumerate() {
            let after = d.look(later).factor(w);
            assert!((after - before[i]).abs() <= 1e-6 * before[i] + 1e-30);
        }
        // Evidence of 60 s ago is gone; of 2 s ago, e^−1 of it is left.
        assert!(weights[0] < 1e-12);
        assert!((d.look(later).factor(weights[2]) - (-1.0f32).exp()).abs() < 1e-6);
    }

    #[test]
    fn an_unobserved_cell_fades_at_its_own_rate_after_the_watch() {
        let w = |d: &Decay| d.weight(0);
        for (unobserved, age_s) in [(20e9, 0.2), (20e9, 5.0), (f64::INFINITY, 5.0), (TAU, 5.0)] {
            let d = Decay::new(TAU, WATCH, unobserved);
            let f = d.look((age_s * 1e9) as u64).factor(w(&d));
            let watch = WATCH as f64 / TAU;
            let want = if age_s * 1e9 <= WATCH as f64 {
                (-age_s * 1e9 / TAU).exp()
            } else {
                (-watch - (age_s * 1e9 - WATCH as f64) / unobserved).exp()
            };
            assert!(
                (f64::from(f) - want).abs() <= 2e-6 * want,
                "{unobserved} {age_s}: {f} against {want}"
            );
        }
        // Not fading: even a weight gone to 0 keeps the factor at the watch's end.
        let keep = Decay::new(TAU, WATCH, f64::INFINITY);
        let at_watch = (-(WATCH as f64) / TAU).exp() as f32;
        assert_eq!(keep.look(u64::MAX / 2).factor(0.0), at_watch);
        // The plain decay is the exponential of the age alone.
        let plain = Decay::new(TAU, WATCH, TAU);
        assert_eq!(plain.look(u64::MAX).factor(plain.weight(0)), 0.0);
    }

    #[test]
    fn the_branch_free_decay_is_plain_or_applied_bit_for_bit() {
        let mut rng = crate::sim::rng::SplitMix64::new(0x2545_f491_4f6c_dd1d);
        for unobserved in [f64::INFINITY, TAU, 20e9, 3e9] {
            let d = Decay::new(TAU, WATCH, unobserved);
            for _ in 0..20_000 {
                let x = rng.next_u64();
                // Evidence up to 20 s before or 1 s after the look, log-odds in [−2, 3].
                let then = 1_000_000_000 + x % 20_000_000_000;
                let now = 20_000_000_000 + (x >> 40) % 1_000_000_000;
                let l = ((x >> 20) % 5_000) as f32 / 1_000.0 - 2.0;
                let (look, w) = (d.look(now), d.weight(then));
                for (plain, want) in [(true, look.plain(l, w)), (false, look.apply(l, w))] {
                    let got = look.apply_or_plain(l, w, plain);
                    assert_eq!(
                        got.to_bits(),
                        want.to_bits(),
                        "{unobserved} {then} {now} {l}"
                    );
                }
            }
            // A weight gone to 0: the floor, or nothing.
            let look = d.look(u64::MAX / 2);
            assert_eq!(look.apply_or_plain(1.0, 0.0, false), look.apply(1.0, 0.0));
            assert_eq!(look.apply_or_plain(1.0, 0.0, true), 0.0);
        }
    }

    #[test]
    fn a_new_time_constant_keeps_the_ages() {
        let mut d = Decay::new(TAU, WATCH, TAU);
        let mut weights = [d.weight(3_000_000_000), 0.0];
        d.retime(4e9, 3_000_000_000, weights.iter_mut());
        d.set_unobserved(WATCH, 4e9);
        // 1 s old at 4 s, now with τ = 4 s.
        let f = d.look(4_000_000_000).factor(weights[0]);
        assert!((f - (-0.25f32).exp()).abs() < 1e-6, "{f}");
        assert_eq!(weights[1], 0.0);
    }

    #[test]
    fn a_much_shorter_time_constant_does_not_overflow_the_weights() {
        let mut d = Decay::new(TAU, WATCH, TAU);
        // Evidence 59 s in: its weight is e^29.5 against the epoch at 0.
        let t = 59_000_000_000;
        let mut weights = [d.weight(t)];
        d.retime(TAU / 10.0, t, weights.iter_mut());
        assert!(weights[0].is_finite(), "{}", weights[0]);
        // 0.2 s later, with τ = 0.2 s: e^−1 of it is left.
        let f = d.look(t + 200_000_000).factor(weights[0]);
        assert!((f - (-1.0f32).exp()).abs() < 1e-5, "{f}");
    }

    #[test]
    fn evidence_halves_in_decay_times_ln_2_and_a_clock_gone_back_reads_new() {
        let d = Decay::new(TAU, WATCH, TAU);
        let half = (TAU * std::f64::consts::LN_2) as u64;
        assert!((d.look(half).factor(d.weight(0)) - 0.5).abs() < 1e-6);
        assert_eq!(d.look(u64::MAX).factor(d.weight(0)), 0.0);
        // Looked at before its own time: capped at 1, and no overflow to NaN.
        let w = d.weight(0);
        assert_eq!(d.look(0).apply(2.0, w), 2.0);
        assert_eq!(d.look(0).apply(0.0, 0.0), 0.0);
    }
}
