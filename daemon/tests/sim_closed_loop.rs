//! The closed loop in simulated time: simulator → wire bytes → decoder → perception →
//! haptic tick → operator. It is repeatable to the bit, and it reproduces the thesis's
//! failure: the thesis model with the axis bearing lets the platform hit a post that
//! the exact model with the worst-case bearing warns of in time.

use hapticd::collision::exact::ExactModel;
use hapticd::collision::{CollisionModel, SweptPath};
use hapticd::config::{BearingMode, Config, LawKind, ModelKind, PerceptionMode};
use hapticd::platform::Platform;
use hapticd::sim::closed_loop::ClosedLoop;
use hapticd::sim::scenario::Scenario;
use hapticd::sim::world::Shape;

/// A per-reading reference: the thesis's failure is a matter of where one reading's
/// obstacle is placed in its beam (SPEC §7.3), which the evidence map does not do.
fn config(model: ModelKind, bearing: BearingMode) -> Config {
    let mut c = Config::default();
    c.perception.mode = PerceptionMode::Readings;
    c.collision.model = model;
    c.collision.bearing = bearing;
    c
}

#[test]
fn a_run_repeats_to_the_bit() {
    let mut c = Config::default();
    c.sim.noise_m = 0.02;
    c.sim.dropout = 0.05;
    c.sim.seed = 9;
    let scenario = Scenario::builtin("doorway").unwrap();
    let run = || {
        let mut l = ClosedLoop::new(&scenario, &c).unwrap();
        let mut forces = Vec::new();
        for _ in 0..5000 {
            forces.push(l.tick().magnitude_n.to_bits());
        }
        (forces, l.outcome())
    };
    let (a, oa) = run();
    let (b, ob) = run();
    assert_eq!(a, b);
    assert_eq!(oa, ob);
    assert!(oa.frames > 90 && oa.rejected == 0, "{oa:?}");
    assert!(a.iter().any(|&f| f != 0));
}

#[test]
fn the_thesis_failure_hits_with_thesis_and_axis_and_not_with_exact_and_worst_case() {
    let scenario = Scenario::builtin("thesis_failure").unwrap();
    let thesis = ClosedLoop::new(&scenario, &config(ModelKind::Thesis, BearingMode::Axis))
        .unwrap()
        .run();
    assert!(thesis.collided, "{thesis:?}");
    let exact = ClosedLoop::new(&scenario, &config(ModelKind::Exact, BearingMode::WorstCase))
        .unwrap()
        .run();
    assert!(!exact.collided, "{exact:?}");
    assert!(exact.min_clearance_m > 0.2, "{exact:?}");
    assert!(exact.peak_force_n > 4.0, "{exact:?}");
}

/// The mechanism: for seconds the post is in the platform's real path and heard by
/// sensor 7, yet the thesis model on the beam axis sees no threat; the exact model with
/// the worst-case bearing does.
#[test]
fn the_thesis_misses_the_post_off_sensor_7s_axis() {
    let scenario = Scenario::builtin("thesis_failure").unwrap();
    let Some(&Shape::Post { centre, .. }) = scenario.world.shapes().first() else {
        panic!("the scenario is one post");
    };
    let platform = Platform::from_config(&Config::default());
    let exact = ExactModel::new(platform.footprint, platform.horizon);
    let watch = |model, bearing| {
        let mut l = ClosedLoop::new(&scenario, &config(model, bearing)).unwrap();
        let (mut in_path_ms, mut warned_ms, mut first_heard_by_7) = (0, 0, None);
        for ms in 0..3500 {
            l.tick();
            let sim = l.sim();
            let post = sim.pose().inverse_transform_point(&centre);
            let real = exact.path(&sim.twist()).assess(post);
            if first_heard_by_7.is_none() && sim.echo(7).is_some_and(|e| e.true_range_m.is_some()) {
                first_heard_by_7 = Some(ms);
            }
            if real.in_path {
                in_path_ms += 1;
                warned_ms += u32::from(l.snapshot().threat.is_some());
            }
        }
        (in_path_ms, warned_ms, first_heard_by_7)
    };
    let (in_path, warned, heard) = watch(ModelKind::Thesis, BearingMode::Axis);
    assert!(heard.unwrap() < 500, "{heard:?}");
    assert!(in_path > 2500, "{in_path}");
    assert_eq!(warned, 0, "the thesis warned for {warned} of {in_path} ms");
    let (in_path, warned, _) = watch(ModelKind::Exact, BearingMode::WorstCase);
    assert!(
        warned * 2 > in_path,
        "exact warned for {warned} of {in_path} ms"
    );
}

#[test]
fn feedback_slows_the_platform_before_the_wall() {
    let scenario = Scenario::builtin("wall_head_on").unwrap();
    let c = Config::default();
    let blind = ClosedLoop::new(&scenario, &c)
        .unwrap()
        .without_feedback()
        .run();
    let felt = ClosedLoop::new(&scenario, &c).unwrap().run();
    assert!(blind.collided);
    // Stopped short, and held there: at rest the wall stays in the path (the hold), so
    // the operator does not creep into it. Since the hold keeps the remembered speed
    // while the wall is in the path, the operator stops about 0.78 m short, where the
    // linear law pushes back with about 5 N.
    assert!(felt.peak_force_n > 4.5, "{felt:?}");
    assert!(!felt.collided, "{felt:?}");
    assert!(felt.min_clearance_m > 0.1, "{felt:?}");
}

#[test]
fn the_doorway_is_passed_with_the_default_model() {
    for law in [
        LawKind::Linear,
        LawKind::Exponential,
        LawKind::IncreasingLinear,
        LawKind::Staircase,
    ] {
        let mut config = Config::default();
        config.haptics.law = law;
        let o = ClosedLoop::new(&Scenario::builtin("doorway").unwrap(), &config)
            .unwrap()
            .run();
        assert!(!o.collided && o.min_clearance_m > 0.15, "{law:?}: {o:?}");
        // The map still holds a phantom of the jambs' echoes across the opening for a
        // while (README: the course), and the linear law's spring slows the platform
        // before it: it gets through at 2.36 × its free time. It stopped there for
        // good before echoes explained by a wall (`perception.map.wall_tolerance`).
        assert!(o.goal_reached, "{law:?}: {o:?}");
    }
}

#[test]
fn the_pipeline_sees_what_the_simulator_sends() {
    let scenario = Scenario::builtin("wall_head_on").unwrap();
    // Per reading, so that each obstacle is one sensor's reading.
    let mut l =
        ClosedLoop::new(&scenario, &config(ModelKind::Exact, BearingMode::WorstCase)).unwrap();
    for _ in 0..3000 {
        l.tick();
    }
    // Driving at the wall 4.5 m ahead at cruise: no stale flags, the inner front
    // sensors see it, and the obstacles sit on the wall.
    let sample = *l.sample();
    assert_eq!(
        sample.flags
            & (ipc_types::force::flags::STALE_RANGES | ipc_types::force::flags::STALE_TWIST),
        0
    );
    let x_wall = 4.5 - l.sim().pose().translation.x;
    let ahead: Vec<_> = l
        .perception()
        .obstacles()
        .iter()
        .filter(|o| o.reading.sensor == 8 || o.reading.sensor == 9)
        .collect();
    assert_eq!(ahead.len(), 2);
    for o in ahead {
        // The reading is up to 1.5 frames old and carried along by dead reckoning.
        assert!(
            (o.point.x - x_wall).abs() < 0.1,
            "{o:?} vs wall at {x_wall}"
        );
    }
}
