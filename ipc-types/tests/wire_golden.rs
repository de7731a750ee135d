//! Golden wire bytes, pinned here and in `tests/golden/*.hex`, which the firmware's
//! host tests read too, so neither side can drift.
//!
//! A failing test means a protocol migration is genuinely required: bump
//! `PROTOCOL_VERSION`, update the firmware, then the bytes here and in the files.

use ipc_types::wire::{
    Ack, AckResult, Command, CommandKind, Decoder, FirmwareVersion, GroupCount, MAX_FRAME_LEN,
    Message, MessageType, Pong, RangeFrame, Status, encode_message, encode_range_frame,
};

/// The RANGE frame of `golden/range_frame.hex`.
#[rustfmt::skip]
const RANGE_FRAME: &[u8] = &[
    0x17,                   // COBS: 22 bytes, then a zero
    0x01,                   // version 1
    0x01,                   // type RANGE
    0x34, 0x12,             // seq 0x1234
    0xef, 0xcd, 0xab, 0x89, // stamp_us 0x89abcdef
    0x01,                   // group 1
    0x02,                   // of 2 groups
    0xaa, 0x0a,             // present: sensors 2, 4, 6, 8, 10, 12
    0xaa, 0x08,             // valid: all but sensor 10
    0x72, 0x03,             // sensor 2: 882 us (6 in)
    0xbe, 0x05,             // sensor 4: 1470 us (10 in)
    0x6c, 0x39,             // sensor 6: 14700 us (100 in)
    0xda, 0x91,             // sensor 8: 37338 us (254 in)
    0x01,                   // sensor 10: 0 us, invalid (low byte 0; COBS: no bytes, then a zero)
    0x05,                   //            (high byte 0; COBS: 4 bytes, then the end)
    0x7c, 0x0b,             // sensor 12: 2940 us (20 in)
    0x35, 0xaf,             // CRC-16/XMODEM 0xaf35
    0x00,                   // delimiter
];

fn golden_range_frame() -> RangeFrame {
    let mut frame = RangeFrame::new(0x1234, 0x89AB_CDEF, 1, GroupCount::Two);
    for (sensor, width_us, valid) in [
        (2, 882, true),
        (4, 1470, true),
        (6, 14_700, true),
        (8, 37_338, true),
        (10, 0, false),
        (12, 2940, true),
    ] {
        frame.set_reading(sensor, width_us, valid).unwrap();
    }
    frame
}

/// Every message's golden frame: file name, message, bytes.
fn goldens() -> Vec<(&'static str, Message, &'static [u8], &'static str)> {
    vec![
        (
            "range_frame.hex",
            golden_range_frame().into(),
            RANGE_FRAME,
            include_str!("golden/range_frame.hex"),
        ),
        (
            "pong.hex",
            Pong {
                seq: 0x1235,
                ack_seq: 0x0042,
                stamp_us: 0x0102_0304,
                firmware: FirmwareVersion {
                    major: 1,
                    minor: 2,
                    patch: 3,
                },
                group_count: GroupCount::Two,
                running: true,
            }
            .into(),
            &[
                0x06, 0x01, 0x02, 0x35, 0x12, 0x42, 0x0c, 0x04, 0x03, 0x02, 0x01, 0x01, 0x02, 0x03,
                0x02, 0x01, 0x03, 0xef, 0x00,
            ],
            include_str!("golden/pong.hex"),
        ),
        (
            "ack.hex",
            Ack {
                seq: 0x1236,
                ack_seq: 0x0043,
                command: MessageType::SetGroups as u8,
                result: AckResult::BadArgument,
            }
            .into(),
            &[
                0x06, 0x01, 0x03, 0x36, 0x12, 0x43, 0x05, 0x81, 0x01, 0x2d, 0xb0, 0x00,
            ],
            include_str!("golden/ack.hex"),
        ),
        (
            "status.hex",
            Status {
                seq: 0x1237,
                ack_seq: 0x0044,
                stamp_us: 0xDEAD_BEEF,
                group_count: GroupCount::Twelve,
                running: false,
                tx_dropped: 1,
                rx_overflows: 0x100,
                rx_rejects: 0x1_0000,
                cycle_overruns: 0x100_0000,
            }
            .into(),
            &[
                0x06, 0x01, 0x04, 0x37, 0x12, 0x44, 0x06, 0xef, 0xbe, 0xad, 0xde, 0x0c, 0x02, 0x01,
                0x01, 0x01, 0x01, 0x02, 0x01, 0x01, 0x01, 0x01, 0x02, 0x01, 0x01, 0x01, 0x01, 0x04,
                0x01, 0x78, 0xcd, 0x00,
            ],
            include_str!("golden/status.hex"),
        ),
        (
            "set_groups.hex",
            command(0x0042, CommandKind::SetGroups(GroupCount::Three)),
            &[0x04, 0x01, 0x81, 0x42, 0x04, 0x03, 0x73, 0x42, 0x00],
            include_str!("golden/set_groups.hex"),
        ),
        (
            "start.hex",
            command(0x0043, CommandKind::Start),
            &[0x04, 0x01, 0x82, 0x43, 0x03, 0x11, 0x7b, 0x00],
            include_str!("golden/start.hex"),
        ),
        (
            "stop.hex",
            command(0x0044, CommandKind::Stop),
            &[0x04, 0x01, 0x83, 0x44, 0x03, 0xb6, 0xd5, 0x00],
            include_str!("golden/stop.hex"),
        ),
        (
            "ping.hex",
            command(0x0045, CommandKind::Ping),
            &[0x04, 0x01, 0x84, 0x45, 0x03, 0x17, 0x63, 0x00],
            include_str!("golden/ping.hex"),
        ),
        (
            "get_status.hex",
            command(0x0046, CommandKind::GetStatus),
            &[0x04, 0x01, 0x85, 0x46, 0x03, 0x74, 0x01, 0x00],
            include_str!("golden/get_status.hex"),
        ),
    ]
}

fn command(seq: u16, kind: CommandKind) -> Message {
    Command { seq, kind }.into()
}

/// The bytes of a `.hex` file: `#` lines are comments, the rest hex pairs.
fn parse_hex_file(text: &str) -> Vec<u8> {
    text.lines()
        .map(str::trim)
        .filter(|line| !line.starts_with('#'))
        .flat_map(str::split_whitespace)
        .map(|pair| u8::from_str_radix(pair, 16).unwrap_or_else(|_| panic!("bad hex {pair:?}")))
        .collect()
}

fn decode_all(bytes: &[u8]) -> Vec<Message> {
    let mut decoder = Decoder::new();
    let mut out = Vec::new();
    decoder.feed(bytes, |result| {
        out.push(result.expect("golden frame decodes"))
    });
    assert_eq!(decoder.stats().accepted, out.len() as u64);
    assert_eq!(decoder.stats().rejected(), 0);
    out
}

#[test]
fn range_frame_golden_bytes() {
    // A failing test means a protocol migration is genuinely required.
    let frame = golden_range_frame();
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_range_frame(&frame, &mut buf).unwrap();
    assert_eq!(&buf[..n], RANGE_FRAME);
    assert_eq!(
        parse_hex_file(include_str!("golden/range_frame.hex")),
        RANGE_FRAME,
        "tests/golden/range_frame.hex differs from the bytes pinned here"
    );

    let [Message::Range(decoded)] = decode_all(RANGE_FRAME)[..] else {
        panic!("expected one RANGE frame");
    };
    assert_eq!(decoded.seq, 0x1234);
    assert_eq!(decoded.stamp_us, 0x89AB_CDEF);
    assert_eq!(decoded.group, 1);
    assert_eq!(decoded.group_count, GroupCount::Two);
    assert_eq!(decoded.present_mask, 0x0AAA);
    assert_eq!(decoded.valid_mask, 0x08AA);
    assert_eq!(
        decoded.widths_us,
        [0, 882, 0, 1470, 0, 14_700, 0, 37_338, 0, 0, 0, 2940]
    );
    assert_eq!(decoded.valid_width_us(8), Some(37_338));
    assert_eq!(decoded.valid_width_us(10), None);
    assert_eq!(decoded, frame);
}

#[test]
fn every_message_golden_bytes() {
    // A failing test means a protocol migration is genuinely required.
    let mut buf = [0u8; MAX_FRAME_LEN];
    for (file, message, bytes, text) in goldens() {
        let n = encode_message(&message, &mut buf).unwrap();
        assert_eq!(&buf[..n], bytes, "encoding of {file}");
        assert_eq!(parse_hex_file(text), bytes, "tests/golden/{file} differs");
        assert_eq!(decode_all(bytes), [message], "decoding of {file}");
    }
}

#[test]
fn golden_files_are_all_checked() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/golden");
    let mut on_disk: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|entry| entry.unwrap().file_name().into_string().unwrap())
        .collect();
    on_disk.sort();
    let mut checked: Vec<String> = goldens().iter().map(|g| g.0.to_owned()).collect();
    checked.sort();
    assert_eq!(on_disk, checked);
}

#[test]
fn goldens_back_to_back_decode_as_one_stream() {
    let stream: Vec<u8> = goldens().iter().flat_map(|g| g.2.iter().copied()).collect();
    let expected: Vec<Message> = goldens().into_iter().map(|g| g.1).collect();
    assert_eq!(decode_all(&stream), expected);
}
