//! A fresh clone's main command: `hapticd run` on the shipped `config.toml` runs the
//! simulator, and the reference driver sees the force change as the simulated platform
//! meets obstacles (issue 5).

mod support;

use support::daemon::{Scene, magnitude};

/// The shipped `config.toml`, with only `scene`'s services and domain, written into
/// the scene's folder.
fn shipped_config(scene: &Scene) -> std::path::PathBuf {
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
    config
}

#[test]
fn the_shipped_config_runs_the_simulator_and_the_force_changes() {
    let scene = Scene::new("simd");
    let config = shipped_config(&scene);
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

/// The evidence map is exported (every cell of the window read and copied) only while
/// `<prefix>/map` has a subscriber: a daemon that has run for seconds with nobody
/// reading has exported none, so the first map a subscriber gets is the first one
/// (`seq` 1), computed after it came; and they keep coming while it reads.
#[test]
fn the_map_is_exported_only_while_someone_subscribes() {
    let scene = Scene::new("simmap");
    let config = shipped_config(&scene);
    let daemon = scene.daemon(&config, &[]);
    // Two reports with frames: well over a second of frames taken into the map, at
    // least five of the 5 Hz map slots (before, each was exported and kept as the
    // service's history for a late subscriber).
    for n in [2, 3] {
        daemon.log.wait_for("a report with frames", |l| {
            l.contains(&format!("stats #{n} ")) && !l.contains("frames_ok=0 ")
        });
    }
    let ipc = hapticd::ipc::Ipc::open(&scene.prefix, &scene.domain, "test-map").expect("node");
    let maps = ipc.map_subscriber().expect("map subscriber");
    let mut seqs = Vec::new();
    let patience = std::time::Instant::now() + std::time::Duration::from_secs(20);
    while seqs.len() < 3 {
        match maps.receive().expect("receive") {
            Some(sample) => {
                let m = *sample;
                assert!(m.cols > 0 && m.rows > 0, "an exported map has a window");
                seqs.push(m.seq);
            }
            None => {
                assert!(
                    std::time::Instant::now() < patience,
                    "no map came after subscribing (got {seqs:?})"
                );
                std::thread::sleep(std::time::Duration::from_millis(10));
            }
        }
    }
    assert_eq!(
        seqs,
        [1, 2, 3],
        "the maps exported are the subscriber's, one after the other"
    );
}
