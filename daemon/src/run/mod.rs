//! `hapticd run`: the daemon. It wires the stages of the data's way into threads —
//! ingest → perception and collision → the 1 kHz haptic loop → `<prefix>/force` — with
//! the telemetry reporter and the configuration watcher beside them, and takes them
//! down in order on SIGINT or SIGTERM, printing the summary table.

pub mod haptic_thread;
pub mod perception_thread;
pub mod reload;
pub mod sim_thread;
pub mod twist_thread;

use crate::cli::check_config::{EXIT_INVALID_CONFIG, report};
use crate::config::{Config, RangeSource};
use crate::haptics::tick::{LoopConfig, Snapshot};
use crate::ingest::spawn_ingest;
use crate::ipc::{self, Ipc, publish};
use crate::telemetry::{Counters, HgrmLog, Reporter, SharedRecorder, StatsSnapshot, exchange};
use crate::time::monotonic_ns;
use haptic_thread::HapticThread;
use ipc_types::stats::{LoopStats, Percentiles, RT_FIFO, RT_MLOCK};
use perception_thread::PerceptionThread;
use reload::{Reload, Watcher, keep_restart_only};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// What `hapticd run` was asked to do.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The configuration file, watched for changes.
    pub config: PathBuf,
    /// Write an HdrHistogram interval log here.
    pub hgrm: Option<PathBuf>,
    /// Record the inputs and the force samples here, for `hapticd replay`.
    pub record: Option<PathBuf>,
}

/// How often the watcher looks at the configuration file.
const WATCH_EVERY: Duration = Duration::from_millis(100);

fn loop_stats(s: &StatsSnapshot) -> LoopStats {
    let c = &s.counters;
    let mut histograms = [Percentiles::default(); 5];
    for (h, m) in histograms.iter_mut().zip(s.interval.iter()) {
        *h = Percentiles {
            count: m.count,
            p50_ns: m.p50_ns,
            p99_ns: m.p99_ns,
            p999_ns: m.p999_ns,
            max_ns: m.max_ns,
        };
    }
    LoopStats {
        stamp_ns: s.stamp_ns,
        ticks: c.ticks,
        missed_ticks: c.missed_ticks,
        frames_accepted: c.frames_accepted,
        frames_rejected: c.frames_rejected(),
        rejected_crc: c.rejected_crc,
        rejected_length: c.rejected_length + c.rejected_overlong,
        rejected_version: c.rejected_version,
        rejected_cobs: c.rejected_cobs,
        reconnects: c.reconnects,
        stale_events: c.stale_events,
        histograms,
        rt: (if c.rt_granted { RT_FIFO } else { 0 }) | (if c.memory_locked { RT_MLOCK } else { 0 }),
        serial_up: u8::from(c.serial_up),
        reserved: [0; 6],
    }
}

fn init_tracing() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
}

fn apply_reload(
    running: &mut Config,
    path: &Path,
    outcome: Reload,
    to_loop: &crossbeam_channel::Sender<LoopConfig>,
    to_perception: &crossbeam_channel::Sender<Box<Config>>,
    counters: &Counters,
) {
    match outcome {
        Reload::Unchanged => {}
        Reload::Invalid(why) => {
            Counters::bump(&counters.reloads_rejected);
            tracing::warn!(
                "{}: reload refused, the running configuration stays: {why}",
                path.display()
            );
        }
        Reload::Suspicious(lost) => {
            tracing::warn!(
                "{}: not reloaded: the file lost keys the running one set ({}); half-written? Send SIGHUP to apply it as it is",
                path.display(),
                lost.join(", ")
            );
        }
        Reload::Valid(mut new) => {
            // What needs a restart stays as it runs (reload.rs holds the one list).
            let restart = keep_restart_only(running, &mut new);
            if !restart.is_empty() {
                tracing::warn!(
                    "{}: {} need a restart and are not applied",
                    path.display(),
                    restart.join(", ")
                );
            }
            if to_loop.try_send(LoopConfig::from_config(&new)).is_err()
                || to_perception.try_send(new.clone()).is_err()
            {
                tracing::warn!("reload dropped: the previous one is still being applied");
                return;
            }
            tracing::info!(
                "{}: reloaded (law {:?}, model {:?}, bearing {:?})",
                path.display(),
                new.haptics.law,
                new.collision.model,
                new.collision.bearing
            );
            Counters::bump(&counters.reloads);
            *running = *new;
        }
    }
}

/// Runs the daemon until SIGINT or SIGTERM; returns its exit code.
pub fn run(options: &RunOptions) -> ExitCode {
    let config = match Config::load(&options.config) {
        Ok(c) => c,
        Err(errors) => {
            eprint!("{}", report(&options.config, &errors));
            return ExitCode::from(EXIT_INVALID_CONFIG as u8);
        }
    };
    init_tracing();
    ipc::init_logging();
    match run_daemon(config, options) {
        Ok((summary, recorded)) => {
            println!("{summary}");
            // A recording that failed (a full disk) was reported when it happened; the
            // daemon ran on, and says so in its exit code.
            if recorded {
                ExitCode::SUCCESS
            } else {
                ExitCode::FAILURE
            }
        }
        Err(e) => {
            tracing::error!("{e:#}");
            ExitCode::FAILURE
        }
    }
}

/// The summary, and whether the recording (if any) was written whole.
fn run_daemon(config: Config, options: &RunOptions) -> anyhow::Result<(String, bool)> {
    let shutdown = Arc::new(AtomicBool::new(false));
    let hangup = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&shutdown))?;
    }
    signal_hook::flag::register(signal_hook::consts::SIGHUP, Arc::clone(&hangup))?;

    // Clean up after daemons and drivers that died, before any service is opened.
    let main_ipc = Ipc::open(&config.ipc.prefix, &config.ipc.domain, "hapticd")?;
    let (cleaned, failed) = main_ipc.cleanup_dead_nodes();
    if cleaned + failed > 0 {
        tracing::info!(
            "removed the resources of {cleaned} dead iceoryx2 nodes ({failed} could not be removed)"
        );
    }

    let counters = Arc::new(Counters::default());
    let shared = Arc::new(SharedRecorder::new());
    let (loop_recorder, reporter_side) = exchange();
    let mut reporter = Reporter::new(
        &config.telemetry,
        Arc::clone(&counters),
        reporter_side,
        Arc::clone(&shared),
        monotonic_ns(),
    );
    if let Some(path) = &options.hgrm {
        let log =
            HgrmLog::create(path).map_err(|e| anyhow::anyhow!("--hgrm {}: {e}", path.display()))?;
        reporter = reporter.with_hgrm(log);
    }

    let (record, record_writer) = match &options.record {
        Some(path) => {
            let (tx, writer) =
                crate::record::start(path, &config.to_toml_string(), Arc::clone(&counters))
                    .map_err(|e| anyhow::anyhow!("--record {}: {e}", path.display()))?;
            (Some(tx), Some(writer))
        }
        None => (None, None),
    };
    let (frames_tx, frames_rx) = crossbeam_channel::bounded(64);
    let (twists_tx, twists_rx) = crossbeam_channel::bounded(16);
    let (loop_reload_tx, loop_reload_rx) = crossbeam_channel::bounded(4);
    let (perception_reload_tx, perception_reload_rx) = crossbeam_channel::bounded(4);
    let (handoff_in, handoff_out) = triple_buffer::triple_buffer(&Snapshot::default());

    let ingest = match config.source.ranges {
        RangeSource::Serial => spawn_ingest(
            config.serial.clone(),
            frames_tx,
            Arc::clone(&counters),
            Arc::clone(&shutdown),
            config.rt.inputs_priority(),
            config.rt.input_cpu,
        )?,
        RangeSource::Sim => {
            let sim = sim_thread::SimThread {
                config: config.clone(),
                frames: frames_tx,
                counters: Arc::clone(&counters),
                shutdown: Arc::clone(&shutdown),
            };
            let stop = Arc::clone(&shutdown);
            std::thread::Builder::new()
                .name("hapticd-sim".into())
                .spawn(move || {
                    crate::rt::input_thread(
                        sim.config.rt.inputs_priority(),
                        sim.config.rt.input_cpu,
                    );
                    if let Err(e) = sim.run() {
                        tracing::error!("simulator: {e}");
                        stop.store(true, Ordering::Relaxed);
                    }
                })?
        }
    };
    let twist = twist_thread::TwistThread {
        config: config.clone(),
        twists: twists_tx,
        counters: Arc::clone(&counters),
        shutdown: Arc::clone(&shutdown),
    };
    let twist = std::thread::Builder::new()
        .name("hapticd-twist".into())
        .spawn(move || {
            crate::rt::input_thread(twist.config.rt.inputs_priority(), twist.config.rt.input_cpu);
            twist.run()
        })?;
    let perception = PerceptionThread {
        config: config.clone(),
        frames: frames_rx,
        twists: twists_rx,
        reloads: perception_reload_rx,
        handoff: handoff_in,
        recorder: Arc::clone(&shared),
        counters: Arc::clone(&counters),
        shutdown: Arc::clone(&shutdown),
        record: record.clone(),
    };
    let perception = std::thread::Builder::new()
        .name("hapticd-perception".into())
        .spawn(move || {
            crate::rt::input_thread(
                perception.config.rt.inputs_priority(),
                perception.config.rt.input_cpu,
            );
            perception.run()
        })?;
    let haptic = HapticThread {
        config: config.clone(),
        handoff: handoff_out,
        reloads: loop_reload_rx,
        recorder: loop_recorder,
        counters: Arc::clone(&counters),
        shutdown: Arc::clone(&shutdown),
        record,
    };
    let haptic = std::thread::Builder::new()
        .name("hapticd-loop".into())
        .spawn(move || haptic.run())?;

    tracing::info!(
        "hapticd running: config {}, ranges from {:?} ({}), services {}/{{force,obstacles,stats,twist}}, model {:?}, law {:?}",
        options.config.display(),
        config.source.ranges,
        match config.source.ranges {
            RangeSource::Serial => config.serial.port.as_str(),
            RangeSource::Sim => config.sim.scenario.as_str(),
        },
        config.ipc.prefix,
        config.collision.model,
        config.haptics.law
    );

    // The reporter runs on its own thread; this one watches the configuration.
    let reporter_stop = Arc::new(AtomicBool::new(false));
    let reporter_thread = {
        let stop = Arc::clone(&reporter_stop);
        let (prefix, domain) = (config.ipc.prefix.clone(), config.ipc.domain.clone());
        std::thread::Builder::new()
            .name("hapticd-report".into())
            .spawn(move || {
                // iceoryx2 ports stay on the thread that made them.
                let stats = Ipc::open(&prefix, &domain, "hapticd-report")
                    .and_then(|ipc| ipc.stats_publisher().map(|p| (ipc, p)));
                if let Err(e) = &stats {
                    tracing::warn!("no {prefix}/stats: {e}");
                }
                reporter.run(&stop, |snapshot| {
                    if let Ok((_, publisher)) = &stats {
                        let _ = publish(publisher, loop_stats(snapshot));
                    }
                });
                reporter
            })?
    };
    let mut running = config;
    let mut watcher = Watcher::new(&options.config);
    while !shutdown.load(Ordering::Relaxed) {
        std::thread::sleep(WATCH_EVERY);
        let forced = hangup.swap(false, Ordering::Relaxed);
        let outcome = watcher.check(forced);
        apply_reload(
            &mut running,
            &options.config,
            outcome,
            &loop_reload_tx,
            &perception_reload_tx,
            &counters,
        );
        if !shutdown.load(Ordering::Relaxed)
            && (haptic.is_finished() || perception.is_finished() || twist.is_finished())
        {
            tracing::error!("a pipeline thread stopped; shutting down");
            shutdown.store(true, Ordering::Relaxed);
        }
    }
    tracing::info!("shutting down");
    shutdown.store(true, Ordering::Relaxed);
    let recorder = match haptic.join() {
        Ok(Ok(r)) => Some(r),
        Ok(Err(e)) => {
            tracing::error!("haptic loop: {e}");
            None
        }
        Err(_) => {
            tracing::error!("haptic loop panicked");
            None
        }
    };
    match perception.join() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => tracing::error!("perception: {e}"),
        Err(_) => tracing::error!("perception panicked"),
    }
    match twist.join() {
        Ok(Ok(())) => {}
        Ok(Err(e)) => tracing::error!("twist input: {e}"),
        Err(_) => tracing::error!("the twist thread panicked"),
    }
    let _ = ingest.join();
    let mut recorded = true;
    if let Some(writer) = record_writer {
        recorded = false;
        match writer.join() {
            Ok(Ok(n)) => {
                recorded = true;
                tracing::info!("recorded {n} entries");
            }
            Ok(Err(e)) => tracing::error!("recording failed: {e}"),
            Err(_) => tracing::error!("the recorder panicked"),
        }
    }
    reporter_stop.store(true, Ordering::Relaxed);
    let mut reporter = reporter_thread
        .join()
        .map_err(|_| anyhow::anyhow!("the reporter thread panicked"))?;
    reporter.finish(recorder, monotonic_ns());
    Ok((reporter.summary(), recorded))
}
