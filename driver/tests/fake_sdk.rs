//! `hapticd-omega` in its own process against the fake SDK (`fake-dhd/`): every
//! behaviour of issue 12 §1 and the driver's side of §2, proven from the fake's call
//! log, the driver's log and the services it publishes. Each test has its own service
//! prefix and iceoryx2 domain. No test asserts how long anything took; each waits for
//! what it expects with a generous timeout.

mod support;

use ipc_types::driver::DriverStats;
use ipc_types::force::flags;
use ipc_types::services;
use ipc_types::twist::TwistSample;
use std::path::Path;
use support::{Call, Driver, ForceSource, Scene, wait_for};

fn first(calls: &[Call], name: &str) -> Option<usize> {
    calls.iter().position(|c| c.name == name)
}

fn near(a: f64, b: f64) -> bool {
    (a - b).abs() < 1e-6
}

/// A force call applying (fx, fy, fz).
fn applies(c: &Call, f: [f64; 3]) -> bool {
    c.name == "dhdSetForce" && c.nums().iter().zip(f).all(|(a, b)| near(*a, b))
}

#[test]
fn a_missing_library_or_symbol_is_named() {
    let scene = Scene::new("nolib", "", "");
    let mut d = Driver::start_with_lib(&scene, Path::new("/nonexistent/libdhd.so.3"), &[]);
    assert_eq!(d.wait().code(), Some(1));
    let err = d.stderr();
    assert!(err.contains("/nonexistent/libdhd.so.3"), "{err}");
    // The C maths library loads but has none of the SDK's symbols.
    let mut d = Driver::start_with_lib(&scene, Path::new("libm.so.6"), &[]);
    assert_eq!(d.wait().code(), Some(1));
    let err = d.stderr();
    assert!(err.contains("no symbol dhdOpen"), "{err}");
}

#[test]
fn a_bad_driver_key_is_named_and_the_exit_code_is_2() {
    let scene = Scene::new("badkey", "", "rate_hz = 5.0\n");
    let mut d = Driver::start(&scene, &[]);
    assert_eq!(d.wait().code(), Some(2));
    let err = d.stderr();
    assert!(err.contains("driver.rate_hz: must lie in"), "{err}");
}

#[test]
fn a_device_that_is_not_an_omega_is_refused_unless_any_device() {
    // 63 is DHD_DEVICE_DELTA3.
    let scene = Scene::new("type", "type 63\n", "");
    let mut d = Driver::start(&scene, &[]);
    assert_eq!(d.wait().code(), Some(1));
    let err = d.stderr();
    assert!(
        err.contains("type 63") && err.contains("--any-device"),
        "{err}"
    );
    let calls = scene.calls();
    assert!(first(&calls, "dhdEnableForce").is_none(), "{calls:?}");
    assert!(first(&calls, "dhdClose").is_some(), "{calls:?}");

    let mut d = Driver::start(&scene, &["--any-device"]);
    wait_for("force enabled", || {
        scene
            .calls()
            .iter()
            .any(|c| c.name == "dhdEnableForce" && c.args == ["1"])
            .then_some(())
    });
    assert_eq!(d.terminate().code(), Some(0));
}

#[test]
fn start_up_opens_checks_sets_the_watchdog_then_enables_force_with_the_id_given() {
    let scene = Scene::new("order", "id 5\ntype 37\n", "device = 5\nwatchdog = 0.02\n");
    let mut d = Driver::start(&scene, &[]);
    let calls = wait_for("force enabled", || {
        let calls = scene.calls();
        first(&calls, "dhdEnableForce").map(|_| calls)
    });
    let at = |name| first(&calls, name).unwrap_or_else(|| panic!("no {name} in {calls:?}"));
    let (open, ty, wd, en) = (
        at("dhdOpenID"),
        at("dhdGetSystemType"),
        at("dhdSetWatchdog"),
        at("dhdEnableForce"),
    );
    assert!(open < ty && ty < wd && wd < en, "{calls:?}");
    // 20 ms in dhdSetWatchdog's units of 125 µs.
    assert_eq!(calls[wd].args, ["160"]);
    assert_eq!(calls[wd].rc, "0");
    assert_eq!(calls[en].args, ["1"]);
    assert_eq!(calls[open].rc, "5");
    assert!(first(&calls, "dhdOpen").is_none(), "{calls:?}");
    assert_eq!(d.terminate().code(), Some(0));
    // Every call carried the device's ID, none the header's default of -1.
    let calls = scene.calls();
    assert!(
        calls.iter().all(|c| c.id.as_deref() == Some("5")),
        "{calls:?}"
    );
    assert!(d.stderr().contains("omega.7 left-handed"), "{}", d.stderr());
}

#[test]
fn the_applied_force_is_the_published_force_plus_the_centring_spring() {
    // The handle rests 1 cm along x, moving at 0.1 m/s along y: the spring adds
    // −50 N/m · 0.01 m along x and the damper −2 N·s/m · 0.1 m/s along y.
    let scene = Scene::new("force", "position 1 0.01 0 0\nvelocity 1 0 0.1 0\n", "");
    let _source = ForceSource::start(&scene, [1.5, -0.5, 0.25], 0);
    let mut d = Driver::start(&scene, &[]);
    wait_for("the obstacle force and the spring applied", || {
        scene
            .calls()
            .iter()
            .any(|c| applies(c, [1.0, -0.7, 0.25]))
            .then_some(())
    });
    assert_eq!(d.terminate().code(), Some(0));
}

#[test]
fn the_watchdog_zeroes_the_force_when_samples_stop_and_recovers() {
    let scene = Scene::new("watchdog", "", "");
    let source = ForceSource::start(&scene, [2.0, 0.0, 0.0], 0);
    let mut d = Driver::start(&scene, &[]);
    let applied = |from: usize, f: [f64; 3]| {
        wait_for(&format!("{f:?} applied"), || {
            scene.calls()[from.min(scene.calls().len())..]
                .iter()
                .position(|c| applies(c, f))
                .map(|i| i + from)
        })
    };
    let pushing = applied(0, [2.0, 0.0, 0.0]);
    source.pause(true);
    d.wait_for_log("watchdog: no fresh force sample");
    let zero = applied(pushing, [0.0; 3]);
    source.pause(false);
    d.wait_for_log("watchdog: force samples are back");
    applied(zero, [2.0, 0.0, 0.0]);
    assert_eq!(d.terminate().code(), Some(0));
    // Said once per change: every trip is followed by its recovery before the next.
    let err = d.stderr();
    let events: Vec<&str> = err
        .lines()
        .filter_map(|l| {
            if l.contains("no fresh force sample") {
                Some("trip")
            } else if l.contains("samples are back") {
                Some("back")
            } else {
                None
            }
        })
        .collect();
    assert!(!events.is_empty());
    for pair in events.windows(2) {
        assert_ne!(pair[0], pair[1], "{err}");
    }
}

#[test]
fn sigterm_zeroes_the_force_waits_one_period_disables_and_closes() {
    stops_in_order_on(libc::SIGTERM, "sigterm");
}

#[test]
fn sigint_zeroes_the_force_waits_one_period_disables_and_closes() {
    // Ctrl-C at the operator's terminal, and the shipped unit's KillSignal: the same
    // sequence as SIGTERM.
    stops_in_order_on(libc::SIGINT, "sigint");
}

/// The driver stopped by `signal`: exit code 0, the force zeroed, one period's wait,
/// the force disabled, the device closed, and a zero command last.
fn stops_in_order_on(signal: i32, tag: &str) {
    let scene = Scene::new(tag, "", "");
    let _source = ForceSource::start(&scene, [3.0, 0.0, 0.0], 0);
    let ipc = scene.ipc("test-command-reader");
    let commands = ipc
        .subscriber::<TwistSample>(services::COMMAND, services::COMMAND_QOS)
        .unwrap();
    let mut d = Driver::start(&scene, &[]);
    // Receiving while the driver runs connects the reader to its publisher, so what
    // the driver sends last is still there to read after it exited.
    let mut last = None;
    let read = |last: &mut Option<TwistSample>| {
        while let Ok(Some(s)) = commands.receive() {
            *last = Some(*s);
        }
    };
    wait_for("the force applied and a command", || {
        read(&mut last);
        (scene.calls().iter().any(|c| applies(c, [3.0, 0.0, 0.0])) && last.is_some()).then_some(())
    });
    assert_eq!(d.stop_by(signal).code(), Some(0), "{}", d.stderr());
    read(&mut last);
    let calls = scene.calls();
    let n = calls.len();
    assert!(n >= 3, "{calls:?}");
    let (zero, disable, close) = (&calls[n - 3], &calls[n - 2], &calls[n - 1]);
    assert!(applies(zero, [0.0; 3]), "{zero:?}");
    assert_eq!(
        (disable.name.as_str(), disable.args.as_slice()),
        ("dhdEnableForce", &["0".to_owned()][..])
    );
    assert_eq!(close.name, "dhdClose");
    // One period (1 ms at 1 kHz) at least between zeroing and disabling.
    assert!(disable.ns - zero.ns >= 1_000_000, "{zero:?} {disable:?}");
    // The last command is zero.
    let last = last.expect("commands");
    assert_eq!((last.vx_mps, last.vy_mps, last.wz_radps), (0.0, 0.0, 0.0));
}

#[test]
fn a_vanished_device_is_logged_once_zeroed_and_reopened_with_backoff() {
    // About 3 calls a tick: the device vanishes after about a second, for a second.
    let scene = Scene::new("vanish", "vanish 3000 1.0\n", "");
    let _source = ForceSource::start(&scene, [1.0, 0.0, 0.0], 0);
    let mut d = Driver::start(&scene, &[]);
    d.wait_for_log("device back");
    assert_eq!(d.terminate().code(), Some(0));
    let err = d.stderr();
    assert_eq!(err.matches("device lost").count(), 1, "{err}");
    assert!(err.contains("device vanished"), "{err}");
    let calls = scene.calls();
    let lost = calls
        .iter()
        .position(|c| c.rc == "-1")
        .expect("a failed call");
    // Zeroed (attempted: the device is gone), closed, then opening fails until it is
    // back, then the start-up again in its order.
    assert!(
        applies(&calls[lost + 1], [0.0; 3]),
        "{:?}",
        &calls[lost..lost + 2]
    );
    assert_eq!(calls[lost + 2].name, "dhdClose");
    let opens: Vec<&Call> = calls[lost..]
        .iter()
        .filter(|c| c.name == "dhdOpen")
        .collect();
    assert!(opens.len() >= 2, "{opens:?}");
    assert!(
        opens[..opens.len() - 1].iter().all(|c| c.rc == "-1"),
        "{opens:?}"
    );
    // The waits before each attempt double from the scene's driver.reopen_min (50 ms)
    // up to its driver.reopen_max (200 ms): 50, 100, 200, 200, … A wait never ends
    // early (each counts from after the failed attempt, by the same CLOCK_MONOTONIC
    // as the fake's stamps; the first from the start of the tick that lost the device,
    // a moment before its failed call); it may end late by a scheduling delay, so a
    // wait is only required to be shorter than the next doubling would be, which is
    // what tells the doubling and the cap apart.
    let stamps: Vec<u64> = std::iter::once(calls[lost].ns)
        .chain(opens.iter().map(|c| c.ns))
        .collect();
    let waits_ms: Vec<f64> = stamps
        .windows(2)
        .map(|w| (w[1] - w[0]) as f64 / 1e6)
        .collect();
    assert!(waits_ms.len() >= 4, "{waits_ms:?}");
    for (i, &wait) in waits_ms.iter().enumerate() {
        let expected = (50.0 * f64::from(1 << i.min(8))).min(200.0);
        let early = if i == 0 { 2.0 } else { 0.0 };
        assert!(
            wait >= expected - early && wait < 2.0 * expected,
            "wait {i} of {waits_ms:?} ms: {expected} ms expected"
        );
    }
    let reopened = lost
        + calls[lost..]
            .iter()
            .position(|c| c.name == "dhdOpen" && c.rc == "0")
            .unwrap();
    let after: Vec<&str> = calls[reopened..]
        .iter()
        .map(|c| c.name.as_str())
        .take(5)
        .collect();
    assert_eq!(
        after,
        [
            "dhdOpen",
            "dhdGetSystemType",
            "dhdSetWatchdog",
            "dhdSetForce",
            "dhdEnableForce"
        ]
    );
}

#[test]
fn timeguard_and_saturation_are_counted_an_error_reopens_and_stats_are_published() {
    let scene = Scene::new(
        "counts",
        "comfreq 3.5\nreturn dhdSetForce 100 199 2\nreturn dhdGetPosition 300 349 1\n\
         return dhdGetLinearVelocity 500 500 -1\n",
        "",
    );
    let _source = ForceSource::start(&scene, [0.5, 0.0, 0.0], 0);
    let ipc = scene.ipc("test-stats-reader");
    let stats = ipc
        .subscriber::<DriverStats>(services::DRIVER_STATS, services::DRIVER_STATS_QOS)
        .unwrap();
    let mut d = Driver::start(&scene, &[]);
    let s = wait_for("the counts in driver_stats", || {
        hapticd_omega::ipc::receive_newest(&stats).filter(|s| {
            s.reopens == 1 && s.saturated >= 100 && s.timeguard >= 50 && s.device_up == 1
        })
    });
    // The 2s and 1s are counted, not errors; the one −1 is an error and a reopen.
    assert_eq!((s.saturated, s.timeguard, s.errors), (100, 50, 1), "{s:?}");
    assert_eq!(s.device_type, 33);
    assert!(near(s.com_freq_hz, 3500.0), "{s:?}");
    assert!(
        s.ticks > 0 && s.jitter.count > 0 && s.sample_age.count > 0,
        "{s:?}"
    );
    assert_eq!(s.armed, 1, "the fake's handle rests at the centre: {s:?}");
    d.wait_for_log("driver: ");
    assert_eq!(d.terminate().code(), Some(0));
    assert_eq!(d.stderr().matches("device lost").count(), 1);
}

#[test]
fn the_command_waits_for_a_deliberate_start_and_is_zero_when_stale_or_stopped() {
    // Pushed 3 cm forward from the start, at the centre from the 1500th reading, then
    // 3 cm forward again from the 2500th.
    let scene = Scene::new(
        "command",
        "position 1 0.03 0 0\nposition 1500 0 0 0\nposition 2500 0.03 0 0\n",
        "",
    );
    let source = ForceSource::start(&scene, [0.0; 3], 0);
    let ipc = scene.ipc("test-command-reader");
    let commands = ipc
        .subscriber::<TwistSample>(services::COMMAND, services::COMMAND_QOS)
        .unwrap();
    let mut seen: Vec<TwistSample> = Vec::new();
    let mut collect = |seen: &mut Vec<TwistSample>| {
        while let Ok(Some(s)) = commands.receive() {
            seen.push(*s);
        }
    };
    let mut d = Driver::start(&scene, &[]);
    // 20 (m/s)/m beyond the 5 mm dead band: 0.5 m/s.
    let moving = |s: &TwistSample| near(s.vx_mps, 0.5) && s.vy_mps == 0.0 && s.wz_radps == 0.0;
    wait_for("the command to follow the handle", || {
        collect(&mut seen);
        seen.iter().any(moving).then_some(())
    });
    let calls = scene.calls();
    let centred = calls
        .iter()
        .find(|c| c.name == "dhdGetPosition" && c.nums()[0] == 0.0)
        .expect("the handle centred")
        .ns;
    let before: Vec<&TwistSample> = seen.iter().filter(|s| s.stamp_ns < centred).collect();
    assert!(
        before.len() >= 5,
        "{} commands before the centre",
        before.len()
    );
    assert!(
        before
            .iter()
            .all(|s| s.vx_mps == 0.0 && s.vy_mps == 0.0 && s.wz_radps == 0.0),
        "a command moved before the deliberate start"
    );

    // STALE_LINK from the operator's daemon: zero; cleared: it follows again.
    source.set_flags(flags::STALE_LINK);
    let zero_after = |seen: &mut Vec<TwistSample>,
                      collect: &mut dyn FnMut(&mut Vec<TwistSample>)| {
        let from = seen.len();
        wait_for("a zero command", || {
            collect(seen);
            seen[from..].iter().any(|s| s.vx_mps == 0.0).then_some(())
        });
    };
    zero_after(&mut seen, &mut collect);
    source.set_flags(0);
    let from = seen.len();
    wait_for("the command back", || {
        collect(&mut seen);
        seen[from..].iter().any(moving).then_some(())
    });
    // The force samples stop: the watchdog trips and the command is zero.
    source.pause(true);
    d.wait_for_log("watchdog: no fresh force sample");
    zero_after(&mut seen, &mut collect);
    source.pause(false);
    let from = seen.len();
    wait_for("the command back after the watchdog", || {
        collect(&mut seen);
        seen[from..].iter().any(moving).then_some(())
    });
    assert_eq!(d.terminate().code(), Some(0));
    collect(&mut seen);
    let last = seen.last().unwrap();
    assert_eq!((last.vx_mps, last.vy_mps, last.wz_radps), (0.0, 0.0, 0.0));
}
