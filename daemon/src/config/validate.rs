//! The error type of configuration problems, and the [`Validator`] that collects them.
//!
//! Range checks are written as positive containment, so a NaN fails every one of them.

use std::fmt;
use std::io::Read;
use std::path::Path;

/// Largest configuration file read (bytes). A hot reload of a 10 MB array took about
/// 1 GB of memory and cost the loop 30 ticks, and `check-config /dev/zero` read 4 GB
/// before failing (issue 11, item 5); the shipped file is about 20 kB.
pub const MAX_CONFIG_BYTES: u64 = 1 << 20;

/// Reads a configuration file of at most [`MAX_CONFIG_BYTES`], never more: a device or
/// a growing file is cut off there and refused.
pub fn read_config_file(path: &Path) -> Result<String, ConfigError> {
    let cannot =
        |e: &dyn fmt::Display| ConfigError::new("", format!("cannot read {}: {e}", path.display()));
    let file = std::fs::File::open(path).map_err(|e| cannot(&e))?;
    let mut bytes = Vec::new();
    file.take(MAX_CONFIG_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(|e| cannot(&e))?;
    if bytes.len() as u64 > MAX_CONFIG_BYTES {
        return Err(ConfigError::new(
            "",
            format!(
                "{} is larger than {MAX_CONFIG_BYTES} bytes: not a configuration",
                path.display()
            ),
        ));
    }
    String::from_utf8(bytes).map_err(|e| cannot(&e))
}

/// One problem with one key of the configuration.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// The full key, such as `haptics.staircase.zones[1].upto`; empty for the whole file.
    pub key: String,
    /// Why the value is refused.
    pub reason: String,
}

impl ConfigError {
    /// An error for `key`.
    pub fn new(key: impl Into<String>, reason: impl Into<String>) -> Self {
        Self {
            key: key.into(),
            reason: reason.into(),
        }
    }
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

impl ConfigErrors {
    /// A list of one error.
    pub fn single(error: ConfigError) -> Self {
        Self(vec![error])
    }
}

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

/// Collects the problems of one validation pass.
#[derive(Debug, Default)]
pub struct Validator {
    errors: Vec<ConfigError>,
}

impl Validator {
    /// Records a problem with `key`.
    pub fn error(&mut self, key: impl Into<String>, reason: impl Into<String>) {
        self.errors.push(ConfigError::new(key, reason));
    }

    /// Requires `value` to be finite and strictly positive.
    pub fn positive(&mut self, key: impl Into<String>, value: f64) {
        if !(value.is_finite() && value > 0.0) {
            self.error(key, format!("must be finite and > 0 (got {value})"));
        }
    }

    /// Requires `value` to be finite and ≥ 0.
    pub fn non_negative(&mut self, key: impl Into<String>, value: f64) {
        if !(value.is_finite() && value >= 0.0) {
            self.error(key, format!("must be finite and >= 0 (got {value})"));
        }
    }

    /// Requires `value` to be finite.
    pub fn finite(&mut self, key: impl Into<String>, value: f64) {
        if !value.is_finite() {
            self.error(key, format!("must be finite (got {value})"));
        }
    }

    /// Requires `value` to lie in `range` (inclusive).
    pub fn within(
        &mut self,
        key: impl Into<String>,
        value: f64,
        range: std::ops::RangeInclusive<f64>,
    ) {
        if !range.contains(&value) {
            self.error(
                key,
                format!(
                    "must lie in [{}, {}] (got {value})",
                    range.start(),
                    range.end()
                ),
            );
        }
    }

    /// The problems found, in the order they were found.
    pub fn into_errors(self) -> Vec<ConfigError> {
        self.errors
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_fails_every_range_check() {
        let mut v = Validator::default();
        v.positive("a", f64::NAN);
        v.non_negative("b", f64::NAN);
        v.finite("c", f64::NAN);
        v.within("d", f64::NAN, 0.0..=1.0);
        assert_eq!(v.into_errors().len(), 4);
    }

    #[test]
    fn a_huge_or_endless_file_is_refused_after_the_cap() {
        let e = read_config_file(Path::new("/dev/zero")).unwrap_err();
        assert!(e.reason.contains("larger than 1048576 bytes"), "{e}");
        let path = std::env::temp_dir().join(format!("hapticd-big-{}.toml", std::process::id()));
        std::fs::write(&path, vec![b'#'; MAX_CONFIG_BYTES as usize + 1]).unwrap();
        assert!(read_config_file(&path).is_err());
        std::fs::write(&path, "[haptics]\n").unwrap();
        assert_eq!(read_config_file(&path).unwrap(), "[haptics]\n");
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn good_values_pass() {
        let mut v = Validator::default();
        v.positive("a", 1.0);
        v.non_negative("b", 0.0);
        v.finite("c", -3.0);
        v.within("d", 1.0, 0.0..=1.0);
        assert!(v.into_errors().is_empty());
    }
}
