//! The 1 kHz haptic loop's thread (SPEC §8.3): real-time setup, the start barrier
//! (the first tick waits until every thread of the daemon is set up), then on every period
//! an absolute-deadline sleep, the tick, and one `ForceSample` published on
//! `<prefix>/force`. Missed periods are skipped and counted. Nothing after the setup
//! logs; the tick itself neither allocates nor locks.

use crate::config::{Config, RtConfig};
use crate::haptics::tick::{HapticTick, LoopConfig};
use crate::ipc::{Ipc, IpcError, Preloaned};
use crate::perception::snapshot::Snapshot;
use crate::rt;
use crate::run::start_gate::{Opened, StartGate};
use crate::telemetry::{Counters, LoopRecorder, Metric};
use crate::time::monotonic_ns;
use crate::tools::record::{Entry, RecordTx};
use crossbeam_channel::Receiver;
use ipc_types::force::ForceSample;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use triple_buffer::Output;

/// Longest wait at the start barrier for the other threads' setup; then the loop
/// starts anyway, with one warning, so the driver is never kept without a force.
const START_PATIENCE: Duration = Duration::from_secs(5);

/// Everything the thread needs, moved into it.
pub struct HapticThread {
    /// The configuration at start.
    pub config: Config,
    /// The newest snapshot of the perception stage.
    pub handoff: Output<Snapshot>,
    /// Reloaded loop settings, swapped in at a tick boundary.
    pub reloads: Receiver<LoopConfig>,
    /// The loop's histograms.
    pub recorder: LoopRecorder,
    /// The daemon's counters.
    pub counters: Arc<Counters>,
    /// Set to stop.
    pub shutdown: Arc<AtomicBool>,
    /// Where to record the published samples (`--record`); a lock-free, non-allocating
    /// hand-over to the writer thread.
    pub record: Option<RecordTx>,
    /// The start barrier: the first tick waits until every thread is set up.
    pub start: StartGate,
}

/// Asks for what `[rt]` wants; each refusal gets one warning and the loop runs on.
fn setup(rt_config: &RtConfig, counters: &Counters) -> rt::RtGrant {
    let mut grant = rt::RtGrant::default();
    if rt_config.lock_memory {
        match rt::lock_memory() {
            Ok(()) => grant.memory_locked = true,
            Err(e) => tracing::warn!("mlockall refused ({e}); the loop may page-fault"),
        }
    }
    if let Some(cpu) = rt_config.cpu {
        match rt::pin_to_cpu(cpu) {
            Ok(()) => grant.pinned = true,
            Err(e) => tracing::warn!(
                "pinning the haptic loop to CPU {cpu} refused ({e}); running unpinned"
            ),
        }
    }
    if rt_config.priority > 0 {
        match rt::set_fifo(rt_config.priority) {
            Ok(()) => grant.fifo = true,
            Err(e) => tracing::warn!(
                "SCHED_FIFO priority {} refused ({e}); running under the normal scheduler, \
                 expect more jitter (grant CAP_SYS_NICE or LimitRTPRIO)",
                rt_config.priority
            ),
        }
    }
    if let Err(e) = rt::minimal_timer_slack() {
        tracing::warn!("timer slack not reduced ({e})");
    }
    counters.rt_granted.store(grant.fifo, Ordering::Relaxed);
    counters
        .memory_locked
        .store(grant.memory_locked, Ordering::Relaxed);
    counters.pinned.store(grant.pinned, Ordering::Relaxed);
    grant
}

impl HapticThread {
    /// Runs the loop until shutdown; returns the recorder so its last histograms
    /// reach the summary.
    pub fn run(mut self) -> Result<LoopRecorder, IpcError> {
        let ipc = Ipc::open(
            &self.config.ipc.prefix,
            &self.config.ipc.domain,
            "hapticd-loop",
        )?;
        let mut publisher = Preloaned::new(ipc.force_publisher()?);
        let grant = setup(&self.config.rt, &self.counters);
        tracing::info!(
            "haptic loop at {} Hz: SCHED_FIFO {}, mlockall {}, pinned {}",
            self.config.rt.rate_hz,
            grant.fifo,
            grant.memory_locked,
            grant.pinned
        );
        rt::prefault_stack();
        match self.start.wait(&self.shutdown, START_PATIENCE) {
            Opened::AllReady => rt::release_free_heap(),
            Opened::Shutdown => return Ok(self.recorder),
            Opened::TimedOut { pending } => tracing::warn!(
                "{pending} threads still setting up after {START_PATIENCE:?}; the haptic loop starts anyway"
            ),
        }
        // From here on, the blocks iceoryx2 allocates and frees on each publish are
        // recycled on this thread, so no tick reaches the allocator (`rt::heap`).
        let _recycling = rt::heap::Recycle::on_this_thread();
        let period = self.config.rt.period_ns();
        let mut tick = HapticTick::new(LoopConfig::from_config(&self.config));
        let mut sample = ForceSample::default();
        let mut deadline = monotonic_ns() + period;
        let mut last_wake = deadline - period;
        while !self.shutdown.load(Ordering::Relaxed) {
            rt::sleep_until(deadline);
            let woke = monotonic_ns();
            self.recorder
                .record(Metric::TickJitter, woke.saturating_sub(deadline));
            let late = woke.saturating_sub(deadline);
            if late >= period {
                let missed = late / period;
                self.counters
                    .missed_ticks
                    .fetch_add(missed, Ordering::Relaxed);
                deadline += missed * period;
            }
            if let Ok(c) = self.reloads.try_recv() {
                tick.reconfigure(c, woke);
            }
            let dt = woke.saturating_sub(last_wake) as f64 * 1e-9;
            last_wake = woke;
            let events = tick.tick(woke, dt, self.handoff.read(), &mut sample);
            if publisher.send(sample).is_err() {
                Counters::bump(&self.counters.publish_failures);
            }
            if let Some(r) = &self.record {
                r.send(Entry::Force(sample));
            }
            let done = monotonic_ns();
            if let Some(arrival) = events.first_use_of_frame {
                self.recorder
                    .record(Metric::FrameToForce, done.saturating_sub(arrival));
            }
            if events.became_stale {
                Counters::bump(&self.counters.stale_events);
            }
            self.recorder.record(Metric::TickWork, done - woke);
            // The next sample's loan, now that nobody waits for this one.
            publisher.prepare();
            Counters::bump(&self.counters.ticks);
            self.recorder.poll();
            deadline += period;
        }
        Ok(self.recorder)
    }
}
