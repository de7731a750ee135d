//! `[ros2]`: ROS 2 over rmw_zenoh (issue 13) — the zenoh session, the node's name
//! and domain, and each topic's name and QoS. Off by default; restart to change.

use super::Validator;
use crate::ros2::keys::qualified;
use serde::{Deserialize, Serialize};

/// `ros2.mode`: how the zenoh session joins the network.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ZenohMode {
    /// A client of the router(s) in `connect`, as every rmw_zenoh node is by default.
    Client,
    /// A peer: connects to `connect` and talks to other peers directly.
    Peer,
}

/// `ros2.twist_type`: which message the ROS 2 twist comes as (`source.twist = "ros2"`).
/// The default is the base controller's measured odometry: a lab's base takes
/// `/cmd_vel` and publishes `/odom`, and `/cmd_vel` is where hapticd's own command
/// goes out.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TwistType {
    /// `geometry_msgs/msg/Twist` on `cmd_vel_topic`.
    Twist,
    /// `geometry_msgs/msg/TwistStamped` on `twist_stamped_topic` (nav2's since Jazzy).
    TwistStamped,
    /// The twist of `nav_msgs/msg/Odometry` on `odom_topic`: measured, not commanded.
    #[default]
    Odometry,
}

/// A QoS reliability (rmw's `RMW_QOS_POLICY_RELIABILITY_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Reliability {
    /// Every sample is delivered (rmw 1).
    Reliable,
    /// Samples may be dropped (rmw 2).
    BestEffort,
}

/// A QoS durability (rmw's `RMW_QOS_POLICY_DURABILITY_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Durability {
    /// A late subscriber gets only what is published after it came (rmw 2).
    Volatile,
    /// A late subscriber gets the last `depth` samples (rmw 1), as `/tf_static` needs.
    TransientLocal,
}

/// The QoS of one topic (history is keep-last).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TopicQos {
    /// Reliability.
    pub reliability: Reliability,
    /// Durability.
    pub durability: Durability,
    /// Keep-last depth, 1 to 1000.
    pub depth: u32,
}

impl Default for TopicQos {
    /// rmw_zenoh's default profile: reliable, volatile, keep last 10.
    fn default() -> Self {
        Self {
            reliability: Reliability::Reliable,
            durability: Durability::Volatile,
            depth: 10,
        }
    }
}

/// `[ros2.qos]`: the QoS of each topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Qos {
    /// `cmd_vel_topic`.
    pub cmd_vel: TopicQos,
    /// `twist_stamped_topic`.
    pub twist_stamped: TopicQos,
    /// `odom_topic`.
    pub odom: TopicQos,
    /// `sonar_topic`.
    pub sonar: TopicQos,
    /// `force_topic`.
    pub force: TopicQos,
    /// `points_topic`.
    pub points: TopicQos,
    /// `map_topic`.
    pub map: TopicQos,
    /// `command_topic`.
    pub command: TopicQos,
    /// `tf_static_topic`.
    pub tf_static: TopicQos,
}

impl Default for Ros2Qos {
    fn default() -> Self {
        let d = TopicQos::default();
        Self {
            cmd_vel: d,
            twist_stamped: d,
            odom: d,
            sonar: d,
            force: d,
            points: d,
            map: d,
            command: d,
            // tf2's static broadcaster: transient local, keep last 1.
            tf_static: TopicQos {
                durability: Durability::TransientLocal,
                depth: 1,
                ..d
            },
        }
    }
}

/// `[ros2]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Ros2Config {
    /// Speak ROS 2 at all.
    pub enabled: bool,
    /// How the zenoh session joins.
    pub mode: ZenohMode,
    /// zenoh endpoints to connect to, such as `tcp/127.0.0.1:7447` (rmw_zenohd's).
    pub connect: Vec<String>,
    /// `ROS_DOMAIN_ID`, 0 to 232.
    pub domain_id: u32,
    /// The node's namespace: empty (the root) or absolute (`/robot1`).
    pub namespace: String,
    /// The node's name.
    pub node_name: String,
    /// Which message carries the twist in (`source.twist = "ros2"`).
    pub twist_type: TwistType,
    /// WrenchStamped samples per second on `force_topic` (the loop runs at 1 kHz).
    pub force_rate: f64,
    /// `geometry_msgs/msg/Twist` in.
    pub cmd_vel_topic: String,
    /// `geometry_msgs/msg/TwistStamped` in.
    pub twist_stamped_topic: String,
    /// `nav_msgs/msg/Odometry` in.
    pub odom_topic: String,
    /// `sensor_msgs/msg/Range` out, one topic per sonar: `{id}` becomes 1 to 12.
    pub sonar_topic: String,
    /// `geometry_msgs/msg/WrenchStamped` out; empty: off.
    pub force_topic: String,
    /// `sensor_msgs/msg/PointCloud2` of the obstacles out; empty: off.
    pub points_topic: String,
    /// `nav_msgs/msg/OccupancyGrid` of the evidence map out; empty: off.
    pub map_topic: String,
    /// The operator's command as `geometry_msgs/msg/Twist` out; empty: off.
    pub command_topic: String,
    /// `tf2_msgs/msg/TFMessage` of the sonar frames out; empty: off.
    pub tf_static_topic: String,
    /// The base frame of the platform (`base_link`, REP-105).
    pub base_frame: String,
    /// The frame of the evidence map (the dead reckoning's frame).
    pub odom_frame: String,
    /// Each topic's QoS.
    pub qos: Ros2Qos,
}

impl Default for Ros2Config {
    fn default() -> Self {
        Self {
            enabled: false,
            mode: ZenohMode::Client,
            connect: vec!["tcp/127.0.0.1:7447".into()],
            domain_id: 0,
            namespace: String::new(),
            node_name: "hapticd".into(),
            twist_type: TwistType::default(),
            force_rate: 50.0,
            cmd_vel_topic: "/cmd_vel".into(),
            twist_stamped_topic: "/cmd_vel".into(),
            odom_topic: "/odom".into(),
            sonar_topic: "/sonar_{id}".into(),
            force_topic: "hapticd/force".into(),
            points_topic: "hapticd/obstacles".into(),
            map_topic: "hapticd/map".into(),
            command_topic: "/cmd_vel".into(),
            tf_static_topic: "/tf_static".into(),
            base_frame: "base_link".into(),
            odom_frame: "odom".into(),
            qos: Ros2Qos::default(),
        }
    }
}

/// Why a ROS 2 name is refused, or `None` for a good one. `topic` allows `/` between
/// tokens and a leading `/`; a node name or frame allows neither. `{id}` passes as a
/// token, to be substituted.
pub fn name_problem(name: &str, topic: bool) -> Option<String> {
    let body = if topic {
        name.strip_prefix('/').unwrap_or(name)
    } else {
        name
    };
    if body.is_empty() {
        return Some("must not be empty".into());
    }
    let plain = body.replace("{id}", "1");
    if !topic && plain.contains('/') {
        return Some(format!("{name:?} must not contain `/`"));
    }
    for token in plain.split('/') {
        if token.is_empty() {
            return Some(format!(
                "{name:?} has an empty token (`//` or a trailing `/`)"
            ));
        }
        if token.starts_with(|c: char| c.is_ascii_digit()) {
            return Some(format!("{name:?}: a token must not start with a digit"));
        }
        if !token.chars().all(|c| c.is_ascii_alphanumeric() || c == '_') {
            return Some(format!(
                "{name:?}: only ASCII letters, digits and `_` between the `/` (REP-144's rule for ROS 2 names)"
            ));
        }
    }
    None
}

impl Ros2Config {
    /// Whether the twist in would be the node's own command out: the two are the same
    /// `geometry_msgs/Twist` topic, with the command on (`command_topic` not empty)
    /// and the twist read from ROS 2 as `twist_type = "twist"`.
    pub fn hears_own_command(&self, twist_from_ros2: bool) -> bool {
        twist_from_ros2
            && self.twist_type == TwistType::Twist
            && !self.command_topic.is_empty()
            && qualified(&self.namespace, &self.command_topic)
                == qualified(&self.namespace, &self.cmd_vel_topic)
    }

    pub(super) fn validate(&self, v: &mut Validator, key: &str) {
        if self.mode == ZenohMode::Client && self.connect.is_empty() {
            v.error(
                format!("{key}.connect"),
                "a client needs at least one router endpoint, such as \"tcp/127.0.0.1:7447\"",
            );
        }
        for (i, e) in self.connect.iter().enumerate() {
            if let Err(why) = e.parse::<zenoh::config::EndPoint>() {
                v.error(
                    format!("{key}.connect[{i}]"),
                    format!(
                        "{e:?} is not a zenoh endpoint (such as \"tcp/127.0.0.1:7447\"): {why}"
                    ),
                );
            }
        }
        // DDS's own limit; rmw_zenoh takes any, but a domain that ROS 2 tools with another
        // RMW refuse would be a trap.
        if self.domain_id > 232 {
            v.error(
                format!("{key}.domain_id"),
                format!("must lie in [0, 232] (got {})", self.domain_id),
            );
        }
        if !self.namespace.is_empty() {
            let problem = if self.namespace.starts_with('/') {
                name_problem(&self.namespace, true)
            } else {
                Some("must be empty or start with `/`".into())
            };
            if let Some(why) = problem.or_else(|| {
                self.namespace
                    .contains("{id}")
                    .then(|| "must not contain {id}".to_owned())
            }) {
                v.error(format!("{key}.namespace"), why);
            }
        }
        for (k, name) in [
            ("node_name", &self.node_name),
            ("base_frame", &self.base_frame),
            ("odom_frame", &self.odom_frame),
        ] {
            if let Some(why) = name_problem(name, false).or_else(|| {
                name.contains("{id}")
                    .then(|| "must not contain {id}".to_owned())
            }) {
                v.error(format!("{key}.{k}"), why);
            }
        }
        // Positive containment, so NaN fails; above 1 kHz there is nothing new to send.
        if !(self.force_rate > 0.0 && self.force_rate <= 1000.0) {
            v.error(
                format!("{key}.force_rate"),
                format!("must lie in (0, 1000] Hz (got {})", self.force_rate),
            );
        }
        let inputs = [
            ("cmd_vel_topic", &self.cmd_vel_topic),
            ("twist_stamped_topic", &self.twist_stamped_topic),
            ("odom_topic", &self.odom_topic),
        ];
        let outputs = [
            ("sonar_topic", &self.sonar_topic),
            ("force_topic", &self.force_topic),
            ("points_topic", &self.points_topic),
            ("map_topic", &self.map_topic),
            ("command_topic", &self.command_topic),
            ("tf_static_topic", &self.tf_static_topic),
        ];
        for (k, name) in inputs {
            if let Some(why) = name_problem(name, true) {
                v.error(format!("{key}.{k}"), why);
            }
        }
        for (k, name) in outputs {
            // An empty output topic is switched off.
            if !name.is_empty()
                && let Some(why) = name_problem(name, true)
            {
                v.error(format!("{key}.{k}"), why);
            }
        }
        for (k, name) in inputs.iter().chain(outputs.iter()) {
            if *k != "sonar_topic" && name.contains("{id}") {
                v.error(
                    format!("{key}.{k}"),
                    "only sonar_topic takes {id} (the sensor's number)",
                );
            }
        }
        if !self.sonar_topic.is_empty() && !self.sonar_topic.contains("{id}") {
            v.error(
                format!("{key}.sonar_topic"),
                "must contain {id}, the sensor's number: one topic per sonar (such as \"/sonar_{id}\")",
            );
        }
        let q = &self.qos;
        for (k, qos) in [
            ("cmd_vel", q.cmd_vel),
            ("twist_stamped", q.twist_stamped),
            ("odom", q.odom),
            ("sonar", q.sonar),
            ("force", q.force),
            ("points", q.points),
            ("map", q.map),
            ("command", q.command),
            ("tf_static", q.tf_static),
        ] {
            if !(1..=1000).contains(&qos.depth) {
                v.error(
                    format!("{key}.qos.{k}.depth"),
                    format!("must lie in [1, 1000] (got {})", qos.depth),
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn errors(text: &str) -> Vec<String> {
        match Config::from_toml_str(text) {
            Ok(_) => Vec::new(),
            Err(e) => e.0.into_iter().map(|e| e.key).collect(),
        }
    }

    #[test]
    fn the_defaults_are_valid_and_off() {
        let c = Ros2Config::default();
        assert!(!c.enabled);
        let mut v = Validator::default();
        c.validate(&mut v, "ros2");
        assert!(v.into_errors().is_empty());
    }

    #[test]
    fn bad_values_name_their_key() {
        let keys = errors(
            "[ros2]\nconnect = [\"carrier-pigeon\"]\ndomain_id = 300\nnamespace = \"robot\"\n\
             node_name = \"9lives\"\nforce_rate = nan\ncmd_vel_topic = \"/a//b\"\n\
             sonar_topic = \"/sonar\"\nforce_topic = \"/f{id}\"\nbase_frame = \"a/b\"\n\
             [ros2.qos.map]\ndepth = 0\n",
        );
        for k in [
            "ros2.connect[0]",
            "ros2.domain_id",
            "ros2.namespace",
            "ros2.node_name",
            "ros2.force_rate",
            "ros2.cmd_vel_topic",
            "ros2.sonar_topic",
            "ros2.force_topic",
            "ros2.base_frame",
            "ros2.qos.map.depth",
        ] {
            assert!(keys.contains(&k.to_owned()), "{k} missing from {keys:?}");
        }
        assert!(
            errors("[ros2]\nmode = \"client\"\nconnect = []\n").contains(&"ros2.connect".into())
        );
        assert!(errors("[ros2]\ntwist_type = \"telepathy\"\n").contains(&"ros2.twist_type".into()));
        // A ROS 2 twist needs the ROS 2 node.
        assert!(errors("[source]\ntwist = \"ros2\"\n").contains(&"source.twist".into()));
        assert!(errors("[source]\ntwist = \"ros2\"\n[ros2]\nenabled = true\n").is_empty());
        // Not on the operator's station, which has no sonar and no base.
        assert!(
            errors("[ros2]\nenabled = true\n[remote]\nrole = \"operator\"\nconnect = [\"tcp/127.0.0.1:7448\"]\n")
                .contains(&"ros2.enabled".into())
        );
        assert!(
            errors("[ros2.qos.sonar]\nreliability = \"maybe\"\n")
                .contains(&"ros2.qos.sonar.reliability".into())
        );
    }

    /// Issue 13's feedback loop: the command out and the twist in on one Twist topic.
    #[test]
    fn the_command_out_is_never_the_twist_in() {
        let on = "[source]\ntwist = \"ros2\"\n[ros2]\nenabled = true\n";
        // The defaults read the measured twist on /odom and command /cmd_vel.
        assert!(errors(on).is_empty());
        let twist = format!("{on}twist_type = \"twist\"\n");
        match Config::from_toml_str(&twist) {
            Ok(_) => panic!("a twist in on the command's own topic passes"),
            Err(e) => {
                assert_eq!(e.0.len(), 1, "{e}");
                assert_eq!(e.0[0].key, "ros2.command_topic");
                assert!(e.0[0].reason.contains("ros2.cmd_vel_topic"), "{e}");
            }
        }
        // A relative name is the absolute one under the namespace.
        assert_eq!(
            errors(&format!(
                "{twist}namespace = \"/r1\"\ncmd_vel_topic = \"cmd_vel\"\ncommand_topic = \"/r1/cmd_vel\"\n"
            )),
            ["ros2.command_topic"]
        );
        for fix in [
            "cmd_vel_topic = \"/teleop/cmd_vel\"",
            "command_topic = \"/base/cmd_vel\"",
            "command_topic = \"\"",
            "namespace = \"/r1\"\ncommand_topic = \"cmd_vel\"",
        ] {
            assert!(errors(&format!("{twist}{fix}\n")).is_empty(), "{fix}");
        }
        // Another type on the same name is another rmw_zenoh key: no loop.
        assert!(errors(&format!("{on}twist_type = \"twist_stamped\"\n")).is_empty());
        // Nor when the twist does not come from ROS 2.
        assert!(
            errors("[source]\ntwist = \"ipc\"\n[ros2]\nenabled = true\ntwist_type = \"twist\"\n")
                .is_empty()
        );
    }

    #[test]
    fn good_names_pass() {
        for n in ["/cmd_vel", "hapticd/force", "/robot_1/sonar_{id}", "a"] {
            assert_eq!(name_problem(n, true), None, "{n}");
        }
        assert!(name_problem("hapticd", false).is_none());
        assert!(name_problem("/x", false).is_some());
        assert!(name_problem("x/", true).is_some());
        assert!(name_problem("x y", true).is_some());
        assert!(
            errors("[ros2]\nenabled = true\nmode = \"peer\"\nconnect = []\nnamespace = \"/r1\"\n")
                .is_empty()
        );
    }
}
