//! Record and replay (issue 5): a live session recorded by `hapticd run --record`
//! replays to bit-identical force sequences every time, and agrees with what the
//! daemon published live.

mod support;

use hapticd::tools::cli::feed::wall_frame;
use std::time::Duration;
use support::daemon::{Feeder, Pty, Scene, TwistSource};
use support::hapticd;

#[test]
fn a_recording_replays_identically_and_agrees_with_the_live_run() {
    let scene = Scene::new("rec");
    let pty = Pty::open();
    let config = scene.config(&pty.path, "");
    let recording = scene.dir.join("session.jsonl");
    let twist = TwistSource::start(&scene.prefix, &scene.domain, 0.3, 0.0, 0.0);
    let mut daemon = scene.daemon(&config, &["--record", recording.to_str().unwrap()]);
    // A wall coming closer, then the twist turning away.
    let feeder = Feeder::start(pty.writer(), Duration::from_millis(50), |seq| {
        wall_frame(seq, (1.2 - 0.005 * f64::from(seq)).max(0.3))
    });
    daemon.log.wait_for("a report with frames", |l| {
        l.contains("stats #") && !l.contains("frames_ok=0 ")
    });
    daemon
        .log
        .wait_for("another report", |l| l.contains("stats #"));
    twist.set(0.1, 0.0, 0.6);
    daemon
        .log
        .wait_for("a third report", |l| l.contains("stats #"));
    daemon.signal(libc::SIGINT);
    assert_eq!(daemon.wait(), Some(0));
    feeder.stop();

    let replay = |name: &str| {
        let out = scene.dir.join(name);
        let o = hapticd(&[
            "replay",
            recording.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        std::fs::read(out).unwrap()
    };
    // The map hands the loop each frame's echoes before it sweeps the frame's free
    // cones: the recording marks those early evaluations, and the replay repeats them.
    let text = std::fs::read_to_string(&recording).unwrap();
    let early = text
        .lines()
        .filter(|l| l.contains(r#""early":true"#))
        .count();
    let frames = text
        .lines()
        .filter(|l| l.contains(r#""k":"frame""#))
        .count();
    assert!(
        early > 0 && early <= frames,
        "{early} early evaluations for {frames} frames"
    );
    let first = replay("first.jsonl");
    let second = replay("second.jsonl");
    assert!(first.len() > 1000, "{} bytes", first.len());
    assert_eq!(first, second, "two replays differ");

    // Against the live samples: same ticks, same forces but for the rare tick that
    // raced an evaluation by microseconds (one slew step at most).
    let rec = hapticd::tools::record::replay::Recording::load(&recording).unwrap();
    let replayed = hapticd::tools::record::replay::replay(&rec, false);
    assert!(replayed.len() > 1000);
    let diffs: Vec<f64> = replayed
        .iter()
        .map(|r| (f64::from(r.sample.magnitude_n) - r.recorded.magnitude).abs())
        .collect();
    let pushing = replayed
        .iter()
        .filter(|r| r.recorded.magnitude > 1.0)
        .count();
    assert!(
        pushing > 300,
        "the session had a threat: {pushing} samples above 1 N"
    );
    let worst = diffs.iter().copied().fold(0.0, f64::max);
    let mean = diffs.iter().sum::<f64>() / diffs.len() as f64;
    eprintln!(
        "replay vs live: {} samples, largest difference {worst:.4} N, mean {mean:.6} N",
        diffs.len()
    );
    assert!(worst <= 0.2 + 1e-3, "largest difference {worst} N");
    assert!(mean < 0.01, "mean difference {mean} N");
    for r in &replayed {
        assert_eq!(r.sample.seq, r.recorded.seq);
    }
}
