//! The thesis's three errors (SPEC §7.2, §7.3), each on a scenario where the exact
//! model, checked against the brute-force sweep, gets it right and the thesis does not.

use hapticd::collision::exact::ExactModel;
use hapticd::collision::thesis::ThesisModel;
use hapticd::collision::{CollisionModel, SweptPath, Twist, sweep};
use hapticd::config::{BearingMode, Config};
use hapticd::perception::bearing::{BeamModel, Evidence};
use hapticd::perception::reading::Reading;
use hapticd::platform::Platform;
use nalgebra::Point2;

fn platform() -> Platform {
    Platform::from_config(&Config::default())
}

/// The twist whose radius of motion is the thesis's own for `vx`, turning left, so both
/// models see the same circle and differ only in how they measure.
fn thesis_twist(vx: f64) -> (Twist, f64) {
    let thesis = ThesisModel::new(&platform());
    let r = thesis.r_cor(vx);
    (Twist::new(vx, 0.0, vx.abs() / r), r)
}

fn truth(twist: &Twist, p: Point2<f64>) -> f64 {
    let f = platform().footprint;
    sweep::first_contact(&f, twist, p, 20.0, 1e-4)
        .expect("the sweep finds the contact")
        .path_length_m
}

#[test]
fn obstacles_at_the_edges_are_measured_from_the_point_that_hits() {
    let p = platform();
    let (twist, r) = thesis_twist(0.7);
    assert!((r - 2.375).abs() < 1e-3);
    let thesis = ThesisModel::new(&p).path(&twist);
    let exact = ExactModel::new(p.footprint, p.horizon).path(&twist);
    // Just ahead of the front edge: at its middle and near either corner.
    for obstacle in [
        Point2::new(0.45, 0.0),
        Point2::new(0.40, 0.25),
        Point2::new(0.35, -0.2),
    ] {
        let t = thesis.assess(obstacle);
        let e = exact.assess(obstacle);
        assert!(t.in_path && e.in_path, "{obstacle:?}");
        let (tl, el) = (t.path_length_m.unwrap(), e.path_length_m.unwrap());
        assert!((el - truth(&twist, obstacle)).abs() < 1e-3, "{obstacle:?}");
        // The thesis counts the stretch from the centre-of-rotation line to the edge.
        assert!(tl - el > 0.15, "{obstacle:?}: thesis {tl}, exact {el}");
    }
}

#[test]
fn the_swinging_rear_corner_is_a_short_arc_not_a_full_circle() {
    let p = platform();
    let (twist, _) = thesis_twist(0.4);
    // Beside the rear-right corner, which swings outwards in a tight left turn.
    let obstacle = Point2::new(-0.35, -0.30);
    let t = ThesisModel::new(&p).path(&twist).assess(obstacle);
    let e = ExactModel::new(p.footprint, p.horizon)
        .path(&twist)
        .assess(obstacle);
    assert!(t.in_path && e.in_path);
    let (tl, el) = (t.path_length_m.unwrap(), e.path_length_m.unwrap());
    assert!(tl > 4.0, "thesis {tl}");
    assert!(el < 0.1, "exact {el}");
    assert!((el - truth(&twist, obstacle)).abs() < 1e-3);
    // The contact is the rear corner's side, not the front.
    assert!(e.contact.unwrap().x < -0.3);
}

#[test]
fn an_obstacle_off_the_beam_axis_is_missed_by_axis_and_caught_by_worst_case() {
    let config = Config::default();
    let p = Platform::from_config(&config);
    let model = ExactModel::new(p.footprint, p.horizon);
    // Turning left at a 1 m radius towards the front-left sensor 7 (30°).
    let path = model.path(&Twist::new(0.4, 0.0, 0.4));
    let sensor = p.sensor(7).unwrap();
    let half = config.sonar.half_angle(config.sonar.pattern);
    // The real obstacle sits at the left edge of the cone, 1.5 m out.
    let real = sensor.point_at(1.5, half);
    let real_hit = path.assess(real);
    assert!(real_hit.in_path);
    let reading = Reading::new(7, 1.5, 0);
    let worst = BeamModel::from_config(&config);
    assert_eq!(worst.mode, BearingMode::WorstCase);
    let axis = BeamModel {
        mode: BearingMode::Axis,
        ..worst.clone()
    };
    let on_axis = axis
        .obstacle(
            &p,
            &path,
            &reading,
            &Evidence::of(&p, worst.min_range, &[reading], &[]),
        )
        .unwrap();
    let caught = worst
        .obstacle(
            &p,
            &path,
            &reading,
            &Evidence::of(&p, worst.min_range, &[reading], &[]),
        )
        .unwrap();
    assert!(!on_axis.assessment.in_path, "{on_axis:?}");
    assert!(caught.assessment.in_path, "{caught:?}");
    assert!(caught.assessment.ttc_s.unwrap() <= real_hit.ttc_s.unwrap() + 1e-12);
}
