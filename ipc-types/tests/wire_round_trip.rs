//! Every message type through the encoder and the decoder, the encoder's errors, and
//! each kind of reject the decoder counts.

use ipc_types::wire::{
    Ack, AckResult, Command, CommandKind, DecodeError, DecodeStats, Decoder, EncodeError,
    FieldError, FirmwareVersion, GroupCount, MAX_ENCODED_LEN, MAX_FRAME_LEN, MIN_PAYLOAD_LEN,
    Message, MessageType, PROTOCOL_VERSION, Pong, RangeFrame, SENSOR_COUNT, SENSOR_MASK_ALL,
    Status, crc16_xmodem, encode_message, encode_range_frame,
};

fn encode(message: &Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_message(message, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn decode(bytes: &[u8]) -> (Vec<Result<Message, DecodeError>>, DecodeStats) {
    let mut decoder = Decoder::new();
    let mut out = Vec::new();
    decoder.feed(bytes, |r| out.push(r));
    let stats = decoder.stats();
    assert_eq!(
        stats.delimiters,
        stats.empty + stats.accepted + stats.rejected()
    );
    (out, stats)
}

/// A frame around a hand-made payload (header and body, no CRC): the CRC is added,
/// so the frame passes the CRC check and reaches the later ones.
fn frame_with_crc(payload: &[u8]) -> Vec<u8> {
    let mut p = payload.to_vec();
    p.extend_from_slice(&crc16_xmodem(payload).to_le_bytes());
    cobs_frame(&p)
}

/// COBS bytes plus the delimiter around any payload.
fn cobs_frame(payload: &[u8]) -> Vec<u8> {
    let mut out = vec![0u8; cobs::max_encoding_length(payload.len()) + 1];
    let n = cobs::encode(payload, &mut out);
    out.truncate(n);
    out.push(0);
    out
}

fn range(present: &[u8], invalid: &[u8], group: u8, groups: GroupCount) -> RangeFrame {
    let mut f = RangeFrame::new(0xBEEF, 0xFFFF_FFFF, group, groups);
    for &s in present {
        f.set_reading(s, 100 * u16::from(s), !invalid.contains(&s))
            .unwrap();
    }
    f
}

fn all_messages() -> Vec<Message> {
    let mut v: Vec<Message> = vec![
        range(&[], &[], 0, GroupCount::One).into(),
        range(&(1..=12).collect::<Vec<_>>(), &[3, 12], 0, GroupCount::One).into(),
        Pong {
            seq: 0,
            ack_seq: 0xFFFF,
            stamp_us: 0,
            firmware: FirmwareVersion {
                major: 255,
                minor: 0,
                patch: 9,
            },
            group_count: GroupCount::Six,
            running: false,
        }
        .into(),
        Status {
            seq: 0xFFFF,
            ack_seq: 0,
            stamp_us: u32::MAX,
            group_count: GroupCount::One,
            running: true,
            tx_dropped: u32::MAX,
            rx_overflows: 0,
            rx_rejects: 7,
            cycle_overruns: 0x8000_0000,
        }
        .into(),
    ];
    for groups in GroupCount::ALL {
        let n = groups.get();
        for group in 0..n {
            // The sensors of group g when sensor s fires in group (s - 1) mod n.
            let members: Vec<u8> = (1..=12u8).filter(|s| (s - 1) % n == group).collect();
            v.push(range(&members, &members[..1], group, groups).into());
        }
        v.push(
            Command {
                seq: u16::from(n),
                kind: CommandKind::SetGroups(groups),
            }
            .into(),
        );
    }
    for result in [
        AckResult::Ok,
        AckResult::BadArgument,
        AckResult::UnknownCommand,
    ] {
        v.push(
            Ack {
                seq: 1,
                ack_seq: 2,
                command: 0xFE,
                result,
            }
            .into(),
        );
    }
    for kind in [
        CommandKind::Start,
        CommandKind::Stop,
        CommandKind::Ping,
        CommandKind::GetStatus,
    ] {
        v.push(Command { seq: 0x8001, kind }.into());
    }
    v
}

#[test]
fn every_message_round_trips() {
    let messages = all_messages();
    let mut seen = Vec::new();
    for message in &messages {
        let bytes = encode(message);
        assert_eq!(bytes.last(), Some(&0));
        assert!(!bytes[..bytes.len() - 1].contains(&0), "{message:?}");
        assert!(bytes.len() <= MAX_FRAME_LEN);
        let (out, stats) = decode(&bytes);
        assert_eq!(out, [Ok(*message)]);
        assert_eq!(stats.accepted, 1);
        seen.push(message.message_type());
    }
    // Every type is covered.
    for ty in 0..=255u8 {
        if let Some(ty) = MessageType::from_u8(ty) {
            assert!(seen.contains(&ty), "{ty:?} not round-tripped");
        }
    }
    // And all of them back to back, as one stream.
    let stream: Vec<u8> = messages.iter().flat_map(encode).collect();
    let (out, _) = decode(&stream);
    assert_eq!(out, messages.into_iter().map(Ok).collect::<Vec<_>>());
}

#[test]
fn encode_range_frame_matches_encode_message() {
    let f = range(&[1, 5, 9], &[], 0, GroupCount::Four);
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_range_frame(&f, &mut buf).unwrap();
    assert_eq!(&buf[..n], encode(&f.into()));
}

#[test]
fn a_full_ring_is_the_longest_frame() {
    let f = range(&(1..=12).collect::<Vec<_>>(), &[], 0, GroupCount::One);
    assert_eq!(f.present_mask, SENSOR_MASK_ALL);
    assert_eq!(encode(&f.into()).len(), MAX_FRAME_LEN);
}

#[test]
fn widths_of_absent_sensors_are_not_sent() {
    let mut f = range(&[2], &[], 0, GroupCount::Six);
    f.widths_us[0] = 1234; // sensor 1 is not present
    let (out, _) = decode(&encode(&f.into()));
    f.widths_us[0] = 0;
    assert_eq!(out, [Ok(f.into())]);
}

#[test]
fn encode_needs_a_big_enough_buffer() {
    for message in all_messages() {
        let needed = encode(&message).len();
        let mut buf = vec![0xAA; needed];
        assert_eq!(encode_message(&message, &mut buf), Ok(needed));
        for short in 0..needed {
            assert_eq!(
                encode_message(&message, &mut buf[..short]),
                Err(EncodeError::BufferTooSmall { needed, got: short })
            );
        }
    }
}

#[test]
fn encode_rejects_what_the_wire_cannot_carry() {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let mut f = RangeFrame::new(0, 0, 2, GroupCount::Two);
    assert_eq!(
        encode_range_frame(&f, &mut buf),
        Err(EncodeError::Field(FieldError::GroupIndex {
            group: 2,
            count: 2
        }))
    );
    f.group = 1;
    f.present_mask = 0x2000;
    assert_eq!(
        encode_range_frame(&f, &mut buf),
        Err(EncodeError::Field(FieldError::SensorMask(0x2000)))
    );
    f.present_mask = 0x0002;
    f.valid_mask = 0x0001;
    assert_eq!(
        encode_range_frame(&f, &mut buf),
        Err(EncodeError::Field(FieldError::ValidNotPresent {
            present: 2,
            valid: 1
        }))
    );
}

#[test]
fn empty_frames_are_ignored() {
    let ping = encode(
        &Command {
            seq: 1,
            kind: CommandKind::Ping,
        }
        .into(),
    );
    let mut bytes = vec![0, 0, 0];
    bytes.extend(&ping);
    bytes.extend([0, 0]);
    let (out, stats) = decode(&bytes);
    assert_eq!(out.len(), 1);
    assert!(out[0].is_ok());
    assert_eq!(stats.empty, 5);
    assert_eq!(stats.delimiters, 6);
    assert_eq!(stats.rejected(), 0);
    assert_eq!(stats.bytes, bytes.len() as u64);
}

#[test]
fn overlong_frame_is_dropped_and_the_next_one_recovered() {
    let ping = encode(
        &Command {
            seq: 1,
            kind: CommandKind::Ping,
        }
        .into(),
    );
    for garbage_len in [MAX_ENCODED_LEN + 1, MAX_ENCODED_LEN + 2, 1000] {
        let mut bytes = vec![0x01; garbage_len];
        bytes.push(0);
        bytes.extend(&ping);
        let (out, stats) = decode(&bytes);
        assert_eq!(out[0], Err(DecodeError::Overlong));
        assert!(out[1].is_ok());
        assert_eq!(out.len(), 2);
        assert_eq!(stats.overlong, 1);
        assert_eq!(stats.accepted, 1);
    }
    // Exactly MAX_ENCODED_LEN bytes is not overlong: it fails later, on its content.
    let mut bytes = vec![0x01; MAX_ENCODED_LEN];
    bytes.push(0);
    let (out, _) = decode(&bytes);
    assert_ne!(out, [Err(DecodeError::Overlong)]);
}

#[test]
fn frames_may_span_chunks() {
    let messages = all_messages();
    let stream: Vec<u8> = messages.iter().flat_map(encode).collect();
    for chunk in [1, 2, 3, 7, 64] {
        let mut decoder = Decoder::new();
        let mut out = Vec::new();
        for piece in stream.chunks(chunk) {
            decoder.feed(piece, |r| out.push(r.unwrap()));
        }
        assert_eq!(out, messages);
    }
}

#[test]
fn joining_mid_frame_costs_only_that_frame() {
    let ping = encode(
        &Command {
            seq: 1,
            kind: CommandKind::Ping,
        }
        .into(),
    );
    let range_bytes = encode(&range(&[1, 3], &[], 0, GroupCount::Six).into());
    for cut in 1..range_bytes.len() - 1 {
        let mut bytes = range_bytes[cut..].to_vec();
        bytes.extend(&ping);
        let (out, stats) = decode(&bytes);
        assert_eq!(out.len(), 2, "cut {cut}");
        assert!(out[0].is_err(), "cut {cut}: {:?}", out[0]);
        assert!(out[1].is_ok());
        assert_eq!(stats.rejected(), 1);
    }
}

#[test]
fn reset_forgets_a_partial_frame() {
    let ping = encode(
        &Command {
            seq: 1,
            kind: CommandKind::Ping,
        }
        .into(),
    );
    let mut decoder = Decoder::new();
    decoder.feed(&ping[..3], |_| panic!("no frame yet"));
    assert!(decoder.is_mid_frame());
    decoder.reset();
    assert!(!decoder.is_mid_frame());
    let mut out = Vec::new();
    decoder.feed(&ping, |r| out.push(r));
    assert_eq!(out.len(), 1);
    assert!(out[0].is_ok());
    let stats = decoder.stats();
    assert_eq!((stats.accepted, stats.rejected()), (1, 0));
}

/// One frame per reject kind, each with a good CRC where the kind comes after the
/// CRC check, so that exactly that check fails.
#[test]
fn each_reject_kind_is_counted() {
    let v = PROTOCOL_VERSION;
    let range_type = MessageType::Range as u8;
    let pong_type = MessageType::Pong as u8;
    let good = encode(
        &Command {
            seq: 9,
            kind: CommandKind::Stop,
        }
        .into(),
    );
    let mut flipped = good.clone();
    flipped[2] ^= 0x10; // the type byte: CRC catches it first
    let cases: Vec<(Vec<u8>, DecodeError)> = vec![
        // A code byte promising 4 more bytes where there is 1.
        (vec![0x05, 0x01, 0x00], DecodeError::Cobs),
        // A 5-byte payload: too short to hold a header and a CRC.
        (
            cobs_frame(&[v, 0x84, 0, 0, 0]),
            DecodeError::Length {
                found: 5,
                expected: MIN_PAYLOAD_LEN,
            },
        ),
        (
            flipped,
            DecodeError::Crc {
                received: u16::from_le_bytes([good[5], good[6]]),
                computed: crc16_xmodem(&[v, MessageType::Stop as u8 ^ 0x10, 9, 0]),
            },
        ),
        (
            frame_with_crc(&[2, 0x84, 0, 0]),
            DecodeError::Version { found: 2 },
        ),
        (
            frame_with_crc(&[v, 0x7F, 0, 0]),
            DecodeError::UnknownType { found: 0x7F },
        ),
        // PING with a body byte.
        (
            frame_with_crc(&[v, 0x84, 0, 0, 1]),
            DecodeError::Length {
                found: 7,
                expected: 6,
            },
        ),
        // RANGE saying 2 sensors and carrying 1.
        (
            frame_with_crc(&[v, range_type, 0, 0, 0, 0, 0, 0, 0, 2, 3, 0, 0, 0, 1, 0]),
            DecodeError::Length {
                found: 18,
                expected: 20,
            },
        ),
        // RANGE too short to hold its masks.
        (
            frame_with_crc(&[v, range_type, 0, 0, 0, 0, 0, 0, 0]),
            DecodeError::Length {
                found: 11,
                expected: 16,
            },
        ),
        // RANGE with a sensor 13.
        (
            frame_with_crc(&[v, range_type, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0x10, 0, 0]),
            DecodeError::Field(FieldError::SensorMask(0x1000)),
        ),
        // RANGE with 5 groups.
        (
            frame_with_crc(&[v, range_type, 0, 0, 0, 0, 0, 0, 0, 5, 0, 0, 0, 0]),
            DecodeError::Field(FieldError::GroupCount(5)),
        ),
        // RANGE group 2 of 2.
        (
            frame_with_crc(&[v, range_type, 0, 0, 0, 0, 0, 0, 2, 2, 0, 0, 0, 0]),
            DecodeError::Field(FieldError::GroupIndex { group: 2, count: 2 }),
        ),
        // RANGE with sensor 2 valid but only sensor 1 present.
        (
            frame_with_crc(&[v, range_type, 0, 0, 0, 0, 0, 0, 0, 1, 1, 0, 2, 0, 0, 0]),
            DecodeError::Field(FieldError::ValidNotPresent {
                present: 1,
                valid: 2,
            }),
        ),
        // PONG with running = 2.
        (
            frame_with_crc(&[v, pong_type, 0, 0, 0, 0, 0, 0, 0, 0, 1, 0, 0, 2, 2]),
            DecodeError::Field(FieldError::Flag(2)),
        ),
        // ACK with result 3.
        (
            frame_with_crc(&[v, MessageType::Ack as u8, 0, 0, 0, 0, 0x82, 3]),
            DecodeError::Field(FieldError::AckResult(3)),
        ),
        // SET_GROUPS 0.
        (
            frame_with_crc(&[v, MessageType::SetGroups as u8, 0, 0, 0]),
            DecodeError::Field(FieldError::GroupCount(0)),
        ),
    ];
    let mut stream = Vec::new();
    for (bytes, expected) in &cases {
        let mut with_good = bytes.clone();
        with_good.extend(&good);
        let (out, _) = decode(&with_good);
        assert_eq!(out.len(), 2, "{expected:?}");
        assert_eq!(out[0], Err(*expected));
        assert!(out[1].is_ok(), "the frame after {expected:?} is recovered");
        stream.extend(with_good);
    }
    stream.extend(vec![0x42; 3 * MAX_ENCODED_LEN]);
    stream.push(0);
    let (_, stats) = decode(&stream);
    assert_eq!(
        stats,
        DecodeStats {
            bytes: stream.len() as u64,
            delimiters: 2 * cases.len() as u64 + 1,
            empty: 0,
            accepted: cases.len() as u64,
            overlong: 1,
            cobs: 1,
            length: 4,
            crc: 1,
            version: 1,
            unknown_type: 1,
            field: 7,
        }
    );
    assert_eq!(stats.frames(), stats.accepted + stats.rejected());
}

#[test]
fn sensor_count_is_twelve() {
    assert_eq!(SENSOR_COUNT, 12);
    assert_eq!(SENSOR_MASK_ALL, 0x0FFF);
}
