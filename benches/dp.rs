//! Search benchmarks: the k-DP alone on a 65×65 matrix (K = 10), and one incremental push at
//! T = 65 and T = 1000 with the L2 cost. Prints the engine's memory at several T first.
//!
//! `cargo bench --bench dp`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BatchSize, Criterion};
use regimewatch::cost::l2::L2Cost;
use regimewatch::cost::matrix::MatrixCost;
use regimewatch::search::{
    CostCache, DpTable, Engine, EngineSettings, PenaltyMode, SegmentSettings, Watch,
};

/// Deterministic pseudo-random numbers in [0, 1) (splitmix64).
fn uniform(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed;
    move || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// A Como-shaped cost matrix: costs growing with the interval length, plus noise.
fn matrix(t: usize) -> MatrixCost {
    let mut next = uniform(1);
    let rows: Vec<Vec<f64>> = (0..t)
        .map(|u| {
            (0..t)
                .map(|v| {
                    if v < u {
                        0.0
                    } else {
                        (v - u) as f64 * (0.5 + next())
                    }
                })
                .collect()
        })
        .collect();
    MatrixCost::from_rows(&rows).unwrap()
}

/// A piecewise-constant signal with a level change every 50 episodes.
fn signal(t: usize) -> Vec<f64> {
    let mut next = uniform(2);
    (0..t)
        .map(|i| ((i / 50) % 3) as f64 * 2.0 + next() - 0.5)
        .collect()
}

fn engine(t: usize, penalty: PenaltyMode) -> Engine<L2Cost> {
    let settings = EngineSettings {
        segment: SegmentSettings {
            max_regimes: 10,
            min_len: 2,
            penalty,
        },
        watch: Watch::Penalized,
    };
    let mut engine = Engine::new(L2Cost::new(1).unwrap(), settings).unwrap();
    for (i, x) in signal(t).into_iter().enumerate() {
        engine.push(vec![x], i.to_string()).unwrap();
    }
    engine
}

fn report_memory() {
    for t in [65, 250, 500, 1000, 2000] {
        let e = engine(t, PenaltyMode::Auto);
        let m = e.memory();
        let snapshot = e.snapshot().unwrap().len();
        eprintln!(
            "engine memory at T = {t}: cost cache {} B, DP {} B, OP {} B; snapshot {} B",
            m.cost_cache_bytes, m.dp_bytes, m.op_bytes, snapshot
        );
    }
}

fn benches(c: &mut Criterion) {
    report_memory();
    let cache = CostCache::from_cost(&matrix(65), 2).unwrap();
    c.bench_function("dp/65x65_K10", |b| {
        b.iter(|| DpTable::build(black_box(&cache), 10).unwrap())
    });
    let cache1 = CostCache::from_cost(&matrix(65), 1).unwrap();
    c.bench_function("dp/65x65_K10_min_len1_with_backtracking", |b| {
        b.iter(|| {
            let dp = DpTable::build(black_box(&cache1), 10).unwrap();
            dp.segmentations(&cache1).unwrap()
        })
    });
    let xs = signal(1001);
    for (name, t, penalty) in [
        ("push/L2_T65_auto", 65, PenaltyMode::Auto),
        ("push/L2_T1000_auto", 1000, PenaltyMode::Auto),
        ("push/L2_T1000_fixed_beta", 1000, PenaltyMode::Fixed(5.0)),
    ] {
        let base = engine(t - 1, penalty);
        let x = xs[t - 1];
        c.bench_function(name, |b| {
            b.iter_batched(
                || {
                    let mut e = base.clone();
                    e.reserve(1);
                    e
                },
                // Return the engine so that dropping it stays outside the timing.
                |mut e| {
                    let outcome = e.push(vec![x], "new").unwrap();
                    (e, outcome)
                },
                BatchSize::LargeInput,
            )
        });
    }
}

criterion_group! {
    name = search;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(search);
