//! A `hapticd run` in its own process, fed through a real pseudo-terminal, with its
//! services under a name prefix and iceoryx2 domain of its own, so tests run in
//! parallel without seeing each other; and `hapticd listen` as the third process.

use super::hapticd_bin;
use hapticd::ipc::Ipc;
use hapticd_bench::scene;
use ipc_types::twist::TwistSample;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Child;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

/// Longest a test waits for anything before it fails.
pub const PATIENCE: Duration = Duration::from_secs(30);

pub use hapticd_bench::scene::unique;

/// The master side of a pseudo-terminal in raw mode, blocking (a test reads the
/// daemon's commands from it); the daemon opens the slave by its path. The bench's
/// [`Pty`](hapticd_bench::scene::Pty), with a failure to make one a test failure.
pub struct Pty {
    inner: scene::Pty,
    /// The slave's path, `/dev/pts/N`.
    pub path: PathBuf,
}

impl Pty {
    /// A new pseudo-terminal pair; both ends are close-on-exec.
    pub fn open() -> Self {
        let inner = scene::Pty::open_blocking().expect("a pseudo-terminal");
        Self {
            path: inner.path.clone(),
            inner,
        }
    }

    /// A handle to write to the master side from another thread.
    pub fn writer(&self) -> std::fs::File {
        self.inner.writer().expect("dup the pty master")
    }
}

/// A thread writing what `make` returns to the pty master every `period`, until
/// stopped or the pty goes away. Extra bytes can be injected between frames.
pub struct Feeder {
    stop: Arc<AtomicBool>,
    inject: Arc<Mutex<Vec<u8>>>,
    /// Frames written so far.
    pub written: Arc<AtomicU64>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Feeder {
    /// Starts writing `make(seq)` every `period` to `out`.
    pub fn start(
        mut out: std::fs::File,
        period: Duration,
        make: impl Fn(u16) -> Vec<u8> + Send + 'static,
    ) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let inject = Arc::new(Mutex::new(Vec::new()));
        let written = Arc::new(AtomicU64::new(0));
        let (s, i, w) = (Arc::clone(&stop), Arc::clone(&inject), Arc::clone(&written));
        let handle = std::thread::spawn(move || {
            let mut seq = 0u16;
            while !s.load(Ordering::Relaxed) {
                let extra = std::mem::take(&mut *i.lock().unwrap());
                if !extra.is_empty() && out.write_all(&extra).is_err() {
                    return;
                }
                if out.write_all(&make(seq)).is_err() {
                    return;
                }
                w.fetch_add(1, Ordering::Relaxed);
                seq = seq.wrapping_add(1);
                std::thread::sleep(period);
            }
        });
        Self {
            stop,
            inject,
            written,
            handle: Some(handle),
        }
    }

    /// Writes `bytes` before the next frame.
    pub fn inject(&self, bytes: &[u8]) {
        self.inject.lock().unwrap().extend_from_slice(bytes);
    }

    /// Stops writing.
    pub fn stop(mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Feeder {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
    }
}

/// The base controller: publishes a twist at 50 Hz on `<prefix>/twist` from its own
/// thread (iceoryx2 ports stay on the thread that made them).
pub struct TwistSource {
    twist: Arc<Mutex<(f64, f64, f64)>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl TwistSource {
    /// Starts publishing `(vx, vy, wz)`.
    pub fn start(prefix: &str, domain: &str, vx: f64, vy: f64, wz: f64) -> Self {
        let twist = Arc::new(Mutex::new((vx, vy, wz)));
        let stop = Arc::new(AtomicBool::new(false));
        let (t, s) = (Arc::clone(&twist), Arc::clone(&stop));
        let (prefix, domain) = (prefix.to_owned(), domain.to_owned());
        let (ready_tx, ready_rx) = mpsc::channel();
        let handle = std::thread::spawn(move || {
            let ipc = Ipc::open(&prefix, &domain, "test-base-controller").expect("node");
            let publisher = ipc.twist_out().expect("twist publisher");
            let _ = ready_tx.send(());
            while !s.load(Ordering::Relaxed) {
                let (vx, vy, wz) = *t.lock().unwrap();
                let sample = TwistSample {
                    stamp_ns: hapticd::time::monotonic_ns(),
                    vx_mps: vx,
                    vy_mps: vy,
                    wz_radps: wz,
                };
                publisher.send(sample).expect("publish twist");
                std::thread::sleep(Duration::from_millis(20));
            }
        });
        ready_rx
            .recv_timeout(PATIENCE)
            .expect("twist publisher ready");
        Self {
            twist,
            stop,
            handle: Some(handle),
        }
    }

    /// Publishes another twist from now on.
    pub fn set(&self, vx: f64, vy: f64, wz: f64) {
        *self.twist.lock().unwrap() = (vx, vy, wz);
    }
}

impl Drop for TwistSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// Lines of a child's output, gathered by a thread (the bench's
/// [`Lines`](hapticd_bench::scene::Lines), with a wait that fails the test).
pub struct Lines {
    inner: scene::Lines,
    /// Every line seen so far.
    pub seen: Arc<Mutex<Vec<String>>>,
}

impl Lines {
    /// Wraps the bench's lines.
    pub fn of(inner: scene::Lines) -> Self {
        Self {
            seen: Arc::clone(&inner.seen),
            inner,
        }
    }

    /// The next line, or `None` when the stream ended or nothing came in time.
    pub fn next(&self, within: Duration) -> Option<String> {
        self.inner.next(within)
    }

    /// Whether a line seen so far satisfies `pred`.
    pub fn any(&self, pred: impl Fn(&str) -> bool) -> bool {
        self.seen.lock().unwrap().iter().any(|l| pred(l))
    }

    /// Waits for a line that satisfies `pred` and returns it, counting the lines that
    /// earlier waits read past: for start-up lines whose order is not fixed, where
    /// [`Lines::wait_for`] after a wait for a later line would miss an earlier one.
    pub fn wait_for_in_any_order(&self, what: &str, pred: impl Fn(&str) -> bool) -> String {
        // A line read after this look is still in the channel for the wait.
        let earlier = self.seen.lock().unwrap().iter().find(|l| pred(l)).cloned();
        earlier.unwrap_or_else(|| self.wait_for(what, pred))
    }

    /// Waits for a line that satisfies `pred` and returns it.
    pub fn wait_for(&self, what: &str, pred: impl Fn(&str) -> bool) -> String {
        self.inner.wait_for(PATIENCE, pred).unwrap_or_else(|| {
            panic!(
                "no line {what} within {PATIENCE:?}; saw:\n{}",
                self.inner.all().join("\n")
            )
        })
    }
}

/// A running `hapticd run`, stopped (SIGKILL) if the test did not stop it.
pub struct Daemon {
    child: Option<Child>,
    /// Its stderr (the log).
    pub log: Lines,
    /// Its stdout (the summary table).
    pub out: Lines,
    /// The configuration file it runs on.
    pub config: PathBuf,
}

/// A scratch folder and the names of one test; removes what iceoryx2 left of its
/// domain when dropped.
pub struct Scene {
    /// Service prefix.
    pub prefix: String,
    /// iceoryx2 domain.
    pub domain: String,
    /// The folder.
    pub dir: PathBuf,
}

impl Scene {
    /// A new scene named after `tag`.
    pub fn new(tag: &str) -> Self {
        let name = unique(tag);
        let dir = std::env::temp_dir().join(format!("hapticd-e2e-{name}"));
        std::fs::create_dir_all(&dir).unwrap();
        Self {
            prefix: format!("{name}/hapticd"),
            domain: name,
            dir,
        }
    }

    /// Writes a configuration for a daemon on `port`, with `extra` TOML appended, and
    /// returns its path.
    pub fn config(&self, port: &Path, extra: &str) -> PathBuf {
        let text = format!(
            "[source]\nranges = \"serial\"\ntwist = \"ipc\"\n\n[serial]\nport = \"{}\"\ngroups = 1\nreopen_min = 0.05\nreopen_max = 0.2\n\n[ipc]\nprefix = \"{}\"\ndomain = \"{}\"\n\n[telemetry]\nreport_every = 0.5\n\n{extra}\n",
            port.display(),
            self.prefix,
            self.domain
        );
        let path = self.dir.join("config.toml");
        std::fs::write(&path, text).unwrap();
        path
    }

    /// Starts `hapticd run` on `config` with `args` added.
    pub fn daemon(&self, config: &Path, args: &[&str]) -> Daemon {
        self.daemon_via(&[], config, args)
    }

    /// Starts `hapticd run` as [`Scene::daemon`] does, under `launcher` (such as
    /// `ip netns exec NS`, which execs it: the pid signalled is hapticd's).
    pub fn daemon_via(&self, launcher: &[&str], config: &Path, args: &[&str]) -> Daemon {
        let (child, log, out) = scene::spawn_run_via(launcher, &hapticd_bin(), config, args)
            .expect("hapticd run starts");
        Daemon {
            child: Some(child),
            log: Lines::of(log),
            out: Lines::of(out),
            config: config.to_owned(),
        }
    }

    /// Starts `hapticd listen --jsonl` on this scene's services.
    pub fn listener(&self, timeout_s: f64) -> Listener {
        let mut child =
            scene::listen_command(&hapticd_bin(), &self.prefix, &self.domain, timeout_s)
                .spawn()
                .expect("hapticd listen starts");
        let lines = Lines::of(scene::Lines::gather(child.stdout.take().unwrap()));
        Listener { child, lines }
    }
}

impl Drop for Scene {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        scene::remove_domain(&self.domain);
    }
}

impl Daemon {
    /// The daemon's pid, while it has not been waited for.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// Sends `signal` to the daemon.
    pub fn signal(&self, signal: i32) {
        if let Some(c) = &self.child {
            // SAFETY: plain FFI on our own child's pid.
            unsafe { libc::kill(c.id() as i32, signal) };
        }
    }

    /// Waits for the daemon to exit and returns its exit code.
    pub fn wait(&mut self) -> Option<i32> {
        let mut child = self.child.take()?;
        let until = Instant::now() + PATIENCE;
        loop {
            if let Ok(Some(status)) = child.try_wait() {
                return status.code();
            }
            if Instant::now() > until {
                let _ = child.kill();
                panic!("hapticd did not exit within {PATIENCE:?}");
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Daemon {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// A running `hapticd listen --jsonl`.
pub struct Listener {
    child: Child,
    /// Its JSON lines.
    pub lines: Lines,
}

impl Listener {
    /// The next sample (not an event line) within `within`, or `None` once the
    /// listener's output ended or `within` passed. A pause in its output (the
    /// listener still opening the services, a loaded machine) is waited out, and a
    /// line that is not a sample is read past.
    pub fn sample(&self, within: Duration) -> Option<serde_json::Value> {
        let line = self
            .lines
            .inner
            .wait_for(within, |l| as_sample(l).is_some())?;
        as_sample(&line)
    }

    /// Reads samples until one satisfies `pred`; returns every sample read.
    pub fn until(
        &self,
        what: &str,
        pred: impl Fn(&serde_json::Value) -> bool,
    ) -> Vec<serde_json::Value> {
        let until = Instant::now() + PATIENCE;
        let mut got = Vec::new();
        while Instant::now() < until {
            if let Some(v) = self.sample(Duration::from_millis(500)) {
                let done = pred(&v);
                got.push(v);
                if done {
                    return got;
                }
            }
        }
        panic!(
            "no sample {what} within {PATIENCE:?}; last: {:?}",
            got.last()
        );
    }

    /// Kills the listener (SIGKILL).
    pub fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for Listener {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// `line` as a listener sample: a JSON object with a `seq` that is not an event.
fn as_sample(line: &str) -> Option<serde_json::Value> {
    let v: serde_json::Value = serde_json::from_str(line).ok()?;
    (v.get("seq").is_some() && v.get("event").is_none()).then_some(v)
}

/// The wall the usual rig's frames show ahead (m).
pub const WALL_M: f64 = 1.2;
/// The usual rig's forward speed (m/s): the wall is reached within the 5 s horizon.
pub const SPEED: f64 = 0.3;

/// The usual set-up: `hapticd run` on a pseudo-terminal fed with frames of a wall
/// [`WALL_M`] ahead at 20 Hz, and a base controller publishing [`SPEED`] forward.
/// Fields drop in order: the daemon first, the scene's files last.
pub struct Rig {
    /// The daemon.
    pub daemon: Daemon,
    /// The frame writer.
    pub feeder: Feeder,
    /// The base controller.
    pub twist: TwistSource,
    /// The daemon's serial port.
    pub pty: Pty,
    /// The daemon's configuration file.
    pub config: PathBuf,
    /// Names and files of the test.
    pub scene: Scene,
}

impl Rig {
    /// Starts the rig named `tag`, with `extra` TOML in the configuration and `args`
    /// on the daemon's command line.
    pub fn start(tag: &str, extra: &str, args: &[&str]) -> Self {
        let scene = Scene::new(tag);
        let pty = Pty::open();
        let config = scene.config(&pty.path, extra);
        let twist = TwistSource::start(&scene.prefix, &scene.domain, SPEED, 0.0, 0.0);
        let daemon = scene.daemon(&config, args);
        let feeder = Feeder::start(pty.writer(), Duration::from_millis(50), |seq| {
            hapticd::tools::cli::feed::wall_frame(seq, WALL_M)
        });
        Self {
            daemon,
            feeder,
            twist,
            pty,
            config,
            scene,
        }
    }

    /// A listener on the rig's services with a watchdog of `timeout_s`.
    pub fn listener(&self, timeout_s: f64) -> Listener {
        self.scene.listener(timeout_s)
    }
}

/// The flags of a listener sample.
pub fn flags_of(v: &serde_json::Value) -> u16 {
    v["flags"].as_u64().unwrap_or(0) as u16
}

/// The force magnitude of a listener sample (N).
pub fn magnitude(v: &serde_json::Value) -> f64 {
    v["magnitude"].as_f64().unwrap_or(f64::NAN)
}

/// The sequence number of a listener sample.
pub fn seq(v: &serde_json::Value) -> u64 {
    v["seq"].as_u64().unwrap_or(0)
}

/// A fresh sample with a threat, pushing back with more than 3 N.
pub fn pushing(v: &serde_json::Value) -> bool {
    use ipc_types::force::flags;
    flags_of(v) & (flags::NO_THREAT | flags::STALE_RANGES | flags::STALE_TWIST) == 0
        && magnitude(v) > 3.0
}

/// Asserts that the samples follow each other without a gap in seq.
pub fn contiguous(samples: &[serde_json::Value]) {
    for w in samples.windows(2) {
        assert_eq!(
            seq(&w[1]),
            seq(&w[0]) + 1,
            "seq gap: {} then {}",
            w[0],
            w[1]
        );
    }
}
