//! MLP behavioural cloning and its G(PO)MDP Jacobians for one highway driver (Bob: 50 episodes
//! of 400 steps = 20 000 steps, the paper's 25-8-3 network with 235 parameters, γ = 0.9999):
//! BC alone, the Jacobians alone, and the pipeline's BC → Jacobians → filter
//! ([`regimewatch::fit::cloned_jacobians`], what `cluster --policy mlp` runs per expert).
//! Skips without the reference data (set REGIMEWATCH_REFERENCE).

use criterion::{criterion_group, criterion_main, Criterion};

use regimewatch::data::{self, LoadOptions};
use regimewatch::fit::{self, IrlSettings, PolicyKind};
use regimewatch::gradient::{gpomdp, Baseline};
use regimewatch::policy::{Mlp, MlpBcOptions, Policy};
use regimewatch::testkit::reference_dir;

fn bench(c: &mut Criterion) {
    let Some(root) = reference_dir() else {
        eprintln!("skipping the mlp benches: no reference data (set REGIMEWATCH_REFERENCE)");
        return;
    };
    let bob = data::load(
        &root.join("highway/Bob"),
        &LoadOptions::with_gamma(0.9999).episode_len(400),
    )
    .unwrap();
    let opts = MlpBcOptions::default();
    let (policy, report) = Mlp::fit(&bob.episodes, &opts).unwrap();
    assert_eq!(policy.n_params(), 235);
    eprintln!(
        "Bob: {} steps, {} parameters, {} L-BFGS iterations, accuracy {:?}",
        report.n_steps,
        policy.n_params(),
        report.iterations,
        report.accuracy
    );
    let settings = IrlSettings {
        policy: PolicyKind::Mlp,
        mlp: opts.clone(),
        ..IrlSettings::default()
    };
    let mut g = c.benchmark_group("highway_bob_mlp");
    g.sample_size(10);
    g.bench_function("bc (25-8-3 tanh, L-BFGS, early stop)", |b| {
        b.iter(|| Mlp::fit(&bob.episodes, &opts).unwrap())
    });
    g.bench_function("jacobians (G(PO)MDP, 235 parameters)", |b| {
        b.iter(|| gpomdp(&bob.episodes, &policy, bob.gamma, Baseline::Optimal).unwrap())
    });
    g.bench_function("bc + jacobians + filter (fit::cloned_jacobians)", |b| {
        b.iter(|| fit::cloned_jacobians(&bob, &settings).unwrap())
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
