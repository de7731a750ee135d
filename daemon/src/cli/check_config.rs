//! `hapticd check-config FILE`: validate a configuration and print the effective one,
//! or every error with its key.

use crate::config::{Config, ConfigErrors};
use std::path::Path;

/// Exit code of an invalid configuration (SPEC §13).
pub const EXIT_INVALID_CONFIG: i32 = 2;

/// The effective configuration as TOML, or every problem found.
pub fn check(path: &Path) -> Result<String, ConfigErrors> {
    Config::load(path).map(|c| {
        format!(
            "# {}: valid; effective configuration, defaults filled in\n{}",
            path.display(),
            c.to_toml_string()
        )
    })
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
