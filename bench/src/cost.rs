//! The daemon's cost (SPEC §14): its CPU share of one core and its resident memory at
//! 1 kHz, from `/proc/<pid>/stat` and `/proc/<pid>/status`, against `cyclictest` at
//! the same interval and priority over the same window (the cost of a bare 1 kHz
//! SCHED_FIFO timer loop), run one after the other.

use crate::Ctx;
use crate::procfs::{self, ProcSample};
use crate::report::{Row, Section, times};
use crate::scene::{DaemonSettings, Scene};
/// The scenario the daemon's simulator drives during the cost run.
const SCENARIO: &str = "corridor";
use crate::stats::ratio;
use anyhow::{Context, Result, bail};
use hapticd::time::monotonic_ns;
use std::process::{Command, Stdio};
use std::time::Duration;

/// How long.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Seconds of measurement, after the warm-up.
    pub secs: f64,
    /// Seconds of warm-up.
    pub warmup_secs: f64,
}

impl Options {
    /// The durations of a full or a quick run.
    pub fn new(quick: bool) -> Self {
        Self {
            secs: if quick { 10.0 } else { 60.0 },
            warmup_secs: 2.0,
        }
    }
}

/// CPU share (% of one core) over a window, and the memory at its end.
#[derive(Debug, Clone, Default)]
pub struct Cost {
    /// % of one core.
    pub cpu_percent: f64,
    /// At the end of the window.
    pub end: ProcSample,
    /// % of one core per thread name over the window.
    pub threads: Vec<(String, f64)>,
}

fn window(pid: u32, o: &Options) -> Result<Cost> {
    std::thread::sleep(Duration::from_secs_f64(o.warmup_secs));
    let (a, ta, ths_a) = (
        procfs::sample(pid).context("process gone")?,
        monotonic_ns(),
        procfs::threads(pid),
    );
    std::thread::sleep(Duration::from_secs_f64(o.secs));
    let (b, tb, ths_b) = (
        procfs::sample(pid).context("process gone")?,
        monotonic_ns(),
        procfs::threads(pid),
    );
    let span = (tb - ta) as f64 * 1e-9;
    let by_name = |ths: &[(String, f64)], name: &str| -> f64 {
        ths.iter().filter(|(n, _)| n == name).map(|(_, c)| c).sum()
    };
    let mut names: Vec<String> = ths_b.iter().map(|(n, _)| n.clone()).collect();
    names.dedup();
    let threads = names
        .into_iter()
        .map(|n| {
            let share = 100.0 * (by_name(&ths_b, &n) - by_name(&ths_a, &n)) / span;
            (n, share)
        })
        .collect();
    Ok(Cost {
        cpu_percent: 100.0 * (b.cpu_s - a.cpu_s) / span,
        end: b,
        threads,
    })
}

/// Runs both.
pub fn run(ctx: &Ctx, o: Options) -> Result<Section> {
    crate::progress(format!(
        "cost: hapticd at 1 kHz for {} s",
        o.warmup_secs + o.secs
    ));
    let scene = Scene::new("cost", &ctx.hapticd)?;
    let described = format!("the simulator, {SCENARIO} scenario, virtual operator");
    let config =
        scene.write_config(&scene.sim_config_text(SCENARIO, &DaemonSettings::default()))?;
    let mut daemon = scene.daemon(&config, &[])?;
    ctx.facts.take_loop_line(&daemon.wait_running()?);
    let pid = daemon.pid().context("no pid")?;
    let ours = window(pid, &o)?;
    let (status, _) = daemon.stop()?;
    if !status.success() {
        bail!("hapticd exited with {status}");
    }

    crate::progress(format!(
        "cost: cyclictest at 1 kHz for {} s",
        o.warmup_secs + o.secs
    ));
    let loops = ((o.warmup_secs + o.secs + 2.0) * 1000.0) as u64;
    let args = [
        "-m".to_owned(),
        "-p".to_owned(),
        "80".to_owned(),
        "-i".to_owned(),
        "1000".to_owned(),
        "-l".to_owned(),
        loops.to_string(),
        "-q".to_owned(),
        "--default-system".to_owned(),
    ];
    let mut ct = Command::new("cyclictest")
        .args(&args)
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .context("cyclictest (Debian: apt-get install rt-tests)")?;
    let reference = window(ct.id(), &o);
    stop_cyclictest(&mut ct);
    let reference = reference?;

    let mb = |kb: u64| kb as f64 / 1024.0;
    let mut section = Section {
        title: "Daemon cost".into(),
        ..Section::default()
    };
    section.rows.push(Row::new(
        format!("daemon CPU at 1 kHz, % of one core (source: {described})"),
        format!("{:.2} %", ours.cpu_percent),
        format!("cyclictest {:.2} %", reference.cpu_percent),
        times(ratio(ours.cpu_percent, reference.cpu_percent)),
        "≤ 5 % of one core",
        ours.cpu_percent <= 5.0,
        {
            let share = |name: &str| {
                ours.threads
                    .iter()
                    .filter(|(n, _)| n.starts_with(name))
                    .map(|(_, c)| c)
                    .sum::<f64>()
            };
            let loop_share = share("hapticd-loop");
            format!(
                "a 1 kHz wake-up alone costs {:.2} % of a core on this machine (cyclictest, a bare \
                 SCHED_FIFO timer loop), and the loop thread takes {loop_share:.2} %; everything \
                 else together {:.2} % (simulator {:.2} %, perception {:.2} %, twist {:.2} %, \
                 report {:.2} %), each woken only when it has work. Above the bare loop the \
                 daemon costs {:.2} % of a core",
                reference.cpu_percent,
                ours.cpu_percent - loop_share,
                share("hapticd-sim"),
                share("hapticd-percept"),
                share("hapticd-twist"),
                share("hapticd-report"),
                ours.cpu_percent - reference.cpu_percent,
            )
        },
    ));
    section.rows.push(Row::new(
        format!("daemon resident memory at 1 kHz (source: {described})"),
        format!(
            "VmRSS {:.1} MB, VmHWM {:.1} MB",
            mb(ours.end.rss_kb),
            mb(ours.end.hwm_kb)
        ),
        format!("cyclictest VmRSS {:.1} MB", mb(reference.end.rss_kb)),
        times(ratio(ours.end.rss_kb as f64, reference.end.rss_kb as f64)),
        "< 30 MB resident",
        mb(ours.end.hwm_kb.max(ours.end.rss_kb)) < 30.0,
        "",
    ));
    section.notes.push(format!(
        "The daemon with the shipped defaults but for the services (`rt.priority = 80`, \
         `rt.input_priority = 70`, 1 kHz, `lock_memory = true`), on {described}. CPU: the run time of all its threads from /proc/<pid>/task/*/schedstat (ns; `stat`'s utime + stime count 10 ms ticks) over {} s after {} s of \
         warm-up. Memory: VmRSS and VmHWM from /proc/<pid>/status at the end of the window; with \
         mlockall every mapped page is resident, the iceoryx2 shared-memory segments included.",
        o.secs, o.warmup_secs
    ));
    section.notes.push(format!(
        "Per thread, % of one core: {}. Load average at the end: {}.",
        ours.threads
            .iter()
            .map(|(n, c)| format!("{n} {c:.2} %"))
            .collect::<Vec<_>>()
            .join(", "),
        crate::machine::loadavg()
    ));
    section.notes.push(format!(
        "The daemon runs on its own simulator (`source.ranges = \"sim\"`, `source.twist = \"sim\"`, \
         scenario `{SCENARIO}`), as the shipped `config.toml` does: the simulator's ray casting, its \
         firmware timing and the virtual operator run inside the daemon and count in its share \
         (thread hapticd-sim)."
    ));
    section.commands.push(format!(
        "{} run --config CONFIG   # rt.priority = 80, rt.rate_hz = 1000; CPU and memory from /proc",
        ctx.hapticd.display()
    ));
    section
        .commands
        .push(format!("cyclictest {}", args.join(" ")));
    Ok(section)
}

/// Stops the reference cyclictest the way it expects, SIGINT, so it removes the
/// statistics file it keeps in shared memory (`/dev/shm/cyclictest<pid>`); SIGKILL, which
/// left that file behind on every run, only if it has not exited within 2 s, and then
/// its file is removed here.
fn stop_cyclictest(ct: &mut std::process::Child) {
    let pid = ct.id();
    // SAFETY: `pid` is our own child's, which has not been waited for, so not reused.
    unsafe { libc::kill(pid as i32, libc::SIGINT) };
    let deadline = std::time::Instant::now() + Duration::from_secs(2);
    while std::time::Instant::now() < deadline {
        if let Ok(Some(_)) = ct.try_wait() {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = ct.kill();
    let _ = ct.wait();
    let _ = std::fs::remove_file(format!("/dev/shm/cyclictest{pid}"));
}
