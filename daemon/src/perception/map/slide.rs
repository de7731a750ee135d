//! Echoes that slide along with the platform: a surface beside the path, heard at the
//! edge of a cone (`perception.map.slide_distance`, `slide_tolerance`, `slide_window`).
//!
//! A rough wall beside the path scatters the beam back from its nearest point in the
//! cone (SPEC §11.1), at the cone's edge for a front sensor. As the platform drives
//! along it, that point slides along the wall with the platform and the range stays
//! the same. The reading's arc, though, crosses the path: its middle lies about a
//! metre ahead in a 1.4 m corridor, where nothing is. One reading cannot say where on
//! the arc the echo came from, and every reading puts its arc a little further on, at
//! the same distance ahead, beyond everything the earlier ones cleared: a phantom that
//! moves with the platform, never confirmed and never cleared (the corridor's
//! complaint in issue 10: "a constant path length of 1.10 m while the platform moves").
//!
//! The sensor's earlier readings say which part of the arc cannot be the source. If
//! the range has stayed within `slide_tolerance` of the current one while the sensor
//! travelled `slide_distance` (within `slide_window`), the echo is most likely the
//! same surface all along. A point of the current arc that was, at the oldest of those
//! readings, inside that reading's echo cone and farther from the sensor than its
//! range (by more than the tolerance) did not give that echo: something nearer did,
//! at the same range as now. A static obstacle there would have drawn nearer by about
//! the distance travelled, and the range would have shrunk; it has not. Such a point
//! takes none of the echo's occupied evidence, and is not judged as an unknown point
//! of the arc. Its free evidence, inside the cone, is unchanged.
//!
//! What it gives up:
//! - The surface itself. Its nearest point slides too, so the current one was also
//!   farther from the old pose than the old range: a wall beside the path takes no
//!   occupied evidence from the sensors that slide along it. It is not in the path
//!   while the platform drives along it; as soon as the range changes (the platform
//!   turns towards it, or the wall turns) the rule lets go, and the next reading
//!   raises it and judges its arc again.
//! - An obstacle that was hidden behind a nearer echo at the same range and is now the
//!   nearest (a post that the wall's echo masked) is not raised by this sensor until
//!   its range shrinks by the tolerance as the platform closes in: about 0.2 s at
//!   0.3 m/s for the default 5 cm. Other sensors that hear it raise it at once.
//! - An echo whose range shrinks (something ahead), jumps (someone steps in), or comes
//!   while the platform stands or has moved less than `slide_distance` is judged as
//!   before; so is one at the sonar's minimum range, which reads the same however near
//!   the obstacle is (a wall the platform creeps along in contact).
//!
//! **Off by default** (`slide_distance = 0`). An obstacle that keeps its distance ahead
//! while the platform moves reads exactly like a surface slid along: a person walking
//! in front at the platform's speed, and the synthetic wall of `hapticd feed --wall`
//! (and of the end-to-end tests) beside a base that reports motion. Under the rule such
//! a wall is not felt once the platform has travelled `slide_distance`, until its range
//! shrinks. Range histories alone cannot tell the two apart; the README gives what the
//! rule does on the course. The other sensors can: an echo that another sensor's names
//! the same wall beside the path is explained by it ([`super::walls`], on by default),
//! standing or driving, and that keeps rough corridors clear without this rule.

use super::Placed;
use nalgebra::{Point2, Vector2};

/// Readings kept per sensor. With the firmware's default two groups a sensor reads
/// every ~100 ms, so these cover 3.2 s, more than `slide_window`'s default.
pub const HISTORY: usize = 32;

/// The rule's settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// How far the sensor must have travelled with the range unchanged (m; 0: off).
    pub distance: f64,
    /// How far the range may wander and still count as unchanged, and how much farther
    /// than the old range a point must have been (m).
    pub tolerance: f64,
    /// How far back readings count (ns).
    pub window_ns: u64,
    /// cos of the echo cone's half-angle (pattern D's).
    pub cos_half_angle: f64,
    /// The sonar's minimum range (m): a reading there is clipped, the same however
    /// near the obstacle is, so a steady one says nothing about sliding.
    pub min_range: f64,
}

impl Placed {
    /// Whether the echo of a reading whose reference this is cannot have come from `q`
    /// (odometry frame): `q` lay in this reading's echo cone, farther than its range by
    /// more than the tolerance.
    pub fn slid_past(&self, q: Point2<f64>, s: &Settings) -> bool {
        let v = q - Point2::from(self.pose.translation.vector);
        let d = v.norm();
        let axis = self.pose.rotation * Vector2::x();
        d > self.range_m + s.tolerance && v.dot(&axis) >= s.cos_half_angle * d
    }
}

/// One sensor's recent readings, and the reference its latest is judged against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track {
    past: [Option<Placed>; HISTORY],
    /// The slot the next reading goes to.
    next: usize,
    reference: Option<Placed>,
}

impl Default for Track {
    fn default() -> Self {
        Self {
            past: [None; HISTORY],
            next: 0,
            reference: None,
        }
    }
}

impl Track {
    /// Takes the sensor's new reading and returns its reference: the newest earlier
    /// reading at least `distance` from it, if every reading since (that one included)
    /// lies within the window and within the tolerance of the new range. Then the
    /// echo slides along with the platform, and the points of its arc that
    /// [`Placed::slid_past`] names are not its source. None when the rule is off.
    pub fn take(&mut self, now: Placed, s: &Settings) -> Option<Placed> {
        self.reference = self.find(&now, s);
        self.past[self.next] = Some(now);
        self.next = (self.next + 1) % HISTORY;
        self.reference
    }

    /// The reference of the latest reading ([`Track::take`]).
    pub fn reference(&self) -> Option<Placed> {
        self.reference
    }

    fn find(&self, now: &Placed, s: &Settings) -> Option<Placed> {
        if s.distance.is_nan() || s.distance <= 0.0 || now.range_m <= s.min_range {
            return None;
        }
        let here = now.pose.translation.vector;
        for back in 1..=HISTORY {
            let k = self.past[(self.next + HISTORY - back) % HISTORY]?;
            if now.stamp_ns.saturating_sub(k.stamp_ns) > s.window_ns
                || (k.range_m - now.range_m).abs() > s.tolerance
            {
                return None;
            }
            if (here - k.pose.translation.vector).norm() >= s.distance {
                return Some(k);
            }
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Isometry2;

    const MS: u64 = 1_000_000;

    fn settings() -> Settings {
        Settings {
            distance: 0.3,
            tolerance: 0.05,
            window_ns: 2_000 * MS,
            cos_half_angle: 40f64.to_radians().cos(),
            min_range: 0.1524,
        }
    }

    /// A sensor facing +x at `x`, reading `range_m` at `t_ms`.
    fn at(x: f64, range_m: f64, t_ms: u64) -> Placed {
        Placed {
            range_m,
            stamp_ns: t_ms * MS,
            pose: Isometry2::translation(x, 0.0),
        }
    }

    #[test]
    fn a_range_that_stays_while_the_sensor_travels_slides() {
        let s = settings();
        let mut track = Track::default();
        // 1/16 m every 100 ms, the range 1 m ± 2 cm: a wall slid along.
        let mut reference = None;
        for i in 0..10u64 {
            let r = 1.0 + if i % 2 == 0 { 0.02 } else { -0.02 };
            reference = track.take(at(i as f64 / 16.0, r, 100 * i), &s);
            // Until the sensor has travelled 0.3 m there is nothing to judge against.
            assert_eq!(reference.is_some(), i >= 5, "{i}");
        }
        // The reference is the newest reading at least 0.3 m back: at 0.25 m, 5/16 m
        // behind the sensor at 9/16 m.
        let k = reference.unwrap();
        assert_eq!(k.pose.translation.x, 0.25);
        assert_eq!(track.reference(), Some(k));
        let here = Point2::new(9.0 / 16.0, 0.0);
        // The arc's middle, 1 m ahead now, was 1.31 m from the reference: not the source.
        assert!(k.slid_past(here + Vector2::new(1.0, 0.0), &s));
        // Nor is the arc's edge at 40°, on the wall: the wall's nearest point has slid
        // along with the sensor, and this one was 1.26 m away then.
        let edge = 40f64.to_radians();
        assert!(k.slid_past(here + Vector2::new(edge.cos(), edge.sin()), &s));
        // What was within the old range, give or take the tolerance, may be the source.
        assert!(!k.slid_past(Point2::new(0.25 + 1.06, 0.0), &s));
        // Behind the reference's cone it says nothing.
        assert!(!k.slid_past(Point2::new(0.25, -2.0), &s));
    }

    #[test]
    fn a_shrinking_a_jumping_or_a_standing_range_does_not_slide() {
        let s = settings();
        // Closing in on something ahead: the range shrinks as the sensor moves.
        let mut ahead = Track::default();
        for i in 0..10u64 {
            let x = 0.05 * i as f64;
            assert_eq!(ahead.take(at(x, 2.0 - x, 100 * i), &s), None);
        }
        // Someone steps in: the range drops at once.
        let mut person = Track::default();
        for i in 0..9u64 {
            person.take(at(0.05 * i as f64, 2.0, 100 * i), &s);
        }
        assert_eq!(person.take(at(0.45, 0.8, 900), &s), None);
        // Standing still: the range stays, but nothing has travelled.
        let mut standing = Track::default();
        for i in 0..20u64 {
            assert_eq!(standing.take(at(0.0, 1.0, 100 * i), &s), None);
        }
        // Touching: the range is clipped at the minimum, whatever the distance.
        let mut touching = Track::default();
        for i in 0..10u64 {
            assert_eq!(
                touching.take(at(0.05 * i as f64, 0.1524, 100 * i), &s),
                None
            );
        }
        // Readings older than the window do not count.
        let mut slow = Track::default();
        slow.take(at(0.0, 1.0, 0), &s);
        assert_eq!(slow.take(at(0.3, 1.0, 2_100), &s), None);
        // And the rule turned off judges nothing.
        let off = Settings { distance: 0.0, ..s };
        let mut track = Track::default();
        for i in 0..10u64 {
            assert_eq!(track.take(at(0.05 * i as f64, 1.0, 100 * i), &off), None);
        }
    }
}
