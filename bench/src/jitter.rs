//! Tick jitter of hapticd's haptic loop against `cyclictest` (Debian `rt-tests`) at
//! the same SCHED_FIFO priority, interval and CPU pin, interleaved A B B A (SPEC §14);
//! then the same with `stress-ng` loading the other core. Jitter is the wake-up
//! lateness, actual − scheduled, for both: hapticd's from its `--hgrm` log (tag
//! `tick_jitter`), cyclictest's from its JSON histogram.
//!
//! A maximum over a short run is the VM's noise, not a figure (issue 11), so the
//! rows are counts: wake-ups later than 1, 5 and 10 ms per 10 minutes, each side
//! against the other, with p99 and p99.9. While each run goes, a tracefs capture
//! ([`crate::trace`]) watches the loop's CPU and attributes every wake-up later than
//! 5 ms to a [`Class`]: the VM (no runnable competitor, the vCPU was not running,
//! or an interrupt handler that ran for milliseconds), ours (a thread of the process
//! under test), the harness (the benchmark's own threads) or other (any other task),
//! naming what ran. `/proc/stat` steal is read over each side and condition, and
//! around each stall, and `/proc/interrupts` over each run: the interrupts of each
//! kind that reached the loops' CPU per second of each side ([`crate::interrupts`]),
//! whether hapticd draws more timer or IPI traffic there than cyclictest. The
//! benchmark's own threads are pinned to the other CPU ([`crate::harness`]) for the
//! whole run.

use crate::Ctx;
use crate::interrupts::Counts;
use crate::machine::{Steal, StealSpent};
use crate::report::{Row, Section, times};
use crate::scene::{DaemonSettings, Scene};
use crate::source::{Source, SourceKind};
use crate::stats::{self, Pcts, ratio};
use crate::trace::{Capture, Class, Stall};
use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

/// The lateness thresholds of the counts (ms).
pub const LATE_MS: [u64; 3] = [1, 5, 10];

/// Rounds of a full run: 20 s per side each. The host takes the vCPU away in bursts
/// that come and go within a minute or two (in the run of BENCHMARKS.md's "Tick
/// jitter on a host stealing 5–9 % of the CPU", in 60 s rounds, one side's round
/// lost 0.4 to 14.3 s of CPU 1 to steal, and a round and the other side's beside it
/// differed up to elevenfold), so the counts of two sides follow where the
/// bursts fell: the shorter the rounds, the more of them each side samples, and the
/// more alike the host is to both. A round costs about 2 s of start and trace beside
/// its 20 s.
pub const FULL_ROUNDS: u32 = 30;

/// Whether hapticd runs before cyclictest in round `round` (from 0): A B, then B A,
/// and so on, so that a host whose steal drifts over a pair of runs does not load the
/// same side each time.
pub fn hapticd_first(round: u32) -> bool {
    round % 2 == 1
}

/// Wake-ups later than this are attributed by tracing (ns).
pub const STALL_NS: u64 = 5_000_000;

/// The `comm` of hapticd's loop thread (`hapticd-loop`) and of cyclictest's.
const TRACED: [&str; 2] = ["hapticd-loop", "cyclictest"];

/// How long and where.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Seconds per side and condition, split into `rounds` runs.
    pub secs: u32,
    /// Rounds of A B.
    pub rounds: u32,
    /// The CPU both loops are pinned to; the stress load runs on the other.
    pub cpu: usize,
    /// SCHED_FIFO priority of both.
    pub priority: u8,
    /// Whether to attribute stalls with tracefs (needs root).
    pub trace: bool,
    /// Whether to run the interleaved comparison (the goal rows).
    pub interleaved: bool,
    /// Whether to run both loops side by side, at once on the same CPU: the test of
    /// whose the stalls are ([`side_by_side`]).
    pub side_by_side: bool,
    /// The conditions to run: `[false, true]` (idle, then the other core loaded), or
    /// one of them.
    pub conditions: &'static [bool],
}

impl Options {
    /// A full run (10 minutes per side and condition, in [`FULL_ROUNDS`] rounds) or a
    /// quick one (20 s in 2 rounds); `secs` overrides the duration.
    pub fn new(quick: bool, secs: Option<u32>) -> Self {
        Self {
            secs: secs.unwrap_or(if quick { 20 } else { 600 }).max(1),
            rounds: if quick { 2 } else { FULL_ROUNDS },
            cpu: 1,
            priority: 80,
            trace: true,
            interleaved: true,
            side_by_side: true,
            conditions: &[false, true],
        }
    }

    /// Seconds of one run.
    pub fn run_secs(&self) -> u32 {
        (self.secs / self.rounds.max(1)).max(1)
    }

    /// Seconds measured per side and condition.
    pub fn measured_secs(&self) -> u32 {
        self.run_secs() * self.rounds.max(1)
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
        (o.run_secs() * 1000).to_string(),
        "-h".into(),
        "10000".into(),
        "-q".into(),
        "-a".into(),
        o.cpu.to_string(),
        "--default-system".into(),
        format!("--json={}", json.display()),
    ]
}

/// Values in `h` later than `ms` (ns histogram).
pub fn later_than(h: &Histogram<u64>, ms: u64) -> u64 {
    let limit = ms * 1_000_000;
    h.iter_recorded()
        .filter(|v| h.lowest_equivalent(v.value_iterated_to()) > limit)
        .map(|v| v.count_at_value())
        .sum()
}

/// `count` over `secs`, scaled to 10 minutes.
pub fn per_10_min(count: u64, secs: u32) -> f64 {
    count as f64 * 600.0 / f64::from(secs.max(1))
}

/// `late` ticks per second of the hypervisor's steal of the loops' CPU, `steal_s`
/// seconds of it; none without steal.
///
/// On a VM whose host takes the vCPU away in bursts, a side's late ticks follow the
/// steal that fell on its rounds, and the raw counts of two sides run one after the
/// other compare where the bursts fell. Per second of steal, two loops that lose
/// ticks to the host alike come out alike.
pub fn per_steal_second(late: u64, steal_s: f64) -> Option<f64> {
    (steal_s > 0.0).then(|| late as f64 / steal_s)
}

/// Whether a count meets the goal: at most 1.5× cyclictest's (so none when it had
/// none).
pub fn count_met(ours: f64, reference: f64) -> bool {
    ours <= 1.5 * reference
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

/// What one run measured: its histogram, its command line, and the pid of the
/// process under test (whose threads are "ours" in its stalls).
struct Run {
    hist: Histogram<u64>,
    command: String,
    pid: Option<u32>,
}

fn run_cyclictest(o: &Options, scene: &Scene) -> Result<Run> {
    let json = scene.dir.join("cyclictest.json");
    let args = cyclictest_args(o, &json);
    let mut command = Command::new("cyclictest");
    let child = crate::harness::unpinned(&mut command)
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("cyclictest (Debian: apt-get install rt-tests)")?;
    let pid = child.id();
    let out = child.wait_with_output().context("wait for cyclictest")?;
    if !out.status.success() {
        bail!(
            "cyclictest failed ({}): {}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    }
    Ok(Run {
        hist: cyclictest_histogram(&json)?,
        command: format!("cyclictest {}", args.join(" ")),
        pid: Some(pid),
    })
}

/// The CPU the input threads go to: another than the loop's.
fn other_cpu(cpu: usize) -> usize {
    if cpu == 0 { 1 } else { 0 }
}

fn run_hapticd(ctx: &Ctx, o: &Options, scene: &Scene) -> Result<Run> {
    let secs = Duration::from_secs(u64::from(o.run_secs()));
    run_hapticd_while(ctx, o, scene, 0, || {
        std::thread::sleep(secs);
        Ok(())
    })
    .map(|(run, ())| run)
}

/// hapticd as [`run_hapticd`] runs it, for as long as `during` takes once the daemon
/// is running and fed; its histogram leaves out the first and last `trim` report
/// intervals (`telemetry.report_every`, 1 s), its start and stop.
fn run_hapticd_while<T>(
    ctx: &Ctx,
    o: &Options,
    scene: &Scene,
    trim: usize,
    during: impl FnOnce() -> Result<T>,
) -> Result<(Run, T)> {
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
    let pid = daemon.pid();
    source.start()?;
    let meanwhile = during();
    let (status, _) = daemon.stop()?;
    drop(source);
    let meanwhile = meanwhile?;
    if !status.success() {
        bail!("hapticd exited with {status}");
    }
    Ok((
        Run {
            hist: crate::hgrm::merged_trimmed(&hgrm, "tick_jitter", trim)?,
            command: format!(
                "{} run --config CONFIG --hgrm jitter.hgrm   # rt.priority = {}, rt.rate_hz = 1000, rt.cpu = {}, rt.lock_memory = true; pty feed at 20 Hz; SIGINT after {} s",
                ctx.hapticd.display(),
                o.priority,
                o.cpu,
                o.run_secs()
            ),
            pid,
        },
        meanwhile,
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

/// One side (hapticd or cyclictest) of one condition, summed over its rounds.
struct Side {
    hist: Histogram<u64>,
    steal: StealSpent,
    stalls: Vec<Stall>,
    traced: Histogram<u64>,
    /// Wake-ups of same-named threads of other processes, left out of `traced`.
    left_out: u64,
    /// Whether the steal counter was read around every run's stalls.
    steal_read: bool,
    /// Each run's ticks later than 1 ms and the steal of the loops' CPU (ticks of
    /// `/proc/stat`) while it ran, in order.
    runs: Vec<(u64, u64)>,
    /// The interrupts that reached the loops' CPU while its runs went, and how long
    /// they went (s, start and stop included).
    irq: Counts,
    irq_secs: f64,
}

impl Side {
    fn new() -> Self {
        Self {
            hist: stats::histogram(),
            steal: StealSpent::default(),
            stalls: Vec::new(),
            traced: stats::histogram(),
            left_out: 0,
            steal_read: true,
            runs: Vec::new(),
            irq: Counts::default(),
            irq_secs: 0.0,
        }
    }

    /// The stalls of `class`.
    fn of(&self, class: Class) -> impl Iterator<Item = &Stall> {
        self.stalls.iter().filter(move |s| s.class == class)
    }

    /// `VM a · ours b · harness c · other d (of n)`.
    fn by_class(&self) -> String {
        format!("{} (of {})", by_class(&self.stalls), self.stalls.len())
    }

    /// Runs `f` with the steal and, when `trace`, a tracefs capture around it.
    fn measure(
        &mut self,
        o: &Options,
        trace: &mut Result<(), String>,
        f: impl FnOnce() -> Result<Run>,
    ) -> Result<String> {
        let capture = start_capture(o, trace);
        let steal = Steal::start(o.cpu);
        let (irq, began) = (Counts::now(o.cpu), std::time::Instant::now());
        let result = f();
        self.irq_secs += began.elapsed().as_secs_f64();
        self.irq.add(&Counts::now(o.cpu).since(&irq));
        let spent = steal.since();
        self.steal.add(&spent);
        if let Some(c) = capture {
            let under_test = result.as_ref().ok().and_then(|r| r.pid);
            match c.finish(under_test) {
                Ok(r) => {
                    self.traced
                        .add(&r.lateness)
                        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
                    self.stalls.extend(r.stalls);
                    self.left_out += r.others_left_out;
                    self.steal_read &= r.steal_read;
                    if !r.missing_events.is_empty() && trace.is_ok() {
                        crate::progress(format!(
                            "jitter: this kernel lacks the trace events {}",
                            r.missing_events.join(", ")
                        ));
                    }
                }
                Err(e) => *trace = Err(format!("{e:#}")),
            }
        }
        let run = result?;
        self.hist
            .add(&run.hist)
            .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        self.runs.push((later_than(&run.hist, 1), spent.cpu.0));
        Ok(run.command)
    }
}

/// The rounds of one condition, one by one: each side's ticks later than 1 ms and the
/// steal of the loops' CPU while it ran. A difference that every round shows is the
/// loop's or its process's; one that a few rounds carry is the machine's at that time
/// (the host busier then), which the A B order spreads over both sides only on average.
fn round_note(condition: &str, cpu: usize, ours: &Side, reference: &Side) -> String {
    let ms = crate::machine::ms_per_tick();
    let rounds: Vec<String> = reference
        .runs
        .iter()
        .zip(&ours.runs)
        .enumerate()
        .map(|(i, ((rl, rs), (ol, os)))| {
            format!(
                "{}: {rl} · {:.0} | {ol} · {:.0}",
                i + 1,
                *rs as f64 * ms,
                *os as f64 * ms
            )
        })
        .collect();
    format!(
        "{condition}, round by round (cyclictest | hapticd: ticks later than 1 ms · steal of \
         CPU {cpu} in ms while it ran): {}",
        rounds.join("; ")
    )
}

/// The interrupts that reached the loops' CPU per second of each side's runs: whether
/// hapticd draws more of them there than cyclictest (issue 11: the local timer, the
/// function-call and rescheduling IPIs a process's other threads can send).
fn irq_note(condition: &str, cpu: usize, ours: &Side, reference: &Side) -> String {
    if ours.irq.0.is_empty() && reference.irq.0.is_empty() {
        return format!("{condition}: /proc/interrupts could not be read for CPU {cpu}.");
    }
    format!(
        "{condition}, interrupts reaching CPU {cpu} per second while each side ran (`/proc/interrupts`, \
         hapticd | cyclictest, over {:.0} and {:.0} s, start and stop included; kinds of at least \
         0.1 a second): {}",
        ours.irq_secs,
        reference.irq_secs,
        crate::interrupts::compare(
            &ours.irq,
            ours.irq_secs,
            &reference.irq,
            reference.irq_secs,
            0.1
        )
    )
}

/// A tracefs capture of the loops' CPU, while tracing works; the first failure turns
/// `trace` off for the rest of the run, with its reason.
fn start_capture(o: &Options, trace: &mut Result<(), String>) -> Option<Capture> {
    if trace.is_err() {
        return None;
    }
    match Capture::start(o.cpu, other_cpu(o.cpu), &TRACED, STALL_NS) {
        Ok(c) => Some(c),
        Err(e) => {
            *trace = Err(format!("{e:#}"));
            None
        }
    }
}

/// Where the trace of every stall is written, one file each.
fn stalls_dir() -> PathBuf {
    std::env::temp_dir().join(format!("hapticd-bench-stalls-{}", std::process::id()))
}

/// `VM a · ours b · harness c · other d`: the stalls counted by class.
pub fn by_class(stalls: &[Stall]) -> String {
    Class::ALL
        .iter()
        .map(|c| {
            let n = stalls.iter().filter(|s| s.class == *c).count();
            let name = if *c == Class::Vm { "VM" } else { c.name() };
            format!("{name} {n}")
        })
        .collect::<Vec<_>>()
        .join(" · ")
}

/// How many stalls of each class the notes list with their trace; the rest are
/// counted.
const LISTED_PER_CLASS: usize = 20;

/// The notes on one side's stalls, grouped by class (the guest's classes first,
/// since those are the ones to act on), each with the file its trace is saved in.
fn stall_notes(side: &str, condition: &str, stalls: &[Stall]) -> Vec<String> {
    let saved = save_stalls(side, condition, stalls);
    let mut out = Vec::new();
    for class in [Class::Ours, Class::Harness, Class::Other, Class::Vm] {
        let of: Vec<&String> = stalls
            .iter()
            .zip(&saved)
            .filter(|(s, _)| s.class == class)
            .map(|(_, line)| line)
            .collect();
        for line in of.iter().take(LISTED_PER_CLASS) {
            out.push(format!(
                "{condition}, {side} stall ({}): {line}",
                class.name()
            ));
        }
        if of.len() > LISTED_PER_CLASS {
            out.push(format!(
                "{condition}: {} more {side} stalls of {}, traces in {}",
                of.len() - LISTED_PER_CLASS,
                class.name(),
                stalls_dir().display()
            ));
        }
    }
    let vm: Vec<&Stall> = stalls.iter().filter(|s| s.class == Class::Vm).collect();
    if !vm.is_empty() {
        let read = vm.iter().filter(|s| s.steal_ticks.is_some()).count();
        let moved = vm.iter().filter(|s| s.steal_moved()).count();
        out.push(format!(
            "{condition}, {side}: of its {} stalls of the VM, the steal counter of the loop's \
             CPU was read around {read} and moved around {moved} (`/proc/stat` counts steal in \
             10 ms ticks, so a 5 ms stall may leave it unmoved)",
            vm.len()
        ));
    }
    out
}

fn save_stalls(side: &str, condition: &str, stalls: &[Stall]) -> Vec<String> {
    let dir = stalls_dir();
    let mut out = Vec::new();
    for (i, s) in stalls.iter().enumerate() {
        let tag = if condition.contains("stress") {
            "loaded"
        } else {
            "idle"
        };
        let mode = if condition.starts_with("side by side") {
            "side-by-side-"
        } else {
            ""
        };
        let path = dir.join(format!("{side}-{mode}{tag}-{i}.trace"));
        let saved = std::fs::create_dir_all(&dir)
            .and_then(|()| std::fs::write(&path, s.lines.join("\n") + "\n"))
            .map(|()| format!(" (trace: {})", path.display()))
            .unwrap_or_default();
        out.push(format!("{}{saved}", s.describe()));
    }
    out
}

/// The name of a condition.
fn condition_name(loaded: bool) -> &'static str {
    if loaded {
        "other core loaded by stress-ng"
    } else {
        "no added load"
    }
}

/// Whether two stalls overlap in time: both loops were late at once.
fn at_once(a: &Stall, b: &Stall) -> bool {
    a.deadline_ns <= b.running_ns && b.deadline_ns <= a.running_ns
}

/// `count` among `samples` wake-ups of a 1 ms loop, scaled to 10 minutes.
fn per_10_min_of(count: u64, samples: u64) -> f64 {
    count as f64 * 600_000.0 / (samples.max(1) as f64)
}

/// Both loops at once, on the same CPU at the same priority: `o.rounds` runs in which
/// hapticd starts and cyclictest runs `o.run_secs()` beside its loop.
///
/// This is the test of whose the stalls are. When the vCPU is not running, every task
/// on it is late at the same moment, so a stall of the VM makes both loops late at
/// once, while a stall of hapticd's own makes only its loop late. And both loops see
/// the same guest here: if hapticd's counts exceed cyclictest's in the interleaved
/// rounds but not side by side, the VM stalls more often while the daemon runs, for
/// any loop on that CPU, and the difference is not in the loop's code. The two loops
/// delay each other by their work (microseconds) when their wake-ups meet, so the
/// percentiles here are not figures; the counts beyond 1 ms are.
fn side_by_side(
    ctx: &Ctx,
    o: &Options,
    loaded: bool,
    trace: &mut Result<(), String>,
    section: &mut Section,
) -> Result<()> {
    let condition = condition_name(loaded);
    let load_before = crate::machine::loadavg();
    let mut stressor = None;
    if loaded {
        let total = o.rounds * (o.run_secs() + 15) + 30;
        let (child, cmd) = stress(o, total)?;
        section.commands.push(cmd);
        stressor = Some(child);
        std::thread::sleep(Duration::from_secs(1));
    }
    let (mut ours, mut reference) = (stats::histogram(), stats::histogram());
    let mut stalls: Vec<Stall> = Vec::new();
    let result = (|| -> Result<()> {
        for round in 0..o.rounds {
            let scene = Scene::new("jitter", &ctx.hapticd)?;
            crate::progress(format!(
                "jitter side by side ({condition}): round {}/{}, hapticd and cyclictest {} s",
                round + 1,
                o.rounds,
                o.run_secs()
            ));
            let capture = start_capture(o, trace);
            let (h, c) = run_hapticd_while(ctx, o, &scene, 1, || run_cyclictest(o, &scene))?;
            if let Some(capture) = capture {
                // Every process's stalls: both loops are measured.
                match capture.finish(None) {
                    Ok(r) => stalls.extend(r.stalls),
                    Err(e) => *trace = Err(format!("{e:#}")),
                }
            }
            ours.add(&h.hist).map_err(|e| anyhow::anyhow!("{e:?}"))?;
            reference
                .add(&c.hist)
                .map_err(|e| anyhow::anyhow!("{e:?}"))?;
        }
        Ok(())
    })();
    if let Some(mut s) = stressor {
        let _ = s.kill();
        let _ = s.wait();
    }
    result?;
    let place = format!("side by side on CPU {}, {condition}", o.cpu);
    for ms in LATE_MS {
        let (n, m) = (later_than(&ours, ms), later_than(&reference, ms));
        let (x, y) = (
            per_10_min_of(n, ours.len()),
            per_10_min_of(m, reference.len()),
        );
        section.rows.push(Row::new(
            format!("ticks later than {ms} ms per 10 min, {place}"),
            format!("{x:.1} ({n} of {})", ours.len()),
            format!("cyclictest {y:.1} ({m} of {})", reference.len()),
            times(ratio(x, y)),
            "≤ 1.5× cyclictest",
            count_met(x, y),
            "",
        ));
    }
    let (mine, theirs): (Vec<&Stall>, Vec<&Stall>) =
        stalls.iter().partition(|s| s.comm == TRACED[0]);
    if trace.is_ok() {
        let (alone_mine, alone_theirs): (Vec<&Stall>, Vec<&Stall>) = (
            mine.iter()
                .copied()
                .filter(|s| !theirs.iter().any(|t| at_once(s, t)))
                .collect(),
            theirs
                .iter()
                .copied()
                .filter(|s| !mine.iter().any(|t| at_once(s, t)))
                .collect(),
        );
        let owned = |v: &[&Stall]| v.iter().map(|s| (*s).clone()).collect::<Vec<Stall>>();
        section.rows.push(Row::info(
            format!("stalls over 5 ms the other loop had at the same moment, {place}"),
            format!("{} of {}", mine.len() - alone_mine.len(), mine.len()),
            format!(
                "cyclictest {} of {}",
                theirs.len() - alone_theirs.len(),
                theirs.len()
            ),
            "—",
        ));
        section.rows.push(Row::info(
            format!("stalls over 5 ms by class, {place}"),
            format!("{} (of {})", by_class(&owned(&mine)), mine.len()),
            format!(
                "cyclictest {} (of {})",
                by_class(&owned(&theirs)),
                theirs.len()
            ),
            "—",
        ));
        section.notes.push(format!(
            "{place}: {} rounds of {} s, each a tracefs capture of CPU {} watching both loops. \
             hapticd {} ticks (its first and last second, the daemon's start and stop, left \
             out), cyclictest {} loops. Of hapticd's {} stalls over 5 ms, {} came \
             when cyclictest was late too; of cyclictest's {}, {}. Load average {load_before} \
             before, {} after.",
            o.rounds,
            o.run_secs(),
            o.cpu,
            ours.len(),
            reference.len(),
            mine.len(),
            mine.len() - alone_mine.len(),
            theirs.len(),
            theirs.len() - alone_theirs.len(),
            crate::machine::loadavg(),
        ));
        let side_place = format!("{place}, only this loop late");
        for (side, alone) in [("hapticd", &alone_mine), ("cyclictest", &alone_theirs)] {
            section
                .notes
                .extend(stall_notes(side, &side_place, &owned(alone)));
        }
    } else if let Err(e) = trace {
        section
            .notes
            .push(format!("{place}: no tracefs capture ({e})"));
    }
    Ok(())
}

/// Runs both conditions.
pub fn run(ctx: &Ctx, o: Options) -> Result<Section> {
    let mut section = Section {
        title: "Tick jitter against cyclictest".into(),
        ..Section::default()
    };
    // Every thread of the benchmark from here on (the pty feeder `bench-feed`, the
    // twist publisher, the output readers, the trace reader and the steal sampler)
    // stays off the loop's CPU; hapticd and cyclictest start unpinned and pin
    // themselves.
    let harness_cpu = other_cpu(o.cpu);
    let pinned = crate::harness::pin(harness_cpu);
    let pin_note = match &pinned {
        Ok(p) => format!(
            "The benchmark's own threads (the pty feeder `bench-feed`, the twist publisher \
             `bench-twist`, the output readers, the trace reader and the steal sampler) run \
             pinned to CPU {}; hapticd and cyclictest start with the machine's CPUs and pin \
             themselves.",
            p.cpu
        ),
        Err(e) => format!(
            "The benchmark's own threads could not be pinned to CPU {harness_cpu} ({e}): they \
             may run on the loop's CPU."
        ),
    };
    let _pinned = pinned;
    let mut trace: Result<(), String> = if o.trace {
        crate::trace::tracefs()
            .map(|_| ())
            .map_err(|e| format!("{e:#}"))
    } else {
        Err("turned off".into())
    };
    let interleaved: &[bool] = if o.interleaved { o.conditions } else { &[] };
    for &loaded in interleaved {
        let condition = condition_name(loaded);
        let load_before = crate::machine::loadavg();
        let mut stressor = None;
        if loaded {
            // Long enough for every run of this condition; stopped at its end.
            let total = o.rounds * (2 * o.run_secs() + 10) + 30;
            let (child, cmd) = stress(&o, total)?;
            section.commands.push(cmd);
            stressor = Some(child);
            std::thread::sleep(Duration::from_secs(1));
        }
        let (mut ours, mut reference) = (Side::new(), Side::new());
        let result = (|| -> Result<()> {
            for round in 0..o.rounds {
                let scene = Scene::new("jitter", &ctx.hapticd)?;
                let sides = if hapticd_first(round) {
                    [true, false]
                } else {
                    [false, true]
                };
                for hapticd in sides {
                    crate::progress(format!(
                        "jitter ({condition}): round {}/{}, {} {} s",
                        round + 1,
                        o.rounds,
                        if hapticd { "hapticd" } else { "cyclictest" },
                        o.run_secs()
                    ));
                    let cmd = if hapticd {
                        ours.measure(&o, &mut trace, || run_hapticd(ctx, &o, &scene))?
                    } else {
                        reference.measure(&o, &mut trace, || run_cyclictest(&o, &scene))?
                    };
                    // The commands once: cyclictest's, then hapticd's (round 0's order).
                    if round == 0 && !loaded {
                        section.commands.push(cmd);
                    }
                }
            }
            Ok(())
        })();
        if let Some(mut s) = stressor {
            let _ = s.kill();
            let _ = s.wait();
        }
        result?;
        let (a, b) = (Pcts::of(&ours.hist), Pcts::of(&reference.hist));
        for (name, x, y, goal) in [
            ("p50", a.p50, b.p50, false),
            ("p99", a.p99, b.p99, true),
            ("p99.9", a.p999, b.p999, true),
            ("max (the VM's noise, not a figure)", a.max, b.max, false),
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
        let secs = o.measured_secs();
        for ms in LATE_MS {
            let (n, m) = (later_than(&ours.hist, ms), later_than(&reference.hist, ms));
            let (x, y) = (per_10_min(n, secs), per_10_min(m, secs));
            section.rows.push(Row::new(
                format!("ticks later than {ms} ms per 10 min, {condition}"),
                format!("{x:.1} ({n} in {secs} s)"),
                format!("cyclictest {y:.1} ({m} in {secs} s)"),
                times(ratio(x, y)),
                "≤ 1.5× cyclictest",
                count_met(x, y),
                "",
            ));
        }
        // The late ticks per second of steal of the loops' CPU (information: the goal
        // is the counts).
        let steal_s = |side: &Side| side.steal.cpu.0 as f64 * crate::machine::ms_per_tick() / 1e3;
        let shown = |side: &Side| {
            let (late, secs) = (later_than(&side.hist, 1), steal_s(side));
            let rate = per_steal_second(late, secs);
            let text = match rate {
                Some(v) => format!("{v:.0} ({late} in {secs:.2} s of steal)"),
                None => format!("no steal ({late} late)"),
            };
            (rate, text)
        };
        let ((x, ours_s), (y, ref_s)) = (shown(&ours), shown(&reference));
        section.rows.push(Row::info(
            format!(
                "ticks later than 1 ms per second of CPU {}'s steal, {condition}",
                o.cpu
            ),
            ours_s,
            format!("cyclictest {ref_s}"),
            match (x, y) {
                (Some(x), Some(y)) => times(ratio(x, y)),
                _ => "—".into(),
            },
        ));
        let mine = ours.of(Class::Ours).count();
        let theirs = reference.of(Class::Ours).count();
        let traced = trace.is_ok();
        section.rows.push(Row::info(
            format!("stalls over 5 ms by class, {condition}"),
            if traced {
                ours.by_class()
            } else {
                "not attributed".into()
            },
            if traced {
                format!("cyclictest {}", reference.by_class())
            } else {
                "—".into()
            },
            "—",
        ));
        section.rows.push(Row::new(
            format!("stalls over 5 ms that are ours, {condition}"),
            if traced {
                format!("{mine} of {}", ours.stalls.len())
            } else {
                "not attributed".into()
            },
            if traced {
                format!("cyclictest {theirs} of {}", reference.stalls.len())
            } else {
                "—".into()
            },
            "—",
            "none ours, every one traced",
            traced && mine == 0,
            match &trace {
                Ok(()) => "the stalls of class ours named in the notes".to_owned(),
                Err(e) => format!("no tracefs capture: {e}"),
            },
        ));
        section.notes.push(format!(
            "{condition}: hapticd {} ticks, p50/p99/p99.9/max {}; cyclictest {} loops, {}. Load \
             average {load_before} before, {} after (the machine is shared: other processes run too). \
             Hypervisor steal while hapticd ran: {}; while cyclictest ran: {}.",
            a.count,
            a.us(),
            b.count,
            b.us(),
            crate::machine::loadavg(),
            ours.steal.describe(o.cpu),
            reference.steal.describe(o.cpu),
        ));
        section
            .notes
            .push(round_note(condition, o.cpu, &ours, &reference));
        section
            .notes
            .push(irq_note(condition, o.cpu, &ours, &reference));
        if traced {
            section.notes.push(format!(
                "{condition}, the kernel's view (tracefs, deadline `hrtimer_start … mode=ABS` \
                 to `sched_switch` in, the process under test only): hapticd {} wake-ups, {} later \
                 than 5 ms; cyclictest {}, {}. Wake-ups of same-named threads of other processes \
                 left out: {} and {}. Stalls over 5 ms by class: hapticd {}; cyclictest {}.{}",
                ours.traced.len(),
                later_than(&ours.traced, 5),
                reference.traced.len(),
                later_than(&reference.traced, 5),
                ours.left_out,
                reference.left_out,
                ours.by_class(),
                reference.by_class(),
                if ours.steal_read && reference.steal_read {
                    ""
                } else {
                    " The steal counter could not be read around every run."
                },
            ));
            for (side, stalls) in [("hapticd", &ours.stalls), ("cyclictest", &reference.stalls)] {
                section.notes.extend(stall_notes(side, condition, stalls));
            }
        }
    }
    if o.interleaved {
        section.notes.insert(
            0,
            format!(
                "A B B A: {} rounds of cyclictest and hapticd, {} s each, cyclictest first in every \
                 other round and hapticd in the rest, per condition ({} s per side and condition; \
                 counts are scaled to 10 minutes). Both at \
                 SCHED_FIFO priority {}, 1 ms interval, clock_nanosleep(TIMER_ABSTIME) on CLOCK_MONOTONIC, \
                 mlockall, the measuring thread pinned to CPU {}. hapticd runs the whole daemon (fed by \
                 the pty at 20 Hz with a twist, publishing every tick), its input threads pinned to \
                 CPU {} (`rt.input_cpu`) so the loop has its CPU to itself as cyclictest does; \
                 cyclictest only sleeps and measures. cyclictest runs with `--default-system`, so it does not hold \
                 /dev/cpu_dma_latency at 0 for itself, and both see the same power management. \
                 cyclictest reports whole µs (truncated): its buckets are taken at their middle (+0.5 µs). \
                 Stalls: a tracefs instance on CPU {} (sched_switch, sched_wakeup, hard and soft irqs, \
                 the local timer, irq_work and IPI vectors, hrtimer_start; trace clock mono; \
                 record-tgid) runs beside each run, with the CPU's `/proc/stat` steal read every 2 ms; \
                 a wake-up of the process under test more than 5 ms after its deadline is the VM's when \
                 the guest held the CPU for less than a fifth of the gap: the CPU idle and the trace \
                 silent, or an interrupt handler running longer than {:.0} ms (Linux handlers run in \
                 microseconds: the vCPU was not running inside it). Else it is the class that held \
                 the CPU longest after the wake-up: \"ours\" (a thread of the process under test), \
                 \"harness\" (a thread of this benchmark), \"other\" (any other task, or short \
                 handlers). The steal counter's advance around each stall is kept with it as \
                 corroboration; in 10 ms ticks it cannot decide a 5 ms stall alone. The ticks \
                 later than 1 ms per second of the CPU's steal (information, not a goal) divide each \
                 side's count by the steal that fell on its own rounds: on a host that takes the \
                 vCPU away in bursts, the counts of two sides run one after the other follow where \
                 the bursts fell, and two loops that lose ticks to the host alike come out alike \
                 per second of steal. The kernel's preemption: {}. Under `none` or `voluntary`, the \
                 woken loop cannot take the CPU from a normal task inside a system call, so a stall \
                 of class \"other\" can be that call running on; whether the vCPU was also stopped \
                 with the task current, the trace cannot tell, and the steal kept with the stall is \
                 the only sign. {pin_note}",
                o.rounds,
                o.run_secs(),
                o.measured_secs(),
                o.priority,
                o.cpu,
                other_cpu(o.cpu),
                o.cpu,
                crate::trace::HANDLER_VM_NS as f64 / 1e6,
                crate::machine::preemption_now(),
            ),
        );
    }
    if o.side_by_side {
        for &loaded in o.conditions {
            side_by_side(ctx, &o, loaded, &mut trace, &mut section)?;
        }
    }
    Ok(section)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_are_per_threshold_and_per_10_minutes() {
        let mut h = stats::histogram();
        for v in [500_000, 1_200_000, 6_000_000, 12_000_000, 30_000_000] {
            stats::record(&mut h, v);
        }
        assert_eq!(later_than(&h, 1), 4);
        assert_eq!(later_than(&h, 5), 3);
        assert_eq!(later_than(&h, 10), 2);
        assert_eq!(per_10_min(3, 60), 30.0);
        assert!(count_met(0.0, 0.0), "none against none meets the goal");
        assert!(count_met(15.0, 10.0) && !count_met(16.0, 10.0));
        assert!(!count_met(1.0, 0.0));
    }

    #[test]
    fn the_rounds_alternate_which_side_runs_first() {
        let order: Vec<bool> = (0..4).map(hapticd_first).collect();
        assert_eq!(order, [false, true, false, true]);
        // A full run has as many rounds with hapticd first as with cyclictest first.
        let o = Options::new(false, None);
        assert_eq!(
            (0..o.rounds).filter(|&r| hapticd_first(r)).count() * 2,
            o.rounds as usize
        );
    }

    #[test]
    fn late_ticks_per_second_of_steal() {
        // 4304 late ticks in 16.65 s of steal: 258.5 a second of steal.
        let v = per_steal_second(4304, 16.65).expect("steal");
        assert!((v - 4304.0 / 16.65).abs() < 1e-9, "{v}");
        assert_eq!(per_steal_second(12, 0.0), None, "no steal, no rate");
        assert_eq!(per_steal_second(0, 0.03), Some(0.0));
    }

    fn stall(class: Class, steal_ticks: Option<u64>) -> Stall {
        Stall {
            comm: "hapticd-loop".into(),
            pid: 2,
            tgid: Some(1),
            deadline_ns: 10_000_000_000,
            woken_ns: None,
            running_ns: 10_007_000_000,
            class,
            spans: Vec::new(),
            silence_ns: 7_000_000,
            steal_ticks,
            on_cpu_at_deadline: "idle".into(),
            lines: Vec::new(),
        }
    }

    #[test]
    fn side_by_side_stalls_meet_when_their_gaps_overlap() {
        let at = |deadline_ms: u64, late_ms: u64| Stall {
            deadline_ns: deadline_ms * 1_000_000,
            running_ns: (deadline_ms + late_ms) * 1_000_000,
            ..stall(Class::Vm, None)
        };
        // cyclictest's deadline inside hapticd's gap, and the other way round.
        assert!(at_once(&at(100, 6), &at(103, 7)));
        assert!(at_once(&at(103, 7), &at(100, 6)));
        // One gap inside the other.
        assert!(at_once(&at(100, 20), &at(105, 6)));
        // Apart by a millisecond.
        assert!(!at_once(&at(100, 6), &at(107, 6)));
        // Counts per 10 minutes of a 1 ms loop, from its own number of wake-ups.
        assert_eq!(per_10_min_of(3, 60_000), 30.0);
        assert_eq!(per_10_min_of(0, 0), 0.0);
    }

    #[test]
    fn stalls_are_counted_and_listed_by_class() {
        let stalls = vec![
            stall(Class::Vm, Some(1)),
            stall(Class::Harness, Some(0)),
            stall(Class::Vm, Some(0)),
            stall(Class::Vm, None),
            stall(Class::Other, None),
        ];
        assert_eq!(by_class(&stalls), "VM 3 · ours 0 · harness 1 · other 1");
        let notes = stall_notes("hapticd", "no added load", &stalls);
        // The guest's classes first, then the VM's, then the steal's corroboration.
        let classes: Vec<&str> = notes
            .iter()
            .filter_map(|n| n.split(" stall (").nth(1))
            .filter_map(|n| n.split(')').next())
            .collect();
        assert_eq!(classes, ["harness", "other", "the VM", "the VM", "the VM"]);
        let last = notes.last().unwrap();
        assert!(
            last.contains("of its 3 stalls of the VM")
                && last.contains("read around 2 and moved around 1"),
            "{last}"
        );
        let _ = std::fs::remove_dir_all(stalls_dir());
    }

    #[test]
    fn the_round_note_lists_each_round_of_both_sides() {
        let (mut ours, mut reference) = (Side::new(), Side::new());
        reference.runs = vec![(19, 6), (5, 5)];
        ours.runs = vec![(6, 9), (3, 2)];
        let note = round_note("no added load", 1, &ours, &reference);
        let ms = crate::machine::ms_per_tick();
        let round = |i: u32, (rl, rs): (u64, f64), (ol, os): (u64, f64)| {
            format!("{i}: {rl} · {:.0} | {ol} · {:.0}", rs * ms, os * ms)
        };
        assert!(note.starts_with("no added load, round by round"), "{note}");
        assert!(note.contains("steal of CPU 1"), "{note}");
        assert!(note.contains(&round(1, (19, 6.0), (6, 9.0))), "{note}");
        assert!(note.contains(&round(2, (5, 5.0), (3, 2.0))), "{note}");
    }

    #[test]
    fn the_interrupt_note_gives_each_sides_rates_per_second() {
        let (mut ours, mut reference) = (Side::new(), Side::new());
        ours.irq.0.insert("Local timer interrupts".into(), 10_716);
        ours.irq.0.insert("Function call interrupts".into(), 55);
        ours.irq_secs = 10.0;
        reference
            .irq
            .0
            .insert("Local timer interrupts".into(), 21_146);
        reference.irq.0.insert("Function call interrupts".into(), 1);
        reference.irq_secs = 20.0;
        let note = irq_note("no added load", 1, &ours, &reference);
        assert!(
            note.starts_with("no added load, interrupts reaching CPU 1"),
            "{note}"
        );
        assert!(
            note.ends_with(
                "Local timer interrupts 1071.6 | 1057.3; Function call interrupts 5.5 | 0.1"
            ),
            "{note}"
        );
        assert!(irq_note("x", 1, &Side::new(), &Side::new()).contains("could not be read"));
    }

    #[test]
    fn durations_split_into_rounds() {
        let full = Options::new(false, None);
        assert_eq!((full.secs, full.rounds, full.run_secs()), (600, 30, 20));
        let quick = Options::new(true, Some(30));
        assert_eq!((quick.run_secs(), quick.measured_secs()), (15, 30));
        let args = cyclictest_args(&quick, std::path::Path::new("/tmp/x.json"));
        assert_eq!(args[6], "15000", "loops of one run");
    }
}
