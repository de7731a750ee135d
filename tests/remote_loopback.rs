//! Issue 12 §3, the loopback test: a robot `hapticd run` on the simulator and an
//! operator `hapticd run` linked over Zenoh on 127.0.0.1. The operator's own 1 kHz loop
//! pushes on the robot's obstacles; the operator's `<prefix>/command` reaches the
//! robot's; a robot frozen by SIGSTOP (the loopback's cut link) gives STALE_LINK within
//! `remote.stale_after` and the force at zero within `remote.stale_after +
//! haptics.fade` of the freeze, plus a stated slack, and is picked up again when
//! thawed; a robot that goes away gives STALE_LINK and the fade at the operator, and a
//! zero command would have gone out at the robot before; a robot that comes back is
//! picked up again by itself.
//!
//! `hapticd-omega` and the simulated base following the command (branches `omega` and
//! `intent`) are stood in for by a test-side publisher of `<prefix>/command` and
//! subscribers of `<prefix>/force` and of the robot's `<prefix>/command`.

mod support;

use std::time::Duration;
use support::daemon::Scene;
use support::remote::{
    CommandSource, assert_fade_after_cut, command_watch, config, fade, force_watch, free_port,
    stale_link, stats_watch,
};

const PATIENCE: Duration = Duration::from_secs(30);

#[test]
fn robot_and_operator_over_loopback() {
    let (robot, operator) = (Scene::new("rrob"), Scene::new("rop"));
    let port = free_port();
    let key = format!("{}/link", robot.domain);
    let robot_config = config(
        &robot,
        "robot",
        &format!("role = \"robot\"\nlisten = [\"tcp/127.0.0.1:{port}\"]\nkey_prefix = \"{key}\"\n"),
        "",
    );
    let operator_config = config(
        &operator,
        "operator",
        &format!(
            "role = \"operator\"\nconnect = [\"tcp/127.0.0.1:{port}\"]\nkey_prefix = \"{key}\"\n"
        ),
        "",
    );
    // The operator first: its connect is retried until the robot listens.
    let operator_daemon = operator.daemon(&operator_config, &[]);
    operator_daemon
        .log
        .wait_for("the operator's link", |l| l.contains("remote: operator on"));
    let mut robot_daemon = robot.daemon(&robot_config, &[]);
    // The clock and the first snapshot come in either order.
    operator_daemon
        .log
        .wait_for_in_any_order("the clock", |l| l.contains("remote: clock synchronised"));
    operator_daemon
        .log
        .wait_for_in_any_order("the snapshots", |l| {
            l.contains("remote: snapshots from the robot")
        });

    // The operator's loop feels the robot's corridor, on a fresh link.
    let forces = force_watch(&operator.prefix, &operator.domain);
    let at_robot = command_watch(&robot.prefix, &robot.domain);
    let handle = CommandSource::start(&operator.prefix, &operator.domain, 0.3);
    forces.until("force on a fresh link", PATIENCE, |s| {
        s.iter()
            .any(|s| !stale_link(s) && s.range_seq > 0 && s.magnitude_n > 0.05)
    });
    // The operator's statistics report the link's clock: on one machine the true offset
    // is 0, and the estimate is off by at most half the round trip.
    let stats = stats_watch(&operator.prefix, &operator.domain);
    let with_clock = stats.until("the link's clock in <prefix>/stats", PATIENCE, |s| {
        s.iter().any(|s| s.link_rtt_ns > 0)
    });
    let clocked = with_clock.iter().find(|s| s.link_rtt_ns > 0).unwrap();
    assert!(
        clocked.link_offset_ns.unsigned_abs() <= clocked.link_rtt_ns / 2 + 1,
        "offset {} ns with a round trip of {} ns",
        clocked.link_offset_ns,
        clocked.link_rtt_ns
    );
    drop(stats);

    // The robot's frames come through in order, each used by the operator's loop.
    let all = forces.all();
    let fresh: Vec<_> = all.iter().filter(|s| !stale_link(s)).collect();
    assert!(fresh.windows(2).all(|w| w[1].range_seq >= w[0].range_seq));
    assert!(fresh.last().unwrap().range_seq > fresh[0].range_seq);

    // The handle's command reaches the robot's <prefix>/command.
    at_robot.until("the command at the robot", PATIENCE, |c| {
        c.iter().filter(|c| (c.vx_mps - 0.3).abs() < 1e-9).count() > 20
    });
    // The handle stops (a driver that stopped): the robot publishes one zero command.
    handle.stop();
    let commands = at_robot.until("a zero command at the robot", PATIENCE, |c| {
        c.last().is_some_and(|c| c.vx_mps == 0.0)
    });
    std::thread::sleep(Duration::from_millis(500));
    let after = at_robot.all();
    assert_eq!(
        after.len(),
        commands.len(),
        "one zero command, then nothing"
    );
    let last_moving = commands.iter().rev().nth(1).unwrap();
    let zero = commands.last().unwrap();
    // By the robot's own stamps (the operator moved its commands into the robot's
    // clock): the zero came remote.stale_after after the last command, plus the
    // forwarding's poll.
    let gap = zero.stamp_ns - last_moving.stamp_ns;
    assert!(
        (95_000_000..=150_000_000).contains(&gap),
        "zero command {gap} ns after the last one"
    );

    // The robot freezes (SIGSTOP: the kernel stops every thread at once, so nothing
    // is sent after it, while its connection stays open: a cut link on the loopback).
    // STALE_LINK within remote.stale_after and the force at zero within
    // stale_after + fade, measured from the moment of the freeze.
    forces.until("a fresh link pushing back", PATIENCE, |s| {
        s.last()
            .is_some_and(|s| !stale_link(s) && s.magnitude_n > 0.05)
    });
    let cut_ns = hapticd::time::monotonic_ns();
    robot_daemon.signal(libc::SIGSTOP);
    let samples = forces.until("STALE_LINK and zero force", PATIENCE, |s| {
        s.iter()
            .any(|s| s.stamp_ns > cut_ns && stale_link(s) && s.magnitude_n == 0.0)
    });
    assert_fade_after_cut(&samples, cut_ns, 0.0);
    // Thawed, it is picked up again by itself.
    let seen = forces.all().len();
    robot_daemon.signal(libc::SIGCONT);
    forces.until("a fresh link after the freeze", PATIENCE, |s| {
        s[seen..].iter().any(|s| !stale_link(s) && s.range_seq > 0)
    });

    // The robot goes away: STALE_LINK, and the force fades to zero within
    // stale_after + fade, by the operator's stamps.
    // Counted before the stop: however long the stop and this thread take, the fresh
    // samples before the first stale one stay in the window.
    let seen = forces.all().len();
    robot_daemon.signal(libc::SIGTERM);
    let code = robot_daemon.wait();
    assert_eq!(
        code,
        Some(0),
        "the robot's log:\n{}",
        robot_daemon.log.seen.lock().unwrap().join("\n")
    );
    let samples = forces.until("STALE_LINK and zero force", PATIENCE, |s| {
        s[seen.saturating_sub(1)..]
            .iter()
            .any(|s| stale_link(s) && s.magnitude_n == 0.0)
    });
    let (to_stale, to_zero) = fade(&samples[seen.saturating_sub(1)..]).expect("a fade");
    // The newest frame the operator had was at most one frame period (≈50 ms) older
    // than the last snapshot, which went stale after remote.stale_after (100 ms).
    assert!(
        to_stale <= 200_000_000,
        "STALE_LINK {to_stale} ns after the newest frame"
    );
    assert!(to_zero <= 201_000_000, "zero {to_zero} ns after STALE_LINK");

    // The robot comes back on the same endpoint: the link recovers by itself.
    let robot_again = robot.daemon(&robot_config, &[]);
    robot_again
        .log
        .wait_for("the robot's link", |l| l.contains("remote: robot on"));
    let seen = forces.all().len();
    forces.until("a fresh link again", PATIENCE, |s| {
        s[seen..].iter().any(|s| !stale_link(s) && s.range_seq > 0)
    });
    drop(operator_daemon);
    drop(robot_again);
}
