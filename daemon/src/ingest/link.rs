//! One open serial port: 8N1, no flow control, reads that time out after
//! [`READ_TIMEOUT`] so the ingest thread can notice shutdown, and every way the
//! device can go away turned into one [`IngestError`].

use super::IngestError;
use ipc_types::wire::{Command, MAX_FRAME_LEN, Message, encode_message};
use serialport::{DataBits, FlowControl, Parity, StopBits, TTYPort};
use std::io::{self, Read, Write};
use std::time::Duration;

/// How long one read waits for a byte. It bounds how late the ingest thread sees the
/// shutdown flag; it adds no latency, since a read returns as soon as bytes come.
pub const READ_TIMEOUT: Duration = Duration::from_millis(20);

/// An open serial port to the firmware.
///
/// The port is opened exclusively (`TIOCEXCL` and `flock`), so a second daemon or a
/// terminal program on the same device makes the open fail, and the ingest retries.
/// On Linux opening asserts DTR, which resets an Arduino Mega: its bootloader eats
/// the first commands, which is why the ingest repeats SET_GROUPS and START until
/// the firmware answers.
#[derive(Debug)]
pub struct SerialLink {
    port: TTYPort,
    path: String,
}

impl SerialLink {
    /// Opens `path` at `baud`, 8N1, no flow control, raw.
    pub fn open(path: &str, baud: u32) -> Result<Self, IngestError> {
        let port = serialport::new(path, baud)
            .data_bits(DataBits::Eight)
            .parity(Parity::None)
            .stop_bits(StopBits::One)
            .flow_control(FlowControl::None)
            .timeout(READ_TIMEOUT)
            .open_native()
            .map_err(|source| IngestError::Open {
                port: path.to_owned(),
                source,
            })?;
        Ok(Self {
            port,
            path: path.to_owned(),
        })
    }

    /// The path the port was opened by.
    pub fn path(&self) -> &str {
        &self.path
    }

    /// Reads what has arrived, waiting up to [`READ_TIMEOUT`] for the first byte.
    ///
    /// Returns the bytes read, empty when none came in time. End of file, a hang-up
    /// and any other read error are `Err`: the link is lost.
    pub fn read<'b>(&mut self, buf: &'b mut [u8]) -> Result<&'b [u8], IngestError> {
        if buf.is_empty() {
            return Ok(&[]);
        }
        match self.port.read(buf) {
            Ok(0) => Err(IngestError::Eof),
            Ok(n) => Ok(buf.get(..n).unwrap_or_default()),
            Err(e) => match e.kind() {
                io::ErrorKind::TimedOut
                | io::ErrorKind::WouldBlock
                | io::ErrorKind::Interrupted => Ok(&[]),
                // `serialport` reports POLLHUP and POLLNVAL as a broken pipe.
                io::ErrorKind::BrokenPipe => Err(IngestError::HangUp),
                _ => Err(IngestError::Read(e)),
            },
        }
    }

    /// Encodes `command` and writes the whole frame.
    pub fn send(&mut self, command: Command) -> Result<(), IngestError> {
        let mut frame = [0u8; MAX_FRAME_LEN];
        let n = encode_message(&Message::Command(command), &mut frame)?;
        self.port
            .write_all(frame.get(..n).unwrap_or_default())
            .map_err(|source| IngestError::Write {
                command: command.kind.message_type(),
                source,
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::wire::{CommandKind, Decoder, GroupCount};
    use serialport::SerialPort;
    use std::time::Instant;

    /// A pseudo-terminal pair and the slave's path, as the ingest would open it.
    fn pty() -> (TTYPort, TTYPort, String) {
        let (master, slave) = TTYPort::pair().expect("pty pair");
        let path = slave.name().expect("slave path");
        (master, slave, path)
    }

    #[test]
    fn missing_device_is_an_open_error_naming_the_port() {
        let err = SerialLink::open("/nonexistent/hapticd-tty", 115_200).unwrap_err();
        assert!(
            matches!(&err, IngestError::Open { port, .. } if port == "/nonexistent/hapticd-tty")
        );
        assert!(
            err.to_string()
                .starts_with("cannot open /nonexistent/hapticd-tty: ")
        );
    }

    #[test]
    fn a_file_that_is_no_tty_is_an_open_error() {
        let err = SerialLink::open("/dev/null", 115_200).unwrap_err();
        assert!(matches!(err, IngestError::Open { .. }), "{err}");
    }

    #[test]
    fn reads_bytes_times_out_empty_and_writes_commands() {
        let (mut master, _slave, path) = pty();
        let mut link = SerialLink::open(&path, 115_200).expect("open the slave");
        assert_eq!(link.path(), path);

        let mut buf = [0u8; 64];
        assert_eq!(link.read(&mut buf).expect("idle read"), &[] as &[u8]);
        assert_eq!(link.read(&mut []).expect("empty buffer"), &[] as &[u8]);

        master.write_all(&[1, 2, 3]).expect("write to master");
        let mut got = Vec::new();
        let deadline = Instant::now() + Duration::from_secs(10);
        while got.len() < 3 && Instant::now() < deadline {
            got.extend_from_slice(link.read(&mut buf).expect("read"));
        }
        assert_eq!(got, [1, 2, 3]);

        let command = Command {
            seq: 9,
            kind: CommandKind::SetGroups(GroupCount::Four),
        };
        link.send(command).expect("send");
        master
            .set_timeout(Duration::from_millis(100))
            .expect("timeout");
        let mut decoder = Decoder::new();
        let mut decoded = None;
        while decoded.is_none() && Instant::now() < deadline {
            if let Ok(n) = master.read(&mut buf) {
                decoder.feed(&buf[..n], |r| decoded = Some(r));
            }
        }
        assert_eq!(decoded, Some(Ok(Message::Command(command))));
    }

    #[test]
    fn closing_the_master_loses_the_link() {
        let (master, slave, path) = pty();
        let mut link = SerialLink::open(&path, 115_200).expect("open the slave");
        drop(master);
        drop(slave);
        let mut buf = [0u8; 64];
        let deadline = Instant::now() + Duration::from_secs(10);
        let err = loop {
            match link.read(&mut buf) {
                Err(e) => break e,
                Ok(_) if Instant::now() < deadline => continue,
                Ok(_) => panic!("the link never went down"),
            }
        };
        // Linux reports POLLHUP; other kernels read EIO or 0. All three lose the link.
        assert!(
            matches!(
                err,
                IngestError::HangUp | IngestError::Eof | IngestError::Read(_)
            ),
            "{err}"
        );
    }
}
