//! `hapticd run`: the daemon. It wires the stages of the data's way into threads —
//! ingest → perception and collision → the 1 kHz haptic loop → `<prefix>/force` — with
//! the telemetry reporter and the configuration watcher beside them, and takes them
//! down in order on SIGINT or SIGTERM, printing the summary table.

pub mod haptic_thread;
pub mod perception_thread;
pub mod pipeline;
pub mod reload;
pub mod sim_thread;
pub mod start_gate;
pub mod twist_thread;

use crate::config::exit::report;
use crate::config::{Config, ExitCode, RangeSource};
use crate::haptics::tick::LoopConfig;
use crate::ingest::IngestError;
use crate::ipc::claim::{Claim, ClaimError};
use crate::ipc::{self, Ipc, IpcError};
use crate::telemetry::{Counters, StatsSnapshot};
use ipc_types::stats::{LoopStats, Percentiles, RT_FIFO, RT_MLOCK, RT_PINNED};
use pipeline::Pipeline;
use reload::{Reload, Watcher, keep_restart_only};
use sim_thread::SimSourceError;
use std::path::{Path, PathBuf};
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

/// Why the daemon stopped without being asked to, or could not start. Each kind has
/// its own exit code ([`RunError::exit_code`]).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// The iceoryx2 services could not be opened.
    #[error(transparent)]
    Ipc(#[from] IpcError),
    /// Another daemon runs the same services, or the claim could not be taken.
    #[error(transparent)]
    Claim(#[from] ClaimError),
    /// The serial stage could not start.
    #[error("serial ingest: {0}")]
    Ingest(#[from] IngestError),
    /// The simulator could not start or stopped.
    #[error("simulator: {0}")]
    Sim(#[from] SimSourceError),
    /// The link to the robot or the operator (`[remote]`) could not start.
    #[error(transparent)]
    Remote(#[from] crate::remote::RemoteError),
    /// The ROS 2 node failed (`[ros2]`).
    #[error("ROS 2: {0}")]
    Ros2(#[from] crate::ros2::Ros2Error),
    /// An output file could not be created.
    #[error("{what} {}: {source}", path.display())]
    Output {
        /// The option that named it.
        what: &'static str,
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The signal handlers could not be installed.
    #[error("cannot handle signals: {0}")]
    Signals(#[source] std::io::Error),
    /// A thread could not be started.
    #[error("cannot start the {0} thread: {1}")]
    Spawn(&'static str, #[source] std::io::Error),
    /// A thread failed; the box says why.
    #[error("{0}: {1}")]
    Stage(&'static str, Box<RunError>),
    /// A thread panicked.
    #[error("the {0} thread panicked")]
    Panicked(&'static str),
    /// A thread ended by itself, without an error, before anyone asked it to stop.
    #[error("a pipeline thread stopped by itself")]
    Stopped,
    /// The recording (`--record`) failed while the daemon ran on; reported when it
    /// happened, and in the exit code at the end.
    #[error("--record: {0}")]
    Recording(#[source] crate::tools::record::RecordError),
}

impl RunError {
    /// The exit code of this failure.
    pub fn exit_code(&self) -> ExitCode {
        match self {
            RunError::Claim(ClaimError::Held { .. }) => ExitCode::AlreadyRunning,
            RunError::Ipc(_) | RunError::Claim(_) | RunError::Sim(SimSourceError::Ipc(_)) => {
                ExitCode::Ipc
            }
            RunError::Ros2(crate::ros2::Ros2Error::Ipc(_)) => ExitCode::Ipc,
            RunError::Ingest(_) | RunError::Sim(_) | RunError::Remote(_) | RunError::Ros2(_) => {
                ExitCode::Source
            }
            RunError::Output { .. } | RunError::Recording(_) => ExitCode::Output,
            RunError::Stage(_, inner) => inner.exit_code(),
            RunError::Signals(_)
            | RunError::Spawn(..)
            | RunError::Panicked(_)
            | RunError::Stopped => ExitCode::Failure,
        }
    }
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
        frames_dropped: c.frames_dropped,
        twists_refused: c.twists_refused,
        commands_refused: c.commands_refused,
        histograms,
        rt: (if c.rt_granted { RT_FIFO } else { 0 })
            | (if c.memory_locked { RT_MLOCK } else { 0 })
            | (if c.pinned { RT_PINNED } else { 0 }),
        serial_up: u8::from(c.serial_up),
        reserved: [0; 6],
        link_offset_ns: c.link_offset_ns,
        link_rtt_ns: c.link_rtt_ns,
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
    // Before any thread: one heap arena for the whole daemon (see the function).
    crate::rt::one_heap_arena();
    let config = match Config::load_usable(&options.config) {
        Ok(c) => c,
        Err(errors) => {
            eprint!("{}", report(&options.config, &errors));
            return ExitCode::Config;
        }
    };
    init_tracing();
    ipc::init_logging();
    match run_daemon(config, options) {
        Ok(summary) => {
            println!("{summary}");
            ExitCode::Ok
        }
        Err(e) => {
            let code = e.exit_code();
            tracing::error!("{e}; exit code {}", code.code());
            code
        }
    }
}

fn run_daemon(config: Config, options: &RunOptions) -> Result<String, RunError> {
    // `signalled`: SIGINT or SIGTERM asked for the stop. `shutdown`: the threads' stop
    // flag, also set by a thread that failed.
    let signalled = Arc::new(AtomicBool::new(false));
    let shutdown = Arc::new(AtomicBool::new(false));
    let hangup = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, Arc::clone(&signalled)).map_err(RunError::Signals)?;
    }
    signal_hook::flag::register(signal_hook::consts::SIGHUP, Arc::clone(&hangup))
        .map_err(RunError::Signals)?;

    // First the claim: a second daemon on these services stops here, having touched
    // nothing. Then clean up after daemons and drivers that died, and open every
    // service (repairing what a killed start-up left half-created) before any thread
    // can publish.
    let claim = Claim::take(&ipc::root_dir(), &config.ipc.domain, &config.ipc.prefix)?;
    tracing::debug!("services claimed ({})", claim.path().display());
    let main_ipc = Ipc::open(&config.ipc.prefix, &config.ipc.domain, "hapticd")?;
    let (cleaned, failed) = main_ipc.cleanup_dead_nodes();
    if cleaned + failed > 0 {
        tracing::info!(
            "removed the resources of {cleaned} dead iceoryx2 nodes ({failed} could not be removed)"
        );
    }
    let _services = main_ipc.open_services()?;
    match ipc_types::services::exposure(&ipc::root_dir()) {
        Some(warning) => tracing::warn!("{warning}"),
        None => tracing::info!(
            "iceoryx2's files are closed to users outside the groups of {} and {}",
            ipc_types::services::SHM_DIR,
            ipc::root_dir().display()
        ),
    }

    let pipeline = Pipeline::spawn(&config, options, &shutdown)?;
    tracing::info!(
        "hapticd running: config {}, remote {:?}, ranges from {:?} ({}), services {}/{{force,obstacles,stats,twist}}, model {:?}, law {:?}",
        options.config.display(),
        config.remote.role,
        config.source.ranges,
        match (config.remote.role, config.source.ranges) {
            (crate::config::RemoteRole::Operator, _) => "the robot, over the link",
            (_, RangeSource::Serial) => config.serial.port.as_str(),
            (_, RangeSource::Sim) => config.sim.scenario.as_str(),
        },
        config.ipc.prefix,
        config.collision.model,
        config.haptics.law
    );

    // This thread watches the configuration and the pipeline's threads; it reads and
    // parses a changed file, so it keeps off the loop's CPU (the threads it spawned
    // have their own placement already).
    crate::rt::housekeeping_thread(config.rt.cpu, "configuration watcher");
    let mut running = config;
    let mut watcher = Watcher::new(&options.config);
    while !signalled.load(Ordering::Relaxed) {
        std::thread::sleep(WATCH_EVERY);
        let forced = hangup.swap(false, Ordering::Relaxed);
        let outcome = watcher.check(forced);
        apply_reload(
            &mut running,
            &options.config,
            outcome,
            &pipeline.to_loop,
            &pipeline.to_perception,
            pipeline.counters(),
        );
        if !signalled.load(Ordering::Relaxed)
            && (shutdown.load(Ordering::Relaxed) || pipeline.any_stopped())
        {
            tracing::error!("a pipeline thread stopped; shutting down");
            break;
        }
    }
    let unasked = !signalled.load(Ordering::Relaxed);
    tracing::info!("shutting down");
    let (summary, result) = pipeline.shutdown(unasked);
    if result.is_err() && !summary.is_empty() {
        println!("{summary}");
    }
    result.map(|()| summary)
}
