//! Messages to frames: payload, CRC, COBS and delimiter, written into a caller's
//! buffer without allocating.

use super::message::{Command, CommandKind, FieldError, Message, MessageType, RangeFrame};
use super::{DELIMITER, MAX_PAYLOAD_LEN, PROTOCOL_VERSION, crc16_xmodem};

/// Why a message could not be encoded.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, thiserror::Error)]
pub enum EncodeError {
    /// The output buffer is shorter than the frame; [`super::MAX_FRAME_LEN`] always
    /// fits.
    #[error("output buffer holds {got} bytes, the frame needs {needed}")]
    BufferTooSmall {
        /// Bytes the frame needs, delimiter included.
        needed: usize,
        /// Bytes the buffer holds.
        got: usize,
    },
    /// A field the wire cannot carry.
    #[error("cannot encode: {0}")]
    Field(#[from] FieldError),
}

/// Encodes a RANGE frame into `out` as COBS bytes plus the 0x00 delimiter, and
/// returns how many bytes it wrote.
///
/// Widths of sensors not in `present_mask` are not sent.
pub fn encode_range_frame(frame: &RangeFrame, out: &mut [u8]) -> Result<usize, EncodeError> {
    frame.validate()?;
    let mut w = Writer::header(MessageType::Range, frame.seq);
    w.u32(frame.stamp_us);
    w.u8(frame.group);
    w.u8(frame.group_count.get());
    w.u16(frame.present_mask);
    w.u16(frame.valid_mask);
    for (i, &width) in frame.widths_us.iter().enumerate() {
        if frame.present_mask & (1 << i) != 0 {
            w.u16(width);
        }
    }
    w.finish(out)
}

/// Encodes any message into `out` as COBS bytes plus the 0x00 delimiter, and
/// returns how many bytes it wrote.
pub fn encode_message(message: &Message, out: &mut [u8]) -> Result<usize, EncodeError> {
    let w = match message {
        Message::Range(frame) => return encode_range_frame(frame, out),
        Message::Pong(m) => {
            let mut w = Writer::header(MessageType::Pong, m.seq);
            w.u16(m.ack_seq);
            w.u32(m.stamp_us);
            w.u8(m.firmware.major);
            w.u8(m.firmware.minor);
            w.u8(m.firmware.patch);
            w.u8(m.group_count.get());
            w.u8(u8::from(m.running));
            w
        }
        Message::Ack(m) => {
            let mut w = Writer::header(MessageType::Ack, m.seq);
            w.u16(m.ack_seq);
            w.u8(m.command);
            w.u8(m.result as u8);
            w
        }
        Message::Status(m) => {
            let mut w = Writer::header(MessageType::Status, m.seq);
            w.u16(m.ack_seq);
            w.u32(m.stamp_us);
            w.u8(m.group_count.get());
            w.u8(u8::from(m.running));
            w.u32(m.tx_dropped);
            w.u32(m.rx_overflows);
            w.u32(m.rx_rejects);
            w.u32(m.cycle_overruns);
            w
        }
        Message::Command(Command { seq, kind }) => {
            let mut w = Writer::header(kind.message_type(), *seq);
            if let CommandKind::SetGroups(groups) = kind {
                w.u8(groups.get());
            }
            w
        }
    };
    w.finish(out)
}

/// A payload under construction. Every message fits in [`MAX_PAYLOAD_LEN`] by
/// construction; a write past it is dropped and caught in [`Writer::finish`].
struct Writer {
    buf: [u8; MAX_PAYLOAD_LEN],
    len: usize,
}

impl Writer {
    fn header(ty: MessageType, seq: u16) -> Self {
        let mut w = Self {
            buf: [0; MAX_PAYLOAD_LEN],
            len: 0,
        };
        w.u8(PROTOCOL_VERSION);
        w.u8(ty as u8);
        w.u16(seq);
        w
    }

    fn bytes(&mut self, bytes: &[u8]) {
        if let Some(dst) = self.buf.get_mut(self.len..self.len + bytes.len()) {
            dst.copy_from_slice(bytes);
        }
        self.len += bytes.len();
    }

    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }

    fn u16(&mut self, v: u16) {
        self.bytes(&v.to_le_bytes());
    }

    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }

    /// Appends the CRC, COBS-encodes into `out` and terminates the frame.
    fn finish(mut self, out: &mut [u8]) -> Result<usize, EncodeError> {
        let crc = crc16_xmodem(self.buf.get(..self.len).unwrap_or_default());
        self.u16(crc);
        let payload = self.buf.get(..self.len);
        debug_assert!(payload.is_some(), "payload layout exceeds MAX_PAYLOAD_LEN");
        let payload = payload.unwrap_or_default();
        // Below 254 payload bytes COBS adds exactly one; then the delimiter.
        let needed = cobs::max_encoding_length(payload.len()) + 1;
        let too_small = EncodeError::BufferTooSmall {
            needed,
            got: out.len(),
        };
        let body = out.get_mut(..needed - 1).ok_or(too_small)?;
        let n = cobs::try_encode(payload, body).map_err(|_| too_small)?;
        *out.get_mut(n).ok_or(too_small)? = DELIMITER;
        debug_assert_eq!(n + 1, needed);
        Ok(n + 1)
    }
}
