//! What the ingest thread hands to the pipeline: range frames with their arrival
//! stamps, firmware replies, and the link going up or down.

use ipc_types::wire::{Ack, Pong, RangeFrame, Status};

/// One event from the ingest thread, in the order it happened on the link.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum IngestEvent {
    /// An intact RANGE frame.
    Frame {
        /// The frame as decoded.
        frame: RangeFrame,
        /// `CLOCK_MONOTONIC` (ns) when the read that completed the frame returned.
        /// Frames completed by the same read share it.
        arrival_ns: u64,
        /// The serial inter-frame interval (SPEC §10): `arrival_ns` minus the arrival
        /// of the previous RANGE frame decoded on this connection, dropped ones
        /// included; `None` for the first frame after the link came up. It is 0 when
        /// two frames completed in one read, which happens only after the reader fell
        /// behind. The ingest keeps no histogram; the telemetry stage records this.
        interval_ns: Option<u64>,
    },
    /// A reply from the firmware (PONG, ACK or STATUS).
    Reply {
        /// The reply as decoded.
        reply: FirmwareReply,
        /// `CLOCK_MONOTONIC` (ns) when the read that completed it returned.
        arrival_ns: u64,
    },
    /// The port was opened; SET_GROUPS and START go out next, then frames come.
    Up {
        /// Open attempts it took, this successful one included (1: at the first try).
        attempts: u32,
        /// `CLOCK_MONOTONIC` (ns) when the link came up.
        at_ns: u64,
    },
    /// The port could not be opened, or was lost: no frames come until the next
    /// [`IngestEvent::Up`], and the pipeline should go STALE now rather than wait for
    /// its staleness timeout.
    Down {
        /// Why, as in the "serial lost" log line.
        cause: String,
        /// `CLOCK_MONOTONIC` (ns) when the loss was seen.
        at_ns: u64,
    },
}

impl IngestEvent {
    /// The event's `CLOCK_MONOTONIC` stamp (ns): the arrival of a frame or reply, the
    /// moment of a link change.
    pub const fn stamp_ns(&self) -> u64 {
        match self {
            Self::Frame { arrival_ns, .. } | Self::Reply { arrival_ns, .. } => *arrival_ns,
            Self::Up { at_ns, .. } | Self::Down { at_ns, .. } => *at_ns,
        }
    }
}

/// A firmware → host message other than RANGE.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FirmwareReply {
    /// The reply to PING.
    Pong(Pong),
    /// The reply to SET_GROUPS, START, STOP or an unknown command.
    Ack(Ack),
    /// The reply to GET_STATUS.
    Status(Status),
}
