//! The ingest thread against real pseudo-terminals: the test holds the master side,
//! as the firmware would, and the ingest opens the slave by its path.
//!
//! `serialport::TTYPort::pair()` gives the slave's path (`/dev/pts/N`) in `name()`,
//! and the ingest opens that path as it would `/dev/ttyACM0`. A pty's path cannot be
//! brought back once its master is closed (the node vanishes), so the reconnect test
//! points the config at a symlink that the test creates, and later re-points, at a
//! fresh pty's slave.
//!
//! No assertion is about time: events are awaited with generous timeouts only.

use crossbeam_channel::{Receiver, bounded};
use hapticd::config::SerialConfig;
use hapticd::ingest::{FirmwareReply, IngestEvent, spawn_ingest};
use hapticd::telemetry::Counters;
use ipc_types::wire::{
    Ack, AckResult, Command, CommandKind, Decoder, GroupCount, MAX_FRAME_LEN, Message, MessageType,
    Pong, RangeFrame, Status, crc16_xmodem, encode_message,
};
use serialport::{SerialPort, TTYPort};
use std::io::{Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// How long to wait for anything the ingest should do; generous, never asserted.
const PATIENCE: Duration = Duration::from_secs(10);

/// A pseudo-terminal: the master the test drives, the slave's path for the ingest.
struct Pty {
    master: TTYPort,
    /// The test's own handle on the slave, held so the pair stays as it was made.
    _slave: TTYPort,
    path: String,
}

impl Pty {
    fn new() -> Self {
        let (mut master, slave) = TTYPort::pair().expect("a pseudo-terminal pair");
        master
            .set_timeout(Duration::from_millis(50))
            .expect("master timeout");
        let path = slave.name().expect("the slave's path");
        Self {
            master,
            _slave: slave,
            path,
        }
    }

    fn write(&mut self, bytes: &[u8]) {
        self.master.write_all(bytes).expect("write to the master");
    }

    /// Reads what the ingest wrote until it sent SET_GROUPS and then START, and
    /// returns the two (the first of each, in case it resent them).
    fn read_handshake(&mut self) -> (Command, Command) {
        let mut decoder = Decoder::new();
        let mut commands = Vec::new();
        let mut buf = [0u8; 256];
        let deadline = Instant::now() + PATIENCE;
        loop {
            let set = commands
                .iter()
                .position(|c: &Command| matches!(c.kind, CommandKind::SetGroups(_)));
            if let Some(i) = set
                && let Some(start) = commands[i..].iter().find(|c| c.kind == CommandKind::Start)
            {
                return (commands[i], *start);
            }
            assert!(
                Instant::now() < deadline,
                "no SET_GROUPS + START on the link; got {commands:?}"
            );
            if let Ok(n) = self.master.read(&mut buf) {
                decoder.feed(&buf[..n], |result| match result {
                    Ok(Message::Command(c)) => commands.push(c),
                    other => panic!("the host sent something other than a command: {other:?}"),
                });
            }
        }
    }
}

/// A running ingest thread and what it reports to.
struct Running {
    rx: Receiver<IngestEvent>,
    counters: Arc<Counters>,
    shutdown: Arc<AtomicBool>,
    handle: Option<JoinHandle<()>>,
}

impl Running {
    fn start(config: SerialConfig) -> Self {
        Self::with_capacity(config, 256)
    }

    fn with_capacity(config: SerialConfig, capacity: usize) -> Self {
        let (tx, rx) = bounded(capacity);
        let counters = Arc::new(Counters::default());
        let shutdown = Arc::new(AtomicBool::new(false));
        let handle = spawn_ingest(config, tx, counters.clone(), shutdown.clone(), 0, None)
            .expect("spawn the ingest");
        Self {
            rx,
            counters,
            shutdown,
            handle: Some(handle),
        }
    }

    fn next(&self, waiting_for: &str) -> IngestEvent {
        self.rx
            .recv_timeout(PATIENCE)
            .unwrap_or_else(|e| panic!("no event while waiting for {waiting_for}: {e}"))
    }

    /// The next link event, skipping frames and replies.
    fn next_link(&self, waiting_for: &str) -> IngestEvent {
        loop {
            let event = self.next(waiting_for);
            if matches!(event, IngestEvent::Up { .. } | IngestEvent::Down { .. }) {
                return event;
            }
        }
    }

    /// The next `n` frames, collecting the replies that come between them.
    fn frames(&self, n: usize) -> (Vec<IngestEvent>, Vec<FirmwareReply>) {
        let mut frames = Vec::new();
        let mut replies = Vec::new();
        while frames.len() < n {
            match self.next("range frames") {
                event @ IngestEvent::Frame { .. } => frames.push(event),
                IngestEvent::Reply { reply, .. } => replies.push(reply),
                other => panic!("unexpected {other:?} while waiting for frames"),
            }
        }
        (frames, replies)
    }

    fn serial_up(&self) -> bool {
        self.counters.serial_up.load(Ordering::Relaxed)
    }

    fn stop(mut self) -> Arc<Counters> {
        self.shutdown.store(true, Ordering::Relaxed);
        if let Some(handle) = self.handle.take() {
            handle
                .join()
                .expect("the ingest thread ends without a panic");
        }
        self.counters.clone()
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        self.shutdown.store(true, Ordering::Relaxed);
    }
}

/// Logs to the test's captured output, at `RUST_LOG` or `debug` for the ingest.
fn init_logs() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("hapticd::ingest=debug"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_test_writer()
        .try_init();
}

fn config(port: &str, groups: u8) -> SerialConfig {
    init_logs();
    SerialConfig {
        port: port.into(),
        groups,
        reopen_min: 0.01,
        reopen_max: 0.05,
        ..SerialConfig::default()
    }
}

fn encoded(message: Message) -> Vec<u8> {
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_message(&message, &mut buf).expect("encode");
    buf[..n].to_vec()
}

/// COBS with the delimiter, written out here so the test can frame payloads the
/// encoder would refuse to make.
fn cobs_frame(payload: &[u8]) -> Vec<u8> {
    let mut out = vec![0];
    let mut code_at = 0;
    for &b in payload {
        if b == 0 || out.len() - code_at == 0xFF {
            out[code_at] = (out.len() - code_at) as u8;
            code_at = out.len();
            out.push(0);
            if b == 0 {
                continue;
            }
        }
        out.push(b);
    }
    out[code_at] = (out.len() - code_at) as u8;
    out.push(0);
    out
}

/// A payload with a correct CRC appended.
fn with_crc(mut data: Vec<u8>) -> Vec<u8> {
    let crc = crc16_xmodem(&data);
    data.extend_from_slice(&crc.to_le_bytes());
    data
}

fn range_frame(seq: u16, group: u8, groups: GroupCount) -> RangeFrame {
    let mut frame = RangeFrame::new(seq, 49_000 * u32::from(seq), group, groups);
    let per_group = 12 / groups.get();
    for i in 0..per_group {
        let id = 1 + group + i * groups.get();
        let width = 147 * (10 + u16::from(id) + seq);
        frame
            .set_reading(id, width, !id.is_multiple_of(5))
            .expect("reading");
    }
    frame
}

fn frame_of(event: &IngestEvent) -> RangeFrame {
    match event {
        IngestEvent::Frame { frame, .. } => *frame,
        other => panic!("not a frame: {other:?}"),
    }
}

#[test]
fn frames_arrive_garbage_is_counted_commands_are_sent_and_hangup_goes_down() {
    let mut pty = Pty::new();
    let ingest = Running::start(config(&pty.path, 3));

    let up = ingest.next("the link to come up");
    assert!(matches!(up, IngestEvent::Up { attempts: 1, .. }), "{up:?}");
    assert!(ingest.serial_up());

    // The host commands the configured group count, then START, in sequence.
    let (set, start) = pty.read_handshake();
    assert_eq!(set.kind, CommandKind::SetGroups(GroupCount::Three));
    assert_eq!(start.seq, set.seq.wrapping_add(1));

    let groups = GroupCount::Three;
    let frames: Vec<RangeFrame> = (0..9)
        .map(|seq| range_frame(seq, (seq % 3) as u8, groups))
        .collect();
    let good = |i: usize| encoded(Message::Range(frames[i]));

    let mut crc_broken = with_crc(vec![1, MessageType::Range as u8, 0, 0]);
    *crc_broken.last_mut().expect("crc byte") ^= 0x5A;
    // RANGE with group index 3 of 3 groups, sensor 1 present: CRC and length right.
    let mut field_bad = vec![1, MessageType::Range as u8, 99, 0];
    field_bad.extend_from_slice(&0u32.to_le_bytes());
    field_bad.extend_from_slice(&[3, 3]);
    field_bad.extend_from_slice(&1u16.to_le_bytes());
    field_bad.extend_from_slice(&1u16.to_le_bytes());
    field_bad.extend_from_slice(&1470u16.to_le_bytes());
    let field_bad = cobs_frame(&with_crc(field_bad));

    let pong = Pong {
        seq: 40,
        ack_seq: 7,
        stamp_us: 123,
        firmware: Default::default(),
        group_count: groups,
        running: true,
    };
    let ack = Ack {
        seq: 41,
        ack_seq: start.seq,
        command: MessageType::Start as u8,
        result: AckResult::Ok,
    };
    let status = Status {
        seq: 42,
        ack_seq: 8,
        stamp_us: 456,
        group_count: groups,
        running: true,
        tx_dropped: 1,
        rx_overflows: 2,
        rx_rejects: 3,
        cycle_overruns: 4,
    };

    let mut stream = Vec::new();
    stream.extend_from_slice(&[0x13, 0x37, 0xFF, 0x00]); // a cut-off frame before the first delimiter: COBS
    stream.extend(good(0));
    stream.extend(cobs_frame(&crc_broken)); // CRC
    stream.extend(good(1));
    stream.extend(cobs_frame(&[1, 2])); // a runt: length
    stream.extend(good(2));
    stream.extend(cobs_frame(&with_crc(vec![
        2,
        MessageType::Range as u8,
        0,
        0,
    ]))); // version
    stream.extend(encoded(Message::Ack(ack)));
    stream.extend(good(3));
    stream.extend(cobs_frame(&with_crc(vec![1, 0x7F, 0, 0]))); // unknown type
    stream.extend([0x00, 0x00]); // empty frames: ignored, not counted
    stream.extend(good(4));
    stream.extend(&field_bad); // field
    stream.extend(encoded(Message::Pong(pong)));
    stream.extend(good(5));
    stream.extend([0x11; 50]); // overlong
    stream.push(0x00);
    stream.extend(encoded(Message::Command(Command {
        seq: 3,
        kind: CommandKind::Stop,
    }))); // an echo: ignored
    stream.extend(good(6));
    stream.extend(encoded(Message::Status(status)));
    stream.extend(good(7));
    stream.extend(good(8));
    // Uneven writes, so frames span reads.
    for piece in stream.chunks(37) {
        pty.write(piece);
    }

    let (events, replies) = ingest.frames(frames.len());
    let got: Vec<RangeFrame> = events.iter().map(frame_of).collect();
    assert_eq!(got, frames, "every valid frame, with its fields, in order");
    let mut last_arrival = 0;
    for (i, event) in events.iter().enumerate() {
        let IngestEvent::Frame {
            arrival_ns,
            interval_ns,
            ..
        } = *event
        else {
            unreachable!()
        };
        assert!(arrival_ns >= last_arrival && arrival_ns > 0);
        if i == 0 {
            assert_eq!(interval_ns, None, "no interval before the first frame");
        } else {
            assert_eq!(interval_ns, Some(arrival_ns - last_arrival));
        }
        last_arrival = arrival_ns;
    }
    assert_eq!(
        replies,
        [
            FirmwareReply::Ack(ack),
            FirmwareReply::Pong(pong),
            FirmwareReply::Status(status)
        ]
    );

    // The last frame came after every reject, so all of them are counted by now.
    let c = &ingest.counters;
    assert_eq!(Counters::get(&c.frames_accepted), frames.len() as u64);
    assert_eq!(Counters::get(&c.rejected_cobs), 1);
    assert_eq!(Counters::get(&c.rejected_crc), 1);
    assert_eq!(Counters::get(&c.rejected_length), 1);
    assert_eq!(Counters::get(&c.rejected_version), 1);
    assert_eq!(Counters::get(&c.rejected_unknown_type), 1);
    assert_eq!(Counters::get(&c.rejected_field), 1);
    assert_eq!(Counters::get(&c.rejected_overlong), 1);
    assert_eq!(Counters::get(&c.frames_dropped), 0);

    // The firmware side goes away: the link goes down, and says why.
    drop(pty);
    let down = ingest.next_link("the link to go down");
    assert!(
        matches!(&down, IngestEvent::Down { cause, .. } if !cause.is_empty()),
        "{down:?}"
    );
    assert!(!ingest.serial_up());

    let counters = ingest.stop();
    assert_eq!(Counters::get(&counters.reconnects), 0);
    assert!(!counters.serial_up.load(Ordering::Relaxed));
}

/// A directory of its own under the system's temporary directory, removed on drop.
struct TempDir(PathBuf);

impl TempDir {
    fn new(tag: &str) -> Self {
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos());
        let dir =
            std::env::temp_dir().join(format!("hapticd-{tag}-{}-{nanos}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temporary directory");
        Self(dir)
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Points `link` at `target`, atomically, whether or not `link` exists.
fn point(link: &Path, target: &str) {
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp).expect("symlink");
    std::fs::rename(&tmp, link).expect("rename the symlink into place");
}

/// Writes `frames` on `pty` and checks that the ingest delivers them.
fn round_trip(ingest: &Running, pty: &mut Pty, frames: &[RangeFrame]) {
    for frame in frames {
        pty.write(&encoded(Message::Range(*frame)));
    }
    let (events, _) = ingest.frames(frames.len());
    let got: Vec<RangeFrame> = events.iter().map(frame_of).collect();
    assert_eq!(got, frames);
}

#[test]
fn reconnects_when_the_port_appears_and_after_it_is_lost() {
    let dir = TempDir::new("ingest-pty");
    let link = dir.0.join("ttyRING");
    let port = link.to_str().expect("a UTF-8 temporary path").to_owned();
    let ingest = Running::start(config(&port, 2));

    // Nothing there yet: down, once, while it keeps trying.
    let down = ingest.next_link("the first failed open");
    assert!(
        matches!(&down, IngestEvent::Down { cause, .. } if cause.contains("cannot open")),
        "{down:?}"
    );
    assert!(!ingest.serial_up());
    // Let a few more attempts fail; nothing below depends on how many.
    std::thread::sleep(Duration::from_millis(100));

    // The device appears.
    let mut first = Pty::new();
    point(&link, &first.path);
    let up = ingest.next_link("the link to come up");
    let IngestEvent::Up { attempts, .. } = up else {
        panic!("expected Up, got {up:?}")
    };
    assert!(
        attempts >= 2,
        "the Down above was a failed attempt: {attempts}"
    );
    assert!(ingest.serial_up());
    assert_eq!(Counters::get(&ingest.counters.reconnects), 1);
    let (set, start) = first.read_handshake();
    assert_eq!(set.kind, CommandKind::SetGroups(GroupCount::Two));
    assert_eq!(start.seq, set.seq.wrapping_add(1));
    let frames: Vec<_> = (0..4)
        .map(|seq| range_frame(seq, (seq % 2) as u8, GroupCount::Two))
        .collect();
    round_trip(&ingest, &mut first, &frames);

    // It vanishes: down again.
    let Pty {
        master,
        _slave: first_slave,
        ..
    } = first;
    drop(master);
    let down = ingest.next_link("the link to go down");
    assert!(matches!(down, IngestEvent::Down { .. }), "{down:?}");
    assert!(!ingest.serial_up());

    // Another device appears at the same path: up again, handshake again, frames flow.
    let mut second = Pty::new();
    drop(first_slave);
    point(&link, &second.path);
    let up = ingest.next_link("the link to come back");
    assert!(matches!(up, IngestEvent::Up { .. }), "{up:?}");
    assert!(ingest.serial_up());
    assert_eq!(Counters::get(&ingest.counters.reconnects), 2);
    let (set2, start2) = second.read_handshake();
    assert_eq!(set2.kind, CommandKind::SetGroups(GroupCount::Two));
    assert_eq!(start2.seq, set2.seq.wrapping_add(1));
    assert!(
        set2.seq > start.seq,
        "the command sequence runs on across reconnects"
    );
    let frames: Vec<_> = (4..8)
        .map(|seq| range_frame(seq, (seq % 2) as u8, GroupCount::Two))
        .collect();
    round_trip(&ingest, &mut second, &frames);

    let counters = ingest.stop();
    assert_eq!(Counters::get(&counters.frames_accepted), 8);
    assert_eq!(counters.frames_rejected(), 0);
    assert!(!counters.serial_up.load(Ordering::Relaxed));
}

#[test]
fn a_full_channel_drops_frames_and_never_stalls_the_reader() {
    let mut pty = Pty::new();
    // Room for the Up event and three frames; nobody reads until the end.
    let ingest = Running::with_capacity(config(&pty.path, 2), 4);
    let frames: Vec<_> = (0..40)
        .map(|seq| range_frame(seq, (seq % 2) as u8, GroupCount::Two))
        .collect();
    for frame in &frames {
        pty.write(&encoded(Message::Range(*frame)));
    }
    // The reader gets through every frame although the channel filled long ago.
    let deadline = Instant::now() + PATIENCE;
    while Counters::get(&ingest.counters.frames_accepted) < frames.len() as u64 {
        assert!(
            Instant::now() < deadline,
            "the reader stalled on a full channel"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    let events: Vec<_> = ingest.rx.try_iter().collect();
    assert!(matches!(events[0], IngestEvent::Up { .. }), "{events:?}");
    let delivered: Vec<RangeFrame> = events[1..].iter().map(frame_of).collect();
    assert_eq!(
        delivered,
        frames[..delivered.len()],
        "the first ones, in order"
    );
    assert_eq!(
        Counters::get(&ingest.counters.frames_dropped),
        (frames.len() - delivered.len()) as u64
    );
    ingest.stop();
}
