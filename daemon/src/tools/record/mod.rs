//! Record and replay (issue 5): `hapticd run --record FILE` stores the raw range
//! frames, the link events and the twists with their time stamps, when the perception
//! stage judged them, and every force sample the loop published; `hapticd replay FILE`
//! runs them through the same perception stage and tick, on the recorded clock, so
//! the result is deterministic and can be compared with what the daemon did live.
//!
//! The file is JSON Lines: a header `{"hapticd_record":1,"config":"<TOML>"}`, then one
//! entry per line, `{"t":<ns>,"k":"frame"|"twist"|"twist_refused"|"link"|"eval"|"force",…}`.
//! Frames are kept as their wire bytes, in hex, and decoded again on replay by the
//! real decoder.
//!
//! Each entry is written as one whole line. When a write fails (a full disk, say) the
//! writer says so at once, stops recording and sets [`RecordTx::failed`]; the daemon
//! runs on and exits non-zero at the end. What was written up to the failure replays:
//! a cut-off last line is left out with a warning.

pub mod replay;

use crate::collision::Twist;
use crate::telemetry::Counters;
use crossbeam_channel::{Receiver, Sender, TrySendError};
use ipc_types::force::ForceSample;
use ipc_types::wire::{MAX_FRAME_LEN, RangeFrame, encode_range_frame};
use serde_json::json;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

/// The version in the header line.
pub const FORMAT_VERSION: u64 = 1;

/// One recorded event. Every variant is `Copy`, so the loop can hand its samples over
/// without touching the heap.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Entry {
    /// A range frame and its arrival time.
    Frame {
        /// The frame.
        frame: RangeFrame,
        /// Arrival (ns).
        arrival_ns: u64,
    },
    /// A twist and when it was received.
    Twist {
        /// The twist.
        twist: Twist,
        /// Receipt (ns).
        received_ns: u64,
    },
    /// A twist refused as not finite or impossible (`source.twist_limit`).
    TwistRefused {
        /// Receipt (ns).
        received_ns: u64,
    },
    /// The serial link came up or went down.
    Link {
        /// Up or down.
        up: bool,
        /// When (ns).
        at_ns: u64,
    },
    /// The perception stage judged its inputs and handed the snapshot over at this time.
    Eval {
        /// When the snapshot was written (ns).
        at_ns: u64,
        /// When the evaluation ran (ns).
        now_ns: u64,
        /// Judged before the map was settled: the frames' echoes without their free
        /// sweeps ([`crate::perception::stage::PerceptionStage::evaluate_early`]);
        /// the settled evaluation follows.
        early: bool,
    },
    /// A force sample the loop published.
    Force(ForceSample),
}

/// The sending side: cheap to clone, never blocks; a full channel counts a drop.
#[derive(Debug, Clone)]
pub struct RecordTx {
    tx: Sender<Entry>,
    counters: Arc<Counters>,
    failed: Arc<AtomicBool>,
}

impl RecordTx {
    /// Hands an entry to the writer. Once the writer has failed, entries go nowhere.
    #[inline]
    pub fn send(&self, entry: Entry) {
        if let Err(TrySendError::Full(_)) = self.tx.try_send(entry) {
            Counters::bump(&self.counters.record_dropped);
        }
    }

    /// Whether writing the recording failed and it stopped.
    pub fn failed(&self) -> bool {
        self.failed.load(Ordering::Relaxed)
    }
}

/// Entries the channel holds before the writer must have caught up: ten seconds of
/// force samples at 1 kHz.
const CHANNEL: usize = 16_384;

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// One entry as its JSON line.
pub fn entry_json(entry: &Entry) -> serde_json::Value {
    match entry {
        Entry::Frame { frame, arrival_ns } => {
            let mut buf = [0u8; MAX_FRAME_LEN];
            let n = encode_range_frame(frame, &mut buf).unwrap_or(0);
            json!({"t": arrival_ns, "k": "frame", "bytes": hex(&buf[..n])})
        }
        Entry::Twist { twist, received_ns } => {
            json!({"t": received_ns, "k": "twist", "vx": twist.vx, "vy": twist.vy, "wz": twist.wz})
        }
        Entry::TwistRefused { received_ns } => json!({"t": received_ns, "k": "twist_refused"}),
        Entry::Link { up, at_ns } => json!({"t": at_ns, "k": "link", "up": up}),
        Entry::Eval {
            at_ns,
            now_ns,
            early,
        } => {
            let mut v = json!({"t": at_ns, "k": "eval", "now": now_ns});
            // Only when set, so a settled evaluation reads as before the field.
            if *early {
                v["early"] = json!(true);
            }
            v
        }
        Entry::Force(s) => json!({
            "t": s.stamp_ns, "k": "force", "seq": s.seq, "magnitude": s.magnitude_n,
            "force": s.force_n, "flags": s.flags, "law": s.law, "path_length": s.path_length_m,
            "sensor": s.threat_sensor,
        }),
    }
}

/// Why the recording stopped early.
#[derive(Debug, thiserror::Error)]
#[error("{path}: writing the recording failed after {written} entries: {source}")]
pub struct RecordError {
    /// The recording.
    pub path: PathBuf,
    /// Entries written whole before the failure.
    pub written: u64,
    /// The failure.
    #[source]
    pub source: std::io::Error,
}

/// Writes whole lines; on the first failure, says so at once and stops.
struct Writer {
    out: Option<BufWriter<std::fs::File>>,
    path: PathBuf,
    written: u64,
    failed: Arc<AtomicBool>,
}

impl Writer {
    fn fail(&mut self, source: std::io::Error) -> RecordError {
        self.failed.store(true, Ordering::Relaxed);
        // The buffer is dropped unflushed: what is in it would only add to a cut line.
        if let Some(out) = self.out.take() {
            let _ = out.into_parts();
        }
        let e = RecordError {
            path: self.path.clone(),
            written: self.written,
            source,
        };
        tracing::error!("{e}; recording stopped, the daemon runs on and will exit non-zero");
        e
    }

    fn line(&mut self, line: &str) -> Result<(), RecordError> {
        let Some(out) = self.out.as_mut() else {
            return Ok(());
        };
        let result = out
            .write_all(line.as_bytes())
            .and_then(|()| out.write_all(b"\n"));
        match result {
            Ok(()) => {
                self.written += 1;
                Ok(())
            }
            Err(e) => Err(self.fail(e)),
        }
    }

    fn flush(&mut self) -> Result<(), RecordError> {
        match self.out.as_mut().map(BufWriter::flush) {
            Some(Err(e)) => Err(self.fail(e)),
            _ => Ok(()),
        }
    }
}

/// Starts the writer thread for `path`, with the running configuration in the
/// header; returns the sender and the thread, which ends when every sender is gone,
/// or at the first write that fails (after logging it).
pub fn start(
    path: &Path,
    config_toml: &str,
    counters: Arc<Counters>,
) -> std::io::Result<(RecordTx, std::thread::JoinHandle<Result<u64, RecordError>>)> {
    let file = std::fs::File::create(path)?;
    let mut out = BufWriter::new(file);
    writeln!(
        out,
        "{}",
        json!({"hapticd_record": FORMAT_VERSION, "config": config_toml})
    )?;
    // A disk too full for the header is refused at start.
    out.flush()?;
    let failed = Arc::new(AtomicBool::new(false));
    let mut writer = Writer {
        out: Some(out),
        path: path.to_owned(),
        written: 0,
        failed: Arc::clone(&failed),
    };
    let (tx, rx): (Sender<Entry>, Receiver<Entry>) = crossbeam_channel::bounded(CHANNEL);
    let handle = std::thread::Builder::new()
        .name("hapticd-record".into())
        .stack_size(crate::rt::THREAD_STACK_BYTES)
        .spawn(move || {
            // Polls rather than blocks: a receiver blocked on the channel would make
            // every send from the 1 kHz loop take the channel's waker lock to wake it.
            // On failure the receiver goes with the thread, so later sends are no-ops.
            loop {
                match rx.try_recv() {
                    Ok(entry) => writer.line(&entry_json(&entry).to_string())?,
                    Err(crossbeam_channel::TryRecvError::Empty) => {
                        writer.flush()?;
                        std::thread::sleep(std::time::Duration::from_millis(5));
                    }
                    Err(crossbeam_channel::TryRecvError::Disconnected) => break,
                }
            }
            writer.flush()?;
            Ok(writer.written)
        })?;
    Ok((
        RecordTx {
            tx,
            counters,
            failed,
        },
        handle,
    ))
}
