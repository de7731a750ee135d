//! Runs the processing benchmark's per-frame work (`hapticd-bench processing`) for a
//! fixed number of frames, each the next frame of the stream (`Pipeline::advance`, so
//! the map's evidence ages as in the daemon), untimed, and prints a digest of every
//! threat and of the exported map: a workload for `valgrind --tool=callgrind`, whose instruction counts
//! repeat on a shared machine where times do not, and a check that a change to the
//! map's code leaves what it computes bit for bit the same (the digest must not move).
//!
//! ```sh
//! cargo build -p hapticd-bench --release --example map_frames
//! valgrind --tool=callgrind target/release/examples/map_frames map 500
//! ```
//!
//! Arguments: the combination (`map`, `worst_case` or `axis`; default `map`) and the
//! number of frames (default 2000).

use hapticd_bench::processing::{Combo, Pipeline};

/// FNV-1a over 64-bit words: enough to tell two runs apart, no dependency.
struct Digest(u64);

impl Digest {
    fn add(&mut self, word: u64) {
        for b in word.to_le_bytes() {
            self.0 ^= u64::from(b);
            self.0 = self.0.wrapping_mul(0x0100_0000_01b3);
        }
    }
}

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let combo = match args.next().as_deref() {
        None | Some("map") => Combo::MAP,
        Some("worst_case") => Combo::EXACT_WORST_CASE,
        Some("axis") => Combo::THESIS_AXIS,
        Some(other) => anyhow::bail!("unknown combination {other:?}: map, worst_case or axis"),
    };
    let frames: u64 = match args.next() {
        Some(n) => n.parse()?,
        None => 2000,
    };
    let mut pipeline = Pipeline::new(combo);
    let mut digest = Digest(0xcbf2_9ce4_8422_2325);
    let mut threats = 0u64;
    for _ in 0..frames {
        pipeline.advance();
        let snap = pipeline.frame();
        if let Some(t) = snap.threat {
            threats += 1;
            digest.add(u64::from(t.sensor));
            digest.add(t.path_length_m.to_bits());
            digest.add(t.ttc_s.to_bits());
            digest.add(t.approach_speed_mps.to_bits());
            digest.add(t.presence.to_bits());
            digest.add(t.point.x.to_bits());
            digest.add(t.point.y.to_bits());
            digest.add(t.stamp_ns);
        } else {
            digest.add(u64::MAX);
        }
    }
    let map = pipeline.export_map();
    digest.add(u64::from(map.cols));
    for c in map.cells.iter() {
        digest.add(*c as u8 as u64);
    }
    println!(
        "{}: {frames} frames, {threats} with a threat, digest {:016x}",
        combo.name(),
        digest.0
    );
    Ok(())
}
