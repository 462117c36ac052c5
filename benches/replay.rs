//! The main job's speed: the whole `replay` of the 65-year fixture (CSV parse, pipeline, 65
//! pushes with every Σ-GIRL interval cost, DP and automatic penalty after each push), and a
//! batch segmentation of the same table (all 2080 interval costs, DP, penalty) for comparison.
//! Target (issue 4): the replay ≤ 2 s on this machine. Figures and printing are not included.
//!
//! `cargo bench --bench replay`

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use regimewatch::como::build_dataset;
use regimewatch::como::fixture::{fixture_table, FIXTURE_DAILY_CSV};
use regimewatch::search::run_segment;
use regimewatch::watch::replay::{replay, ReplaySettings};

fn bench(c: &mut Criterion) {
    let settings = ReplaySettings::default();
    let mut g = c.benchmark_group("como_65_years");
    g.sample_size(10).measurement_time(Duration::from_secs(30));
    g.bench_function("replay", |b| {
        b.iter(|| {
            let table = fixture_table().unwrap();
            black_box(replay(&table, "fixture", &settings).unwrap())
        })
    });
    g.bench_function("batch_segment", |b| {
        b.iter(|| {
            let table = fixture_table().unwrap();
            let data = build_dataset(&table, "fixture", settings.pipeline).unwrap();
            let cost = settings
                .watcher
                .cost_settings(data.dataset.gamma)
                .build(data.dataset.episodes)
                .unwrap();
            black_box(run_segment(&cost, &settings.watcher.engine.segment).unwrap())
        })
    });
    g.bench_function("parse_and_pipeline", |b| {
        b.iter(|| {
            let table = fixture_table().unwrap();
            black_box(build_dataset(&table, "fixture", settings.pipeline).unwrap())
        })
    });
    g.finish();
    black_box(FIXTURE_DAILY_CSV.len());
}

criterion_group!(benches, bench);
criterion_main!(benches);
