//! Tick jitter of hapticd's haptic loop against `cyclictest` (Debian `rt-tests`) at
//! the same SCHED_FIFO priority, interval, duration and CPU pin, interleaved A B A B
//! (SPEC §14); then the same with `stress-ng` loading the other core. Jitter is the
//! wake-up lateness, actual − scheduled, for both: hapticd's from its `--hgrm` log
//! (tag `tick_jitter`), cyclictest's from its JSON histogram.

use crate::Ctx;
use crate::report::{Row, Section, times};
use crate::scene::{DaemonSettings, Scene};
use crate::source::{Source, SourceKind};
use crate::stats::{self, Pcts, ratio};
use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// How long and where.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Seconds per run.
    pub secs: u32,
    /// Rounds of A B.
    pub rounds: u32,
    /// The CPU both loops are pinned to; the stress load runs on the other.
    pub cpu: usize,
    /// SCHED_FIFO priority of both.
    pub priority: u8,
}

impl Options {
    /// The durations of a full or a quick run.
    pub fn new(quick: bool) -> Self {
        Self {
            secs: if quick { 4 } else { 10 },
            rounds: if quick { 2 } else { 4 },
            cpu: 1,
            priority: 80,
        }
    }
}

/// The cyclictest command line of one run.
pub fn cyclictest_args(o: &Options, json: &std::path::Path) -> Vec<String> {
    vec![
        "-m".into(),
        "-p".into(),
        o.priority.to_string(),
        "-i".into(),
        "1000".into(),
        "-l".into(),
        (o.secs * 1000).to_string(),
        "-h".into(),
        "10000".into(),
        "-q".into(),
        "-a".into(),
        o.cpu.to_string(),
        "--default-system".into(),
        format!("--json={}", json.display()),
    ]
}

/// cyclictest's histogram (whole µs, truncated) as ns at the middle of each bucket;
/// the overflows (beyond 10 ms) at its max.
fn cyclictest_histogram(json: &std::path::Path) -> Result<Histogram<u64>> {
    let text = std::fs::read_to_string(json).with_context(|| format!("read {}", json.display()))?;
    let v: serde_json::Value = serde_json::from_str(&text).context("cyclictest JSON")?;
    let t = &v["thread"]["0"];
    let mut h = stats::histogram();
    let mut counted = 0;
    if let Some(buckets) = t["histogram"].as_object() {
        for (us, n) in buckets {
            let (Ok(us), Some(n)) = (us.parse::<u64>(), n.as_u64()) else {
                continue;
            };
            let _ = h.record_n((us * 1000 + 500).max(1), n);
            counted += n;
        }
    }
    let cycles = t["cycles"].as_u64().unwrap_or(counted);
    let max_us = t["max"].as_u64().unwrap_or(0);
    if cycles > counted {
        let _ = h.record_n(max_us * 1000 + 500, cycles - counted);
    }
    if h.is_empty() {
        bail!("cyclictest recorded nothing: {text}");
    }
    Ok(h)
}

fn run_cyclictest(o: &Options, scene: &Scene) -> Result<(Histogram<u64>, String)> {
    let json = scene.dir.join("cyclictest.json");
    let args = cyclictest_args(o, &json);
    let out = Command::new("cyclictest")
        .args(&args)
        .stdin(Stdio::null())
        .output()
        .context("cyclictest (Debian: apt-get install rt-tests)")?;
    if !out.status.success() {
        bail!(
            "cyclictest failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok((
        cyclictest_histogram(&json)?,
        format!("cyclictest {}", args.join(" ")),
    ))
}

/// The CPU the input threads go to: another than the loop's.
fn other_cpu(cpu: usize) -> usize {
    if cpu == 0 { 1 } else { 0 }
}

fn run_hapticd(ctx: &Ctx, o: &Options, scene: &Scene) -> Result<(Histogram<u64>, String)> {
    let mut source = Source::open(SourceKind::PtyFeed { rate_hz: 20.0 }, scene)?;
    // The loop alone on its CPU, as cyclictest is; the input threads on the other.
    let settings = DaemonSettings {
        priority: o.priority,
        cpu: Some(o.cpu),
        input_cpu: Some(other_cpu(o.cpu)),
        ..DaemonSettings::default()
    };
    let config = scene.write_config(&scene.config_text(source.port(), &settings))?;
    let hgrm = scene.dir.join("jitter.hgrm");
    let hgrm_arg = hgrm.display().to_string();
    let mut daemon = scene.daemon(&config, &["--hgrm", &hgrm_arg])?;
    ctx.facts.take_loop_line(&daemon.wait_running()?);
    source.start()?;
    std::thread::sleep(Duration::from_secs(u64::from(o.secs)));
    let (status, _) = daemon.stop()?;
    drop(source);
    if !status.success() {
        bail!("hapticd exited with {status}");
    }
    Ok((
        crate::hgrm::merged(&hgrm, "tick_jitter")?,
        format!(
            "{} run --config CONFIG --hgrm jitter.hgrm   # rt.priority = {}, rt.rate_hz = 1000, rt.cpu = {}, rt.lock_memory = true; pty feed at 20 Hz; SIGINT after {} s",
            ctx.hapticd.display(),
            o.priority,
            o.cpu,
            o.secs
        ),
    ))
}

fn stress(o: &Options, total_s: u32) -> Result<(Child, String)> {
    let other = if o.cpu == 0 { 1 } else { 0 };
    let args = [
        "--cpu".to_owned(),
        "1".to_owned(),
        "--taskset".to_owned(),
        other.to_string(),
        "--timeout".to_owned(),
        format!("{total_s}s"),
        "--quiet".to_owned(),
    ];
    let child = Command::new("stress-ng")
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("stress-ng (Debian: apt-get install stress-ng)")?;
    Ok((child, format!("stress-ng {}", args.join(" "))))
}

/// Runs both conditions.
pub fn run(ctx: &Ctx, o: Options) -> Result<Section> {
    let mut section = Section {
        title: "Tick jitter against cyclictest".into(),
        ..Section::default()
    };
    for loaded in [false, true] {
        let condition = if loaded {
            "other core loaded by stress-ng"
        } else {
            "no added load"
        };
        let load_before = crate::machine::loadavg();
        let mut stressor = None;
        if loaded {
            // Long enough for every run of this condition; stopped at its end.
            let total = o.rounds * (2 * o.secs + 10) + 30;
            let (child, cmd) = stress(&o, total)?;
            section.commands.push(cmd);
            stressor = Some(child);
            std::thread::sleep(Duration::from_secs(1));
        }
        let (mut ours, mut reference) = (stats::histogram(), stats::histogram());
        let result = (|| -> Result<()> {
            for round in 0..o.rounds {
                let scene = Scene::new("jitter", &ctx.hapticd)?;
                crate::progress(format!(
                    "jitter ({condition}): round {}/{}, cyclictest {} s",
                    round + 1,
                    o.rounds,
                    o.secs
                ));
                let (h, cmd) = run_cyclictest(&o, &scene)?;
                reference.add(&h).map_err(|e| anyhow::anyhow!("{e:?}"))?;
                if round == 0 && !loaded {
                    section.commands.push(cmd);
                }
                crate::progress(format!(
                    "jitter ({condition}): round {}/{}, hapticd {} s",
                    round + 1,
                    o.rounds,
                    o.secs
                ));
                let (h, cmd) = run_hapticd(ctx, &o, &scene)?;
                ours.add(&h).map_err(|e| anyhow::anyhow!("{e:?}"))?;
                if round == 0 && !loaded {
                    section.commands.push(cmd);
                }
            }
            Ok(())
        })();
        if let Some(mut s) = stressor {
            let _ = s.kill();
            let _ = s.wait();
        }
        result?;
        let (a, b) = (Pcts::of(&ours), Pcts::of(&reference));
        for (name, x, y, goal) in [
            ("p50", a.p50, b.p50, false),
            ("p99", a.p99, b.p99, true),
            ("p99.9", a.p999, b.p999, true),
            ("max", a.max, b.max, false),
        ] {
            let figure = format!("tick jitter {name}, {condition}");
            let (ours_s, ref_s) = (
                format!("{:.1} µs", x / 1e3),
                format!("cyclictest {:.1} µs", y / 1e3),
            );
            let r = ratio(x, y);
            section.rows.push(if goal {
                Row::new(
                    figure,
                    ours_s,
                    ref_s,
                    times(r),
                    "≤ 1.25× cyclictest",
                    r <= 1.25,
                    "",
                )
            } else {
                Row::info(figure, ours_s, ref_s, times(r))
            });
        }
        section.notes.push(format!(
            "{condition}: hapticd {} ticks, p50/p99/p99.9/max {}; cyclictest {} loops, {}. Load \
             average {load_before} before, {} after (the machine is shared: other processes run too).",
            a.count,
            a.us(),
            b.count,
            b.us(),
            crate::machine::loadavg()
        ));
    }
    section.notes.insert(
        0,
        format!(
            "A B A B: {} rounds of cyclictest then hapticd, {} s each, per condition. Both at \
             SCHED_FIFO priority {}, 1 ms interval, clock_nanosleep(TIMER_ABSTIME) on CLOCK_MONOTONIC, \
             mlockall, the measuring thread pinned to CPU {}. hapticd runs the whole daemon (fed by \
             the pty at 20 Hz with a twist, publishing every tick), its input threads pinned to \
             CPU {} (`rt.input_cpu`) so the loop has its CPU to itself as cyclictest does; \
             cyclictest only sleeps and measures. cyclictest runs with `--default-system`, so it does not hold \
             /dev/cpu_dma_latency at 0 for itself, and both see the same power management. \
             cyclictest reports whole µs (truncated): its buckets are taken at their middle (+0.5 µs).",
            o.rounds,
            o.secs,
            o.priority,
            o.cpu,
            other_cpu(o.cpu)
        ),
    );
    Ok(section)
}
