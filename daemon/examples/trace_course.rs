//! Prints a scenario's closed-loop run every half second: pose, twist, force and threat,
//! and the oracle's force and threat from the true world (SPEC §11.2).
//!
//! `cargo run -p hapticd --release --example trace_course -- doorway exact worst_case trim linear [smooth|rough]`
//! (the scenario: a built-in name, or the path of a scenario file)
//! (the last: the surfaces, default the scenario's own). With `DUMP_AT=<tick>` it also
//! prints, at that tick (ms), each sensor's last simulated echo (its reading in inches,
//! the true range and the echo's path: specular, scatter, second reflection …), each
//! sensor's first candidate and the map's log-odds on a 5 cm grid of the base frame
//! around the threat (or ahead, without one; or around `DUMP_CENTRE=x,y` of the base
//! frame). With `HAPTICD_CONFIG=<file>` it starts from that configuration rather than the defaults
//! (the arguments still set the model, bearing, trim and law).
use hapticd::config::{BearingMode, Config, LawKind, ModelKind};
use hapticd::sim::{closed_loop::ClosedLoop, scenario::Scenario};

fn main() {
    let a: Vec<String> = std::env::args().skip(1).collect();
    let arg = |i: usize, d: &str| a.get(i).cloned().unwrap_or_else(|| d.into());
    // `HAPTICD_CONFIG=<file>`: start from that configuration rather than the defaults.
    let mut config = match std::env::var("HAPTICD_CONFIG") {
        Ok(path) => Config::load(std::path::Path::new(&path)).expect("config"),
        Err(_) => Config::default(),
    };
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
    let mut scenario = Scenario::resolve(&arg(0, "doorway"), None).expect("scenario");
    match arg(5, "").as_str() {
        "rough" => scenario = scenario.with_surface(hapticd::sim::world::Surface::Rough),
        "smooth" => scenario = scenario.with_surface(hapticd::sim::world::Surface::Smooth),
        _ => {}
    }
    let mut run = ClosedLoop::new(&scenario, &config)
        .expect("loop")
        .with_oracle(&config);
    let dump_at = std::env::var("DUMP_AT")
        .ok()
        .and_then(|v| v.parse::<u64>().ok());
    // `STEP_MS=<ms>`: print every that many ticks (default 500), from `FROM_MS` on.
    let env_u64 = |name: &str, default: u64| {
        std::env::var(name)
            .ok()
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(default)
            .max(1)
    };
    let (step, from) = (env_u64("STEP_MS", 500), env_u64("FROM_MS", 1));
    let mut k = 0u64;
    while !run.over() {
        let s = *run.tick();
        k += 1;
        if dump_at == Some(k) {
            dump(&run);
        }
        if k >= from && k.is_multiple_of(step) {
            let p = run.sim().pose();
            let t = run.sim().twist();
            let th = run.snapshot().threat;
            println!(
                "t {:6.3} pose ({:5.2} {:5.2} {:5.1}°) v ({:5.2} {:5.2} {:5.2}) F {:4.2} flags {:#x} threat {} | oracle F {:4.2} {}",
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
                    "s{} x {:.3} ttc {:.2} presence {:.2} pt ({:.3} {:.3}) held {}",
                    t.sensor, t.path_length_m, t.ttc_s, t.presence, t.point.x, t.point.y, t.held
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

/// The first candidate of each sensor, and the map's log-odds around the threat.
fn dump(run: &ClosedLoop) {
    let now = hapticd::sim::closed_loop::EPOCH_NS + run.sim().time_ns();
    let perception = run.perception();
    let pose = perception.pose_at(now);
    for id in 1..=12u8 {
        if let Some(e) = run.sim().echo(id) {
            println!(
                "echo s{id} {} in ({:?} m, {:?}){}",
                e.inches,
                e.true_range_m,
                e.path,
                if e.valid { "" } else { " lost" }
            );
        }
    }
    for o in perception.obstacles().iter() {
        println!(
            "s{} r {:.3} pt ({:.3} {:.3}) path {:?}",
            o.reading.sensor, o.reading.range_m, o.point.x, o.point.y, o.assessment.path_length_m
        );
    }
    // `DUMP_CENTRE=x,y`: the grid's centre in the base frame, rather than the threat.
    let chosen = std::env::var("DUMP_CENTRE").ok().and_then(|v| {
        let (x, y) = v.split_once(',')?;
        Some(nalgebra::Point2::new(x.parse().ok()?, y.parse().ok()?))
    });
    let centre = chosen.unwrap_or_else(|| {
        run.snapshot()
            .threat
            .map_or(nalgebra::Point2::new(1.0, 0.0), |t| t.point)
    });
    print!("  y \\ x");
    for i in -6..=6 {
        print!("{:6.2}", centre.x + f64::from(i) * 0.05);
    }
    println!();
    for j in (-8..=8).rev() {
        let y = centre.y + f64::from(j) * 0.05;
        print!("{y:7.2}");
        for i in -6..=6 {
            let x = centre.x + f64::from(i) * 0.05;
            let l = perception
                .map()
                .log_odds(pose * nalgebra::Point2::new(x, y), now);
            print!("{l:6.1}");
        }
        println!();
    }
}
