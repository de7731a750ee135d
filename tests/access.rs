//! Who may reach the services (issue 11 item 14). hapticd builds iceoryx2 with
//! `dev_permissions`, so iceoryx2's files are 0666 and a driver under another uid can
//! open them; the shipped units keep them in a runtime directory of the service,
//! group-only, mounted over `/dev/shm` and `/tmp/iceoryx2` in each unit's namespace.
//!
//! This test does what systemd does for the two shipped units, reading from them what
//! it does: the runtime directory with the daemon unit's `RuntimeDirectory=` subfolders
//! and `RuntimeDirectoryMode=`, owned by the daemon's user and group; every process in
//! a mount namespace of its own with the units' `BindPaths=` onto that directory; each
//! under its own uid (`setpriv`), as root creating throwaway users and a group that
//! stands for the units' `hapticd`. Then:
//! - the daemon, as its user, serves on that directory, and says its files are closed;
//! - a driver (`hapticd listen`) as another uid in the group receives forces from it;
//! - a user outside the group, set up the same way, can neither read the force, nor
//!   publish a twist (`hapticd feed`), nor truncate or create a file of the services;
//!   from the host's own `/dev/shm` it finds none of them, and what it plants there
//!   under the daemon's domain does not stop the daemon's next start, which serves the
//!   driver again.
//!
//! It needs root (users, mounts) and mount namespaces; without them it says so and
//! checks nothing.

mod support;

use hapticd_bench::scene;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};
use support::daemon::{Lines, PATIENCE, Pty, Scene};

fn unit(path: &str) -> Vec<(String, String)> {
    let text = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join(path))
        .unwrap_or_else(|e| panic!("{path}: {e}"));
    text.lines()
        .map(str::trim)
        .filter(|l| !l.starts_with('#') && !l.starts_with('['))
        .filter_map(|l| l.split_once('='))
        .map(|(k, v)| (k.to_owned(), v.to_owned()))
        .collect()
}

fn values<'a>(unit: &'a [(String, String)], key: &str) -> Vec<&'a str> {
    unit.iter()
        .filter(|(k, _)| k == key)
        .flat_map(|(_, v)| v.split_whitespace())
        .collect()
}

/// Throwaway users and a group, removed when dropped.
struct Users {
    group: String,
    daemon: String,
    driver: String,
    outsider: String,
}

fn run_ok(program: &str, args: &[&str]) {
    let out = Command::new(program).args(args).output().unwrap();
    assert!(
        out.status.success(),
        "{program} {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
}

impl Users {
    fn create() -> Self {
        let n = std::process::id() % 100_000;
        let users = Self {
            group: format!("hxg{n}"),
            daemon: format!("hxd{n}"),
            driver: format!("hxv{n}"),
            outsider: format!("hxo{n}"),
        };
        users.remove();
        run_ok("groupadd", &[&users.group]);
        // The daemon's primary group is the shared one (the unit's Group=hapticd); the
        // driver has its own and the shared one beside (its unit's SupplementaryGroups);
        // the outsider has only its own.
        run_ok(
            "useradd",
            &[
                "-M",
                "-N",
                "-g",
                &users.group,
                "-s",
                "/usr/sbin/nologin",
                &users.daemon,
            ],
        );
        run_ok(
            "useradd",
            &[
                "-M",
                "-U",
                "-G",
                &users.group,
                "-s",
                "/usr/sbin/nologin",
                &users.driver,
            ],
        );
        run_ok(
            "useradd",
            &["-M", "-U", "-s", "/usr/sbin/nologin", &users.outsider],
        );
        users
    }

    fn remove(&self) {
        for u in [&self.daemon, &self.driver, &self.outsider] {
            let _ = Command::new("userdel").arg(u).output();
        }
        let _ = Command::new("groupdel").arg(&self.group).output();
    }
}

impl Drop for Users {
    fn drop(&mut self) {
        self.remove();
    }
}

/// The arrangement of the units: their runtime directory and bind mounts.
struct Arrangement {
    /// The daemon unit's runtime directory, here a scratch folder.
    runtime: PathBuf,
    /// (source, target) of each `BindPaths=`, the source moved into `runtime`.
    binds: Vec<(PathBuf, PathBuf)>,
    /// The `hapticd` binary, where every uid can run it.
    hapticd: PathBuf,
}

impl Arrangement {
    fn new(scene: &Scene, users: &Users) -> Self {
        let daemon = unit("../daemon/systemd/hapticd.service");
        let driver = unit("../driver/systemd/hapticd-omega.service");
        let dirs = values(&daemon, "RuntimeDirectory");
        let top = dirs[0];
        assert!(dirs.iter().all(|d| d.starts_with(top)), "{dirs:?}");
        let mode = u32::from_str_radix(values(&daemon, "RuntimeDirectoryMode")[0], 8).unwrap();
        assert_eq!(mode & 0o007, 0, "the runtime directory is open to others");
        let group = values(&daemon, "Group")[0];
        assert!(
            values(&driver, "SupplementaryGroups").contains(&group),
            "the driver's unit is not in the daemon's group {group}"
        );
        let runtime = scene.dir.join("run");
        for d in &dirs {
            let path = runtime.join(d.strip_prefix(top).unwrap().trim_start_matches('/'));
            std::fs::create_dir_all(&path).unwrap();
            run_ok(
                "chown",
                &[
                    &format!("{}:{}", users.daemon, users.group),
                    path.to_str().unwrap(),
                ],
            );
            std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode)).unwrap();
        }
        let binds_of = |u: &[(String, String)]| -> Vec<(PathBuf, PathBuf)> {
            values(u, "BindPaths")
                .into_iter()
                .map(|b| {
                    let (from, to) = b.split_once(':').unwrap();
                    let rest = from
                        .strip_prefix(&format!("/run/{top}"))
                        .unwrap_or_else(|| panic!("{from} is not under /run/{top}"));
                    (
                        runtime.join(rest.trim_start_matches('/')),
                        PathBuf::from(to),
                    )
                })
                .collect()
        };
        let binds = binds_of(&daemon);
        assert_eq!(binds, binds_of(&driver), "the units mount different things");
        let targets: Vec<_> = binds.iter().map(|(_, to)| to.clone()).collect();
        assert!(targets.contains(&PathBuf::from("/dev/shm")), "{targets:?}");
        assert!(
            targets.contains(&hapticd::ipc::root_dir()),
            "iceoryx2's root {} is not mounted: {targets:?}",
            hapticd::ipc::root_dir().display()
        );
        for (_, to) in &binds {
            std::fs::create_dir_all(to).unwrap();
        }
        let hapticd = scene.dir.join("hapticd");
        std::fs::copy(support::hapticd_bin(), &hapticd).unwrap();
        std::fs::set_permissions(&hapticd, std::fs::Permissions::from_mode(0o755)).unwrap();
        std::fs::set_permissions(&scene.dir, std::fs::Permissions::from_mode(0o755)).unwrap();
        Self {
            runtime,
            binds,
            hapticd,
        }
    }

    /// `program ARGS` as `user` (its groups from the user database, as systemd's
    /// `User=` gives them), in a mount namespace of its own with the units' binds.
    fn as_user(&self, user: &str, program: &Path, args: &[&str]) -> Command {
        let mut script = String::new();
        for i in 0..self.binds.len() {
            script += &format!(
                "mount --bind \"${{{}}}\" \"${{{}}}\" || exit 97; ",
                2 * i + 1,
                2 * i + 2
            );
        }
        script += &format!("shift {}; exec setpriv \"$@\"", 2 * self.binds.len());
        let mut c = Command::new("unshare");
        c.args([
            "--mount",
            "--propagation",
            "private",
            "sh",
            "-c",
            &script,
            "sh",
        ]);
        for (from, to) in &self.binds {
            c.arg(from).arg(to);
        }
        // The primary group, as the user database has it.
        let out = Command::new("id").args(["-gn", user]).output().unwrap();
        let group = String::from_utf8_lossy(&out.stdout).trim().to_owned();
        c.args(["--reuid", user, "--regid", &group, "--init-groups", "--"])
            .arg(program)
            .args(args)
            .env("RUST_LOG", "info")
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped());
        c
    }

    /// `hapticd ARGS` as `user` in the arrangement.
    fn hapticd(&self, user: &str, args: &[&str]) -> Command {
        self.as_user(user, &self.hapticd, args)
    }

    /// A shell command as `user` in the arrangement; whether it succeeded, and its
    /// stderr.
    fn shell(&self, user: &str, command: &str) -> (bool, String) {
        let out = self
            .as_user(user, Path::new("/bin/sh"), &["-c", command])
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }
}

struct Running {
    child: Child,
    log: Lines,
    out: Lines,
}

impl Running {
    fn start(mut c: Command) -> Self {
        let mut child = c.spawn().expect("unshare starts");
        let log = Lines::of(scene::Lines::gather(child.stderr.take().unwrap()));
        let out = Lines::of(scene::Lines::gather(child.stdout.take().unwrap()));
        Self { child, log, out }
    }

    /// Waits for the process to exit, at most [`PATIENCE`]; its exit code.
    fn wait(&mut self) -> Option<i32> {
        let until = Instant::now() + PATIENCE;
        while Instant::now() < until {
            if let Some(status) = self.child.try_wait().unwrap() {
                return status.code();
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        panic!("still running after {PATIENCE:?}");
    }

    /// The first force sample a `hapticd listen --jsonl` printed; fails with its log
    /// if it exits or prints none within [`PATIENCE`].
    fn first_sample(&mut self) -> serde_json::Value {
        let until = Instant::now() + PATIENCE;
        while Instant::now() < until {
            if let Some(line) = self.out.next(Duration::from_millis(200)) {
                if let Ok(v) = serde_json::from_str::<serde_json::Value>(&line)
                    && v.get("seq").is_some()
                    && v.get("event").is_none()
                {
                    return v;
                }
            } else if self.child.try_wait().unwrap().is_some() {
                break;
            }
        }
        panic!(
            "no force sample; the driver's log:\n{}",
            self.log.seen.lock().unwrap().join("\n")
        );
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn listen_args(scene: &Scene) -> Vec<String> {
    [
        "listen",
        "--jsonl",
        "--prefix",
        &scene.prefix,
        "--domain",
        &scene.domain,
        "--timeout",
        "0.5",
    ]
    .map(str::to_owned)
    .to_vec()
}

fn strs(v: &[String]) -> Vec<&str> {
    v.iter().map(String::as_str).collect()
}

#[test]
fn only_the_group_reaches_the_services_of_the_shipped_units() {
    // SAFETY: plain FFI, no arguments.
    if unsafe { libc::geteuid() } != 0 {
        support::skip("needs root to create users and mount namespaces");
        return;
    }
    // Mount namespaces, as the netns test's network namespaces, may be refused in a
    // container; then there is nothing to test here.
    match Command::new("unshare").args(["--mount", "true"]).output() {
        Ok(o) if o.status.success() => {}
        other => {
            let why = other.map_or_else(
                |e| e.to_string(),
                |o| String::from_utf8_lossy(&o.stderr).trim().to_owned(),
            );
            support::skip(&format!("mount namespaces refused on this machine: {why}"));
            return;
        }
    }
    let scene = Scene::new("acc");
    let users = Users::create();
    let arr = Arrangement::new(&scene, &users);
    let config = scene.dir.join("config.toml");
    std::fs::write(
        &config,
        format!(
            "[ipc]\nprefix = \"{}\"\ndomain = \"{}\"\n\n[rt]\npriority = 0\ninput_priority = 0\nlock_memory = false\n",
            scene.prefix, scene.domain
        ),
    )
    .unwrap();
    std::fs::set_permissions(&config, std::fs::Permissions::from_mode(0o644)).unwrap();
    let run_args = ["run", "--config", config.to_str().unwrap()];

    // The daemon as its user: its files go to the runtime directory, owned by it and
    // the group, and it says they are closed.
    let daemon = Running::start(arr.hapticd(&users.daemon, &run_args));
    daemon.log.wait_for("saying the files are closed", |l| {
        l.contains("iceoryx2's files are closed to users outside the groups")
    });
    let shm = &arr.binds[0].0;
    let mine: Vec<_> = std::fs::read_dir(shm)
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&scene.domain))
        .collect();
    assert!(!mine.is_empty(), "nothing in {}", shm.display());
    let gid = std::fs::metadata(&arr.runtime).unwrap().gid();
    for e in &mine {
        assert_eq!(e.metadata().unwrap().gid(), gid, "{:?}", e.path());
    }
    let host_shm = |domain: &str| -> Vec<String> {
        std::fs::read_dir("/dev/shm")
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(domain))
            .collect()
    };
    assert!(
        host_shm(&scene.domain).is_empty(),
        "the daemon wrote to the host's /dev/shm"
    );

    // A driver under another uid, in the group, receives forces.
    let listen = listen_args(&scene);
    let mut driver = Running::start(arr.hapticd(&users.driver, &strs(&listen)));
    let sample = driver.first_sample();
    assert!(sample["magnitude"].is_number(), "{sample}");
    drop(driver);

    // Outside the group: no reading.
    let (ok, err) = arr.shell(&users.outsider, "ls /dev/shm");
    assert!(!ok && err.contains("Permission denied"), "listed: {err}");
    let mut outsider = Running::start(arr.hapticd(&users.outsider, &strs(&listen)));
    let code = outsider.wait();
    assert_ne!(code, Some(0), "the outsider's listen exited 0");
    let refused = |r: &Running| {
        let log = r.log.seen.lock().unwrap().join("\n");
        assert!(
            log.contains("iceoryx2"),
            "refused for another reason: {log}"
        );
        eprintln!("refused: {log}");
    };
    refused(&outsider);
    assert!(
        !outsider
            .out
            .seen
            .lock()
            .unwrap()
            .iter()
            .any(|l| l.contains("\"seq\"")),
        "the outsider read a force sample"
    );
    // No injecting: `hapticd feed` publishes a twist, and cannot.
    let pty = Pty::open();
    std::fs::set_permissions(&pty.path, std::fs::Permissions::from_mode(0o666)).unwrap();
    let feed = [
        "feed",
        "--port",
        pty.path.to_str().unwrap(),
        "--vx",
        "0.3",
        "--config",
        config.to_str().unwrap(),
    ];
    let mut feeder = Running::start(arr.hapticd(&users.outsider, &feed));
    let code = feeder.wait();
    assert_ne!(code, Some(0), "the outsider's feed exited 0");
    refused(&feeder);
    // No blocking: truncating or creating a file of the services is refused.
    for (dir, what) in [("/dev/shm", "shared memory"), ("/tmp/iceoryx2", "root")] {
        for command in [
            format!("for f in {dir}/*; do : > \"$f\"; done"),
            format!(": > {dir}/{}_planted", scene.domain),
        ] {
            let (ok, err) = arr.shell(&users.outsider, &command);
            assert!(
                !ok,
                "the outsider wrote to iceoryx2's {what}: {command}: {err}"
            );
        }
    }
    // What it plants in the host's /dev/shm under the daemon's domain (an unfinished
    // dynamic config, a truncated node counter) is not the daemon's.
    for name in ["planted.dynamic", "iceoryx2_node.global_mgmt"] {
        let path = format!("/dev/shm/{}_{name}", scene.domain);
        let out = Command::new("setpriv")
            .args(["--reuid", &users.outsider, "--regid", &users.outsider])
            .args(["--init-groups", "--", "/bin/sh", "-c"])
            .arg(format!(": > {path} && chmod 200 {path}"))
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }

    // The daemon stops, starts again, and the driver is served again.
    // SAFETY: plain FFI on our own child's pid.
    unsafe { libc::kill(daemon.child.id() as i32, libc::SIGINT) };
    let mut daemon = daemon;
    assert_eq!(
        daemon.wait(),
        Some(0),
        "{:?}",
        daemon.log.seen.lock().unwrap()
    );
    drop(daemon);
    let daemon = Running::start(arr.hapticd(&users.daemon, &run_args));
    daemon
        .log
        .wait_for("running", |l| l.contains("hapticd running"));
    let mut driver = Running::start(arr.hapticd(&users.driver, &strs(&listen)));
    driver.first_sample();
    drop(driver);
    drop(daemon);
    for name in host_shm(&scene.domain) {
        let _ = std::fs::remove_file(Path::new("/dev/shm").join(name));
    }
}
