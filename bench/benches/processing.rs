//! One 12-reading RANGE frame from its wire bytes to the threat, as the daemon's
//! perception thread does it per frame: the evidence map (the default), `exact` +
//! `worst_case` and the thesis's `thesis` + `axis`. The runner (`hapticd-bench
//! processing`) times the same work frame by frame for its percentiles.

use criterion::{Criterion, criterion_group, criterion_main};
use hapticd_bench::processing::{Combo, Pipeline};
use std::hint::black_box;
use std::time::{Duration, Instant};

fn processing(c: &mut Criterion) {
    let mut group = c.benchmark_group("frame_wire_to_threat");
    for combo in [Combo::MAP, Combo::EXACT_WORST_CASE, Combo::THESIS_AXIS] {
        let mut pipeline = Pipeline::new(combo);
        // Each frame is the next of the stream (`Pipeline::advance`), so the map's
        // readings age as in the daemon; the next frame's encoding is not timed.
        group.bench_function(combo.name(), |b| {
            b.iter_custom(|iters| {
                let mut spent = Duration::ZERO;
                for _ in 0..iters {
                    let start = Instant::now();
                    black_box(pipeline.frame());
                    spent += start.elapsed();
                    pipeline.advance();
                }
                spent
            })
        });
    }
    group.finish();
}

criterion_group!(benches, processing);
criterion_main!(benches);
