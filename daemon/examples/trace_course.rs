//! Prints a scenario's closed-loop run every half second: pose, twist, force and threat,
//! and the oracle's force and threat from the true world (SPEC §11.2).
//!
//! `cargo run -p hapticd --release --example trace_course -- doorway exact worst_case trim linear`
use hapticd::config::{BearingMode, Config, LawKind, ModelKind};
use hapticd::sim::{closed_loop::ClosedLoop, scenario::Scenario};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.into());
    let mut config = Config::default();
    config.collision.model = if arg(1, "exact") == "thesis" {
        ModelKind::Thesis
    } else {
        ModelKind::Exact
    };
    config.collision.bearing = if arg(2, "worst_case") == "axis" {
        BearingMode::Axis
    } else {
        BearingMode::WorstCase
    };
    config.collision.free_space_trim = arg(3, "trim") == "trim";
    config.haptics.law = match arg(4, "linear").as_str() {
        "exponential" => LawKind::Exponential,
        "increasing_linear" => LawKind::IncreasingLinear,
        "staircase" => LawKind::Staircase,
        _ => LawKind::Linear,
    };
    let scenario = Scenario::builtin(&arg(0, "doorway")).expect("scenario");
    let mut run = ClosedLoop::new(&scenario, &config)
        .expect("loop")
        .with_oracle(&config);
    let mut k = 0u64;
    while !run.over() {
        let s = *run.tick();
        k += 1;
        if k.is_multiple_of(500) {
            let p = run.sim().pose();
            let t = run.sim().twist();
            let th = run.snapshot().threat;
            println!(
                "t {:5.1} pose ({:5.2} {:5.2} {:5.1}°) v ({:5.2} {:5.2} {:5.2}) F {:4.2} flags {:#x} threat {} | oracle F {:4.2} {}",
                k as f64 / 1000.0,
                p.translation.x,
                p.translation.y,
                p.rotation.angle().to_degrees(),
                t.vx,
                t.vy,
                t.wz,
                s.magnitude_n,
                s.flags,
                th.map_or("-".into(), |t| format!(
                    "s{} x {:.3} pt ({:.3} {:.3}) held {}",
                    t.sensor, t.path_length_m, t.point.x, t.point.y, t.held
                )),
                run.verdict().force_n,
                run.verdict().threat.map_or("-".into(), |t| format!(
                    "x {:.3} ttc {:.2} at ({:.3} {:.3}) held {}",
                    t.path_length_m, t.ttc_s, t.contact.x, t.contact.y, t.held
                )),
            );
        }
    }
    println!("{:?}", run.outcome());
}
