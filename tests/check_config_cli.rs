//! `hapticd check-config` in its own process: a valid file prints the effective
//! configuration, an invalid one exits 2 naming every bad key.

mod support;

use std::path::PathBuf;
use support::{hapticd, hapticd_bin};

fn temp_file(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hapticd-check-config-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

#[test]
fn the_shipped_config_is_valid() {
    let shipped = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../config.toml");
    let out = hapticd(&["check-config", shipped.to_str().unwrap()]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("model = \"exact\""), "{text}");
    assert!(text.contains("front = 0.293"), "{text}");
}

#[test]
fn every_bad_key_is_named_and_the_exit_code_is_2() {
    let path = temp_file(
        "bad.toml",
        r#"
[platform]
width = -0.566
wheels = 4

[haptics.linear]
k = nan

[haptics.staircase]
zones = [ { upto = 1.0, force = 4.0 }, { upto = 0.5, force = 2.0 } ]
"#,
    );
    let out = hapticd(&["check-config", path.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    for key in [
        "platform.wheels",
        "platform.width",
        "haptics.linear.k",
        "haptics.staircase.zones[1].upto",
    ] {
        assert!(err.contains(key), "{key} not named in:\n{err}");
    }
    assert!(out.stdout.is_empty());
}

#[test]
fn a_missing_file_is_an_error_that_names_it() {
    let out = std::process::Command::new(hapticd_bin())
        .args(["check-config", "/nonexistent/hapticd.toml"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/hapticd.toml"));
}
