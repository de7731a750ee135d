//! A thin dowel near the edge of the path, which the map must keep as the platform
//! nears it (`perception.map.heard_by_size`, README's map section): a 1-inch dowel
//! 3.5 m ahead in the open, 0.24 m right of the path's centre, in the outer 4 cm of the
//! 0.566 m platform's path. The course runs on through it, under every law and both
//! surfaces, with the shipped configuration.
//!
//! As the platform nears it the dowel leaves the pattern-A cone of the front sensor
//! that heard it, and the cones that still cover it cannot hear a 1-inch target there.
//! Taken as free evidence, their looks cleared it about 0.8 m out, the threat went, and
//! the operator drove into it at full speed.

use hapticd::config::Config;
use hapticd::sim::scenario::Scenario;
use hapticd::tools::course::{Row, Setup, run_setups};

const DOWEL_AT_THE_EDGE: &str = r#"
name = "dowel_at_the_edge"
description = "A 1-inch dowel 3.5 m ahead, in the outer 4 cm of the path on the right."
time_limit = 30.0
start = { x = 0.0, y = 0.0, heading_deg = 0.0 }
goal = { at = [6.0, 0.0], radius = 0.3 }
posts = [{ centre = [3.5, -0.24], radius = 0.0127 }]
course = [{ drive = [6.0, 0.0] }]
"#;

/// Every law on both surfaces, as the course runs a scenario.
fn runs(config: &Config) -> Vec<Row> {
    let scenario = Scenario::from_toml_str(DOWEL_AT_THE_EDGE, "map_thin_dowel.rs").unwrap();
    run_setups(config, &[scenario], &[Setup::Shipped], 2).unwrap()
}

fn hits(rows: &[Row]) -> Vec<String> {
    rows.iter()
        .filter(|r| r.collided)
        .map(|r| format!("{:?} {:?}", r.surface, r.law))
        .collect()
}

#[test]
fn the_map_keeps_a_thin_dowel_at_the_edge_of_the_path_and_the_platform_stops_short() {
    let shipped = Config::default();
    assert!(shipped.perception.map.heard_by_size);
    let rows = runs(&shipped);
    assert_eq!(rows.len(), 2 * 4);
    assert!(hits(&rows).is_empty(), "hit under {:?}", hits(&rows));
    // The dowel was in the path: every run came up to it and none finished.
    assert!(rows.iter().all(|r| !r.finished && !r.clear_course));
}

#[test]
fn without_heard_by_size_the_wider_looks_clear_the_dowel_and_it_is_hit() {
    let mut config = Config::default();
    config.perception.map.heard_by_size = false;
    let rows = runs(&config);
    assert!(!hits(&rows).is_empty(), "no run hit the dowel");
}
