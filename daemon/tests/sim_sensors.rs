//! The simulated MB1000s: a wall at a known distance reads within an inch, in whole
//! inches; nothing in range reads 254 in; the `rays` model hears the nearest echo in
//! its cone; noise and dropouts follow the seed. The physics of each echo is in
//! `sim_echoes.rs`.

use hapticd::config::{BeamPattern, Config, EchoModel};
use hapticd::platform::Platform;
use hapticd::sim::sensors::{MAX_INCHES, MAX_RANGE_M, MIN_INCHES, SonarRing};
use hapticd::sim::world::{Shape, World};
use ipc_types::wire::pulse::{M_PER_INCH, US_PER_INCH};
use nalgebra::{Isometry2, Point2, Vector2};

/// A long wall across the beam of sensor `id` at `d` metres from its mount, square to
/// its axis.
fn wall_facing(id: u8, d: f64) -> World {
    let platform = Platform::from_config(&Config::default());
    let s = platform.sensor(id).unwrap();
    let centre = s.point_at(d, 0.0);
    let along = Vector2::new(-s.axis().y, s.axis().x) * 20.0;
    World::new(vec![Shape::segment(centre - along, centre + along)])
}

#[test]
fn a_wall_at_a_known_distance_reads_within_an_inch_in_whole_inches() {
    let config = Config::default();
    let mut ring = SonarRing::new(&config);
    for id in 1..=12u8 {
        for d in [0.2, 0.5, 1.0, 1.234, 2.5, 4.0, 6.0] {
            let world = wall_facing(id, d);
            let echo = ring.fire(&world, &Isometry2::identity(), id).unwrap();
            assert!(echo.valid);
            assert_eq!(u32::from(echo.width_us) % US_PER_INCH as u32, 0);
            assert_eq!(
                f64::from(echo.width_us) / US_PER_INCH,
                f64::from(echo.inches)
            );
            // The wall square to the axis is nearest on the axis itself.
            let truth = echo.true_range_m.unwrap();
            assert!((truth - d).abs() < 1e-9, "sensor {id} at {d}: {truth}");
            assert!(
                (echo.range_m() - d).abs() <= M_PER_INCH / 2.0 + 1e-12,
                "sensor {id} at {d}: reads {}",
                echo.range_m()
            );
        }
    }
}

#[test]
fn too_near_reads_six_inches_and_nothing_reads_254() {
    let mut ring = SonarRing::new(&Config::default());
    let near = ring
        .fire(&wall_facing(8, 0.05), &Isometry2::identity(), 8)
        .unwrap();
    assert_eq!(near.inches, MIN_INCHES);
    let empty = ring
        .fire(&World::default(), &Isometry2::identity(), 8)
        .unwrap();
    assert_eq!(empty.inches, MAX_INCHES);
    assert_eq!(empty.true_range_m, None);
    assert!(empty.valid);
    // Beyond 254 in is nothing too.
    let far = ring
        .fire(
            &wall_facing(8, MAX_RANGE_M + 0.1),
            &Isometry2::identity(),
            8,
        )
        .unwrap();
    assert_eq!((far.inches, far.true_range_m), (MAX_INCHES, None));
    // A sensor the ring does not have gives nothing.
    assert!(
        ring.fire(&World::default(), &Isometry2::identity(), 13)
            .is_none()
    );
}

#[test]
fn the_rays_model_hears_the_nearest_echo_off_its_axis() {
    // The older model, kept as `sim.echoes = "rays"`: any surface echoes from the nearest
    // ray's hit, and the cone is `sim.pattern`'s whatever the target's size. (With the
    // default physics a 10 cm post is heard in its own size's cone instead, so pattern A
    // no longer hides it: `sim_echoes.rs`.)
    let mut config = Config::default();
    config.sim.echoes = EchoModel::Rays;
    let platform = Platform::from_config(&config);
    let s7 = *platform.sensor(7).unwrap();
    // A post 25° left of sensor 7's axis, 1 m out, and a wall 3 m out on the axis.
    let post = s7.point_at(1.0, 25f64.to_radians());
    let mut shapes = wall_facing(7, 3.0).shapes().to_vec();
    shapes.push(Shape::post(post, 0.05));
    let world = World::new(shapes);
    config.sim.rays = 61; // one ray per degree over the 60° cone
    let mut ring = SonarRing::new(&config);
    let echo = ring.fire(&world, &Isometry2::identity(), 7).unwrap();
    assert!((echo.true_range_m.unwrap() - 0.95).abs() < 0.01, "{echo:?}");
    // Pattern A (10°) does not reach 25° off the axis: the wall behind is heard.
    config.sim.pattern = Some(BeamPattern::A);
    let mut narrow = SonarRing::new(&config);
    let echo = narrow.fire(&world, &Isometry2::identity(), 7).unwrap();
    assert!((echo.true_range_m.unwrap() - 3.0).abs() < 1e-9, "{echo:?}");
    // One ray is the axis alone.
    config.sim.rays = 1;
    config.sim.pattern = None;
    let mut axis = SonarRing::new(&config);
    let echo = axis.fire(&world, &Isometry2::identity(), 7).unwrap();
    assert!((echo.true_range_m.unwrap() - 3.0).abs() < 1e-9);
}

#[test]
fn the_pose_moves_the_cones() {
    let mut ring = SonarRing::new(&Config::default());
    let world = World::new(vec![Shape::segment(
        Point2::new(5.0, -5.0),
        Point2::new(5.0, 5.0),
    )]);
    // Sensor 2 looks backwards (−165°); with the platform turned round it faces the wall.
    let turned = Isometry2::new(Vector2::new(1.0, 0.0), std::f64::consts::PI);
    let echo = ring.fire(&world, &turned, 2).unwrap();
    // Its mount is at (1.42, −0.13) in the world and its axis at 15°; the ray 15° right
    // of the axis is square to the wall, 3.58 m away.
    assert!((echo.true_range_m.unwrap() - 3.58).abs() < 1e-9, "{echo:?}");
}

#[test]
fn noise_and_dropouts_follow_the_seed() {
    let world = wall_facing(8, 2.0);
    let run = |seed: u64, noise: f64, dropout: f64| {
        let mut config = Config::default();
        config.sim.seed = seed;
        config.sim.noise_m = noise;
        config.sim.dropout = dropout;
        let mut ring = SonarRing::new(&config);
        (0..2000)
            .map(|_| ring.fire(&world, &Isometry2::identity(), 8).unwrap())
            .collect::<Vec<_>>()
    };
    // Without noise every reading is the same whole inch (78.74 in → 79).
    assert!(run(1, 0.0, 0.0).iter().all(|e| e.inches == 79 && e.valid));
    let noisy = run(1, 0.05, 0.0);
    let mean = noisy.iter().map(|e| e.range_m()).sum::<f64>() / noisy.len() as f64;
    let sd = (noisy
        .iter()
        .map(|e| (e.range_m() - mean).powi(2))
        .sum::<f64>()
        / noisy.len() as f64)
        .sqrt();
    assert!((mean - 2.0).abs() < 0.005, "{mean}");
    assert!((sd - 0.05).abs() < 0.006, "{sd}");
    assert_eq!(noisy, run(1, 0.05, 0.0));
    assert_ne!(noisy, run(2, 0.05, 0.0));
    // Dropouts: invalid, width 0, at about the asked rate; the same ones with the seed.
    let lossy = run(3, 0.0, 0.2);
    let lost: Vec<usize> = (0..lossy.len()).filter(|&i| !lossy[i].valid).collect();
    assert!(lost.iter().all(|&i| lossy[i].width_us == 0));
    let rate = lost.len() as f64 / lossy.len() as f64;
    assert!((rate - 0.2).abs() < 0.03, "{rate}");
    assert_eq!(lossy, run(3, 0.0, 0.2));
    // Noise and dropouts draw separately: turning dropouts on keeps the noise sequence.
    let both = run(1, 0.05, 0.3);
    assert!(both.iter().zip(&noisy).all(|(a, b)| a.inches == b.inches));
}
