//! The perception and collision thread: range frames from the ingest, twists from
//! the twist thread and the operator's intended twists from the command thread in; on each, the obstacles are carried along by dead reckoning and
//! judged again, the newest threat goes to the haptic loop through the single-slot
//! handoff, and every obstacle goes out on `<prefix>/obstacles`. It sleeps until one
//! of its inputs has something.

use super::twist_thread::Received;
use crate::config::{Config, PerceptionMode};
use crate::ingest::IngestEvent;
use crate::ipc::{Ipc, IpcError, Pub, publish};
use crate::perception::Perception;
use crate::perception::snapshot::Snapshot;
use crate::perception::stage::PerceptionStage;
use crate::run::start_gate::Ready;
use crate::telemetry::{Counters, Metric, SharedRecorder};
use crate::time::monotonic_ns;
use crate::tools::record::{Entry, RecordTx};
use crossbeam_channel::{Receiver, Sender, select};
use ipc_types::map::MapSample;
use ipc_types::obstacles::{MAX_OBSTACLES, Obstacle, ObstacleSet};
use ipc_types::wire::RangeFrame;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;
use triple_buffer::Input;

/// The evidence map goes out on `<prefix>/map` at most this often (ns), and only while
/// the service has a subscriber ([`crate::ipc::MapOut`]): 5 Hz is what a viewer draws,
/// and a 64 KiB copy per frame would be waste. A subscriber that connects gets the next
/// map within this (the first at the next evaluation), and none is exported while
/// nobody reads them; so the first map it sees is one computed for it (its `seq` counts
/// the maps exported).
const MAP_EVERY_NS: u64 = 200_000_000;

/// Longest sleep without input, so a shutdown is noticed.
const IDLE: Duration = Duration::from_millis(100);

/// Everything the thread needs, moved into it.
pub struct PerceptionThread {
    /// The configuration at start.
    pub config: Config,
    /// Range frames and link events from the ingest.
    pub frames: Receiver<IngestEvent>,
    /// Twists from the twist thread.
    pub twists: Receiver<Received>,
    /// The operator's intended twists, from the command thread.
    pub commands: Receiver<Received>,
    /// Reloaded configurations.
    pub reloads: Receiver<Box<Config>>,
    /// The handoff to the haptic loop.
    pub handoff: Input<Snapshot>,
    /// Frame processing and serial interval histograms.
    pub recorder: Arc<SharedRecorder>,
    /// The daemon's counters.
    pub counters: Arc<Counters>,
    /// Set to stop.
    pub shutdown: Arc<AtomicBool>,
    /// Where to record inputs and evaluations (`--record`).
    pub record: Option<RecordTx>,
    /// Signalled once the publisher is open (the haptic loop's start barrier).
    pub ready: Ready,
    /// On the robot (`remote.role = "robot"`): every evaluation, to the link thread.
    pub remote: Option<crossbeam_channel::Sender<crate::remote::wire::RobotFrame>>,
    /// Each range frame, to the ROS 2 thread (`[ros2]` enabled); a full queue drops it.
    pub ros2_frames: Option<Sender<RangeFrame>>,
}

fn obstacle_set(p: &Perception, seq: u64, now: u64, range_seq: u32) -> ObstacleSet {
    let mut set = ObstacleSet {
        seq,
        stamp_ns: now,
        range_seq,
        ..ObstacleSet::default()
    };
    for (slot, o) in set
        .obstacles
        .iter_mut()
        .zip(p.obstacles().iter())
        .take(MAX_OBSTACLES)
    {
        let a = &o.assessment;
        *slot = Obstacle {
            sensor: o.reading.sensor,
            in_path: u8::from(a.in_path),
            in_contact: u8::from(a.inside || o.touching),
            reserved: 0,
            range_m: o.reading.range_m as f32,
            x_m: o.point.x as f32,
            y_m: o.point.y as f32,
            path_length_m: a.path_length_m.map_or(-1.0, |v| v as f32),
            ttc_s: a.ttc_s.map_or(-1.0, |v| v as f32),
        };
        set.count += 1;
    }
    set
}

impl PerceptionThread {
    /// Hands a snapshot judged at `now` to the loop, as evaluation `seq`, and returns
    /// when it was written; records it (`early`: judged before the map was settled),
    /// publishes its obstacles and sends it to the operator's side.
    fn hand_over(
        &mut self,
        stage: &PerceptionStage,
        snap: Snapshot,
        (now, seq): (u64, u64),
        early: bool,
        obstacles: &Pub<ObstacleSet>,
    ) -> u64 {
        self.handoff.write(snap);
        let done = monotonic_ns();
        if let Some(r) = &self.record {
            r.send(Entry::Eval {
                at_ns: done,
                now_ns: now,
                early,
            });
        }
        let set = obstacle_set(stage.perception(), seq, now, snap.frame_seq);
        if publish(obstacles, set).is_err() {
            Counters::bump(&self.counters.publish_failures);
        }
        if let Some(link) = &self.remote {
            // The newest evaluation is what counts: when the link is behind, this
            // one is dropped rather than queued.
            let _ = link.try_send(crate::remote::wire::RobotFrame {
                seq,
                sent_ns: 0,
                snapshot: snap,
                twist: stage.perception().twist(),
                obstacles: set,
            });
        }
        done
    }

    /// Runs until shutdown or until the ingest is gone.
    pub fn run(mut self) -> Result<(), IpcError> {
        let ipc = Ipc::open(
            &self.config.ipc.prefix,
            &self.config.ipc.domain,
            "hapticd-perception",
        )?;
        let obstacles = ipc.obstacles_publisher()?;
        let map_out = ipc.map_publisher()?;
        self.ready.signal();
        // The map's payload is 64 KiB: one buffer, filled in place for each publish.
        let mut map_sample = Box::new(MapSample::default());
        let mut map_published_ns = 0u64;
        let mut stage = PerceptionStage::new(&self.config);
        let mut pending_frames = [0u64; 16];
        let mut evaluations = 0u64;
        // A closed input is replaced by one that never fires, so `select!` does not
        // return at once, again and again, while the daemon notices and shuts down.
        let (mut twists, mut reloads) = (self.twists.clone(), self.reloads.clone());
        let mut commands = self.commands.clone();
        while !self.shutdown.load(Ordering::Relaxed) {
            let mut changed = false;
            let mut n_pending = 0;
            let mut take = |event: IngestEvent, stage: &mut PerceptionStage| match event {
                IngestEvent::Frame {
                    frame,
                    arrival_ns,
                    interval_ns,
                } => {
                    stage.frame(&frame, arrival_ns);
                    if let Some(tx) = &self.ros2_frames {
                        let _ = tx.try_send(frame);
                    }
                    if let Some(r) = &self.record {
                        r.send(Entry::Frame { frame, arrival_ns });
                    }
                    if let Some(i) = interval_ns {
                        self.recorder.record(Metric::SerialInterval, i);
                    }
                    if let Some(slot) = pending_frames.get_mut(n_pending) {
                        *slot = arrival_ns;
                        n_pending += 1;
                    }
                    true
                }
                IngestEvent::Up { at_ns, .. } => {
                    stage.link(true);
                    if let Some(r) = &self.record {
                        r.send(Entry::Link { up: true, at_ns });
                    }
                    true
                }
                IngestEvent::Down { at_ns, .. } => {
                    stage.link(false);
                    if let Some(r) = &self.record {
                        r.send(Entry::Link { up: false, at_ns });
                    }
                    true
                }
                IngestEvent::Reply { .. } => false,
            };
            let mut twist = None;
            let mut command = None;
            let mut reload = None;
            select! {
                recv(self.frames) -> event => match event {
                    Ok(event) => changed |= take(event, &mut stage),
                    Err(_) => break,
                },
                recv(twists) -> t => match t {
                    Ok(t) => twist = Some(t),
                    Err(_) => twists = crossbeam_channel::never(),
                },
                recv(commands) -> c => match c {
                    Ok(c) => command = Some(c),
                    Err(_) => commands = crossbeam_channel::never(),
                },
                recv(reloads) -> c => match c {
                    Ok(c) => reload = Some(c),
                    Err(_) => reloads = crossbeam_channel::never(),
                },
                default(IDLE) => {}
            }
            while let Ok(event) = self.frames.try_recv() {
                changed |= take(event, &mut stage);
            }
            if let Some(t) = twists.try_iter().last().or(twist) {
                if t.refused {
                    stage.twist_refused();
                } else {
                    stage.twist(t.twist, t.received_ns);
                }
                if let Some(r) = &self.record {
                    r.send(if t.refused {
                        Entry::TwistRefused {
                            received_ns: t.received_ns,
                        }
                    } else {
                        Entry::Twist {
                            twist: t.twist,
                            received_ns: t.received_ns,
                        }
                    });
                }
                changed = true;
            }
            // The intent is not recorded: a replay predicts with the measured twist.
            if let Some(c) = commands.try_iter().last().or(command) {
                changed |= if c.refused {
                    stage.intent_refused()
                } else {
                    stage.intent(c.twist, c.received_ns)
                };
            }
            if let Some(config) = reloads.try_iter().last().or(reload) {
                stage.reconfigure(&config);
                changed = true;
            }
            if !changed {
                continue;
            }
            // The frames' echoes first, when the map has free evidence to sweep
            // after them: a new threat reaches the loop without waiting for the sweep
            // (the bulk of a frame's cost), and the settled snapshot follows it.
            let now = monotonic_ns();
            let early = stage.evaluate_early(now);
            let mut handed = None;
            if let Some(snap) = early {
                evaluations += 1;
                handed = Some(self.hand_over(&stage, snap, (now, evaluations), true, &obstacles));
                stage.settle();
            }
            let now = if early.is_some() { monotonic_ns() } else { now };
            let snap = stage.evaluate(now);
            evaluations += 1;
            let done = self.hand_over(&stage, snap, (now, evaluations), false, &obstacles);
            // A frame is processed once the loop has a snapshot with its echoes.
            let processed = handed.unwrap_or(done);
            for &arrival in &pending_frames[..n_pending] {
                self.recorder
                    .record(Metric::FrameProcessing, processed.saturating_sub(arrival));
            }
            if self.config.perception.mode == PerceptionMode::Map
                && now.saturating_sub(map_published_ns) >= MAP_EVERY_NS
                && map_out.subscribers() > 0
            {
                map_published_ns = now;
                let perception = stage.perception();
                perception
                    .map()
                    .export(now, &perception.pose_at(now), &mut map_sample);
                map_sample.seq += 1;
                map_sample.range_seq = snap.frame_seq;
                if map_out.send(&map_sample).is_err() {
                    Counters::bump(&self.counters.publish_failures);
                }
            }
        }
        Ok(())
    }
}
