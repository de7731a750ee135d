//! One benchmark's world: a pseudo-terminal for the serial link, a scratch folder, a
//! configuration whose iceoryx2 prefix and domain are its own (so a run never sees
//! another daemon), and `hapticd run` / `hapticd listen` as child processes. Dropping
//! the scene removes what iceoryx2 left of its domain.

use anyhow::{Context, Result, bail};
use std::io::{BufRead, BufReader};
use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex, mpsc};
use std::time::{Duration, Instant};

/// The `hapticd` binary: `$HAPTICD_BIN`, else the one next to this executable (both
/// are built into the same `target/<profile>/`), else `hapticd` on `PATH`.
pub fn hapticd_bin() -> PathBuf {
    if let Some(p) = std::env::var_os("HAPTICD_BIN") {
        return PathBuf::from(p);
    }
    if let Ok(me) = std::env::current_exe()
        && let Some(dir) = me.parent()
    {
        for candidate in [dir.join("hapticd"), dir.join("../hapticd")] {
            if candidate.is_file() {
                return candidate;
            }
        }
    }
    PathBuf::from("hapticd")
}

/// The master side of a pseudo-terminal in raw mode; the daemon opens the slave by
/// its path. Both ends are close-on-exec, or a child would inherit the master and
/// keep the terminal alive after the bench closed it.
pub struct Pty {
    master: std::fs::File,
    _slave: OwnedFd,
    /// The slave's path, `/dev/pts/N`.
    pub path: PathBuf,
}

impl Pty {
    /// A new pair whose master never blocks: a writer never hangs (holding its lock)
    /// on a terminal that nobody reads; a full buffer loses the frame, as a real link
    /// would.
    pub fn open() -> Result<Self> {
        Self::open_with(false)
    }

    /// A new pair whose master blocks, for a reader that waits for what the daemon
    /// writes (the end-to-end tests read its commands to the firmware).
    pub fn open_blocking() -> Result<Self> {
        Self::open_with(true)
    }

    fn open_with(blocking: bool) -> Result<Self> {
        // SAFETY: posix_openpt returns a new descriptor or -1.
        let fd = unsafe { libc::posix_openpt(libc::O_RDWR | libc::O_NOCTTY | libc::O_CLOEXEC) };
        if fd < 0 {
            bail!("posix_openpt: {}", std::io::Error::last_os_error());
        }
        // SAFETY: the descriptor was just returned and is owned here.
        let master = unsafe { std::fs::File::from_raw_fd(fd) };
        if !blocking {
            // SAFETY: plain FFI on our descriptor.
            unsafe {
                let flags = libc::fcntl(fd, libc::F_GETFL);
                libc::fcntl(fd, libc::F_SETFL, flags | libc::O_NONBLOCK);
            }
        }
        let mut buf = [0 as libc::c_char; 128];
        // SAFETY: plain FFI on our descriptor; ptsname_r NUL-terminates the buffer.
        let path = unsafe {
            if libc::grantpt(fd) != 0
                || libc::unlockpt(fd) != 0
                || libc::ptsname_r(fd, buf.as_mut_ptr(), buf.len()) != 0
            {
                bail!("pty setup: {}", std::io::Error::last_os_error());
            }
            std::ffi::CStr::from_ptr(buf.as_ptr())
                .to_string_lossy()
                .into_owned()
        };
        // std opens with O_CLOEXEC.
        let slave: OwnedFd = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .custom_flags(libc::O_NOCTTY)
            .open(&path)
            .with_context(|| format!("open {path}"))?
            .into();
        // Raw mode, so no byte of a frame is translated or echoed.
        // SAFETY: a zeroed termios is filled by tcgetattr before use.
        unsafe {
            let mut t: libc::termios = std::mem::zeroed();
            libc::tcgetattr(slave.as_raw_fd(), &mut t);
            libc::cfmakeraw(&mut t);
            libc::tcsetattr(slave.as_raw_fd(), libc::TCSANOW, &t);
        }
        Ok(Self {
            master,
            _slave: slave,
            path: PathBuf::from(path),
        })
    }

    /// A handle on the master side, for a writer thread.
    pub fn writer(&self) -> Result<std::fs::File> {
        self.master.try_clone().context("dup the pty master")
    }
}

/// Points `link` at `target` atomically, as udev does for `/dev/serial/by-id`.
pub fn point(link: &Path, target: &Path) -> Result<()> {
    let tmp = link.with_extension("new");
    let _ = std::fs::remove_file(&tmp);
    std::os::unix::fs::symlink(target, &tmp)?;
    std::fs::rename(&tmp, link)?;
    Ok(())
}

/// Lines of a child's output, gathered by a thread and kept.
pub struct Lines {
    rx: mpsc::Receiver<String>,
    /// Every line kept so far.
    pub seen: Arc<Mutex<Vec<String>>>,
}

impl Lines {
    /// Gathers the lines of `stream`.
    pub fn gather(stream: impl std::io::Read + Send + 'static) -> Self {
        let (tx, rx) = mpsc::channel();
        let seen = Arc::new(Mutex::new(Vec::new()));
        let s = Arc::clone(&seen);
        std::thread::spawn(move || {
            for line in BufReader::new(stream).lines() {
                let Ok(line) = line else { return };
                if let Ok(mut seen) = s.lock() {
                    seen.push(line.clone());
                }
                let _ = tx.send(line);
            }
        });
        Self { rx, seen }
    }

    /// The next line, or `None` when the stream ended or nothing came within `within`.
    pub fn next(&self, within: Duration) -> Option<String> {
        self.rx.recv_timeout(within).ok()
    }

    /// Waits up to `within` for a line that satisfies `pred`.
    pub fn wait_for(&self, within: Duration, pred: impl Fn(&str) -> bool) -> Option<String> {
        let until = Instant::now() + within;
        while let Some(left) = until.checked_duration_since(Instant::now()) {
            match self.rx.recv_timeout(left.min(Duration::from_millis(200))) {
                Ok(line) if pred(&line) => return Some(line),
                Ok(_) | Err(mpsc::RecvTimeoutError::Timeout) => {}
                Err(mpsc::RecvTimeoutError::Disconnected) => return None,
            }
        }
        None
    }

    /// A copy of every line kept so far.
    pub fn all(&self) -> Vec<String> {
        self.seen.lock().map(|s| s.clone()).unwrap_or_default()
    }
}

/// A unique name: the pid and a counter.
pub fn unique(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "{tag}{}x{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// A scratch folder, a service prefix and an iceoryx2 domain of one run.
pub struct Scene {
    /// Service prefix.
    pub prefix: String,
    /// iceoryx2 domain.
    pub domain: String,
    /// The scratch folder.
    pub dir: PathBuf,
    /// The `hapticd` binary.
    pub hapticd: PathBuf,
}

/// What a daemon's configuration sets besides the serial port and the services.
#[derive(Debug, Clone)]
pub struct DaemonSettings {
    /// `rt.priority`.
    pub priority: u8,
    /// `rt.rate_hz`.
    pub rate_hz: f64,
    /// `rt.cpu`.
    pub cpu: Option<usize>,
    /// `rt.input_cpu`.
    pub input_cpu: Option<usize>,
    /// `telemetry.report_every` (s).
    pub report_every: f64,
    /// `haptics.law`.
    pub law: &'static str,
    /// More TOML, appended.
    pub extra: String,
}

impl Default for DaemonSettings {
    fn default() -> Self {
        Self {
            priority: 80,
            rate_hz: 1000.0,
            cpu: None,
            input_cpu: None,
            report_every: 1.0,
            law: "linear",
            extra: String::new(),
        }
    }
}

impl Scene {
    /// A new scene named after `tag`, running `hapticd`.
    pub fn new(tag: &str, hapticd: &Path) -> Result<Self> {
        let name = unique(tag);
        let dir = std::env::temp_dir().join(format!("hapticd-bench-{name}"));
        std::fs::create_dir_all(&dir)?;
        Ok(Self {
            prefix: format!("{name}/hapticd"),
            domain: name,
            dir,
            hapticd: hapticd.to_owned(),
        })
    }

    /// The configuration text for a daemon whose serial port is `port`.
    pub fn config_text(&self, port: &Path, s: &DaemonSettings) -> String {
        let cpu = s.cpu.map(|c| format!("cpu = {c}\n")).unwrap_or_default()
            + &s.input_cpu
                .map(|c| format!("input_cpu = {c}\n"))
                .unwrap_or_default();
        format!(
            "[source]\nranges = \"serial\"\ntwist = \"ipc\"\n\n\
             [serial]\nport = \"{}\"\ngroups = 1\nreopen_min = 0.05\nreopen_max = 0.2\n\n\
             [rt]\npriority = {}\nrate_hz = {:.1}\nlock_memory = true\n{cpu}\n\
             [ipc]\nprefix = \"{}\"\ndomain = \"{}\"\n\n\
             [telemetry]\nreport_every = {}\n\n\
             [haptics]\nlaw = \"{}\"\n\n{}\n",
            port.display(),
            s.priority,
            s.rate_hz,
            self.prefix,
            self.domain,
            s.report_every,
            s.law,
            s.extra
        )
    }

    /// The configuration of a daemon on its own simulator (ranges and twist, the
    /// virtual operator driving `scenario`), with the settings `s`.
    pub fn sim_config_text(&self, scenario: &str, s: &DaemonSettings) -> String {
        let cpu = s.cpu.map(|c| format!("cpu = {c}\n")).unwrap_or_default()
            + &s.input_cpu
                .map(|c| format!("input_cpu = {c}\n"))
                .unwrap_or_default();
        format!(
            "[source]\nranges = \"sim\"\ntwist = \"sim\"\n\n\
             [sim]\nscenario = \"{scenario}\"\n\n\
             [rt]\npriority = {}\nrate_hz = {:.1}\nlock_memory = true\n{cpu}\n\
             [ipc]\nprefix = \"{}\"\ndomain = \"{}\"\n\n\
             [telemetry]\nreport_every = {}\n\n\
             [haptics]\nlaw = \"{}\"\n\n{}\n",
            s.priority, s.rate_hz, self.prefix, self.domain, s.report_every, s.law, s.extra
        )
    }

    /// Writes `text` as this scene's `config.toml` and returns its path.
    pub fn write_config(&self, text: &str) -> Result<PathBuf> {
        let path = self.dir.join("config.toml");
        // Written beside and renamed, so the daemon's watcher never reads half a file.
        let tmp = self.dir.join("config.toml.new");
        std::fs::write(&tmp, text)?;
        std::fs::rename(&tmp, &path)?;
        Ok(path)
    }

    /// Starts `hapticd run --config CONFIG ARGS`.
    pub fn daemon(&self, config: &Path, args: &[&str]) -> Result<Daemon> {
        let (child, log, out) = spawn_run(&self.hapticd, config, args)?;
        Ok(Daemon {
            child: Some(child),
            log,
            out,
        })
    }

    /// The command line of `hapticd listen --jsonl` on this scene's services.
    pub fn listen_command(&self, timeout_s: f64) -> Command {
        listen_command(&self.hapticd, &self.prefix, &self.domain, timeout_s)
    }
}

/// Starts `hapticd run --config CONFIG ARGS` from `hapticd`, logging at info; returns
/// the child and the gathered lines of its stderr (the log) and stdout (the summary).
pub fn spawn_run(hapticd: &Path, config: &Path, args: &[&str]) -> Result<(Child, Lines, Lines)> {
    spawn_run_via(&[], hapticd, config, args)
}

/// [`spawn_run`] under a launcher that execs its last argument, such as
/// `ip netns exec NS` (which execs without forking, so the child's pid is hapticd's);
/// an empty `launcher` runs hapticd itself.
pub fn spawn_run_via(
    launcher: &[&str],
    hapticd: &Path,
    config: &Path,
    args: &[&str],
) -> Result<(Child, Lines, Lines)> {
    let mut command = match launcher.split_first() {
        Some((program, rest)) => {
            let mut c = Command::new(program);
            c.args(rest).arg(hapticd);
            c
        }
        None => Command::new(hapticd),
    };
    // Not confined with the harness when the jitter benchmark has pinned it.
    let mut child = crate::harness::unpinned(&mut command)
        .arg("run")
        .arg("--config")
        .arg(config)
        .args(args)
        .env("RUST_LOG", "info")
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("start {} run", hapticd.display()))?;
    let log = Lines::gather(child.stderr.take().context("stderr")?);
    let out = Lines::gather(child.stdout.take().context("stdout")?);
    Ok((child, log, out))
}

/// The command line of `hapticd listen --jsonl` on the services of `prefix` in
/// `domain`, with a watchdog of `timeout_s`.
pub fn listen_command(hapticd: &Path, prefix: &str, domain: &str, timeout_s: f64) -> Command {
    let mut c = Command::new(hapticd);
    c.args(["listen", "--jsonl", "--prefix", prefix, "--domain", domain])
        .arg("--timeout")
        .arg(timeout_s.to_string())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    c
}

impl Drop for Scene {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
        remove_domain(&self.domain);
    }
}

/// Removes what iceoryx2 left of `domain` in `/dev/shm` and `/tmp/iceoryx2`.
pub fn remove_domain(domain: &str) {
    hapticd::ipc::remove_domain(domain);
}

/// A running `hapticd run`, killed when dropped unless it was stopped.
pub struct Daemon {
    child: Option<Child>,
    /// Its stderr: the log.
    pub log: Lines,
    /// Its stdout: the summary table.
    pub out: Lines,
}

impl Daemon {
    /// Its pid.
    pub fn pid(&self) -> Option<u32> {
        self.child.as_ref().map(Child::id)
    }

    /// Sends `signal`.
    pub fn signal(&self, signal: i32) {
        if let Some(c) = &self.child {
            // SAFETY: plain FFI on our own child's pid.
            unsafe { libc::kill(c.id() as i32, signal) };
        }
    }

    /// Waits for the log line that says the haptic loop runs, and returns it.
    pub fn wait_running(&self) -> Result<String> {
        self.log
            .wait_for(Duration::from_secs(30), |l| l.contains("haptic loop at"))
            .with_context(|| format!("hapticd did not start:\n{}", self.log.all().join("\n")))
    }

    /// SIGINT, then waits for the exit and the summary on stdout.
    pub fn stop(&mut self) -> Result<(ExitStatus, String)> {
        self.signal(libc::SIGINT);
        let mut child = self.child.take().context("already stopped")?;
        let until = Instant::now() + Duration::from_secs(30);
        let status = loop {
            if let Some(status) = child.try_wait()? {
                break status;
            }
            if Instant::now() > until {
                let _ = child.kill();
                let _ = child.wait();
                bail!("hapticd did not exit within 30 s of SIGINT");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        // The gatherer may still be reading the last lines.
        std::thread::sleep(Duration::from_millis(100));
        Ok((status, self.out.all().join("\n")))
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

/// The counters of the daemon's summary table (`name value` lines after the
/// `counter` header), in order.
pub fn summary_counters(summary: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut on = false;
    for line in summary.lines() {
        let mut words = line.split_whitespace();
        let (Some(name), Some(value), None) = (words.next(), words.next(), words.next()) else {
            continue;
        };
        if name == "counter" {
            on = true;
            continue;
        }
        if on {
            out.push((name.to_owned(), value.to_owned()));
        }
    }
    out
}

/// One counter of the summary as a number.
pub fn counter(counters: &[(String, String)], name: &str) -> Option<u64> {
    counters
        .iter()
        .find(|(n, _)| n == name)
        .and_then(|(_, v)| v.parse().ok())
}
