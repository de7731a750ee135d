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
    /// `wheel_base` (`l1 + l2`, m).
    pub fn new(speed: f64, wheel_base: f64) -> Self {
        Self {
            speed: if speed.is_finite() {
                speed.max(0.0)
            } else {
                0.0
            },
            wheel_base,
            last_motion: None,
        }
    }

    /// The platform's speed as its fastest wheel's rim speed, `|v_x| + |v_y| +
    /// (l1 + l2)·|ω_z|` (m/s): the measure the mecanum base's limit `v_max` is in.
    pub fn platform_speed(&self, t: &Twist) -> f64 {
        t.vx.abs() + t.vy.abs() + self.wheel_base * t.wz.abs()
    }

    /// Keeps the direction `other` last moved in (across a reload).
    pub fn keep_motion_of(&mut self, other: &Self) {
        self.last_motion = other.last_motion;
    }

    /// Takes a new twist: remembers its direction when it moves.
    pub fn observe(&mut self, twist: &Twist) {
        let s = self.platform_speed(twist);
        if s.is_finite() && s >= REST_SPEED {
            self.last_motion = Some(scaled(twist, 1.0 / s));
        }
    }

    /// The twist to judge the path of `twist` under.
    pub fn judge(&self, twist: &Twist) -> Judged {
        let real = Judged {
            twist: *twist,
            scale: 1.0,
            held: false,
        };
        let s = self.platform_speed(twist);
        if self.speed <= 0.0 || !s.is_finite() || s >= self.speed {
            return real;
        }
        if s >= REST_SPEED.min(self.speed) {
            return Judged {
                twist: scaled(twist, self.speed / s),
                scale: s / self.speed,
                held: true,
            };
        }
        match self.last_motion {
            Some(unit) => Judged {
                twist: scaled(&unit, self.speed),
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
        let hold = Hold::new(0.2, WHEEL_BASE);
        let t = Twist::new(0.5, 0.0, 0.1);
        assert_eq!(
            hold.judge(&t),
            Judged {
                twist: t,
                scale: 1.0,
                held: false
            }
        );
        let off = Hold::new(0.0, WHEEL_BASE);
        let slow = Twist::new(0.01, 0.0, 0.0);
        assert!(!off.judge(&slow).held);
    }

    #[test]
    fn slow_twists_are_judged_at_the_hold_speed_in_their_direction() {
        let hold = Hold::new(0.2, WHEEL_BASE);
        let t = Twist::new(0.05, 0.0, 0.05);
        let j = hold.judge(&t);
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
        let mut hold = Hold::new(0.2, WHEEL_BASE);
        // Nothing has moved yet: a stationary platform has nothing to hold.
        assert!(!hold.judge(&Twist::default()).held);
        hold.observe(&Twist::new(0.4, 0.0, 0.0));
        hold.observe(&Twist::new(0.001, 0.0, 0.0)); // below REST_SPEED: noise
        let j = hold.judge(&Twist::default());
        assert!(j.held && j.scale == 0.0);
        assert_eq!(j.twist, Twist::new(0.2, 0.0, 0.0));
        // Backing away: the direction is the new motion's.
        hold.observe(&Twist::new(-0.05, 0.0, 0.0));
        assert_eq!(
            hold.judge(&Twist::default()).twist,
            Twist::new(-0.2, 0.0, 0.0)
        );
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
