//! Hot reload (SPEC §8.4): SIGHUP or a change of the config file loads it again; a
//! valid file's `[collision]`, `[sonar]`, `[perception]` and `[haptics]` are swapped in,
//! an invalid one is refused with its keys and the running configuration stays.

use crate::config::Config;
use std::path::{Path, PathBuf};
use std::time::SystemTime;

/// Sections that only take effect at the next start.
pub fn restart_needed(old: &Config, new: &Config) -> Vec<&'static str> {
    let mut keys = Vec::new();
    if old.platform != new.platform {
        keys.push("platform");
    }
    if old.source != new.source {
        keys.push("source");
    }
    if old.serial != new.serial {
        keys.push("serial");
    }
    if old.rt != new.rt {
        keys.push("rt");
    }
    if old.telemetry != new.telemetry {
        keys.push("telemetry");
    }
    if old.ipc != new.ipc {
        keys.push("ipc");
    }
    keys
}

/// What a look at the file found.
#[derive(Debug)]
pub enum Reload {
    /// Nothing changed.
    Unchanged,
    /// The file changed and is valid: the new configuration.
    Valid(Box<Config>),
    /// The file changed and is invalid: why, one problem a line.
    Invalid(String),
}

/// Watches one configuration file by polling its modification time and contents.
#[derive(Debug)]
pub struct Watcher {
    path: PathBuf,
    stamp: Option<(SystemTime, u64)>,
    text: Option<String>,
}

impl Watcher {
    /// Watches `path`, whose current contents are the running configuration.
    pub fn new(path: &Path) -> Self {
        Self {
            path: path.to_owned(),
            stamp: Self::stamp_of(path),
            text: std::fs::read_to_string(path).ok(),
        }
    }

    fn stamp_of(path: &Path) -> Option<(SystemTime, u64)> {
        let m = std::fs::metadata(path).ok()?;
        Some((m.modified().ok()?, m.len()))
    }

    /// Checks the file; `forced` (a SIGHUP) reloads it even when it looks unchanged.
    pub fn check(&mut self, forced: bool) -> Reload {
        let stamp = Self::stamp_of(&self.path);
        if !forced && stamp == self.stamp {
            return Reload::Unchanged;
        }
        self.stamp = stamp;
        let text = match std::fs::read_to_string(&self.path) {
            Ok(t) => t,
            Err(e) => return Reload::Invalid(format!("cannot read {}: {e}", self.path.display())),
        };
        // An editor's save can touch the file without changing it.
        if !forced && self.text.as_deref() == Some(text.as_str()) {
            return Reload::Unchanged;
        }
        self.text = Some(text.clone());
        match Config::from_toml_str(&text) {
            Ok(c) => Reload::Valid(Box::new(c)),
            Err(errors) => Reload::Invalid(errors.to_string().replace('\n', "; ")),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn changes_are_seen_and_judged() {
        let dir = std::env::temp_dir().join(format!("hapticd-reload-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("config.toml");
        std::fs::write(&path, "").unwrap();
        let mut w = Watcher::new(&path);
        assert!(matches!(w.check(false), Reload::Unchanged));
        std::fs::write(&path, "[haptics]\nlaw = \"staircase\"\n").unwrap();
        match w.check(true) {
            Reload::Valid(c) => assert_eq!(c.haptics.law, crate::config::LawKind::Staircase),
            other => panic!("{other:?}"),
        }
        std::fs::write(&path, "[haptics]\nlaw = \"loud\"\n").unwrap();
        match w.check(true) {
            Reload::Invalid(why) => assert!(why.contains("haptics.law"), "{why}"),
            other => panic!("{other:?}"),
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn restart_keys_are_named() {
        let a = Config::default();
        let mut b = a.clone();
        b.serial.baud = 9600;
        b.haptics.f_max = 5.0;
        assert_eq!(restart_needed(&a, &b), vec!["serial"]);
    }
}
