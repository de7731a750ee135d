//! `config.toml`: the serde structures, their thesis-platform defaults, and the one
//! validation pass that names every bad key and why it is bad.
//!
//! Loading never stops at the first problem: an unknown or mistyped key is recorded
//! and taken out, the rest is parsed, and [`Config::validate`] adds every range error,
//! so `hapticd check-config` can list them all at once.
//!
//! ```
//! let config = hapticd::config::Config::from_toml_str("[haptics]\nlaw = \"staircase\"\n").unwrap();
//! assert_eq!(config.platform.width, 0.566);
//! ```

mod collision;
pub mod exit;
mod haptics;
mod map;
mod platform;
mod remote;
mod ros2;
mod runtime;
mod sim;
mod validate;

pub use collision::{BearingMode, CollisionConfig, ModelKind, PredictWith, RankBy, TrimCone};
pub use exit::ExitCode;
pub use haptics::{
    ExponentialParams, HapticsConfig, IncreasingLinearParams, IncreasingLinearZone, LawKind,
    LinearParams, MAX_ZONES, StaircaseParams, StaircaseZone,
};
pub use map::{MapConfig, PerceptionMode};
pub use platform::{
    BeamPattern, FiringGroup, MAX_SENSORS as MAX_SENSORS_IN_RING, PlatformConfig, SensorConfig,
    SonarConfig,
};
pub use remote::{Endpoint, RemoteConfig, RemoteRole, TlsConfig, Transport};
pub use ros2::{
    Durability, Reliability, Ros2Config, Ros2Qos, TopicQos, TwistType, ZenohMode, name_problem,
};
pub use runtime::{
    GROUP_COUNTS, IpcConfig, PerceptionConfig, RangeFilter, RangeSource, RtConfig, SerialConfig,
    SourceConfig, TelemetryConfig, TwistSource,
};
pub use sim::{EchoModel, MAX_RAYS, SimConfig, SimDrive};
pub use validate::{ConfigError, ConfigErrors, MAX_CONFIG_BYTES, Validator, read_config_file};

use serde::{Deserialize, Serialize};
use std::path::Path;

/// The whole configuration of hapticd.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// Geometry and kinematics of the platform, and its sensor poses (SPEC §3).
    pub platform: PlatformConfig,
    /// The ultrasonic sensors' range limits and beam patterns (SPEC §4).
    pub sonar: SonarConfig,
    /// Which collision model and bearing are used (SPEC §7).
    pub collision: CollisionConfig,
    /// The force law and its shaping (SPEC §8).
    pub haptics: HapticsConfig,
    /// Where ranges and twists come from.
    pub source: SourceConfig,
    /// The serial link to the firmware (SPEC §4).
    pub serial: SerialConfig,
    /// Staleness and filtering of the readings (SPEC §5).
    pub perception: PerceptionConfig,
    /// The real-time haptic loop (SPEC §8.3).
    pub rt: RtConfig,
    /// Loop statistics (SPEC §10).
    pub telemetry: TelemetryConfig,
    /// The iceoryx2 services (SPEC §9).
    pub ipc: IpcConfig,
    /// The built-in simulator and its virtual operator (SPEC §11).
    pub sim: SimConfig,
    /// `[driver]`: read and validated by hapticd-omega (`driver/src/config.rs`), not
    /// by the daemon, which only accepts the table so one `config.toml` serves both.
    #[serde(skip_serializing_if = "toml::Table::is_empty")]
    pub driver: toml::Table,
    /// The link between robot and operator over Zenoh (issue 12 §3).
    pub remote: RemoteConfig,
    /// ROS 2 over rmw_zenoh (issue 13).
    pub ros2: Ros2Config,
}

/// How many unknown or mistyped keys loading takes out before it gives up.
const MAX_PARSE_ERRORS: usize = 64;

impl Config {
    /// Reads and validates a configuration file.
    pub fn load(path: &Path) -> Result<Self, ConfigErrors> {
        let text = validate::read_config_file(path).map_err(ConfigErrors::single)?;
        Self::from_toml_str(&text)
    }

    /// Reads and validates a configuration file, then checks that `hapticd run` can use
    /// what it names ([`Config::check_usable`]): what `run` and `check-config` load.
    pub fn load_usable(path: &Path) -> Result<Self, ConfigErrors> {
        let config = Self::load(path)?;
        let errors = config.check_usable();
        if errors.is_empty() {
            Ok(config)
        } else {
            Err(ConfigErrors(errors))
        }
    }

    /// What [`Config::validate`] cannot see in the values alone: the files they name.
    /// With the simulator as the source, `sim.scenario` must be found and be a valid
    /// scenario; otherwise `run` would start and its simulator thread fail.
    pub fn check_usable(&self) -> Vec<ConfigError> {
        let mut errors = Vec::new();
        if self.source.ranges == RangeSource::Sim
            && self.remote.role != RemoteRole::Operator
            && let Err(e) = crate::sim::scenario::Scenario::from_config(&self.sim)
        {
            errors.push(ConfigError::new("sim.scenario", e.to_string()));
        }
        errors
    }

    /// Parses and validates a configuration from TOML text.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigErrors> {
        let mut value: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            ConfigErrors::single(ConfigError::new("", format!("not valid TOML: {e}")))
        })?;
        let mut errors = Vec::new();
        let config = loop {
            match serde_path_to_error::deserialize::<_, Config>(value.clone()) {
                Ok(config) => break Some(config),
                Err(e) => {
                    let path = key_path(e.path());
                    let reason = e.inner().to_string().trim().to_owned();
                    let (key, removed) = remove_offending_key(&mut value, &path);
                    errors.push(ConfigError::new(key, reason));
                    if !removed || errors.len() >= MAX_PARSE_ERRORS {
                        break None;
                    }
                }
            }
        };
        if let Some(config) = &config {
            errors.extend(config.validate());
        }
        match config {
            Some(config) if errors.is_empty() => Ok(config),
            _ => Err(ConfigErrors(errors)),
        }
    }

    /// Checks every value against its allowed range and returns every violation.
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut v = Validator::default();
        self.platform.validate(&mut v, "platform");
        self.sonar.validate(&mut v, "sonar");
        self.collision.validate(&mut v, "collision");
        self.haptics.validate(&mut v, "haptics");
        self.source.validate(&mut v, "source");
        self.serial.validate(&mut v, "serial");
        self.perception.validate(&mut v, "perception");
        self.rt.validate(&mut v, "rt");
        self.telemetry.validate(&mut v, "telemetry");
        self.ipc.validate(&mut v, "ipc");
        self.sim.validate(&mut v, "sim");
        self.sim.validate_drive(&self.source, &mut v, "sim");
        self.remote.validate(&mut v, "remote");
        self.ros2.validate(&mut v, "ros2");
        if self.ros2.enabled && self.remote.role == RemoteRole::Operator {
            v.error(
                "ros2.enabled",
                "ROS 2 runs on the robot's daemon, which has the sonar and the base; \
                 the operator's (remote.role = \"operator\") has neither",
            );
        }
        if self.source.twist == TwistSource::Ros2 && !self.ros2.enabled {
            v.error(
                "source.twist",
                "\"ros2\" needs ros2.enabled = true: the twist comes over the [ros2] session",
            );
        }
        if self.ros2.enabled
            && self
                .ros2
                .hears_own_command(self.source.twist == TwistSource::Ros2)
        {
            v.error(
                "ros2.command_topic",
                format!(
                    "{:?} is ros2.cmd_vel_topic too, both geometry_msgs/Twist: with source.twist = \"ros2\" \
                     and ros2.twist_type = \"twist\" the node would hear its own command as the \
                     platform's twist. Read the base's measured twist instead (twist_type = \"odometry\", \
                     odom_topic), or give ros2.command_topic or ros2.cmd_vel_topic another topic, or \
                     switch the command out off (command_topic = \"\")",
                    self.ros2.command_topic
                ),
            );
        }
        v.into_errors()
    }

    /// The effective configuration as TOML, defaults filled in.
    pub fn to_toml_string(&self) -> String {
        toml::to_string_pretty(self).unwrap_or_else(|e| format!("# cannot print: {e}\n"))
    }
}

/// One step of a key path: a table key or an array index.
#[derive(Debug, Clone)]
enum Segment {
    Key(String),
    Index(usize),
}

fn key_path(path: &serde_path_to_error::Path) -> Vec<Segment> {
    use serde_path_to_error::Segment as S;
    path.iter()
        .filter_map(|s| match s {
            S::Map { key } => Some(Segment::Key(key.clone())),
            S::Seq { index } => Some(Segment::Index(*index)),
            S::Enum { variant } => Some(Segment::Key(variant.clone())),
            S::Unknown => None,
        })
        .collect()
}

fn render(path: &[Segment]) -> String {
    let mut out = String::new();
    for segment in path {
        match segment {
            Segment::Key(k) => {
                if !out.is_empty() {
                    out.push('.');
                }
                out.push_str(k);
            }
            Segment::Index(i) => out.push_str(&format!("[{i}]")),
        }
    }
    out
}

/// Takes the key that made deserialisation fail out of the table, so that parsing can
/// go on and report the next problem. Returns the full key name and whether anything
/// was removed.
///
/// serde_path_to_error's path of an unknown field ends with the field itself.
fn remove_offending_key(table: &mut toml::Table, path: &[Segment]) -> (String, bool) {
    (render(path), remove_at(table, path))
}

fn remove_at(table: &mut toml::Table, path: &[Segment]) -> bool {
    let Some((last, parents)) = path.split_last() else {
        return false;
    };
    let mut node: &mut toml::Value = match parents.first() {
        None => {
            return match last {
                Segment::Key(k) => table.remove(k).is_some(),
                Segment::Index(_) => false,
            };
        }
        Some(Segment::Key(k)) => match table.get_mut(k) {
            Some(v) => v,
            None => return false,
        },
        Some(Segment::Index(_)) => return false,
    };
    for segment in &parents[1..] {
        let next = match (segment, node) {
            (Segment::Key(k), toml::Value::Table(t)) => t.get_mut(k),
            (Segment::Index(i), toml::Value::Array(a)) => a.get_mut(*i),
            _ => None,
        };
        match next {
            Some(n) => node = n,
            None => return false,
        }
    }
    match (last, node) {
        (Segment::Key(k), toml::Value::Table(t)) => t.remove(k).is_some(),
        (Segment::Index(i), toml::Value::Array(a)) if *i < a.len() => {
            a.remove(*i);
            true
        }
        _ => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_file_gives_the_thesis_platform() {
        let config = Config::from_toml_str("").unwrap();
        assert_eq!(config, Config::default());
        assert_eq!(config.platform.front, 0.293);
        assert_eq!(config.platform.sensors.len(), 12);
    }

    #[test]
    fn shipped_config_is_valid_and_equals_the_defaults() {
        let text = include_str!("../../../config.toml");
        let mut config = Config::from_toml_str(text).unwrap();
        // `[driver]` is hapticd-omega's, compared with its defaults by its own tests.
        assert!(config.driver.contains_key("rate_hz"));
        config.driver.clear();
        assert_eq!(config, Config::default());
    }

    #[test]
    fn every_problem_is_named() {
        let text = "bogus = 1\n[platform]\nwidth = -0.5\nwheel = 3\n[haptics.linear]\nk = nan\n";
        let errors = Config::from_toml_str(text).unwrap_err();
        let keys: Vec<&str> = errors.0.iter().map(|e| e.key.as_str()).collect();
        assert!(keys.contains(&"bogus"), "{errors}");
        assert!(keys.contains(&"platform.wheel"), "{errors}");
        assert!(keys.contains(&"platform.width"), "{errors}");
        assert!(keys.contains(&"haptics.linear.k"), "{errors}");
    }

    #[test]
    fn a_mistyped_value_names_its_key() {
        let errors = Config::from_toml_str("[collision]\nmodel = \"psychic\"\n").unwrap_err();
        assert_eq!(errors.0[0].key, "collision.model", "{errors}");
    }

    #[test]
    fn predict_with_takes_its_three_values_and_names_its_key() {
        for (text, want) in [
            ("measured", PredictWith::Measured),
            ("intent", PredictWith::Intent),
            ("both", PredictWith::Both),
        ] {
            let c = Config::from_toml_str(&format!("[collision]\npredict_with = \"{text}\"\n"))
                .unwrap();
            assert_eq!(c.collision.predict_with, want);
        }
        let errors = Config::from_toml_str("[collision]\npredict_with = \"wishes\"\n").unwrap_err();
        assert_eq!(errors.0[0].key, "collision.predict_with", "{errors}");
    }

    #[test]
    fn effective_config_round_trips() {
        let config = Config::default();
        let again = Config::from_toml_str(&config.to_toml_string()).unwrap();
        assert_eq!(config, again);
    }
}
