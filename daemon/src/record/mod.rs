//! Record and replay (issue 5): `hapticd run --record FILE` stores the raw range
//! frames, the link events and the twists with their time stamps, when the perception
//! stage judged them, and every force sample the loop published; `hapticd replay FILE`
//! runs them through the same perception stage and tick, on the recorded clock, so
//! the result is deterministic and can be compared with what the daemon did live.
//!
//! The file is JSON Lines: a header `{"hapticd_record":1,"config":"<TOML>"}`, then one
//! entry per line, `{"t":<ns>,"k":"frame"|"twist"|"link"|"eval"|"force",…}`. Frames
//! are kept as their wire bytes, in hex, and decoded again on replay by the real
//! decoder.

pub mod replay;

use crate::collision::Twist;
use crate::telemetry::Counters;
use crossbeam_channel::{Receiver, Sender, TrySendError};
use ipc_types::force::ForceSample;
use ipc_types::wire::{MAX_FRAME_LEN, RangeFrame, encode_range_frame};
use serde_json::json;
use std::io::{BufWriter, Write};
use std::path::Path;
use std::sync::Arc;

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
    },
    /// A force sample the loop published.
    Force(ForceSample),
}

/// The sending side: cheap to clone, never blocks; a full channel counts a drop.
#[derive(Debug, Clone)]
pub struct RecordTx {
    tx: Sender<Entry>,
    counters: Arc<Counters>,
}

impl RecordTx {
    /// Hands an entry to the writer.
    #[inline]
    pub fn send(&self, entry: Entry) {
        if let Err(TrySendError::Full(_)) = self.tx.try_send(entry) {
            Counters::bump(&self.counters.record_dropped);
        }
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
        Entry::Link { up, at_ns } => json!({"t": at_ns, "k": "link", "up": up}),
        Entry::Eval { at_ns, now_ns } => json!({"t": at_ns, "k": "eval", "now": now_ns}),
        Entry::Force(s) => json!({
            "t": s.stamp_ns, "k": "force", "seq": s.seq, "magnitude": s.magnitude_n,
            "force": s.force_n, "flags": s.flags, "law": s.law, "path_length": s.path_length_m,
            "sensor": s.threat_sensor,
        }),
    }
}

/// Starts the writer thread for `path`, with the running configuration in the
/// header; returns the sender and the thread, which ends when every sender is gone.
pub fn start(
    path: &Path,
    config_toml: &str,
    counters: Arc<Counters>,
) -> std::io::Result<(RecordTx, std::thread::JoinHandle<std::io::Result<u64>>)> {
    let file = std::fs::File::create(path)?;
    let mut out = BufWriter::new(file);
    writeln!(
        out,
        "{}",
        json!({"hapticd_record": FORMAT_VERSION, "config": config_toml})
    )?;
    let (tx, rx): (Sender<Entry>, Receiver<Entry>) = crossbeam_channel::bounded(CHANNEL);
    let handle = std::thread::Builder::new()
        .name("hapticd-record".into())
        .spawn(move || {
            // Polls rather than blocks: a receiver blocked on the channel would make
            // every send from the 1 kHz loop take the channel's waker lock to wake it.
            let mut n = 0;
            loop {
                match rx.try_recv() {
                    Ok(entry) => {
                        writeln!(out, "{}", entry_json(&entry))?;
                        n += 1;
                    }
                    Err(crossbeam_channel::TryRecvError::Empty) => {
                        out.flush()?;
                        std::thread::sleep(std::time::Duration::from_millis(5));
                    }
                    Err(crossbeam_channel::TryRecvError::Disconnected) => break,
                }
            }
            out.flush()?;
            Ok(n)
        })?;
    Ok((RecordTx { tx, counters }, handle))
}
