//! How hapticd ends: one exit code per kind of fatal error (README, "Failure
//! behaviour"), and the report of an invalid configuration that `run`, `check-config`
//! and every command taking `--config` print.
//!
//! The codes are distinct so that a supervisor (systemd's `Restart=on-failure`, a
//! test, an operator) can tell what went wrong without reading the log.

use super::ConfigErrors;
use std::path::Path;

/// The exit code of every hapticd command.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum ExitCode {
    /// Ran and stopped as asked.
    Ok = 0,
    /// Anything else: a thread panicked, a signal handler could not be installed, a
    /// command failed in a way of its own.
    Failure = 1,
    /// The configuration is invalid, or names something that cannot be used (SPEC §13).
    Config = 2,
    /// The iceoryx2 services could not be opened or created.
    Ipc = 3,
    /// The range or twist source failed: the scenario, the simulator, the serial stage.
    Source = 4,
    /// Another hapticd already runs the same services; nothing was touched.
    AlreadyRunning = 5,
    /// An output file (`--hgrm`, `--record`) could not be written.
    Output = 6,
}

impl ExitCode {
    /// Every code, in order: the README's failure table lists these.
    pub const ALL: [ExitCode; 7] = [
        ExitCode::Ok,
        ExitCode::Failure,
        ExitCode::Config,
        ExitCode::Ipc,
        ExitCode::Source,
        ExitCode::AlreadyRunning,
        ExitCode::Output,
    ];

    /// The number the process exits with.
    pub fn code(self) -> u8 {
        self as u8
    }

    /// One line on what the code means, as the README's table says it.
    pub fn meaning(self) -> &'static str {
        match self {
            ExitCode::Ok => "stopped as asked (SIGINT, SIGTERM)",
            ExitCode::Failure => "any other failure (a thread panicked, signals unavailable)",
            ExitCode::Config => {
                "invalid configuration, or one naming what cannot be used (prefix too long, scenario missing or not TOML)"
            }
            ExitCode::Ipc => "the iceoryx2 services could not be opened or created",
            ExitCode::Source => {
                "the range or twist source failed (simulator, scenario, serial stage)"
            }
            ExitCode::AlreadyRunning => {
                "another hapticd runs the same services; it is named, and nothing was touched"
            }
            ExitCode::Output => "an output file (--hgrm, --record) could not be written",
        }
    }
}

impl From<ExitCode> for std::process::ExitCode {
    fn from(code: ExitCode) -> Self {
        std::process::ExitCode::from(code.code())
    }
}

/// The report printed for an invalid file, one problem a line.
pub fn report(path: &Path, errors: &ConfigErrors) -> String {
    let mut out = format!(
        "{}: invalid configuration ({} problems)\n",
        path.display(),
        errors.0.len()
    );
    for e in &errors.0 {
        out.push_str(&format!("  {e}\n"));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_distinct_and_config_is_2() {
        let mut seen: Vec<u8> = ExitCode::ALL.iter().map(|c| c.code()).collect();
        seen.sort_unstable();
        seen.dedup();
        assert_eq!(seen.len(), ExitCode::ALL.len());
        assert_eq!(ExitCode::Config.code(), 2, "SPEC §13");
        assert_eq!(ExitCode::Ok.code(), 0);
    }

    #[test]
    fn the_report_names_every_key() {
        let errors = ConfigErrors(vec![
            super::super::ConfigError::new("ipc.prefix", "too long"),
            super::super::ConfigError::new("sim.scenario", "missing"),
        ]);
        let text = report(Path::new("c.toml"), &errors);
        assert!(text.starts_with("c.toml: invalid configuration (2 problems)"));
        assert!(text.contains("  ipc.prefix: too long\n"));
        assert!(text.contains("  sim.scenario: missing\n"));
    }
}
