//! The goals of issue 10 on the course's summary, for the shipped configuration
//! (`Config::default()`, which is `config.toml`), on every scenario, both surfaces and
//! every law (SPEC §11.2): no collision; phantom time ≤ 2 % and missed time ≤ 1 % of
//! each run; a course with nothing on it finished within 1.10 × its free time with a
//! mean force ≤ 0.2 N; one force onset per approach of the oracle.
//!
//! Every failing run is printed with its numbers; the thresholds are
//! `hapticd::tools::course::GOAL_*` and are not to be loosened. The goals are not met yet: the
//! runs that miss one are pinned in `course_goals.known`, so a regression or an
//! improvement both fail the test until the list is brought up to date.

use hapticd::config::Config;
use hapticd::sim::scenario::Scenario;
use hapticd::tools::course::{Row, Setup, goal_misses, goal_of, run_setups};

fn shipped_course() -> Vec<Row> {
    let scenarios: Vec<Scenario> = Scenario::list()
        .iter()
        .map(|n| Scenario::builtin(n).unwrap())
        .collect();
    assert!(!scenarios.is_empty());
    run_setups(&Config::default(), &scenarios, &[Setup::Shipped], 2).unwrap()
}

/// The runs that miss a goal today, and which goals: `course_goals.known`, one run a
/// line. Issue 10's goals are not met yet (the README's course section says where and
/// by how much); this list pins today's misses so that none is added unnoticed, and it
/// must shrink as the perception improves: a run that stops missing a goal fails the
/// test too, until the line is taken out. `HAPTICD_BLESS_GOALS=1` rewrites the file.
const KNOWN: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/course_goals.known");

/// The goal a miss of [`goal_misses`] is about, without its numbers.
fn goal(miss: &str) -> &'static str {
    goal_of(miss).unwrap_or_else(|| panic!("a goal this test does not know: {miss}"))
}

#[test]
fn the_shipped_configuration_meets_every_goal_on_every_run() {
    let rows = shipped_course();
    assert_eq!(rows.len(), Scenario::list().len() * 2 * 4);
    let mut misses_now = std::collections::BTreeSet::new();
    let mut failing = Vec::new();
    for r in &rows {
        let misses = goal_misses(r);
        if misses.is_empty() {
            continue;
        }
        let goals: Vec<&str> = misses.iter().map(|m| goal(m)).collect();
        misses_now.insert(format!(
            "{} {:?} {:?}: {}",
            r.scenario,
            r.surface,
            r.law,
            goals.join(", ")
        ));
        failing.push(format!(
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
        ));
    }
    for line in &failing {
        eprintln!("{line}");
    }
    eprintln!(
        "{} of {} runs of the shipped configuration miss a goal",
        failing.len(),
        rows.len()
    );
    if std::env::var_os("HAPTICD_BLESS_GOALS").is_some() {
        let mut text = String::from(
            "# Runs of the shipped configuration that miss an issue-10 goal today, and which\n\
             # goals (daemon/tests/course_goals.rs). Rewritten by HAPTICD_BLESS_GOALS=1.\n",
        );
        text.extend(misses_now.iter().map(|l| format!("{l}\n")));
        std::fs::write(KNOWN, text).expect("write the known misses");
        return;
    }
    let known: std::collections::BTreeSet<String> = std::fs::read_to_string(KNOWN)
        .expect("the known misses")
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(str::to_owned)
        .collect();
    let new: Vec<&String> = misses_now.difference(&known).collect();
    let fixed: Vec<&String> = known.difference(&misses_now).collect();
    assert!(
        new.is_empty() && fixed.is_empty(),
        "runs that miss goals not in course_goals.known (a regression):\n{}\n\
         runs in course_goals.known that changed (better: take them out):\n{}",
        new.iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n"),
        fixed
            .iter()
            .map(|s| s.as_str())
            .collect::<Vec<_>>()
            .join("\n"),
    );
}
