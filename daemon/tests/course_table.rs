//! The course's answer to the thesis's question (issue 5, item 2), on every built-in
//! scenario: with the exact model and the worst-case bearing nothing is hit; the thesis's
//! failure is reproduced by the thesis model on the beam axis; the corridor and the
//! doorway are finished with the free-space trim. Then each of the three things that
//! make it so is turned off in turn, to show it is needed: the hold (walls and the box
//! are crept into), the trim's memory (the doorway stops) and the matched trim cone
//! (the corridor stops).
//!
//! The course of the shipped configuration is run once per test binary and shared.

use hapticd::config::{BearingMode, Config, LawKind, ModelKind, TrimCone};
use hapticd::sim::scenario::Scenario;
use hapticd::sim::world::Surface;
use hapticd::tools::course::{Row, run_all};
use std::sync::OnceLock;

fn scenarios(names: &[&str]) -> Vec<Scenario> {
    names
        .iter()
        .map(|n| Scenario::builtin(n).unwrap())
        .collect()
}

fn all() -> Vec<Scenario> {
    let names = Scenario::list();
    assert!(names.len() >= 7, "{names:?}");
    names
        .iter()
        .map(|n| Scenario::builtin(n).unwrap())
        .collect()
}

/// The README, whose course section these tests keep true.
fn readme() -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("the README")
}

/// Every scenario's course with the shipped configuration, run once.
fn course() -> &'static [Row] {
    static ROWS: OnceLock<Vec<Row>> = OnceLock::new();
    ROWS.get_or_init(|| run_all(&Config::default(), &all(), 2).unwrap())
}

fn exact_worst_case(r: &Row) -> bool {
    !r.shipped && r.model == ModelKind::Exact && r.bearing == BearingMode::WorstCase
}

fn brief(rows: &[&Row]) -> String {
    rows.iter()
        .map(|r| {
            format!(
                "{} {:?} {:?} {:?} trim={} {:?}",
                r.scenario, r.surface, r.model, r.bearing, r.trim, r.law
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[test]
fn the_readme_shows_the_course_summary_as_it_is() {
    // The README shows this very summary (`hapticd course --summary`), so it cannot
    // fall behind the code.
    let readme = readme();
    let table = hapticd::tools::course::summary(course());
    assert!(
        readme.contains(table.trim_end()),
        "README.md's course table is not what the code gives; regenerate it with \
         `cargo run -p hapticd --release -- course --summary`:\n{table}"
    );
}

#[test]
fn every_run_is_scored_and_has_its_free_time() {
    let rows = course();
    // Two surfaces × seven setups (the shipped one and six references) × four laws
    // per scenario.
    assert_eq!(rows.len(), all().len() * 2 * 7 * 4);
    for r in rows {
        assert!(r.score.ticks > 0, "{}", brief(&[r]));
        // A course finished among obstacles is finished in the emptied world.
        if r.finished {
            assert!(r.free_time_s.is_some_and(|t| t > 0.0), "{}", brief(&[r]));
        }
        assert_eq!(r.free_time_ratio.is_some(), r.finished, "{}", brief(&[r]));
        // A silent oracle is a run without approaches.
        assert_eq!(r.score.oracle_silent, r.score.approaches == 0);
    }
    // A wall ahead is an approach; walls do not vanish from the truth.
    assert!(
        rows.iter()
            .filter(|r| r.scenario == "wall_head_on")
            .all(|r| !r.clear_course && r.score.oracle_mean_force_n > 0.0)
    );
    // The README's account of the shipped runs.
    let shipped: Vec<&Row> = rows.iter().filter(|r| r.shipped).collect();
    let met = shipped
        .iter()
        .filter(|r| hapticd::tools::course::goal_misses(r).is_empty())
        .count();
    assert_eq!(
        (met, shipped.len()),
        (96, 184),
        "update the README's account"
    );
    // The README gives that count twice: in its status table and in the account.
    let readme = readme();
    for claim in [
        format!(
            "({met} of {} shipped runs meet them all, below)",
            shipped.len()
        ),
        format!("meets every goal on {met} of its {} runs", shipped.len()),
    ] {
        assert!(readme.contains(&claim), "README.md does not say {claim:?}");
    }
    let hit: Vec<&str> = shipped
        .iter()
        .filter(|r| r.collided)
        .map(|r| r.scenario.as_str())
        .collect();
    // Only the smooth wall met sideways, which no cone hears (README).
    assert!(
        hit.len() == 4 && hit.iter().all(|s| *s == "sideways_to_wall"),
        "{hit:?}"
    );
    // Straight down the corridor's middle nothing is in the path; turning in place
    // beside the box, its rear corner sweeps the box.
    assert!(
        rows.iter()
            .filter(|r| r.scenario == "corridor")
            .all(|r| r.clear_course)
    );
    assert!(
        rows.iter()
            .filter(|r| r.scenario == "spin_beside_box")
            .all(|r| !r.clear_course)
    );
    // A person who steps into the path is something on the course, and the shipped
    // setup stops short of them and drives on once they have gone.
    let person: Vec<&Row> = rows
        .iter()
        .filter(|r| r.scenario == "person_steps_in")
        .collect();
    assert!(!person.is_empty() && person.iter().all(|r| !r.clear_course));
    assert!(
        person
            .iter()
            .filter(|r| r.shipped)
            .all(|r| !r.collided && r.finished),
        "{}",
        brief(&person)
    );
    // A person walking ahead: under every law the shipped map follows them and drives
    // on once they have stepped aside. Under the exponential and increasing-linear laws
    // it kept the ghost their echo left 18° off a front sensor's axis, beside the path,
    // and the platform stood before it for good (81–87 % phantom) until
    // `off_axis_fades`; no run comes near that now (at most about a fifth of a run is
    // phantom, where the disc is placed nearer than it is). The per-reading references, which keep
    // no map, all reach the goal (the README's map section).
    let walker: Vec<&Row> = rows
        .iter()
        .filter(|r| r.scenario == "person_walks_ahead")
        .collect();
    assert!(!walker.is_empty() && walker.iter().all(|r| !r.clear_course && !r.collided));
    for r in walker.iter().filter(|r| r.shipped) {
        assert!(r.finished, "{}", brief(&[*r]));
        assert!(r.score.phantom_pct < 40.0, "{}", brief(&[*r]));
    }
    let references: Vec<&Row> = walker.iter().copied().filter(|r| !r.shipped).collect();
    assert!(
        references.len() == 48 && references.iter().all(|r| r.finished),
        "{}",
        brief(&references)
    );
}

#[test]
fn exact_and_worst_case_hit_nothing_and_finish_the_corridor_and_the_doorway() {
    let rows = course();
    // The claim is about the first seven scenarios; the README names the later ones
    // that are hit, and course_goals.rs fails on every collision of the shipped setup.
    let first_seven = [
        "backing_wall",
        "corridor",
        "doorway",
        "posts",
        "spin_beside_box",
        "thesis_failure",
        "wall_head_on",
    ];
    // Without the trim the worst case hits nothing there; with it, only the smooth box
    // the platform spins beside (its echo is specular, and the trim drops what is left).
    let hits: Vec<&Row> = rows
        .iter()
        .filter(|r| first_seven.contains(&r.scenario.as_str()) && exact_worst_case(r) && r.collided)
        .collect();
    assert!(
        hits.iter()
            .all(|r| r.trim && r.scenario == "spin_beside_box" && r.surface == Surface::Smooth),
        "collided: {}",
        brief(&hits)
    );
    let thesis_axis: Vec<&Row> = rows
        .iter()
        .filter(|r| {
            r.scenario == "thesis_failure"
                && r.model == ModelKind::Thesis
                && r.bearing == BearingMode::Axis
        })
        .collect();
    assert_eq!(thesis_axis.len(), 8);
    // The thesis's failure: every law hits the post with smooth surfaces, one of four
    // with rough ones (three before the zoned laws' blends, which push from 0.2 m
    // farther out).
    assert!(
        thesis_axis
            .iter()
            .filter(|r| r.surface == Surface::Smooth)
            .all(|r| r.collided),
        "{thesis_axis:?}"
    );
    assert_eq!(thesis_axis.iter().filter(|r| r.collided).count(), 5);
    let stopped: Vec<&Row> = rows
        .iter()
        .filter(|r| {
            (r.scenario == "corridor" || r.scenario == "doorway")
                && exact_worst_case(r)
                && r.trim
                && !r.finished
        })
        .collect();
    // Except under the linear law in the doorway and the rough corridor, and the
    // staircase's in the rough corridor: their springs still stop the platform before
    // a phantom of the jambs or the scattering walls, and the hold's speed memory,
    // kept while a threat is within the horizon and while the platform stands, keeps
    // the phantom pushing back.
    assert!(
        stopped.len() <= 4
            && stopped.iter().all(|r| {
                (r.law == LawKind::Linear
                    && (r.scenario == "doorway" || r.surface == Surface::Rough))
                    || (r.law == LawKind::Staircase
                        && r.scenario == "corridor"
                        && r.surface == Surface::Rough)
            }),
        "phantom stop: {}",
        brief(&stopped)
    );
    // The trim is what finishes the corridor: without it the linear spring stops
    // in front of the phantom of the side wall.
    assert!(
        rows.iter()
            .any(|r| { r.scenario == "corridor" && exact_worst_case(r) && !r.trim && !r.finished })
    );
}

#[test]
fn without_the_hold_the_operator_creeps_into_the_wall() {
    let mut config = Config::default();
    config.collision.hold_distance = 0.0;
    let rows = run_all(&config, &scenarios(&["wall_head_on", "spin_beside_box"]), 2).unwrap();
    for scenario in ["wall_head_on", "spin_beside_box"] {
        assert!(
            rows.iter()
                .any(|r| r.scenario == scenario && exact_worst_case(r) && r.collided),
            "{scenario}"
        );
    }
}

#[test]
fn without_the_trims_memory_or_its_matched_cone_the_platform_stops_short() {
    let mut config = Config::default();
    config.collision.trim_memory = 0.0;
    let rows = run_all(&config, &scenarios(&["doorway"]), 2).unwrap();
    assert!(
        rows.iter()
            .any(|r| exact_worst_case(r) && r.trim && !r.finished)
    );
    let mut config = Config::default();
    config.collision.trim_cone = TrimCone::A;
    let rows = run_all(&config, &scenarios(&["corridor"]), 2).unwrap();
    assert!(
        rows.iter()
            .any(|r| exact_worst_case(r) && r.trim && !r.finished)
    );
    assert!(rows.iter().all(|r| !(exact_worst_case(r) && r.collided)));
}
