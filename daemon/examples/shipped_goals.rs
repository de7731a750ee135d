//! The shipped configuration alone on the whole course, with its goal misses summed
//! up (issue 10): a quicker judge of a perception change than `hapticd course`, which
//! also runs every reference setup.
//!
//! `cargo run -p hapticd --release --example shipped_goals -- [config.toml] [--runs] [--dir DIR]`
//! (`--runs`: also every run that misses a goal, with the goals it misses; `--dir`: the
//! scenarios of that folder instead of the built-in ones, such as worlds kept aside to
//! judge a change on worlds it was not made on)
use hapticd::config::Config;
use hapticd::sim::scenario::Scenario;
use hapticd::tools::course::{Setup, goal_misses, goal_of, run_setups};
use std::collections::BTreeMap;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let runs = args.iter().any(|a| a == "--runs");
    let dir = args
        .iter()
        .position(|a| a == "--dir")
        .and_then(|i| args.get(i + 1))
        .map(std::path::PathBuf::from);
    let config = match args
        .iter()
        .enumerate()
        .find(|&(i, a)| a != "--runs" && a != "--dir" && (i == 0 || args[i - 1] != "--dir"))
        .map(|(_, a)| a)
    {
        Some(path) => Config::load(std::path::Path::new(path)).expect("config"),
        None => Config::default(),
    };
    let scenarios: Vec<Scenario> = match &dir {
        Some(d) => Scenario::list_in(d)
            .iter()
            .map(|n| Scenario::builtin_in(d, n).expect("scenario"))
            .collect(),
        None => Scenario::list()
            .iter()
            .map(|n| Scenario::builtin(n).expect("scenario"))
            .collect(),
    };
    let rows = run_setups(&config, &scenarios, &[Setup::Shipped], 2).expect("run");
    let mut per_goal: BTreeMap<String, u32> = BTreeMap::new();
    let mut per_scenario: BTreeMap<String, (f64, f64, u32, u32)> = BTreeMap::new();
    let (mut phantom, mut missed) = (0.0, 0.0);
    for r in &rows {
        if runs && !goal_misses(r).is_empty() {
            println!(
                "{} {:?} {:?}: {}",
                r.scenario,
                r.surface,
                r.law,
                goal_misses(r).join(", ")
            );
        }
        phantom += r.score.phantom_pct;
        missed += r.score.missed_pct;
        let e = per_scenario.entry(r.scenario.clone()).or_default();
        e.0 += r.score.phantom_pct / 8.0;
        e.1 += r.score.missed_pct / 8.0;
        e.2 += u32::from(r.collided);
        e.3 += u32::from(r.finished);
        for m in goal_misses(r) {
            let g = goal_of(&m).unwrap_or("other").to_string();
            *per_goal.entry(g).or_default() += 1;
        }
    }
    println!("| scenario | phantom % | missed % | hit | done |");
    for (name, (p, m, hit, done)) in &per_scenario {
        println!("| {name} | {p:.1} | {m:.2} | {hit} | {done} |");
    }
    let n = rows.len() as f64;
    println!(
        "runs {} mean phantom {:.1} % mean missed {:.2} % misses by goal {:?}",
        rows.len(),
        phantom / n,
        missed / n,
        per_goal
    );
}
