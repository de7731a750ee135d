//! `hapticd course`: the thesis's question, measured. Every scenario is driven by the
//! virtual operator through the whole pipeline in simulated time, faster than real
//! time, for each collision model, bearing (axis, worst case, worst case with the
//! free-space trim) and force law; the table says whether the feedback prevented the
//! collision, the closest the platform came, how long the course took and how hard
//! the device pushed.
//!
//! Every run is also scored against the truth (SPEC §11.2): the [oracle] judges each
//! tick from the true world, and the [scorer] compares the delivered force with it
//! (phantom and missed time, onsets, power above 5 Hz, mean force). The course runs
//! once more per scenario with its world emptied, the same start, course, goal and
//! operator, and no force: its time to the goal is the scenario's free time. And once
//! in its own world without feedback, as the operator would drive it if nothing pushed
//! back: when the oracle sees nothing in the path on any tick of that drive and it
//! hits nothing, the scenario has nothing on its course ([`Row::clear_course`]). This
//! is judged once per scenario and not from each run, because a run that stops in
//! front of a phantom never reaches what lies further along its course.
//!
//! Besides the reference combinations ([`COMBOS`]) the course runs the configuration
//! it is given as it is, the *shipped* one ([`Setup::Shipped`]); the goals of issue 10
//! ([`goal_misses`]) are stated for it.
//!
//! [oracle]: crate::sim::oracle
//! [scorer]: crate::sim::score

use crate::config::{BearingMode, Config, LawKind, ModelKind, PerceptionMode};
use crate::sim::closed_loop::ClosedLoop;
use crate::sim::scenario::Scenario;
use crate::sim::score::{Score, Scorer};
use crate::sim::world::{Surface, World};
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

impl Combo {
    /// The combination a configuration runs.
    pub fn of(config: &Config) -> Self {
        let c = &config.collision;
        Self {
            mode: config.perception.mode,
            model: c.model,
            bearing: c.bearing,
            trim: c.free_space_trim,
        }
    }

    /// Sets this combination in a configuration.
    pub fn apply(&self, config: &mut Config) {
        config.perception.mode = self.mode;
        config.collision.model = self.model;
        config.collision.bearing = self.bearing;
        config.collision.free_space_trim = self.trim;
    }

    /// Its name in the tables, such as `exact worst_case+trim`.
    pub fn name(&self) -> String {
        match self.mode {
            PerceptionMode::Map => format!("{} map", model_name(self.model)),
            PerceptionMode::Readings => format!(
                "{} {}",
                model_name(self.model),
                bearing_name(self.bearing, self.trim)
            ),
        }
    }
}

/// What a run's collision stage is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Setup {
    /// The configuration the course is given, as it is: the shipped `config.toml`
    /// unless `--config` names another.
    Shipped,
    /// A reference combination set in that configuration.
    Reference(Combo),
}

impl Setup {
    /// The configuration of a run of this setup on `base`.
    pub fn config(&self, base: &Config) -> Config {
        let mut config = base.clone();
        if let Self::Reference(combo) = self {
            combo.apply(&mut config);
        }
        config
    }
}

/// The reference combinations the course runs: each model with the per-reading
/// bearings of SPEC §7.3, axis, worst case, and worst case with the trim. The shipped
/// configuration (the evidence map) runs besides them as [`Setup::Shipped`].
pub const COMBOS: [Combo; 6] = [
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
];

/// The surfaces every scenario is run with (SPEC §11.1): the scenario's items that
/// set no surface of their own take each in turn.
pub const SURFACES: [Surface; 2] = [Surface::Smooth, Surface::Rough];

/// The laws the course runs.
pub const LAWS: [LawKind; 4] = [
    LawKind::Linear,
    LawKind::Exponential,
    LawKind::IncreasingLinear,
    LawKind::Staircase,
];

/// How one run ended, and its score.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Row {
    /// Scenario name.
    pub scenario: String,
    /// The default surface the scenario was run with.
    pub surface: Surface,
    /// The run is of the configuration as given ([`Setup::Shipped`]), not a reference
    /// combination.
    pub shipped: bool,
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
    /// The same course's time in the emptied world (s), if it reaches the goal there.
    pub free_time_s: Option<f64>,
    /// Time to finish over free time, when both exist.
    pub free_time_ratio: Option<f64>,
    /// The scenario has nothing on its course: driven without feedback, the oracle
    /// sees nothing in the path on any tick, and nothing is hit ([`clear_course`]).
    pub clear_course: bool,
    /// Simulated time at the end of the run (s).
    pub time_s: f64,
    /// Largest force (N).
    pub peak_force_n: f64,
    /// The run against the oracle: phantom and missed time, onsets, power above
    /// 5 Hz, mean force.
    #[serde(flatten)]
    pub score: Score,
}

impl Row {
    /// The reference combination or shipped configuration's collision stage.
    pub fn combo(&self) -> Combo {
        Combo {
            mode: self.mode,
            model: self.model,
            bearing: self.bearing,
            trim: self.trim,
        }
    }
}

/// What a scenario is, whatever the setup and law: its free time ([`free_time`]) and
/// whether its course is clear ([`clear_course`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Baseline {
    /// The free time (s).
    pub free_time_s: Option<f64>,
    /// Nothing on the course.
    pub clear_course: bool,
}

impl Baseline {
    /// The baseline of a scenario.
    pub fn of(base: &Config, scenario: &Scenario) -> Result<Self, crate::sim::SimError> {
        Ok(Self {
            free_time_s: free_time(base, scenario)?,
            clear_course: clear_course(base, scenario)?,
        })
    }
}

/// Runs one scenario under one configuration and law, scored against the oracle.
pub fn run_one(
    base: &Config,
    scenario: &Scenario,
    setup: Setup,
    law: LawKind,
    baseline: Baseline,
) -> Result<Row, crate::sim::SimError> {
    let free_time_s = baseline.free_time_s;
    let mut config = setup.config(base);
    config.haptics.law = law;
    let mut run = ClosedLoop::new(scenario, &config)?.with_oracle(&config);
    let mut scorer = Scorer::new(config.rt.period_ns().max(1) as f64 * 1e-9);
    while !run.over() {
        let delivered = f64::from(run.tick().magnitude_n);
        scorer.tick(delivered, run.verdict());
    }
    let o = run.outcome();
    let finished = o.goal_reached && !o.collided;
    let time_to_finish_s = o.goal_s.filter(|_| finished);
    let combo = Combo::of(&config);
    Ok(Row {
        scenario: o.scenario,
        surface: scenario.surface(),
        shipped: setup == Setup::Shipped,
        mode: combo.mode,
        model: combo.model,
        bearing: combo.bearing,
        trim: combo.trim,
        law,
        collided: o.collided,
        finished,
        min_clearance_m: o.min_clearance_m,
        time_to_finish_s,
        free_time_s,
        free_time_ratio: time_to_finish_s
            .zip(free_time_s)
            .filter(|(_, free)| *free > 0.0)
            .map(|(t, free)| t / free),
        clear_course: baseline.clear_course,
        time_s: o.time_s,
        peak_force_n: o.peak_force_n,
        score: scorer.score(),
    })
}

/// The scenario's free time: its course driven in the emptied world (no walls, boxes
/// or posts; the same start, course, goal and operator), where no force can arise, so
/// it needs no law. `None` when even that run does not reach the goal.
pub fn free_time(base: &Config, scenario: &Scenario) -> Result<Option<f64>, crate::sim::SimError> {
    let mut empty = scenario.clone();
    empty.world = World::default();
    let outcome = ClosedLoop::new(&empty, base)?.without_feedback().run();
    Ok(outcome.goal_s.filter(|_| outcome.goal_reached))
}

/// Whether the scenario has nothing on its course: driven in its own world with no
/// feedback, the oracle finds nothing in the path on any tick and nothing is hit.
pub fn clear_course(base: &Config, scenario: &Scenario) -> Result<bool, crate::sim::SimError> {
    let mut run = ClosedLoop::new(scenario, base)?
        .without_feedback()
        .with_oracle(base);
    while !run.over() {
        run.tick();
        if run.verdict().threat.is_some() {
            return Ok(false);
        }
    }
    Ok(!run.outcome().collided)
}

/// `f` over every job on `threads` threads, the results in the jobs' order.
fn parallel<J: Sync, R: Send>(jobs: &[J], threads: usize, f: impl Fn(&J) -> R + Sync) -> Vec<R> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results = std::sync::Mutex::new(Vec::with_capacity(jobs.len()));
    std::thread::scope(|scope| {
        for _ in 0..threads.max(1).min(jobs.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    let Some(job) = jobs.get(i) else {
                        break;
                    };
                    let r = f(job);
                    if let Ok(mut all) = results.lock() {
                        all.push((i, r));
                    }
                }
            });
        }
    });
    let mut results = results.into_inner().unwrap_or_default();
    results.sort_by_key(|(i, _)| *i);
    results.into_iter().map(|(_, r)| r).collect()
}

/// The setups the course runs: the shipped configuration, then every reference
/// combination.
pub fn setups() -> Vec<Setup> {
    std::iter::once(Setup::Shipped)
        .chain(COMBOS.iter().map(|&c| Setup::Reference(c)))
        .collect()
}

/// Runs every scenario with each surface of [`SURFACES`] under the shipped
/// configuration and every reference combination, with every law, on `threads`
/// threads; the rows come back in a fixed order (scenario, surface, setup as
/// [`setups`], law) whatever the threads. A reference combination that is the shipped
/// configuration is run once and reported in both places. The free time and whether
/// the course is clear are judged once per scenario: neither depends on surfaces.
pub fn run_all(
    base: &Config,
    scenarios: &[Scenario],
    threads: usize,
) -> Result<Vec<Row>, crate::sim::SimError> {
    run_setups(base, scenarios, &setups(), threads)
}

/// [`run_all`] for the given setups only (in their order), such as the shipped one
/// alone, as the issue-10 goals judge it.
pub fn run_setups(
    base: &Config,
    scenarios: &[Scenario],
    setups: &[Setup],
    threads: usize,
) -> Result<Vec<Row>, crate::sim::SimError> {
    let baselines: Vec<Baseline> = parallel(scenarios, threads, |s| Baseline::of(base, s))
        .into_iter()
        .collect::<Result<_, _>>()?;
    let variants: Vec<(usize, Scenario)> = scenarios
        .iter()
        .enumerate()
        .flat_map(|(i, s)| {
            SURFACES
                .iter()
                .map(move |&surface| (i, s.with_surface(surface)))
        })
        .collect();
    let shipped = Setup::Shipped.config(base);
    // The setup whose runs stand for this one: itself, or the shipped configuration
    // when it is the same.
    let runs_as = |setup: Setup| match setup {
        Setup::Reference(_) if setup.config(base) == shipped => Setup::Shipped,
        other => other,
    };
    // Each setup that is run, once.
    let mut run: Vec<Setup> = Vec::with_capacity(setups.len());
    for &setup in setups {
        if !run.contains(&runs_as(setup)) {
            run.push(runs_as(setup));
        }
    }
    let jobs: Vec<(usize, Setup, LawKind)> = (0..variants.len())
        .flat_map(|v| {
            run.iter()
                .flat_map(move |&s| LAWS.iter().map(move |&l| (v, s, l)))
        })
        .collect();
    let done = parallel(&jobs, threads, |&(v, setup, law)| {
        let (i, scenario) = &variants[v];
        run_one(base, scenario, setup, law, baselines[*i])
    });
    let mut by_job = Vec::with_capacity(jobs.len());
    for (job, row) in jobs.iter().zip(done) {
        by_job.push((*job, row?));
    }
    let mut rows = Vec::with_capacity(variants.len() * setups.len() * LAWS.len());
    for v in 0..variants.len() {
        for &setup in setups {
            for &law in &LAWS {
                let job = (v, runs_as(setup), law);
                if let Some((_, row)) = by_job.iter().find(|(j, _)| *j == job) {
                    let mut row = row.clone();
                    row.shipped = setup == Setup::Shipped;
                    rows.push(row);
                }
            }
        }
    }
    Ok(rows)
}

/// The goal a miss of [`goal_misses`] is about, without its numbers: "collision",
/// "phantom", "missed", "free_time", "not_finished", "clear_mean_force" or "onsets".
pub fn goal_of(miss: &str) -> Option<&'static str> {
    Some(if miss.starts_with("collision") {
        "collision"
    } else if miss.starts_with("phantom") {
        "phantom"
    } else if miss.starts_with("missed") {
        "missed"
    } else if miss.ends_with("free time") {
        "free_time"
    } else if miss == "not finished" {
        "not_finished"
    } else if miss.ends_with("clear course") {
        "clear_mean_force"
    } else if miss.ends_with("one approach") {
        "onsets"
    } else {
        return None;
    })
}

/// The goals of issue 10 for one run of the shipped configuration (SPEC §11.2):
/// - no collision;
/// - phantom time at most [`GOAL_PHANTOM_PCT`] and missed time at most
///   [`GOAL_MISSED_PCT`] of the run;
/// - on a course with nothing on it ([`clear_course`]), at most
///   [`GOAL_FREE_RATIO`] times its free time and a mean force at most
///   [`GOAL_CLEAR_MEAN_N`];
/// - one force onset per approach of the oracle, not a pulse train.
pub fn goal_misses(r: &Row) -> Vec<String> {
    let s = &r.score;
    let mut misses = Vec::new();
    if r.collided {
        misses.push("collision".to_owned());
    }
    if s.phantom_pct > GOAL_PHANTOM_PCT {
        misses.push(format!("phantom {:.1} %", s.phantom_pct));
    }
    if s.missed_pct > GOAL_MISSED_PCT {
        misses.push(format!("missed {:.1} %", s.missed_pct));
    }
    if r.clear_course {
        match r.free_time_ratio {
            Some(q) if q <= GOAL_FREE_RATIO => {}
            Some(q) => misses.push(format!("{q:.2} × free time")),
            None => misses.push("not finished".to_owned()),
        }
        if s.mean_force_n > GOAL_CLEAR_MEAN_N {
            misses.push(format!("mean {:.2} N on a clear course", s.mean_force_n));
        }
    }
    if s.max_onsets_per_approach > GOAL_ONSETS_PER_APPROACH {
        misses.push(format!(
            "{} onsets in one approach",
            s.max_onsets_per_approach
        ));
    }
    misses
}

/// Goal: phantom time, % of the run's ticks.
pub const GOAL_PHANTOM_PCT: f64 = 2.0;
/// Goal: missed time, % of the run's ticks.
pub const GOAL_MISSED_PCT: f64 = 1.0;
/// Goal: a clear course's time to finish over its free time.
pub const GOAL_FREE_RATIO: f64 = 1.10;
/// Goal: a clear course's mean force (N).
pub const GOAL_CLEAR_MEAN_N: f64 = 0.2;
/// Goal: force onsets in one approach.
pub const GOAL_ONSETS_PER_APPROACH: u32 = 1;

fn bearing_name(bearing: BearingMode, trim: bool) -> &'static str {
    match (bearing, trim) {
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

fn surface_name(s: Surface) -> &'static str {
    match s {
        Surface::Smooth => "smooth",
        Surface::Rough => "rough",
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("—".to_owned(), |t| format!("{t:.digits$}"))
}

fn setup_name(r: &Row) -> String {
    if r.shipped {
        format!("shipped ({})", r.combo().name())
    } else {
        r.combo().name()
    }
}

/// The rows as a Markdown table, one line per run.
pub fn table(rows: &[Row]) -> String {
    let mut out = String::from(
        "| scenario | surface | setup | law | collision | finished | min clearance m | time to finish s | free time s | × free | phantom % | missed % | onsets/min | approaches | most onsets/approach | stray onsets | power >5 Hz N² | peak N | mean N | oracle mean N | goals |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows {
        let s = &r.score;
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {:.3} | {} | {} | {} | {:.1} | {:.1} | {:.1} | {} | {} | {} | {:.3} | {:.2} | {:.2} | {:.2} | {} |\n",
            r.scenario,
            surface_name(r.surface),
            setup_name(r),
            law_name(r.law),
            if r.collided { "**yes**" } else { "no" },
            if r.finished { "yes" } else { "no" },
            r.min_clearance_m,
            opt(r.time_to_finish_s, 1),
            opt(r.free_time_s, 1),
            opt(r.free_time_ratio, 2),
            s.phantom_pct,
            s.missed_pct,
            s.onsets_per_min,
            s.approaches,
            s.max_onsets_per_approach,
            s.stray_onsets,
            s.hf_power_n2,
            r.peak_force_n,
            s.mean_force_n,
            s.oracle_mean_force_n,
            goals_cell(r),
        ));
    }
    out
}

fn goals_cell(r: &Row) -> String {
    let misses = goal_misses(r);
    if misses.is_empty() {
        "met".to_owned()
    } else {
        format!("**{}**", misses.join(", "))
    }
}

/// The summary (`hapticd course --summary`), three tables:
/// 1. one line per scenario and surface, one column per setup: collisions and finished courses
///    out of the four laws;
/// 2. every run of the shipped configuration with its score and the goals it misses;
/// 3. one line per reference combination: the worst of its runs in each column, and
///    how many runs meet every goal.
pub fn summary(rows: &[Row]) -> String {
    let mut out = String::from("| scenario | surface |");
    let columns: Vec<(bool, Combo)> =
        rows.iter()
            .map(|r| (r.shipped, r.combo()))
            .fold(Vec::new(), |mut v, c| {
                if !v.contains(&c) {
                    v.push(c);
                }
                v
            });
    for &(shipped, combo) in &columns {
        if shipped {
            out.push_str(&format!(" shipped ({}) |", combo.name()));
        } else {
            out.push_str(&format!(" {} |", combo.name()));
        }
    }
    out.push('\n');
    out.push_str(&"|---".repeat(columns.len() + 2));
    out.push_str("|\n");
    let mut names: Vec<(&str, Surface)> = rows
        .iter()
        .map(|r| (r.scenario.as_str(), r.surface))
        .collect();
    names.dedup();
    for &(name, surface) in &names {
        out.push_str(&format!("| {name} | {} |", surface_name(surface)));
        for &(shipped, combo) in &columns {
            let of: Vec<&Row> = rows
                .iter()
                .filter(|r| {
                    r.scenario == name
                        && r.surface == surface
                        && r.shipped == shipped
                        && r.combo() == combo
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
    out.push('\n');
    out.push_str(
        "| shipped: scenario | surface | law | clear | × free | phantom % | missed % | onsets/min | most onsets/approach | power >5 Hz N² | mean N | goals |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in rows.iter().filter(|r| r.shipped) {
        let s = &r.score;
        out.push_str(&format!(
            "| {} | {} | {} | {} | {} | {:.1} | {:.1} | {:.1} | {} | {:.3} | {:.2} | {} |\n",
            r.scenario,
            surface_name(r.surface),
            law_name(r.law),
            if r.clear_course { "yes" } else { "no" },
            opt(r.free_time_ratio, 2),
            s.phantom_pct,
            s.missed_pct,
            s.onsets_per_min,
            s.max_onsets_per_approach,
            s.hf_power_n2,
            s.mean_force_n,
            goals_cell(r),
        ));
    }
    out.push('\n');
    out.push_str(
        "| reference: setup | runs | hit | worst phantom % | worst missed % | worst × free (clear) | worst mean N (clear) | most onsets/approach | meet every goal |\n\
         |---|---|---|---|---|---|---|---|---|\n",
    );
    for &(_, combo) in columns.iter().filter(|(shipped, _)| !shipped) {
        let of: Vec<&Row> = rows
            .iter()
            .filter(|r| !r.shipped && r.combo() == combo)
            .collect();
        let worst = |f: &dyn Fn(&Row) -> f64| of.iter().map(|r| f(r)).fold(0.0, f64::max);
        let clear: Vec<&&Row> = of.iter().filter(|r| r.clear_course).collect();
        let ratio = if clear.iter().any(|r| r.free_time_ratio.is_none()) {
            "not finished".to_owned()
        } else {
            opt(
                clear
                    .iter()
                    .filter_map(|r| r.free_time_ratio)
                    .reduce(f64::max),
                2,
            )
        };
        let clear_mean = clear.iter().map(|r| r.score.mean_force_n).reduce(f64::max);
        out.push_str(&format!(
            "| {} | {} | {} | {:.1} | {:.1} | {} | {} | {} | {}/{} |\n",
            combo.name(),
            of.len(),
            of.iter().filter(|r| r.collided).count(),
            worst(&|r| r.score.phantom_pct),
            worst(&|r| r.score.missed_pct),
            ratio,
            opt(clear_mean, 2),
            of.iter()
                .map(|r| r.score.max_onsets_per_approach)
                .max()
                .unwrap_or(0),
            of.iter().filter(|r| goal_misses(r).is_empty()).count(),
            of.len(),
        ));
    }
    out
}
