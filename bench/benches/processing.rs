//! One 12-reading RANGE frame from its wire bytes to the threat, as the daemon's
//! perception thread does it per frame: `exact` + `worst_case` (the default) and the
//! thesis's `thesis` + `axis`. The runner (`hapticd-bench processing`) times the same
//! work frame by frame for its percentiles.

use criterion::{Criterion, criterion_group, criterion_main};
use hapticd_bench::processing::{Combo, Pipeline};
use std::hint::black_box;

fn processing(c: &mut Criterion) {
    let mut group = c.benchmark_group("frame_wire_to_threat");
    for combo in [Combo::MAP, Combo::EXACT_WORST_CASE, Combo::THESIS_AXIS] {
        let mut pipeline = Pipeline::new(combo);
        group.bench_function(combo.name(), |b| b.iter(|| black_box(pipeline.frame())));
    }
    group.finish();
}

criterion_group!(benches, processing);
criterion_main!(benches);
