//! Σ-GIRL speed: one solve on a highway driver's Jacobians (n ≈ 50, d ≈ 210, q = 3), and
//! BC + Jacobians + solve for Como-shaped intervals (365 steps × n years, d = 6, q = 3).
//!
//! `cargo bench --bench girl`. The highway case uses ../shared/reference when present and a
//! synthetic stand-in of the same shape otherwise.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};
use regimewatch::base::rng;
use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
use regimewatch::cost::IntervalCost;
use regimewatch::data::{jacobians::load_jacobians, Actions, Episode};
use regimewatch::girl::{self, CovarianceKind, Settings};
use regimewatch::gradient::Jacobians;
use regimewatch::testkit::reference_dir;

fn highway_jacobians() -> (String, Jacobians) {
    if let Some(root) = reference_dir() {
        let p = root.join("highway/Bob/jacobians.npy");
        if let Ok(j) = load_jacobians(&p) {
            return (
                "highway Bob (50×210×3)".into(),
                j.filter_zero_params(1e-8).unwrap().0,
            );
        }
    }
    let mut r = rng::seeded(1);
    let data = (0..50 * 210 * 3)
        .map(|_| rng::standard_normal(&mut r))
        .collect();
    (
        "synthetic 50×210×3".into(),
        Jacobians::new("synthetic", 50, 210, 3, data).unwrap(),
    )
}

/// A Como-shaped year: 365 steps, 5 state variables, 1 action, 3 features.
fn como_year(seed: u64) -> Episode {
    let mut r = rng::seeded(seed);
    let mut states = Vec::with_capacity(365 * 5);
    let mut actions = Vec::with_capacity(365);
    let mut feats = Vec::with_capacity(365 * 3);
    for t in 0..365 {
        let s: Vec<f64> = (0..5)
            .map(|i| {
                ((t as f64 / 58.0 + i as f64).sin() + 0.3 * rng::standard_normal(&mut r)).abs()
            })
            .collect();
        let a = 0.4 * s[0] - 0.2 * s[1] + 0.1 * s[4] + 0.5 + 0.2 * rng::standard_normal(&mut r);
        feats.push(-(a - s[2]).max(0.0));
        feats.push(-(1.0 - a).max(0.0).powi(2));
        feats.push(-(a * a).min(1.0));
        states.extend(s);
        actions.push(a);
    }
    Episode::new(
        "bench",
        5,
        states,
        Actions::Continuous {
            dim: 1,
            values: actions,
        },
        3,
        feats,
    )
    .unwrap()
}

fn bench(c: &mut Criterion) {
    let (name, jac) = highway_jacobians();
    let mut g = c.benchmark_group("sigma_girl_solve");
    for kind in [CovarianceKind::LedoitWolf, CovarianceKind::Authors] {
        let s = Settings::default().covariance(kind);
        g.bench_function(BenchmarkId::new(name.clone(), kind.name()), |b| {
            b.iter(|| girl::solve(&jac, &s).unwrap())
        });
    }
    g.finish();

    let years: Vec<Episode> = (0..65).map(como_year).collect();
    let mut g = c.benchmark_group("como_interval_cost");
    for &n in &[1usize, 2, 4, 8, 16, 32, 65] {
        let mut settings = SigmaGirlCostSettings::new(0.9999);
        settings.threads = 1;
        if n == 1 {
            // One year has no covariance under Ledoit–Wolf (the interval is not allowed);
            // the identity covariance scores it.
            settings.irl.girl.covariance = CovarianceKind::Identity;
        }
        let cost = SigmaGirlCost::with_episodes(settings, years[..n].to_vec()).unwrap();
        g.bench_function(BenchmarkId::from_parameter(n), |b| {
            b.iter(|| cost.fit(0, n - 1).unwrap())
        });
    }
    g.finish();

    // One incremental push at T = 1000 synthetic episodes (LQG, 20 steps, d = 2, q = 2): the
    // new column C(u, 999) for every u, i.e. 999 interval costs, on all cores.
    let lqg = regimewatch::testkit::lqg::Lqg::scalar();
    let k = lqg.optimal_gain(&[0.6, 0.4]).unwrap();
    let data = lqg.simulate(&k, 1000, 3);
    let cost = SigmaGirlCost::with_episodes(SigmaGirlCostSettings::new(data.gamma), data.episodes)
        .unwrap();
    let mut g = c.benchmark_group("sigma_girl_push");
    g.sample_size(10);
    g.bench_function("T=1000 (999 intervals, LQG 20-step episodes)", |b| {
        b.iter(|| cost.fit_column(999, 2).unwrap())
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
