//! The shipped systemd unit asks for what the real-time loop needs and runs the
//! command the README documents.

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
    // Every directive is a key=value pair.
    assert!(directives.iter().all(|d| d.contains('=')), "{directives:?}");
}
