//! The goals of issue 10 on the course's summary, for the shipped configuration
//! (`Config::default()`, which is `config.toml`), on every scenario, both surfaces and
//! every law (SPEC §11.2): no collision; phantom time ≤ 2 % and missed time ≤ 1 % of
//! each run; a course with nothing on it finished within 1.10 × its free time with a
//! mean force ≤ 0.2 N; one force onset per approach of the oracle.
//!
//! Every failing run is printed with its numbers before the test fails; the thresholds
//! are `hapticd::course::GOAL_*` and are not to be loosened to make it pass.

use hapticd::config::Config;
use hapticd::course::{Row, goal_misses, run_all};
use hapticd::sim::scenario::Scenario;

fn shipped_course() -> Vec<Row> {
    let scenarios: Vec<Scenario> = Scenario::list()
        .iter()
        .map(|n| Scenario::builtin(n).unwrap())
        .collect();
    assert!(!scenarios.is_empty());
    run_all(&Config::default(), &scenarios, 2)
        .unwrap()
        .into_iter()
        .filter(|r| r.shipped)
        .collect()
}

#[test]
fn the_shipped_configuration_meets_every_goal_on_every_run() {
    let rows = shipped_course();
    assert_eq!(rows.len(), Scenario::list().len() * 2 * 4);
    let failing: Vec<String> = rows
        .iter()
        .filter_map(|r| {
            let misses = goal_misses(r);
            (!misses.is_empty()).then(|| {
                format!(
                    "{} {:?} {:?}: {} (phantom {:.1} %, missed {:.1} %, × free {}, mean {:.2} N, most onsets/approach {})",
                    r.scenario,
                    r.surface,
                    r.law,
                    misses.join(", "),
                    r.score.phantom_pct,
                    r.score.missed_pct,
                    r.free_time_ratio
                        .map_or("—".to_owned(), |q| format!("{q:.2}")),
                    r.score.mean_force_n,
                    r.score.max_onsets_per_approach,
                )
            })
        })
        .collect();
    for line in &failing {
        eprintln!("{line}");
    }
    assert!(
        failing.is_empty(),
        "{} of {} runs of the shipped configuration miss a goal:\n{}",
        failing.len(),
        rows.len(),
        failing.join("\n")
    );
}
