//! The hold: what is in the path of a platform that (nearly) stands still.
//!
//! The exact model puts nothing in the path of a stationary platform, and "in the path"
//! means reachable within the horizon at the current speed (SPEC §7.2). Taken alone,
//! that lets an operator creep into a wall: the force stops the platform, at rest the
//! force vanishes, the hand pushes again, the force returns only once the platform is
//! fast enough for the wall to be within the horizon, and so on, a few centimetres at
//! a time (the `wall_head_on`, `backing_wall` and `spin_beside_box` courses showed it).
//!
//! Below the hold speed, `collision.hold_distance / horizon`, the path is therefore
//! judged as if the platform moved at that speed, in the direction it moves, or, at
//! rest, the direction it last moved: an obstacle within `hold_distance` along that
//! path stays in it, and keeps pushing back while the platform stands in front of it,
//! like a wall one leans on. The gate is continuous: at the hold speed the real
//! horizon reaches exactly `hold_distance`.
//! Only the in-path decision and the path length come from the held twist; the time to
//! collision and the approach speed are those of the real one (infinite and 0 at
//! rest), so the laws' speed terms go slack and their distance terms remain. Moving
//! away, or turning away, releases the hold at once, since the direction is the new
//! motion's.
//!
//! The hold also remembers how fast the platform went (`collision.speed_memory`, a
//! time constant): the speed it is judged at is at least the last speed it reached,
//! faded by `exp(−age / memory)`. Presence is a function of the time to collision
//! (the horizon taper), so without the memory an obstacle a metre ahead left the path
//! as soon as the operator eased off in answer to its force (its time to collision
//! grew past the horizon), the force vanished, the operator sped up, and the force
//! came back: a pulse train at about 2 Hz, which the oracle (the same hold on the true
//! world) had too, so no perception could meet the course's one-onset goal. With the
//! memory, an operator who slows down for an obstacle keeps feeling it while the
//! remembered speed fades, and the force follows the platform's distance, not the
//! operator's easing. Speeding up past the memory is judged as it is, and the
//! direction is always the current motion's. The memory fades only while the
//! platform moves: a platform that stands is judged at the speed it had when it
//! stopped, so the obstacle that stopped it keeps pushing back at the law's own
//! force for that distance, rather than on the presence taper's ramp (at the hold
//! speed alone, an obstacle 0.4–0.5 m ahead stood on a ramp of 60 N/m, and a few
//! centimetres of the map's cells were newtons against the oracle).
//!
//! Nor does it fade while a threat is within the horizon ([`Hold::engage`], told by
//! whoever judges the path, the perception and the oracle alike). A memory that fades
//! on a clock still let go of a wall a metre ahead of an operator who crawled towards
//! it: from 0.3 m/s down to a 0.05 m/s crawl, the oracle's force before a wall 1 m
//! ahead was 0 after 0.89 s (the oracle test below, without the engagement), as the
//! wall's time to collision at the faded speed passed the horizon again; the force
//! vanished, the operator sped up, and it came back (the oracle itself still had more
//! than one onset in an approach in 36 of the course's 176 runs, up to 8). Held while
//! the threat lasts, the memory gives one onset per approach; turning or backing away,
//! or the threat going, releases it, and it fades on from there.
//!
//! The exact model's path depends on the twist's direction only, and its times scale
//! with its speed, so judging at another speed is exact. The thesis model's collision
//! area does not scale that way; it is kept as the spec gives it and is never held.

use super::Assessment;
use super::Twist;

/// Below this platform speed the twist's direction is taken as noise and the platform
/// as at rest (m/s).
pub const REST_SPEED: f64 = 0.01;

/// The hold of one perception stage.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Hold {
    speed: f64,
    wheel_base: f64,
    /// The direction of the last twist faster than [`REST_SPEED`], at unit speed.
    last_motion: Option<Twist>,
    /// The time constant of the speed memory (ns; 0: none).
    memory_ns: f64,
    /// The remembered speed and when it was the platform's speed: it fades as
    /// `exp(−age / memory)` while the platform moves.
    peak: (f64, u64),
    /// The platform stands (below [`REST_SPEED`]): the remembered speed is held as it
    /// was when it stopped.
    resting: bool,
    /// The last judgement found a threat within the horizon ([`Hold::engage`]): the
    /// remembered speed is held while it lasts.
    engaged: bool,
}

/// The twist a path is judged under, and how its times map to the real twist's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Judged {
    /// The twist to prepare the path of.
    pub twist: Twist,
    /// Real speed over the judged twist's speed: 1 when not held, 0 at rest.
    pub scale: f64,
    /// The judged twist is not the real one.
    pub held: bool,
}

impl Hold {
    /// A hold at `speed` (m/s; 0 turns it off) for a base of wheel geometry
    /// `wheel_base` (`l1 + l2`, m), remembering the platform's speed with the time
    /// constant `memory_s` (s; 0: no memory, the hold speed alone).
    pub fn new(speed: f64, wheel_base: f64, memory_s: f64) -> Self {
        let non_negative = |x: f64| if x.is_finite() { x.max(0.0) } else { 0.0 };
        Self {
            speed: non_negative(speed),
            wheel_base,
            last_motion: None,
            memory_ns: non_negative(memory_s) * 1e9,
            peak: (0.0, 0),
            resting: false,
            engaged: false,
        }
    }

    /// The remembered speed does not fade: the platform stands, or a threat holds it.
    fn frozen(&self) -> bool {
        self.resting || self.engaged
    }

    /// Changes the flags by `change` at `now_ns`, keeping the remembered speed
    /// continuous: when it stops fading it keeps its value then, and when it starts
    /// again it fades on from that value.
    fn refreeze(&mut self, now_ns: u64, change: impl FnOnce(&mut Self)) {
        let (before, remembered) = (self.frozen(), self.remembered(now_ns));
        change(self);
        if self.frozen() != before {
            self.peak = (remembered, now_ns);
        }
    }

    /// Tells the hold whether the judgement at `now_ns` found a threat within the
    /// horizon (presence above 0). While one does, the remembered speed is held, as at
    /// rest: an operator who eases off for an obstacle ahead goes on feeling it at the
    /// law's force for its distance, however slowly the platform closes in, rather
    /// than until the memory has faded enough for the obstacle to drop out of the
    /// horizon. Turning or backing away, or the obstacle going, ends it, and the
    /// memory fades on from there.
    pub fn engage(&mut self, engaged: bool, now_ns: u64) {
        self.refreeze(now_ns, |h| h.engaged = engaged);
    }

    /// The remembered speed at `now_ns`: the last speed that was at least the memory
    /// then, faded by `exp(−age / memory)` over the time the platform moved since (0
    /// without a memory).
    pub fn remembered(&self, now_ns: u64) -> f64 {
        if self.memory_ns <= 0.0 {
            return 0.0;
        }
        if self.frozen() {
            return self.peak.0;
        }
        let age = now_ns.saturating_sub(self.peak.1) as f64;
        self.peak.0 * (-age / self.memory_ns).exp()
    }

    /// The platform's speed as its fastest wheel's rim speed, `|v_x| + |v_y| +
    /// (l1 + l2)·|ω_z|` (m/s): the measure the mecanum base's limit `v_max` is in.
    pub fn platform_speed(&self, t: &Twist) -> f64 {
        t.vx.abs() + t.vy.abs() + self.wheel_base * t.wz.abs()
    }

    /// Keeps the direction `other` last moved in and the speed it remembers (across a
    /// reload).
    pub fn keep_motion_of(&mut self, other: &Self) {
        self.last_motion = other.last_motion;
        self.peak = other.peak;
        self.resting = other.resting;
        self.engaged = other.engaged;
    }

    /// Takes a new twist, in force from `now_ns`: remembers its direction when it
    /// moves, and its speed when that is at least the remembered one. While it stands
    /// the remembered speed is held; it fades on from where it was once the platform
    /// moves again (so it never jumps).
    pub fn observe(&mut self, twist: &Twist, now_ns: u64) {
        let s = self.platform_speed(twist);
        if !s.is_finite() {
            return;
        }
        if s >= REST_SPEED {
            self.last_motion = Some(scaled(twist, 1.0 / s));
        }
        if s >= self.remembered(now_ns) {
            self.peak = (s, now_ns);
            self.resting = false;
        } else {
            self.refreeze(now_ns, |h| h.resting = s < REST_SPEED);
        }
    }

    /// The twist to judge the path of `twist` under at `now_ns`: below the hold speed
    /// or the remembered speed, whichever is higher, at that speed.
    pub fn judge(&self, twist: &Twist, now_ns: u64) -> Judged {
        let real = Judged {
            twist: *twist,
            scale: 1.0,
            held: false,
        };
        if self.speed <= 0.0 {
            return real;
        }
        let floor = self.speed.max(self.remembered(now_ns));
        let s = self.platform_speed(twist);
        if !s.is_finite() || s >= floor {
            return real;
        }
        if s >= REST_SPEED.min(floor) {
            return Judged {
                twist: scaled(twist, floor / s),
                scale: s / floor,
                held: true,
            };
        }
        match self.last_motion {
            Some(unit) => Judged {
                twist: scaled(&unit, floor),
                scale: 0.0,
                held: true,
            },
            None => real,
        }
    }
}

fn scaled(t: &Twist, k: f64) -> Twist {
    Twist::new(t.vx * k, t.vy * k, t.wz * k)
}

/// A time judged at the held speed, at the real one: `t / scale`, infinite at rest
/// (0 stays 0: contact now is contact now).
fn real_time(t: f64, scale: f64) -> f64 {
    if t == 0.0 { 0.0 } else { t / scale }
}

impl Judged {
    /// An assessment of the judged twist with the real twist's time and speed.
    pub fn real_assessment(&self, a: &mut Assessment) {
        if self.held {
            a.ttc_s = a.ttc_s.map(|t| real_time(t, self.scale));
            a.approach_speed_mps = a.approach_speed_mps.map(|v| v * self.scale);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const WHEEL_BASE: f64 = 0.439;

    #[test]
    fn fast_twists_are_judged_as_they_are() {
        let hold = Hold::new(0.2, WHEEL_BASE, 0.0);
        let t = Twist::new(0.5, 0.0, 0.1);
        assert_eq!(
            hold.judge(&t, 0),
            Judged {
                twist: t,
                scale: 1.0,
                held: false
            }
        );
        let off = Hold::new(0.0, WHEEL_BASE, 0.0);
        let slow = Twist::new(0.01, 0.0, 0.0);
        assert!(!off.judge(&slow, 0).held);
    }

    #[test]
    fn slow_twists_are_judged_at_the_hold_speed_in_their_direction() {
        let hold = Hold::new(0.2, WHEEL_BASE, 0.0);
        let t = Twist::new(0.05, 0.0, 0.05);
        let j = hold.judge(&t, 0);
        assert!(j.held);
        assert!((hold.platform_speed(&j.twist) - 0.2).abs() < 1e-12);
        assert!(
            (j.twist.wz / j.twist.vx - 1.0).abs() < 1e-12,
            "same direction"
        );
        assert!((j.scale - hold.platform_speed(&t) / 0.2).abs() < 1e-12);
    }

    #[test]
    fn at_rest_the_last_motion_is_held_and_moving_away_releases_it() {
        let mut hold = Hold::new(0.2, WHEEL_BASE, 0.0);
        // Nothing has moved yet: a stationary platform has nothing to hold.
        assert!(!hold.judge(&Twist::default(), 0).held);
        hold.observe(&Twist::new(0.4, 0.0, 0.0), 0);
        hold.observe(&Twist::new(0.001, 0.0, 0.0), 0); // below REST_SPEED: noise
        let j = hold.judge(&Twist::default(), 0);
        assert!(j.held && j.scale == 0.0);
        assert_eq!(j.twist, Twist::new(0.2, 0.0, 0.0));
        // Backing away: the direction is the new motion's.
        hold.observe(&Twist::new(-0.05, 0.0, 0.0), 0);
        assert_eq!(
            hold.judge(&Twist::default(), 0).twist,
            Twist::new(-0.2, 0.0, 0.0)
        );
    }

    const S: u64 = 1_000_000_000;

    #[test]
    fn a_platform_that_slows_down_is_judged_at_the_speed_it_remembers() {
        let mut hold = Hold::new(0.1, WHEEL_BASE, 2.0);
        hold.observe(&Twist::new(0.4, 0.0, 0.0), 10 * S);
        // Easing off to 0.15 m/s: judged at the remembered 0.4 m/s, faded for 1 s.
        let slow = Twist::new(0.15, 0.0, 0.0);
        hold.observe(&slow, 11 * S);
        let remembered = 0.4 * (-0.5f64).exp();
        assert!((hold.remembered(11 * S) - remembered).abs() < 1e-12);
        let j = hold.judge(&slow, 11 * S);
        assert!(j.held);
        assert!((j.twist.vx - remembered).abs() < 1e-12 && j.twist.vy == 0.0);
        assert!((j.scale - 0.15 / remembered).abs() < 1e-12);
        // Once the memory has faded below the twist, the twist is judged as it is...
        assert!(!hold.judge(&slow, 13 * S).held);
        // ... and below the hold speed, at the hold speed, as without a memory.
        let creep = Twist::new(0.05, 0.0, 0.0);
        let j = hold.judge(&creep, 60 * S);
        assert!(j.held && (j.twist.vx - 0.1).abs() < 1e-12);
        // A faster twist is remembered afresh.
        hold.observe(&Twist::new(0.6, 0.0, 0.0), 61 * S);
        assert!((hold.remembered(61 * S) - 0.6).abs() < 1e-12);
    }

    #[test]
    fn the_remembered_speed_fades_continuously_and_keeps_the_current_direction() {
        let mut hold = Hold::new(0.1, WHEEL_BASE, 2.0);
        hold.observe(&Twist::new(0.5, 0.0, 0.0), 0);
        let turning = Twist::new(0.0, 0.1, 0.2);
        hold.observe(&turning, S);
        let mut last = f64::INFINITY;
        // Every millisecond for 6 s: the judged speed never grows, never jumps by more
        // than the fade of one step, and is the current twist's direction scaled.
        for ms in 1_000..7_000u64 {
            let j = hold.judge(&turning, ms * 1_000_000);
            let speed = hold.platform_speed(&j.twist);
            assert!(speed <= last + 1e-12);
            if last.is_finite() {
                assert!(last - speed < 0.5 * 1e-3 / 2.0 + 1e-12, "a step at {ms} ms");
            }
            assert!(j.twist.vx == 0.0 && (j.twist.wz / j.twist.vy - 2.0).abs() < 1e-12);
            last = speed;
        }
        // At rest, the last motion at the remembered speed (or the hold's, once faded).
        let j = hold.judge(&Twist::default(), 2 * S);
        assert!(j.held && j.scale == 0.0);
        assert!((hold.platform_speed(&j.twist) - hold.remembered(2 * S)).abs() < 1e-12);
        assert!(j.twist.vx == 0.0 && j.twist.vy > 0.0);
    }

    #[test]
    fn a_standing_platform_keeps_its_memory_and_fades_on_from_it_once_it_moves() {
        let mut hold = Hold::new(0.1, WHEEL_BASE, 2.0);
        hold.observe(&Twist::new(0.4, 0.0, 0.0), 0);
        hold.observe(&Twist::new(0.2, 0.0, 0.0), S / 2);
        let stopped = 0.4 * (-0.5f64).exp();
        hold.observe(&Twist::default(), S);
        assert!((hold.remembered(S) - stopped).abs() < 1e-12);
        // A minute at rest: judged along the last motion at the speed it stopped with.
        hold.observe(&Twist::new(0.001, 0.0, 0.0), 30 * S); // below REST_SPEED: rest
        let j = hold.judge(&Twist::default(), 61 * S);
        assert!(j.held && j.scale == 0.0);
        assert!((j.twist.vx - stopped).abs() < 1e-12);
        // Moving again, slowly: the fade goes on from there, without a jump.
        let creep = Twist::new(0.05, 0.0, 0.0);
        hold.observe(&creep, 61 * S);
        assert!((hold.remembered(61 * S) - stopped).abs() < 1e-12);
        let later = stopped * (-0.5f64).exp();
        assert!((hold.remembered(62 * S) - later).abs() < 1e-12);
        assert!((hold.judge(&creep, 62 * S).twist.vx - later).abs() < 1e-12);
    }

    #[test]
    fn an_engaged_hold_keeps_its_memory_and_fades_on_from_it_once_released() {
        let mut hold = Hold::new(0.1, WHEEL_BASE, 2.0);
        hold.observe(&Twist::new(0.4, 0.0, 0.0), 0);
        let creep = Twist::new(0.05, 0.0, 0.0);
        hold.observe(&creep, S);
        let engaged_at = 0.4 * (-0.5f64).exp();
        hold.engage(true, S);
        // Closing in slowly for a minute: judged at the speed it had when the threat
        // came within the horizon, in the current direction.
        for t in [2 * S, 30 * S, 61 * S] {
            hold.observe(&creep, t);
            assert!((hold.remembered(t) - engaged_at).abs() < 1e-12);
            let j = hold.judge(&creep, t);
            assert!(j.held && (j.twist.vx - engaged_at).abs() < 1e-12);
        }
        // Telling it again changes nothing; standing while engaged keeps it too.
        hold.engage(true, 62 * S);
        hold.observe(&Twist::default(), 63 * S);
        assert!((hold.remembered(64 * S) - engaged_at).abs() < 1e-12);
        // Released while moving: the fade goes on from there, without a jump.
        hold.observe(&creep, 64 * S);
        hold.engage(false, 64 * S);
        assert!((hold.remembered(64 * S) - engaged_at).abs() < 1e-12);
        let later = engaged_at * (-0.5f64).exp();
        assert!((hold.remembered(65 * S) - later).abs() < 1e-12);
        // A faster twist while engaged is remembered afresh, and held.
        hold.engage(true, 65 * S);
        hold.observe(&Twist::new(0.6, 0.0, 0.0), 66 * S);
        hold.observe(&creep, 67 * S);
        assert!((hold.remembered(90 * S) - 0.6).abs() < 1e-12);
        // A reload keeps the engagement with the memory.
        let mut new = Hold::new(0.1, WHEEL_BASE, 2.0);
        new.keep_motion_of(&hold);
        assert_eq!(new.remembered(99 * S), hold.remembered(99 * S));
    }

    #[test]
    fn no_memory_is_the_hold_speed_alone_and_a_reload_keeps_the_memory() {
        let mut none = Hold::new(0.1, WHEEL_BASE, 0.0);
        none.observe(&Twist::new(0.5, 0.0, 0.0), 0);
        assert_eq!(none.remembered(0), 0.0);
        assert!(!none.judge(&Twist::new(0.2, 0.0, 0.0), S).held);
        // The hold turned off (hold_distance 0) remembers nothing either.
        let mut off = Hold::new(0.0, WHEEL_BASE, 2.0);
        off.observe(&Twist::new(0.5, 0.0, 0.0), 0);
        assert!(!off.judge(&Twist::new(0.2, 0.0, 0.0), S).held);
        // Non-finite or negative memories are none.
        for bad in [f64::NAN, -1.0, f64::INFINITY] {
            let mut h = Hold::new(0.1, WHEEL_BASE, bad);
            h.observe(&Twist::new(0.5, 0.0, 0.0), 0);
            assert_eq!(h.remembered(S), 0.0);
        }
        let mut old = Hold::new(0.1, WHEEL_BASE, 2.0);
        old.observe(&Twist::new(0.5, 0.0, 0.0), 0);
        old.observe(&Twist::default(), S);
        let mut new = Hold::new(0.1, WHEEL_BASE, 2.0);
        new.keep_motion_of(&old);
        assert_eq!(new.remembered(9 * S), old.remembered(9 * S));
        assert_eq!(new.remembered(9 * S), 0.5 * (-0.5f64).exp());
    }

    #[test]
    fn real_numbers_at_rest_are_no_speed_and_no_time() {
        let j = Judged {
            twist: Twist::new(0.2, 0.0, 0.0),
            scale: 0.0,
            held: true,
        };
        let mut a = Assessment {
            ttc_s: Some(2.0),
            approach_speed_mps: Some(0.2),
            ..Assessment::NEVER
        };
        j.real_assessment(&mut a);
        assert_eq!(a.ttc_s, Some(f64::INFINITY));
        assert_eq!(a.approach_speed_mps, Some(0.0));
        let mut inside = Assessment {
            ttc_s: Some(0.0),
            ..Assessment::NEVER
        };
        j.real_assessment(&mut inside);
        assert_eq!(inside.ttc_s, Some(0.0));
    }
}
