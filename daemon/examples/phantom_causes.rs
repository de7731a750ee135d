//! Where the shipped setup's phantom force comes from, scenario by scenario (SPEC
//! §11.2; issue 10's goals).
//!
//! Runs every built-in scenario with both surfaces and every law, as `hapticd course`
//! runs the shipped setup, and sorts each phantom tick (delivered force above the
//! oracle's by more than [`MARGIN_N`]) by what the platform and the map were doing:
//! - **held**: the platform stood or crept, so the threat was judged under the hold
//!   (`collision.hold_distance`), against **moving**;
//! - **nothing true**: the oracle had no threat at all, against a true threat that was
//!   weaker than ours;
//! - **occupied**: our threat was an occupied cell of the evidence map, against an
//!   unknown point on a current reading's arc (the worst case over the arc);
//! - where the oracle has a threat too, how much nearer along the path ours is:
//!   **nearer > 5 cm**, **2–5 cm**, or **level** (within 2 cm, or farther: the force
//!   differs by the presence or the speed, not the distance); and **faded**: the
//!   oracle's presence is lower than ours by more than 0.05, which is where the two
//!   holds' speed memories part (the oracle's faded while ours was held).
//!
//! - **unheard**: whether the readings at that instant could tell: every 20th phantom
//!   tick, a dowel of a quarter inch or of one inch across is stood at our threat's
//!   point in the true world, and the ring's true ranges at the true pose are taken
//!   with and without it (each to whole inches, no crosstalk or noise). Where no
//!   sensor's reading changes, the ring could not have told the dowel from nothing at
//!   that instant: only a memory of other poses, or another look, can clear it.
//!
//! Its last columns score the oracle's force as if it were delivered: its most onsets
//! in one approach, and the runs where that exceeds one. An oracle that pulses is the
//! closed loop's doing (the hold, the taper, the operator), not the perception's, and
//! no perception meets the one-onset goal there.
//!
//! `cargo run -p hapticd --release --example phantom_causes -- [config.toml]`
use hapticd::config::{Config, LawKind, MAX_SENSORS_IN_RING};
use hapticd::sim::closed_loop::{ClosedLoop, EPOCH_NS};
use hapticd::sim::scenario::{BUILTIN_DIR, Scenario};
use hapticd::sim::score::{MARGIN_N, Scorer};
use hapticd::sim::sensors::{PATTERN_SIZES_M, quantise};
use hapticd::sim::world::{Shape, Surface, World};
use nalgebra::Point2;
use std::path::Path;

/// Tick counts of one scenario (or of all).
#[derive(Debug, Default, Clone, Copy)]
struct Causes {
    ticks: u64,
    phantom: u64,
    held: u64,
    nothing_true: u64,
    occupied: u64,
    arc: u64,
    nearer_far: u64,
    nearer: u64,
    level: u64,
    faded: u64,
    /// Phantom ticks sampled for the unheard test, and of those the ones where a
    /// quarter-inch and a one-inch dowel at our threat's point change no reading.
    sampled: u64,
    unheard_quarter: u64,
    unheard_inch: u64,
    /// The oracle's own most onsets in one approach, and its runs with more than one.
    oracle_onsets: u32,
    oracle_pulsing: u32,
    runs: u32,
}

impl Causes {
    fn add(&mut self, o: &Causes) {
        self.ticks += o.ticks;
        self.phantom += o.phantom;
        self.held += o.held;
        self.nothing_true += o.nothing_true;
        self.occupied += o.occupied;
        self.arc += o.arc;
        self.nearer_far += o.nearer_far;
        self.nearer += o.nearer;
        self.level += o.level;
        self.faded += o.faded;
        self.sampled += o.sampled;
        self.unheard_quarter += o.unheard_quarter;
        self.unheard_inch += o.unheard_inch;
        self.oracle_onsets = self.oracle_onsets.max(o.oracle_onsets);
        self.oracle_pulsing += o.oracle_pulsing;
        self.runs += o.runs;
    }

    fn row(&self, name: &str) -> String {
        let pct = |n: u64, of: u64| {
            if of == 0 {
                0.0
            } else {
                100.0 * n as f64 / of as f64
            }
        };
        format!(
            "| {name} | {:.1} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {:.0} | {} | {}/{} |",
            pct(self.phantom, self.ticks),
            pct(self.held, self.phantom),
            pct(self.nothing_true, self.phantom),
            pct(self.nearer_far, self.phantom),
            pct(self.nearer, self.phantom),
            pct(self.level, self.phantom),
            pct(self.faded, self.phantom),
            pct(self.occupied, self.phantom),
            pct(self.arc, self.phantom),
            pct(self.unheard_quarter, self.sampled),
            pct(self.unheard_inch, self.sampled),
            self.oracle_onsets,
            self.oracle_pulsing,
            self.runs,
        )
    }
}

/// Every how many phantom ticks the unheard test is made (each is 48 echo searches).
const UNHEARD_EVERY: u64 = 20;

/// Whether a dowel of `radius` centred at `at` (true world frame) would change none of
/// the ring's readings now: each sensor's first echo at the platform's true pose, to
/// whole inches, the same with the dowel as without it.
fn unheard(run: &ClosedLoop, at: Point2<f64>, radius: f64) -> bool {
    let sim = run.sim();
    let pose = sim.pose();
    let world = sim.world();
    let mut shapes = world.shapes().to_vec();
    shapes.push(Shape::post(at, radius));
    let with = World::new(shapes);
    let ring = sim.ring();
    (1..=MAX_SENSORS_IN_RING as u8)
        .filter(|&id| ring.has(id))
        .all(|id| {
            let reading = |w: &World| ring.true_range(w, &pose, id).map(quantise);
            reading(world) == reading(&with)
        })
}

fn causes(config: &Config, scenario: &Scenario) -> Result<Causes, hapticd::sim::SimError> {
    let threshold = config.perception.map.occupied_threshold as f32;
    let mut c = Causes::default();
    let mut run = ClosedLoop::new(scenario, config)?.with_oracle(config);
    let mut oracle_as_delivered = Scorer::new(1e-3);
    while !run.over() {
        let delivered = f64::from(run.tick().magnitude_n);
        c.ticks += 1;
        let verdict = run.verdict();
        oracle_as_delivered.tick(verdict.force_n, verdict);
        if delivered <= verdict.force_n + MARGIN_N {
            continue;
        }
        c.phantom += 1;
        c.nothing_true += u64::from(verdict.threat.is_none());
        let Some(threat) = run.snapshot().threat else {
            continue;
        };
        c.held += u64::from(threat.held);
        if let Some(truth) = verdict.threat {
            let ahead = truth.path_length_m - threat.path_length_m;
            if ahead > 0.05 {
                c.nearer_far += 1;
            } else if ahead > 0.02 {
                c.nearer += 1;
            } else {
                c.level += 1;
            }
            c.faded += u64::from(truth.presence + 0.05 < threat.presence);
        }
        if c.phantom % UNHEARD_EVERY == 0 {
            let at = run.sim().pose() * threat.point;
            c.sampled += 1;
            // The datasheet's pattern A and B dowels, a quarter inch and an inch across.
            let [a, b, ..] = PATTERN_SIZES_M;
            c.unheard_quarter += u64::from(unheard(&run, at, a / 2.0));
            c.unheard_inch += u64::from(unheard(&run, at, b / 2.0));
        }
        let now = EPOCH_NS + run.sim().time_ns();
        let at = run.perception().pose_at(now) * threat.point;
        if run.perception().map().log_odds(at, now) >= threshold {
            c.occupied += 1;
        } else {
            c.arc += 1;
        }
    }
    let oracle = oracle_as_delivered.score();
    c.oracle_onsets = oracle.max_onsets_per_approach;
    c.oracle_pulsing = u32::from(oracle.max_onsets_per_approach > 1);
    c.runs = 1;
    Ok(c)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "config.toml".into());
    let base = Config::load(Path::new(&path)).map_err(|e| format!("{path}: {e}"))?;
    println!(
        "| scenario | phantom % of ticks | held % | nothing true % | nearer > 5 cm % | nearer 2–5 cm % | level % | faded % | occupied cell % | arc point % | unheard ¼ in % | unheard 1 in % | oracle's most onsets/approach | runs whose oracle pulses |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut all = Causes::default();
    for name in Scenario::list_in(Path::new(BUILTIN_DIR)) {
        let mut one = Causes::default();
        for surface in [Surface::Smooth, Surface::Rough] {
            let scenario = Scenario::builtin(&name)?.with_surface(surface);
            for law in [
                LawKind::Linear,
                LawKind::Exponential,
                LawKind::IncreasingLinear,
                LawKind::Staircase,
            ] {
                let mut config = base.clone();
                config.haptics.law = law;
                one.add(&causes(&config, &scenario)?);
            }
        }
        println!("{}", one.row(&name));
        all.add(&one);
    }
    println!("{}", all.row("**all**"));
    Ok(())
}
