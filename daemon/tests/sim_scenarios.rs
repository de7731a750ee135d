//! The built-in scenarios: they load, they are physically sensible, and the operator
//! drives each one with no force felt. Without feedback the corridor, the doorway and
//! the field of posts are completed; the wall ahead, the wall behind, the box beside the
//! spin, the thesis's post and the person walking ahead are hit (that is what they are
//! for).

use hapticd::config::Config;
use hapticd::platform::Platform;
use hapticd::sim::Simulator;
use hapticd::sim::closed_loop::ClosedLoop;
use hapticd::sim::scenario::{BUILTIN_DIR, Leg, Scenario, ScenarioError};
use hapticd::sim::world::Shape;
use std::path::Path;

/// What each built-in scenario does with no feedback: completed (true) or hit (false).
const WITHOUT_FEEDBACK: [(&str, bool); 8] = [
    ("backing_wall", false),
    ("corridor", true),
    ("doorway", true),
    // The platform overtakes them: they walk at half its speed.
    ("person_walks_ahead", false),
    ("posts", true),
    ("spin_beside_box", false),
    ("thesis_failure", false),
    ("wall_head_on", false),
];

#[test]
fn every_built_in_scenario_loads_under_its_own_name() {
    let names = Scenario::list();
    for (name, _) in WITHOUT_FEEDBACK {
        assert!(
            names.iter().any(|n| n == name),
            "{name} missing from {names:?}"
        );
    }
    let config = Config::default();
    for name in &names {
        let s = Scenario::builtin(name).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(&s.name, name);
        assert!(!s.description.is_empty(), "{name}");
        assert!(!s.course.is_empty() && s.time_limit_s > 0.0, "{name}");
        // The platform starts clear of everything.
        Simulator::new(&s, &config).unwrap_or_else(|e| panic!("{e}"));
    }
}

#[test]
fn with_no_force_the_operator_completes_or_hits_as_documented() {
    let config = Config::default();
    for (name, completes) in WITHOUT_FEEDBACK {
        let scenario = Scenario::builtin(name).unwrap();
        let o = ClosedLoop::new(&scenario, &config)
            .unwrap()
            .without_feedback()
            .run();
        assert!(o.goal_reached != o.collided, "{name}: {o:?}");
        assert_eq!(o.goal_reached, completes, "{name}: {o:?}");
        assert_eq!(o.rejected, 0);
        if !completes {
            // Hit at speed: these courses run into their obstacle.
            assert!(o.impact_speed_mps.unwrap() > 0.25, "{name}: {o:?}");
        }
    }
}

#[test]
fn the_corridor_and_the_doorway_leave_realistic_margins() {
    let platform = Platform::from_config(&Config::default());
    let width = 2.0 * platform.footprint.half_width;
    let walls = |name: &str| {
        let s = Scenario::builtin(name).unwrap();
        s.world
            .shapes()
            .iter()
            .filter_map(|sh| match sh {
                Shape::Segment { a, b, .. } => Some((*a, *b)),
                Shape::Box { pose, half, .. } => {
                    // Thick walls: the face-to-face gap is what counts.
                    let c = pose.translation.vector;
                    Some((
                        nalgebra::Point2::new(c.x, c.y - half.y.max(half.x)),
                        nalgebra::Point2::new(c.x, c.y + half.y.max(half.x)),
                    ))
                }
                Shape::Post { .. } => None,
            })
            .collect::<Vec<_>>()
    };
    // Corridor: two side walls at y = ±w/2.
    let c = walls("corridor");
    let corridor = (c[0].0.y - c[1].0.y).abs();
    assert!((1.2..=1.6).contains(&corridor), "{corridor}");
    assert!(corridor - width > 0.6);
    // Doorway: the opening between the two wall pieces of the dividing wall.
    let d = walls("doorway");
    let opening = d[1].0.y - d[0].1.y;
    assert!((0.9..=1.0).contains(&opening), "{opening}");
    assert!(opening - width > 0.3);
}

#[test]
fn a_scenario_folder_can_be_given_at_run_time() {
    let dir = std::env::temp_dir().join(format!("hapticd-sim-scenarios-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = "name = \"mine\"\ndescription = \"d\"\ntime_limit = 5.0\n\
                start = { x = 0.0, y = 0.0 }\ncourse = [{ spin_deg = -90.0 }]\n";
    std::fs::write(dir.join("mine.toml"), text).unwrap();
    let s = Scenario::builtin_in(&dir, "mine").unwrap();
    assert_eq!(s.course, vec![Leg::Spin(-std::f64::consts::FRAC_PI_2)]);
    assert_eq!(Scenario::list_in(&dir), vec!["mine".to_string()]);
    // A path is taken as a file, a name is looked up in the folder.
    let path = dir.join("mine.toml");
    assert_eq!(Scenario::resolve(path.to_str().unwrap(), None).unwrap(), s);
    assert_eq!(Scenario::resolve("mine", Some(&dir)).unwrap(), s);
    let mut config = Config::default();
    config.sim.scenario = "mine".into();
    config.sim.scenario_dir = dir.display().to_string();
    assert_eq!(Scenario::from_config(&config.sim).unwrap(), s);
    match Scenario::builtin_in(&dir, "nope") {
        Err(ScenarioError::Unknown { available, .. }) => assert_eq!(available, "mine"),
        other => panic!("{other:?}"),
    }
    std::fs::remove_dir_all(&dir).unwrap();
    // The compiled-in folder is the repository's.
    assert!(Path::new(BUILTIN_DIR).join("corridor.toml").is_file());
    assert!(matches!(
        Scenario::load(Path::new("/nonexistent/x.toml")),
        Err(ScenarioError::Read { .. })
    ));
}

#[test]
fn a_bad_scenario_names_its_key() {
    let base = "name = \"t\"\ntime_limit = 5.0\nstart = { x = 0.0, y = 0.0 }\n";
    let key = |extra: &str| match Scenario::from_toml_str(&format!("{base}{extra}"), "t.toml") {
        Err(ScenarioError::Invalid { key, reason, .. }) => (key, reason),
        other => panic!("{other:?}"),
    };
    assert_eq!(key("course = []\n").0, "course");
    assert_eq!(
        key(
            "course = [{ drive = [1.0, 0.0] }]\nwalls = [{ from = [0.0, 1.0], to = [0.0, 1.0] }]\n"
        )
        .0,
        "walls[0].to"
    );
    assert_eq!(key("course = [{ drive = [1.0, 0.0] }]\nboxes = [{ centre = [2.0, 2.0], size = [0.0, 1.0] }]\n").0, "boxes[0].size");
    assert_eq!(
        key("course = [{ spin_deg = 0.0 }]\n").0,
        "course[0].spin_deg"
    );
    assert_eq!(
        key("course = [{ drive = [1.0, 0.0], seconds = 2.0 }]\n").0,
        "course[0].seconds"
    );
    assert_eq!(
        key("course = [{ drive = [1.0, 0.0] }]\ngoal = { radius = -1.0 }\n").0,
        "goal.radius"
    );
    let typo = "name = \"t\"\ntime_limit = 5.0\nstart = { x = 0.0, y = 0.0, heading = 3.0 }\n\
                course = [{ drive = [1.0, 0.0] }]\n";
    match Scenario::from_toml_str(typo, "t.toml") {
        Err(e @ ScenarioError::Invalid { .. }) => {
            assert!(
                e.to_string()
                    .starts_with("scenario t.toml: start.heading: "),
                "{e}"
            )
        }
        other => panic!("{other:?}"),
    }
    let (k, reason) = key("course = [{ drive = [1.0] }]\n");
    assert_eq!(k, "course[0].drive", "{reason}");
    let (k, reason) = key("course = [{ drive = [1.0, 0.0] }]\ntime_limit = 3.0\n");
    assert_eq!(k, "", "{reason}");
    assert!(reason.contains("TOML"), "{reason}");
}
