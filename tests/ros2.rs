//! ROS 2 over rmw_zenoh (issue 13), against an independent peer: `tests/ros2/peer.py`,
//! which runs a zenoh router in-process (eclipse-zenoh) and rmw_zenoh clients made with
//! zenoh-ros2-sdk, a pure-Python rmw_zenoh, and rosbags' CDR serialiser.
//!
//! The Python environment is `<repo>/.venv` (or the python named by `HAPTICD_PYTHON`);
//! `.ci/run` makes it. Without it these tests fail and say how to make it.

mod support;

use hapticd::ros2::hash;
use hapticd::ros2::msgs::{
    Header, Message, OccupancyGrid, Odometry, PointCloud2, PointField, Pose, Quaternion, Range,
    TfMessage, Time, TransformStamped, Twist, TwistStamped, Vector3, WrenchStamped,
};
use ipc_types::force::flags;
use ipc_types::wire::pulse::{pulse_us_to_range_m, range_m_to_pulse_us};
use ipc_types::wire::{GroupCount, MAX_FRAME_LEN, RangeFrame, encode_range_frame};
use std::io::{BufRead, BufReader, Write};
use std::path::PathBuf;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc;
use std::time::Duration;
use support::daemon::{Daemon, Feeder, PATIENCE, Pty, Scene, TwistSource, flags_of, pushing};

const HOW: &str = "make it with: python3 -m venv .venv && .venv/bin/pip install -q \
                   eclipse-zenoh==1.10.2 zenoh-ros2-sdk==0.1.8 rosbags==0.11.9 xxhash==4.1.0 \
                   (or point HAPTICD_PYTHON at a python that has them)";

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// The python of the test environment; a missing one fails the test, never skips it.
fn python() -> PathBuf {
    let p = match std::env::var_os("HAPTICD_PYTHON") {
        Some(p) => PathBuf::from(p),
        None => repo().join(".venv/bin/python"),
    };
    assert!(
        p.exists(),
        "the ROS 2 tests need a Python environment, and {} is missing; {HOW}",
        p.display()
    );
    p
}

fn peer_script() -> PathBuf {
    repo().join("tests/ros2/peer.py")
}

/// `peer.py args…` run to its end with `input` on stdin; its stdout.
fn peer_output(args: &[&str], input: &str) -> String {
    let mut child = Command::new(python())
        .arg(peer_script())
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("python starts");
    child
        .stdin
        .take()
        .unwrap()
        .write_all(input.as_bytes())
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "peer.py {args:?} failed: {}\n{}; if a module is missing, {HOW}",
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout),
    );
    String::from_utf8(out.stdout).unwrap()
}

/// A long-running `peer.py`: started, waited for until it says "ready", stopped by
/// closing its stdin, killed when dropped.
struct Peer {
    child: Child,
    stdin: Option<ChildStdin>,
    lines: mpsc::Receiver<String>,
}

impl Peer {
    fn start(args: &[&str]) -> Self {
        Self::start_with(&python(), args)
    }

    /// `peer.py args…` run by `python`.
    fn start_with(python: &std::path::Path, args: &[&str]) -> Self {
        let mut child = Command::new(python)
            .arg(peer_script())
            .args(args)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .expect("python starts");
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stdout).lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    return;
                }
            }
        });
        let peer = Self {
            child,
            stdin,
            lines,
        };
        let first = peer.lines.recv_timeout(PATIENCE);
        assert_eq!(
            first.as_deref(),
            Ok("ready"),
            "peer.py {args:?} did not get ready; if a module is missing, {HOW}"
        );
        peer
    }

    /// The next JSON line it prints, if one comes within `within`.
    fn next_line(&self, within: Duration) -> Option<serde_json::Value> {
        let line = self.lines.recv_timeout(within).ok()?;
        Some(serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line}")))
    }

    /// The JSON lines it prints until it exits.
    fn rest(mut self) -> Vec<serde_json::Value> {
        self.stdin.take();
        let mut out = Vec::new();
        while let Ok(line) = self.lines.recv_timeout(Duration::from_secs(90)) {
            out.push(serde_json::from_str(&line).unwrap_or_else(|e| panic!("{e}: {line}")));
        }
        out
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        self.stdin.take();
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// A free TCP port on the loopback.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The router, then the daemon on a pseudo-terminal fed with `frame`s at 20 Hz, with
/// `[ros2]` pointed at the router and `extra` TOML added. Fields drop in order: the
/// daemon first, the router last.
struct Ros2Rig {
    _daemon: Daemon,
    _feeder: Feeder,
    _pty: Pty,
    port: u16,
    scene: Scene,
    watch: Option<Peer>,
    _router: Peer,
}

impl Ros2Rig {
    fn start(tag: &str, twist: &str, extra: &str, frame: fn(u16) -> Vec<u8>) -> Self {
        Self::launch(&python(), tag, twist, extra, frame, None)
    }

    /// As [`Self::start`], with the router run by `router_python`.
    fn start_routed(
        router_python: &std::path::Path,
        tag: &str,
        twist: &str,
        extra: &str,
        frame: fn(u16) -> Vec<u8>,
    ) -> Self {
        Self::launch(router_python, tag, twist, extra, frame, None)
    }

    /// As [`Self::start`], with `peer.py attachments` on every data key of `domain`
    /// from before the daemon starts, so it sees each publisher's first sample.
    fn start_watched(
        tag: &str,
        twist: &str,
        extra: &str,
        frame: fn(u16) -> Vec<u8>,
        domain: u32,
    ) -> Self {
        Self::launch(&python(), tag, twist, extra, frame, Some(domain))
    }

    fn launch(
        router_python: &std::path::Path,
        tag: &str,
        twist: &str,
        extra: &str,
        frame: fn(u16) -> Vec<u8>,
        watch_domain: Option<u32>,
    ) -> Self {
        let port = free_port();
        let router = Peer::start_with(router_python, &["router", &port.to_string()]);
        let watch =
            watch_domain.map(|d| Peer::start(&["attachments", &port.to_string(), &d.to_string()]));
        let scene = Scene::new(tag);
        let pty = Pty::open();
        let config = scene.config(
            &pty.path,
            &format!("[ros2]\nenabled = true\nconnect = [\"tcp/127.0.0.1:{port}\"]\n{extra}\n"),
        );
        // The shared helper writes `twist = "ipc"`; this rig picks its own.
        let text = std::fs::read_to_string(&config)
            .unwrap()
            .replace("twist = \"ipc\"", &format!("twist = \"{twist}\""));
        std::fs::write(&config, text).unwrap();
        let daemon = scene.daemon(&config, &[]);
        let feeder = Feeder::start(pty.writer(), Duration::from_millis(50), frame);
        daemon
            .log
            .wait_for("saying the ROS 2 node is up", |l| l.contains("ROS 2: node"));
        Self {
            _daemon: daemon,
            _feeder: feeder,
            _pty: pty,
            port,
            scene,
            watch,
            _router: router,
        }
    }

    /// What `peer.py attachments` recorded until now: it stops, and prints the graph's
    /// publishers last.
    fn watched(&mut self) -> Recorded {
        let peer = self.watch.take().expect("a rig started watched");
        Recorded::of(peer.rest())
    }
}

/// One sample's attachment as rmw_zenoh 1.x lays it out (zenoh-ext's serializer,
/// `attachment_helpers.cpp`): the sequence number and the source time as `i64` LE, the
/// GID's length as one LEB128 byte, the GID. Read here byte by byte, not with
/// `hapticd::ros2::attachment`.
#[derive(Debug, Clone, PartialEq, Eq)]
struct Att {
    seq: i64,
    source_ns: i64,
    gid: String,
}

fn attachment_of(sample: &serde_json::Value) -> Att {
    let hexed = sample["attachment"].as_str().unwrap_or_else(|| {
        panic!("a sample without an attachment, which rmw_zenoh drops: {sample}")
    });
    let b = unhex(hexed);
    assert_eq!(b.len(), 33, "33 bytes: {sample}");
    assert_eq!(b[16], 0x10, "the GID's length, 16 as LEB128: {sample}");
    let i64_at = |at: usize| i64::from_le_bytes(b[at..at + 8].try_into().unwrap());
    Att {
        seq: i64_at(0),
        source_ns: i64_at(8),
        gid: hex(&b[17..]),
    }
}

/// A publisher in the graph, as `peer.py` reports it, its GID computed in Python.
struct GraphPublisher {
    token: String,
    node: String,
    data_key: String,
    gid: String,
}

/// The samples `peer.py attachments` (or `tf_static`) printed, and the publishers.
struct Recorded {
    samples: Vec<serde_json::Value>,
    publishers: Vec<GraphPublisher>,
}

impl Recorded {
    fn of(mut lines: Vec<serde_json::Value>) -> Self {
        let last = lines.pop().unwrap_or_default();
        let publishers = last["publishers"]
            .as_array()
            .unwrap_or_else(|| panic!("no publishers line last: {last}"))
            .iter()
            .map(|p| GraphPublisher {
                token: p["token"].as_str().unwrap().to_owned(),
                node: p["node"].as_str().unwrap().to_owned(),
                data_key: p["data_key"].as_str().unwrap().to_owned(),
                gid: p["gid"].as_str().unwrap().to_owned(),
            })
            .collect();
        Self {
            samples: lines,
            publishers,
        }
    }

    /// The one publisher of `node` whose samples go to `data_key`.
    fn publisher(&self, node: &str, data_key: &str) -> &GraphPublisher {
        let mut of = self
            .publishers
            .iter()
            .filter(|p| p.node == node && p.data_key == data_key);
        let p = of
            .next()
            .unwrap_or_else(|| panic!("no publisher of {node} on {data_key} in the graph"));
        assert!(
            of.next().is_none(),
            "two publishers of {node} on {data_key}"
        );
        p
    }

    /// Checks every sample on a key that `node` publishes against rmw_zenoh's rules:
    /// 33 bytes; the sequence number 1, 2, 3, … per publisher; a source time near
    /// when the peer got it; the GID the XXH3-128 of the publisher's liveliness key,
    /// as computed in Python (and by `hapticd::ros2::attachment::gid` alike). Returns
    /// each data key with its samples' count.
    fn check(&self, node: &str) -> std::collections::BTreeMap<String, usize> {
        let mut seen: std::collections::BTreeMap<String, (usize, i64)> = Default::default();
        for s in &self.samples {
            let key = s["key"].as_str().unwrap_or_else(|| panic!("{s}"));
            if !self
                .publishers
                .iter()
                .any(|p| p.node == node && p.data_key == key)
            {
                continue;
            }
            let p = self.publisher(node, key);
            let a = attachment_of(s);
            let (n, last_ns) = seen.entry(key.to_owned()).or_insert((0, 0));
            *n += 1;
            assert_eq!(a.seq, *n as i64, "{key}: sample {n} of this publisher: {s}");
            assert_eq!(a.gid, p.gid, "{key}: the GID of {}", p.token);
            // ns since the epoch, within a minute of the peer's clock (the same
            // machine's): plausible, not a timing claim.
            let received = s["received_ns"].as_i64().unwrap();
            assert!(
                (a.source_ns - received).abs() < 60_000_000_000,
                "{key}: source time {} against {received} received: {s}",
                a.source_ns
            );
            assert!(a.source_ns >= *last_ns, "{key}: time went back: {s}");
            *last_ns = a.source_ns;
        }
        let mut gids: Vec<&str> = Vec::new();
        for p in self.publishers.iter().filter(|p| p.node == node) {
            assert_eq!(
                hex(&hapticd::ros2::attachment::gid(&p.token)),
                p.gid,
                "ours and xxhash's XXH3-128 of {}",
                p.token
            );
            gids.push(&p.gid);
        }
        let n = gids.len();
        gids.sort_unstable();
        gids.dedup();
        assert_eq!(gids.len(), n, "every publisher its own GID");
        seen.into_iter().map(|(k, (n, _))| (k, n)).collect()
    }
}

/// The sensor that reads at the minimum (−inf), the invalid one (NaN), the wall's.
const TOUCHING: u8 = 1;
const INVALID: u8 = 2;
const WALL: [(u8, f64); 2] = [(8, 1.2), (9, 1.25)];

fn scenario_frame(seq: u16) -> Vec<u8> {
    let mut f = RangeFrame::new(seq, u32::from(seq).wrapping_mul(49_000), 0, GroupCount::One);
    for id in 1..=12u8 {
        let (r, valid) = match id {
            TOUCHING => (0.1524, true),
            INVALID => (0.0, false),
            _ => (
                WALL.iter()
                    .find(|(w, _)| *w == id)
                    .map_or(6.45, |(_, r)| *r),
                true,
            ),
        };
        f.set_reading(id, range_m_to_pulse_us(r), valid).unwrap();
    }
    let mut buf = [0u8; MAX_FRAME_LEN];
    let n = encode_range_frame(&f, &mut buf).unwrap();
    buf[..n].to_vec()
}

fn wall_frame(seq: u16) -> Vec<u8> {
    hapticd::tools::cli::feed::wall_frame(seq, support::daemon::WALL_M)
}

/// Range: the SDK subscribes to `/sonar_N` and gets each sonar's reading of the fed
/// frames, with the message's conventions for the too-close, invalid and empty ones.
#[test]
fn the_sdk_receives_each_sonars_range() {
    let mut rig = Ros2Rig::start_watched("ros2-range", "ipc", "", scenario_frame, 0);
    let _twist = TwistSource::start(&rig.scene.prefix, &rig.scene.domain, 0.0, 0.0, 0.0);
    let sub = Peer::start(&["range", &rig.port.to_string(), "120"]);
    let got = sub.rest();
    // At least 120, and on until every sonar has published one (`peer.py`'s `range_`).
    assert!(got.len() >= 120, "{got:?}");
    let mut seen = [false; 13];
    for m in &got {
        let topic = m["topic"].as_str().unwrap();
        let id: u8 = topic.trim_start_matches("/sonar_").parse().unwrap();
        seen[usize::from(id)] = true;
        assert_eq!(m["frame_id"], format!("sonar_{id}"), "{m}");
        assert_eq!(m["radiation_type"], 0, "ULTRASOUND: {m}");
        // sonar.pattern C: 30° half-angle.
        let fov = m["field_of_view"].as_f64().unwrap();
        assert!((fov - 60f64.to_radians()).abs() < 1e-6, "{m}");
        assert!(
            (m["min_range"].as_f64().unwrap() - 0.1524).abs() < 1e-6,
            "{m}"
        );
        assert!(
            (m["max_range"].as_f64().unwrap() - 6.4516).abs() < 1e-4,
            "{m}"
        );
        let range = &m["range"];
        match id {
            TOUCHING => assert_eq!(range, "-inf", "{m}"),
            INVALID => assert!(range.is_null(), "NaN: {m}"),
            _ => match WALL.iter().find(|(w, _)| *w == id) {
                Some((_, r)) => {
                    // What the sensor's pulse says, to float32.
                    let want = pulse_us_to_range_m(range_m_to_pulse_us(*r));
                    assert!((range.as_f64().unwrap() - want).abs() < 1e-6, "{m}");
                }
                None => assert_eq!(range, "inf", "nothing seen: {m}"),
            },
        }
    }
    assert!(
        seen[1..].iter().all(|&s| s),
        "every sonar published: {seen:?}"
    );
    // The attachments of what the SDK decoded, and of /tf_static, as a plain zenoh
    // subscriber there from the start got them.
    let counts = rig.watched().check("hapticd");
    let range_key = |id: u8| {
        format!(
            "0/sonar_{id}/sensor_msgs::msg::dds_::Range_/{}",
            Range::HASH
        )
    };
    for id in 1..=12u8 {
        let n = counts.get(&range_key(id)).copied().unwrap_or(0);
        assert!(n >= 10, "/sonar_{id}: {n} samples; {counts:?}");
    }
    let tf_key = format!(
        "0/tf_static/tf2_msgs::msg::dds_::TFMessage_/{}",
        TfMessage::HASH
    );
    assert_eq!(counts.get(&tf_key), Some(&1), "{counts:?}");
}

/// Twist in: the SDK publishes the twist as `kind` (`peer.py twist`'s TYPE) on
/// `topic`, towards a wall, with `extra` the `[ros2]` keys that read it; the force
/// pushes back as with an iceoryx2 twist, and when the SDK stops, the twist goes stale.
fn twist_in_drives_the_force_and_goes_stale(tag: &str, kind: &str, topic: &str, extra: &str) {
    let rig = Ros2Rig::start(tag, "ros2", extra, wall_frame);
    let listener = rig.scene.listener(0.05);
    let twist = Peer::start(&["twist", &rig.port.to_string(), "0.3", "0.0", kind, topic]);
    listener.until("pushing back", pushing);
    drop(twist);
    listener.until("stale twist", |v| flags_of(v) & flags::STALE_TWIST != 0);
    drop(rig);
}

/// `geometry_msgs/Twist`, on a topic of its own: on the command's `/cmd_vel` it would
/// be refused, as the node's own command.
#[test]
fn a_twist_from_ros2_drives_the_force_and_goes_stale() {
    twist_in_drives_the_force_and_goes_stale(
        "ros2-twist",
        "twist",
        "/teleop/cmd_vel",
        "twist_type = \"twist\"\ncmd_vel_topic = \"/teleop/cmd_vel\"",
    );
}

/// `geometry_msgs/TwistStamped` on `/cmd_vel` (nav2's since Jazzy), beside the command
/// out's `Twist` there: another type, another key.
#[test]
fn a_twist_stamped_from_ros2_drives_the_force_and_goes_stale() {
    twist_in_drives_the_force_and_goes_stale(
        "ros2-twist-stamped",
        "twist_stamped",
        "/cmd_vel",
        "twist_type = \"twist_stamped\"",
    );
}

/// The twist of `nav_msgs/Odometry` on `/odom`: the defaults, with nothing set.
#[test]
fn odometry_from_ros2_drives_the_force_and_goes_stale() {
    twist_in_drives_the_force_and_goes_stale("ros2-odom", "odometry", "/odom", "");
}

/// Command out: the operator's `<prefix>/command` goes out as `Twist` on
/// `ros2.command_topic` while it is fresh, each sample as it comes rather than at
/// `ros2.force_rate` (set to 2 Hz here); when it stops, one zero twist, then nothing.
#[test]
fn the_operators_command_goes_out_while_fresh_then_one_zero() {
    let rig = Ros2Rig::start(
        "ros2-cmd",
        "ipc",
        "command_topic = \"/base/cmd_vel\"\nforce_rate = 2.0",
        wall_frame,
    );
    let _twist = TwistSource::start(&rig.scene.prefix, &rig.scene.domain, 0.0, 0.0, 0.0);
    let sub = Peer::start(&["command", &rig.port.to_string(), "/base/cmd_vel"]);
    // About 100 commands a second (support::remote::CommandSource), with notifications.
    let command = support::remote::CommandSource::start(&rig.scene.prefix, &rig.scene.domain, 0.2);
    // Let commands through for a while, then stop the handle: the command goes stale.
    let moving = |v: &serde_json::Value| (v["vx"].as_f64().unwrap() - 0.2).abs() < 1e-9;
    let first = sub.next_line(PATIENCE).expect("a command on /base/cmd_vel");
    std::thread::sleep(Duration::from_millis(1500));
    drop(command);
    let mut got = vec![first];
    got.extend(sub.rest());
    assert!(moving(&got[0]), "{got:?}");
    let zero = got
        .iter()
        .position(|v| v["vx"] == 0.0 && v["vy"] == 0.0 && v["wz"] == 0.0)
        .unwrap_or_else(|| panic!("no zero twist once stale: {got:?}"));
    assert!(got[..zero].iter().all(moving), "{got:?}");
    assert_eq!(zero, got.len() - 1, "nothing after the zero twist: {got:?}");
    // A rate-configuration check, not a timing claim: tied to force_rate, a second
    // would carry about 2; forwarded as they come, tens (wide, for a loaded machine).
    let t0 = got[0]["t"].as_f64().unwrap();
    let in_a_second = got[..zero]
        .iter()
        .filter(|v| v["t"].as_f64().unwrap() < t0 + 1.0)
        .count();
    assert!(
        (20..=200).contains(&in_a_second),
        "{in_a_second} commands in the first second: {got:?}"
    );
}

/// Output: the SDK subscribes to the force (`WrenchStamped` on `hapticd/force`), the
/// obstacles (`PointCloud2`) and the map (`OccupancyGrid`), with an iceoryx2 twist
/// towards a wall. The force comes at about `ros2.force_rate` and says what
/// `<prefix>/force` says; the cloud and the grid are laid out as declared and as
/// `[perception.map]` is set.
#[test]
fn the_sdk_receives_the_force_the_obstacles_and_the_map() {
    let rig = Ros2Rig::start(
        "ros2-out",
        "ipc",
        "force_rate = 50.0\n[perception.map]\nresolution = 0.1\nsize = 6.0",
        wall_frame,
    );
    let _twist = TwistSource::start(
        &rig.scene.prefix,
        &rig.scene.domain,
        support::daemon::SPEED,
        0.0,
        0.0,
    );
    let listener = rig.scene.listener(0.05);
    listener.until("pushing back", pushing);
    let start_ns = hapticd::time::monotonic_ns();
    let sub = Peer::start(&["outputs", &rig.port.to_string(), "2.0"]);
    let out = sub.rest().pop().expect("the outputs line");
    let end_ns = hapticd::time::monotonic_ns();
    // <prefix>/force over the same while (the listener's lines wait in a queue).
    let during = listener.until("past the peer's window", |v| {
        v["stamp_ns"].as_u64().unwrap_or(0) >= end_ns
    });
    let iceoryx: Vec<f64> = during
        .iter()
        .filter(|v| v["stamp_ns"].as_u64().unwrap_or(0) >= start_ns && pushing(v))
        .map(|v| v["force"][0].as_f64().unwrap())
        .collect();

    // 50 Hz over 2 s is 100: a count, with a wide tolerance.
    let forces = out["forces"].as_array().unwrap();
    assert!(
        (60..=140).contains(&forces.len()),
        "{} WrenchStamped in 2 s at force_rate 50",
        forces.len()
    );
    // The same force as <prefix>/force while the wall is ahead: pushing back (−x),
    // about as strong on average over the same while.
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let theirs: Vec<f64> = forces.iter().map(|f| f["x"].as_f64().unwrap()).collect();
    let (ours_x, theirs_x) = (mean(&iceoryx), mean(&theirs));
    assert!(
        iceoryx.len() > 1000 && ours_x < -3.0,
        "<prefix>/force pushes back: {ours_x} N over {} samples",
        iceoryx.len()
    );
    assert!(
        theirs_x < 0.0 && (theirs_x / ours_x - 1.0).abs() < 0.3,
        "WrenchStamped x {theirs_x} N against <prefix>/force's {ours_x} N"
    );
    for f in forces {
        assert_eq!(f["frame_id"], "base_link", "{f}");
        assert!(f["x"].as_f64().unwrap() <= 0.0, "{f}");
        assert!(f["z"].as_f64().unwrap().abs() < 1e-9, "{f}");
        assert_eq!(f["torque"], serde_json::json!([0.0, 0.0, 0.0]), "{f}");
    }

    let cloud = &out["cloud"];
    let names: Vec<&str> = cloud["fields"]
        .as_array()
        .unwrap_or_else(|| panic!("no PointCloud2: {out}"))
        .iter()
        .map(|f| f["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["x", "y", "z", "range", "in_path", "ttc"], "{cloud}");
    for (i, f) in cloud["fields"].as_array().unwrap().iter().enumerate() {
        assert_eq!(f["offset"], 4 * i, "{f}");
        assert_eq!(f["datatype"], PointField::FLOAT32, "{f}");
        assert_eq!(f["count"], 1, "{f}");
    }
    let width = cloud["width"].as_u64().unwrap();
    assert!(width > 0, "the wall's obstacles: {cloud}");
    assert_eq!(cloud["height"], 1, "{cloud}");
    assert_eq!(cloud["point_step"], 24, "{cloud}");
    assert_eq!(cloud["row_step"].as_u64(), Some(24 * width), "{cloud}");
    assert_eq!(
        cloud["data_len"].as_u64(),
        Some(24 * width),
        "width = points: {cloud}"
    );
    assert_eq!(cloud["frame_id"], "base_link", "{cloud}");
    assert_eq!(cloud["is_bigendian"], false, "{cloud}");

    // size 6 m at 0.1 m: 60 cells a side, made odd so the platform sits in the centre.
    let map = &out["map"];
    assert_eq!(map["width"], 61, "{map}");
    assert_eq!(map["height"], 61, "{map}");
    assert!(
        (map["resolution"].as_f64().unwrap() - 0.1).abs() < 1e-6,
        "{map}"
    );
    assert_eq!(map["data_len"], 61 * 61, "{map}");
    assert!(
        map["known"].as_u64().unwrap() > 0,
        "the wall is in the map: {map}"
    );
    assert_eq!(map["frame_id"], "odom", "{map}");
    drop(rig);
}

/// Discovery: the SDK's graph query of `domain` lists the node, in `namespace` (`""`:
/// the root), and its topics with their types, hashes and QoS; relative topic names
/// are under the namespace.
fn the_graph_lists_the_node(tag: &str, domain: u32, namespace: &str) {
    let rig = Ros2Rig::start(
        tag,
        "ros2",
        &format!("domain_id = {domain}\nnamespace = \"{namespace}\""),
        wall_frame,
    );
    let out = peer_output(&["graph", &rig.port.to_string(), &domain.to_string()], "");
    let graph: serde_json::Value =
        serde_json::from_str(out.lines().nth(1).unwrap_or("{}")).unwrap();
    let nodes = graph["nodes"].as_array().unwrap();
    let mangled = if namespace.is_empty() {
        "%".to_owned()
    } else {
        namespace.replace('/', "%")
    };
    assert!(
        nodes.iter().any(|n| n["name"] == "hapticd"
            && n["namespace"] == mangled.as_str()
            && n["domain"].as_str() == Some(&*domain.to_string())),
        "{graph}"
    );
    let topics = &graph["topics"];
    let check = |topic: &str, ty: &str, hash: &str, qos: &str, publisher: bool| {
        let t = &topics[topic];
        let side = if publisher {
            "publishers"
        } else {
            "subscribers"
        };
        let list = t[side]
            .as_array()
            .unwrap_or_else(|| panic!("{topic}: {graph}"));
        assert!(
            list.iter().any(|e| e["node"] == "hapticd"
                && e["type"] == ty
                && e["hash"] == hash
                && e["qos"] == qos),
            "{topic} {side}: {t}"
        );
    };
    let d = "::,10:,:,:,,";
    for id in 1..=12 {
        check(&format!("/sonar_{id}"), Range::TYPE, Range::HASH, d, true);
    }
    let ns = namespace;
    check(
        &format!("{ns}/hapticd/force"),
        WrenchStamped::TYPE,
        WrenchStamped::HASH,
        d,
        true,
    );
    check(
        &format!("{ns}/hapticd/obstacles"),
        PointCloud2::TYPE,
        PointCloud2::HASH,
        d,
        true,
    );
    check(
        &format!("{ns}/hapticd/map"),
        OccupancyGrid::TYPE,
        OccupancyGrid::HASH,
        d,
        true,
    );
    check(
        "/tf_static",
        TfMessage::TYPE,
        TfMessage::HASH,
        ":1:,1:,:,:,,",
        true,
    );
    // The command out on /cmd_vel; the twist in, by default, the base's odometry.
    check("/cmd_vel", Twist::TYPE, Twist::HASH, d, true);
    check("/odom", Odometry::TYPE, Odometry::HASH, d, false);
    assert!(
        topics["/cmd_vel"]["subscribers"]
            .as_array()
            .is_none_or(|l| l.iter().all(|e| e["node"] != "hapticd")),
        "the node does not read its own command: {}",
        topics["/cmd_vel"]
    );
}

#[test]
fn the_sdk_sees_the_node_and_its_topics() {
    the_graph_lists_the_node("ros2-graph", 0, "");
}

/// The same in domain 7, in the namespace `/lab`.
#[test]
fn the_sdk_sees_the_node_in_its_domain_and_namespace() {
    the_graph_lists_the_node("ros2-graph-ns", 7, "/lab");
}

/// TF: a subscriber that comes after the frames were published still gets them, as
/// rmw_zenoh subscribes for transient local (zenoh-ext's AdvancedSubscriber with
/// history and late-publisher detection).
#[test]
fn a_late_subscriber_gets_the_sonar_frames() {
    let rig = Ros2Rig::start("ros2-tf", "ipc", "", wall_frame);
    let _twist = TwistSource::start(&rig.scene.prefix, &rig.scene.domain, 0.0, 0.0, 0.0);
    let got = Recorded::of(Peer::start(&["tf_static", &rig.port.to_string()]).rest());
    let first = got
        .samples
        .first()
        .unwrap_or_else(|| panic!("no /tf_static: {:?}", got.samples));
    // The kept sample keeps its attachment: the first of its publisher, with its GID.
    assert_eq!(got.check("hapticd").values().sum::<usize>(), 1, "{first}");
    assert_eq!(attachment_of(first).seq, 1, "{first}");
    let tfs = first["transforms"].as_array().unwrap();
    assert_eq!(tfs.len(), 12, "{first}");
    let s1 = &tfs[0];
    assert_eq!(
        (s1["parent"].as_str(), s1["child"].as_str()),
        (Some("base_link"), Some("sonar_1"))
    );
    assert_eq!(
        (s1["x"].as_f64(), s1["y"].as_f64()),
        (Some(-0.42), Some(-0.28))
    );
    // Heading −150°: a quaternion about z of half that angle.
    let half = (-150f64).to_radians() / 2.0;
    assert!(
        (s1["qz"].as_f64().unwrap() - half.sin()).abs() < 1e-9,
        "{s1}"
    );
    assert!(
        (s1["qw"].as_f64().unwrap() - half.cos()).abs() < 1e-9,
        "{s1}"
    );
}

/// The zenoh versions rmw_zenoh for Jazzy has shipped (1.4.0 in rmw_zenoh 0.2.5, 1.6.2
/// in 0.2.9) route between hapticd (zenoh 1.10.2) and an rmw_zenoh client: the router
/// is eclipse-zenoh of that version, from `<repo>/.venv-zenoh-<version>`, which
/// `.ci/run` makes; the ranges flow and the graph lists the node through it.
#[test]
fn routers_of_the_zenoh_versions_jazzy_shipped_carry_the_topics() {
    for version in ["1.4.0", "1.6.2"] {
        let router_python = repo().join(format!(".venv-zenoh-{version}/bin/python"));
        assert!(
            router_python.exists(),
            "{} is missing; make it with: python3 -m venv .venv-zenoh-{version} && \
             .venv-zenoh-{version}/bin/pip install -q eclipse-zenoh=={version}",
            router_python.display()
        );
        let version_of_router = Command::new(&router_python)
            .args([
                "-c",
                "import zenoh, importlib.metadata as m; print(m.version('eclipse-zenoh'))",
            ])
            .output()
            .unwrap();
        assert_eq!(
            String::from_utf8_lossy(&version_of_router.stdout).trim(),
            version
        );
        let rig = Ros2Rig::start_routed(
            &router_python,
            &format!("ros2-z{}", version.replace('.', "")),
            "ipc",
            "",
            scenario_frame,
        );
        let _twist = TwistSource::start(&rig.scene.prefix, &rig.scene.domain, 0.0, 0.0, 0.0);
        let got = Peer::start(&["range", &rig.port.to_string(), "24"]).rest();
        assert!(got.len() >= 24, "zenoh {version} router: {got:?}");
        let out = peer_output(&["graph", &rig.port.to_string()], "");
        assert!(
            out.contains("\"name\": \"hapticd\""),
            "zenoh {version} router: {out}"
        );
    }
}

/// Hashes: every RIHS01 constant equals what the SDK and rosbags compute from the
/// shipped `.msg` files (the script fails if those two disagree).
#[test]
fn every_type_hash_matches_an_independent_computation() {
    let out = peer_output(&["hashes"], "");
    let theirs: std::collections::HashMap<&str, &str> =
        out.lines().filter_map(|l| l.split_once(' ')).collect();
    for (ty, ours) in hash::ALL {
        assert_eq!(theirs.get(ty), Some(&ours), "{ty}");
    }
    assert_eq!(theirs.len(), hash::ALL.len(), "{out}");
}

fn header() -> Header {
    Header {
        stamp: Time {
            sec: 1_700_000_000,
            nanosec: 123_456_789,
        },
        frame_id: "sonar_7".into(),
    }
}

fn v3(x: f64, y: f64, z: f64) -> Vector3 {
    Vector3 { x, y, z }
}

fn twist() -> Twist {
    Twist {
        linear: v3(0.5, -0.25, 0.0),
        angular: v3(0.0, 0.0, 1.5),
    }
}

/// The messages of `peer.py`'s `fixed()`, value for value.
struct Fixed {
    twist: Twist,
    twist_stamped: TwistStamped,
    odometry: Odometry,
    range: Range,
    wrench: WrenchStamped,
    cloud: PointCloud2,
    grid: OccupancyGrid,
    tf: TfMessage,
}

fn fixed() -> Fixed {
    let cov: [f64; 36] = std::array::from_fn(|i| i as f64);
    Fixed {
        twist: twist(),
        twist_stamped: TwistStamped {
            header: header(),
            twist: twist(),
        },
        odometry: Odometry {
            header: header(),
            child_frame_id: "base_link".into(),
            pose: Pose {
                position: v3(1.0, 2.0, 0.0),
                orientation: Quaternion {
                    x: 0.0,
                    y: 0.0,
                    z: 0.6,
                    w: 0.8,
                },
            },
            pose_covariance: cov,
            twist: twist(),
            twist_covariance: cov.map(|c| c * 2.0),
        },
        range: Range {
            header: header(),
            radiation_type: Range::ULTRASOUND,
            field_of_view: std::f32::consts::FRAC_PI_3,
            min_range: 0.1524,
            max_range: 6.4516,
            range: 1.25,
            variance: 0.0,
        },
        wrench: WrenchStamped {
            header: header(),
            force: v3(-3.0, 0.5, 0.0),
            torque: Vector3::default(),
        },
        cloud: PointCloud2 {
            header: header(),
            height: 1,
            width: 2,
            fields: ["x", "y"]
                .iter()
                .enumerate()
                .map(|(i, n)| PointField {
                    name: (*n).into(),
                    offset: 4 * i as u32,
                    datatype: PointField::FLOAT32,
                    count: 1,
                })
                .collect(),
            is_bigendian: false,
            point_step: 8,
            row_step: 16,
            data: (0..16).collect(),
            is_dense: true,
        },
        grid: OccupancyGrid {
            header: header(),
            map_load_time: Time { sec: 3, nanosec: 4 },
            resolution: 0.05,
            width: 3,
            height: 2,
            origin: Pose {
                position: v3(-1.5, -2.5, 0.0),
                orientation: Quaternion::default(),
            },
            data: vec![-1, 0, 100, 65, -1, 7],
        },
        tf: TfMessage {
            transforms: [1, 2]
                .iter()
                .map(|&i| TransformStamped {
                    header: Header {
                        stamp: Time { sec: 5, nanosec: 6 },
                        frame_id: "base_link".into(),
                    },
                    child_frame_id: format!("sonar_{i}"),
                    translation: v3(0.29, -0.13 * f64::from(i), 0.0),
                    rotation: Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: 0.258_819_045_1,
                        w: 0.965_925_826_3,
                    },
                })
                .collect(),
        },
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

/// CDR: each message type both ways against rosbags' serialiser — ours decodes to the
/// same values in Python, theirs decodes to the same values here, and the bytes agree.
#[test]
fn cdr_agrees_with_rosbags_both_ways() {
    let f = fixed();
    let ours: Vec<(&str, Vec<u8>)> = vec![
        (Twist::TYPE, f.twist.to_cdr()),
        (TwistStamped::TYPE, f.twist_stamped.to_cdr()),
        (Odometry::TYPE, f.odometry.to_cdr()),
        (Range::TYPE, f.range.to_cdr()),
        (WrenchStamped::TYPE, f.wrench.to_cdr()),
        (PointCloud2::TYPE, f.cloud.to_cdr()),
        (OccupancyGrid::TYPE, f.grid.to_cdr()),
        (TfMessage::TYPE, f.tf.to_cdr()),
    ];
    let input = serde_json::Value::Object(
        ours.iter()
            .map(|(t, b)| ((*t).to_owned(), serde_json::Value::String(hex(b))))
            .collect(),
    );
    let out = peer_output(&["cdr"], &input.to_string());
    let theirs: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let bytes = |t: &str| unhex(theirs[t].as_str().unwrap_or_else(|| panic!("{t}: {out}")));
    assert_eq!(Twist::from_cdr(&bytes(Twist::TYPE)).unwrap(), f.twist);
    assert_eq!(
        TwistStamped::from_cdr(&bytes(TwistStamped::TYPE)).unwrap(),
        f.twist_stamped
    );
    assert_eq!(
        Odometry::from_cdr(&bytes(Odometry::TYPE)).unwrap(),
        f.odometry
    );
    assert_eq!(Range::from_cdr(&bytes(Range::TYPE)).unwrap(), f.range);
    assert_eq!(
        WrenchStamped::from_cdr(&bytes(WrenchStamped::TYPE)).unwrap(),
        f.wrench
    );
    assert_eq!(
        PointCloud2::from_cdr(&bytes(PointCloud2::TYPE)).unwrap(),
        f.cloud
    );
    assert_eq!(
        OccupancyGrid::from_cdr(&bytes(OccupancyGrid::TYPE)).unwrap(),
        f.grid
    );
    assert_eq!(TfMessage::from_cdr(&bytes(TfMessage::TYPE)).unwrap(), f.tf);
    // Golden bytes: the two serialisers write the same, byte for byte.
    for (t, b) in &ours {
        assert_eq!(hex(b), theirs[*t].as_str().unwrap(), "{t}");
    }
}
