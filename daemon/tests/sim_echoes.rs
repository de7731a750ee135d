//! The simulator's echoes from physics (SPEC §11.1), one rule at a time, each on a
//! sensor placed by hand: smooth walls are specular, rough ones scatter, posts echo
//! along the radial line within the cone of their size, inner corners reflect straight
//! back by a second reflection, sensors fired together hear each other, and noise and
//! dropouts follow the seed.

use hapticd::config::Config;
use hapticd::sim::sensors::{Beam, EchoPath, PATTERN_SIZES_M, SonarRing};
use hapticd::sim::world::{Shape, Surface, World};
use nalgebra::{Isometry2, Point2, Rotation2, Vector2};

/// A ring of the given sensors (id, x, y, heading in degrees) on the default platform.
fn ring(sensors: &[(u8, f64, f64, f64)]) -> (Config, SonarRing) {
    let mut config = Config::default();
    let template = config.platform.sensors[0].clone();
    config.platform.sensors = sensors
        .iter()
        .map(|&(id, x, y, heading_deg)| {
            let mut s = template.clone();
            (s.id, s.x, s.y, s.heading_deg) = (id, x, y, heading_deg);
            s
        })
        .collect();
    let ring = SonarRing::new(&config);
    (config, ring)
}

/// A long wall through `at` whose normal makes `angle_deg` with the x axis.
fn wall(at: Point2<f64>, angle_deg: f64, surface: Surface) -> Shape {
    let along = Rotation2::new(angle_deg.to_radians()) * Vector2::new(0.0, 20.0);
    Shape::segment(at - along, at + along).with_surface(surface)
}

fn fire(ring: &mut SonarRing, world: &World, id: u8) -> (Option<f64>, Option<EchoPath>) {
    let e = ring.fire(world, &Isometry2::identity(), id).unwrap();
    (e.true_range_m, e.path)
}

#[test]
fn a_smooth_wall_echoes_only_along_its_normal_inside_the_beam() {
    let (config, mut ring) = ring(&[(1, 0.0, 0.0, 0.0)]);
    let half_d = config.sonar.half_angle_d_deg;
    // The wall 2 m out, its normal turned by `deg` from the sensor's axis.
    let at = |deg: f64| World::new(vec![wall(Point2::new(2.0, 0.0), deg, Surface::Smooth)]);
    for deg in [0.0, 10.0, 25.0, half_d - 1.0] {
        let (r, path) = fire(&mut ring, &at(deg), 1);
        // The perpendicular distance from the sensor to the wall's line.
        let d = 2.0 * deg.to_radians().cos();
        assert!((r.unwrap() - d).abs() < 1e-9, "{deg}°: {r:?}");
        assert_eq!(path, Some(EchoPath::Specular));
    }
    // Beyond the half-angle of a large target the wall mirrors the ping away: silence,
    // though the wall crosses the whole beam.
    for deg in [half_d + 1.0, 60.0, 80.0] {
        assert_eq!(fire(&mut ring, &at(deg), 1), (None, None), "{deg}°");
    }
}

#[test]
fn a_rough_wall_echoes_from_the_nearest_point_in_the_cone() {
    let (config, mut ring) = ring(&[(1, 0.0, 0.0, 0.0)]);
    let half_d = config.sonar.half_angle_d_deg.to_radians();
    // Normal at 60° from the axis: the wall's foot of the perpendicular is outside the
    // 40° cone, so the nearest point in the cone is on the cone's edge nearer the foot.
    let world = World::new(vec![wall(Point2::new(2.0, 0.0), 60.0, Surface::Rough)]);
    let (r, path) = fire(&mut ring, &world, 1);
    assert_eq!(path, Some(EchoPath::Scatter));
    // Along the edge ray at +40°, which meets the wall at 20° from its normal.
    let d = 2.0 * 60f64.to_radians().cos();
    let edge = d / (60f64.to_radians() - half_d).cos();
    assert!((r.unwrap() - edge).abs() < 1e-9, "{r:?} vs {edge}");
    // Square to the axis, the nearest point is the foot itself.
    let foot = World::new(vec![wall(Point2::new(2.0, 0.0), 0.0, Surface::Rough)]);
    assert!((fire(&mut ring, &foot, 1).0.unwrap() - 2.0).abs() < 1e-9);
    // Weaker with the incidence angle (Lambert: heard while r ≤ reach · cos θ): a wall
    // along the axis 3 m to the side is nearest in the cone on its edge, 4.67 m out at
    // 50° incidence, and silent; square to the axis at that range it is heard.
    let r_edge = 3.0 / (90f64.to_radians() - half_d).cos();
    assert!(r_edge > config.sim.reach_d * (90f64.to_radians() - half_d).cos());
    let beside = World::new(vec![wall(Point2::new(0.0, 3.0), 90.0, Surface::Rough)]);
    assert_eq!(fire(&mut ring, &beside, 1), (None, None));
    let square = World::new(vec![wall(Point2::new(r_edge, 0.0), 0.0, Surface::Rough)]);
    assert!((fire(&mut ring, &square, 1).0.unwrap() - r_edge).abs() < 1e-9);
}

#[test]
fn a_post_echoes_along_the_radial_line_within_the_cone_of_its_size() {
    let (config, mut ring) = ring(&[(1, 0.0, 0.0, 0.0)]);
    let beam = Beam::from_config(&config);
    let post = |deg: f64, radius: f64| {
        let c = Point2::from(Rotation2::new(deg.to_radians()) * Vector2::new(1.5, 0.0));
        World::new(vec![Shape::post(c, radius)])
    };
    // A 10 cm post on the axis and 20° off it: centre distance − radius.
    for deg in [0.0, 20.0] {
        let (r, path) = fire(&mut ring, &post(deg, 0.05), 1);
        assert!((r.unwrap() - 1.45).abs() < 1e-9, "{deg}°: {r:?}");
        assert_eq!(path, Some(EchoPath::Radial));
    }
    // A 1/4-inch dowel is heard only in pattern A's cone (10°).
    let thin = PATTERN_SIZES_M[0] / 2.0;
    assert!((beam.for_size(2.0 * thin).0.to_degrees() - 10.0).abs() < 1e-9);
    assert!(fire(&mut ring, &post(8.0, thin), 1).0.is_some());
    assert_eq!(fire(&mut ring, &post(12.0, thin), 1), (None, None));
    // ... and only as far as pattern A reaches, though a 10 cm post is heard there.
    let far = |radius: f64| {
        World::new(vec![Shape::post(
            Point2::new(config.sim.reach_a + 0.3, 0.0),
            radius,
        )])
    };
    assert_eq!(fire(&mut ring, &far(thin), 1), (None, None));
    assert!(fire(&mut ring, &far(0.05), 1).0.is_some());
    // A smooth post's edge inside the cone does not echo when its centre is outside.
    let beside = World::new(vec![Shape::post(Point2::new(1.0, 0.9), 0.3)]);
    assert_eq!(fire(&mut ring, &beside, 1), (None, None));
    // A rough one scatters from the part inside the cone.
    let rough = World::new(vec![
        Shape::post(Point2::new(1.0, 0.9), 0.3).with_surface(Surface::Rough),
    ]);
    assert_eq!(fire(&mut ring, &rough, 1).1, Some(EchoPath::Scatter));
}

#[test]
fn a_free_wall_end_diffracts_like_a_thin_dowel() {
    let (_, mut ring) = ring(&[(1, 0.0, 0.0, 0.0)]);
    // A smooth wall across the beam 1.5 m ahead, from 5° left of the axis outwards:
    // the foot of the perpendicular is off the wall, so its face is silent, but its
    // free end is heard within pattern A.
    let end = |y: f64| {
        World::new(vec![Shape::segment(
            Point2::new(1.5, y),
            Point2::new(1.5, y + 3.0),
        )])
    };
    let y = 1.5 * 5f64.to_radians().tan();
    let (r, path) = fire(&mut ring, &end(y), 1);
    assert_eq!(path, Some(EchoPath::Edge));
    assert!((r.unwrap() - 1.5f64.hypot(y)).abs() < 1e-9, "{r:?}");
    // 15° off the axis, outside pattern A's 10°: nothing.
    let y = 1.5 * 15f64.to_radians().tan();
    assert_eq!(fire(&mut ring, &end(y), 1), (None, None));
}

/// The world turned by `deg` about the sensor at the origin.
fn turned(world: &World, deg: f64) -> World {
    let t = Isometry2::rotation(deg.to_radians());
    World::new(
        world
            .shapes()
            .iter()
            .map(|s| match *s {
                Shape::Segment { a, b, surface } => {
                    Shape::segment(t * a, t * b).with_surface(surface)
                }
                Shape::Box {
                    pose,
                    half,
                    surface,
                } => Shape::boxed(
                    t * Point2::from(pose.translation.vector),
                    2.0 * half,
                    pose.rotation.angle() + deg.to_radians(),
                )
                .with_surface(surface),
                other => other,
            })
            .collect(),
    )
}

#[test]
fn an_inner_corner_reflects_straight_back_from_its_vertex() {
    let (_, mut ring) = ring(&[(1, 0.0, 0.0, 0.0)]);
    // A right-angled corner 2 m ahead, each wall at 45° to the axis: beyond the 40°
    // half-angle, so neither wall echoes on its own.
    let v = Point2::new(2.0, 0.0);
    let walls = |surface: Surface| {
        World::new(vec![
            Shape::segment(v, v + Vector2::new(-3.0, 3.0)).with_surface(surface),
            Shape::segment(v, v + Vector2::new(-3.0, -3.0)).with_surface(surface),
        ])
    };
    let (r, path) = fire(&mut ring, &walls(Surface::Smooth), 1);
    assert_eq!(path, Some(EchoPath::SecondReflection));
    // Straight back from the vertex, although each wall's perpendicular distance is
    // only 2/√2 m: the second reflection is the longer path.
    assert!((r.unwrap() - 2.0).abs() < 1e-9, "{r:?}");
    assert!(r.unwrap() > 2.0 / 2f64.sqrt() + 0.5);
    // Turned by 4° about the sensor (walls at 41° and 49°, still silent alone), the
    // corner still returns from its vertex.
    let (r, path) = fire(&mut ring, &turned(&walls(Surface::Smooth), 4.0), 1);
    assert_eq!(path, Some(EchoPath::SecondReflection));
    assert!((r.unwrap() - 2.0).abs() < 1e-9, "{r:?}");
    // Rough walls scatter from nearer points first.
    let (r, path) = fire(&mut ring, &walls(Surface::Rough), 1);
    assert_eq!(path, Some(EchoPath::Scatter));
    assert!(r.unwrap() < 2.0);
}

#[test]
fn an_outer_corner_diffracts_like_an_edge_and_is_no_retro_reflector() {
    let (_, mut ring) = ring(&[(1, 0.0, 0.0, 0.0)]);
    // A smooth box 2 m ahead with a corner pointing at the sensor (turned by 45°): its
    // faces are at 45° to the line of sight, beyond the 40° half-angle, so neither
    // echoes alone; the ping cannot go from one face to the other, which face away
    // from each other. The corner diffracts like a free wall end: pattern A.
    let half = 0.3;
    let corner = Point2::new(2.0, 0.0);
    let centre = corner + Vector2::new(half * 2f64.sqrt(), 0.0);
    let boxed = World::new(vec![
        Shape::boxed(
            centre,
            Vector2::new(2.0 * half, 2.0 * half),
            45f64.to_radians(),
        )
        .with_surface(Surface::Smooth),
    ]);
    // The outside of an L of two smooth walls meeting at the same vertex: a convex
    // corner too, though the walls are joined.
    let ell = World::new(vec![
        Shape::segment(corner, corner + Vector2::new(3.0, 3.0)).with_surface(Surface::Smooth),
        Shape::segment(corner, corner + Vector2::new(3.0, -3.0)).with_surface(Surface::Smooth),
    ]);
    for (name, world) in [("box", &boxed), ("L", &ell)] {
        let (r, path) = fire(&mut ring, world, 1);
        assert_eq!(path, Some(EchoPath::Edge), "{name} on the axis");
        assert!((r.unwrap() - 2.0).abs() < 1e-9, "{name}: {r:?}");
        // 5° off the axis, inside pattern A's 10°: still the corner's diffraction.
        assert_eq!(
            fire(&mut ring, &turned(world, 5.0), 1).1,
            Some(EchoPath::Edge)
        );
        // 20° off the axis, inside the faces' pattern D but outside pattern A: nothing.
        assert_eq!(
            fire(&mut ring, &turned(world, 20.0), 1),
            (None, None),
            "{name} 20° off the axis"
        );
    }
    // Joined walls still make inner corners (`an_inner_corner_reflects_straight_back_…`
    // for an L seen from inside): a wall ending square on another, a T, makes one on
    // each side of its stem.
    for side in [1.0, -1.0] {
        let tee = World::new(vec![
            Shape::segment(
                corner + Vector2::new(0.0, -3.0),
                corner + Vector2::new(0.0, 3.0),
            )
            .with_surface(Surface::Smooth),
            Shape::segment(corner, corner + Vector2::new(-3.0, 0.0)).with_surface(Surface::Smooth),
        ]);
        // A sensor 1 m to one side of the stem, looking at the corner, which each wall
        // faces 45° off the line of sight.
        let (_, mut beside) = self::ring(&[(1, 1.0, -side, 45.0 * side)]);
        let (r, path) = fire(&mut beside, &tee, 1);
        assert_eq!(path, Some(EchoPath::SecondReflection), "T, side {side}");
        assert!((r.unwrap() - 2f64.sqrt()).abs() < 1e-9, "{r:?}");
    }
}

#[test]
fn sensors_fired_together_hear_each_other_by_a_reflection() {
    // Two sensors 1 m apart looking in at 45°, a smooth wall 1 m ahead: each sees the
    // wall 45° off its axis, beyond the 40° cone, so neither hears its own ping.
    let (_, mut r) = ring(&[(1, 0.0, 0.5, -45.0), (3, 0.0, -0.5, 45.0)]);
    let world = World::new(vec![wall(Point2::new(1.0, 0.0), 0.0, Surface::Smooth)]);
    let pose = Isometry2::identity();
    assert_eq!(r.fire(&world, &pose, 1).unwrap().true_range_m, None);
    // Fired together, sensor 1 hears sensor 3's ping off the wall at (1, 0): half the
    // path of 2·√1.25 m.
    let both = (1 << 0) | (1 << 2);
    let e = r.fire_in_group(&world, &pose, 1, both).unwrap();
    assert_eq!(e.path, Some(EchoPath::Crosstalk));
    assert!(
        (e.true_range_m.unwrap() - 1.25f64.sqrt()).abs() < 1e-9,
        "{e:?}"
    );
    // Not fired together (sensor 3 in another group): nothing.
    let e = r.fire_in_group(&world, &pose, 1, 1 << 0).unwrap();
    assert_eq!(e.true_range_m, None);
    // And crosstalk can be switched off.
    let (mut config, _) = ring(&[(1, 0.0, 0.5, -45.0), (3, 0.0, -0.5, 45.0)]);
    config.sim.crosstalk = false;
    let mut quiet = SonarRing::new(&config);
    let e = quiet.fire_in_group(&world, &pose, 1, both).unwrap();
    assert_eq!(e.true_range_m, None);
}

#[test]
fn an_obstacle_in_between_blocks_an_echo() {
    let (_, mut ring) = ring(&[(1, 0.0, 0.0, 0.0)]);
    // A box between the sensor and the wall's foot hides the wall; the box is heard.
    let world = World::new(vec![
        wall(Point2::new(3.0, 0.0), 0.0, Surface::Smooth),
        Shape::boxed(Point2::new(1.5, 0.0), Vector2::new(0.2, 0.4), 0.0),
    ]);
    let (r, path) = fire(&mut ring, &world, 1);
    assert!((r.unwrap() - 1.4).abs() < 1e-9, "{r:?}");
    assert_eq!(path, Some(EchoPath::Specular));
}

#[test]
fn noise_and_dropouts_are_the_same_for_the_same_seed() {
    let world = World::new(vec![wall(Point2::new(2.0, 0.0), 20.0, Surface::Rough)]);
    let run = |seed: u64| {
        let (mut config, _) = ring(&[(1, 0.0, 0.0, 0.0), (3, 0.0, 0.2, 30.0)]);
        config.sim.seed = seed;
        config.sim.noise_m = 0.02;
        config.sim.dropout = 0.1;
        let mut ring = SonarRing::new(&config);
        (0..500)
            .map(|k| {
                let id = if k % 2 == 0 { 1 } else { 3 };
                ring.fire_in_group(&world, &Isometry2::identity(), id, 0b101)
                    .unwrap()
            })
            .collect::<Vec<_>>()
    };
    let a = run(7);
    assert_eq!(a, run(7));
    assert_ne!(a, run(8));
    assert!(a.iter().any(|e| !e.valid) && a.iter().any(|e| e.valid));
    let inches: std::collections::BTreeSet<u16> = a.iter().map(|e| e.inches).collect();
    assert!(inches.len() > 1, "noise changes the reading: {inches:?}");
}

#[test]
fn a_smooth_wall_square_to_a_side_of_the_platform_is_heard_by_no_sensor() {
    // The shipped ring: the side sensors look out at ±45° and ±135°, each hearing a
    // smooth wall only within pattern D's 40° of its normal, so a wall whose normal
    // lies within 5° of a side is in none of their beams (README, the course). The
    // wall 1 m beside the left side, its normal turned by `tilt` from +y.
    let config = Config::default();
    let mut ring = SonarRing::new(&config);
    let ids: Vec<u8> = config.platform.sensors.iter().map(|s| s.id).collect();
    let mut heard = |tilt: f64| {
        let beside = World::new(vec![wall(
            Point2::new(0.0, 1.283),
            90.0 + tilt,
            Surface::Smooth,
        )]);
        ids.iter()
            .filter(|&&id| fire(&mut ring, &beside, id).0.is_some())
            .copied()
            .collect::<Vec<u8>>()
    };
    for tilt in [-4.0, 0.0, 4.0] {
        assert_eq!(heard(tilt), Vec::<u8>::new(), "{tilt}°");
    }
    // Past the gap, the side sensor nearer the normal hears it along that normal.
    assert_eq!(heard(6.0), vec![5], "6°");
    assert_eq!(heard(-6.0), vec![6], "−6°");
    // The crossing side pair, 5 and 6 (firing groups A and B), would hear the square
    // wall if they were fired together: each other's ping, by way of the wall.
    let square = World::new(vec![wall(Point2::new(0.0, 1.283), 90.0, Surface::Smooth)]);
    let pair = (1 << 4) | (1 << 5);
    for id in [5, 6] {
        let e = ring
            .fire_in_group(&square, &Isometry2::identity(), id, pair)
            .unwrap();
        assert_eq!(e.path, Some(EchoPath::Crosstalk), "{id}: {e:?}");
    }
}
