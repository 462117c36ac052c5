//! MI-Σ-GIRL on the authors' highway Jacobians (10 drivers, k = 4, authors' covariance):
//! EM with 100 restarts (hard and soft E-steps) and the exact partition search. Each iteration
//! builds the experts afresh, so the group and M-step memos start empty. Skips without the
//! reference data (set REGIMEWATCH_REFERENCE).

use criterion::{criterion_group, criterion_main, Criterion};

use regimewatch::cluster::{self, ClusterSettings, EmSettings, Expert, Likelihood, Search};
use regimewatch::data::jacobians::load_jacobians;
use regimewatch::girl::{CovarianceKind, SimplexSettings};
use regimewatch::gradient::Jacobians;
use regimewatch::testkit::reference_dir;

const DRIVERS: [&str; 10] = [
    "Alice", "Bob", "Carol", "Chuck", "Craig", "Dan", "Erin", "Eve", "Grace", "Judy",
];

fn jacobians() -> Option<Vec<(String, Jacobians)>> {
    let root = reference_dir()?;
    Some(
        DRIVERS
            .iter()
            .map(|a| {
                let j = load_jacobians(&root.join(format!("highway/{a}/jacobians.npy"))).unwrap();
                (a.to_string(), j.filter_zero_params(1e-8).unwrap().0)
            })
            .collect(),
    )
}

fn experts(jac: &[(String, Jacobians)]) -> Vec<Expert> {
    jac.iter()
        .map(|(n, j)| {
            Expert::from_jacobians(n, j, CovarianceKind::Authors, &SimplexSettings::default())
                .unwrap()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let Some(jac) = jacobians() else {
        eprintln!("skipping the cluster benches: no reference data (set REGIMEWATCH_REFERENCE)");
        return;
    };
    let mut g = c.benchmark_group("highway_k4");
    g.sample_size(10);
    g.bench_function("experts (Σ-GIRL objectives, grid cache, own fits)", |b| {
        b.iter(|| experts(&jac))
    });
    let variants = [
        (
            "em_hard_authors_100_restarts",
            Likelihood::Authors,
            true,
            Search::Em,
        ),
        (
            "em_hard_eq11_100_restarts",
            Likelihood::Eq11,
            true,
            Search::Em,
        ),
        (
            "exact_after_hard_em",
            Likelihood::Authors,
            true,
            Search::Exact,
        ),
    ];
    for (name, likelihood, hard, search) in variants {
        let settings = ClusterSettings {
            search,
            em: EmSettings {
                restarts: 100,
                likelihood,
                hard,
                ..EmSettings::default()
            },
            ..ClusterSettings::default()
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                let e = experts(&jac);
                cluster::cluster(&e, 4, &settings).unwrap()
            })
        });
    }
    g.finish();
    // Soft EM is slower (every M-step a distinct weighted problem): fewer samples.
    let mut g = c.benchmark_group("highway_k4_soft");
    g.sample_size(10);
    for (name, likelihood) in [
        ("em_soft_eq11_100_restarts", Likelihood::Eq11),
        ("em_soft_authors_100_restarts", Likelihood::Authors),
    ] {
        let settings = ClusterSettings {
            search: Search::Em,
            em: EmSettings {
                restarts: 100,
                likelihood,
                ..EmSettings::default()
            },
            ..ClusterSettings::default()
        };
        g.bench_function(name, |b| {
            b.iter(|| {
                let e = experts(&jac);
                cluster::cluster(&e, 4, &settings).unwrap()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
