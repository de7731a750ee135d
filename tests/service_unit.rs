//! The shipped systemd unit asks for what the real-time loop needs and runs the
//! command the README documents.

mod support;

#[test]
fn the_unit_grants_real_time_and_hardens_the_service() {
    let unit = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../daemon/systemd/hapticd.service"
    ))
    .unwrap();
    let directives: Vec<&str> = unit
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#') && !l.starts_with('['))
        .collect();
    let has = |key: &str, value: &str| {
        directives.iter().any(|d| {
            d.split_once('=')
                .is_some_and(|(k, v)| k == key && v.contains(value))
        })
    };
    assert!(has("ExecStart", "hapticd run --config"), "{unit}");
    assert!(has("ExecReload", "-HUP"));
    assert!(has("KillSignal", "SIGINT"));
    assert!(has("AmbientCapabilities", "CAP_SYS_NICE"));
    assert!(has("LimitRTPRIO", "9"));
    assert!(has("LimitMEMLOCK", "infinity"));
    assert!(has("NoNewPrivileges", "yes"));
    assert!(has("ProtectSystem", "strict"));
    // Hardening (issue 11 item 14): `systemd-analyze security` 5.1 MEDIUM before, 2.1 OK
    // with these (the_units_are_rated_ok_by_systemd_analyze checks it where it can run).
    for key in [
        "ProtectKernelLogs",
        "ProtectClock",
        "RestrictNamespaces",
        "RestrictSUIDSGID",
        "MemoryDenyWriteExecute",
    ] {
        assert!(has(key, "yes"), "{key} missing");
    }
    assert!(has("SystemCallFilter", "@system-service"));
    assert!(has("UMask", "0077"));
    assert!(has("DeviceAllow", "/dev/ttyACM0"));
    // The services in a group-only directory of the service, mounted over /dev/shm and
    // iceoryx2's root (tests/access.rs runs what these say).
    assert!(has("Group", "hapticd"));
    assert!(has("RuntimeDirectory", "hapticd/shm"));
    assert!(has("RuntimeDirectoryMode", "2770"));
    assert!(has("RuntimeDirectoryPreserve", "yes"));
    assert!(has("PrivateTmp", "yes"));
    assert!(has("BindPaths", "/run/hapticd/shm:/dev/shm"));
    assert!(has("BindPaths", "/run/hapticd/iceoryx2:/tmp/iceoryx2"));
    // Every directive is a key=value pair.
    assert!(directives.iter().all(|d| d.contains('=')), "{directives:?}");
}

/// `systemd-analyze security --offline` rates both shipped units; where it is not
/// installed the test says so and checks nothing more.
#[test]
fn the_units_are_rated_ok_by_systemd_analyze() {
    for unit in [
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../daemon/systemd/hapticd.service"
        ),
        concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../driver/systemd/hapticd-omega.service"
        ),
    ] {
        let out = match std::process::Command::new("systemd-analyze")
            .args(["security", "--offline=true", unit])
            .output()
        {
            Ok(out) => out,
            Err(e) => {
                support::skip(&format!(
                    "systemd-analyze not available ({e}); install Debian's systemd"
                ));
                return;
            }
        };
        let text = String::from_utf8_lossy(&out.stdout);
        let line = text
            .lines()
            .find(|l| l.contains("Overall exposure level"))
            .unwrap_or_else(|| panic!("no rating of {unit} in:\n{text}"));
        let level: f64 = line
            .split(':')
            .nth(1)
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse().ok())
            .unwrap_or_else(|| panic!("no number in {line:?}"));
        assert!(level <= 2.5, "exposure {level}, was 2.1: {line}");
    }
}
