//! Range frame to force sample across processes (SPEC §14): the runner writes RANGE
//! frames to a pseudo-terminal, stamping CLOCK_MONOTONIC just before each write;
//! `hapticd run` reads the other end; a subscriber process (the runner as a child)
//! stamps the first `ForceSample` whose `range_seq` is that frame's. The latency is
//! receive minus write. Its floor is half a tick on average: a frame lands at a
//! random phase of the 1 ms loop and waits for the next tick, so at quantile q the
//! floor is q × 1 ms, plus the handoff.

use crate::Ctx;
use crate::child::Poll;
use crate::report::{Row, Section, times};
use crate::scene::{DaemonSettings, Scene};
use crate::source::{Source, SourceKind};
use crate::stats::{self, Pcts, ratio};
use anyhow::{Context, Result};
use hapticd::config::MAX_SENSORS_IN_RING as MAX_SENSORS;
use hapticd::tools::cli::feed::AHEAD;
use std::collections::HashMap;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

/// How long.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Seconds of measurement.
    pub secs: f64,
    /// Frames per second written.
    pub rate_hz: f64,
}

impl Options {
    /// The durations of a full or a quick run.
    pub fn new(quick: bool) -> Self {
        Self {
            secs: if quick { 12.0 } else { 60.0 },
            rate_hz: 50.0,
        }
    }
}

/// One measured run.
struct Measured {
    /// Across processes: write to the pty → the subscriber's receipt.
    across: hdrhistogram::Histogram<u64>,
    /// Inside the daemon: `--hgrm` frame_to_force.
    internal: hdrhistogram::Histogram<u64>,
    missing: u64,
    sub_fifo: bool,
    sub_summary: String,
    load_before: String,
    load_after: String,
    summary: String,
}

/// Feeds the daemon configured by `settings` for `o.secs` and measures.
fn measure(ctx: &Ctx, o: &Options, settings: &DaemonSettings) -> Result<Measured> {
    let scene = Scene::new("latency", &ctx.hapticd)?;
    let mut source = Source::open(SourceKind::PtyFeed { rate_hz: o.rate_hz }, &scene)?;
    let config = scene.write_config(&scene.config_text(source.port(), settings))?;
    let hgrm = scene.dir.join("latency.hgrm");
    let hgrm_arg = hgrm.display().to_string();
    let mut daemon = scene.daemon(&config, &["--hgrm", &hgrm_arg])?;
    ctx.facts.take_loop_line(&daemon.wait_running()?);
    let poll = Poll::Sleep20;
    let mut sub = Command::new(&ctx.self_exe)
        .args(["child", "force-watch", "--fifo", "--poll", poll.name()])
        .args(["--prefix", &scene.prefix, "--domain", &scene.domain])
        .args(["--secs", &(o.secs + 2.0).to_string()])
        .stdout(Stdio::piped())
        .stdin(Stdio::null())
        .spawn()
        .context("start the force subscriber")?;
    let mut out = BufReader::new(sub.stdout.take().context("stdout")?);
    let mut line = String::new();
    out.read_line(&mut line)?;
    anyhow::ensure!(line.starts_with("ready"), "subscriber said {line:?}");
    let sub_fifo = line.contains("fifo=true");
    let load_before = crate::machine::loadavg();
    source.start()?;
    crate::progress(format!(
        "latency: {} s of frames at {} Hz through the pty",
        o.secs, o.rate_hz
    ));
    // One second to settle, then the measured frames.
    std::thread::sleep(Duration::from_secs(1));
    let first_measured = source.frames.load(std::sync::atomic::Ordering::Relaxed);
    std::thread::sleep(Duration::from_secs_f64(o.secs));
    let last_measured = source.frames.load(std::sync::atomic::Ordering::Relaxed);
    let load_after = crate::machine::loadavg();
    let mut received = HashMap::new();
    let mut sub_summary = String::new();
    for l in out.lines() {
        let l = l?;
        let w: Vec<&str> = l.split_whitespace().collect();
        match w.as_slice() {
            ["frame", r, t] => {
                if let (Ok(r), Ok(t)) = (r.parse::<u32>(), t.parse::<u64>()) {
                    received.entry(r).or_insert(t);
                }
            }
            ["samples", ..] => sub_summary = l.clone(),
            _ => {}
        }
    }
    let _ = sub.wait();
    let writes = std::mem::take(
        &mut *source
            .writes
            .lock()
            .map_err(|_| anyhow::anyhow!("poisoned"))?,
    );
    drop(source);
    let (status, summary) = daemon.stop()?;
    anyhow::ensure!(status.success(), "hapticd exited with {status}");
    let internal = crate::hgrm::merged(&hgrm, "frame_to_force")?;
    let mut hist = stats::histogram();
    let mut missing = 0u64;
    for (k, (seq, t_write)) in writes.into_iter().enumerate() {
        let k = k as u64;
        if k < first_measured || k >= last_measured {
            continue;
        }
        match received.get(&u32::from(seq)) {
            Some(&t) if t > t_write => stats::record(&mut hist, t - t_write),
            _ => missing += 1,
        }
    }
    Ok(Measured {
        across: hist,
        internal,
        missing,
        sub_fifo,
        sub_summary,
        load_before,
        load_after,
        summary,
    })
}

/// How far above the floor frame→force may be at p50 and p99 (SPEC §14).
const GOAL_OVER_FLOOR: f64 = 1.2;

/// The perception of the reference run: the per-reading references of SPEC §7.3
/// (exact + worst_case with the trim), in place of the evidence map.
const READINGS: &str = "[perception]\nmode = \"readings\"\n";

/// Runs the measurement: the default configuration, then the input threads pinned to
/// one CPU (`rt.input_cpu = 0`), then the per-reading references in place of the map
/// (`perception.mode = "readings"`), so the map's share is measured, not assumed.
pub fn run(ctx: &Ctx, o: Options) -> Result<Section> {
    let m = measure(ctx, &o, &DaemonSettings::default())?;
    let pinned = measure(
        ctx,
        &o,
        &DaemonSettings {
            input_cpu: Some(0),
            ..DaemonSettings::default()
        },
    )?;
    let readings = measure(
        ctx,
        &o,
        &DaemonSettings {
            extra: READINGS.into(),
            ..DaemonSettings::default()
        },
    )?;
    let readings_across = Pcts::of(&readings.across);
    let readings_internal = Pcts::of(&readings.internal);
    let Measured {
        across: hist,
        internal,
        missing,
        sub_fifo,
        sub_summary,
        load_before,
        load_after,
        summary,
    } = m;
    let p = Pcts::of(&hist);
    let period = 1e6; // ns at 1 kHz
    let floor = |q: f64| q * period;
    let internal_p = Pcts::of(&internal);
    let pinned_across = Pcts::of(&pinned.across);
    let pinned_internal = Pcts::of(&pinned.internal);
    let why = format!(
        "the floor alone (a frame waits for the next tick) is q × 1 ms; inside the daemon \
         (arrival → publish) it is p50 {:.0} µs, p99 {:.0} µs. The perception's processing of \
         the frame: with the per-reading references in place of the evidence map \
         (`perception.mode = \"readings\"`, next rows) inside the daemon is p50 {:.0} µs, \
         p99 {:.0} µs, and across processes p50 {:.0} µs, p99 {:.0} µs (the feed's frame holds \
         all {} sensors, and the {} that hear nothing each clear their cone out to \
         `perception.map.reliable_range`: the map hands the loop the frame's echoes first and \
         sweeps the cones after, `EvidenceMap::insert_deferred`). The hand-over from the ingest thread to the \
         perception thread on the other CPU: with both on one CPU (`rt.input_cpu = 0`) inside \
         the daemon is p50 {:.0} µs. The rest is the pty's hand-over to the reader (a kernel \
         worker) and the subscriber's poll (load average {} at the end, on {} cores)",
        internal_p.p50 / 1e3,
        internal_p.p99 / 1e3,
        readings_internal.p50 / 1e3,
        readings_internal.p99 / 1e3,
        readings_across.p50 / 1e3,
        readings_across.p99 / 1e3,
        MAX_SENSORS,
        MAX_SENSORS - AHEAD.len(),
        pinned_internal.p50 / 1e3,
        crate::machine::loadavg(),
        std::thread::available_parallelism().map_or(1, |n| n.get())
    );
    let mut rows = Vec::new();
    // SPEC §14: within 1.2× of the floor at p50 and p99 (0.6 and 1.188 ms).
    let goal = |q: f64| Some(GOAL_OVER_FLOOR * floor(q));
    for (name, q, ours, goal) in [
        ("p50", 0.5, p.p50, goal(0.5)),
        ("p99", 0.99, p.p99, goal(0.99)),
        ("p99.9", 0.999, p.p999, None),
    ] {
        let figure = format!(
            "frame→force across processes, {name} (source: pty feed at {:.0} Hz)",
            o.rate_hz
        );
        let ours_s = format!("{:.1} µs", ours / 1e3);
        let ref_s = format!("floor {:.0} µs", floor(q) / 1e3);
        let r = times(ratio(ours, floor(q)));
        rows.push(match goal {
            Some(g) => Row::new(
                figure,
                ours_s,
                ref_s,
                r,
                format!("≤ {GOAL_OVER_FLOOR}× the floor, {:.3} ms", g / 1e6),
                ours <= g,
                why.clone(),
            ),
            None => Row::info(figure, ours_s, ref_s, r),
        });
    }
    let internal = Pcts::of(&internal);
    let mut s = Section {
        title: "Range frame to force sample across processes".into(),
        rows,
        ..Section::default()
    };
    // A variant of the run beside the shipped one: across processes and inside the
    // daemon, against the floor.
    let variant = |name: &str, across: &Pcts, inside: &Pcts| {
        Row::info(
            format!("frame→force across processes, {name}"),
            format!(
                "p50 {:.1} µs, p99 {:.1} µs; inside the daemon p50 {:.1} µs, p99 {:.1} µs",
                across.p50 / 1e3,
                across.p99 / 1e3,
                inside.p50 / 1e3,
                inside.p99 / 1e3
            ),
            format!(
                "floor {:.0} µs, {:.0} µs",
                floor(0.5) / 1e3,
                floor(0.99) / 1e3
            ),
            times(ratio(across.p50, floor(0.5))),
        )
    };
    s.rows.push(variant(
        "input threads on one CPU (`rt.input_cpu = 0`)",
        &pinned_across,
        &pinned_internal,
    ));
    s.rows.push(variant(
        "the per-reading references in place of the map (`perception.mode = \"readings\"`)",
        &readings_across,
        &readings_internal,
    ));
    s.rows.push(Row::info(
        "frame→force inside the daemon (arrival → publish, `--hgrm` frame_to_force)",
        format!(
            "p50 {:.1} µs, p99 {:.1} µs",
            internal.p50 / 1e3,
            internal.p99 / 1e3
        ),
        "same run",
        "—",
    ));
    s.notes.push(format!(
        "{} frames of a wall 1.2 m ahead written at {} Hz (±20 % jitter, so they land at \
         every phase of the tick) to the pty master over {} s after 1 s of warm-up; a twist of \
         0.3 m/s on `<prefix>/twist` at 50 Hz; the daemon at `rt.priority = 80`, \
         `rt.input_priority = 70`, 1 kHz, not pinned; then the same with `rt.input_cpu = 0`, and with \
         `perception.mode = \"readings\"` (exact + worst_case, the map's reference). The subscriber \
         (`hapticd-bench child force-watch`, {}) polls `<prefix>/force` with a 20 µs sleep and \
         1 ns timer slack between empty polls. {} frames had no matching sample; the subscriber saw \
         {}. Load average {} before, {} after.",
        p.count + missing,
        o.rate_hz,
        o.secs,
        if sub_fifo {
            "SCHED_FIFO 70, as a real-time driver"
        } else {
            "SCHED_FIFO refused: normal scheduler"
        },
        missing,
        sub_summary,
        load_before,
        load_after
    ));
    s.notes.push(format!(
        "p50/p99/p99.9/max across processes {}; inside the daemon {}. Reference: the floor \
         q × 1 ms at quantile q (500 µs at p50, 990 µs at p99, 999 µs at p99.9).",
        p.us(),
        internal.us()
    ));
    s.notes.push(format!(
        "Daemon summary of the run: {}",
        crate::scene::summary_counters(&summary)
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    ));
    s.commands.push(format!(
        "{} run --config CONFIG --hgrm latency.hgrm   # rt.priority = 80, rt.rate_hz = 1000, serial.port = the pty",
        ctx.hapticd.display()
    ));
    s.commands.push(format!(
        "{} child force-watch --fifo --poll sleep20 --prefix P --domain D --secs {}",
        ctx.self_exe.display(),
        o.secs + 2.0
    ));
    Ok(s)
}
