//! One tick of the haptic loop (SPEC §8.3–§8.5), as a pure state machine: the newest
//! snapshot of the perception stage in, one force sample out.
//!
//! It predicts the threat's path length to now, applies the law (cross-fading from the
//! previous law after a reload), fades to zero when the inputs are stale, and shapes
//! the result. It allocates nothing, takes no lock and makes no system call, so the
//! real-time thread can call it on every tick; a counting-allocator test holds it to
//! that.

use super::law::Law;
use super::shaping::{Shaper, device_force};
use crate::collision::threat::Threat;
use crate::config::Config;
use crate::platform::Platform;
use crate::time::secs_to_ns;
use ipc_types::force::{ForceSample, flags};

/// What the perception stage hands the loop, through a single-slot handoff.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Snapshot {
    /// The threat of the newest evaluation.
    pub threat: Option<Threat>,
    /// When that evaluation was made (ns).
    pub evaluated_ns: u64,
    /// Sequence number of the newest range frame.
    pub frame_seq: u32,
    /// Arrival of the newest range frame (ns), 0 before the first.
    pub frame_arrival_ns: u64,
    /// Receipt of the newest twist (ns), 0 before the first.
    pub twist_ns: u64,
    /// Whether the serial link is up.
    pub link_up: bool,
    /// Whether the newest twist was refused (`source.twist_limit`): FAULT.
    pub twist_refused: bool,
}

/// The reloadable settings of the loop, all `Copy`, so a reload reaches the tick
/// without touching the heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopConfig {
    /// The force law.
    pub law: Law,
    /// Saturation (N).
    pub f_max: f64,
    /// Slew-rate limit (N/s).
    pub slew: f64,
    /// Cross-fade after a law swap (ns).
    pub crossfade_ns: u64,
    /// Fade to zero on stale input (s).
    pub fade_s: f64,
    /// Base frame to device frame.
    pub device_map: [[f64; 3]; 3],
    /// Inputs older than this are stale (ns).
    pub stale_after_ns: u64,
}

impl LoopConfig {
    /// The loop settings of a (validated) configuration.
    pub fn from_config(config: &Config) -> Self {
        let h = &config.haptics;
        let v_max = Platform::from_config(config).v_max;
        Self {
            law: Law::from_config(h, v_max),
            f_max: h.f_max,
            slew: h.slew,
            crossfade_ns: secs_to_ns(h.crossfade),
            fade_s: h.fade,
            device_map: h.device_map,
            stale_after_ns: secs_to_ns(config.perception.stale_after),
        }
    }
}

/// What one tick produced besides the sample.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickEvents {
    /// The inputs went stale on this tick.
    pub became_stale: bool,
    /// This is the first sample to use the range frame that arrived at this time (ns).
    pub first_use_of_frame: Option<u64>,
}

/// The loop's state between ticks.
#[derive(Debug, Clone)]
pub struct HapticTick {
    config: LoopConfig,
    /// The law being faded out after a reload, and when the fade began.
    fading_from: Option<(Law, u64)>,
    shaper: Shaper,
    /// 1 with fresh input, falling to 0 over `fade_s` when stale.
    gain: f64,
    stale: bool,
    seq: u64,
    last_frame_ns: u64,
}

impl HapticTick {
    /// A loop at rest: no force, sequence numbers from 1.
    pub fn new(config: LoopConfig) -> Self {
        Self {
            config,
            fading_from: None,
            shaper: Shaper::new(config.f_max, config.slew),
            gain: 1.0,
            stale: false,
            seq: 0,
            last_frame_ns: 0,
        }
    }

    /// Swaps in new settings at a tick boundary: the old law fades out over the
    /// cross-fade while the new one fades in, and the shaper keeps its output.
    pub fn reconfigure(&mut self, config: LoopConfig, now_ns: u64) {
        self.fading_from = Some((self.config.law, now_ns));
        self.shaper.retune(config.f_max, config.slew);
        self.config = config;
    }

    /// The settings in force.
    pub fn config(&self) -> &LoopConfig {
        &self.config
    }

    /// Runs one tick at `now_ns`, `dt_s` after the previous one, and writes its sample.
    pub fn tick(
        &mut self,
        now_ns: u64,
        dt_s: f64,
        snap: &Snapshot,
        out: &mut ForceSample,
    ) -> TickEvents {
        let c = &self.config;
        let age = |t: u64| {
            if t == 0 {
                u64::MAX
            } else {
                now_ns.saturating_sub(t)
            }
        };
        let threat_old = snap
            .threat
            .is_some_and(|t| age(t.stamp_ns) > c.stale_after_ns);
        let stale_ranges =
            !snap.link_up || age(snap.frame_arrival_ns) > c.stale_after_ns || threat_old;
        let stale_twist = age(snap.twist_ns) > c.stale_after_ns;
        let stale = stale_ranges || stale_twist;
        let events = TickEvents {
            became_stale: stale && !self.stale,
            first_use_of_frame: (snap.frame_arrival_ns != 0
                && snap.frame_arrival_ns != self.last_frame_ns)
                .then_some(snap.frame_arrival_ns),
        };
        self.stale = stale;
        self.last_frame_ns = snap.frame_arrival_ns;

        // Predict the path length to now, so the force is smooth between frames.
        let predicted = snap.threat.map(|t| {
            let elapsed = now_ns.saturating_sub(snap.evaluated_ns) as f64 * 1e-9;
            (
                (t.path_length_m - t.approach_speed_mps * elapsed).max(0.0),
                t.approach_speed_mps,
            )
        });
        let mut raw = c.law.force_for(predicted);
        if let Some((old, since)) = self.fading_from {
            let elapsed = now_ns.saturating_sub(since);
            if elapsed >= c.crossfade_ns {
                self.fading_from = None;
            } else {
                let a = elapsed as f64 / c.crossfade_ns as f64;
                raw = a * raw + (1.0 - a) * old.force_for(predicted);
            }
        }
        let step = if c.fade_s > 0.0 {
            dt_s.max(0.0) / c.fade_s
        } else {
            1.0
        };
        self.gain = if stale {
            (self.gain - step).max(0.0)
        } else {
            (self.gain + step).min(1.0)
        };
        // While stale the force only falls (SPEC §8.5): the prediction from the last
        // frame may still be rising, and the output may still be slewing up to it, but
        // nothing new justifies more force than the operator already feels.
        let target = if stale {
            (raw * self.gain).min(self.shaper.last())
        } else {
            raw * self.gain
        };
        let shaped = self.shaper.shape(target, dt_s);

        let mut f = shaped.flags;
        match &snap.threat {
            None => f |= flags::NO_THREAT,
            Some(t) => {
                if t.in_contact {
                    f |= flags::IN_CONTACT;
                }
                if t.held {
                    f |= flags::HELD;
                }
            }
        }
        if stale_ranges {
            f |= flags::STALE_RANGES;
        }
        if stale_twist {
            f |= flags::STALE_TWIST;
        }
        if snap.twist_refused {
            f |= flags::FAULT;
        }
        let direction = snap
            .threat
            .map_or_else(nalgebra::Vector2::zeros, |t| t.direction);
        let finite32 = |v: f64| if v.is_finite() { v as f32 } else { 0.0 };
        self.seq += 1;
        *out = ForceSample {
            seq: self.seq,
            stamp_ns: now_ns,
            force_n: device_force(shaped.force, direction, &c.device_map),
            magnitude_n: shaped.force as f32,
            path_length_m: predicted.map_or(0.0, |(x, _)| finite32(x)),
            ttc_s: snap.threat.map_or(0.0, |t| finite32(t.ttc_s)),
            approach_speed_mps: snap.threat.map_or(0.0, |t| finite32(t.approach_speed_mps)),
            threat_sensor: snap.threat.map_or(0, |t| t.sensor),
            law: c.law.id() as u8,
            flags: f,
            range_seq: snap.frame_seq,
            range_stamp_ns: snap.frame_arrival_ns,
        };
        events
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LawKind;

    use nalgebra::{Point2, Vector2};

    const MS: u64 = 1_000_000;

    fn threat(x: f64, v: f64, stamp_ns: u64) -> Threat {
        Threat {
            path_length_m: x,
            ttc_s: x / v,
            approach_speed_mps: v,
            contact: Point2::new(0.293, 0.0),
            direction: Vector2::x(),
            point: Point2::new(0.293 + x, 0.0),
            sensor: 8,
            stamp_ns,
            in_contact: false,
            held: false,
            presence: 1.0,
        }
    }

    /// Time 0 means "never" in a snapshot, so the tests start at 1 s.
    const T0: u64 = 1_000 * MS;

    fn fresh(t: Option<Threat>, now: u64) -> Snapshot {
        Snapshot {
            threat: t.map(|t| Threat { stamp_ns: now, ..t }),
            evaluated_ns: now,
            frame_seq: 1,
            frame_arrival_ns: now,
            twist_ns: now,
            link_up: true,
            twist_refused: false,
        }
    }

    /// `n` ticks of 1 ms from `from`, with the perception stage keeping up (fresh
    /// snapshots, threat not moving).
    fn run(tick: &mut HapticTick, t: Option<Threat>, from: u64, n: u64) -> ForceSample {
        let mut s = ForceSample::default();
        for k in 0..n {
            let now = from + k * MS;
            tick.tick(now, 1e-3, &fresh(t, now), &mut s);
        }
        s
    }

    #[test]
    fn the_force_reaches_the_law_and_pushes_back() {
        let mut tick = HapticTick::new(LoopConfig::from_config(&Config::default()));
        // Linear law: 4·(2 − 1) = 4 N, reached within 4 N / 200 N/s = 20 ms.
        let s = run(&mut tick, Some(threat(1.0, 0.0, 0)), T0, 50);
        assert!((s.magnitude_n - 4.0).abs() < 1e-4, "{s:?}");
        assert!((s.force_n[0] + 4.0).abs() < 1e-4 && s.force_n[2] == 0.0);
        assert_eq!(s.flags, 0);
        assert_eq!(s.seq, 50);
        assert_eq!(s.law, ipc_types::force::LawId::Linear as u8);
        // No threat: zero, flagged.
        let s = run(&mut tick, None, T0 + 50 * MS, 50);
        assert_eq!(s.magnitude_n, 0.0);
        assert!(s.has(flags::NO_THREAT));
    }

    #[test]
    fn prediction_closes_the_distance_between_frames() {
        let mut tick = HapticTick::new(LoopConfig::from_config(&Config::default()));
        let snap = fresh(Some(threat(1.0, 0.5, 0)), T0);
        let mut s = ForceSample::default();
        tick.tick(T0 + 100 * MS, 1e-3, &snap, &mut s);
        assert!((s.path_length_m - 0.95).abs() < 1e-6);
    }

    #[test]
    fn stale_input_fades_to_zero_with_a_flag() {
        let config = LoopConfig::from_config(&Config::default());
        let mut tick = HapticTick::new(config);
        let t = Some(threat(0.5, 0.0, 0));
        let s = run(&mut tick, t, T0, 100);
        assert!(s.magnitude_n > 5.0 && s.flags == 0, "{s:?}");
        // Nothing new for more than stale_after: the flag goes up and the force fades.
        let frozen = fresh(t, T0 + 99 * MS);
        let mut out = ForceSample::default();
        let mut became = 0;
        for k in 100..700 {
            let ev = tick.tick(T0 + k * MS, 1e-3, &frozen, &mut out);
            became += usize::from(ev.became_stale);
        }
        assert_eq!(became, 1);
        assert!(out.has(flags::STALE_RANGES) && out.has(flags::STALE_TWIST));
        assert_eq!(out.magnitude_n, 0.0);
        // The link going down alone is stale ranges.
        let mut t2 = HapticTick::new(config);
        let down = Snapshot {
            link_up: false,
            ..fresh(None, T0)
        };
        t2.tick(T0, 1e-3, &down, &mut out);
        assert!(
            out.has(flags::STALE_RANGES)
                && !out.has(flags::STALE_TWIST)
                && out.has(flags::NO_THREAT)
        );
    }

    #[test]
    fn stale_input_never_raises_the_force() {
        // The force is still slewing up (200 N/s) towards a threat that keeps coming
        // closer when the link goes down: from then on it only falls.
        let mut tick = HapticTick::new(LoopConfig::from_config(&Config::default()));
        let t = Some(threat(1.2, 0.3, 0));
        let rising = run(&mut tick, t, T0, 15).magnitude_n;
        assert!(rising > 1.0, "{rising}");
        let down = Snapshot {
            link_up: false,
            ..fresh(t, T0 + 15 * MS)
        };
        let mut out = ForceSample::default();
        let mut last = rising;
        for k in 15..400 {
            tick.tick(T0 + k * MS, 1e-3, &down, &mut out);
            assert!(out.has(flags::STALE_RANGES));
            assert!(
                out.magnitude_n <= last,
                "{} after {last} at tick {k}",
                out.magnitude_n
            );
            last = out.magnitude_n;
        }
        assert_eq!(out.magnitude_n, 0.0);
    }

    #[test]
    fn a_reload_cross_fades_without_a_step() {
        let mut config = Config::default();
        let linear = LoopConfig::from_config(&config);
        config.haptics.law = LawKind::Staircase;
        let staircase = LoopConfig::from_config(&config);
        let mut tick = HapticTick::new(linear);
        let t = Some(threat(1.8, 0.0, 0));
        // Linear at 1.8 m: 0.8 N.
        let mut last = run(&mut tick, t, T0, 100).magnitude_n;
        assert!((last - 0.8).abs() < 1e-4);
        tick.reconfigure(staircase, T0 + 100 * MS);
        let mut s = ForceSample::default();
        for k in 100..300 {
            let now = T0 + k * MS;
            tick.tick(now, 1e-3, &fresh(t, now), &mut s);
            assert!((s.magnitude_n - last).abs() <= 200.0 * 1e-3 + 1e-4);
            assert_eq!(s.law, ipc_types::force::LawId::Staircase as u8);
            last = s.magnitude_n;
        }
        // Staircase at 1.8 m: 1 N.
        assert!((s.magnitude_n - 1.0).abs() < 1e-4, "{s:?}");
    }

    #[test]
    fn frames_are_reported_once_on_first_use() {
        let mut tick = HapticTick::new(LoopConfig::from_config(&Config::default()));
        let snap = fresh(None, T0);
        let mut s = ForceSample::default();
        assert_eq!(
            tick.tick(T0, 1e-3, &snap, &mut s).first_use_of_frame,
            Some(T0)
        );
        assert_eq!(
            tick.tick(T0 + 1, 1e-3, &snap, &mut s).first_use_of_frame,
            None
        );
    }
}
