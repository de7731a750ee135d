//! Fuzzing the serial decoder far beyond the CI proptest: millions of random and
//! mutated byte streams through one long-lived `ipc_types::wire::Decoder`, each fed
//! under `catch_unwind`. The decoder must never panic (SPEC §4, §13), and every
//! unmutated stream (after a resynchronising 0x00) must decode to exactly the
//! messages it was made of.
//!
//! The streams, chosen at random per stream:
//! - valid: one to four encoded messages of every type with random fields;
//! - mutated: a valid stream with bit flips, byte overwrites, truncation, inserted
//!   or deleted runs, inserted or removed delimiters, or spliced with another;
//! - random: bytes from a uniform, a zero-heavy or a delimiter-free (overlong)
//!   distribution.

use hapticd::sim::rng::SplitMix64;
use ipc_types::wire::{
    Ack, AckResult, Command, CommandKind, DecodeStats, Decoder, FirmwareVersion, GroupCount,
    MAX_FRAME_LEN, Message, Pong, RangeFrame, Status, encode_message,
};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

/// The fuzz's draws, on the workspace's one seeded generator
/// ([`SplitMix64`](hapticd::sim::rng::SplitMix64)), so a run can be repeated exactly.
#[derive(Debug, Clone)]
pub struct Rng(SplitMix64);

impl Rng {
    /// A generator from `seed`.
    pub fn new(seed: u64) -> Self {
        Self(SplitMix64::new(seed))
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0.next_u64()
    }

    /// Uniform in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: u64) -> u64 {
        self.0.below(n)
    }

    fn usize_below(&mut self, n: usize) -> usize {
        self.below(n as u64) as usize
    }

    fn byte(&mut self) -> u8 {
        self.next_u64() as u8
    }

    fn chance(&mut self, per_mille: u64) -> bool {
        self.below(1000) < per_mille
    }
}

fn group_count(rng: &mut Rng) -> GroupCount {
    GroupCount::ALL[rng.usize_below(GroupCount::ALL.len())]
}

/// A valid message of a random type with random fields.
pub fn random_message(rng: &mut Rng) -> Message {
    let seq = rng.next_u64() as u16;
    match rng.below(8) {
        0..=3 => {
            let groups = group_count(rng);
            let group = rng.below(u64::from(groups.get())) as u8;
            let mut f = RangeFrame::new(seq, rng.next_u64() as u32, group, groups);
            for id in 1..=12u8 {
                if rng.chance(700) {
                    // Ids 1..=12 are always accepted.
                    let _ = f.set_reading(id, rng.next_u64() as u16, rng.chance(800));
                }
            }
            Message::Range(f)
        }
        4 => Message::Pong(Pong {
            seq,
            ack_seq: rng.next_u64() as u16,
            stamp_us: rng.next_u64() as u32,
            firmware: FirmwareVersion {
                major: rng.byte(),
                minor: rng.byte(),
                patch: rng.byte(),
            },
            group_count: group_count(rng),
            running: rng.chance(500),
        }),
        5 => Message::Ack(Ack {
            seq,
            ack_seq: rng.next_u64() as u16,
            command: 0x81 + rng.below(5) as u8,
            result: [
                AckResult::Ok,
                AckResult::BadArgument,
                AckResult::UnknownCommand,
            ][rng.usize_below(3)],
        }),
        6 => Message::Status(Status {
            seq,
            ack_seq: rng.next_u64() as u16,
            stamp_us: rng.next_u64() as u32,
            group_count: group_count(rng),
            running: rng.chance(500),
            tx_dropped: rng.next_u64() as u32,
            rx_overflows: rng.next_u64() as u32,
            rx_rejects: rng.next_u64() as u32,
            cycle_overruns: rng.next_u64() as u32,
        }),
        _ => Message::Command(Command {
            seq,
            kind: match rng.below(5) {
                0 => CommandKind::SetGroups(group_count(rng)),
                1 => CommandKind::Start,
                2 => CommandKind::Stop,
                3 => CommandKind::Ping,
                _ => CommandKind::GetStatus,
            },
        }),
    }
}

/// Appends the encoding of `m` to `out`.
fn push_encoded(m: &Message, out: &mut Vec<u8>) {
    let mut buf = [0u8; MAX_FRAME_LEN];
    // Every message built by random_message is valid and fits MAX_FRAME_LEN.
    if let Ok(n) = encode_message(m, &mut buf) {
        out.extend_from_slice(&buf[..n]);
    }
}

fn valid_stream(rng: &mut Rng, out: &mut Vec<u8>, messages: &mut Vec<Message>) {
    for _ in 0..1 + rng.below(4) {
        let m = random_message(rng);
        push_encoded(&m, out);
        messages.push(m);
    }
}

fn mutate(rng: &mut Rng, s: &mut Vec<u8>, scratch: &mut Vec<u8>) {
    for _ in 0..1 + rng.below(3) {
        let len = s.len().max(1);
        match rng.below(9) {
            0 => {
                for _ in 0..1 + rng.below(8) {
                    if !s.is_empty() {
                        let i = rng.usize_below(s.len());
                        s[i] ^= 1 << rng.below(8);
                    }
                }
            }
            1 => {
                if !s.is_empty() {
                    let i = rng.usize_below(s.len());
                    s[i] = rng.byte();
                }
            }
            2 => s.truncate(rng.usize_below(len)),
            3 => {
                let cut = rng.usize_below(len).min(s.len());
                s.drain(..cut);
            }
            4 => {
                let at = rng.usize_below(s.len() + 1);
                let n = 1 + rng.usize_below(16);
                let junk: Vec<u8> = (0..n).map(|_| rng.byte()).collect();
                s.splice(at..at, junk);
            }
            5 => {
                let a = rng.usize_below(s.len() + 1);
                let b = (a + rng.usize_below(16)).min(s.len());
                s.drain(a..b);
            }
            6 => {
                let at = rng.usize_below(s.len() + 1);
                s.insert(at, 0);
            }
            7 => {
                if let Some(i) = s.iter().position(|&b| b == 0) {
                    s.remove(i);
                }
            }
            _ => {
                scratch.clear();
                let mut unused = Vec::new();
                valid_stream(rng, scratch, &mut unused);
                let keep = rng.usize_below(s.len() + 1);
                let from = rng.usize_below(scratch.len() + 1);
                s.truncate(keep);
                s.extend_from_slice(&scratch[from..]);
            }
        }
    }
}

fn random_stream(rng: &mut Rng, s: &mut Vec<u8>) {
    let n = rng.usize_below(257);
    match rng.below(3) {
        0 => s.extend((0..n).map(|_| rng.byte())),
        1 => s.extend((0..n).map(|_| if rng.chance(200) { 0 } else { rng.byte() })),
        _ => s.extend((0..n + 64).map(|_| rng.byte() | 1)),
    }
}

/// What one fuzz run did.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FuzzReport {
    /// The seed.
    pub seed: u64,
    /// Streams fed.
    pub streams: u64,
    /// Of which unmutated (checked against what they encode).
    pub valid_streams: u64,
    /// Of which mutated.
    pub mutated_streams: u64,
    /// Of which random bytes.
    pub random_streams: u64,
    /// Bytes fed.
    pub bytes: u64,
    /// Panics caught (must be 0).
    pub panics: u64,
    /// Unmutated streams that did not decode to exactly their messages (must be 0).
    pub oracle_failures: u64,
    /// The decoder's counters at the end.
    pub stats: DecodeStats,
    /// Wall time (s).
    pub seconds: f64,
}

impl FuzzReport {
    /// Streams per second.
    pub fn streams_per_s(&self) -> f64 {
        self.streams as f64 / self.seconds.max(1e-9)
    }

    /// Megabytes (10⁶) per second.
    pub fn mb_per_s(&self) -> f64 {
        self.bytes as f64 / 1e6 / self.seconds.max(1e-9)
    }
}

/// Feeds `streams` streams from `seed`, calling `progress` with the streams done
/// about every million.
pub fn run(streams: u64, seed: u64, mut progress: impl FnMut(u64)) -> FuzzReport {
    let mut rng = Rng::new(seed);
    let mut decoder = Decoder::new();
    let mut report = FuzzReport {
        seed,
        ..FuzzReport::default()
    };
    let mut stream = Vec::with_capacity(512);
    let mut scratch = Vec::with_capacity(256);
    let mut messages = Vec::with_capacity(4);
    let mut decoded = Vec::with_capacity(8);
    let mut stats_before_reset = DecodeStats::default();
    let start = Instant::now();
    for i in 0..streams {
        stream.clear();
        messages.clear();
        let kind = rng.below(10);
        match kind {
            0..=1 => {
                // A delimiter first: whatever the decoder held is flushed.
                stream.push(0);
                valid_stream(&mut rng, &mut stream, &mut messages);
                report.valid_streams += 1;
            }
            2..=7 => {
                let mut unused = Vec::new();
                valid_stream(&mut rng, &mut stream, &mut unused);
                mutate(&mut rng, &mut stream, &mut scratch);
                report.mutated_streams += 1;
            }
            _ => {
                random_stream(&mut rng, &mut stream);
                report.random_streams += 1;
            }
        }
        decoded.clear();
        let fed = catch_unwind(AssertUnwindSafe(|| {
            decoder.feed(&stream, |r| decoded.push(r));
        }));
        if fed.is_err() {
            report.panics += 1;
            add_stats(&mut stats_before_reset, &decoder.stats());
            decoder = Decoder::new();
        }
        if !messages.is_empty() {
            // The leading 0x00 may flush one frame the previous stream left
            // unterminated; after it come exactly the messages, in order.
            let exact = match decoded.len().checked_sub(messages.len()) {
                Some(flushed @ (0 | 1)) => decoded[flushed..]
                    .iter()
                    .zip(&messages)
                    .all(|(r, m)| r.as_ref() == Ok(m)),
                _ => false,
            };
            if !exact {
                report.oracle_failures += 1;
            }
        }
        report.streams += 1;
        report.bytes += stream.len() as u64;
        if (i + 1) % 1_000_000 == 0 {
            progress(i + 1);
        }
    }
    report.seconds = start.elapsed().as_secs_f64();
    add_stats(&mut stats_before_reset, &decoder.stats());
    report.stats = stats_before_reset;
    report
}

fn add_stats(total: &mut DecodeStats, s: &DecodeStats) {
    total.bytes += s.bytes;
    total.delimiters += s.delimiters;
    total.empty += s.empty;
    total.accepted += s.accepted;
    total.overlong += s.overlong;
    total.cobs += s.cobs;
    total.length += s.length;
    total.crc += s.crc;
    total.version += s.version;
    total.unknown_type += s.unknown_type;
    total.field += s.field;
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_short_run_finds_no_panic_and_checks_its_valid_streams() {
        let r = run(20_000, 7, |_| {});
        assert_eq!(r.panics, 0);
        assert_eq!(r.oracle_failures, 0);
        assert!(r.valid_streams > 1_000 && r.mutated_streams > 5_000);
        assert!(r.stats.accepted > 0 && r.stats.crc > 0 && r.stats.cobs > 0);
    }

    #[test]
    fn the_generator_is_uniform_enough() {
        let mut rng = Rng::new(1);
        let mut counts = [0u32; 10];
        for _ in 0..100_000 {
            counts[rng.usize_below(10)] += 1;
        }
        assert!(
            counts.iter().all(|&c| (9_000..11_000).contains(&c)),
            "{counts:?}"
        );
    }
}
