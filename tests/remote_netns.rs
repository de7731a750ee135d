//! Issue 12 §3, the network-namespace test: the telepresence loop of
//! tests/telepresence.rs with the robot and the operator station in two network
//! namespaces joined by a veth pair (iproute2's `ip netns`), as two machines on one
//! link. In the operator's namespace `hapticd run` and `hapticd-omega` on the fake SDK,
//! whose handle is pushed forward; in the robot's `hapticd run` with the simulator
//! driven by the forwarded command towards the wall of `wall_head_on`.
//!
//! Cutting the link (`ip link set … down`) must give, measured from the moment of the
//! cut (the test's CLOCK_MONOTONIC just before the `ip` command; namespaces share that
//! clock, so the daemons' stamps compare with it):
//! - STALE_LINK at the operator within `remote.stale_after` (100 ms),
//! - the force faded to zero there within `remote.stale_after + haptics.fade`
//!   (100 ms + 200 ms), and the handle back to its centring spring alone,
//! - one zero command at the robot within `remote.stale_after` (plus the forwarding's
//!   2 ms poll), and the platform braking to rest;
//!
//! each with a slack of 25 ms for what is not the daemons' doing
//! ([`support::remote::LINK_SLACK_NS`]). Restoring the link recovers by itself: a
//! fresh link, the wall's force on the handle, the command at the robot and the
//! platform driving again.
//!
//! The test's own iceoryx2 ports stay in the host's network namespace: iceoryx2 works
//! through shared memory and files, which `ip netns exec` does not separate.
//!
//! Where the machine refuses namespaces (no CAP_SYS_ADMIN, no iproute2), the test
//! says so on the process's standard error past libtest's capture
//! ([`support::skip`]) and returns: skipped, visibly, never silently passed.

mod support;

use hapticd::time::monotonic_ns;
use std::process::Command;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;
use support::daemon::{PATIENCE, Scene};
use support::driver::{Driver, fake_lib, wait_for};
use support::remote::{
    FADE_NS, LINK_SLACK_NS, STALE_AFTER_NS, assert_fade_after_cut, command_watch, force_watch,
    stale_link,
};
use support::station::{self, SPRING_N, at_commanded_speed};

fn ip(args: &[&str]) -> Result<(), String> {
    let out = Command::new("ip")
        .args(args)
        .output()
        .map_err(|e| format!("ip {}: {e}", args.join(" ")))?;
    if out.status.success() {
        Ok(())
    } else {
        Err(format!(
            "ip {}: {}",
            args.join(" "),
            String::from_utf8_lossy(&out.stderr).trim()
        ))
    }
}

/// Two namespaces joined by a veth pair; removed when dropped (deleting a namespace
/// deletes the veth end inside it, and with it the pair).
struct Link {
    ns: [String; 2],
    dev: [String; 2],
    addr: [String; 2],
}

impl Link {
    fn new() -> Result<Self, String> {
        static N: AtomicU32 = AtomicU32::new(0);
        let n = N.fetch_add(1, Ordering::Relaxed);
        let id = format!("{}{n}", std::process::id() % 100_000);
        let subnet = (std::process::id() % 60) * 4 + n % 4;
        let link = Self {
            ns: [format!("hapticd-r{id}"), format!("hapticd-o{id}")],
            dev: [format!("hdr{id}"), format!("hdo{id}")],
            addr: [format!("10.231.{subnet}.1"), format!("10.231.{subnet}.2")],
        };
        // On a failure below, `link` is dropped: what was made of it is removed.
        for ns in &link.ns {
            ip(&["netns", "add", ns])?;
        }
        ip(&[
            "link",
            "add",
            &link.dev[0],
            "type",
            "veth",
            "peer",
            "name",
            &link.dev[1],
        ])?;
        for ((ns, dev), addr) in link.ns.iter().zip(&link.dev).zip(&link.addr) {
            ip(&["link", "set", dev, "netns", ns])?;
            ip(&["-n", ns, "addr", "add", &format!("{addr}/30"), "dev", dev])?;
            ip(&["-n", ns, "link", "set", dev, "up"])?;
            ip(&["-n", ns, "link", "set", "lo", "up"])?;
        }
        Ok(link)
    }

    /// The robot's end of the link up or down.
    fn set(&self, up: bool) {
        ip(&[
            "-n",
            &self.ns[0],
            "link",
            "set",
            &self.dev[0],
            if up { "up" } else { "down" },
        ])
        .unwrap();
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        // A pair made but not yet moved into the namespaces is in the host's.
        let _ = ip(&["link", "del", &self.dev[0]]);
        for ns in &self.ns {
            let _ = ip(&["netns", "del", ns]);
        }
    }
}

#[test]
fn a_cut_link_fades_the_force_and_stops_the_robot_then_recovers() {
    let link = match Link::new() {
        Ok(l) => l,
        Err(why) => {
            support::skip(&format!(
                "network namespaces refused on this machine: {why}"
            ));
            return;
        }
    };
    let in_robot = ["ip", "netns", "exec", link.ns[0].as_str()];
    let in_operator = ["ip", "netns", "exec", link.ns[1].as_str()];
    let robot = Scene::new("nrob");
    let key = format!("{}/link", robot.domain);
    let endpoint = format!("tcp/{}:7447", link.addr[0]);
    let robot_config = station::robot_config(
        &robot,
        &format!(
            "role = \"robot\"\nlisten = [\"{endpoint}\"]\nallow_plaintext = true\nkey_prefix = \"{key}\"\n"
        ),
    );
    let station = station::operator_station(
        "nop",
        &format!(
            "role = \"operator\"\nconnect = [\"{endpoint}\"]\nallow_plaintext = true\nkey_prefix = \"{key}\"\n"
        ),
    );
    let mut robot_daemon = robot.daemon_via(&in_robot, &robot_config, &[]);
    robot_daemon
        .log
        .wait_for("the simulator driven by the command", |l| {
            l.contains("simulator: scenario wall_head_on") && l.contains("the command")
        });
    robot_daemon
        .log
        .wait_for_in_any_order("the robot's link", |l| l.contains("remote: robot on"));
    let mut operator_daemon = robot.daemon_via(&in_operator, &station.config, &[]);
    operator_daemon.log.wait_for("the snapshots", |l| {
        l.contains("remote: snapshots from the robot")
    });
    let forces = force_watch(&station.prefix, &station.domain);
    let at_robot = command_watch(&robot.prefix, &robot.domain);
    let mut driver = Driver::start_via(&in_operator, &station, &fake_lib(), &[]);

    // The handle drives the robot, and the robot's wall pushes the handle back.
    station::wait_for_twist(
        &robot,
        "drove at the handle's command",
        &driver,
        at_commanded_speed,
    );
    forces.until("a force back from the robot's wall", PATIENCE, |s| {
        s.iter()
            .any(|s| !stale_link(s) && s.range_seq > 0 && s.force_n[0] < -1.0)
    });
    wait_for("the wall's force on the handle", || {
        station::applied_fx(&station, 0)
            .into_iter()
            .find(|(_, fx)| *fx < SPRING_N - 1.0)
    });
    at_robot.until("the command at the robot", PATIENCE, |c| {
        c.iter().filter(|c| at_commanded_speed(c)).count() > 20
    });

    // Cut.
    let seen_commands = at_robot.all().len();
    let cut_ns = monotonic_ns();
    link.set(false);

    // At the operator: STALE_LINK, then the fade to zero, by the daemon's stamps.
    let samples = forces.until("STALE_LINK and zero force", PATIENCE, |s| {
        s.iter()
            .any(|s| s.stamp_ns > cut_ns && stale_link(s) && s.magnitude_n == 0.0)
    });
    // The force at the cut varies with where the platform is; any real force fades.
    assert_fade_after_cut(&samples, cut_ns, 0.2);
    let ms = |ns: u64| ns as f64 / 1e6;

    // On the handle: the centring spring alone once the fade is over.
    let (spring_ns, _) = wait_for("the centring spring alone on the handle", || {
        station::applied_fx(&station, cut_ns)
            .into_iter()
            .find(|(_, fx)| (fx - SPRING_N).abs() < 1e-6)
    });
    assert!(
        spring_ns - cut_ns <= STALE_AFTER_NS + FADE_NS + LINK_SLACK_NS,
        "the handle's force {:.1} ms after the cut down to the spring alone",
        ms(spring_ns - cut_ns)
    );

    // At the robot: one zero command, stale_after after the last command came, and the
    // platform brakes to rest.
    let commands = at_robot.until("a zero command at the robot", PATIENCE, |c| {
        c[seen_commands..].iter().any(|c| c.vx_mps == 0.0)
    });
    let zero_command = commands[seen_commands..]
        .iter()
        .find(|c| c.vx_mps == 0.0)
        .unwrap();
    assert_eq!((zero_command.vy_mps, zero_command.wz_radps), (0.0, 0.0));
    let to_zero_command = zero_command.stamp_ns.saturating_sub(cut_ns);
    eprintln!(
        "handle at the spring alone after {:.1} ms, zero command after {:.1} ms",
        ms(spring_ns - cut_ns),
        ms(to_zero_command)
    );
    assert!(
        to_zero_command <= STALE_AFTER_NS + 2_000_000 + LINK_SLACK_NS,
        "zero command {:.1} ms after the cut",
        ms(to_zero_command)
    );
    station::wait_for_twist(&robot, "braked to rest", &driver, |t| {
        t.vx_mps == 0.0 && t.vy_mps == 0.0 && t.wz_radps == 0.0
    });
    // Nothing more is forwarded while the link is down: the zero was the last, and
    // the only one.
    std::thread::sleep(Duration::from_millis(300));
    let down: Vec<_> = at_robot.all()[seen_commands..].to_vec();
    let zeros = down.iter().filter(|c| c.vx_mps == 0.0).count();
    assert!(
        zeros == 1 && down.last().is_some_and(|c| c.vx_mps == 0.0),
        "one zero command, then nothing: {down:?}"
    );

    // Restore: the link, the force on the handle and the command come back by
    // themselves.
    let (seen_forces, seen_commands) = (forces.all().len(), at_robot.all().len());
    let up_ns = monotonic_ns();
    link.set(true);
    forces.until("a fresh link pushing back again", PATIENCE, |s| {
        s[seen_forces..]
            .iter()
            .any(|s| !stale_link(s) && s.force_n[0] < -1.0)
    });
    wait_for("the wall's force on the handle again", || {
        station::applied_fx(&station, up_ns)
            .into_iter()
            .find(|(_, fx)| *fx < SPRING_N - 1.0)
    });
    at_robot.until("the command at the robot again", PATIENCE, |c| {
        c[seen_commands..].iter().any(at_commanded_speed)
    });
    station::wait_for_twist(&robot, "drove again", &driver, at_commanded_speed);

    assert_eq!(driver.terminate().code(), Some(0), "{}", driver.stderr());
    operator_daemon.signal(libc::SIGTERM);
    assert_eq!(operator_daemon.wait(), Some(0));
    robot_daemon.signal(libc::SIGTERM);
    assert_eq!(robot_daemon.wait(), Some(0));
}
