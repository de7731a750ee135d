//! `hapticd course`: the thesis's question, measured. Every scenario is driven by the
//! virtual operator through the whole pipeline in simulated time, faster than real
//! time, for each collision model, bearing (axis, worst case, worst case with the
//! free-space trim) and force law; the table says whether the feedback prevented the
//! collision, the closest the platform came, how long the course took and how hard
//! the device pushed.

use crate::config::{BearingMode, Config, LawKind, ModelKind, PerceptionMode};
use crate::sim::closed_loop::ClosedLoop;
use crate::sim::scenario::Scenario;
use serde::Serialize;

/// One combination of the collision stage.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Combo {
    /// `perception.mode`: the evidence map, or the per-reading bearings below.
    pub mode: PerceptionMode,
    /// `collision.model`.
    pub model: ModelKind,
    /// `collision.bearing`.
    pub bearing: BearingMode,
    /// `collision.free_space_trim` (only meaningful with the worst case).
    pub trim: bool,
}

/// The combinations the course runs: each model with axis, worst case, and worst case
/// with the trim (the per-reading references), and the evidence map with the exact
/// model (the shipped configuration).
pub const COMBOS: [Combo; 7] = [
    Combo {
        mode: PerceptionMode::Readings,
        model: ModelKind::Thesis,
        bearing: BearingMode::Axis,
        trim: false,
    },
    Combo {
        mode: PerceptionMode::Readings,
        model: ModelKind::Thesis,
        bearing: BearingMode::WorstCase,
        trim: false,
    },
    Combo {
        mode: PerceptionMode::Readings,
        model: ModelKind::Thesis,
        bearing: BearingMode::WorstCase,
        trim: true,
    },
    Combo {
        mode: PerceptionMode::Readings,
        model: ModelKind::Exact,
        bearing: BearingMode::Axis,
        trim: false,
    },
    Combo {
        mode: PerceptionMode::Readings,
        model: ModelKind::Exact,
        bearing: BearingMode::WorstCase,
        trim: false,
    },
    Combo {
        mode: PerceptionMode::Readings,
        model: ModelKind::Exact,
        bearing: BearingMode::WorstCase,
        trim: true,
    },
    Combo {
        mode: PerceptionMode::Map,
        model: ModelKind::Exact,
        bearing: BearingMode::WorstCase,
        trim: false,
    },
];

/// The laws the course runs.
pub const LAWS: [LawKind; 4] = [
    LawKind::Linear,
    LawKind::Exponential,
    LawKind::IncreasingLinear,
    LawKind::Staircase,
];

/// How one run ended.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Scenario name.
    pub scenario: String,
    /// Perception: the evidence map or the per-reading bearings.
    pub mode: PerceptionMode,
    /// Collision model.
    pub model: ModelKind,
    /// Bearing.
    pub bearing: BearingMode,
    /// Free-space trim on.
    pub trim: bool,
    /// Force law.
    pub law: LawKind,
    /// The platform hit something.
    pub collided: bool,
    /// The goal was reached.
    pub finished: bool,
    /// Smallest clearance to any obstacle (m).
    pub min_clearance_m: f64,
    /// Time to reach the goal (s), if it was reached.
    pub time_to_finish_s: Option<f64>,
    /// Simulated time at the end of the run (s).
    pub time_s: f64,
    /// Largest force (N).
    pub peak_force_n: f64,
    /// Mean force over the run (N).
    pub mean_force_n: f64,
}

/// Runs one scenario under one combination and law.
pub fn run_one(
    base: &Config,
    scenario: &Scenario,
    combo: Combo,
    law: LawKind,
) -> Result<Row, crate::sim::SimError> {
    let mut config = base.clone();
    config.perception.mode = combo.mode;
    config.collision.model = combo.model;
    config.collision.bearing = combo.bearing;
    config.collision.free_space_trim = combo.trim;
    config.haptics.law = law;
    let mut run = ClosedLoop::new(scenario, &config)?;
    let (mut sum, mut n) = (0.0, 0u64);
    while !run.over() {
        sum += f64::from(run.tick().magnitude_n);
        n += 1;
    }
    let o = run.outcome();
    Ok(Row {
        scenario: o.scenario,
        mode: combo.mode,
        model: combo.model,
        bearing: combo.bearing,
        trim: combo.trim,
        law,
        collided: o.collided,
        finished: o.goal_reached && !o.collided,
        min_clearance_m: o.min_clearance_m,
        time_to_finish_s: o.goal_s,
        time_s: o.time_s,
        peak_force_n: o.peak_force_n,
        mean_force_n: if n == 0 { 0.0 } else { sum / n as f64 },
    })
}

/// Runs every scenario under every combination and law, on `threads` threads; the
/// rows come back in a fixed order (scenario, combination, law) whatever the threads.
pub fn run_all(
    base: &Config,
    scenarios: &[Scenario],
    threads: usize,
) -> Result<Vec<Row>, crate::sim::SimError> {
    let jobs: Vec<(usize, &Scenario, Combo, LawKind)> = scenarios
        .iter()
        .flat_map(|s| {
            COMBOS
                .iter()
                .flat_map(move |&c| LAWS.iter().map(move |&l| (s, c, l)))
        })
        .enumerate()
        .map(|(i, (s, c, l))| (i, s, c, l))
        .collect();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::with_capacity(jobs.len()));
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(&(index, s, c, l)) = jobs.get(i) else {
                        break;
                    };
                    let row = run_one(base, s, c, l);
                    if let Ok(mut r) = results.lock() {
                        r.push((index, row));
                    }
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_default();
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

fn bearing_name(r: &Row) -> &'static str {
    if r.mode == PerceptionMode::Map {
        return "map";
    }
    match (r.bearing, r.trim) {
        (BearingMode::Axis, _) => "axis",
        (BearingMode::WorstCase, false) => "worst_case",
        (BearingMode::WorstCase, true) => "worst_case+trim",
    }
}

fn model_name(m: ModelKind) -> &'static str {
    match m {
        ModelKind::Thesis => "thesis",
        ModelKind::Exact => "exact",
    }
}

fn law_name(l: LawKind) -> &'static str {
    match l {
        LawKind::Linear => "linear",
        LawKind::Exponential => "exponential",
        LawKind::IncreasingLinear => "increasing_linear",
        LawKind::Staircase => "staircase",
    }
}

/// The rows as a Markdown table.
pub fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| scenario | model | bearing | law | collision | finished | min clearance m | time to finish s | peak N | mean N |\n\
         |---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.3} | {} | {:.2} | {:.2} |\n",
            r.scenario,
            model_name(r.model),
            bearing_name(r),
            law_name(r.law),
            if r.collided { "**yes**" } else { "no" },
            if r.finished { "yes" } else { "no" },
            r.min_clearance_m,
            r.time_to_finish_s
                .map_or("—".to_owned(), |t| format!("{t:.1}")),
            r.peak_force_n,
            r.mean_force_n,
        ));
    }
    out
}

/// One line per scenario and one column per combination: collisions and finished
/// courses out of the four laws.
pub fn summary(rows: &[Row]) -> String {
    let mut out = String::from("| scenario |");
    for c in &COMBOS {
        let r = Row {
            scenario: String::new(),
            mode: c.mode,
            model: c.model,
            bearing: c.bearing,
            trim: c.trim,
            law: LawKind::Linear,
            collided: false,
            finished: false,
            min_clearance_m: 0.0,
            time_to_finish_s: None,
            time_s: 0.0,
            peak_force_n: 0.0,
            mean_force_n: 0.0,
        };
        out.push_str(&format!(" {} {} |", model_name(c.model), bearing_name(&r)));
    }
    out.push('\n');
    out.push_str(&"|---".repeat(COMBOS.len() + 1));
    out.push_str("|\n");
    let mut names: Vec<&str> = rows.iter().map(|r| r.scenario.as_str()).collect();
    names.dedup();
    for name in names {
        out.push_str(&format!("| {name} |"));
        for c in &COMBOS {
            let of: Vec<&Row> = rows
                .iter()
                .filter(|r| {
                    r.scenario == name
                        && r.mode == c.mode
                        && r.model == c.model
                        && r.bearing == c.bearing
                        && r.trim == c.trim
                })
                .collect();
            let hits = of.iter().filter(|r| r.collided).count();
            let done = of.iter().filter(|r| r.finished).count();
            let cell = if hits > 0 {
                format!(" **{hits}/{} hit**, {done} done |", of.len())
            } else {
                format!(" 0 hit, {done}/{} done |", of.len())
            };
            out.push_str(&cell);
        }
        out.push('\n');
    }
    out
}
