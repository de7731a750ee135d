//! The simulated 2-D world: walls (segments), boxes (rotated rectangles) and round
//! posts, in the world frame (x, y in m). It answers three questions: where a ray
//! first hits something (the sensors), whether the platform's footprint at a pose
//! overlaps anything (collision), and how far the footprint is from the nearest
//! obstacle (clearance).
//!
//! A shape may move: a [`Mover`] walks a post (a person, seen at the sensors' height
//! as a disc) through timed waypoints, and [`World::set_time`] puts every mover where
//! it is at that time, in place, so a world with movers answers the same questions at
//! the simulator's current time.
//!
//! ```
//! use hapticd::sim::world::{Shape, World};
//! use nalgebra::{Point2, Vector2};
//! let world = World::new(vec![Shape::post(Point2::new(2.0, 0.0), 0.1)]);
//! let d = world.ray(Point2::origin(), Vector2::x(), 10.0).unwrap();
//! assert!((d - 1.9).abs() < 1e-12);
//! ```

use crate::platform::Footprint;
use nalgebra::{Isometry2, Point2, UnitComplex, Vector2};
use serde::{Deserialize, Serialize};

/// Below this a ray counts as parallel to a segment (no hit).
const PARALLEL: f64 = 1e-12;

/// How a surface returns the MB1000's 42 kHz ping (SPEC §11.1).
///
/// The wavelength is 343 m/s ÷ 42 kHz ≈ 8.2 mm. A surface whose roughness is much
/// smaller than that (painted walls, doors, furniture, metal and plastic) is an
/// acoustic mirror: it reflects specularly (Kuc & Siegel 1987, "Physically based
/// simulation model for acoustic sensor robot navigation", IEEE PAMI 9(6); Leonard &
/// Durrant-Whyte 1991, "Directed Sonar Sensing for Mobile Robot Navigation", ch. 2).
/// One whose roughness is comparable to it (brick, rough plaster, fabric, foliage,
/// clothing) scatters a part of the ping back from wherever the beam falls on it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Surface {
    /// A mirror at 42 kHz: echoes only along the surface normal (specular). The
    /// default, as most indoor surfaces are smooth at an 8 mm wavelength.
    #[default]
    Smooth,
    /// Scatters: the nearest point in the beam echoes, weaker with the incidence
    /// angle.
    Rough,
}

impl Surface {
    /// Its name in scenario files: `smooth` or `rough`.
    pub fn name(self) -> &'static str {
        match self {
            Self::Smooth => "smooth",
            Self::Rough => "rough",
        }
    }
}

impl std::fmt::Display for Surface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One obstacle, with the surface it echoes with.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Shape {
    /// A wall of no thickness from `a` to `b`; both sides reflect.
    Segment {
        /// One end (m).
        a: Point2<f64>,
        /// The other end (m).
        b: Point2<f64>,
        /// How it echoes.
        surface: Surface,
    },
    /// A rectangle `|u| ≤ half.x, |v| ≤ half.y` in its own frame `pose` (solid).
    Box {
        /// The box frame in the world: centre and orientation.
        pose: Isometry2<f64>,
        /// Half the side lengths (m).
        half: Vector2<f64>,
        /// How it echoes.
        surface: Surface,
    },
    /// A solid disc.
    Post {
        /// Centre (m).
        centre: Point2<f64>,
        /// Radius (m).
        radius: f64,
        /// How it echoes.
        surface: Surface,
    },
}

impl Shape {
    /// A wall segment, [`Surface::Smooth`] (see [`Shape::with_surface`]).
    pub fn segment(a: Point2<f64>, b: Point2<f64>) -> Self {
        Self::Segment {
            a,
            b,
            surface: Surface::default(),
        }
    }

    /// A box of side lengths `size` centred at `centre`, turned by `heading` (rad);
    /// [`Surface::Smooth`].
    pub fn boxed(centre: Point2<f64>, size: Vector2<f64>, heading: f64) -> Self {
        Self::Box {
            pose: Isometry2::new(centre.coords, heading),
            half: size / 2.0,
            surface: Surface::default(),
        }
    }

    /// The same shape with this surface.
    pub fn with_surface(mut self, s: Surface) -> Self {
        match &mut self {
            Self::Segment { surface, .. }
            | Self::Box { surface, .. }
            | Self::Post { surface, .. } => *surface = s,
        }
        self
    }

    /// How it echoes.
    pub fn surface(&self) -> Surface {
        match *self {
            Self::Segment { surface, .. }
            | Self::Box { surface, .. }
            | Self::Post { surface, .. } => surface,
        }
    }

    /// A wall from `a` to `b` of the given thickness, centred on the line: a box.
    pub fn thick_wall(a: Point2<f64>, b: Point2<f64>, thickness: f64) -> Self {
        let along = b - a;
        Self::boxed(
            nalgebra::center(&a, &b),
            Vector2::new(along.norm(), thickness),
            along.y.atan2(along.x),
        )
    }

    /// A round post, [`Surface::Smooth`].
    pub fn post(centre: Point2<f64>, radius: f64) -> Self {
        Self::Post {
            centre,
            radius,
            surface: Surface::default(),
        }
    }

    /// Distance along the ray from `origin` in the unit direction `dir` to the first
    /// point of this shape, or `None` when it misses. An origin inside a solid shape
    /// hits at 0.
    pub fn ray(&self, origin: Point2<f64>, dir: Vector2<f64>) -> Option<f64> {
        match *self {
            Self::Segment { a, b, .. } => ray_segment(origin, dir, a, b),
            Self::Box { pose, half, .. } => {
                let o = pose.inverse_transform_point(&origin);
                let d = pose.inverse_transform_vector(&dir);
                ray_aabb(o, d, half)
            }
            Self::Post { centre, radius, .. } => {
                let oc = origin - centre;
                let c = oc.norm_squared() - radius * radius;
                if c <= 0.0 {
                    return Some(0.0);
                }
                let b = oc.dot(&dir);
                let disc = b * b - c;
                if disc < 0.0 {
                    return None;
                }
                let t = -b - disc.sqrt();
                (t >= 0.0).then_some(t)
            }
        }
    }

    /// Whether the footprint at `pose` (base frame → world) touches or overlaps
    /// this shape.
    pub fn overlaps(&self, footprint: &Footprint, pose: &Isometry2<f64>) -> bool {
        match *self {
            Self::Segment { a, b, .. } => {
                let (a, b) = (
                    pose.inverse_transform_point(&a),
                    pose.inverse_transform_point(&b),
                );
                segment_meets_footprint(footprint, a, b)
            }
            Self::Box { pose: bp, half, .. } => {
                let rel = pose.inverse() * bp;
                boxes_overlap(footprint, &rel, half)
            }
            Self::Post { centre, radius, .. } => {
                footprint.reach(pose.inverse_transform_point(&centre)).0 <= radius
            }
        }
    }

    /// The gap between the footprint at `pose` and this shape (m): 0 when they touch
    /// or overlap.
    pub fn clearance(&self, footprint: &Footprint, pose: &Isometry2<f64>) -> f64 {
        self.nearest(footprint, pose).0
    }

    /// The gap between the footprint at `pose` and this shape (m), and the point of the
    /// footprint's outline nearest to it (base frame). Overlapping shapes give 0 and a
    /// point of the overlap's outline, not necessarily the deepest.
    pub fn nearest(&self, footprint: &Footprint, pose: &Isometry2<f64>) -> (f64, Point2<f64>) {
        // Disjoint convex shapes are nearest at a vertex of one of them, so the candidates
        // are the shape's vertices against the rectangle and the rectangle's corners
        // against the shape.
        let on_footprint = |q: Point2<f64>| clamp_to(footprint, q);
        match *self {
            Self::Segment { a, b, .. } => {
                let (a, b) = (
                    pose.inverse_transform_point(&a),
                    pose.inverse_transform_point(&b),
                );
                let mut best = nearer(
                    (footprint.reach(a).0, on_footprint(a)),
                    (footprint.reach(b).0, on_footprint(b)),
                );
                for c in footprint.corners() {
                    best = nearer(best, (point_segment_distance(c, a, b), c));
                }
                if segment_meets_footprint(footprint, a, b) {
                    best.0 = 0.0;
                }
                best
            }
            Self::Box { pose: bp, half, .. } => {
                let rel = pose.inverse() * bp;
                let mut best = (f64::INFINITY, Point2::origin());
                for c in box_corners(&rel, half) {
                    best = nearer(best, (footprint.reach(c).0, on_footprint(c)));
                }
                for c in footprint.corners() {
                    let d = point_box_distance(rel.inverse_transform_point(&c), half);
                    best = nearer(best, (d, c));
                }
                if boxes_overlap(footprint, &rel, half) {
                    best.0 = 0.0;
                }
                best
            }
            Self::Post { centre, radius, .. } => {
                let c = pose.inverse_transform_point(&centre);
                ((footprint.reach(c).0 - radius).max(0.0), on_footprint(c))
            }
        }
    }
}

fn nearer(a: (f64, Point2<f64>), b: (f64, Point2<f64>)) -> (f64, Point2<f64>) {
    if b.0 < a.0 { b } else { a }
}

/// The point of the rectangle nearest to `q` (base frame); `q` itself inside.
fn clamp_to(f: &Footprint, q: Point2<f64>) -> Point2<f64> {
    Point2::new(
        q.x.clamp(-f.back, f.front),
        q.y.clamp(-f.half_width, f.half_width),
    )
}

/// A post that moves through timed waypoints: a person walking, say.
#[derive(Debug, Clone, PartialEq)]
pub struct Mover {
    /// Its post's index among the world's shapes.
    shape: usize,
    /// `(t, position)` in s and m, `t` strictly increasing: the post moves in a straight
    /// line at constant speed from one to the next, stands at the first before it and
    /// at the last after it.
    path: Vec<(f64, Point2<f64>)>,
}

impl Mover {
    /// Where the mover is at `t_s`.
    pub fn at(&self, t_s: f64) -> Point2<f64> {
        let (first, last) = (self.path[0], self.path[self.path.len() - 1]);
        if t_s.is_nan() || t_s <= first.0 {
            return first.1;
        }
        if t_s >= last.0 {
            return last.1;
        }
        let i = self.path.partition_point(|&(t, _)| t <= t_s);
        let ((t0, p0), (t1, p1)) = (self.path[i - 1], self.path[i]);
        p0 + (p1 - p0) * ((t_s - t0) / (t1 - t0))
    }

    /// The timed waypoints.
    pub fn path(&self) -> &[(f64, Point2<f64>)] {
        &self.path
    }
}

/// Every obstacle of a scenario.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct World {
    shapes: Vec<Shape>,
    movers: Vec<Mover>,
}

impl World {
    /// A world of these shapes, none of them moving.
    pub fn new(shapes: Vec<Shape>) -> Self {
        Self {
            shapes,
            movers: Vec::new(),
        }
    }

    /// The same world with one more post, of `radius` and `surface`, that walks `path`
    /// (`(t, position)`, at least one waypoint, `t` strictly increasing; see
    /// [`Mover`]). It stands at its first waypoint until [`World::set_time`] moves it.
    pub fn with_mover(
        mut self,
        radius: f64,
        surface: Surface,
        path: Vec<(f64, Point2<f64>)>,
    ) -> Self {
        assert!(
            !path.is_empty() && path.windows(2).all(|w| w[0].0 < w[1].0),
            "a mover's waypoints are at least one, at increasing times"
        );
        self.shapes
            .push(Shape::post(path[0].1, radius).with_surface(surface));
        self.movers.push(Mover {
            shape: self.shapes.len() - 1,
            path,
        });
        self
    }

    /// The movers.
    pub fn movers(&self) -> &[Mover] {
        &self.movers
    }

    /// Puts every mover where it is at `t_s` (s since the scenario's start). Allocates
    /// nothing; a world without movers is unchanged.
    pub fn set_time(&mut self, t_s: f64) {
        for m in &self.movers {
            if let Shape::Post { centre, .. } = &mut self.shapes[m.shape] {
                *centre = m.at(t_s);
            }
        }
    }

    /// The same world, movers and all, with each shape replaced by `f` of it (which
    /// must keep a mover's shape a post).
    pub fn map_shapes(&self, f: impl FnMut((usize, &Shape)) -> Shape) -> Self {
        Self {
            shapes: self.shapes.iter().enumerate().map(f).collect(),
            movers: self.movers.clone(),
        }
    }

    /// The shapes with their surfaces (viewers, the scoring's ground truth).
    pub fn shapes(&self) -> &[Shape] {
        &self.shapes
    }

    /// Distance to the nearest hit along the ray from `origin` in the unit direction
    /// `dir`, if one is within `max` (m).
    pub fn ray(&self, origin: Point2<f64>, dir: Vector2<f64>, max: f64) -> Option<f64> {
        self.shapes
            .iter()
            .filter_map(|s| s.ray(origin, dir))
            .filter(|&t| t <= max)
            .reduce(f64::min)
    }

    /// Whether the footprint at `pose` touches or overlaps any shape.
    pub fn overlaps(&self, footprint: &Footprint, pose: &Isometry2<f64>) -> bool {
        self.shapes.iter().any(|s| s.overlaps(footprint, pose))
    }

    /// The gap between the footprint at `pose` and the nearest shape (m); infinite in
    /// an empty world.
    pub fn clearance(&self, footprint: &Footprint, pose: &Isometry2<f64>) -> f64 {
        self.nearest(footprint, pose).0
    }

    /// The gap to the nearest shape (m) and the footprint point nearest to it (base
    /// frame); infinite and the origin in an empty world.
    pub fn nearest(&self, footprint: &Footprint, pose: &Isometry2<f64>) -> (f64, Point2<f64>) {
        self.shapes
            .iter()
            .map(|s| s.nearest(footprint, pose))
            .fold((f64::INFINITY, Point2::origin()), nearer)
    }
}

fn cross(a: Vector2<f64>, b: Vector2<f64>) -> f64 {
    a.x * b.y - a.y * b.x
}

fn ray_segment(o: Point2<f64>, d: Vector2<f64>, a: Point2<f64>, b: Point2<f64>) -> Option<f64> {
    let e = b - a;
    let denom = cross(d, e);
    if denom.abs() < PARALLEL {
        return None;
    }
    let ao = a - o;
    let t = cross(ao, e) / denom;
    let u = cross(ao, d) / denom;
    (t >= 0.0 && (0.0..=1.0).contains(&u)).then_some(t)
}

/// Slab test of a ray against the box `|x| ≤ half.x, |y| ≤ half.y`.
fn ray_aabb(o: Point2<f64>, d: Vector2<f64>, half: Vector2<f64>) -> Option<f64> {
    let mut t0 = 0.0f64;
    let mut t1 = f64::INFINITY;
    for (o, d, h) in [(o.x, d.x, half.x), (o.y, d.y, half.y)] {
        if d.abs() < PARALLEL {
            if o.abs() > h {
                return None;
            }
            continue;
        }
        let (a, b) = ((-h - o) / d, (h - o) / d);
        t0 = t0.max(a.min(b));
        t1 = t1.min(a.max(b));
        if t0 > t1 {
            return None;
        }
    }
    Some(t0)
}

/// Whether the segment a→b (base frame) meets the footprint rectangle: Liang–Barsky
/// clipping.
fn segment_meets_footprint(f: &Footprint, a: Point2<f64>, b: Point2<f64>) -> bool {
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-d.x, a.x + f.back),
        (d.x, f.front - a.x),
        (-d.y, a.y + f.half_width),
        (d.y, f.half_width - a.y),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return false;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
            if t0 > t1 {
                return false;
            }
        }
    }
    true
}

fn point_segment_distance(p: Point2<f64>, a: Point2<f64>, b: Point2<f64>) -> f64 {
    let e = b - a;
    let len2 = e.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&e) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + e * t)).norm()
}

/// Distance from `p` (box frame) to the box `|x| ≤ half.x, |y| ≤ half.y`; 0 inside.
fn point_box_distance(p: Point2<f64>, half: Vector2<f64>) -> f64 {
    let dx = (p.x.abs() - half.x).max(0.0);
    let dy = (p.y.abs() - half.y).max(0.0);
    dx.hypot(dy)
}

/// The corners of a box whose frame is `rel` in the base frame.
fn box_corners(rel: &Isometry2<f64>, half: Vector2<f64>) -> [Point2<f64>; 4] {
    [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)]
        .map(|(sx, sy)| rel * Point2::new(sx * half.x, sy * half.y))
}

/// Separating-axis test of the footprint against a box whose frame is `rel` in the
/// base frame; touching counts as overlapping.
fn boxes_overlap(f: &Footprint, rel: &Isometry2<f64>, half: Vector2<f64>) -> bool {
    let fc = Point2::new((f.front - f.back) / 2.0, 0.0);
    let fh = Vector2::new((f.front + f.back) / 2.0, f.half_width);
    let r: UnitComplex<f64> = rel.rotation;
    let (u, v) = (r * Vector2::x(), r * Vector2::y());
    let t = Point2::from(rel.translation.vector) - fc;
    let axes = [Vector2::x(), Vector2::y(), u, v];
    axes.iter().all(|axis| {
        let fr = fh.x * axis.x.abs() + fh.y * axis.y.abs();
        let br = half.x * u.dot(axis).abs() + half.y * v.dot(axis).abs();
        t.dot(axis).abs() <= fr + br
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_mover_walks_its_waypoints_and_stands_at_the_ends() {
        let mut world = World::new(vec![Shape::segment(
            Point2::new(5.0, -1.0),
            Point2::new(5.0, 1.0),
        )])
        .with_mover(
            0.2,
            Surface::Rough,
            vec![
                (1.0, Point2::new(2.0, 1.0)),
                (2.0, Point2::new(2.0, 0.0)),
                (4.0, Point2::new(3.0, 0.0)),
            ],
        );
        let centre = |w: &World| match w.shapes()[1] {
            Shape::Post {
                centre,
                radius,
                surface,
            } => {
                assert_eq!((radius, surface), (0.2, Surface::Rough));
                centre
            }
            other => panic!("{other:?}"),
        };
        for (t, x, y) in [
            (0.0, 2.0, 1.0),
            (1.0, 2.0, 1.0),
            (1.5, 2.0, 0.5),
            (2.0, 2.0, 0.0),
            (3.0, 2.5, 0.0),
            (9.0, 3.0, 0.0),
            (f64::NAN, 2.0, 1.0),
        ] {
            world.set_time(t);
            let c = centre(&world);
            assert!((c - Point2::new(x, y)).norm() < 1e-12, "at {t}: {c}");
        }
        // The ray from the origin along x meets the person while they stand in it, and
        // the wall once they have gone.
        world.set_time(3.0);
        assert!((world.ray(Point2::origin(), Vector2::x(), 10.0).unwrap() - 2.3).abs() < 1e-9);
        world.set_time(0.0);
        assert!((world.ray(Point2::origin(), Vector2::x(), 10.0).unwrap() - 5.0).abs() < 1e-9);
        // Surfaces can be changed without losing the mover.
        let smooth = world.map_shapes(|(_, s)| s.with_surface(Surface::Smooth));
        assert_eq!(smooth.movers(), world.movers());
    }

    fn footprint() -> Footprint {
        Footprint {
            front: 0.293,
            back: 0.422,
            half_width: 0.283,
        }
    }

    #[test]
    fn rays_hit_each_shape() {
        let o = Point2::origin();
        let seg = Shape::segment(Point2::new(2.0, -1.0), Point2::new(2.0, 1.0));
        assert!((seg.ray(o, Vector2::x()).unwrap() - 2.0).abs() < 1e-12);
        assert!(seg.ray(o, -Vector2::x()).is_none());
        assert!(seg.ray(o, Vector2::y()).is_none());
        let b = Shape::boxed(Point2::new(3.0, 0.0), Vector2::new(1.0, 1.0), 0.0);
        assert!((b.ray(o, Vector2::x()).unwrap() - 2.5).abs() < 1e-12);
        assert_eq!(b.ray(Point2::new(3.0, 0.1), Vector2::y()), Some(0.0));
        let p = Shape::post(Point2::new(0.0, 2.0), 0.5);
        assert!((p.ray(o, Vector2::y()).unwrap() - 1.5).abs() < 1e-12);
        assert!(p.ray(o, Vector2::x()).is_none());
    }

    #[test]
    fn overlap_and_clearance_agree() {
        let f = footprint();
        let at = |x: f64| Isometry2::new(Vector2::new(x, 0.0), 0.0);
        let wall = Shape::segment(Point2::new(1.0, -2.0), Point2::new(1.0, 2.0));
        assert!((wall.clearance(&f, &at(0.0)) - (1.0 - 0.293)).abs() < 1e-12);
        assert!(!wall.overlaps(&f, &at(0.0)));
        assert!(wall.overlaps(&f, &at(0.8)));
        assert_eq!(wall.clearance(&f, &at(0.8)), 0.0);
        // A box turned by 45° whose corner points at the platform's front.
        let b = Shape::boxed(
            Point2::new(1.0 + 0.5f64.sqrt(), 0.0),
            Vector2::new(1.0, 1.0),
            std::f64::consts::FRAC_PI_4,
        );
        assert!((b.clearance(&f, &at(0.0)) - (1.0 - 0.293)).abs() < 1e-9);
        assert!(!b.overlaps(&f, &at(0.7)));
        assert!(b.overlaps(&f, &at(0.71)));
        let p = Shape::post(Point2::new(0.0, 1.0), 0.2);
        assert!((p.clearance(&f, &at(0.0)) - (1.0 - 0.2 - 0.283)).abs() < 1e-12);
        assert!(p.overlaps(&f, &Isometry2::new(Vector2::new(0.0, 0.6), 0.0)));
    }
}
