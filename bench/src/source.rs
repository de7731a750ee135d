//! What feeds the daemon under test. Today: RANGE frames of a wall written by the
//! bench to a pseudo-terminal at a fixed rate (as `hapticd feed` does), and a twist
//! published on `<prefix>/twist` at 50 Hz. The simulator (`source.ranges = "sim"`)
//! replaces both later: [`Source::open`] is the one place to switch, and
//! [`Source::describe`] names the source in every row it drives.
//!
//! The pseudo-terminal is reached through a symlink in the scene's folder, so the
//! soak can unplug the device and plug a new one in under the same name.

use crate::scene::{Pty, Scene, point};
use anyhow::{Context, Result};
use hapticd::cli::feed::wall_frame;
use hapticd::ipc::Ipc;
use hapticd::time::monotonic_ns;
use ipc_types::twist::TwistSample;
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::Duration;

/// Which source drives the daemon.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SourceKind {
    /// Wall frames written to a pseudo-terminal at this rate (Hz), with a small
    /// random jitter on the period so frames land at every phase of the tick.
    PtyFeed {
        /// Frames per second.
        rate_hz: f64,
    },
}

/// The distance of the wall ahead (m) and the forward speed (m/s): a threat that
/// the linear law pushes back on with about 3 N.
pub const WALL_M: f64 = 1.2;
/// Forward speed of the published twist (m/s).
pub const SPEED_MPS: f64 = 0.3;

/// Where the frames go and what was written when.
struct Link {
    pty: Option<Pty>,
    writer: Option<std::fs::File>,
}

/// A running source.
pub struct Source {
    kind: SourceKind,
    link_path: PathBuf,
    link: Arc<Mutex<Link>>,
    inject: Arc<Mutex<Vec<u8>>>,
    stop: Arc<AtomicBool>,
    nan_twist: Arc<AtomicBool>,
    twist_paused: Arc<AtomicBool>,
    /// Frames written so far.
    pub frames: Arc<AtomicU64>,
    /// `(seq, CLOCK_MONOTONIC ns just before the write)` of every frame written.
    pub writes: Arc<Mutex<Vec<(u16, u64)>>>,
    threads: Vec<std::thread::JoinHandle<()>>,
    prefix: String,
    domain: String,
}

impl Source {
    /// Prepares a source for `scene`; nothing is written until [`Source::start`].
    pub fn open(kind: SourceKind, scene: &Scene) -> Result<Self> {
        let link_path = scene.dir.join("ttyRing");
        let pty = Pty::open()?;
        point(&link_path, &pty.path)?;
        let writer = pty.writer()?;
        Ok(Self {
            kind,
            link_path,
            link: Arc::new(Mutex::new(Link {
                pty: Some(pty),
                writer: Some(writer),
            })),
            inject: Arc::new(Mutex::new(Vec::new())),
            stop: Arc::new(AtomicBool::new(false)),
            nan_twist: Arc::new(AtomicBool::new(false)),
            twist_paused: Arc::new(AtomicBool::new(false)),
            frames: Arc::new(AtomicU64::new(0)),
            writes: Arc::new(Mutex::new(Vec::new())),
            threads: Vec::new(),
            prefix: scene.prefix.clone(),
            domain: scene.domain.clone(),
        })
    }

    /// The serial port the daemon's configuration names.
    pub fn port(&self) -> &std::path::Path {
        &self.link_path
    }

    /// What the rows say drove the daemon.
    pub fn describe(&self) -> String {
        match self.kind {
            SourceKind::PtyFeed { rate_hz } => format!("pty feed at {rate_hz:.0} Hz"),
        }
    }

    /// Starts writing frames and publishing the twist.
    pub fn start(&mut self) -> Result<()> {
        let SourceKind::PtyFeed { rate_hz } = self.kind;
        let period_ns = (1e9 / rate_hz.clamp(0.1, 1000.0)) as u64;
        let (link, inject, stop, frames, writes) = (
            Arc::clone(&self.link),
            Arc::clone(&self.inject),
            Arc::clone(&self.stop),
            Arc::clone(&self.frames),
            Arc::clone(&self.writes),
        );
        self.threads.push(
            std::thread::Builder::new()
                .name("bench-feed".into())
                .spawn(move || {
                    let mut seq = 0u16;
                    let mut rng = crate::fuzz::Rng::new(0x5eed);
                    let mut next = monotonic_ns();
                    while !stop.load(Ordering::Relaxed) {
                        let extra =
                            std::mem::take(&mut *inject.lock().unwrap_or_else(|e| e.into_inner()));
                        let frame = wall_frame(seq, WALL_M);
                        if let Ok(mut l) = link.lock()
                            && let Some(w) = l.writer.as_mut()
                        {
                            let mut t = 0;
                            let written = (|| {
                                if !extra.is_empty() {
                                    w.write_all(&extra)?;
                                }
                                t = monotonic_ns();
                                w.write_all(&frame)
                            })();
                            match written {
                                Ok(()) => {
                                    if let Ok(mut v) = writes.lock() {
                                        v.push((seq, t));
                                    }
                                    frames.fetch_add(1, Ordering::Relaxed);
                                    seq = seq.wrapping_add(1);
                                }
                                // The daemon is not reading (not started, or
                                // reconnecting): the frame is lost, as on a real link.
                                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {}
                                Err(_) => l.writer = None,
                            }
                        }
                        // ±20 % jitter around the period, to absolute times.
                        next += period_ns * 4 / 5 + rng.below(period_ns * 2 / 5 + 1);
                        hapticd::rt::sleep_until(next);
                        let now = monotonic_ns();
                        if next + period_ns < now {
                            next = now;
                        }
                    }
                })?,
        );
        let (stop, nan, paused) = (
            Arc::clone(&self.stop),
            Arc::clone(&self.nan_twist),
            Arc::clone(&self.twist_paused),
        );
        let (prefix, domain) = (self.prefix.clone(), self.domain.clone());
        let (ready_tx, ready_rx) = mpsc::channel();
        self.threads.push(
            std::thread::Builder::new()
                .name("bench-twist".into())
                .spawn(move || {
                    // iceoryx2 ports stay on the thread that made them.
                    let publisher = Ipc::open(&prefix, &domain, "bench-base-controller")
                        .and_then(|ipc| ipc.twist_out().map(|p| (ipc, p)));
                    let _ = ready_tx.send(publisher.as_ref().err().map(|e| e.to_string()));
                    let Ok((_ipc, publisher)) = publisher else {
                        return;
                    };
                    while !stop.load(Ordering::Relaxed) {
                        if !paused.load(Ordering::Relaxed) {
                            let vx = if nan.swap(false, Ordering::Relaxed) {
                                f64::NAN
                            } else {
                                SPEED_MPS
                            };
                            let _ = publisher.send(TwistSample {
                                stamp_ns: monotonic_ns(),
                                vx_mps: vx,
                                vy_mps: 0.0,
                                wz_radps: 0.0,
                            });
                        }
                        std::thread::sleep(Duration::from_millis(20));
                    }
                })?,
        );
        match ready_rx.recv_timeout(Duration::from_secs(30)) {
            Ok(None) => Ok(()),
            Ok(Some(e)) => Err(anyhow::anyhow!("twist publisher: {e}")),
            Err(_) => Err(anyhow::anyhow!("twist publisher did not start")),
        }
    }

    /// Writes `bytes` on the link before the next frame.
    pub fn inject(&self, bytes: &[u8]) {
        if let Ok(mut v) = self.inject.lock() {
            v.extend_from_slice(bytes);
        }
    }

    /// The next twist published has v_x = NaN.
    pub fn send_nan_twist(&self) {
        self.nan_twist.store(true, Ordering::Relaxed);
    }

    /// Stops (true) or resumes (false) the twist.
    pub fn pause_twist(&self, paused: bool) {
        self.twist_paused.store(paused, Ordering::Relaxed);
    }

    /// The serial device vanishes: both ends of the pseudo-terminal are closed.
    pub fn unplug(&self) {
        if let Ok(mut l) = self.link.lock() {
            l.writer = None;
            l.pty = None;
        }
    }

    /// A new device appears under the same name.
    pub fn replug(&self) -> Result<()> {
        let pty = Pty::open()?;
        point(&self.link_path, &pty.path)?;
        let writer = pty.writer()?;
        let mut l = self
            .link
            .lock()
            .map_err(|_| anyhow::anyhow!("link lock poisoned"))
            .context("replug")?;
        l.writer = Some(writer);
        l.pty = Some(pty);
        Ok(())
    }
}

impl Drop for Source {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}
