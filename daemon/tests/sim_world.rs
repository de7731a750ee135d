//! The simulator's world: ray casting against each shape, footprint overlap and
//! clearance, checked against hand-worked geometry and against each other.

mod common;

use common::Rng;
use hapticd::platform::Footprint;
use hapticd::sim::world::{Shape, World};
use nalgebra::{Isometry2, Point2, Vector2};
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, FRAC_PI_6};

fn footprint() -> Footprint {
    Footprint {
        front: 0.293,
        back: 0.422,
        half_width: 0.283,
    }
}

fn dir(angle: f64) -> Vector2<f64> {
    Vector2::new(angle.cos(), angle.sin())
}

#[test]
fn a_ray_hits_a_segment_where_the_lines_cross() {
    let wall = Shape::segment(Point2::new(2.0, -1.0), Point2::new(2.0, 1.0));
    let o = Point2::new(0.0, 0.0);
    assert!((wall.ray(o, dir(0.0)).unwrap() - 2.0).abs() < 1e-12);
    // 20° up: the ray meets x = 2 at y = 2·tan 20° < 1, at 2 / cos 20°.
    let a = 20f64.to_radians();
    let d = wall.ray(o, dir(a)).unwrap();
    assert!((d - 2.0 / a.cos()).abs() < 1e-12);
    // 30° up meets the line at y = 1.15, past the end.
    assert!(wall.ray(o, dir(FRAC_PI_6)).is_none());
    // 45° up meets the line at y = 2, past the end.
    assert!(wall.ray(o, dir(FRAC_PI_4)).is_none());
    // Behind the origin, and parallel.
    assert!(wall.ray(o, dir(std::f64::consts::PI)).is_none());
    assert!(wall.ray(o, dir(FRAC_PI_2)).is_none());
    // Its end point counts.
    assert!((wall.ray(Point2::new(0.0, 1.0), dir(0.0)).unwrap() - 2.0).abs() < 1e-12);
}

#[test]
fn a_ray_hits_a_turned_box_on_its_near_face() {
    // A unit box turned 45°, centred 3 m out: its corner points at the origin.
    let b = Shape::boxed(Point2::new(3.0, 0.0), Vector2::new(1.0, 1.0), FRAC_PI_4);
    let d = b.ray(Point2::origin(), dir(0.0)).unwrap();
    assert!((d - (3.0 - 0.5f64.sqrt())).abs() < 1e-12);
    // Passing above the top corner at y = 3 misses.
    assert!(b.ray(Point2::new(0.0, 0.8), dir(0.0)).is_none());
    // From inside, the hit is at 0.
    assert_eq!(b.ray(Point2::new(3.0, 0.1), dir(1.0)), Some(0.0));
    // A thick wall is a box: 0.2 m thick about x = 2, hit on its face at 1.9.
    let w = Shape::thick_wall(Point2::new(2.0, -1.0), Point2::new(2.0, 1.0), 0.2);
    assert!((w.ray(Point2::origin(), dir(0.0)).unwrap() - 1.9).abs() < 1e-12);
}

#[test]
fn a_ray_hits_a_post_on_its_surface() {
    let p = Shape::post(Point2::new(2.0, 0.5), 0.5);
    // Grazing the bottom of the post at y = 0, x = 2.
    assert!((p.ray(Point2::origin(), dir(0.0)).unwrap() - 2.0).abs() < 1e-6);
    assert!(p.ray(Point2::new(0.0, -0.01), dir(0.0)).is_none());
    // Straight at the centre: the near surface.
    let to_centre = Vector2::new(2.0, 0.5);
    let d = p.ray(Point2::origin(), to_centre.normalize()).unwrap();
    assert!((d - (to_centre.norm() - 0.5)).abs() < 1e-12);
    assert_eq!(p.ray(Point2::new(2.0, 0.6), dir(0.0)), Some(0.0));
}

#[test]
fn the_world_reports_the_nearest_hit_within_reach() {
    let world = World::new(vec![
        Shape::segment(Point2::new(5.0, -1.0), Point2::new(5.0, 1.0)),
        Shape::post(Point2::new(3.0, 0.0), 0.1),
        Shape::boxed(Point2::new(4.0, 0.0), Vector2::new(0.4, 0.4), 0.0),
    ]);
    let o = Point2::origin();
    assert!((world.ray(o, dir(0.0), 10.0).unwrap() - 2.9).abs() < 1e-12);
    assert!(world.ray(o, dir(0.0), 2.0).is_none());
    assert!(world.ray(o, dir(FRAC_PI_2), 10.0).is_none());
}

#[test]
fn overlap_and_clearance_of_the_footprint() {
    let f = footprint();
    let at = |x: f64, y: f64, h: f64| Isometry2::new(Vector2::new(x, y), h);
    let wall = Shape::segment(Point2::new(1.0, -2.0), Point2::new(1.0, 2.0));
    assert!((wall.clearance(&f, &at(0.0, 0.0, 0.0)) - 0.707).abs() < 1e-12);
    assert!(!wall.overlaps(&f, &at(0.7, 0.0, 0.0)));
    assert!(wall.overlaps(&f, &at(0.71, 0.0, 0.0)));
    // Turned by 90°, the side faces the wall: 1 − 0.283.
    assert!((wall.clearance(&f, &at(0.0, 0.0, FRAC_PI_2)) - 0.717).abs() < 1e-12);
    // A segment wholly inside the footprint overlaps.
    let inside = Shape::segment(Point2::new(-0.1, 0.0), Point2::new(0.1, 0.0));
    assert!(inside.overlaps(&f, &at(0.0, 0.0, 0.3)));
    assert_eq!(inside.clearance(&f, &at(0.0, 0.0, 0.3)), 0.0);
    // A post diagonally off the front-left corner.
    let post = Shape::post(Point2::new(0.293 + 0.3, 0.283 + 0.4), 0.1);
    assert!((post.clearance(&f, &at(0.0, 0.0, 0.0)) - 0.4).abs() < 1e-12);
    let (_, touch) = post.nearest(&f, &at(0.0, 0.0, 0.0));
    assert_eq!(touch, Point2::new(0.293, 0.283));
    // Two boxes corner to corner, the second turned by 45°.
    let b = Shape::boxed(
        Point2::new(0.293 + 0.2 + 0.5f64.sqrt(), 0.0),
        Vector2::new(1.0, 1.0),
        FRAC_PI_4,
    );
    assert!((b.clearance(&f, &at(0.0, 0.0, 0.0)) - 0.2).abs() < 1e-9);
    let (_, touch) = b.nearest(&f, &at(0.0, 0.0, 0.0));
    assert!((touch - Point2::new(0.293, 0.0)).norm() < 1e-9);
    assert!(!b.overlaps(&f, &at(0.199, 0.0, 0.0)));
    assert!(b.overlaps(&f, &at(0.201, 0.0, 0.0)));
    assert!(
        World::default()
            .clearance(&f, &at(0.0, 0.0, 0.0))
            .is_infinite()
    );
}

/// The distance from a world point to a shape, worked out independently (0 inside).
fn distance_to(shape: &Shape, p: Point2<f64>) -> f64 {
    match *shape {
        Shape::Segment { a, b, .. } => {
            let e = b - a;
            let t = ((p - a).dot(&e) / e.norm_squared()).clamp(0.0, 1.0);
            (p - (a + e * t)).norm()
        }
        Shape::Box { pose, half, .. } => {
            let q = pose.inverse_transform_point(&p);
            (q.x.abs() - half.x)
                .max(0.0)
                .hypot((q.y.abs() - half.y).max(0.0))
        }
        Shape::Post { centre, radius, .. } => ((p - centre).norm() - radius).max(0.0),
    }
}

/// Clearance and overlap agree, and the clearance is the distance between the shape
/// and the footprint's outline, on random shapes and poses: the point reported is that
/// far from the shape, and no point of the outline is nearer.
#[test]
fn clearance_is_the_gap_overlap_sees() {
    let f = footprint();
    let mut rng = Rng::new(11);
    let outline: Vec<Point2<f64>> = (0..4)
        .flat_map(|k| {
            let c = f.corners();
            let (a, b) = (c[k], c[(k + 1) % 4]);
            (0..400).map(move |i| a + (b - a) * (f64::from(i) / 400.0))
        })
        .collect();
    for case in 0..2000 {
        let pose = Isometry2::new(
            Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
            rng.range(-3.2, 3.2),
        );
        let c = Point2::new(rng.range(-3.0, 3.0), rng.range(-3.0, 3.0));
        let shape = match rng.pick(3) {
            0 => Shape::segment(
                c,
                c + Vector2::new(rng.range(-1.0, 1.0), rng.range(-1.0, 1.0)),
            ),
            1 => Shape::boxed(
                c,
                Vector2::new(rng.range(0.05, 1.0), rng.range(0.05, 1.0)),
                rng.range(-3.2, 3.2),
            ),
            _ => Shape::post(c, rng.range(0.02, 0.5)),
        };
        let (gap, touch) = shape.nearest(&f, &pose);
        let sampled = outline
            .iter()
            .map(|&q| distance_to(&shape, pose * q))
            .fold(f64::INFINITY, f64::min);
        if gap == 0.0 {
            assert!(shape.overlaps(&f, &pose), "case {case}: {shape:?}");
            continue;
        }
        assert!(!shape.overlaps(&f, &pose), "case {case}: {shape:?}");
        assert!(f.contains(touch), "case {case}");
        assert!(
            (distance_to(&shape, pose * touch) - gap).abs() < 1e-9,
            "case {case}"
        );
        assert!(sampled >= gap - 1e-9, "case {case}: {sampled} < {gap}");
        assert!(sampled <= gap + 2e-3, "case {case}: {sampled} vs {gap}");
        assert!((shape.clearance(&f, &pose) - gap).abs() < 1e-15);
    }
}
