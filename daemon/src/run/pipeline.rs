//! The daemon's threads as one value: [`Pipeline::spawn`] starts them in the order of
//! the data's way (the input threads, the haptic loop, the reporter),
//! [`Pipeline::shutdown`] stops and joins them and turns what they returned into the
//! summary table or the first fatal error.

use super::{
    RunError, RunOptions, loop_stats, perception_thread, sim_thread, start_gate, twist_thread,
};
use crate::config::{Config, RangeSource, RemoteRole, RtConfig};
use crate::haptics::tick::LoopConfig;
use crate::ingest::spawn_ingest;
use crate::ipc::{Ipc, publish};
use crate::perception::snapshot::Snapshot;
use crate::remote::operator::OperatorLink;
use crate::remote::robot::RobotLink;
use crate::telemetry::{Counters, HgrmLog, LoopRecorder, Reporter, SharedRecorder, exchange};
use crate::time::monotonic_ns;
use crate::tools::record::RecordTx;
use crossbeam_channel::Sender;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;

/// One input thread (simulator, twist, perception) and its name for the log.
struct Input {
    name: &'static str,
    handle: JoinHandle<Result<(), RunError>>,
}

/// Starts an input thread named `hapticd-<name>` under the input threads' real-time
/// settings. When `body` fails, the whole daemon is told to stop, and the error is
/// what the thread returns.
fn spawn_input<E: Into<RunError>>(
    name: &'static str,
    rt: &RtConfig,
    shutdown: &Arc<AtomicBool>,
    body: impl FnOnce() -> Result<(), E> + Send + 'static,
) -> Result<Input, RunError> {
    let (priority, cpu) = (rt.inputs_priority(), rt.input_cpu);
    let stop = Arc::clone(shutdown);
    let handle = std::thread::Builder::new()
        .name(format!("hapticd-{name}"))
        .stack_size(crate::rt::THREAD_STACK_BYTES)
        .spawn(move || {
            crate::rt::input_thread(priority, cpu);
            let result = body().map_err(Into::into);
            if result.is_err() {
                stop.store(true, Ordering::Relaxed);
            }
            result
        })
        .map_err(|e| RunError::Spawn(name, e))?;
    Ok(Input { name, handle })
}

/// The running threads of one daemon.
pub struct Pipeline {
    shutdown: Arc<AtomicBool>,
    counters: Arc<Counters>,
    serial: Option<JoinHandle<()>>,
    inputs: Vec<Input>,
    haptic: JoinHandle<Result<LoopRecorder, crate::ipc::IpcError>>,
    record_writer: Option<JoinHandle<Result<u64, crate::tools::record::RecordError>>>,
    reporter: JoinHandle<Reporter>,
    reporter_stop: Arc<AtomicBool>,
    /// Reloaded loop settings, to the haptic loop.
    pub to_loop: Sender<LoopConfig>,
    /// Reloaded configurations, to the perception thread.
    pub to_perception: Sender<Box<Config>>,
}

impl Pipeline {
    /// Starts every thread of the daemon on `config`; they stop when `shutdown` is set.
    pub fn spawn(
        config: &Config,
        options: &RunOptions,
        shutdown: &Arc<AtomicBool>,
    ) -> Result<Self, RunError> {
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
            let log = HgrmLog::create(path).map_err(|source| RunError::Output {
                what: "--hgrm",
                path: path.clone(),
                source,
            })?;
            reporter = reporter.with_hgrm(log);
        }
        let (record, record_writer): (Option<RecordTx>, _) = match &options.record {
            Some(path) => {
                let (tx, writer) = crate::tools::record::start(
                    path,
                    &config.to_toml_string(),
                    Arc::clone(&counters),
                )
                .map_err(|source| RunError::Output {
                    what: "--record",
                    path: path.clone(),
                    source,
                })?;
                (Some(tx), Some(writer))
            }
            None => (None, None),
        };

        let (frames_tx, frames_rx) = crossbeam_channel::bounded(64);
        let (twists_tx, twists_rx) = crossbeam_channel::bounded(16);
        let (commands_tx, commands_rx) = crossbeam_channel::bounded(16);
        let (to_loop, loop_reloads) = crossbeam_channel::bounded(4);
        let (to_perception, perception_reloads) = crossbeam_channel::bounded(4);
        let (handoff_in, handoff_out) = triple_buffer::triple_buffer(&Snapshot::default());
        // The loop's first tick waits until every thread below has opened its services.
        let start = start_gate::StartGate::new();
        let mut report_ready = start.ready();

        let mut inputs = Vec::with_capacity(4);
        let mut serial = None;
        if config.remote.role == RemoteRole::Operator {
            // The operator's station has no sonar source: the robot's snapshots, moved
            // into this clock, take the local perception's place at the handoff.
            let link = OperatorLink {
                config: config.clone(),
                handoff: handoff_in,
                reloads: perception_reloads,
                shutdown: Arc::clone(shutdown),
                counters: Arc::clone(&counters),
                ready: start.ready(),
            };
            inputs.push(spawn_input("remote", &config.rt, shutdown, move || {
                link.run()
            })?);
        } else {
            serial = match config.source.ranges {
                RangeSource::Serial => Some(spawn_ingest(
                    config.serial.clone(),
                    frames_tx,
                    Arc::clone(&counters),
                    Arc::clone(shutdown),
                    config.rt.inputs_priority(),
                    config.rt.input_cpu,
                )?),
                RangeSource::Sim => {
                    let sim = sim_thread::SimThread {
                        config: config.clone(),
                        frames: frames_tx,
                        counters: Arc::clone(&counters),
                        shutdown: Arc::clone(shutdown),
                        ready: start.ready(),
                    };
                    inputs.push(spawn_input("sim", &config.rt, shutdown, move || sim.run())?);
                    None
                }
            };
            // The measured twist, and the operator's intent, read always:
            // `collision.predict_with` is reloadable.
            for (name, service, twists) in [
                ("twist", twist_thread::TwistService::Twist, twists_tx),
                ("command", twist_thread::TwistService::Command, commands_tx),
            ] {
                let thread = twist_thread::TwistThread {
                    service,
                    config: config.clone(),
                    twists,
                    counters: Arc::clone(&counters),
                    shutdown: Arc::clone(shutdown),
                    ready: start.ready(),
                };
                inputs.push(spawn_input(name, &config.rt, shutdown, move || {
                    thread.run()
                })?);
            }
            let (to_link, link_frames) = match config.remote.role {
                RemoteRole::Robot => {
                    let (tx, rx) = crossbeam_channel::bounded(16);
                    (Some(tx), Some(rx))
                }
                _ => (None, None),
            };
            // ROS 2 (issue 13): its own thread, fed the range frames and reading the
            // iceoryx2 services like any other subscriber.
            let ros2_frames = if config.ros2.enabled {
                let (tx, rx) = crossbeam_channel::bounded(64);
                let ros2 = crate::ros2::Ros2Thread {
                    config: config.clone(),
                    frames: rx,
                    counters: Arc::clone(&counters),
                    shutdown: Arc::clone(shutdown),
                    ready: start.ready(),
                };
                inputs.push(spawn_input("ros2", &config.rt, shutdown, move || {
                    ros2.run()
                })?);
                Some(tx)
            } else {
                None
            };
            let perception = perception_thread::PerceptionThread {
                config: config.clone(),
                frames: frames_rx,
                twists: twists_rx,
                commands: commands_rx,
                reloads: perception_reloads,
                handoff: handoff_in,
                recorder: Arc::clone(&shared),
                counters: Arc::clone(&counters),
                shutdown: Arc::clone(shutdown),
                record: record.clone(),
                ready: start.ready(),
                remote: to_link,
                ros2_frames,
            };
            inputs.push(spawn_input(
                "perception",
                &config.rt,
                shutdown,
                move || perception.run(),
            )?);
            if let Some(frames) = link_frames {
                let link = RobotLink {
                    config: config.clone(),
                    frames,
                    shutdown: Arc::clone(shutdown),
                    ready: start.ready(),
                };
                inputs.push(spawn_input("remote", &config.rt, shutdown, move || {
                    link.run()
                })?);
            }
        }

        let haptic = super::haptic_thread::HapticThread {
            config: config.clone(),
            handoff: handoff_out,
            reloads: loop_reloads,
            recorder: loop_recorder,
            counters: Arc::clone(&counters),
            shutdown: Arc::clone(shutdown),
            record,
            start,
        };
        let haptic = std::thread::Builder::new()
            .name("hapticd-loop".into())
            .stack_size(crate::rt::THREAD_STACK_BYTES)
            .spawn(move || haptic.run())
            .map_err(|e| RunError::Spawn("loop", e))?;

        let reporter_stop = Arc::new(AtomicBool::new(false));
        let reporter = {
            let stop = Arc::clone(&reporter_stop);
            let ipc_config = config.ipc.clone();
            let loop_cpu = config.rt.cpu;
            std::thread::Builder::new()
                .name("hapticd-report".into())
                .stack_size(crate::rt::THREAD_STACK_BYTES)
                .spawn(move || {
                    crate::rt::housekeeping_thread(loop_cpu, "report");
                    // iceoryx2 ports stay on the thread that made them.
                    let stats = Ipc::open(&ipc_config.prefix, &ipc_config.domain, "hapticd-report")
                        .and_then(|ipc| ipc.stats_publisher().map(|p| (ipc, p)));
                    if let Err(e) = &stats {
                        tracing::warn!("no {}/stats: {e}", ipc_config.prefix);
                    }
                    report_ready.signal();
                    reporter.run(&stop, |snapshot| {
                        if let Ok((_, publisher)) = &stats {
                            let _ = publish(publisher, loop_stats(snapshot));
                        }
                    });
                    reporter
                })
                .map_err(|e| RunError::Spawn("report", e))?
        };
        Ok(Self {
            shutdown: Arc::clone(shutdown),
            counters,
            serial,
            inputs,
            haptic,
            record_writer,
            reporter,
            reporter_stop,
            to_loop,
            to_perception,
        })
    }

    /// The daemon's counters.
    pub fn counters(&self) -> &Counters {
        &self.counters
    }

    /// Whether a thread of the data's way has ended (by itself, or with an error).
    pub fn any_stopped(&self) -> bool {
        self.haptic.is_finished() || self.inputs.iter().any(|i| i.handle.is_finished())
    }

    /// Stops every thread and joins them in the order of the data's way. Returns the
    /// summary table, and the first fatal error a thread returned (every error is
    /// logged). `unasked` says that the stop was not asked for by a signal: a thread
    /// that ended by itself then counts as a failure.
    pub fn shutdown(self, unasked: bool) -> (String, Result<(), RunError>) {
        self.shutdown.store(true, Ordering::Relaxed);
        let mut first: Option<RunError> = None;
        let mut keep = |e: RunError| {
            tracing::error!("{e}");
            if first.is_none() {
                first = Some(e);
            }
        };
        let recorder = match self.haptic.join() {
            Ok(Ok(r)) => Some(r),
            Ok(Err(e)) => {
                keep(RunError::Stage("loop", Box::new(e.into())));
                None
            }
            Err(_) => {
                keep(RunError::Panicked("loop"));
                None
            }
        };
        for input in self.inputs {
            match input.handle.join() {
                Ok(Ok(())) => {}
                Ok(Err(e)) => keep(RunError::Stage(input.name, Box::new(e))),
                Err(_) => keep(RunError::Panicked(input.name)),
            }
        }
        if let Some(serial) = self.serial
            && serial.join().is_err()
        {
            keep(RunError::Panicked("ingest"));
        }
        if let Some(writer) = self.record_writer {
            match writer.join() {
                Ok(Ok(n)) => tracing::info!("recorded {n} entries"),
                Ok(Err(e)) => keep(RunError::Recording(e)),
                Err(_) => tracing::error!("the recorder panicked"),
            }
        }
        self.reporter_stop.store(true, Ordering::Relaxed);
        let summary = match self.reporter.join() {
            Ok(mut reporter) => {
                reporter.finish(recorder, monotonic_ns());
                reporter.summary()
            }
            Err(_) => {
                keep(RunError::Panicked("report"));
                String::new()
            }
        };
        let result = match first {
            Some(e) => Err(e),
            None if unasked => Err(RunError::Stopped),
            None => Ok(()),
        };
        (summary, result)
    }
}
