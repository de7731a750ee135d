//! The link's messages on the wire: a compact, fixed, little-endian binary encoding,
//! versioned, with one `encode`/`decode` pair per message. Every message starts with
//! the same four bytes:
//!
//! ```text
//!  0      1      2        3
//! +------+------+--------+------+---- body (fixed layout per kind) ----+
//! | 'h'  | 'R'  | VERSION| kind |                                      |
//! +------+------+--------+------+--------------------------------------+
//! ```
//!
//! Decoding checks the magic, the version, the kind and the exact length (trailing
//! bytes are refused, as dora's codec does, as a desynced or incompatible peer), and
//! that every number that feeds the haptic loop is finite. Encoding writes into a
//! fixed array: no heap, no serde on the way of every frame.

use crate::collision::Twist;
use crate::perception::snapshot::Snapshot;
use crate::perception::threat::Threat;
use ipc_types::obstacles::{MAX_OBSTACLES, Obstacle, ObstacleSet};
use ipc_types::stats::{LoopStats, Percentiles};
use nalgebra::{Point2, Vector2};

/// The protocol version; a peer with another one is refused. Bump it with every change
/// of a layout below (the golden bytes in the tests pin them).
pub const VERSION: u8 = 2;

const MAGIC: [u8; 2] = *b"hR";
const HEADER: usize = 4;

/// The kinds of message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Kind {
    /// Robot → operator: the perception's snapshot, the twist and the obstacles.
    Snapshot = 1,
    /// Operator → robot: the operator's intended twist.
    Command = 2,
    /// Operator → robot: a clock request.
    ClockRequest = 3,
    /// Robot → operator: the reply to a clock request.
    ClockReply = 4,
    /// Robot → operator: the loop statistics, once a second.
    Stats = 5,
}

/// Why bytes are not a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum WireError {
    /// Not even a header, or not this protocol's magic.
    #[error("not a hapticd link message")]
    NotOurs,
    /// Another protocol version.
    #[error("protocol version {0}, this side speaks {VERSION}")]
    Version(u8),
    /// A different kind than expected.
    #[error("message kind {got}, expected {expected}")]
    Kind {
        /// The kind in the message.
        got: u8,
        /// The kind expected.
        expected: u8,
    },
    /// The length does not match the kind (truncated, or trailing bytes).
    #[error("{got} bytes, a message of this kind has {expected}")]
    Length {
        /// Bytes received.
        got: usize,
        /// Bytes of the message.
        expected: usize,
    },
    /// A field out of range (an obstacle count beyond the capacity, a NaN).
    #[error("field {0} out of range")]
    Field(&'static str),
}

/// What the robot publishes on every frame and twist.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotFrame {
    /// Counts the robot's evaluations from 1.
    pub seq: u64,
    /// When the robot sent it (robot's CLOCK_MONOTONIC ns).
    pub sent_ns: u64,
    /// The snapshot handed to the robot's own haptic loop (robot's clock).
    pub snapshot: Snapshot,
    /// The twist the perception used.
    pub twist: Twist,
    /// Every obstacle of the evaluation.
    pub obstacles: ObstacleSet,
}

/// One NTP-style clock exchange: the operator's send and receipt times, the robot's
/// receipt and reply times.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ClockSample {
    /// Matches a reply to its request.
    pub id: u64,
    /// Request sent (operator's clock, ns).
    pub t1: u64,
    /// Request received (robot's clock, ns).
    pub t2: u64,
    /// Reply sent (robot's clock, ns).
    pub t3: u64,
}

/// The operator's command (a twist), stamped in the robot's clock.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Command {
    /// Counts commands from 1.
    pub seq: u64,
    /// When the operator's handle made it, in the robot's clock (ns).
    pub stamp_ns: u64,
    /// The twist.
    pub twist: Twist,
}

const OBSTACLE_LEN: usize = 3 + 5 * 4;
const THREAT_LEN: usize = 10 * 8 + 8 + 1;
const SNAPSHOT_FIXED: usize = HEADER + 8 * 2 + 8 + 4 + 8 + 8 + 1 + 3 * 8 + THREAT_LEN + 8 + 4 + 1;
/// The largest snapshot message (all obstacle slots used).
pub const SNAPSHOT_MAX: usize = SNAPSHOT_FIXED + MAX_OBSTACLES * OBSTACLE_LEN;
/// A command message.
pub const COMMAND_LEN: usize = HEADER + 8 + 8 + 3 * 8;
/// A clock request.
pub const CLOCK_REQUEST_LEN: usize = HEADER + 8 + 8;
/// A clock reply.
pub const CLOCK_REPLY_LEN: usize = HEADER + 8 * 4;
/// A stats message.
pub const STATS_LEN: usize = HEADER + 14 * 8 + 5 * 5 * 8 + 2;

/// Writes little-endian fields into a fixed buffer.
struct Writer<'a> {
    buf: &'a mut [u8],
    at: usize,
}

impl<'a> Writer<'a> {
    fn new(buf: &'a mut [u8], kind: Kind) -> Self {
        buf[..HEADER].copy_from_slice(&[MAGIC[0], MAGIC[1], VERSION, kind as u8]);
        Self { buf, at: HEADER }
    }
    fn bytes(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
    fn u8(&mut self, v: u8) {
        self.bytes(&[v]);
    }
    fn u32(&mut self, v: u32) {
        self.bytes(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.bytes(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.bytes(&v.to_le_bytes());
    }
}

/// Reads little-endian fields; the length was checked before.
struct Reader<'a> {
    buf: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut out = [0; N];
        out.copy_from_slice(&self.buf[self.at..self.at + N]);
        self.at += N;
        out
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    fn f32(&mut self) -> f32 {
        f32::from_le_bytes(self.take())
    }
    fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    fn finite(&mut self, field: &'static str) -> Result<f64, WireError> {
        let v = self.f64();
        if v.is_finite() {
            Ok(v)
        } else {
            Err(WireError::Field(field))
        }
    }
}

/// The kind of a message, after checking its magic and version.
pub fn kind_of(bytes: &[u8]) -> Result<u8, WireError> {
    if bytes.len() < HEADER || bytes[..2] != MAGIC {
        return Err(WireError::NotOurs);
    }
    if bytes[2] != VERSION {
        return Err(WireError::Version(bytes[2]));
    }
    Ok(bytes[3])
}

fn open(bytes: &[u8], kind: Kind, expected: usize) -> Result<Reader<'_>, WireError> {
    let got = kind_of(bytes)?;
    if got != kind as u8 {
        return Err(WireError::Kind {
            got,
            expected: kind as u8,
        });
    }
    if bytes.len() != expected {
        return Err(WireError::Length {
            got: bytes.len(),
            expected,
        });
    }
    Ok(Reader {
        buf: bytes,
        at: HEADER,
    })
}

const LINK_UP: u8 = 1 << 0;
const TWIST_REFUSED: u8 = 1 << 1;
const HAS_THREAT: u8 = 1 << 2;
const IN_CONTACT: u8 = 1 << 3;
const HELD: u8 = 1 << 4;

/// Encodes a robot frame into `buf`; returns the length used.
pub fn encode_frame(f: &RobotFrame, buf: &mut [u8; SNAPSHOT_MAX]) -> usize {
    let s = &f.snapshot;
    let mut w = Writer::new(buf, Kind::Snapshot);
    w.u64(f.seq);
    w.u64(f.sent_ns);
    w.u64(s.evaluated_ns);
    w.u32(s.frame_seq);
    w.u64(s.frame_arrival_ns);
    w.u64(s.twist_ns);
    let t = s.threat.unwrap_or(Threat {
        path_length_m: 0.0,
        ttc_s: 0.0,
        approach_speed_mps: 0.0,
        contact: Point2::origin(),
        direction: Vector2::zeros(),
        point: Point2::origin(),
        sensor: 0,
        stamp_ns: 0,
        in_contact: false,
        held: false,
        presence: 0.0,
    });
    let bits = (if s.link_up { LINK_UP } else { 0 })
        | (if s.twist_refused { TWIST_REFUSED } else { 0 })
        | (if s.threat.is_some() { HAS_THREAT } else { 0 })
        | (if t.in_contact { IN_CONTACT } else { 0 })
        | (if t.held { HELD } else { 0 });
    w.u8(bits);
    w.f64(f.twist.vx);
    w.f64(f.twist.vy);
    w.f64(f.twist.wz);
    for v in [
        t.path_length_m,
        t.ttc_s,
        t.approach_speed_mps,
        t.contact.x,
        t.contact.y,
        t.direction.x,
        t.direction.y,
        t.point.x,
        t.point.y,
        t.presence,
    ] {
        w.f64(v);
    }
    w.u64(t.stamp_ns);
    w.u8(t.sensor);
    let o = &f.obstacles;
    w.u64(o.seq);
    w.u32(o.range_seq);
    let n = (o.count as usize).min(MAX_OBSTACLES);
    w.u8(n as u8);
    for ob in &o.obstacles[..n] {
        w.u8(ob.sensor);
        w.u8(ob.in_path);
        w.u8(ob.in_contact);
        for v in [ob.range_m, ob.x_m, ob.y_m, ob.path_length_m, ob.ttc_s] {
            w.f32(v);
        }
    }
    w.at
}

/// Decodes a robot frame. The obstacle set's stamp is the frame's `evaluated_ns`.
pub fn decode_frame(bytes: &[u8]) -> Result<RobotFrame, WireError> {
    // The length depends on the obstacle count, the last fixed byte.
    let n = if bytes.len() >= SNAPSHOT_FIXED {
        bytes[SNAPSHOT_FIXED - 1] as usize
    } else {
        0
    };
    if n > MAX_OBSTACLES {
        kind_of(bytes)?;
        return Err(WireError::Field("obstacle count"));
    }
    let mut r = open(bytes, Kind::Snapshot, SNAPSHOT_FIXED + n * OBSTACLE_LEN)?;
    let seq = r.u64();
    let sent_ns = r.u64();
    let evaluated_ns = r.u64();
    let frame_seq = r.u32();
    let frame_arrival_ns = r.u64();
    let twist_ns = r.u64();
    let bits = r.u8();
    let twist = Twist::new(
        r.finite("twist.vx")?,
        r.finite("twist.vy")?,
        r.finite("twist.wz")?,
    );
    let path_length_m = r.finite("threat.path_length")?;
    let ttc_s = r.f64();
    let approach_speed_mps = r.finite("threat.approach_speed")?;
    let contact = Point2::new(r.finite("threat.contact")?, r.finite("threat.contact")?);
    let direction = Vector2::new(r.finite("threat.direction")?, r.finite("threat.direction")?);
    let point = Point2::new(r.finite("threat.point")?, r.finite("threat.point")?);
    // A presence that is not a number is passed on: the loop turns it into FAULT,
    // exactly as on the robot.
    let presence = r.f64();
    let stamp_ns = r.u64();
    let sensor = r.u8();
    let threat = (bits & HAS_THREAT != 0).then_some(Threat {
        path_length_m,
        ttc_s,
        approach_speed_mps,
        contact,
        direction,
        point,
        sensor,
        stamp_ns,
        in_contact: bits & IN_CONTACT != 0,
        held: bits & HELD != 0,
        presence,
    });
    let mut obstacles = ObstacleSet {
        seq: r.u64(),
        stamp_ns: evaluated_ns,
        range_seq: r.u32(),
        count: u32::from(r.u8()),
        ..ObstacleSet::default()
    };
    for slot in &mut obstacles.obstacles[..n] {
        *slot = Obstacle {
            sensor: r.u8(),
            in_path: r.u8(),
            in_contact: r.u8(),
            reserved: 0,
            range_m: r.f32(),
            x_m: r.f32(),
            y_m: r.f32(),
            path_length_m: r.f32(),
            ttc_s: r.f32(),
        };
    }
    Ok(RobotFrame {
        seq,
        sent_ns,
        snapshot: Snapshot {
            threat,
            evaluated_ns,
            frame_seq,
            frame_arrival_ns,
            twist_ns,
            link_up: bits & LINK_UP != 0,
            twist_refused: bits & TWIST_REFUSED != 0,
            link_rx_ns: 0,
        },
        twist,
        obstacles,
    })
}

/// Encodes a command.
pub fn encode_command(c: &Command) -> [u8; COMMAND_LEN] {
    let mut buf = [0; COMMAND_LEN];
    let mut w = Writer::new(&mut buf, Kind::Command);
    w.u64(c.seq);
    w.u64(c.stamp_ns);
    w.f64(c.twist.vx);
    w.f64(c.twist.vy);
    w.f64(c.twist.wz);
    buf
}

/// Decodes a command; a twist that is not finite is refused.
pub fn decode_command(bytes: &[u8]) -> Result<Command, WireError> {
    let mut r = open(bytes, Kind::Command, COMMAND_LEN)?;
    Ok(Command {
        seq: r.u64(),
        stamp_ns: r.u64(),
        twist: Twist::new(
            r.finite("command.vx")?,
            r.finite("command.vy")?,
            r.finite("command.wz")?,
        ),
    })
}

/// Encodes a clock request (`id`, `t1`).
pub fn encode_clock_request(id: u64, t1: u64) -> [u8; CLOCK_REQUEST_LEN] {
    let mut buf = [0; CLOCK_REQUEST_LEN];
    let mut w = Writer::new(&mut buf, Kind::ClockRequest);
    w.u64(id);
    w.u64(t1);
    buf
}

/// Decodes a clock request into (`id`, `t1`).
pub fn decode_clock_request(bytes: &[u8]) -> Result<(u64, u64), WireError> {
    let mut r = open(bytes, Kind::ClockRequest, CLOCK_REQUEST_LEN)?;
    Ok((r.u64(), r.u64()))
}

/// Encodes a clock reply.
pub fn encode_clock_reply(s: &ClockSample) -> [u8; CLOCK_REPLY_LEN] {
    let mut buf = [0; CLOCK_REPLY_LEN];
    let mut w = Writer::new(&mut buf, Kind::ClockReply);
    for v in [s.id, s.t1, s.t2, s.t3] {
        w.u64(v);
    }
    buf
}

/// Decodes a clock reply.
pub fn decode_clock_reply(bytes: &[u8]) -> Result<ClockSample, WireError> {
    let mut r = open(bytes, Kind::ClockReply, CLOCK_REPLY_LEN)?;
    Ok(ClockSample {
        id: r.u64(),
        t1: r.u64(),
        t2: r.u64(),
        t3: r.u64(),
    })
}

/// Encodes the loop statistics.
pub fn encode_stats(s: &LoopStats) -> [u8; STATS_LEN] {
    let mut buf = [0; STATS_LEN];
    let mut w = Writer::new(&mut buf, Kind::Stats);
    for v in [
        s.stamp_ns,
        s.ticks,
        s.missed_ticks,
        s.frames_accepted,
        s.frames_rejected,
        s.rejected_crc,
        s.rejected_length,
        s.rejected_version,
        s.rejected_cobs,
        s.reconnects,
        s.stale_events,
        s.frames_dropped,
        s.twists_refused,
        s.commands_refused,
    ] {
        w.u64(v);
    }
    for h in &s.histograms {
        for v in [h.count, h.p50_ns, h.p99_ns, h.p999_ns, h.max_ns] {
            w.u64(v);
        }
    }
    w.u8(s.rt);
    w.u8(s.serial_up);
    buf
}

/// Decodes the loop statistics.
pub fn decode_stats(bytes: &[u8]) -> Result<LoopStats, WireError> {
    let mut r = open(bytes, Kind::Stats, STATS_LEN)?;
    let mut s = LoopStats {
        stamp_ns: r.u64(),
        ticks: r.u64(),
        missed_ticks: r.u64(),
        frames_accepted: r.u64(),
        frames_rejected: r.u64(),
        rejected_crc: r.u64(),
        rejected_length: r.u64(),
        rejected_version: r.u64(),
        rejected_cobs: r.u64(),
        reconnects: r.u64(),
        stale_events: r.u64(),
        frames_dropped: r.u64(),
        twists_refused: r.u64(),
        commands_refused: r.u64(),
        ..LoopStats::default()
    };
    for h in &mut s.histograms {
        *h = Percentiles {
            count: r.u64(),
            p50_ns: r.u64(),
            p99_ns: r.u64(),
            p999_ns: r.u64(),
            max_ns: r.u64(),
        };
    }
    s.rt = r.u8();
    s.serial_up = r.u8();
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> RobotFrame {
        let mut obstacles = ObstacleSet {
            seq: 41,
            stamp_ns: 5_000,
            range_seq: 9,
            count: 2,
            ..ObstacleSet::default()
        };
        obstacles.obstacles[0] = Obstacle {
            sensor: 1,
            in_path: 1,
            in_contact: 0,
            reserved: 0,
            range_m: 1.25,
            x_m: 1.5,
            y_m: -0.25,
            path_length_m: 1.0,
            ttc_s: 2.0,
        };
        obstacles.obstacles[1].sensor = 7;
        RobotFrame {
            seq: 3,
            sent_ns: 6_000,
            snapshot: Snapshot {
                threat: Some(Threat {
                    path_length_m: 1.0,
                    ttc_s: 2.0,
                    approach_speed_mps: 0.5,
                    contact: Point2::new(0.293, 0.0),
                    direction: Vector2::x(),
                    point: Point2::new(1.5, -0.25),
                    sensor: 1,
                    stamp_ns: 4_000,
                    in_contact: false,
                    held: true,
                    presence: 0.75,
                }),
                evaluated_ns: 5_000,
                frame_seq: 9,
                frame_arrival_ns: 4_500,
                twist_ns: 4_800,
                link_up: true,
                twist_refused: false,
                link_rx_ns: 0,
            },
            twist: Twist::new(0.5, 0.0, 0.1),
            obstacles,
        }
    }

    #[test]
    fn a_frame_round_trips() {
        let f = frame();
        let mut buf = [0; SNAPSHOT_MAX];
        let n = encode_frame(&f, &mut buf);
        assert_eq!(n, SNAPSHOT_FIXED + 2 * OBSTACLE_LEN);
        let back = decode_frame(&buf[..n]).unwrap();
        assert_eq!(back, f);
        let none = RobotFrame {
            snapshot: Snapshot {
                threat: None,
                ..f.snapshot
            },
            obstacles: ObstacleSet {
                count: 0,
                obstacles: Default::default(),
                ..f.obstacles
            },
            ..f
        };
        let n = encode_frame(&none, &mut buf);
        assert_eq!(n, SNAPSHOT_FIXED);
        assert_eq!(decode_frame(&buf[..n]).unwrap(), none);
    }

    /// A failing test here means a protocol change: bump [`VERSION`].
    #[test]
    fn golden_bytes_of_the_small_messages() {
        let c = Command {
            seq: 1,
            stamp_ns: 2,
            twist: Twist::new(1.0, 0.0, -0.5),
        };
        let bytes = encode_command(&c);
        let mut golden = vec![
            b'h', b'R', 2, 2, 1, 0, 0, 0, 0, 0, 0, 0, 2, 0, 0, 0, 0, 0, 0, 0,
        ];
        golden.extend_from_slice(&1.0f64.to_le_bytes());
        golden.extend_from_slice(&0.0f64.to_le_bytes());
        golden.extend_from_slice(&(-0.5f64).to_le_bytes());
        assert_eq!(bytes.to_vec(), golden);
        assert_eq!(decode_command(&bytes).unwrap(), c);
        assert_eq!(
            encode_clock_request(7, 0x0102).to_vec(),
            [
                b'h', b'R', 2, 3, 7, 0, 0, 0, 0, 0, 0, 0, 2, 1, 0, 0, 0, 0, 0, 0
            ]
        );
        let s = ClockSample {
            id: 1,
            t1: 2,
            t2: 3,
            t3: 4,
        };
        assert_eq!(decode_clock_reply(&encode_clock_reply(&s)).unwrap(), s);
        let mut stats = LoopStats {
            ticks: 1000,
            twists_refused: 5,
            commands_refused: 6,
            rt: 3,
            ..LoopStats::default()
        };
        stats.histograms[2].p99_ns = 77;
        assert_eq!(decode_stats(&encode_stats(&stats)).unwrap(), stats);
        let mut buf = [0; SNAPSHOT_MAX];
        let n = encode_frame(&frame(), &mut buf);
        assert_eq!(&buf[..4], [b'h', b'R', 2, 1]);
        assert_eq!(n, 221);
    }

    #[test]
    fn foreign_truncated_and_trailing_bytes_are_refused() {
        let mut buf = [0; SNAPSHOT_MAX];
        let n = encode_frame(&frame(), &mut buf);
        assert!(matches!(
            decode_frame(&buf[..n - 1]),
            Err(WireError::Length { .. })
        ));
        let mut long = buf[..n].to_vec();
        long.push(0);
        assert!(matches!(decode_frame(&long), Err(WireError::Length { .. })));
        assert_eq!(decode_frame(b"GET / HTTP/1.1"), Err(WireError::NotOurs));
        assert_eq!(decode_frame(&[]), Err(WireError::NotOurs));
        let mut other = buf;
        other[2] = 9;
        assert_eq!(decode_frame(&other[..n]), Err(WireError::Version(9)));
        let cmd = encode_command(&Command::default());
        assert!(matches!(
            decode_frame(&cmd),
            Err(WireError::Kind {
                got: 2,
                expected: 1
            })
        ));
        let mut many = buf;
        many[SNAPSHOT_FIXED - 1] = 200;
        assert_eq!(
            decode_frame(&many[..n]),
            Err(WireError::Field("obstacle count"))
        );
        // A twist that is not a number never reaches the haptic loop.
        let mut bad = encode_command(&Command::default());
        bad[20..28].copy_from_slice(&f64::NAN.to_le_bytes());
        assert_eq!(decode_command(&bad), Err(WireError::Field("command.vx")));
        let mut nan = buf;
        let at = HEADER + 8 * 5 + 4 + 1 + 3 * 8;
        nan[at..at + 8].copy_from_slice(&f64::INFINITY.to_le_bytes());
        assert_eq!(
            decode_frame(&nan[..n]),
            Err(WireError::Field("threat.path_length"))
        );
    }

    #[test]
    fn arbitrary_bytes_never_panic() {
        let mut seed = 0x9e37_79b9_7f4a_7c15u64;
        let mut buf = [0u8; SNAPSHOT_MAX + 8];
        for round in 0..20_000 {
            for b in buf.iter_mut() {
                seed ^= seed << 13;
                seed ^= seed >> 7;
                seed ^= seed << 17;
                *b = seed as u8;
            }
            buf[..4].copy_from_slice(&[b'h', b'R', VERSION, (round % 6) as u8]);
            let n = round % buf.len();
            let _ = decode_frame(&buf[..n]);
            let _ = decode_command(&buf[..n]);
            let _ = decode_clock_reply(&buf[..n]);
            let _ = decode_clock_request(&buf[..n]);
            let _ = decode_stats(&buf[..n]);
        }
    }
}
