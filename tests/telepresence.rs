//! The whole telepresence loop of issue 12 on one machine, every piece a real process:
//! `hapticd-omega` drives the fake Force Dimension SDK (`fake-dhd/`), whose scripted
//! handle is pushed forward; its rate control publishes the command on the operator's
//! `<prefix>/command`; the operator's `hapticd run` sends it over Zenoh on 127.0.0.1 to
//! the robot's, which forwards it to its own `<prefix>/command`; the robot's simulator
//! (`sim.drive = "command"`) drives the platform by it towards the wall of
//! `wall_head_on`; the robot's perception sees the wall come nearer; its snapshots go
//! back over Zenoh; the operator's 1 kHz loop turns them into force; and the driver
//! puts that force, beside its centring spring, on the handle (`dhdSetForce` in the
//! fake's call log).
//!
//! One configuration file serves the operator's daemon and the driver (`[driver]` is
//! read only by the driver), as on a real operator station.

mod support;

use support::daemon::{PATIENCE, Scene};
use support::driver::{Driver, wait_for};
use support::remote::{force_watch, free_port, stale_link};
use support::station::{self, SPRING_N, at_commanded_speed};

#[test]
fn the_handle_drives_the_remote_robot_and_feels_its_wall() {
    let robot = Scene::new("tprob");
    let port = free_port();
    let key = format!("{}/link", robot.domain);
    let robot_config = station::robot_config(
        &robot,
        &format!("role = \"robot\"\nlisten = [\"tcp/127.0.0.1:{port}\"]\nkey_prefix = \"{key}\"\n"),
    );
    let station = station::operator_station(
        "tpop",
        &format!(
            "role = \"operator\"\nconnect = [\"tcp/127.0.0.1:{port}\"]\nkey_prefix = \"{key}\"\n"
        ),
    );

    let robot_daemon = robot.daemon(&robot_config, &[]);
    robot_daemon
        .log
        .wait_for("the simulator driven by the command", |l| {
            l.contains("simulator: scenario wall_head_on") && l.contains("the command")
        });
    let operator_daemon = robot.daemon(&station.config, &[]);
    operator_daemon.log.wait_for("the snapshots", |l| {
        l.contains("remote: snapshots from the robot")
    });
    let forces = force_watch(&station.prefix, &station.domain);
    let mut driver = Driver::start(&station, &[]);

    // The robot's base, which only the command moves, drives forward at the handle's
    // command.
    station::wait_for_twist(
        &robot,
        "drove at the handle's command",
        &driver,
        at_commanded_speed,
    );

    // The operator's loop feels the wall ahead of the robot, on a fresh link, pushing
    // the handle back.
    let pushed = forces.until("a force back from the robot's wall", PATIENCE, |s| {
        s.iter()
            .any(|s| !stale_link(s) && s.range_seq > 0 && s.force_n[0] < -1.0)
    });
    assert!(
        pushed.iter().all(|s| s.force_n[0] <= 0.0),
        "only ever backwards"
    );

    // And the driver puts it on the handle: more than its centring spring alone.
    let applied = wait_for("the wall's force on the handle", || {
        station::applied_fx(&station, 0)
            .into_iter()
            .map(|(_, fx)| fx)
            .find(|fx| *fx < SPRING_N - 1.0)
    });
    assert!(applied >= -10.0, "saturated at driver.force_max: {applied}");

    assert_eq!(driver.terminate().code(), Some(0));
    drop(operator_daemon);
    drop(robot_daemon);
    // The driver's scene removes only its folder; the station's iceoryx2 files go here.
    hapticd_bench::scene::remove_domain(&station.domain);
}
