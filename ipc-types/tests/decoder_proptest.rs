//! Property tests of the streaming decoder against valid frames mixed with random
//! bytes, truncations, bit flips, overlong runs and empty frames.
//!
//! The invariant, for a stream cut into segments that each end with 0x00:
//! - nothing panics;
//! - every valid frame comes out exactly, whatever came before it;
//! - every segment yields one outcome (message or reject) per non-empty piece
//!   between its 0x00 bytes, and nothing for an empty piece;
//! - the counters agree with the outcomes: `delimiters` is the number of 0x00 bytes,
//!   `empty` the number of empty pieces, `accepted` the messages, each reject
//!   counter the rejects of its kind, and `delimiters == empty + accepted + rejected()`.
//!
//! Random bytes come from a small generator seeded by proptest, which keeps a case
//! cheap enough for 100,000 of them (about 3 s in the dev profile, opt-level 1).

use ipc_types::wire::{
    Ack, AckResult, Command, CommandKind, DecodeError, DecodeStats, Decoder, FirmwareVersion,
    GroupCount, MAX_ENCODED_LEN, MAX_FRAME_LEN, MAX_PAYLOAD_LEN, Message, Pong, RangeFrame,
    SENSOR_MASK_ALL, Status, encode_message,
};
use proptest::prelude::Rng as _;
use proptest::prelude::*;
use proptest::test_runner::{FileFailurePersistence, RngAlgorithm, TestRng};

/// `cases` cases; a failing case is saved in `tests/decoder_proptest.regressions`
/// and replayed first on the next run (the default location needs a `lib.rs`
/// beside the test, which integration tests lack).
fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        failure_persistence: Some(Box::new(FileFailurePersistence::WithSource("regressions"))),
        ..ProptestConfig::with_cases(cases)
    }
}

/// The bytes of a random segment from its seed, by proptest's own seeded ChaCha
/// generator: ipc-types is a leaf crate and does not reach the daemon's SplitMix64.
struct Rng(TestRng);

impl Rng {
    fn new(seed: u64) -> Self {
        let bytes: Vec<u8> = std::iter::repeat_n(seed.to_le_bytes(), 4)
            .flatten()
            .collect();
        Self(TestRng::from_seed(RngAlgorithm::ChaCha, &bytes))
    }

    fn next(&mut self) -> u64 {
        self.0.next_u64()
    }

    fn below(&mut self, n: usize) -> usize {
        self.0.random_range(0..n)
    }
}

fn group_count() -> impl Strategy<Value = GroupCount> {
    proptest::sample::select(GroupCount::ALL.to_vec())
}

fn range_frame() -> impl Strategy<Value = RangeFrame> {
    (
        any::<(u16, u32, u16, u16)>(),
        group_count(),
        any::<u8>(),
        any::<[u16; 12]>(),
    )
        .prop_map(|((seq, stamp_us, present, valid), groups, group, widths)| {
            let present_mask = present & SENSOR_MASK_ALL;
            let mut frame = RangeFrame::new(seq, stamp_us, group % groups.get(), groups);
            frame.present_mask = present_mask;
            frame.valid_mask = valid & present_mask;
            for (i, (slot, width)) in frame.widths_us.iter_mut().zip(widths).enumerate() {
                if present_mask & (1 << i) != 0 {
                    *slot = width;
                }
            }
            frame
        })
}

fn message() -> impl Strategy<Value = Message> {
    let ack_result = prop_oneof![
        Just(AckResult::Ok),
        Just(AckResult::BadArgument),
        Just(AckResult::UnknownCommand)
    ];
    let kind = prop_oneof![
        group_count().prop_map(CommandKind::SetGroups),
        Just(CommandKind::Start),
        Just(CommandKind::Stop),
        Just(CommandKind::Ping),
        Just(CommandKind::GetStatus),
    ];
    prop_oneof![
        // RANGE is what the link mostly carries.
        4 => range_frame().prop_map(Message::from),
        1 => (any::<(u16, u16, u32, [u8; 3], bool)>(), group_count()).prop_map(
            |((seq, ack_seq, stamp_us, [major, minor, patch], running), group_count)| {
                Pong {
                    seq,
                    ack_seq,
                    stamp_us,
                    firmware: FirmwareVersion { major, minor, patch },
                    group_count,
                    running,
                }
                .into()
            }
        ),
        1 => (any::<(u16, u16, u8)>(), ack_result).prop_map(|((seq, ack_seq, command), result)| {
            Ack { seq, ack_seq, command, result }.into()
        }),
        1 => (any::<(u16, u16, u32, bool, [u32; 4])>(), group_count()).prop_map(
            |((seq, ack_seq, stamp_us, running, [a, b, c, d]), group_count)| {
                Status {
                    seq,
                    ack_seq,
                    stamp_us,
                    group_count,
                    running,
                    tx_dropped: a,
                    rx_overflows: b,
                    rx_rejects: c,
                    cycle_overruns: d,
                }
                .into()
            }
        ),
        1 => (any::<u16>(), kind).prop_map(|(seq, kind)| Command { seq, kind }.into()),
    ]
}

/// One piece of the stream.
#[derive(Debug, Clone)]
enum Segment {
    /// An intact frame.
    Valid(Message),
    /// Random bytes, with 0x00 at about 1 in `zero_every` (never for 0).
    Random {
        seed: u64,
        len: usize,
        zero_every: usize,
    },
    /// A frame cut short (at `keep` modulo its length, so at least its last COBS
    /// byte and its delimiter are lost), then a 0x00.
    Truncated { message: Message, keep: usize },
    /// A frame with 1 to 3 distinct bits flipped anywhere, delimiter included.
    Flipped { message: Message, seed: u64 },
    /// A frame with bytes inserted or removed inside it.
    Spliced { message: Message, seed: u64 },
    /// A run of non-zero bytes longer than any frame.
    Overlong { seed: u64, len: usize },
    /// Several 0x00 in a row.
    Zeros(usize),
}

fn segment() -> impl Strategy<Value = Segment> {
    prop_oneof![
        6 => message().prop_map(Segment::Valid),
        2 => (any::<u64>(), 0..=120usize, prop_oneof![Just(0usize), Just(2), Just(16), Just(256)])
            .prop_map(|(seed, len, zero_every)| Segment::Random { seed, len, zero_every }),
        2 => (message(), 0..MAX_FRAME_LEN).prop_map(|(message, keep)| Segment::Truncated { message, keep }),
        2 => (message(), any::<u64>()).prop_map(|(message, seed)| Segment::Flipped { message, seed }),
        1 => (message(), any::<u64>()).prop_map(|(message, seed)| Segment::Spliced { message, seed }),
        1 => (any::<u64>(), MAX_ENCODED_LEN + 1..=3 * MAX_FRAME_LEN)
            .prop_map(|(seed, len)| Segment::Overlong { seed, len }),
        1 => (1..=3usize).prop_map(Segment::Zeros),
    ]
}

fn encode(message: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_message(message, &mut buf).expect("generated messages are valid");
    buf[..n].to_vec()
}

impl Segment {
    /// The segment's bytes; every segment ends with 0x00.
    fn bytes(&self) -> Vec<u8> {
        let mut out = match self {
            Segment::Valid(message) => return encode(message),
            Segment::Random {
                seed,
                len,
                zero_every,
            } => {
                let mut rng = Rng::new(*seed);
                (0..*len)
                    .map(|_| {
                        let byte = rng.next() as u8;
                        if *zero_every != 0 && rng.below(*zero_every) == 0 {
                            0
                        } else {
                            byte
                        }
                    })
                    .collect()
            }
            Segment::Truncated { message, keep } => {
                let mut frame = encode(message);
                frame.truncate(*keep % (frame.len() - 1));
                frame
            }
            Segment::Flipped { message, seed } => {
                let mut frame = encode(message);
                let mut rng = Rng::new(*seed);
                let mut bits: Vec<usize> = (0..=rng.below(3))
                    .map(|_| rng.below(8 * frame.len()))
                    .collect();
                bits.sort_unstable();
                bits.dedup();
                for bit in bits {
                    frame[bit / 8] ^= 1 << (bit % 8);
                }
                frame
            }
            Segment::Spliced { message, seed } => {
                let mut frame = encode(message);
                let mut rng = Rng::new(*seed);
                let at = rng.below(frame.len() - 1);
                if rng.below(2) == 0 {
                    frame.insert(at, rng.next() as u8 | 1);
                } else {
                    frame.remove(at);
                }
                frame
            }
            Segment::Overlong { seed, len } => {
                let mut rng = Rng::new(*seed);
                (0..*len).map(|_| (rng.next() as u8).max(1)).collect()
            }
            Segment::Zeros(n) => vec![0; *n],
        };
        if out.last() != Some(&0) {
            out.push(0);
        }
        out
    }
}

/// Counts outcomes into the shape of [`DecodeStats`].
fn tally(stats: &mut DecodeStats, outcome: &Result<Message, DecodeError>) {
    match outcome {
        Ok(_) => stats.accepted += 1,
        Err(DecodeError::Overlong) => stats.overlong += 1,
        Err(DecodeError::Cobs) => stats.cobs += 1,
        Err(DecodeError::Length { .. }) => stats.length += 1,
        Err(DecodeError::Crc { .. }) => stats.crc += 1,
        Err(DecodeError::Version { .. }) => stats.version += 1,
        Err(DecodeError::UnknownType { .. }) => stats.unknown_type += 1,
        Err(DecodeError::Field(_)) => stats.field += 1,
    }
}

proptest! {
    #![proptest_config(config(100_000))]

    #[test]
    fn decoder_recovers_every_valid_frame(
        segments in proptest::collection::vec(segment(), 1..=8),
        chunk_seed in any::<u64>(),
    ) {
        let pieces: Vec<Vec<u8>> = segments.iter().map(Segment::bytes).collect();
        let stream: Vec<u8> = pieces.concat();

        // Feed the stream in chunks of random sizes, as reads from a port come.
        let mut decoder = Decoder::new();
        let mut outcomes = Vec::new();
        let mut rng = Rng::new(chunk_seed);
        let mut rest = &stream[..];
        while !rest.is_empty() {
            let (chunk, tail) = rest.split_at((1 + rng.below(2 * MAX_FRAME_LEN)).min(rest.len()));
            decoder.feed(chunk, |outcome| outcomes.push(outcome));
            rest = tail;
        }

        // Walk the segments, taking each one's outcomes in turn.
        let mut expected = DecodeStats { bytes: stream.len() as u64, ..DecodeStats::default() };
        let mut next = outcomes.iter();
        for (segment, bytes) in segments.iter().zip(&pieces) {
            for frame in bytes.split(|&b| b == 0).take(bytes.iter().filter(|&&b| b == 0).count()) {
                expected.delimiters += 1;
                if frame.is_empty() {
                    expected.empty += 1;
                    continue;
                }
                let outcome = next.next();
                prop_assert!(outcome.is_some(), "too few outcomes at {segment:?}");
                let outcome = outcome.unwrap();
                if let Segment::Valid(message) = segment {
                    prop_assert_eq!(outcome, &Ok(*message));
                }
                if let Segment::Overlong { .. } = segment {
                    prop_assert_eq!(outcome, &Err(DecodeError::Overlong));
                }
                // A truncated frame is a COBS prefix: it fails COBS or decodes to a
                // prefix of the payload, shorter than its header calls for, so it can
                // never pass. Bit flips, splices and random bytes can, if their CRC
                // matches by a chance near 2^-16; those are only counted.
                if let Segment::Truncated { .. } = segment {
                    prop_assert!(outcome.is_err(), "truncated frame accepted: {:?}", outcome);
                }
                tally(&mut expected, outcome);
            }
        }
        prop_assert!(next.next().is_none(), "more outcomes than frames");

        let stats = decoder.stats();
        prop_assert_eq!(stats, expected);
        prop_assert_eq!(stats.delimiters, stats.empty + stats.accepted + stats.rejected());
        prop_assert_eq!(stats.delimiters, stream.iter().filter(|&&b| b == 0).count() as u64);
        prop_assert!(!decoder.is_mid_frame());
    }
}

proptest! {
    #![proptest_config(config(20_000))]

    /// CRC-16/XMODEM's generator has the factor (x + 1) and the payload is far below
    /// 32767 bits, so any 1, 2 or 3 flipped payload bits are detected.
    #[test]
    fn up_to_three_payload_bit_flips_are_crc_rejects(
        message in message(),
        bits in proptest::collection::vec(any::<proptest::sample::Index>(), 1..=3),
    ) {
        let frame = encode(&message);
        let mut payload = [0u8; MAX_PAYLOAD_LEN];
        let n = cobs::decode(&frame[..frame.len() - 1], &mut payload).unwrap().frame_size();
        let payload = &mut payload[..n];
        // 1 to 3 distinct bit positions within this payload.
        let mut bits: Vec<usize> = bits.iter().map(|i| i.index(8 * n)).collect();
        bits.sort_unstable();
        bits.dedup();
        for bit in bits {
            payload[bit / 8] ^= 1 << (bit % 8);
        }
        let mut corrupt = vec![0u8; MAX_FRAME_LEN];
        let len = cobs::encode(payload, &mut corrupt);
        corrupt.truncate(len);
        corrupt.push(0);

        let mut decoder = Decoder::new();
        let mut outcomes = Vec::new();
        decoder.feed(&corrupt, |outcome| outcomes.push(outcome));
        prop_assert_eq!(outcomes.len(), 1);
        prop_assert!(matches!(outcomes[0], Err(DecodeError::Crc { .. })), "{:?}", outcomes[0]);
    }

    /// Arbitrary bytes, shrinkable: no panic, and the counters add up.
    #[test]
    fn arbitrary_bytes_keep_the_counters_consistent(
        bytes in proptest::collection::vec(any::<u8>(), 0..400),
    ) {
        let mut decoder = Decoder::new();
        let mut seen = DecodeStats::default();
        decoder.feed(&bytes, |outcome| tally(&mut seen, &outcome));
        let stats = decoder.stats();
        prop_assert_eq!(stats.delimiters, stats.empty + stats.accepted + stats.rejected());
        prop_assert_eq!(stats.accepted, seen.accepted);
        prop_assert_eq!(stats.rejected(), seen.rejected());
        prop_assert_eq!(stats.bytes, bytes.len() as u64);
    }
}
