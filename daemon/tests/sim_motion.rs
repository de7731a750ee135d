//! The simulated platform: exact motion under a constant twist, stopping at first
//! contact, clearance, and the goal.

mod common;

use common::Rng;
use hapticd::collision::Twist;
use hapticd::config::Config;
use hapticd::sim::scenario::{Leg, Scenario};
use hapticd::sim::world::{Shape, World};
use hapticd::sim::{SimError, Simulator};
use nalgebra::{Isometry2, Point2, Vector2};
use std::f64::consts::{FRAC_PI_2, PI};

const MS: u64 = 1_000_000;

fn open_field(world: World) -> Scenario {
    Scenario::from_parts(
        "field",
        Isometry2::identity(),
        world,
        vec![Leg::Drive(Point2::new(10.0, 0.0))],
        60.0,
    )
}

#[test]
fn a_constant_twist_follows_the_exact_arc() {
    // A quarter turn at 1 m radius ends at (1, 1) facing +y, whatever the step sizes.
    let twist = Twist::new(0.5, 0.0, 0.5);
    let total = (PI * 1e9).round() as u64;
    let mut rng = Rng::new(3);
    for uniform in [true, false] {
        let mut sim = Simulator::new(&open_field(World::default()), &Config::default()).unwrap();
        while sim.time_ns() < total {
            let dt = if uniform { MS } else { 1 + rng.pick(37 * MS) };
            sim.step(dt.min(total - sim.time_ns()), twist);
        }
        let p = sim.pose();
        assert!(
            (p.translation.vector - Vector2::new(1.0, 1.0)).norm() < 1e-6,
            "{p}"
        );
        assert!((p.rotation.angle() - FRAC_PI_2).abs() < 1e-6);
        assert!((sim.distance_m() - 0.5 * PI).abs() < 1e-6);
        assert!((sim.turned_rad() - FRAC_PI_2).abs() < 1e-6);
    }
    // Sideways and turning: the closed form of the odometry.
    let mut sim = Simulator::new(&open_field(World::default()), &Config::default()).unwrap();
    let twist = Twist::new(0.2, 0.1, -0.3);
    for _ in 0..2000 {
        sim.step(MS, twist);
    }
    let exact = hapticd::perception::odometry::integrate(&twist, 2.0);
    assert!((sim.pose().translation.vector - exact.translation.vector).norm() < 1e-9);
    assert!((sim.pose().rotation.angle() - exact.rotation.angle()).abs() < 1e-9);
}

#[test]
fn the_platform_stops_at_first_contact_and_stays_stopped() {
    // A wall 2 m ahead: the front edge (0.293 m) touches it at x = 1.707, t = 3.414 s.
    let wall = World::new(vec![Shape::segment(
        Point2::new(2.0, -2.0),
        Point2::new(2.0, 2.0),
    )]);
    let mut sim = Simulator::new(&open_field(wall), &Config::default()).unwrap();
    let v = 0.5;
    for _ in 0..5000 {
        let step = sim.step(MS, Twist::new(v, 0.0, 0.0));
        if sim.collided() {
            assert_eq!(step.twist, Twist::default());
        }
    }
    assert!(sim.collided() && sim.finished() && !sim.goal_reached());
    let x = sim.pose().translation.x;
    assert!((x - 1.707).abs() < 1e-6, "{x}");
    let t = sim.collision_ns().unwrap() as f64 * 1e-9;
    assert!((t - 1.707 / v).abs() < 1e-5, "{t}");
    assert!((sim.impact_speed_mps().unwrap() - v).abs() < 1e-9);
    assert_eq!(sim.min_clearance_m(), 0.0);
    assert!((sim.distance_m() - 1.707).abs() < 1e-6);
    // Backing away is refused too: once collided the platform stays put.
    sim.step(1000 * MS, Twist::new(-0.5, 0.0, 0.0));
    assert!((sim.pose().translation.x - x).abs() < 1e-12);
}

#[test]
fn spinning_beside_a_box_hits_with_the_swinging_corner() {
    // A box whose near face is 0.2 m left of the side: the rear corners (0.508 m out)
    // reach it, the front ones (0.407 m) do not.
    let world = World::new(vec![Shape::boxed(
        Point2::new(-0.2, 0.783),
        Vector2::new(1.0, 0.6),
        0.0,
    )]);
    let mut sim = Simulator::new(&open_field(world), &Config::default()).unwrap();
    assert!((sim.clearance_m() - 0.2).abs() < 1e-12);
    let w = 0.8;
    for _ in 0..10_000 {
        sim.step(MS, Twist::new(0.0, 0.0, w));
    }
    assert!(sim.collided());
    assert_eq!(sim.distance_m(), 0.0);
    // The point that hits is a corner 0.508 m from the centre of rotation.
    let corner = 0.422f64.hypot(0.283);
    assert!((sim.impact_speed_mps().unwrap() - w * corner).abs() < 1e-3);
}

#[test]
fn clearance_is_tracked_and_the_goal_is_seen() {
    let post = World::new(vec![Shape::post(Point2::new(2.0, 1.0), 0.1)]);
    let mut scenario = open_field(post);
    scenario.goal.at = Point2::new(3.0, 0.0);
    let mut sim = Simulator::new(&scenario, &Config::default()).unwrap();
    while !sim.finished() {
        sim.step(10 * MS, Twist::new(0.5, 0.0, 0.0));
    }
    assert!(sim.goal_reached() && !sim.collided());
    // The goal counts once the centre is within 0.3 m: at x = 2.7.
    let t = sim.goal_ns().unwrap() as f64 * 1e-9;
    assert!((t - 2.7 / 0.5).abs() < 1e-2, "{t}");
    // The post passes the left side (y = 0.283) at 1 − 0.1 − 0.283.
    assert!(
        (sim.min_clearance_m() - 0.617).abs() < 1e-3,
        "{}",
        sim.min_clearance_m()
    );
    // Out of time is finished too.
    let mut sim = Simulator::new(&open_field(World::default()), &Config::default()).unwrap();
    while !sim.finished() {
        sim.step(1000 * MS, Twist::default());
    }
    assert!(sim.time_ns() >= 60_000 * MS && !sim.goal_reached() && !sim.collided());
}

#[test]
fn a_bad_command_stands_still_and_a_bad_start_is_refused() {
    let mut sim = Simulator::new(&open_field(World::default()), &Config::default()).unwrap();
    sim.step(100 * MS, Twist::new(f64::NAN, 0.0, 1.0));
    assert_eq!(sim.pose(), Isometry2::identity());
    let inside = World::new(vec![Shape::post(Point2::new(0.0, 0.0), 0.1)]);
    match Simulator::new(&open_field(inside), &Config::default()) {
        Err(SimError::StartInCollision(name)) => assert_eq!(name, "field"),
        other => panic!("{other:?}"),
    }
}
