//! The shipped configuration alone on the whole course, with its goal misses summed
//! up (issue 10): a quicker judge of a perception change than `hapticd course`, which
//! also runs every reference setup.
//!
//! `cargo run -p hapticd --release --example shipped_goals -- [config.toml] [--runs]`
//! (`--runs`: also every run that misses a goal, with the goals it misses)
use hapticd::config::Config;
use hapticd::sim::scenario::Scenario;
use hapticd::tools::course::{Baseline, LAWS, SURFACES, Setup, goal_misses, run_one};
use std::collections::BTreeMap;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let runs = args.iter().any(|a| a == "--runs");
    let config = match args.iter().find(|a| *a != "--runs") {
        Some(path) => Config::load(std::path::Path::new(path)).expect("config"),
        None => Config::default(),
    };
    let mut jobs = Vec::new();
    for name in Scenario::list() {
        let s = Scenario::builtin(&name).expect("scenario");
        let baseline = Baseline::of(&config, &s).expect("baseline");
        for surface in SURFACES {
            for law in LAWS {
                jobs.push((s.with_surface(surface), law, baseline));
            }
        }
    }
    let next = std::sync::atomic::AtomicUsize::new(0);
    let rows = std::sync::Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..2 {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some((s, law, b)) = jobs.get(i) else {
                        break;
                    };
                    let row = run_one(&config, s, Setup::Shipped, *law, *b).expect("run");
                    rows.lock().unwrap().push((i, row));
                }
            });
        }
    });
    let mut rows = rows.into_inner().unwrap();
    rows.sort_by_key(|(i, _)| *i);
    let mut per_goal: BTreeMap<String, u32> = BTreeMap::new();
    let mut per_scenario: BTreeMap<String, (f64, f64, u32, u32)> = BTreeMap::new();
    let (mut phantom, mut missed) = (0.0, 0.0);
    for (_, r) in &rows {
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
            let g = if m.ends_with("free time") {
                "free_time".to_string()
            } else if m.ends_with("clear course") {
                "clear_mean_force".to_string()
            } else if m.ends_with("one approach") {
                "onsets".to_string()
            } else {
                m.split_whitespace().next().unwrap_or("").to_string()
            };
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
