//! The runner as its own child processes: the publisher and subscriber of the
//! shared-memory-against-UDP comparison, and the force subscriber of the
//! frame-to-force latency. Each prints `ready …` on stdout once it can receive, and
//! its results as lines at the end (a histogram as base64, or one line per event).

use crate::stats;
use anyhow::{Context, Result, bail};
use hapticd::ipc::Ipc;
use hapticd::time::monotonic_ns;
use ipc_types::force::ForceSample;
use std::io::Write;
use std::net::UdpSocket;
use std::time::Duration;

/// How a subscriber waits for the next sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Poll {
    /// Busy-polls: a non-blocking receive in a tight loop, from [`SPIN_AHEAD_NS`]
    /// before each expected sample (the publisher's period after the last one's
    /// stamp); sleeps to that point after every sample, so a SCHED_FIFO spinner never
    /// runs into the kernel's real-time throttling.
    Spin,
    /// A non-blocking receive, then `std::thread::sleep(100 µs)` when nothing came,
    /// as `hapticd listen` waits.
    Sleep100,
    /// A non-blocking receive, then a 20 µs sleep with 1 ns timer slack.
    Sleep20,
}

impl Poll {
    /// The name used on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Self::Spin => "spin",
            Self::Sleep100 => "sleep100",
            Self::Sleep20 => "sleep20",
        }
    }

    /// The poll of a command-line name.
    pub fn parse(s: &str) -> Result<Self> {
        Ok(match s {
            "spin" => Self::Spin,
            "sleep100" => Self::Sleep100,
            "sleep20" => Self::Sleep20,
            _ => bail!("unknown poll {s:?}: spin, sleep100 or sleep20"),
        })
    }

    fn setup(self) {
        if self == Self::Sleep20 {
            let _ = hapticd::rt::minimal_timer_slack();
        }
    }

    fn idle(self) {
        match self {
            Self::Spin => std::hint::spin_loop(),
            Self::Sleep100 => std::thread::sleep(Duration::from_micros(100)),
            Self::Sleep20 => std::thread::sleep(Duration::from_micros(20)),
        }
    }
}

/// How long before the next expected sample a [`Poll::Spin`] subscriber starts
/// spinning (ns): more than this machine's wake-up latency under SCHED_FIFO.
pub const SPIN_AHEAD_NS: u64 = 300_000;

/// The period of the publishers (ns): 1 kHz.
pub const PERIOD_NS: u64 = 1_000_000;

/// SCHED_FIFO priority of the children with `--fifo`: a real-time driver's.
pub const CHILD_FIFO_PRIORITY: u8 = 70;

/// Asks for SCHED_FIFO for the calling thread when `fifo`; whether it was granted.
pub fn realtime(fifo: bool) -> bool {
    fifo && hapticd::rt::set_fifo(CHILD_FIFO_PRIORITY).is_ok()
}

/// The bytes of a `ForceSample` on UDP: its 64-byte `#[repr(C)]` layout, written
/// field by field (little-endian) so no padding byte is read.
pub fn encode_sample(s: &ForceSample) -> [u8; 64] {
    let mut b = [0u8; 64];
    b[0..8].copy_from_slice(&s.seq.to_le_bytes());
    b[8..16].copy_from_slice(&s.stamp_ns.to_le_bytes());
    for (i, f) in s.force_n.iter().enumerate() {
        b[16 + 4 * i..20 + 4 * i].copy_from_slice(&f.to_le_bytes());
    }
    b[28..32].copy_from_slice(&s.magnitude_n.to_le_bytes());
    b[32..36].copy_from_slice(&s.path_length_m.to_le_bytes());
    b[36..40].copy_from_slice(&s.ttc_s.to_le_bytes());
    b[40..44].copy_from_slice(&s.approach_speed_mps.to_le_bytes());
    b[44] = s.threat_sensor;
    b[45] = s.law;
    b[46..48].copy_from_slice(&s.flags.to_le_bytes());
    b[48..52].copy_from_slice(&s.range_seq.to_le_bytes());
    b[56..64].copy_from_slice(&s.range_stamp_ns.to_le_bytes());
    b
}

/// The sample of [`encode_sample`].
pub fn decode_sample(b: &[u8; 64]) -> ForceSample {
    let u64_at = |i: usize| u64::from_le_bytes(b[i..i + 8].try_into().unwrap_or([0; 8]));
    let f32_at = |i: usize| f32::from_le_bytes(b[i..i + 4].try_into().unwrap_or([0; 4]));
    ForceSample {
        seq: u64_at(0),
        stamp_ns: u64_at(8),
        force_n: [f32_at(16), f32_at(20), f32_at(24)],
        magnitude_n: f32_at(28),
        path_length_m: f32_at(32),
        ttc_s: f32_at(36),
        approach_speed_mps: f32_at(40),
        threat_sensor: b[44],
        law: b[45],
        flags: u16::from_le_bytes([b[46], b[47]]),
        range_seq: u32::from_le_bytes([b[48], b[49], b[50], b[51]]),
        range_stamp_ns: u64_at(56),
    }
}

/// A sample like the daemon's, numbered `seq`, stamped now.
fn sample(seq: u64) -> ForceSample {
    ForceSample {
        seq,
        stamp_ns: monotonic_ns(),
        force_n: [-2.5, 0.1, 0.0],
        magnitude_n: 2.502,
        path_length_m: 0.9,
        ttc_s: 3.0,
        approach_speed_mps: 0.3,
        threat_sensor: 8,
        law: 1,
        flags: 0,
        range_seq: seq as u32 / 50,
        range_stamp_ns: 0,
    }
}

fn say(line: &str) {
    let mut out = std::io::stdout().lock();
    let _ = writeln!(out, "{line}");
    let _ = out.flush();
}

/// Samples the publishers skip at the start before the subscriber records (the
/// first few cross while connections are still being set up).
pub const WARMUP_SAMPLES: u64 = 20;

/// Publishes `count` samples at `rate_hz` to absolute deadlines: on `<prefix>/force`
/// when `udp_port` is `None`, else as datagrams to `127.0.0.1:port`.
pub fn publisher(
    prefix: &str,
    domain: &str,
    udp_port: Option<u16>,
    count: u64,
    rate_hz: f64,
    fifo: bool,
) -> Result<()> {
    realtime(fifo);
    let period = (1e9 / rate_hz) as u64;
    enum Out {
        // The node must outlive its publisher.
        Shm(
            #[allow(dead_code)] Box<Ipc>,
            Box<hapticd::ipc::Preloaned<ForceSample>>,
        ),
        Udp(UdpSocket),
    }
    let mut out = match udp_port {
        None => {
            let ipc = Ipc::open(prefix, domain, "bench-shm-pub")?;
            // As the daemon's loop does: the next sample is loaned after each send.
            let p = hapticd::ipc::Preloaned::new(ipc.force_publisher()?);
            Out::Shm(Box::new(ipc), Box::new(p))
        }
        Some(port) => {
            let s = UdpSocket::bind("127.0.0.1:0")?;
            s.connect(("127.0.0.1", port))?;
            Out::Udp(s)
        }
    };
    let mut deadline = monotonic_ns() + period;
    let mut cost = stats::histogram();
    for seq in 1..=count {
        hapticd::rt::sleep_until(deadline);
        deadline += period;
        let s = sample(seq);
        let sent = match &mut out {
            Out::Shm(_, p) => {
                p.send(s)?;
                let sent = monotonic_ns();
                p.prepare();
                sent
            }
            Out::Udp(sock) => {
                let _ = sock.send(&encode_sample(&s))?;
                monotonic_ns()
            }
        };
        if seq > WARMUP_SAMPLES {
            stats::record(&mut cost, sent - s.stamp_ns);
        }
    }
    // What the send call itself took, stamp to return.
    say(&format!("send {}", stats::to_base64(&cost)));
    Ok(())
}

/// Receives until sample `count` came or `timeout_s` passed, and prints the
/// publish-to-receive histogram (`hist BASE64`) and `received N lost M`.
pub fn subscriber(
    prefix: &str,
    domain: &str,
    udp: bool,
    count: u64,
    poll: Poll,
    timeout_s: f64,
    fifo: bool,
) -> Result<()> {
    let granted = realtime(fifo);
    poll.setup();
    struct Tally {
        hist: hdrhistogram::Histogram<u64>,
        received: u64,
        last: u64,
    }
    impl Tally {
        fn take(&mut self, s: ForceSample, now: u64, poll: Poll) {
            if poll == Poll::Spin {
                hapticd::rt::sleep_until((s.stamp_ns + PERIOD_NS).saturating_sub(SPIN_AHEAD_NS));
            }
            if s.seq > WARMUP_SAMPLES {
                stats::record(&mut self.hist, now.saturating_sub(s.stamp_ns));
            }
            self.received += 1;
            self.last = self.last.max(s.seq);
        }
    }
    let mut t = Tally {
        hist: stats::histogram(),
        received: 0,
        last: 0,
    };
    let end = monotonic_ns() + (timeout_s * 1e9) as u64;
    if udp {
        let sock = UdpSocket::bind("127.0.0.1:0")?;
        sock.set_nonblocking(true)?;
        say(&format!(
            "ready {} fifo={granted}",
            sock.local_addr()?.port()
        ));
        let mut buf = [0u8; 64];
        while t.last < count && monotonic_ns() < end {
            match sock.recv(&mut buf) {
                Ok(64) => {
                    let now = monotonic_ns();
                    t.take(decode_sample(&buf), now, poll);
                }
                Ok(_) => {}
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => poll.idle(),
                Err(e) => return Err(e).context("udp recv"),
            }
        }
    } else {
        let ipc = Ipc::open(prefix, domain, "bench-shm-sub")?;
        let sub = ipc.force_subscriber()?;
        say(&format!("ready 0 fifo={granted}"));
        while t.last < count && monotonic_ns() < end {
            match sub.receive() {
                Ok(Some(s)) => {
                    let now = monotonic_ns();
                    t.take(*s, now, poll);
                }
                Ok(None) => poll.idle(),
                Err(e) => bail!("receive: {e:?}"),
            }
        }
    }
    say(&format!("hist {}", stats::to_base64(&t.hist)));
    say(&format!(
        "received {} lost {}",
        t.received,
        count.saturating_sub(t.received)
    ));
    Ok(())
}

/// Subscribes to `<prefix>/force` for `secs` and prints `seq RANGE_SEQ RECV_NS` for
/// the first sample of every new `range_seq` after the first one it sees (which may
/// come from the history, long after its frame).
pub fn force_watch(prefix: &str, domain: &str, poll: Poll, secs: f64, fifo: bool) -> Result<()> {
    let granted = realtime(fifo);
    poll.setup();
    let ipc = Ipc::open(prefix, domain, "bench-latency-sub")?;
    ipc.cleanup_dead_nodes();
    let sub = ipc.force_subscriber()?;
    say(&format!("ready 0 fifo={granted}"));
    let end = monotonic_ns() + (secs * 1e9) as u64;
    let mut last: Option<u32> = None;
    let mut lines = Vec::with_capacity(1 << 16);
    let (mut samples, mut gaps, mut prev_seq) = (0u64, 0u64, 0u64);
    while monotonic_ns() < end {
        match sub.receive() {
            Ok(Some(s)) => {
                let now = monotonic_ns();
                samples += 1;
                if prev_seq != 0 && s.seq != prev_seq + 1 {
                    gaps += 1;
                }
                prev_seq = s.seq;
                if last.is_some_and(|l| l != s.range_seq) {
                    lines.push((s.range_seq, now));
                }
                last = Some(s.range_seq);
            }
            Ok(None) => poll.idle(),
            Err(e) => bail!("receive: {e:?}"),
        }
    }
    for (r, t) in lines {
        say(&format!("frame {r} {t}"));
    }
    say(&format!("samples {samples} gaps {gaps}"));
    Ok(())
}
