//! The course's answer to the thesis's question (issue 5, item 2), on every built-in
//! scenario: with the exact model and the worst-case bearing nothing is hit; the thesis's
//! failure is reproduced by the thesis model on the beam axis; the corridor and the
//! doorway are finished with the free-space trim. Then each of the three things that
//! make it so is turned off in turn, to show it is needed: the hold (walls and the box
//! are crept into), the trim's memory (the doorway stops) and the matched trim cone
//! (the corridor stops).

use hapticd::config::{BearingMode, Config, ModelKind, PerceptionMode, TrimCone};
use hapticd::course::{Row, run_all};
use hapticd::sim::scenario::Scenario;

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

/// The per-reading reference of the exact model and the worst case (the map's rows
/// have their own column).
fn exact_worst_case(r: &Row) -> bool {
    r.mode == PerceptionMode::Readings
        && r.model == ModelKind::Exact
        && r.bearing == BearingMode::WorstCase
}

fn brief(rows: &[&Row]) -> String {
    rows.iter()
        .map(|r| {
            format!(
                "{} {:?} {:?} trim={} {:?}",
                r.scenario, r.model, r.bearing, r.trim, r.law
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

#[test]
fn exact_and_worst_case_hit_nothing_and_finish_the_corridor_and_the_doorway() {
    let rows = run_all(&Config::default(), &all(), 2).unwrap();
    let hits: Vec<&Row> = rows
        .iter()
        .filter(|r| exact_worst_case(r) && r.collided)
        .collect();
    assert!(hits.is_empty(), "collided: {}", brief(&hits));
    let thesis_axis: Vec<&Row> = rows
        .iter()
        .filter(|r| {
            r.scenario == "thesis_failure"
                && r.model == ModelKind::Thesis
                && r.bearing == BearingMode::Axis
        })
        .collect();
    assert_eq!(thesis_axis.len(), 4);
    assert!(thesis_axis.iter().all(|r| r.collided), "{thesis_axis:?}");
    let stopped: Vec<&Row> = rows
        .iter()
        .filter(|r| {
            (r.scenario == "corridor" || r.scenario == "doorway")
                && exact_worst_case(r)
                && r.trim
                && !r.finished
        })
        .collect();
    assert!(stopped.is_empty(), "phantom stop: {}", brief(&stopped));
    // The README shows this very table (`hapticd course --summary`), so it cannot
    // fall behind the code.
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md"))
        .expect("the README");
    let table = hapticd::course::summary(&rows);
    assert!(
        readme.contains(table.trim_end()),
        "README.md's course table is not what the code gives; regenerate it with \
         `cargo run -p hapticd --release -- course --summary`:\n{table}"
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
