//! Inputs that must never reach the hand wrongly (issue 11): absurd twists are
//! refused and flagged, configuration reloads wait for a whole file, numbers on the
//! command line are validated, and the tools exit when they should.

mod support;

use ipc_types::force::flags;
use std::time::Duration;
use support::daemon::{Rig, SPEED, flags_of, magnitude, pushing};

/// Item 8: with `--vx 9e307` for 2.5 s and then a sane twist again, the force stayed
/// at 0 N with NO_THREAT until a restart. Now the absurd twist is refused, counted and
/// flagged FAULT, and the force comes back with the sane twist.
#[test]
fn an_absurd_twist_is_refused_flagged_and_does_not_poison_the_dead_reckoning() {
    let rig = Rig::start("twist", "", &[]);
    let listener = rig.listener(0.05);
    listener.until("pushing back", pushing);
    for (vx, wz) in [(9e307, 0.0), (f64::NAN, 0.0), (0.3, f64::INFINITY)] {
        rig.twist.set(vx, 0.0, wz);
        let faulted = listener.until("flagged FAULT", |v| flags_of(v) & flags::FAULT != 0);
        let v = faulted.last().unwrap();
        assert!(magnitude(v).is_finite(), "{v}");
        // Let it last, as in the report (2.5 s), so dead reckoning would have run on it.
        std::thread::sleep(Duration::from_millis(2500));
        rig.twist.set(SPEED, 0.0, 0.0);
        // The samples of the refusal are still queued; then the fault clears, and the
        // force is what it was before.
        listener.until("without FAULT", |v| flags_of(v) & flags::FAULT == 0);
        listener.until("pushing back again", pushing);
    }
    let line = rig.daemon.log.wait_for("a report counting refusals", |l| {
        l.contains("stats #") && !l.contains("twists_refused=0")
    });
    assert!(line.contains("twists_refused="), "{line}");
    assert!(
        rig.daemon.log.any(|l| l.contains("twist refused")),
        "the refusal is logged"
    );
    // And `<prefix>/stats` carries the count, for a driver or `hapticd view`; no
    // command was sent, so none was refused.
    let stats = support::remote::stats_watch(&rig.scene.prefix, &rig.scene.domain);
    stats.until(
        "a stats sample counting the refused twists",
        Duration::from_secs(30),
        |all| {
            all.iter()
                .any(|s| s.twists_refused > 0 && s.commands_refused == 0)
        },
    );
}

/// Runs `hapticd args…` and asserts that it refuses the input with exit 2 and a
/// message naming `flag`, without a panic.
fn refused(args: &[&str], flag: &str) {
    // `--flag=-inf`: clap takes "-inf" after a space for a cluster of short flags.
    let mut joined: Vec<String> = Vec::new();
    for a in args {
        match joined.last_mut() {
            Some(prev) if prev.starts_with("--") && a.starts_with('-') && !a.starts_with("--") => {
                *prev = format!("{prev}={a}");
            }
            _ => joined.push((*a).to_owned()),
        }
    }
    let args: Vec<&str> = joined.iter().map(String::as_str).collect();
    let args = &args[..];
    let out = support::hapticd(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(err.contains(flag), "{args:?} does not name {flag}: {err}");
    assert!(!err.contains("panicked"), "{args:?}: {err}");
}

/// Item 10: `feed --rate nan` panicked; `geometry` took `--horizon 0`, `--horizon -1`,
/// `--range -1`, and answered `--vx 1e160` with `in_path: true` and no path length.
/// Every numeric flag now refuses nan, inf and what is out of its range with exit 2.
#[test]
fn every_numeric_flag_refuses_bad_numbers_naming_the_flag() {
    let bad = ["nan", "inf", "-inf", "1e309"];
    let feed = |flag: &str, v: &str| {
        let args = ["feed", "--port", "/dev/null", flag, v];
        refused(&args, flag);
    };
    for v in bad.iter().chain(&["0", "-1"]) {
        feed("--rate", v);
        feed("--wall", v);
    }
    feed("--rate", "1e308");
    for v in bad.iter().chain(&["1e160", "-9e307"]) {
        feed("--vx", v);
        feed("--wz", v);
    }
    let point = |extra: &[&str], flag: &str| {
        let mut args = vec!["geometry", "point", "--model", "exact", "--at", "1.5,0"];
        args.extend_from_slice(extra);
        refused(&args, flag);
    };
    for v in bad.iter().chain(&["1e160", "-1e160"]) {
        point(&["--vx", v, "--wz", "0"], "--vx");
        point(&["--vx", "0.3", "--wz", v], "--wz");
        point(&["--vx", "0.3", "--wz", "0", "--vy", v], "--vy");
    }
    for v in bad.iter().chain(&["0", "-1"]) {
        point(&["--vx", "0.3", "--wz", "0", "--horizon", v], "--horizon");
        refused(
            &[
                "geometry",
                "area",
                "--model",
                "thesis",
                "--rcor",
                v,
                "--quadrant",
                "1",
            ],
            "--rcor",
        );
    }
    for v in ["nan", "inf", "x"] {
        refused(
            &[
                "geometry",
                "point",
                "--model",
                "exact",
                "--vx",
                "0.3",
                "--wz",
                "0",
                "--at",
                &format!("{v},0"),
            ],
            "--at",
        );
    }
    for v in bad.iter().chain(&["-1"]) {
        let reading = |flag: &str, value: &str| {
            let mut args = vec![
                "geometry", "reading", "--sensor", "8", "--range", "1.5", "--vx", "0.3", "--wz",
                "0",
            ];
            let at = args.iter().position(|a| *a == flag).unwrap();
            args[at + 1] = value;
            refused(&args, flag);
        };
        reading("--range", v);
        if *v != "-1" {
            reading("--vx", v);
            reading("--wz", v);
        }
    }
    refused(
        &[
            "geometry", "reading", "--sensor", "8", "--range", "1.5", "--vx", "1e160", "--wz", "0",
        ],
        "--vx",
    );
    for v in bad.iter().chain(&["-1"]) {
        refused(
            &["plot", "laws", "--speed", v, "--out", "/dev/null"],
            "--speed",
        );
    }
}

/// Item 9: `listen --timeout inf` or `1e308` turned the watchdog off, and `nan`, `0`
/// and `-1` were accepted. Each is refused now, as is `--duration` out of range.
#[test]
fn the_watchdog_timeout_must_be_a_real_one() {
    for v in ["inf", "1e308", "nan", "0", "-1", "10.5"] {
        refused(&["listen", "--timeout", v], "--timeout");
    }
    for v in ["nan", "0", "-1"] {
        refused(&["listen", "--duration", v], "--duration");
    }
}

/// Item 9: the reference driver takes SCHED_FIFO when it can, as a real driver would.
#[test]
fn the_driver_runs_under_sched_fifo_when_it_may() {
    // SAFETY: plain FFI, no arguments.
    if unsafe { libc::geteuid() } != 0 {
        eprintln!("skipped: SCHED_FIFO needs root or CAP_SYS_NICE here");
        return;
    }
    let scene = support::daemon::Scene::new("fifo");
    let mut child = std::process::Command::new(support::hapticd_bin())
        .args([
            "listen",
            "--jsonl",
            "--duration",
            "20",
            "--prefix",
            &scene.prefix,
            "--domain",
            &scene.domain,
        ])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let stat = format!("/proc/{}/stat", child.id());
    let until = std::time::Instant::now() + support::daemon::PATIENCE;
    let mut policy = None;
    while std::time::Instant::now() < until {
        // Field 41 is the scheduling policy; 1 is SCHED_FIFO. The command name may hold
        // spaces, so the fields are counted after its closing parenthesis.
        if let Ok(text) = std::fs::read_to_string(&stat)
            && let Some((_, rest)) = text.rsplit_once(')')
        {
            policy = rest.split_whitespace().nth(38).map(str::to_owned);
            if policy.as_deref() == Some("1") {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    let _ = child.kill();
    let _ = child.wait();
    assert_eq!(policy.as_deref(), Some("1"), "scheduling policy of listen");
}

/// Item 13: `--record` onto a full disk was reported only at shutdown, with exit 0,
/// and the cut-off recording could not be replayed (`EOF while parsing`). Now the
/// failure is reported at once, the daemon runs on, exits non-zero, and the recording
/// replays up to its last whole entry.
#[test]
fn a_recording_onto_a_full_disk_stops_at_once_and_still_replays() {
    let scene = support::daemon::Scene::new("full");
    let dir = scene.dir.join("tiny");
    std::fs::create_dir_all(&dir).unwrap();
    let mounted = std::process::Command::new("mount")
        .args(["-t", "tmpfs", "-o", "size=64k", "tmpfs"])
        .arg(&dir)
        .output();
    match mounted {
        Ok(o) if o.status.success() => {}
        Ok(o) => {
            eprintln!(
                "skipped: cannot mount a small tmpfs (needs root): {}",
                String::from_utf8_lossy(&o.stderr)
            );
            return;
        }
        Err(e) => {
            eprintln!("skipped: cannot run mount: {e}");
            return;
        }
    }
    struct Unmount(std::path::PathBuf);
    impl Drop for Unmount {
        fn drop(&mut self) {
            let _ = std::process::Command::new("umount").arg(&self.0).status();
        }
    }
    let _unmount = Unmount(dir.clone());
    let recording = dir.join("session.jsonl");
    let pty = support::daemon::Pty::open();
    let config = scene.config(&pty.path, "");
    let _twist = support::daemon::TwistSource::start(&scene.prefix, &scene.domain, SPEED, 0.0, 0.0);
    let mut daemon = scene.daemon(&config, &["--record", recording.to_str().unwrap()]);
    let feeder = support::daemon::Feeder::start(pty.writer(), Duration::from_millis(50), |seq| {
        hapticd::tools::cli::feed::wall_frame(seq, support::daemon::WALL_M)
    });
    let line = daemon.log.wait_for("the recording failing", |l| {
        l.contains("writing the recording failed")
    });
    assert!(line.contains("recording stopped"), "{line}");
    // The daemon runs on: the force is still there.
    let listener = scene.listener(0.05);
    listener.until("pushing back after the failure", pushing);
    daemon.signal(libc::SIGINT);
    // Exit code 6, an output that could not be written (README, failure table).
    assert_eq!(daemon.wait(), Some(6), "a failed recording exits non-zero");
    feeder.stop();
    let out = support::hapticd(&["replay", recording.to_str().unwrap()]);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert!(out.status.success(), "{stdout}{stderr}");
    assert!(stdout.contains("replayed "), "{stdout}");
    assert!(!stdout.contains("replayed 0 force"), "{stdout}");
}

/// The CPUs in a `Cpus_allowed_list` of `/proc/…/status` ("0-2,5").
fn cpu_list(s: &str) -> Vec<usize> {
    s.split(',')
        .filter(|p| !p.is_empty())
        .flat_map(|p| match p.split_once('-') {
            Some((a, b)) => a.parse().unwrap()..=b.parse().unwrap(),
            None => p.parse().unwrap()..=p.parse().unwrap(),
        })
        .collect()
}

/// The CPUs each thread of `pid` may use, by thread name; the main thread is named
/// "main".
fn threads_cpus(pid: u32) -> Vec<(String, Vec<usize>)> {
    let mut out = Vec::new();
    for task in std::fs::read_dir(format!("/proc/{pid}/task")).unwrap() {
        let task = task.unwrap();
        let main = task.file_name().to_str() == Some(pid.to_string().as_str());
        let dir = task.path();
        let (Ok(comm), Ok(status)) = (
            std::fs::read_to_string(dir.join("comm")),
            std::fs::read_to_string(dir.join("status")),
        ) else {
            continue;
        };
        let list = status
            .lines()
            .find_map(|l| l.strip_prefix("Cpus_allowed_list:"))
            .unwrap_or("")
            .trim();
        let name = if main { "main" } else { comm.trim() };
        out.push((name.to_owned(), cpu_list(list)));
    }
    out
}

/// Item 5: a reloaded configuration is read and parsed off the loop's CPU. With the loop
/// pinned (`rt.cpu`), the watcher that parses it (the main thread) and the reporter may
/// run on every other CPU, never the loop's.
#[test]
fn the_configuration_is_parsed_off_the_loops_cpu() {
    let mine = threads_cpus(std::process::id())
        .into_iter()
        .find(|(n, _)| n == "main")
        .map(|(_, c)| c)
        .unwrap_or_default();
    if mine.len() < 2 {
        support::skip("one CPU: nothing to keep the watcher off");
        return;
    }
    let cpu = *mine.last().unwrap();
    let rig = Rig::start("offcpu", &format!("[rt]\ncpu = {cpu}\n"), &[]);
    let listener = rig.listener(0.05);
    listener.until("pushing back", pushing);
    let pinned = rig
        .daemon
        .log
        .wait_for("the loop's start line", |l| l.contains("haptic loop at"));
    if !pinned.contains("pinned true") {
        support::skip(&format!("the loop could not be pinned here: {pinned}"));
        return;
    }
    let pid = rig.daemon.pid().unwrap();
    let threads = threads_cpus(pid);
    let of = |name: &str| {
        threads
            .iter()
            .find(|(n, _)| n == name)
            .map(|(_, c)| c.clone())
            .unwrap_or_else(|| panic!("no thread {name}: {threads:?}"))
    };
    assert_eq!(of("hapticd-loop"), [cpu], "{threads:?}");
    for name in ["main", "hapticd-report"] {
        let cpus = of(name);
        assert!(
            !cpus.is_empty() && !cpus.contains(&cpu),
            "{name}: {threads:?}"
        );
    }
}
