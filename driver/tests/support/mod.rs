//! What the driver's tests share: the fake SDK built as a shared object, a scratch
//! folder with a configuration and a script, the driver in its own process, a force
//! source publishing `ForceSample`s, and the fake's call log read back.
//!
//! **How the fake SDK is built.** `hapticd-fake-dhd` is a `cdylib` in the workspace,
//! but a dependency's `.so` has no path a test can rely on, and a `cargo build` run
//! from a test would wait forever on the build-directory lock that the `cargo test`
//! running it holds. The fake uses std only, so [`fake_lib`] compiles its one source
//! file with the `rustc` of the toolchain that builds the tests (next to `$CARGO`),
//! into `target/<profile>/fake-dhd/`, once per test binary and only when the source is
//! newer. So `cargo test --workspace` and `cargo test -p hapticd-omega` both work on a
//! clean clone.

#![allow(dead_code)]

use hapticd_omega::ipc::Ipc;
use ipc_types::force::ForceSample;
use ipc_types::services;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex, OnceLock, mpsc};
use std::time::{Duration, Instant};

/// Longest a test waits for anything before it fails.
pub const PATIENCE: Duration = Duration::from_secs(30);

/// A unique name: the pid and a counter.
pub fn unique(tag: &str) -> String {
    static N: AtomicU64 = AtomicU64::new(0);
    format!(
        "{tag}{}x{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    )
}

/// The fake SDK's shared object, built on first use (see the module's documentation).
pub fn fake_lib() -> PathBuf {
    static LIB: OnceLock<PathBuf> = OnceLock::new();
    LIB.get_or_init(|| {
        let source = Path::new(env!("CARGO_MANIFEST_DIR")).join("../fake-dhd/src/lib.rs");
        // target/<profile>/deps/<test exe> → target/<profile>
        let exe = std::env::current_exe().expect("the test's own path");
        let profile = exe
            .parent()
            .and_then(Path::parent)
            .expect("the test runs from target/<profile>/deps")
            .to_owned();
        let dir = profile.join("fake-dhd");
        std::fs::create_dir_all(&dir).expect("target/<profile>/fake-dhd");
        let lib = dir.join("libhapticd_fake_dhd.so");
        let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
        if modified(&lib).is_some() && modified(&lib) >= modified(&source) {
            return lib;
        }
        let cargo = PathBuf::from(env!("CARGO"));
        let rustc = cargo.with_file_name("rustc");
        let rustc = if rustc.exists() {
            rustc
        } else {
            PathBuf::from("rustc")
        };
        let tmp = dir.join(format!("libhapticd_fake_dhd.{}.so", std::process::id()));
        let out = Command::new(&rustc)
            .args([
                "--edition",
                "2024",
                "--crate-type",
                "cdylib",
                "--crate-name",
                "hapticd_fake_dhd",
                "-C",
                "opt-level=1",
                "-o",
            ])
            .arg(&tmp)
            .arg(&source)
            .output()
            .unwrap_or_else(|e| panic!("cannot run {}: {e}", rustc.display()));
        assert!(
            out.status.success(),
            "building the fake SDK failed:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        // A rename is atomic: a parallel test binary sees the old or the new file.
        std::fs::rename(&tmp, &lib).expect("move the fake SDK in place");
        lib
    })
    .clone()
}

/// Waits until `check` returns `Some`, polling, or fails naming `what`.
pub fn wait_for<T>(what: &str, mut check: impl FnMut() -> Option<T>) -> T {
    let start = Instant::now();
    loop {
        if let Some(v) = check() {
            return v;
        }
        assert!(start.elapsed() < PATIENCE, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// One line of the fake's call log.
#[derive(Debug, Clone, PartialEq)]
pub struct Call {
    /// CLOCK_MONOTONIC ns of the call.
    pub ns: u64,
    /// The function.
    pub name: String,
    /// The arguments or values read, without the ID.
    pub args: Vec<String>,
    /// The ID passed, if the function takes one.
    pub id: Option<String>,
    /// The result.
    pub rc: String,
}

impl Call {
    /// The arguments as numbers.
    pub fn nums(&self) -> Vec<f64> {
        self.args.iter().map(|a| a.parse().unwrap()).collect()
    }
}

/// A scratch folder with the driver's configuration, the fake's script and its log,
/// and a service prefix and iceoryx2 domain of its own.
pub struct Scene {
    /// The folder.
    pub dir: PathBuf,
    /// Service prefix.
    pub prefix: String,
    /// iceoryx2 domain.
    pub domain: String,
    /// The configuration file.
    pub config: PathBuf,
    /// The fake's script.
    pub script: PathBuf,
    /// The fake's call log.
    pub log: PathBuf,
}

impl Scene {
    /// A scene whose `[driver]` table holds `driver` (after the test defaults: the
    /// normal scheduler, no mlockall, a 100 ms timeout, quick reopening) and whose fake
    /// plays `script`.
    pub fn new(tag: &str, script: &str, driver: &str) -> Self {
        let name = unique(tag);
        let dir = std::env::temp_dir().join(format!("hapticd-omega-{name}"));
        std::fs::create_dir_all(&dir).unwrap();
        let s = Self {
            prefix: format!("{name}/hapticd"),
            domain: name,
            config: dir.join("config.toml"),
            script: dir.join("script.txt"),
            log: dir.join("calls.log"),
            dir,
        };
        std::fs::write(&s.script, script).unwrap();
        std::fs::write(
            &s.config,
            format!(
                "[ipc]\nprefix = \"{}\"\ndomain = \"{}\"\n\n[driver]\npriority = 0\n\
                 lock_memory = false\ntimeout = 0.1\nreopen_min = 0.05\nreopen_max = 0.2\n{driver}\n",
                s.prefix, s.domain
            ),
        )
        .unwrap();
        s
    }

    /// The fake's calls so far.
    pub fn calls(&self) -> Vec<Call> {
        let text = std::fs::read_to_string(&self.log).unwrap_or_default();
        // Only whole lines: the last piece is empty, or a line still being written.
        let mut lines: Vec<&str> = text.split('\n').collect();
        lines.pop();
        lines.into_iter().filter_map(parse_call).collect()
    }

    /// One node of the test's own in this scene's domain.
    pub fn ipc(&self, name: &str) -> Ipc {
        Ipc::open(&self.prefix, &self.domain, name).expect("a test node")
    }
}

impl Drop for Scene {
    fn drop(&mut self) {
        if !std::thread::panicking() {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
        // What iceoryx2 left of the scene's domain in /dev/shm and its root.
        hapticd_bench::scene::remove_domain(&self.domain);
    }
}

fn parse_call(line: &str) -> Option<Call> {
    let (head, rc) = line.rsplit_once(" -> ")?;
    let mut words = head.split_whitespace();
    let ns = words.next()?.parse().ok()?;
    let name = words.next()?.to_owned();
    let mut args = Vec::new();
    let mut id = None;
    for w in words {
        match w.strip_prefix("id=") {
            Some(i) => id = Some(i.to_owned()),
            None => args.push(w.to_owned()),
        }
    }
    Some(Call {
        ns,
        name,
        args,
        id,
        rc: rc.trim().to_owned(),
    })
}

/// `hapticd-omega` in its own process, its standard error in a file.
pub struct Driver {
    child: Option<Child>,
    stderr: PathBuf,
}

impl Driver {
    /// Starts the driver on the scene's configuration with the fake SDK and `args`.
    pub fn start(scene: &Scene, args: &[&str]) -> Self {
        Self::start_with_lib(scene, &fake_lib(), args)
    }

    /// Starts the driver with the SDK library `lib` (by `--dhd-lib`).
    pub fn start_with_lib(scene: &Scene, lib: &Path, args: &[&str]) -> Self {
        Self::start_via(&[], scene, lib, args)
    }

    /// Starts the driver as [`Driver::start_with_lib`] does, under `launcher` (such as
    /// `ip netns exec NS`, which execs it: the pid signalled is the driver's); an empty
    /// `launcher` runs the driver itself.
    pub fn start_via(launcher: &[&str], scene: &Scene, lib: &Path, args: &[&str]) -> Self {
        let stderr = scene.dir.join(format!("stderr-{}.txt", unique("d")));
        let mut command = match launcher.split_first() {
            Some((program, rest)) => {
                let mut c = Command::new(program);
                c.args(rest).arg(driver_bin());
                c
            }
            None => Command::new(driver_bin()),
        };
        let child = command
            .arg("--config")
            .arg(&scene.config)
            .arg("--dhd-lib")
            .arg(lib)
            .args(args)
            .env("FAKE_DHD_LOG", &scene.log)
            .env("FAKE_DHD_SCRIPT", &scene.script)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&stderr).unwrap())
            .spawn()
            .expect("start hapticd-omega");
        Self {
            child: Some(child),
            stderr,
        }
    }

    /// What the driver wrote to standard error so far.
    pub fn stderr(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    /// Waits until standard error contains `text`.
    pub fn wait_for_log(&self, text: &str) {
        wait_for(&format!("{text:?} in the driver's log"), || {
            self.stderr().contains(text).then_some(())
        });
    }

    /// Waits for the driver to exit by itself.
    pub fn wait(&mut self) -> ExitStatus {
        let child = self.child.as_mut().expect("running");
        let status = wait_for("the driver to exit", || child.try_wait().unwrap());
        self.child = None;
        status
    }

    /// Sends SIGTERM and waits for the driver to exit.
    pub fn terminate(&mut self) -> ExitStatus {
        self.stop_by(libc::SIGTERM)
    }

    /// Sends `signal` and waits for the driver to exit.
    pub fn stop_by(&mut self, signal: i32) -> ExitStatus {
        let pid = self.child.as_ref().expect("running").id();
        // SAFETY: plain FFI; the pid is our own child's, not yet reaped.
        unsafe { libc::kill(pid as i32, signal) };
        self.wait()
    }
}

impl Drop for Driver {
    fn drop(&mut self) {
        if let Some(mut c) = self.child.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The driver's binary: this package's own in the driver's tests, the end-to-end
/// tests' build of the same entry point when they include this module.
pub fn driver_bin() -> &'static str {
    option_env!("CARGO_BIN_EXE_hapticd-omega")
        .or(option_env!("CARGO_BIN_EXE_hapticd-omega-under-test"))
        .expect("built by cargo test, which names the driver's binary")
}

/// The daemon's side of `<prefix>/force`: a thread publishing the set sample every
/// millisecond while not paused (iceoryx2 ports stay on the thread that made them).
pub struct ForceSource {
    sample: Arc<Mutex<ForceSample>>,
    paused: Arc<AtomicBool>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl ForceSource {
    /// Starts publishing `force_n` with `flags` in the scene's services.
    pub fn start(scene: &Scene, force_n: [f32; 3], flags: u16) -> Self {
        let sample = Arc::new(Mutex::new(ForceSample {
            force_n,
            flags,
            ..ForceSample::default()
        }));
        let paused = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let (s, p, st) = (Arc::clone(&sample), Arc::clone(&paused), Arc::clone(&stop));
        let (prefix, domain) = (scene.prefix.clone(), scene.domain.clone());
        let (ready_tx, ready_rx) = mpsc::channel();
        let handle = std::thread::spawn(move || {
            let ipc = Ipc::open(&prefix, &domain, "test-daemon").expect("node");
            let publisher = ipc
                .publisher::<ForceSample>(services::FORCE, services::FORCE_QOS)
                .expect("force publisher");
            let _ = ready_tx.send(());
            let mut seq = 0;
            while !st.load(Ordering::Relaxed) {
                if !p.load(Ordering::Relaxed) {
                    seq += 1;
                    let mut sample = *s.lock().unwrap();
                    sample.seq = seq;
                    sample.stamp_ns = hapticd_omega::rt::monotonic_ns();
                    hapticd_omega::ipc::publish(&publisher, sample);
                }
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        ready_rx
            .recv_timeout(PATIENCE)
            .expect("force publisher ready");
        Self {
            sample,
            paused,
            stop,
            handle: Some(handle),
        }
    }

    /// Stops or resumes publishing.
    pub fn pause(&self, paused: bool) {
        self.paused.store(paused, Ordering::Relaxed);
    }

    /// Changes the flags of the samples.
    pub fn set_flags(&self, flags: u16) {
        self.sample.lock().unwrap().flags = flags;
    }
}

impl Drop for ForceSource {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
