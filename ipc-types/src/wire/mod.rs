//! The serial wire codec between the Arduino Mega firmware and `hapticd`.
//!
//! The firmware sends one RANGE frame per firing group and answers host commands;
//! the host sends commands. This module turns those messages into bytes
//! ([`encode_message`], [`encode_range_frame`]) and a byte stream back into
//! messages ([`Decoder`]). It does no I/O and never allocates.
//!
//! This is the one description of the protocol; `firmware/` points here.
//!
//! # Frame
//!
//! ```text
//!  One frame on the wire:
//!
//!    +------------------------------------------------+------+
//!    | COBS(payload): 7..=41 bytes, none of them 0x00 | 0x00 |  <- DELIMITER
//!    +------------------------------------------------+------+
//!
//!  The payload before COBS, n = 6..=40 bytes, multi-byte fields little-endian
//!  (numbers above a box are its byte offsets, inclusive):
//!
//!     0        1        2..3     4..n-3            n-2..n-1
//!    +--------+--------+--------+-----------------+---------+
//!    |version |  type  |  seq   | body (per type) |  crc16  |
//!    | u8 = 1 |   u8   |  u16   |                 |   u16   |
//!    +--------+--------+--------+-----------------+---------+
//!    |<---- CRC-16/XMODEM over bytes 0..n-3 ----->|
//!
//!  The body of RANGE (type 0x01, firmware -> host), k = number of bits in present,
//!  so n = 16 + 2k:
//!
//!     4..7       8       9        10..11    12..13    14..15           12+2k..13+2k
//!    +----------+-------+--------+---------+---------+----------+-----+----------+
//!    | stamp_us | group | groups | present |  valid  | width_us | ... | width_us |
//!    |   u32    |   u8  |   u8   |   u16   |   u16   |   u16    |     |   u16    |
//!    +----------+-------+--------+---------+---------+----------+-----+----------+
//!                                                     lowest present   highest present
//!                                                     sensor id        sensor id
//! ```
//!
//! The other bodies (offsets from the start of the payload):
//!
//! | type | name | direction | body | payload bytes |
//! |---|---|---|---|---|
//! | `0x01` | RANGE | firmware → host | as drawn above | 16 + 2k |
//! | `0x02` | PONG | firmware → host | 4 `ack_seq` u16, 6 `stamp_us` u32, 10 firmware major u8, 11 minor u8, 12 patch u8, 13 `groups` u8, 14 `running` u8 | 17 |
//! | `0x03` | ACK | firmware → host | 4 `ack_seq` u16, 6 `command` u8 (the type byte acknowledged), 7 `result` u8 | 10 |
//! | `0x04` | STATUS | firmware → host | 4 `ack_seq` u16, 6 `stamp_us` u32, 10 `groups` u8, 11 `running` u8, 12 `tx_dropped` u32, 16 `rx_overflows` u32, 20 `rx_rejects` u32, 24 `cycle_overruns` u32 | 30 |
//! | `0x81` | SET_GROUPS | host → firmware | 4 `groups` u8 | 7 |
//! | `0x82` | START | host → firmware | none | 6 |
//! | `0x83` | STOP | host → firmware | none | 6 |
//! | `0x84` | PING | host → firmware | none | 6 |
//! | `0x85` | GET_STATUS | host → firmware | none | 6 |
//!
//! # Fields
//!
//! - `version` is [`PROTOCOL_VERSION`]. Byte 0 and the trailing CRC-16/XMODEM are
//!   frozen across all versions, so a peer speaking another version is counted as a
//!   version reject, not as CRC noise.
//! - `type`: the high bit gives the direction (0 firmware → host, 1 host → firmware).
//!   See [`MessageType`].
//! - `seq` counts the messages sent in one direction, +1 per message, wrapping. The
//!   host counts `seq.wrapping_sub(last).wrapping_sub(1)` frames lost between two it
//!   received. It is a u16 because every byte costs 86.8 µs of latency at 115200
//!   8N1, and a u16 is enough: the firmware sends about 20 frames a second (one
//!   per 49 ms sensor cycle), so it wraps after about 53 minutes, and a gap that
//!   long means the link was lost and reopened.
//! - `stamp_us` is the firmware's `micros()` (4 µs resolution on a 16 MHz AVR); it
//!   wraps every 2³² µs ≈ 71.6 min. In RANGE it is the instant the group was
//!   triggered; in PONG and STATUS, the instant the reply was built.
//! - `group` is the 0-based index of the firing group, below `groups`, the current
//!   group count (1, 2, 3, 4, 6 or 12, see [`GroupCount`]).
//! - `present`: bit *i* set means sensor *i* + 1 is in this frame; bits 12–15 are 0.
//!   `valid`: bit *i* set means sensor *i* + 1 gave a usable pulse; `valid` ⊆
//!   `present`. The payload length must equal 16 + 2k exactly.
//! - `width_us` is the raw high time of a sensor's pulse in µs, one per present
//!   sensor in increasing sensor id. For an invalid sensor it is whatever the
//!   firmware measured (0 if no pulse came) and must not be used. [`pulse`] turns
//!   widths into metres.
//! - `crc16` is CRC-16/XMODEM (poly 0x1021, init 0x0000, no reflection, no final
//!   XOR; check value 0x31C3), stored little-endian. On the AVR it is avr-libc's
//!   `_crc_xmodem_update()` from `<util/crc16.h>`, started at 0. Its blind spot,
//!   leading zero bytes, cannot hide here: byte 0 is the non-zero version.
//!
//! # Commands and replies
//!
//! Every host command that arrives intact gets exactly one reply, whose `ack_seq` is
//! the command's `seq`: PING → PONG, GET_STATUS → STATUS, SET_GROUPS, START and STOP
//! → ACK. A command of a type the firmware does not know gets an ACK with
//! [`AckResult::UnknownCommand`]; SET_GROUPS with an unsupported count gets
//! [`AckResult::BadArgument`]. A command frame that fails COBS, CRC, version or length
//! gets no reply, since its `seq` cannot be trusted; the firmware counts it in
//! `rx_rejects` and the host retries after a timeout. START and STOP are idempotent.
//! A new group count applies from the next group cycle, and later RANGE frames carry
//! it. The host does not rely on the power-up state: on connecting it sends
//! SET_GROUPS and START.
//!
//! # Decoding
//!
//! [`Decoder`] checks, in this order: the frame fits in [`MAX_ENCODED_LEN`]
//! (overlong), the COBS encoding (COBS), the payload holds at least a header and a
//! CRC (length), the CRC, the version, the type, then the exact length for that
//! type (length) and the field values (field). The first failure rejects the frame,
//! and [`DecodeStats`] counts it under that kind. Line noise and truncation show up
//! as COBS and CRC rejects; a version, type, length or field reject has passed the
//! CRC, so it means the peer lays frames out differently.
//!
//! ```
//! use ipc_types::wire::{
//!     Decoder, GroupCount, MAX_FRAME_LEN, Message, RangeFrame, encode_range_frame,
//! };
//!
//! let mut frame = RangeFrame::new(7, 1_000, 0, GroupCount::Two);
//! frame.set_reading(1, 14_700, true)?; // sensor 1 saw something 100 in away
//! let mut buf = [0u8; MAX_FRAME_LEN];
//! let n = encode_range_frame(&frame, &mut buf)?;
//!
//! let mut decoder = Decoder::new();
//! let mut got = None;
//! decoder.feed(&buf[..n], |result| got = Some(result));
//! assert_eq!(got, Some(Ok(Message::Range(frame))));
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod decode;
mod encode;
mod message;
pub mod pulse;

pub use decode::{DecodeError, DecodeStats, Decoder};
pub use encode::{EncodeError, encode_message, encode_range_frame};
pub use message::{
    Ack, AckResult, Command, CommandKind, FieldError, FirmwareVersion, GroupCount, Message,
    MessageType, Pong, RangeFrame, Status, sensor_bit,
};

/// The protocol version in byte 0 of every payload. Bump it on any layout change.
pub const PROTOCOL_VERSION: u8 = 1;

/// The byte that ends every frame. COBS guarantees it appears nowhere else.
pub const DELIMITER: u8 = 0x00;

/// Bytes of the common header: version, type, seq.
pub const HEADER_LEN: usize = 4;

/// Bytes of the trailing CRC-16.
pub const CRC_LEN: usize = 2;

/// The shortest payload: a header and a CRC with an empty body (START, STOP, PING,
/// GET_STATUS).
pub const MIN_PAYLOAD_LEN: usize = HEADER_LEN + CRC_LEN;

/// The longest payload: a RANGE frame carrying all 12 sensors.
pub const MAX_PAYLOAD_LEN: usize = HEADER_LEN + 10 + 2 * SENSOR_COUNT + CRC_LEN;

/// The longest COBS encoding of a payload, without the delimiter. Below 254 bytes
/// COBS adds exactly one byte.
pub const MAX_ENCODED_LEN: usize = MAX_PAYLOAD_LEN + 1;

/// The longest frame on the wire, delimiter included: the size of an encode buffer
/// that fits any message.
pub const MAX_FRAME_LEN: usize = MAX_ENCODED_LEN + 1;

/// The number of sensors in the ring; ids run 1 to 12.
pub const SENSOR_COUNT: usize = 12;

/// The sensor mask with every sensor set (bits 0–11).
pub const SENSOR_MASK_ALL: u16 = (1 << SENSOR_COUNT) - 1;

/// The default link speed, 8N1.
pub const DEFAULT_BAUD_RATE: u32 = 115_200;

const _: () = assert!(MAX_PAYLOAD_LEN == 40);
const _: () = assert!(MAX_ENCODED_LEN == cobs::max_encoding_length(MAX_PAYLOAD_LEN));

static CRC16_XMODEM: crc::Crc<u16> = crc::Crc::<u16>::new(&crc::CRC_16_XMODEM);

/// CRC-16/XMODEM of `bytes`, as the trailer of every payload carries it.
///
/// Equal to folding avr-libc's `_crc_xmodem_update()` over `bytes` from 0.
pub fn crc16_xmodem(bytes: &[u8]) -> u16 {
    CRC16_XMODEM.checksum(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_is_xmodem() {
        assert_eq!(crc16_xmodem(b"123456789"), 0x31C3);
        assert_eq!(crc16_xmodem(&[]), 0x0000);
    }

    /// The bitwise update of avr-libc's documentation, so the firmware's function
    /// and this crate's table agree.
    #[test]
    fn crc_matches_avr_libc_update() {
        fn crc_xmodem_update(mut crc: u16, data: u8) -> u16 {
            crc ^= u16::from(data) << 8;
            for _ in 0..8 {
                crc = if crc & 0x8000 != 0 {
                    (crc << 1) ^ 0x1021
                } else {
                    crc << 1
                };
            }
            crc
        }
        let data: Vec<u8> = (0..=255u8).chain([0, 0, 1, 0xFF]).collect();
        let folded = data.iter().fold(0, |crc, &b| crc_xmodem_update(crc, b));
        assert_eq!(crc16_xmodem(&data), folded);
    }
}
