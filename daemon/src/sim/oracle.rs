//! The oracle (SPEC §11.2): what the feedback should have been on a tick, from the
//! truth the simulator knows instead of from the sonar.
//!
//! The shipped exact model (SPEC §7.2) is applied to the world's true shapes, at the
//! platform's true pose, with the true twist in force, under the same hold as the
//! perception ([`Hold`]: a platform at rest or creeping is judged along its last motion
//! at the hold speed, so leaning on a wall is not phantom force). The first contact
//! with each shape is found in closed form:
//! - a wall or a box edge (a segment) is first touched either by one of its endpoints
//!   reaching the footprint's outline ([`ExactPath::assess`]) or by a footprint corner
//!   reaching its interior; a corner moves on a circle about the instantaneous centre
//!   of rotation (a ray in straight motion), intersected with the segment;
//! - a box is its four edges (it cannot be inside the footprint without first
//!   crossing an edge);
//! - a round post of radius r is touched when its centre reaches the footprint grown by
//!   r: the four edges pushed out by r (within the edges' own extent) and the four
//!   circles of radius r about the corners.
//!
//! No sampling is involved, so the only error is floating point; the tests check it
//! against a brute-force sweep of the footprint through the world. The threat is the
//! shape that ranks first (`collision.rank`), and its force is the configured law,
//! scaled by the threat's presence, saturated at `haptics.f_max` ([`oracle_force`]).
//!
//! ```
//! use hapticd::collision::Twist;
//! use hapticd::config::Config;
//! use hapticd::sim::oracle::Oracle;
//! use hapticd::sim::world::{Shape, World};
//! use nalgebra::{Isometry2, Point2};
//! let world = World::new(vec![Shape::segment(Point2::new(2.0, -3.0), Point2::new(2.0, 3.0))]);
//! let mut oracle = Oracle::new(&Config::default());
//! let v = oracle.judge(&world, &Isometry2::identity(), &Twist::new(0.5, 0.0, 0.0), 0);
//! let threat = v.threat.unwrap();
//! assert!((threat.path_length_m - (2.0 - 0.293)).abs() < 1e-12);
//! assert!((v.force_n - (4.0 * 0.293 + 2.0 * 0.5)).abs() < 1e-9); // linear law
//! ```

use super::world::{Shape, World};
use crate::collision::exact::{ExactModel, ExactPath, Motion};
use crate::collision::hold::Hold;
use crate::collision::{Assessment, CollisionModel, SweptPath, Twist};
use crate::config::{Config, RankBy};
use crate::haptics::law::Law;
use crate::perception::threat::{Threat, outranks, presence};
use crate::platform::{Footprint, Platform};
use nalgebra::{Isometry2, Point2, Vector2};
use std::f64::consts::TAU;

/// What the oracle says about one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Verdict {
    /// The true threat, with the real twist's time to collision and approach speed
    /// (sensor 0: it comes from no sensor).
    pub threat: Option<Threat>,
    /// The force the law gives for it, saturated (N); 0 without a threat.
    pub force_n: f64,
}

/// The oracle of one run: the exact model, the hold, the law and the saturation of a
/// configuration.
#[derive(Debug, Clone)]
pub struct Oracle {
    model: ExactModel,
    hold: Hold,
    law: Law,
    f_max: f64,
    rank: RankBy,
    horizon_s: f64,
    taper_s: f64,
}

impl Oracle {
    /// The oracle of a (validated) configuration: its platform, `collision.rank`,
    /// `collision.hold_distance`, `haptics.law` and `haptics.f_max`. It always uses the
    /// exact model, whatever `collision.model` says: the thesis model is a reference
    /// with known errors, not the truth.
    pub fn new(config: &Config) -> Self {
        let platform = Platform::from_config(config);
        Self {
            model: ExactModel::new(platform.footprint, platform.horizon),
            hold: Hold::new(
                config.collision.hold_distance / platform.horizon,
                platform.wheel_base,
                config.collision.speed_memory,
            ),
            law: Law::from_config(&config.haptics, platform.v_max),
            f_max: config.haptics.f_max,
            rank: config.collision.rank,
            horizon_s: platform.horizon,
            taper_s: config.collision.horizon_taper,
        }
    }

    /// Judges the world with the platform at `pose` (base frame → world) under the true
    /// `twist` at `now_ns`; the hold remembers the twist's direction and speed, so call
    /// it on every tick.
    pub fn judge(
        &mut self,
        world: &World,
        pose: &Isometry2<f64>,
        twist: &Twist,
        now_ns: u64,
    ) -> Verdict {
        self.hold.observe(twist, now_ns);
        let judged = self.hold.judge(twist, now_ns);
        let path = self.model.path(&judged.twist);
        // The same presence taper as the perception's, under the judged twist, before
        // the times become the real twist's.
        let threat = true_threat(&path, world, pose, self.rank).map(|mut t| {
            t.presence = presence(t.ttc_s, self.horizon_s, self.taper_s);
            t.with_real_time(&judged)
        });
        self.hold
            .engage(threat.is_some_and(|t| t.presence > 0.0), now_ns);
        Verdict {
            threat,
            force_n: oracle_force(&self.law, self.f_max, threat.as_ref()),
        }
    }
}

/// The force for the oracle's threat: the law at its path length and approach speed,
/// scaled by its presence, within [0, f_max]; 0 without a threat or for a non-finite
/// value.
pub fn oracle_force(law: &Law, f_max: f64, threat: Option<&Threat>) -> f64 {
    let f = threat.map_or(0.0, |t| {
        law.force(t.path_length_m, t.approach_speed_mps) * t.presence
    });
    if f.is_finite() {
        f.clamp(0.0, f_max)
    } else {
        0.0
    }
}

/// The threat among the world's shapes for a prepared path, the platform at `pose`:
/// the shape in the path that ranks first by `rank`.
pub fn true_threat(
    path: &ExactPath,
    world: &World,
    pose: &Isometry2<f64>,
    rank: RankBy,
) -> Option<Threat> {
    let reach = reach_m(path);
    let mut best: Option<Assessment> = None;
    for shape in world.shapes() {
        if beyond_reach(shape, pose, &path.footprint, reach) {
            continue;
        }
        let a = shape_contact(path, shape, pose);
        if a.in_path && best.is_none_or(|b| outranks(&a, &b, rank)) {
            best = Some(a);
        }
    }
    let a = best?;
    Some(Threat {
        path_length_m: a.path_length_m?,
        ttc_s: a.ttc_s?,
        approach_speed_mps: a.approach_speed_mps?,
        contact: a.contact?,
        direction: a.direction.unwrap_or_else(Vector2::zeros),
        point: a.contact?,
        sensor: 0,
        stamp_ns: 0,
        in_contact: a.inside,
        held: false,
        presence: 1.0,
    })
}

/// How far any footprint point can travel within the horizon on this path (m).
fn reach_m(path: &ExactPath) -> f64 {
    let f = &path.footprint;
    match path.motion {
        Motion::Stationary => 0.0,
        Motion::Straight { velocity } => velocity.norm() * path.horizon,
        Motion::Arc { reach, wz, .. } => reach.1 * (wz.abs() * path.horizon).min(TAU),
    }
    .max(0.0)
        + 1e-9 * (f.front + f.back)
}

/// Whether a shape is so far from the platform that no footprint point can reach it
/// within the horizon (a cheap bound on the shape's enclosing circle).
fn beyond_reach(shape: &Shape, pose: &Isometry2<f64>, f: &Footprint, reach: f64) -> bool {
    let (centre, radius) = match *shape {
        Shape::Segment { a, b, .. } => (nalgebra::center(&a, &b), 0.5 * (b - a).norm()),
        Shape::Box { pose: bp, half, .. } => (Point2::from(bp.translation.vector), half.norm()),
        Shape::Post { centre, radius, .. } => (centre, radius),
    };
    let c = pose.inverse_transform_point(&centre);
    f.reach(c).0 - radius > reach
}

/// The first contact of the footprint with one shape on a prepared path, with the
/// platform at `pose`; [`Assessment::NEVER`] when it is never touched.
pub fn shape_contact(path: &ExactPath, shape: &Shape, pose: &Isometry2<f64>) -> Assessment {
    let f = path.footprint;
    if matches!(path.motion, Motion::Stationary) {
        return Assessment::NEVER;
    }
    if shape.overlaps(&f, pose) {
        let (_, at) = shape.nearest(&f, pose);
        return contact(path, at, 0.0, true);
    }
    let mut best = Assessment::NEVER;
    let mut keep = |a: Assessment| {
        if earlier(&a, &best) {
            best = a;
        }
    };
    match *shape {
        Shape::Segment { a, b, .. } => {
            let (a, b) = (
                pose.inverse_transform_point(&a),
                pose.inverse_transform_point(&b),
            );
            keep(path.assess(a));
            keep(path.assess(b));
            for q in f.corners() {
                keep(corner_meets_segment(path, q, a, b));
            }
        }
        Shape::Box { pose: bp, half, .. } => {
            let rel = pose.inverse() * bp;
            let corners = [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
                .map(|(sx, sy)| rel * Point2::new(sx * half.x, sy * half.y));
            for (i, &a) in corners.iter().enumerate() {
                keep(path.assess(a));
                let b = corners[(i + 1) % 4];
                for q in f.corners() {
                    keep(corner_meets_segment(path, q, a, b));
                }
            }
        }
        Shape::Post { centre, radius, .. } => {
            keep(post_contact(
                path,
                pose.inverse_transform_point(&centre),
                radius,
            ));
        }
    }
    best
}

/// Whether `a` touches before `b` (a contact with a time before none).
fn earlier(a: &Assessment, b: &Assessment) -> bool {
    match (a.ttc_s, b.ttc_s) {
        (Some(x), Some(y)) => x < y,
        (Some(x), None) => !x.is_nan(),
        _ => false,
    }
}

/// The assessment of a contact of the platform point `hit` (base frame) after `time`
/// seconds of the path's twist.
fn contact(path: &ExactPath, hit: Point2<f64>, time: f64, inside: bool) -> Assessment {
    let (speed, length) = match path.motion {
        Motion::Stationary => (0.0, 0.0),
        Motion::Straight { velocity } => (velocity.norm(), velocity.norm() * time),
        Motion::Arc { centre, wz, .. } => {
            let r = (hit - centre).norm();
            (r * wz.abs(), r * wz.abs() * time)
        }
    };
    let v = path.point_velocity(hit);
    let norm = v.norm();
    Assessment {
        in_path: time <= path.horizon,
        path_length_m: Some(length),
        ttc_s: Some(time),
        approach_speed_mps: Some(speed),
        contact: Some(hit),
        direction: (norm > 0.0).then(|| v / norm),
        inside,
    }
}

/// The motion of a point relative to the other body: platform points move with the
/// twist against the (fixed) obstacles, obstacle points against it.
#[derive(Debug, Clone, Copy)]
enum Mover {
    /// A point of the platform, seen against the world.
    Platform,
    /// A point of the world, seen from the platform.
    Obstacle,
}

/// The smallest time at which the point `m` (base frame at time 0), moving as `who`
/// on the path, reaches a point `at(·)` of a target, given the target's crossings of
/// `m`'s trajectory. Circle: the crossings' rotations about the centre in the mover's
/// sense; ray: the distances along the mover's velocity.
fn first_time(
    path: &ExactPath,
    m: Point2<f64>,
    who: Mover,
    crossings: impl Fn(&Trajectory) -> [Option<Point2<f64>>; 2],
) -> Option<f64> {
    let sign = match who {
        Mover::Platform => 1.0,
        Mover::Obstacle => -1.0,
    };
    match path.motion {
        Motion::Stationary => None,
        Motion::Straight { velocity } => {
            let d = velocity * sign;
            let speed2 = d.norm_squared();
            if speed2 == 0.0 {
                return None;
            }
            let traj = Trajectory::Ray { from: m, dir: d };
            crossings(&traj)
                .into_iter()
                .flatten()
                .map(|u| (u - m).dot(&d) / speed2)
                .filter(|t| *t >= -1e-12)
                .map(|t| t.max(0.0))
                .reduce(f64::min)
        }
        Motion::Arc { centre, wz, .. } => {
            let r = m - centre;
            let sense = sign * wz.signum();
            let traj = Trajectory::Circle {
                centre,
                radius: r.norm(),
            };
            crossings(&traj)
                .into_iter()
                .flatten()
                .map(|u| {
                    let w = u - centre;
                    let angle = (sense * (r.x * w.y - r.y * w.x)).atan2(r.dot(&w));
                    angle.rem_euclid(TAU) / wz.abs()
                })
                .reduce(f64::min)
        }
    }
}

/// The curve a point follows relative to the other body.
#[derive(Debug, Clone, Copy)]
enum Trajectory {
    /// A circle about the centre of rotation.
    Circle { centre: Point2<f64>, radius: f64 },
    /// A ray from the point along its relative velocity.
    Ray {
        from: Point2<f64>,
        dir: Vector2<f64>,
    },
}

impl Trajectory {
    /// Where the trajectory (circle, or the whole line of the ray) meets the segment
    /// a–b.
    fn meets_segment(&self, a: Point2<f64>, b: Point2<f64>) -> [Option<Point2<f64>>; 2] {
        let e = b - a;
        match *self {
            Self::Circle { centre, radius } => {
                // |a + s·e − c|² = ρ², s ∈ [0, 1].
                let ac = a - centre;
                let (qa, qb, qc) = (e.norm_squared(), 2.0 * ac.dot(&e), ac.norm_squared());
                if qa == 0.0 {
                    return [None, None];
                }
                let disc = qb * qb - 4.0 * qa * (qc - radius * radius);
                if disc.is_nan() || disc < 0.0 {
                    return [None, None];
                }
                let root = disc.sqrt();
                [(-qb - root) / (2.0 * qa), (-qb + root) / (2.0 * qa)]
                    .map(|s| (0.0..=1.0).contains(&s).then(|| a + e * s))
            }
            Self::Ray { from, dir } => {
                let denom = dir.x * e.y - dir.y * e.x;
                if denom == 0.0 {
                    return [None, None];
                }
                let af = a - from;
                let s = (af.x * dir.y - af.y * dir.x) / denom;
                [(0.0..=1.0).contains(&s).then(|| a + e * s), None]
            }
        }
    }

    /// Where the trajectory meets the circle of radius `r` about `o`.
    fn meets_circle(&self, o: Point2<f64>, r: f64) -> [Option<Point2<f64>>; 2] {
        match *self {
            Self::Circle { centre, radius } => {
                let d = o - centre;
                let dist = d.norm();
                if dist == 0.0 || dist > radius + r || dist < (radius - r).abs() {
                    return [None, None];
                }
                // The chord through both crossings is at `along` from the centre.
                let along = (dist * dist + radius * radius - r * r) / (2.0 * dist);
                let h = (radius * radius - along * along).max(0.0).sqrt();
                let (u, n) = (d / dist, Vector2::new(-d.y, d.x) / dist);
                let mid = centre + u * along;
                [Some(mid + n * h), Some(mid - n * h)]
            }
            Self::Ray { from, dir } => {
                let dn = dir.norm();
                if dn == 0.0 {
                    return [None, None];
                }
                let u = dir / dn;
                let fo = from - o;
                let b = fo.dot(&u);
                let disc = b * b - (fo.norm_squared() - r * r);
                if disc.is_nan() || disc < 0.0 {
                    return [None, None];
                }
                let root = disc.sqrt();
                [Some(from + u * (-b - root)), Some(from + u * (-b + root))]
            }
        }
    }
}

/// A footprint corner `q` reaching the interior (or an end) of the segment a–b.
fn corner_meets_segment(
    path: &ExactPath,
    q: Point2<f64>,
    a: Point2<f64>,
    b: Point2<f64>,
) -> Assessment {
    first_time(path, q, Mover::Platform, |t| t.meets_segment(a, b))
        .map_or(Assessment::NEVER, |time| contact(path, q, time, false))
}

/// A post of radius `r` centred at `p` (base frame): its centre reaching the footprint
/// grown by `r`.
fn post_contact(path: &ExactPath, p: Point2<f64>, r: f64) -> Assessment {
    let f = &path.footprint;
    let mut best = Assessment::NEVER;
    let mut keep = |a: Assessment| {
        if earlier(&a, &best) {
            best = a;
        }
    };
    // The four edges pushed out by r, each within its own extent, and the platform
    // point under the crossing (the crossing moved back by r along the normal).
    let (x0, x1, y0, y1) = (-f.back, f.front, -f.half_width, f.half_width);
    for (a, b, n) in [
        (
            Point2::new(x1 + r, y0),
            Point2::new(x1 + r, y1),
            Vector2::x(),
        ),
        (
            Point2::new(x0 - r, y0),
            Point2::new(x0 - r, y1),
            -Vector2::x(),
        ),
        (
            Point2::new(x0, y1 + r),
            Point2::new(x1, y1 + r),
            Vector2::y(),
        ),
        (
            Point2::new(x0, y0 - r),
            Point2::new(x1, y0 - r),
            -Vector2::y(),
        ),
    ] {
        let crossings = |t: &Trajectory| t.meets_segment(a, b);
        if let Some(time) = first_time(path, p, Mover::Obstacle, crossings) {
            // Where p lands on the pushed-out edge; the platform point under it is
            // r back along the edge's normal.
            let landing = landing_point(path, p, time);
            keep(contact(path, landing - n * r, time, false));
        }
    }
    for q in f.corners() {
        if let Some(time) = first_time(path, q, Mover::Platform, |t| t.meets_circle(p, r)) {
            keep(contact(path, q, time, false));
        }
    }
    best
}

/// Where an obstacle point `p` (base frame at time 0) is, in the base frame, after
/// `time` seconds of the path's twist.
fn landing_point(path: &ExactPath, p: Point2<f64>, time: f64) -> Point2<f64> {
    match path.motion {
        Motion::Stationary => p,
        Motion::Straight { velocity } => p - velocity * time,
        Motion::Arc { centre, wz, .. } => {
            centre + nalgebra::Rotation2::new(-wz * time) * (p - centre)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::perception::odometry::integrate;
    use crate::sim::rng::SplitMix64;

    const FOOT: Footprint = Footprint::THESIS;

    fn path(t: Twist) -> ExactPath {
        ExactModel::new(FOOT, 5.0).path(&t)
    }

    fn at_origin(shape: Shape, t: Twist) -> Assessment {
        shape_contact(&path(t), &shape, &Isometry2::identity())
    }

    /// Brute force: moves the footprint along the twist in steps of at most `step`
    /// metres for any of its points and returns the first time it overlaps the shape,
    /// with `Shape::overlaps` (separating axes, Liang–Barsky, the disc's distance).
    fn swept(shape: &Shape, t: &Twist, t_max: f64, step: f64) -> Option<f64> {
        let (_, far) = FOOT.reach(Point2::origin());
        let speed = t.vx.hypot(t.vy) + t.wz.abs() * far;
        let dt = step / speed;
        let n = (t_max / dt).ceil() as u64;
        (0..=n)
            .map(|k| k as f64 * dt)
            .find(|&time| shape.overlaps(&FOOT, &integrate(t, time)))
    }

    #[test]
    fn a_wall_ahead_is_reached_by_the_front_edge() {
        let wall = Shape::segment(Point2::new(2.0, -3.0), Point2::new(2.0, 3.0));
        let a = at_origin(wall, Twist::new(0.5, 0.0, 0.0));
        assert!(a.in_path);
        assert!((a.path_length_m.unwrap() - (2.0 - FOOT.front)).abs() < 1e-12);
        assert!((a.ttc_s.unwrap() - (2.0 - FOOT.front) / 0.5).abs() < 1e-12);
        assert_eq!(a.direction, Some(Vector2::x()));
    }

    #[test]
    fn a_wall_beside_a_straight_path_is_no_threat() {
        let wall = Shape::segment(Point2::new(-1.0, 0.7), Point2::new(9.0, 0.7));
        assert_eq!(
            at_origin(wall, Twist::new(0.5, 0.0, 0.0)),
            Assessment::NEVER
        );
        let world = World::new(vec![wall]);
        let mut oracle = Oracle::new(&Config::default());
        let v = oracle.judge(
            &world,
            &Isometry2::identity(),
            &Twist::new(0.5, 0.0, 0.0),
            0,
        );
        assert_eq!(v, Verdict::default());
    }

    #[test]
    fn a_post_ahead_and_a_post_at_the_corner() {
        // Straight ahead: the front edge reaches the post's near side.
        let post = Shape::post(Point2::new(1.5, 0.1), 0.05);
        let a = at_origin(post, Twist::new(0.4, 0.0, 0.0));
        assert!((a.path_length_m.unwrap() - (1.5 - 0.05 - FOOT.front)).abs() < 1e-12);
        assert!((a.contact.unwrap() - Point2::new(FOOT.front, 0.1)).norm() < 1e-12);
        // Just outside the side's line: only the front-left corner touches it, where
        // the post's circle meets the corner's line y = w/2.
        let (y, r) = (FOOT.half_width + 0.03, 0.05);
        let post = Shape::post(Point2::new(1.5, y), r);
        let a = at_origin(post, Twist::new(0.4, 0.0, 0.0));
        let expect = 1.5 - (r * r - 0.03f64.powi(2)).sqrt() - FOOT.front;
        assert!((a.path_length_m.unwrap() - expect).abs() < 1e-12, "{a:?}");
    }

    #[test]
    fn at_rest_against_a_wall_the_hold_keeps_the_force() {
        let world = World::new(vec![Shape::segment(
            Point2::new(0.6, -3.0),
            Point2::new(0.6, 3.0),
        )]);
        let mut oracle = Oracle::new(&Config::default());
        let pose = Isometry2::identity();
        let moving = oracle.judge(&world, &pose, &Twist::new(0.3, 0.0, 0.0), 0);
        assert!(moving.force_n > 0.0);
        let held = oracle.judge(&world, &pose, &Twist::default(), 1_000_000);
        let t = held.threat.expect("held");
        assert!(t.held && t.approach_speed_mps == 0.0);
        assert!((t.path_length_m - (0.6 - FOOT.front)).abs() < 1e-12);
        // Linear law at rest: the spring alone, 4·(2 − 0.307).
        assert!((held.force_n - 4.0 * (2.0 - 0.307)).abs() < 1e-9);
        // Backing away releases it.
        let away = oracle.judge(&world, &pose, &Twist::new(-0.2, 0.0, 0.0), 2_000_000);
        assert_eq!(away, Verdict::default());
    }

    /// The oracle's force before a wall 1.3 m ahead: at 0.3 m/s, then 0.1 s later at
    /// 0.15 m/s, where the wall's time to collision (6.7 s) is beyond the horizon.
    fn easing_off(speed_memory: f64) -> (f64, f64) {
        let world = World::new(vec![Shape::segment(
            Point2::new(1.3, -3.0),
            Point2::new(1.3, 3.0),
        )]);
        let mut config = Config::default();
        config.collision.speed_memory = speed_memory;
        let mut oracle = Oracle::new(&config);
        let pose = Isometry2::identity();
        let fast = oracle.judge(&world, &pose, &Twist::new(0.3, 0.0, 0.0), 0);
        let eased = oracle.judge(&world, &pose, &Twist::new(0.15, 0.0, 0.0), 100_000_000);
        (fast.force_n, eased.force_n)
    }

    #[test]
    fn an_operator_who_eases_off_before_a_wall_still_feels_it() {
        // Without the speed memory the force vanished as the operator eased off, so
        // the operator sped up and it came back: the pulse train of the course.
        let (fast, eased) = easing_off(0.0);
        assert!(fast > 3.0 && eased == 0.0, "{fast} {eased}");
        // With it the wall stays in the path, judged at the remembered speed (0.3 m/s
        // faded for 0.1 s), and only the damping falls with the real approach speed.
        let (fast, eased) = easing_off(Config::default().collision.speed_memory);
        assert!(eased > 0.8 * fast, "{fast} {eased}");
    }

    #[test]
    fn an_operator_who_crawls_towards_a_wall_feels_it_all_the_way_in() {
        // At 0.3 m/s the wall 1.3 m ahead is within the horizon; then the operator
        // creeps on at 0.05 m/s for 10 s. The remembered speed alone faded below what
        // keeps the wall within the horizon: without the engagement this force was 0
        // from 888 ms on, with the wall still ahead. While the wall is in the path the
        // memory is held, so the force never lets go and grows as the platform closes
        // in.
        let world = World::new(vec![Shape::segment(
            Point2::new(1.3, -3.0),
            Point2::new(1.3, 3.0),
        )]);
        let mut oracle = Oracle::new(&Config::default());
        let at = |x: f64| Isometry2::translation(x, 0.0);
        let first = oracle.judge(&world, &at(0.0), &Twist::new(0.3, 0.0, 0.0), 0);
        assert!(first.force_n > 3.0, "{first:?}");
        let crawl = Twist::new(0.05, 0.0, 0.0);
        let mut forces = Vec::new();
        for ms in 1..=10_000u64 {
            let x = 0.05 * ms as f64 / 1e3;
            forces.push(oracle.judge(&world, &at(x), &crawl, ms * 1_000_000).force_n);
        }
        let least = forces.iter().copied().fold(f64::INFINITY, f64::min);
        assert!(
            least > 0.5 * first.force_n,
            "{least} against {}",
            first.force_n
        );
        assert!(forces[forces.len() - 1] > forces[0], "{forces:?}");
    }

    #[test]
    fn a_wall_in_contact_is_contact_now() {
        let wall = Shape::segment(Point2::new(0.2, -3.0), Point2::new(0.2, 3.0));
        let a = at_origin(wall, Twist::new(0.3, 0.0, 0.0));
        assert!(a.inside && a.in_path && a.path_length_m == Some(0.0));
        assert_eq!(at_origin(wall, Twist::default()), Assessment::NEVER);
    }

    #[test]
    fn closed_form_matches_the_brute_force_sweep() {
        // Random segments, boxes and posts around the platform, random twists from
        // spinning in place to nearly straight, all four quadrants: the closed form
        // gives the time of first contact the sweep finds, to within its step.
        let mut rng = SplitMix64::new(7);
        let mut u = |lo: f64, hi: f64| lo + (hi - lo) * rng.uniform();
        let step = 2e-4;
        let (mut checked, mut hits) = (0, 0);
        for i in 0..1200 {
            let twist = match i % 4 {
                0 => Twist::new(u(-0.6, 0.6), 0.0, 0.0),
                1 => Twist::new(0.0, 0.0, u(-1.0, 1.0)),
                2 => Twist::new(u(-0.6, 0.6), u(-0.2, 0.2), u(-1.0, 1.0)),
                _ => Twist::new(u(-0.6, 0.6), 0.0, u(-0.05, 0.05)),
            };
            let c = Point2::new(u(-1.6, 1.6), u(-1.6, 1.6));
            let shape = match i % 3 {
                0 => {
                    let h = u(0.0, TAU);
                    let l = u(0.1, 2.0);
                    let d = Vector2::new(h.cos(), h.sin()) * l;
                    Shape::segment(c - d, c + d)
                }
                1 => Shape::boxed(c, Vector2::new(u(0.05, 1.0), u(0.05, 1.0)), u(0.0, TAU)),
                _ => Shape::post(c, u(0.02, 0.3)),
            };
            if shape.overlaps(&FOOT, &Isometry2::identity()) {
                continue;
            }
            let horizon = 5.0;
            let a = shape_contact(&path(twist), &shape, &Isometry2::identity());
            let brute = swept(&shape, &twist, horizon, step);
            checked += 1;
            let closed = a.ttc_s.filter(|t| *t <= horizon);
            match (closed, brute) {
                (Some(t), Some(b)) => {
                    hits += 1;
                    let (_, far) = FOOT.reach(Point2::origin());
                    let speed = twist.vx.hypot(twist.vy) + twist.wz.abs() * far;
                    // The sweep is late by at most one step; allow one more for the
                    // last step before the horizon.
                    assert!(
                        b >= t - 1e-9 && b - t <= 2.0 * step / speed + 1e-9,
                        "{i}: {shape:?} {twist:?}: closed {t} brute {b}"
                    );
                }
                (None, None) => {}
                (Some(t), None) => assert!(
                    t > horizon - 2.0 * step,
                    "{i}: {shape:?} {twist:?}: closed {t}, the sweep finds none"
                ),
                (None, Some(b)) => panic!("{i}: {shape:?} {twist:?}: sweep {b}, closed none"),
            }
        }
        assert!(checked > 800 && hits > 100, "{checked} {hits}");
    }
}
