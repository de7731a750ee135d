//! The telepresence set-up of issue 12 that tests/telepresence.rs (on the loopback)
//! and tests/remote_netns.rs (across two network namespaces) share: the robot's
//! `hapticd run` with the simulator driven by `<prefix>/command` towards the wall of
//! `wall_head_on`, and the operator station's one configuration file for its
//! `hapticd run` and its `hapticd-omega` on the fake SDK, whose scripted handle is
//! pushed forward after a deliberate start.

use super::daemon::{PATIENCE, Scene};
use super::driver;
use hapticd::ipc::{Ipc, receive_newest};
use ipc_types::twist::TwistSample;
use std::path::PathBuf;
use std::time::{Duration, Instant};

/// The handle: centred for the first 300 readings (the driver's deliberate start),
/// then 2.5 cm forward. The rate control's 20 (m/s)/m beyond the 5 mm dead band makes
/// that 0.4 m/s forward.
pub const SCRIPT: &str = "position 1 0 0 0\nposition 300 0.025 0 0\n";
/// The forward speed the handle commands (m/s).
pub const COMMANDED: f64 = 0.4;
/// The centring spring alone at 2.5 cm: 50 N/m × 0.025 m, backwards (N). The fake's
/// handle does not move, so no damping is added.
pub const SPRING_N: f64 = -1.25;

/// Writes the robot's `robot.toml` in `robot`'s folder: the simulator on
/// `wall_head_on`, driven by the command, reporting every 0.5 s, and `remote` as the
/// body of `[remote]`; returns its path.
pub fn robot_config(robot: &Scene, remote: &str) -> PathBuf {
    let path = robot.dir.join("robot.toml");
    std::fs::write(
        &path,
        format!(
            "[source]\nranges = \"sim\"\ntwist = \"sim\"\n\n[ipc]\nprefix = \"{}\"\ndomain = \"{}\"\n\n\
             [telemetry]\nreport_every = 0.5\n\n[sim]\nscenario = \"wall_head_on\"\ndrive = \"command\"\n\n\
             [remote]\n{remote}",
            robot.prefix, robot.domain
        ),
    )
    .unwrap();
    path
}

/// The operator station: the driver's scene (its `[ipc]` and `[driver]`, the fake's
/// [`SCRIPT`]) with the operator's `[telemetry]` and `[remote]` (`remote` as its
/// body) added to the same file, as on a real station.
pub fn operator_station(tag: &str, remote: &str) -> driver::Scene {
    let station = driver::Scene::new(tag, SCRIPT, "");
    let mut text = std::fs::read_to_string(&station.config).unwrap();
    text.push_str(&format!(
        "\n[telemetry]\nreport_every = 0.5\n\n[remote]\n{remote}"
    ));
    std::fs::write(&station.config, text).unwrap();
    station
}

/// Waits until the robot's platform drives as `pred` wants, by its `<prefix>/twist`
/// (the simulator's odometry), and returns that twist; on failure shows the driver's
/// log.
pub fn wait_for_twist(
    robot: &Scene,
    what: &str,
    driver: &driver::Driver,
    pred: impl Fn(&TwistSample) -> bool,
) -> TwistSample {
    let ipc = Ipc::open(
        &robot.prefix,
        &robot.domain,
        &super::daemon::unique("odometry"),
    )
    .expect("node");
    let twists = ipc.twist_subscriber().expect("the robot's twist");
    let until = Instant::now() + PATIENCE;
    while Instant::now() < until {
        if let Some(t) = receive_newest(&twists)
            .expect("receive twist")
            .filter(|t| pred(t))
        {
            return t;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    panic!(
        "the robot's platform never {what} within {PATIENCE:?}; driver:\n{}",
        driver.stderr()
    )
}

/// Whether the platform drives at the handle's [`COMMANDED`] speed, straight ahead.
pub fn at_commanded_speed(t: &TwistSample) -> bool {
    (t.vx_mps - COMMANDED).abs() < 1e-9 && t.vy_mps == 0.0 && t.wz_radps == 0.0
}

/// The x forces the driver put on the fake's handle, successfully, after `from_ns`:
/// (the fake's CLOCK_MONOTONIC stamp, fx).
pub fn applied_fx(station: &driver::Scene, from_ns: u64) -> Vec<(u64, f64)> {
    station
        .calls()
        .into_iter()
        .filter(|c| c.name == "dhdSetForce" && c.rc == "0" && c.ns > from_ns)
        .map(|c| (c.ns, c.nums()[0]))
        .collect()
}
