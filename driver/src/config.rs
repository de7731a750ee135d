//! The driver's configuration: the `[driver]` table of the shared `config.toml`, and
//! `ipc.prefix` and `ipc.domain`, so the driver finds the daemon's services. The
//! daemon's other tables are left to the daemon.
//!
//! Loading names every bad key and why (`driver.rate_hz: must lie in …`), as the
//! daemon's `hapticd check-config` does.

use serde::Deserialize;
use std::fmt;
use std::path::Path;

/// Largest configuration file read (bytes), as the daemon's loader: the shipped file is
/// about 25 kB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// A handle axis, or none.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    /// Handle x.
    X,
    /// Handle y.
    Y,
    /// Handle z.
    Z,
    /// This component of the twist is always 0.
    None,
}

impl Axis {
    /// The index into a position vector, or `None`.
    pub const fn index(self) -> Option<usize> {
        match self {
            Self::X => Some(0),
            Self::Y => Some(1),
            Self::Z => Some(2),
            Self::None => None,
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::X => "x",
            Self::Y => "y",
            Self::Z => "z",
            Self::None => "none",
        }
    }
}

/// `[driver]`: the device, the loop and the rate control.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DriverConfig {
    /// Loop rate (Hz).
    pub rate_hz: f64,
    /// No fresh force sample for this long means zero force (s).
    pub timeout: f64,
    /// −1: the first device (`dhdOpen`); 0 to 127: `dhdOpenID(device)`.
    pub device: i32,
    /// The device firmware's own watchdog (`dhdSetWatchdog`), s.
    pub watchdog: f64,
    /// SCHED_FIFO priority of the loop, 1 to 99; 0 keeps the normal scheduler.
    pub priority: u8,
    /// `mlockall` (`MCL_ONFAULT`: every page is locked once touched), so the loop does
    /// not page-fault once its first ticks have run.
    pub lock_memory: bool,
    /// First wait before reopening a lost device (s); doubles up to `reopen_max`.
    pub reopen_min: f64,
    /// Longest wait between reopen attempts (s).
    pub reopen_max: f64,
    /// Largest force put on the hand, obstacle force and centring spring summed (N).
    pub force_max: f64,
    /// The handle's rest position in the device frame (m).
    pub centre: [f64; 3],
    /// Stiffness of the centring spring (N/m).
    pub spring: f64,
    /// Damping of the centring spring, on the handle's velocity (N·s/m).
    pub damping: f64,
    /// Handle travel from the centre, per axis, that commands nothing (m).
    pub dead_band: f64,
    /// Handle axis that drives v_x.
    pub vx_axis: Axis,
    /// Handle axis that drives v_y.
    pub vy_axis: Axis,
    /// Handle axis that drives ω_z.
    pub wz_axis: Axis,
    /// v_x per metre of travel beyond the dead band ((m/s)/m); the sign sets the sense.
    pub gain_vx: f64,
    /// v_y per metre beyond the dead band ((m/s)/m).
    pub gain_vy: f64,
    /// ω_z per metre beyond the dead band ((rad/s)/m).
    pub gain_wz: f64,
    /// Mecanum wheel radius R (m), SPEC §3.
    pub wheel_radius: f64,
    /// l1 + l2 of the kinematics ω_wheel = (v_x + v_y + (l1+l2)·ω_z)/R (m), SPEC §3.
    pub wheel_lever: f64,
    /// Largest wheel speed (rad/s), SPEC §3.
    pub wheel_speed_max: f64,
    /// Rate of `<prefix>/command` (Hz).
    pub command_hz: f64,
}

impl Default for DriverConfig {
    fn default() -> Self {
        Self {
            rate_hz: 1000.0,
            timeout: 0.01,
            device: -1,
            watchdog: 0.02,
            priority: 80,
            lock_memory: true,
            reopen_min: 0.05,
            reopen_max: 1.0,
            force_max: 10.0,
            centre: [0.0; 3],
            spring: 50.0,
            damping: 2.0,
            dead_band: 0.005,
            vx_axis: Axis::X,
            vy_axis: Axis::Y,
            wz_axis: Axis::Z,
            gain_vx: 20.0,
            gain_vy: 20.0,
            gain_wz: 50.0,
            wheel_radius: 0.125,
            wheel_lever: 0.439,
            wheel_speed_max: 6.635,
            command_hz: 100.0,
        }
    }
}

/// The part of `[ipc]` the driver reads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct IpcNames {
    /// Service prefix (`ipc.prefix`).
    pub prefix: String,
    /// iceoryx2 domain (`ipc.domain`); empty is iceoryx2's default.
    pub domain: String,
}

impl Default for IpcNames {
    fn default() -> Self {
        Self {
            prefix: ipc_types::services::DEFAULT_PREFIX.into(),
            domain: String::new(),
        }
    }
}

/// What the driver reads of `config.toml`.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Config {
    /// `[driver]`.
    pub driver: DriverConfig,
    /// `ipc.prefix` and `ipc.domain`.
    pub ipc: IpcNames,
}

/// One problem with one key.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// The full key, such as `driver.rate_hz`; empty for the whole file.
    pub key: String,
    /// Why it is refused.
    pub reason: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.key.is_empty() {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "{}: {}", self.key, self.reason)
        }
    }
}

/// Every problem found in one configuration.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct ConfigErrors(pub Vec<ConfigError>);

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, e) in self.0.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{e}")?;
        }
        Ok(())
    }
}

fn err(key: impl Into<String>, reason: impl Into<String>) -> ConfigError {
    ConfigError {
        key: key.into(),
        reason: reason.into(),
    }
}

impl Config {
    /// Reads and validates `path`.
    pub fn load(path: &Path) -> Result<Self, ConfigErrors> {
        use std::io::Read;
        let one = |e: ConfigError| ConfigErrors(vec![e]);
        let cannot = |e: &dyn fmt::Display| err("", format!("cannot read {}: {e}", path.display()));
        let file = std::fs::File::open(path).map_err(|e| one(cannot(&e)))?;
        let mut bytes = Vec::new();
        file.take(MAX_CONFIG_BYTES + 1)
            .read_to_end(&mut bytes)
            .map_err(|e| one(cannot(&e)))?;
        if bytes.len() as u64 > MAX_CONFIG_BYTES {
            return Err(one(err(
                "",
                format!(
                    "{} is larger than {MAX_CONFIG_BYTES} bytes: not a configuration",
                    path.display()
                ),
            )));
        }
        let text = String::from_utf8(bytes).map_err(|e| one(cannot(&e)))?;
        Self::from_toml_str(&text)
    }

    /// Parses and validates a whole `config.toml`: `[driver]` (every key known), and
    /// `ipc.prefix`, `ipc.domain`; every other table is the daemon's and not read.
    pub fn from_toml_str(text: &str) -> Result<Self, ConfigErrors> {
        let table: toml::Table = text.parse().map_err(|e: toml::de::Error| {
            ConfigErrors(vec![err("", format!("not valid TOML: {e}"))])
        })?;
        let mut errors = Vec::new();
        let mut config = Config::default();
        match table.get("driver") {
            None => {}
            Some(toml::Value::Table(t)) => {
                match serde_path_to_error::deserialize::<_, DriverConfig>(t.clone()) {
                    Ok(d) => config.driver = d,
                    Err(e) => {
                        let path = e.path().to_string();
                        let key = if path == "." || path.is_empty() {
                            "driver".to_owned()
                        } else {
                            format!("driver.{path}")
                        };
                        errors.push(err(key, e.inner().to_string().trim().to_owned()));
                    }
                }
            }
            Some(_) => errors.push(err("driver", "must be a table")),
        }
        if let Some(ipc) = table.get("ipc") {
            for (key, slot) in [
                ("prefix", &mut config.ipc.prefix),
                ("domain", &mut config.ipc.domain),
            ] {
                match ipc.get(key) {
                    None => {}
                    Some(toml::Value::String(s)) => *slot = s.clone(),
                    Some(_) => errors.push(err(format!("ipc.{key}"), "must be a string")),
                }
            }
        }
        if errors.is_empty() {
            errors.extend(config.validate());
        }
        if errors.is_empty() {
            Ok(config)
        } else {
            Err(ConfigErrors(errors))
        }
    }

    /// Checks every value against its allowed range and returns every violation. Range
    /// checks are positive containment, so a NaN fails them.
    pub fn validate(&self) -> Vec<ConfigError> {
        let mut e = Vec::new();
        let d = &self.driver;
        let mut within = |key: &str, v: f64, r: std::ops::RangeInclusive<f64>| {
            if !r.contains(&v) {
                e.push(err(
                    format!("driver.{key}"),
                    format!("must lie in [{}, {}] (got {v})", r.start(), r.end()),
                ));
            }
        };
        within("rate_hz", d.rate_hz, 10.0..=10_000.0);
        within("timeout", d.timeout, 1e-4..=10.0);
        // dhdSetWatchdog takes an unsigned char of 125 µs units: 1 to 255.
        within("watchdog", d.watchdog, 125e-6..=255.0 * 125e-6);
        within("reopen_min", d.reopen_min, 1e-3..=60.0);
        within("reopen_max", d.reopen_max, 1e-3..=600.0);
        within("force_max", d.force_max, 0.0..=50.0);
        within("spring", d.spring, 0.0..=2000.0);
        within("damping", d.damping, 0.0..=50.0);
        within("dead_band", d.dead_band, 0.0..=0.1);
        for (i, c) in d.centre.iter().enumerate() {
            within(&format!("centre[{i}]"), *c, -0.2..=0.2);
        }
        within("gain_vx", d.gain_vx, -1000.0..=1000.0);
        within("gain_vy", d.gain_vy, -1000.0..=1000.0);
        within("gain_wz", d.gain_wz, -1000.0..=1000.0);
        within("wheel_radius", d.wheel_radius, 0.01..=1.0);
        within("wheel_lever", d.wheel_lever, 0.0..=5.0);
        within("wheel_speed_max", d.wheel_speed_max, 0.01..=1000.0);
        within("command_hz", d.command_hz, 1.0..=d.rate_hz.max(1.0));
        if d.reopen_max < d.reopen_min {
            e.push(err(
                "driver.reopen_max",
                format!("must be at least driver.reopen_min ({})", d.reopen_min),
            ));
        }
        if !(-1..=127).contains(&d.device) {
            e.push(err(
                "driver.device",
                format!(
                    "must be -1 (the first device) or an ID 0 to 127 (got {})",
                    d.device
                ),
            ));
        }
        if d.priority > 99 {
            e.push(err(
                "driver.priority",
                format!("must lie in 0 to 99 (got {})", d.priority),
            ));
        }
        let axes = [
            ("vx_axis", d.vx_axis),
            ("vy_axis", d.vy_axis),
            ("wz_axis", d.wz_axis),
        ];
        for (i, (key, axis)) in axes.iter().enumerate() {
            if let Some((other, _)) = axes[..i]
                .iter()
                .find(|(_, a)| *a == *axis && axis.index().is_some())
            {
                e.push(err(
                    format!("driver.{key}"),
                    format!(
                        "handle axis {} already drives driver.{other}; one axis drives one \
                         component (set the other to \"none\")",
                        axis.name()
                    ),
                ));
            }
        }
        let p = &self.ipc.prefix;
        let ok = !p.is_empty()
            && p.len() <= ipc_types::services::MAX_PREFIX_LEN
            && p.chars()
                .all(|c| c.is_ascii_alphanumeric() || "-_./".contains(c));
        if !ok {
            e.push(err(
                "ipc.prefix",
                format!(
                    "must be 1 to {} ASCII letters, digits, - _ . / (got {p:?})",
                    ipc_types::services::MAX_PREFIX_LEN
                ),
            ));
        }
        let dom = &self.ipc.domain;
        if !dom
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_.".contains(c))
        {
            e.push(err(
                "ipc.domain",
                format!("must be ASCII letters, digits, - _ . (got {dom:?})"),
            ));
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_config_is_valid_and_holds_the_defaults() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../config.toml");
        let c = Config::load(&path).unwrap();
        assert_eq!(c.driver, DriverConfig::default());
        assert_eq!(c.ipc, IpcNames::default());
    }

    #[test]
    fn other_tables_are_ignored_and_ipc_is_read() {
        let c = Config::from_toml_str(
            "[haptics]\nlaw = \"linear\"\n[ipc]\nprefix = \"t/p\"\ndomain = \"d1\"\ndriver_timeout = 0.02\n",
        )
        .unwrap();
        assert_eq!(c.ipc.prefix, "t/p");
        assert_eq!(c.ipc.domain, "d1");
        assert_eq!(c.driver, DriverConfig::default());
    }

    #[test]
    fn bad_keys_are_named() {
        let e = Config::from_toml_str("[driver]\nrate_hz = 5.0\ntimeout = nan\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("driver.rate_hz: must lie in"), "{e}");
        assert!(e.contains("driver.timeout"), "{e}");
        let e = Config::from_toml_str("[driver]\nwobble = 1\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains("driver.wobble") || e.contains("wobble"), "{e}");
        assert!(e.starts_with("driver"), "{e}");
        let e = Config::from_toml_str("[driver]\nrate_hz = \"fast\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("driver.rate_hz:"), "{e}");
        let e = Config::from_toml_str("[driver]\nwatchdog = 0.05\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("driver.watchdog:"), "{e}");
        let e = Config::from_toml_str("[driver]\nvx_axis = \"y\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("driver.vy_axis:"), "{e}");
        let e = Config::from_toml_str("[driver]\nwz_axis = \"w\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("driver.wz_axis:"), "{e}");
        let e = Config::from_toml_str("[ipc]\nprefix = \"\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("ipc.prefix:"), "{e}");
    }

    #[test]
    fn omega_wz_may_take_handle_y_when_vy_is_off() {
        let c = Config::from_toml_str("[driver]\nvy_axis = \"none\"\nwz_axis = \"y\"\n").unwrap();
        assert_eq!(c.driver.wz_axis, Axis::Y);
    }
}
