//! Helpers of the robot–operator tests (issue 12 §3): configurations for the two
//! roles, a free loopback port, and test-side iceoryx2 ports: a watch of `<prefix>/force`
//! and of `<prefix>/command`, and a publisher of `<prefix>/command` standing in for
//! `hapticd-omega`'s rate control.

use super::daemon::Scene;
use hapticd::ipc::Ipc;
use ipc_types::force::ForceSample;
use ipc_types::stats::LoopStats;
use ipc_types::twist::TwistSample;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// Writes `<scene>/<name>.toml`: this scene's services, reports every 0.5 s, the
/// simulator as the source (the corridor, driven by the virtual operator), and
/// `remote` as the `[remote]` table's body; returns its path.
pub fn config(scene: &Scene, name: &str, remote: &str, extra: &str) -> PathBuf {
    let text = format!(
        "[ipc]\nprefix = \"{}\"\ndomain = \"{}\"\n\n[telemetry]\nreport_every = 0.5\n\n{extra}\n\n[remote]\n{remote}\n",
        scene.prefix, scene.domain
    );
    let path = scene.dir.join(format!("{name}.toml"));
    std::fs::write(&path, text).unwrap();
    path
}

/// Samples gathered by a thread from one iceoryx2 service.
pub struct Watch<T> {
    samples: Arc<Mutex<Vec<T>>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl<T: Copy + Send + 'static> Watch<T> {
    /// Everything gathered so far.
    pub fn all(&self) -> Vec<T> {
        self.samples.lock().unwrap().clone()
    }

    /// Waits until `pred` holds for the samples gathered so far; panics with `what`
    /// after `patience`.
    pub fn until(&self, what: &str, patience: Duration, pred: impl Fn(&[T]) -> bool) -> Vec<T> {
        let until = Instant::now() + patience;
        loop {
            let all = self.all();
            if pred(&all) {
                return all;
            }
            assert!(Instant::now() < until, "{what}: not within {patience:?}");
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl<T> Drop for Watch<T> {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Starts a thread gathering every sample of the subscriber `open` makes (iceoryx2
/// ports stay on the thread that made them).
macro_rules! watch {
    ($prefix:expr, $domain:expr, $open:path) => {{
        let samples = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, st) = (Arc::clone(&samples), Arc::clone(&stop));
        let (prefix, domain) = ($prefix.to_owned(), $domain.to_owned());
        let handle = std::thread::spawn(move || {
            let ipc = Ipc::open(&prefix, &domain, &super::daemon::unique("watch")).unwrap();
            let sub = $open(&ipc).unwrap();
            while !st.load(Ordering::Relaxed) {
                while let Ok(Some(v)) = sub.receive() {
                    s.lock().unwrap().push(*v);
                }
                std::thread::sleep(Duration::from_millis(2));
            }
        });
        Watch {
            samples,
            stop,
            handle: Some(handle),
        }
    }};
}

/// Every force sample on `<prefix>/force` (the buffer holds 64, read every 2 ms).
pub fn force_watch(prefix: &str, domain: &str) -> Watch<ForceSample> {
    watch!(prefix, domain, Ipc::force_subscriber)
}

/// Every statistics sample on `<prefix>/stats`.
pub fn stats_watch(prefix: &str, domain: &str) -> Watch<LoopStats> {
    watch!(prefix, domain, Ipc::stats_subscriber)
}

/// Every command on `<prefix>/command`.
pub fn command_watch(prefix: &str, domain: &str) -> Watch<TwistSample> {
    watch!(prefix, domain, Ipc::command_subscriber)
}

/// A stand-in for the driver's rate control: publishes `vx` (m/s, in thousandths)
/// on `<prefix>/command` at 100 Hz, stamped now, until stopped.
pub struct CommandSource {
    /// Forward speed in mm/s.
    pub vx_mm: Arc<AtomicU64>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl CommandSource {
    /// Starts publishing `vx` m/s.
    pub fn start(prefix: &str, domain: &str, vx: f64) -> Self {
        let vx_mm = Arc::new(AtomicU64::new((vx * 1000.0) as u64));
        let stop = Arc::new(AtomicBool::new(false));
        let (v, st) = (Arc::clone(&vx_mm), Arc::clone(&stop));
        let (prefix, domain) = (prefix.to_owned(), domain.to_owned());
        let handle = std::thread::spawn(move || {
            let ipc = Ipc::open(&prefix, &domain, &super::daemon::unique("handle")).unwrap();
            let out = ipc.command_out().unwrap();
            while !st.load(Ordering::Relaxed) {
                let sample = TwistSample {
                    stamp_ns: hapticd::time::monotonic_ns(),
                    vx_mps: v.load(Ordering::Relaxed) as f64 / 1000.0,
                    vy_mps: 0.0,
                    wz_radps: 0.0,
                };
                let _ = out.send(sample);
                std::thread::sleep(Duration::from_millis(10));
            }
        });
        Self {
            vx_mm,
            stop,
            handle: Some(handle),
        }
    }

    /// Stops publishing, as a driver that stopped would.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for CommandSource {
    fn drop(&mut self) {
        self.halt();
    }
}

/// The flags' STALE_LINK bit.
pub fn stale_link(s: &ForceSample) -> bool {
    s.has(ipc_types::force::flags::STALE_LINK)
}

/// The fade of a lost link in a run of force samples, judged by the daemon's own
/// stamps: after the last sample on a fresh link (`fresh`), the first with STALE_LINK,
/// and the first after it at zero force. Returns (ns from the newest frame's stamp the
/// operator had to STALE_LINK, ns from STALE_LINK to zero), or `None` when the run has
/// no such fade.
pub fn fade(samples: &[ForceSample]) -> Option<(u64, u64)> {
    let first_stale = samples
        .iter()
        .enumerate()
        .skip_while(|(_, s)| stale_link(s))
        .find(|(_, s)| stale_link(s))?
        .0;
    let before = samples[..first_stale].last()?;
    let stale = &samples[first_stale];
    let zero = samples[first_stale..]
        .iter()
        .take_while(|s| stale_link(s))
        .find(|s| s.magnitude_n == 0.0)?;
    Some((
        stale.stamp_ns.saturating_sub(before.range_stamp_ns),
        zero.stamp_ns - stale.stamp_ns,
    ))
}

/// `remote.stale_after`, the default (ns).
pub const STALE_AFTER_NS: u64 = 100_000_000;
/// `haptics.fade`, the default (ns).
pub const FADE_NS: u64 = 200_000_000;
/// What the bounds of a lost link allow beyond the specified times, for what is not the
/// daemons' doing: a snapshot the robot sent just before the cut that the operator's
/// link thread reads a few ms after it (its receipt counts from then), the 1 kHz
/// loop's and the robot's 2 ms forwarding poll's granularity, and the moment between
/// the test's stamp and the cut itself. Not a performance margin: the times are the
/// specified failure behaviour, which a correct daemon meets with ~1 ms to spare.
pub const LINK_SLACK_NS: u64 = 25_000_000;

/// How a lost link faded at the operator, measured from `cut_ns`, the test's
/// CLOCK_MONOTONIC just before it cut the link (the daemon's stamps are the same
/// clock, in another network namespace too).
#[derive(Debug, Clone, Copy)]
pub struct Fade {
    /// From the cut to the first sample with STALE_LINK (ns).
    pub to_stale_ns: u64,
    /// From the cut to the first STALE_LINK sample at zero force (ns).
    pub to_zero_ns: u64,
    /// The force when the link was cut (N).
    pub at_cut_n: f32,
}

/// Checks the fade of a link cut at `cut_ns` in `samples` (every force sample the
/// watch gathered, up to a zero one with STALE_LINK after the cut): the link was fresh
/// at the cut with more than `min_force_n`; STALE_LINK came within
/// `remote.stale_after`, zero force within `remote.stale_after + haptics.fade`, each
/// plus [`LINK_SLACK_NS`]; and from STALE_LINK on the force only fell (SPEC §8.5).
pub fn assert_fade_after_cut(samples: &[ForceSample], cut_ns: u64, min_force_n: f32) -> Fade {
    let before = samples
        .iter()
        .rev()
        .find(|s| s.stamp_ns <= cut_ns)
        .expect("force samples before the cut");
    assert!(
        !stale_link(before) && before.magnitude_n > min_force_n,
        "a fresh link pushing back with more than {min_force_n} N at the cut: {before:?}"
    );
    let after: Vec<&ForceSample> = samples.iter().filter(|s| s.stamp_ns > cut_ns).collect();
    // The watch reads every 2 ms from a buffer of 64 samples, one a tick. Had it lost
    // some (its thread stalled for more than 64 ms), the first stale sample seen would
    // be later than the first there was: the bounds only get harder, and a failure
    // says so.
    let lost: u64 = std::iter::once(before)
        .chain(after.iter().copied())
        .collect::<Vec<_>>()
        .windows(2)
        .map(|w| w[1].seq.saturating_sub(w[0].seq + 1))
        .sum();
    let stale = after
        .iter()
        .find(|s| stale_link(s))
        .expect("a STALE_LINK sample after the cut");
    let zero = after
        .iter()
        .find(|s| stale_link(s) && s.magnitude_n == 0.0)
        .expect("a zero STALE_LINK sample after the cut");
    let ms = |ns: u64| ns as f64 / 1e6;
    let fade = Fade {
        to_stale_ns: stale.stamp_ns - cut_ns,
        to_zero_ns: zero.stamp_ns - cut_ns,
        at_cut_n: before.magnitude_n,
    };
    // Shown with --nocapture, and with a failure.
    eprintln!(
        "link cut with {:.2} N: STALE_LINK after {:.1} ms, zero force after {:.1} ms",
        fade.at_cut_n,
        ms(fade.to_stale_ns),
        ms(fade.to_zero_ns)
    );
    assert!(
        fade.to_stale_ns <= STALE_AFTER_NS + LINK_SLACK_NS,
        "STALE_LINK {:.1} ms after the cut: remote.stale_after is {:.0} ms (+{:.0} ms \
         slack); {lost} samples lost by the test's watch",
        ms(fade.to_stale_ns),
        ms(STALE_AFTER_NS),
        ms(LINK_SLACK_NS)
    );
    assert!(
        fade.to_zero_ns <= STALE_AFTER_NS + FADE_NS + LINK_SLACK_NS,
        "zero force {:.1} ms after the cut: remote.stale_after + haptics.fade is {:.0} ms \
         (+{:.0} ms slack); {lost} samples lost by the test's watch",
        ms(fade.to_zero_ns),
        ms(STALE_AFTER_NS + FADE_NS),
        ms(LINK_SLACK_NS)
    );
    let fading: Vec<f32> = after
        .iter()
        .skip_while(|s| !stale_link(s))
        .take_while(|s| s.seq <= zero.seq)
        .map(|s| s.magnitude_n)
        .collect();
    assert!(
        fading.windows(2).all(|w| w[1] <= w[0]),
        "the force rose while fading: {fading:?}"
    );
    fade
}
