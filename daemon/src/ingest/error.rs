//! Why the serial link could not be opened, or was lost, or why the ingest thread
//! could not start.

use ipc_types::wire::{EncodeError, MessageType};
use std::io;

/// What went wrong on the serial link. Every variant but [`IngestError::Groups`] and
/// [`IngestError::Spawn`] is a cause for going down and reopening with backoff; its
/// `Display` is the `<cause>` of the `serial lost: <cause>` log line.
#[derive(Debug, thiserror::Error)]
pub enum IngestError {
    /// The device could not be opened or configured (absent, busy, not a tty, …).
    #[error("cannot open {port}: {source}")]
    Open {
        /// The path that was opened.
        port: String,
        /// What `serialport` said.
        #[source]
        source: serialport::Error,
    },
    /// A read from the device failed (a vanished USB device reads EIO).
    #[error("read failed: {0}")]
    Read(#[source] io::Error),
    /// The other side hung up (`POLLHUP`): the device was unplugged, or the master
    /// of a pseudo-terminal was closed.
    #[error("device hung up")]
    HangUp,
    /// A read returned 0 bytes: end of file.
    #[error("end of file")]
    Eof,
    /// A command could not be written to the device.
    #[error("writing {command:?} failed: {source}")]
    Write {
        /// The type of the command being written.
        command: MessageType,
        /// The write error.
        #[source]
        source: io::Error,
    },
    /// A command could not be encoded (cannot happen for the commands the ingest
    /// sends; kept so that no path panics).
    #[error("cannot encode a command: {0}")]
    Encode(#[from] EncodeError),
    /// `serial.groups` is not a group count the firmware supports.
    #[error("serial.groups = {0} is not one of 1, 2, 3, 4, 6, 12")]
    Groups(u8),
    /// The operating system refused to start the ingest thread.
    #[error("cannot start the ingest thread: {0}")]
    Spawn(#[source] io::Error),
}
