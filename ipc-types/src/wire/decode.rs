//! Bytes to messages: a streaming decoder for the serial ingest thread, with a
//! counter for every kind of reject.

use super::message::{
    Ack, AckResult, Command, CommandKind, FieldError, FirmwareVersion, GroupCount, Message,
    MessageType, Pong, RangeFrame, Status,
};
use super::{
    CRC_LEN, DELIMITER, HEADER_LEN, MAX_ENCODED_LEN, MAX_FRAME_LEN, MIN_PAYLOAD_LEN,
    PROTOCOL_VERSION, SENSOR_MASK_ALL, crc16_xmodem,
};

/// Why a delimited frame was rejected. Each variant has its own counter in
/// [`DecodeStats`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum DecodeError {
    /// More than [`MAX_ENCODED_LEN`] bytes came before the delimiter.
    #[error("frame longer than {MAX_FRAME_LEN} bytes")]
    Overlong,
    /// The bytes are not a valid COBS encoding.
    #[error("invalid COBS encoding")]
    Cobs,
    /// The payload length is wrong for its type, or below [`MIN_PAYLOAD_LEN`].
    /// Lengths count the whole payload: header, body and CRC.
    #[error("payload is {found} bytes, expected {expected}")]
    Length {
        /// The decoded payload length.
        found: usize,
        /// The length its type (and present mask) calls for, or the minimum.
        expected: usize,
    },
    /// The CRC-16/XMODEM trailer does not match the payload.
    #[error("CRC mismatch: frame says {received:#06x}, payload gives {computed:#06x}")]
    Crc {
        /// The CRC in the frame.
        received: u16,
        /// The CRC of the payload as received.
        computed: u16,
    },
    /// A protocol version other than [`PROTOCOL_VERSION`], with a good CRC: the peer
    /// speaks another version.
    #[error("protocol version {found}, expected {PROTOCOL_VERSION}")]
    Version {
        /// The version byte received.
        found: u8,
    },
    /// A type byte this version does not define.
    #[error("unknown message type {found:#04x}")]
    UnknownType {
        /// The type byte received.
        found: u8,
    },
    /// A field value the protocol does not allow.
    #[error("invalid field: {0}")]
    Field(#[from] FieldError),
}

/// What a [`Decoder`] has seen since it was made.
///
/// Every delimiter ends exactly one of: an empty frame (ignored, not an error), an
/// accepted message, or a reject counted under one kind. So at any moment
/// `delimiters == empty + accepted + rejected()`. Bytes after the last delimiter
/// belong to a frame still pending and are in `bytes` only.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct DecodeStats {
    /// Bytes pushed, delimiters included.
    pub bytes: u64,
    /// 0x00 bytes seen.
    pub delimiters: u64,
    /// Delimiters with nothing before them (such as two 0x00 in a row); ignored.
    pub empty: u64,
    /// Frames decoded into a message.
    pub accepted: u64,
    /// Rejected as [`DecodeError::Overlong`].
    pub overlong: u64,
    /// Rejected as [`DecodeError::Cobs`].
    pub cobs: u64,
    /// Rejected as [`DecodeError::Length`].
    pub length: u64,
    /// Rejected as [`DecodeError::Crc`].
    pub crc: u64,
    /// Rejected as [`DecodeError::Version`].
    pub version: u64,
    /// Rejected as [`DecodeError::UnknownType`].
    pub unknown_type: u64,
    /// Rejected as [`DecodeError::Field`].
    pub field: u64,
}

impl DecodeStats {
    /// All rejects, of every kind.
    pub const fn rejected(&self) -> u64 {
        self.overlong
            + self.cobs
            + self.length
            + self.crc
            + self.version
            + self.unknown_type
            + self.field
    }

    /// Non-empty frames delimited: `accepted + rejected()`.
    pub const fn frames(&self) -> u64 {
        self.accepted + self.rejected()
    }

    fn record(&mut self, result: &Result<Message, DecodeError>) {
        let counter = match result {
            Ok(_) => &mut self.accepted,
            Err(DecodeError::Overlong) => &mut self.overlong,
            Err(DecodeError::Cobs) => &mut self.cobs,
            Err(DecodeError::Length { .. }) => &mut self.length,
            Err(DecodeError::Crc { .. }) => &mut self.crc,
            Err(DecodeError::Version { .. }) => &mut self.version,
            Err(DecodeError::UnknownType { .. }) => &mut self.unknown_type,
            Err(DecodeError::Field(_)) => &mut self.field,
        };
        *counter = counter.wrapping_add(1);
    }
}

/// A streaming frame decoder with a fixed buffer of [`MAX_ENCODED_LEN`] bytes.
///
/// Push bytes as they come, in chunks of any size; a message or a reject comes out
/// at each delimiter. It never panics and never allocates. A corrupt frame is
/// dropped and counted, and decoding starts afresh after the next 0x00, so the next
/// intact frame is always recovered. Bytes beyond [`MAX_ENCODED_LEN`] are discarded
/// up to the next 0x00, which then ends one [`DecodeError::Overlong`] reject.
///
/// The decoder takes both directions' messages; the daemon ignores commands, a
/// simulated firmware takes only those.
#[derive(Debug, Clone)]
pub struct Decoder {
    buf: [u8; MAX_ENCODED_LEN],
    len: usize,
    overlong: bool,
    stats: DecodeStats,
}

impl Default for Decoder {
    fn default() -> Self {
        Self::new()
    }
}

impl Decoder {
    /// A decoder waiting for the start of a frame, with zeroed counters.
    pub const fn new() -> Self {
        Self {
            buf: [0; MAX_ENCODED_LEN],
            len: 0,
            overlong: false,
            stats: DecodeStats {
                bytes: 0,
                delimiters: 0,
                empty: 0,
                accepted: 0,
                overlong: 0,
                cobs: 0,
                length: 0,
                crc: 0,
                version: 0,
                unknown_type: 0,
                field: 0,
            },
        }
    }

    /// Takes one byte. Returns `None` mid-frame and at an empty frame, and the
    /// message or the reject when `byte` is the delimiter that ends a frame.
    pub fn push(&mut self, byte: u8) -> Option<Result<Message, DecodeError>> {
        self.stats.bytes = self.stats.bytes.wrapping_add(1);
        if byte != DELIMITER {
            match self.buf.get_mut(self.len) {
                Some(slot) => {
                    *slot = byte;
                    self.len += 1;
                }
                None => self.overlong = true,
            }
            return None;
        }
        self.stats.delimiters = self.stats.delimiters.wrapping_add(1);
        let len = core::mem::take(&mut self.len);
        let overlong = core::mem::take(&mut self.overlong);
        if len == 0 && !overlong {
            self.stats.empty = self.stats.empty.wrapping_add(1);
            return None;
        }
        let result = match self.buf.get_mut(..len) {
            Some(encoded) if !overlong => decode_encoded(encoded),
            _ => Err(DecodeError::Overlong),
        };
        self.stats.record(&result);
        Some(result)
    }

    /// Takes a chunk of bytes, as read from the port, and calls `on_frame` with each
    /// message or reject in order. A frame may span chunks.
    pub fn feed(&mut self, bytes: &[u8], mut on_frame: impl FnMut(Result<Message, DecodeError>)) {
        for &byte in bytes {
            if let Some(result) = self.push(byte) {
                on_frame(result);
            }
        }
    }

    /// The counters so far.
    pub const fn stats(&self) -> DecodeStats {
        self.stats
    }

    /// Whether bytes of an unfinished frame are waiting for their delimiter.
    pub const fn is_mid_frame(&self) -> bool {
        self.len != 0 || self.overlong
    }

    /// Forgets an unfinished frame, uncounted, and keeps the counters; call it when
    /// the port is reopened so old bytes cannot join new ones.
    pub fn reset(&mut self) {
        self.len = 0;
        self.overlong = false;
    }
}

/// Decodes one frame's COBS bytes (delimiter removed) in place and parses them.
fn decode_encoded(encoded: &mut [u8]) -> Result<Message, DecodeError> {
    let n = cobs::decode_in_place(encoded).map_err(|_| DecodeError::Cobs)?;
    let payload = encoded.get(..n).ok_or(DecodeError::Cobs)?;
    parse_payload(payload)
}

/// The payload length of a RANGE frame that carries `present_count` sensors.
const fn range_payload_len(present_count: usize) -> usize {
    HEADER_LEN + RANGE_FIXED_BODY_LEN + 2 * present_count + CRC_LEN
}

/// stamp_us, group, groups, present, valid.
const RANGE_FIXED_BODY_LEN: usize = 4 + 1 + 1 + 2 + 2;
/// Offset of `present` within a RANGE body.
const RANGE_PRESENT_OFFSET: usize = 6;

/// The exact payload length a message of type `ty` with this body must have.
fn expected_len(ty: MessageType, body: &[u8]) -> Result<usize, DecodeError> {
    let body_len = match ty {
        MessageType::Range => {
            let Some(&[lo, hi]) = body.get(RANGE_PRESENT_OFFSET..RANGE_PRESENT_OFFSET + 2) else {
                return Ok(range_payload_len(0));
            };
            let present = u16::from_le_bytes([lo, hi]);
            if present & !SENSOR_MASK_ALL != 0 {
                return Err(FieldError::SensorMask(present).into());
            }
            return Ok(range_payload_len(present.count_ones() as usize));
        }
        MessageType::Pong => 2 + 4 + 3 + 1 + 1,
        MessageType::Ack => 2 + 1 + 1,
        MessageType::Status => 2 + 4 + 1 + 1 + 4 * 4,
        MessageType::SetGroups => 1,
        MessageType::Start | MessageType::Stop | MessageType::Ping | MessageType::GetStatus => 0,
    };
    Ok(HEADER_LEN + body_len + CRC_LEN)
}

fn parse_payload(payload: &[u8]) -> Result<Message, DecodeError> {
    let found = payload.len();
    if found < MIN_PAYLOAD_LEN {
        return Err(DecodeError::Length {
            found,
            expected: MIN_PAYLOAD_LEN,
        });
    }
    let (data, crc) = payload.split_at(found - CRC_LEN);
    let mut r = Reader(crc);
    let received = r.u16();
    let computed = crc16_xmodem(data);
    if received != computed {
        return Err(DecodeError::Crc { received, computed });
    }

    let mut r = Reader(data);
    let version = r.u8();
    if version != PROTOCOL_VERSION {
        return Err(DecodeError::Version { found: version });
    }
    let type_byte = r.u8();
    let ty =
        MessageType::from_u8(type_byte).ok_or(DecodeError::UnknownType { found: type_byte })?;
    let seq = r.u16();
    let expected = expected_len(ty, r.0)?;
    if found != expected {
        return Err(DecodeError::Length { found, expected });
    }
    Ok(parse_body(ty, seq, &mut r)?)
}

/// Parses a body whose length has been checked.
fn parse_body(ty: MessageType, seq: u16, r: &mut Reader<'_>) -> Result<Message, FieldError> {
    let command = |kind| Message::Command(Command { seq, kind });
    Ok(match ty {
        MessageType::Range => {
            let mut frame = RangeFrame::new(seq, r.u32(), r.u8(), GroupCount::One);
            frame.group_count = r.group_count()?;
            frame.present_mask = r.u16();
            frame.valid_mask = r.u16();
            for (i, width) in frame.widths_us.iter_mut().enumerate() {
                if frame.present_mask & (1 << i) != 0 {
                    *width = r.u16();
                }
            }
            frame.validate()?;
            Message::Range(frame)
        }
        MessageType::Pong => Message::Pong(Pong {
            seq,
            ack_seq: r.u16(),
            stamp_us: r.u32(),
            firmware: FirmwareVersion {
                major: r.u8(),
                minor: r.u8(),
                patch: r.u8(),
            },
            group_count: r.group_count()?,
            running: r.flag()?,
        }),
        MessageType::Ack => Message::Ack(Ack {
            seq,
            ack_seq: r.u16(),
            command: r.u8(),
            result: {
                let v = r.u8();
                AckResult::from_u8(v).ok_or(FieldError::AckResult(v))?
            },
        }),
        MessageType::Status => Message::Status(Status {
            seq,
            ack_seq: r.u16(),
            stamp_us: r.u32(),
            group_count: r.group_count()?,
            running: r.flag()?,
            tx_dropped: r.u32(),
            rx_overflows: r.u32(),
            rx_rejects: r.u32(),
            cycle_overruns: r.u32(),
        }),
        MessageType::SetGroups => command(CommandKind::SetGroups(r.group_count()?)),
        MessageType::Start => command(CommandKind::Start),
        MessageType::Stop => command(CommandKind::Stop),
        MessageType::Ping => command(CommandKind::Ping),
        MessageType::GetStatus => command(CommandKind::GetStatus),
    })
}

/// Little-endian reads off the front of a slice. Lengths are checked before any
/// read, so a short read cannot happen; if it did it would read zeros, not panic.
struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        match self.0.split_first_chunk::<N>() {
            Some((head, rest)) => {
                self.0 = rest;
                *head
            }
            None => {
                self.0 = &[];
                [0; N]
            }
        }
    }

    fn u8(&mut self) -> u8 {
        u8::from_le_bytes(self.take())
    }

    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }

    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }

    fn group_count(&mut self) -> Result<GroupCount, FieldError> {
        let v = self.u8();
        GroupCount::from_u8(v).ok_or(FieldError::GroupCount(v))
    }

    fn flag(&mut self) -> Result<bool, FieldError> {
        match self.u8() {
            0 => Ok(false),
            1 => Ok(true),
            v => Err(FieldError::Flag(v)),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn range_lengths() {
        assert_eq!(range_payload_len(0), 16);
        assert_eq!(range_payload_len(12), super::super::MAX_PAYLOAD_LEN);
    }

    #[test]
    fn reader_pads_short_reads_with_zeros() {
        let mut r = Reader(&[1, 2, 3]);
        assert_eq!(r.u16(), 0x0201);
        assert_eq!(r.u32(), 0);
        assert_eq!(r.u8(), 0);
    }

    #[test]
    fn runts_are_length_rejects() {
        for n in 0..MIN_PAYLOAD_LEN {
            let payload = [1u8; MIN_PAYLOAD_LEN];
            assert_eq!(
                parse_payload(&payload[..n]),
                Err(DecodeError::Length {
                    found: n,
                    expected: MIN_PAYLOAD_LEN
                })
            );
        }
    }
}
