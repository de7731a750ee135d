//! Dead reckoning from the twist: where the platform is now relative to where it was
//! when each reading was taken (SPEC §5), so obstacles move with the platform between
//! range frames.

use crate::collision::Twist;
use nalgebra::{Isometry2, Vector2};

/// Past twists kept so that a reading can be placed at the pose of its echo, a few
/// tens of milliseconds before the frame arrived (at 50 Hz, 0.64 s).
pub const PAST: usize = 32;

/// One stretch of constant twist: from `stamp_ns` on, at `pose`.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Segment {
    pose: Isometry2<f64>,
    twist: Twist,
    stamp_ns: u64,
}

/// The platform's pose in an arbitrary odometry frame, integrated from the twist.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Odometry {
    pose: Isometry2<f64>,
    twist: Twist,
    stamp_ns: u64,
    /// Earlier segments, newest at `past_next - 1`.
    past: [Option<Segment>; PAST],
    past_next: usize,
}

impl Default for Odometry {
    fn default() -> Self {
        Self {
            pose: Isometry2::identity(),
            twist: Twist::default(),
            stamp_ns: 0,
            past: [None; PAST],
            past_next: 0,
        }
    }
}

/// The motion of a body frame under a constant twist for `dt` seconds, in closed form.
pub fn integrate(twist: &Twist, dt: f64) -> Isometry2<f64> {
    let Twist { vx, vy, wz } = *twist;
    let turn = wz * dt;
    let (dx, dy) = if turn.abs() < 1e-6 {
        // Second-order series of the expressions below, exact to ~1e-18 there.
        (
            vx * dt - vy * turn * dt / 2.0,
            vy * dt + vx * turn * dt / 2.0,
        )
    } else {
        let (s, c) = turn.sin_cos();
        (
            (vx * s + vy * (c - 1.0)) / wz,
            (vx * (1.0 - c) + vy * s) / wz,
        )
    };
    Isometry2::new(Vector2::new(dx, dy), turn)
}

impl Odometry {
    /// The pose at `t_ns`, carrying the last twist on from its stamp. Times before the
    /// stamp give the pose at the stamp.
    pub fn pose_at(&self, t_ns: u64) -> Isometry2<f64> {
        if self.stamp_ns == 0 || t_ns <= self.stamp_ns {
            return self.pose;
        }
        let dt = (t_ns - self.stamp_ns) as f64 * 1e-9;
        self.pose * integrate(&self.twist, dt)
    }

    /// The pose at `t_ns`, also before the last twist's stamp: from the segment of
    /// constant twist that `t_ns` falls in, as far back as the kept segments go (the
    /// oldest kept pose before that).
    pub fn pose_back_at(&self, t_ns: u64) -> Isometry2<f64> {
        if t_ns >= self.stamp_ns {
            return self.pose_at(t_ns);
        }
        let mut oldest = self.pose;
        for k in 1..=PAST {
            let Some(seg) = self.past[(self.past_next + PAST - k) % PAST] else {
                break;
            };
            if seg.stamp_ns <= t_ns {
                let dt = (t_ns - seg.stamp_ns) as f64 * 1e-9;
                return seg.pose * integrate(&seg.twist, dt);
            }
            oldest = seg.pose;
        }
        oldest
    }

    /// Takes a new twist from `t_ns` on. A non-finite twist is taken as standing still.
    pub fn update(&mut self, twist: Twist, t_ns: u64) {
        if self.stamp_ns != 0 && t_ns > self.stamp_ns {
            self.past[self.past_next] = Some(Segment {
                pose: self.pose,
                twist: self.twist,
                stamp_ns: self.stamp_ns,
            });
            self.past_next = (self.past_next + 1) % PAST;
        }
        self.pose = self.pose_at(t_ns);
        self.twist = if twist.is_finite() {
            twist
        } else {
            Twist::default()
        };
        self.stamp_ns = self.stamp_ns.max(t_ns);
    }

    /// The twist in force.
    pub fn twist(&self) -> Twist {
        self.twist
    }

    /// Carries points of the base frame at `then_ns` into the base frame at `now_ns`.
    pub fn carry(&self, then_pose: &Isometry2<f64>, now_ns: u64) -> Isometry2<f64> {
        self.pose_at(now_ns).inverse() * then_pose
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Point2;

    #[test]
    fn straight_motion_moves_points_back() {
        let mut odo = Odometry::default();
        odo.update(Twist::new(0.5, 0.0, 0.0), 1_000_000_000);
        let then = odo.pose_at(1_000_000_000);
        let carried = odo.carry(&then, 3_000_000_000);
        let p = carried * Point2::new(2.0, 0.3);
        assert!((p - Point2::new(1.0, 0.3)).norm() < 1e-12);
    }

    #[test]
    fn turning_matches_the_centre_of_rotation() {
        // Turning left at 1 m radius for a quarter turn ends at (1, 1) facing +y.
        let t = Twist::new(0.5, 0.0, 0.5);
        let m = integrate(&t, std::f64::consts::PI);
        assert!((m.translation.vector - Vector2::new(1.0, 1.0)).norm() < 1e-12);
        assert!((m.rotation.angle() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        // The series and the closed form agree where they meet.
        let a = integrate(&Twist::new(0.5, 0.2, 1e-6 * 0.999), 1.0);
        let b = integrate(&Twist::new(0.5, 0.2, 1e-6 * 1.001), 1.0);
        assert!((a.translation.vector - b.translation.vector).norm() < 1e-9);
    }

    #[test]
    fn past_poses_follow_the_twists_of_their_time() {
        let mut odo = Odometry::default();
        odo.update(Twist::new(1.0, 0.0, 0.0), 1_000_000_000);
        odo.update(Twist::new(0.0, 1.0, 0.0), 2_000_000_000);
        odo.update(Twist::default(), 3_000_000_000);
        let at = |t: u64| odo.pose_back_at(t).translation.vector;
        assert!((at(1_500_000_000) - Vector2::new(0.5, 0.0)).norm() < 1e-12);
        assert!((at(2_500_000_000) - Vector2::new(1.0, 0.5)).norm() < 1e-12);
        assert!((at(4_000_000_000) - Vector2::new(1.0, 1.0)).norm() < 1e-12);
        // Before the first twist: where the odometry began.
        assert_eq!(at(500_000_000), Vector2::zeros());
    }

    #[test]
    fn a_bad_twist_stands_still() {
        let mut odo = Odometry::default();
        odo.update(Twist::new(f64::NAN, 0.0, 0.0), 1);
        assert_eq!(odo.pose_at(1_000_000_000), Isometry2::identity());
    }
}
