//! Shared memory against UDP on loopback (SPEC §14): the same 64-byte `ForceSample`,
//! the same pair of processes (the runner started twice as a child: a publisher and
//! a subscriber), the same 1 kHz rate, publish-to-receive from CLOCK_MONOTONIC
//! stamps in the payload. Runs A B A B, for two receive strategies applied alike to
//! both transports: a busy poll, and a 100 µs sleep between empty polls as
//! `hapticd listen` does.

use crate::Ctx;
use crate::child::{Poll, WARMUP_SAMPLES};
use crate::report::{Row, Section, times};
use crate::scene::Scene;
use crate::stats::{self, Pcts, ratio};
use anyhow::{Context, Result, bail};
use hdrhistogram::Histogram;
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};

/// How long and how often.
#[derive(Debug, Clone, Copy)]
pub struct Options {
    /// Seconds per run.
    pub secs: f64,
    /// Rounds of A B.
    pub rounds: u32,
}

impl Options {
    /// The durations of a full or a quick run.
    pub fn new(quick: bool) -> Self {
        if quick {
            Self {
                secs: 2.0,
                rounds: 2,
            }
        } else {
            Self {
                secs: 5.0,
                rounds: 4,
            }
        }
    }
}

/// One run's histogram, lost samples, and whether the subscriber got SCHED_FIFO.
type RunResult = (Histogram<u64>, u64, bool, Histogram<u64>);

fn one_run(ctx: &Ctx, udp: bool, poll: Poll, count: u64) -> Result<RunResult> {
    let scene = Scene::new("shmudp", &ctx.hapticd)?;
    let transport = if udp { "udp" } else { "shm" };
    let fifo: &[&str] = if poll == Poll::Spin { &["--fifo"] } else { &[] };
    let mut sub = Command::new(&ctx.self_exe)
        .args([
            "child",
            "sub",
            "--transport",
            transport,
            "--poll",
            poll.name(),
        ])
        .args(fifo)
        .args(["--prefix", &scene.prefix, "--domain", &scene.domain])
        .args(["--count", &count.to_string()])
        .stdout(Stdio::piped())
        .stdin(Stdio::null())
        .spawn()
        .context("start the subscriber child")?;
    let mut out = BufReader::new(sub.stdout.take().context("stdout")?);
    let mut line = String::new();
    out.read_line(&mut line)?;
    let port: u16 = line
        .strip_prefix("ready ")
        .and_then(|p| p.split_whitespace().next())
        .and_then(|p| p.parse().ok())
        .with_context(|| format!("subscriber said {line:?}"))?;
    let granted = line.contains("fifo=true");
    let mut publisher = Command::new(&ctx.self_exe);
    publisher
        .args(["child", "pub", "--transport", transport])
        .args(["--prefix", &scene.prefix, "--domain", &scene.domain])
        .args(["--count", &count.to_string(), "--port", &port.to_string()])
        .args(fifo)
        .stdin(Stdio::null());
    let published = publisher
        .stderr(Stdio::inherit())
        .output()
        .context("run the publisher child")?;
    if !published.status.success() {
        let _ = sub.kill();
        let _ = sub.wait();
        bail!("publisher child failed: {}", published.status);
    }
    let send = String::from_utf8_lossy(&published.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("send ").map(stats::from_base64))
        .context("no send cost from the publisher")??;
    let mut hist = None;
    let mut lost = 0;
    for l in out.lines() {
        let l = l?;
        if let Some(b) = l.strip_prefix("hist ") {
            hist = Some(stats::from_base64(b)?);
        } else if let Some(rest) = l.strip_prefix("received ") {
            lost = rest
                .split_whitespace()
                .nth(2)
                .and_then(|v| v.parse().ok())
                .unwrap_or(0);
        }
    }
    let _ = sub.wait();
    drop(scene);
    Ok((
        hist.context("no histogram from the subscriber")?,
        lost,
        granted,
        send,
    ))
}

/// Runs the comparison.
pub fn run(ctx: &Ctx, o: Options) -> Result<Section> {
    let mut section = Section {
        title: "Shared memory against UDP on loopback".into(),
        ..Section::default()
    };
    let count = (o.secs * 1000.0) as u64 + WARMUP_SAMPLES;
    for poll in [Poll::Spin, Poll::Sleep100] {
        let (mut shm, mut udp) = (stats::histogram(), stats::histogram());
        let (mut shm_lost, mut udp_lost) = (0, 0);
        let (mut shm_send, mut udp_send) = (stats::histogram(), stats::histogram());
        let mut all_fifo = true;
        for round in 0..o.rounds {
            for is_udp in [false, true] {
                crate::progress(format!(
                    "shm-vs-udp: {} poll, round {}/{}, {}",
                    poll.name(),
                    round + 1,
                    o.rounds,
                    if is_udp { "UDP" } else { "iceoryx2" }
                ));
                let (h, lost, granted, send) = one_run(ctx, is_udp, poll, count)?;
                let send_total = if is_udp { &mut udp_send } else { &mut shm_send };
                send_total
                    .add(&send)
                    .map_err(|e| anyhow::anyhow!("{e:?}"))?;
                all_fifo &= granted;
                if is_udp {
                    udp.add(&h).map_err(|e| anyhow::anyhow!("{e:?}"))?;
                    udp_lost += lost;
                } else {
                    shm.add(&h).map_err(|e| anyhow::anyhow!("{e:?}"))?;
                    shm_lost += lost;
                }
            }
        }
        let (s, u) = (Pcts::of(&shm), Pcts::of(&udp));
        let what = match poll {
            Poll::Spin if all_fifo => "busy poll, SCHED_FIFO",
            Poll::Spin => "busy poll, SCHED_FIFO refused",
            _ => "100 µs sleep poll, as `hapticd listen`",
        };
        let r50 = ratio(u.p50, s.p50);
        let fmt = |p: &Pcts| format!("p50 {:.1} µs, p99 {:.1} µs", p.p50 / 1e3, p.p99 / 1e3);
        if poll == Poll::Spin {
            section.rows.push(Row::new(
                format!("shm vs UDP publish→receive, ForceSample 64 B at 1 kHz ({what})"),
                format!("iceoryx2 {}", fmt(&s)),
                format!("UDP {}", fmt(&u)),
                format!(
                    "UDP/shm p50 {}, p99 {}",
                    times(r50),
                    times(ratio(u.p99, s.p99))
                ),
                "shm ≥ 5× lower at p50",
                r50 >= 5.0,
                format!(
                    "iceoryx2's send call alone (write into the loaned sample and deliver; no \
                     system call) takes p50 {:.1} µs here, nearly all of its publish→receive, \
                     against {:.1} µs for UDP's send, which already includes the kernel's delivery \
                     to the socket: at 1 kHz the caches are cold at every send",
                    Pcts::of(&shm_send).p50 / 1e3,
                    Pcts::of(&udp_send).p50 / 1e3
                ),
            ));
        } else {
            section.rows.push(Row::info(
                format!("shm vs UDP publish→receive ({what})"),
                format!("iceoryx2 {}", fmt(&s)),
                format!("UDP {}", fmt(&u)),
                format!(
                    "UDP/shm p50 {}, p99 {}",
                    times(r50),
                    times(ratio(u.p99, s.p99))
                ),
            ));
        }
        section.notes.push(format!(
            "{what}: iceoryx2 {} samples ({} lost), UDP {} samples ({} lost); p50/p99/p99.9/max \
             iceoryx2 {}, UDP {}. Of that, the send call itself (stamp to its return, in the \
             publisher): iceoryx2 {}, UDP {}.",
            s.count,
            shm_lost,
            u.count,
            udp_lost,
            s.us(),
            u.us(),
            Pcts::of(&shm_send).us(),
            Pcts::of(&udp_send).us()
        ));
    }
    section.notes.insert(
        0,
        format!(
            "A publisher process sends {count} `ForceSample`s (64 bytes) at 1 kHz to absolute \
             deadlines, stamping CLOCK_MONOTONIC just before the send (iceoryx2: write into the sample \
             loaned after the previous send, as the daemon's loop does (`ipc::Preloaned`), and send, \
             on a service with the daemon's QoS; UDP: encode the same 64 bytes, `send` on a connected \
             socket to 127.0.0.1). A subscriber process stamps on receipt; the first {WARMUP_SAMPLES} \
             are not counted. Both are `hapticd-bench child` processes. \
             {} rounds of iceoryx2 then UDP, {} s each, per receive strategy.",
            o.rounds, o.secs
        ),
    );
    section.notes.insert(
        1,
        format!(
            "Receive strategy, the same for both transports: `busy poll` is a non-blocking receive in \
             a tight loop (iceoryx2 `Subscriber::receive`, UDP `recv` on a non-blocking socket) from \
             {} µs before each expected sample (the last sample's stamp plus 1 ms) until it comes, \
             publisher and subscriber both under SCHED_FIFO {} as a real-time driver would run (a \
             spinner under the normal scheduler is preempted for whole time slices by the other \
             processes of a shared machine, and one that spins without pause runs into the kernel's \
             real-time throttling); `100 µs sleep poll` sleeps 100 µs after every empty poll under \
             the normal scheduler, as `hapticd listen` does, so both transports are dominated by the \
             sleep and the ratio tends to 1. The goal is judged on the busy poll, which measures the \
             transports rather than the sleep.",
            crate::child::SPIN_AHEAD_NS / 1000,
            crate::child::CHILD_FIFO_PRIORITY
        ),
    );
    section.commands.push(format!(
        "{} child sub --transport shm|udp --poll spin|sleep100 --prefix P --domain D --count {count}",
        ctx.self_exe.display()
    ));
    section.commands.push(format!(
        "{} child pub --transport shm|udp --prefix P --domain D --count {count} --port PORT",
        ctx.self_exe.display()
    ));
    Ok(section)
}
