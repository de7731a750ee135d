//! One 12-reading frame through each collision model and bearing: prepare the path of
//! the twist, place every reading in its beam, judge it, pick the threat. With the
//! free-space trim, its memory is full (every earlier reading the store keeps).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use hapticd::collision::{CollisionModel, Model, Twist};
use hapticd::config::{BearingMode, Config, ModelKind};
use hapticd::perception::bearing::{BeamModel, Evidence};
use hapticd::perception::threat::{ObstacleSet, evaluate};
use hapticd::platform::Platform;
use hapticd_bench::{cluttered_frame, cluttered_history};
use std::hint::black_box;

fn frame(c: &mut Criterion) {
    let readings = cluttered_frame();
    // The trim's memory as the store hands it over: empty without the trim.
    let history = cluttered_history();
    let twists = [
        ("straight", Twist::new(0.5, 0.0, 0.0)),
        ("turning", Twist::new(0.4, 0.0, 0.4)),
    ];
    let mut group = c.benchmark_group("frame_12_readings");
    for (model_name, model_kind) in [("exact", ModelKind::Exact), ("thesis", ModelKind::Thesis)] {
        for (bearing_name, bearing, trim) in [
            ("axis", BearingMode::Axis, false),
            ("worst_case", BearingMode::WorstCase, false),
            ("worst_case_trim", BearingMode::WorstCase, true),
        ] {
            let mut config = Config::default();
            config.collision.model = model_kind;
            config.collision.bearing = bearing;
            config.collision.free_space_trim = trim;
            let platform = Platform::from_config(&config);
            let model = Model::from_config(&config);
            let beam = BeamModel::from_config(&config);
            for (twist_name, twist) in twists {
                let id = BenchmarkId::new(format!("{model_name}/{bearing_name}"), twist_name);
                let mut out = ObstacleSet::default();
                let earlier = if trim { &history[..] } else { &[] };
                group.bench_function(id, |b| {
                    b.iter(|| {
                        let path = model.path(black_box(&twist));
                        black_box(evaluate(
                            &beam,
                            &platform,
                            &path,
                            black_box(&readings),
                            &Evidence::of(
                                &platform,
                                beam.min_range,
                                black_box(&readings),
                                black_box(earlier),
                            ),
                            &mut out,
                        ))
                    })
                });
            }
        }
    }
    group.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
