//! A fresh clone's main command: `hapticd run` on the shipped `config.toml` runs the
//! simulator, and the reference driver sees the force change as the simulated platform
//! meets obstacles (issue 5).

mod support;

use support::daemon::{Scene, magnitude};

#[test]
fn the_shipped_config_runs_the_simulator_and_the_force_changes() {
    let scene = Scene::new("simd");
    // The shipped file, with only this test's services and domain.
    let shipped =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../config.toml")).unwrap();
    let text = shipped
        .replace(
            "prefix = \"hapticd\"",
            &format!("prefix = \"{}\"", scene.prefix),
        )
        .replace("domain = \"\"", &format!("domain = \"{}\"", scene.domain));
    assert_ne!(text, shipped);
    let config = scene.dir.join("shipped.toml");
    std::fs::write(&config, text).unwrap();
    let daemon = scene.daemon(&config, &[]);
    daemon.log.wait_for("the simulator starting", |l| {
        l.contains("simulator: scenario")
    });
    let listener = scene.listener(0.05);
    // The corridor's walls come and go in the front sensors' cones as the operator
    // drives: the force takes many values, and it pushes at some point.
    let mut distinct = std::collections::BTreeSet::new();
    let mut strongest: f64 = 0.0;
    let mut samples = 0;
    while distinct.len() < 20 || strongest < 0.5 {
        let v = listener
            .sample(std::time::Duration::from_secs(10))
            .unwrap_or_else(|| {
                panic!(
                    "samples stopped after {samples}; {} distinct",
                    distinct.len()
                )
            });
        samples += 1;
        assert!(
            samples < 60_000,
            "{} distinct forces, strongest {strongest} N",
            distinct.len()
        );
        let m = magnitude(&v);
        strongest = strongest.max(m);
        distinct.insert((m * 1000.0).round() as i64);
    }
    daemon
        .log
        .wait_for("a report with frames from the simulator", |l| {
            l.contains("stats #") && !l.contains("frames_ok=0 ")
        });
}
