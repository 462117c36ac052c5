//! One IRL pipeline: `fit`, a regime's interval cost and a one-expert clustering give the same
//! intention on the same episodes.

use regimewatch::base::rng;
use regimewatch::cluster::{self, ClusterSettings, Expert};
use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
use regimewatch::cost::IntervalCost;
use regimewatch::data::Dataset;
use regimewatch::fit::{self, IrlSettings};
use regimewatch::girl::CovarianceKind;
use regimewatch::gradient::Baseline;
use regimewatch::policy::SigmaRule;
use regimewatch::testkit::lqg::Lqg;

/// 30 episodes of a planar LQG operator for ω = (0.5, 0.2, 0.3), then 30 for (0.1, 0.6, 0.3).
fn history() -> Dataset {
    let lqg = Lqg::planar();
    let mut data: Option<Dataset> = None;
    for (i, w) in [[0.5, 0.2, 0.3], [0.1, 0.6, 0.3]].iter().enumerate() {
        let k = lqg.optimal_gain(w).unwrap();
        let d = lqg.simulate(&k, 30, 100 + i as u64);
        match &mut data {
            None => data = Some(d),
            Some(all) => all.episodes.extend(d.episodes),
        }
    }
    data.unwrap()
}

fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
    a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= tol)
}

#[test]
fn an_interval_costs_solution_equals_fit_on_the_same_episodes() {
    let data = history();
    // every path where the interval cost's prefix-sum BC and linear G(PO)MDP could differ from
    // `fit`'s: covariance, baseline, σ rule, ridge
    let mut variants = Vec::new();
    for covariance in [CovarianceKind::LedoitWolf, CovarianceKind::Diag] {
        variants.push(IrlSettings::default().covariance(covariance));
    }
    variants.push(IrlSettings {
        baseline: Baseline::None,
        ..IrlSettings::default()
    });
    let mut ml = IrlSettings::default();
    ml.gaussian.sigma = SigmaRule::MaxLikelihood;
    variants.push(ml);
    let mut ridge = IrlSettings::default();
    ridge.gaussian.ridge = 0.5;
    variants.push(ridge);
    for irl in variants {
        let variant = (irl.baseline, irl.gaussian, irl.girl.covariance);
        let cost = SigmaGirlCost::with_episodes(
            SigmaGirlCostSettings::with_irl(data.gamma, irl.clone(), 1),
            data.episodes.clone(),
        )
        .unwrap();
        let mut r = rng::seeded(20261216);
        let mut checked = 0;
        for _ in 0..25 {
            let u = (rng::uniform(&mut r) * 55.0) as usize;
            let v = (u + 3 + (rng::uniform(&mut r) * 40.0) as usize).min(59);
            let interval = cost.fit(u, v).unwrap();
            let eps = &data.episodes[u..=v];
            let f =
                fit::fit_episodes(eps, data.gamma, &data.state_names, Vec::new(), &irl).unwrap();
            let s = &interval.solution;
            let rel = (s.objective - f.solution.objective).abs() / f.solution.objective.abs();
            assert!(
                rel <= 1e-9,
                "{variant:?} {u}..={v}: objective {} vs fit {}",
                s.objective,
                f.solution.objective
            );
            assert!(
                close(&s.weights, &f.solution.weights, 1e-9),
                "{variant:?} {u}..={v}: ω {:?} vs fit {:?}",
                s.weights,
                f.solution.weights
            );
            assert_eq!(interval.cost, (v - u + 1) as f64 * s.objective);
            checked += 1;
        }
        assert_eq!(checked, 25, "{variant:?}");
    }
}

#[test]
fn a_one_expert_clustering_equals_fit_on_that_expert() {
    let data = history();
    let irl = IrlSettings::default();
    let f = fit::fit_dataset(&data, &irl).unwrap();
    let expert = Expert::from_demonstrations("operator", &data, &irl).unwrap();
    assert!(
        close(&expert.individual_weights, &f.solution.weights, 1e-12),
        "{:?} vs {:?}",
        expert.individual_weights,
        f.solution.weights
    );
    assert!((expert.individual_loss - f.solution.objective).abs() <= 1e-12 * f.solution.objective);
    for search in [cluster::Search::Em, cluster::Search::Exact] {
        let settings = ClusterSettings {
            search,
            ..ClusterSettings::default()
        };
        let c = cluster::cluster(std::slice::from_ref(&expert), 1, &settings).unwrap();
        assert_eq!(c.clusters.len(), 1);
        assert!(
            close(&c.clusters[0].weights, &f.solution.weights, 1e-9),
            "{search:?}: {:?} vs fit {:?}",
            c.clusters[0].weights,
            f.solution.weights
        );
        assert!(
            (c.total_loss - f.solution.objective).abs() <= 1e-9 * f.solution.objective,
            "{search:?}: loss {} vs fit {}",
            c.total_loss,
            f.solution.objective
        );
    }
}

#[test]
fn the_interval_cost_refuses_settings_it_cannot_honour() {
    let irl = IrlSettings {
        policy: fit::PolicyKind::Softmax,
        ..IrlSettings::default()
    };
    let err = SigmaGirlCostSettings::with_irl(0.9, irl, 0)
        .validate()
        .unwrap_err();
    assert!(
        matches!(&err, regimewatch::Error::Setting { name, .. } if name == "policy"),
        "{err}"
    );
    let mut irl = IrlSettings::default();
    irl.girl.method = regimewatch::girl::Method::Girl;
    let err = SigmaGirlCostSettings::with_irl(0.9, irl, 0)
        .validate()
        .unwrap_err();
    assert!(
        matches!(&err, regimewatch::Error::Setting { name, .. } if name == "method"),
        "{err}"
    );
    let err = SigmaGirlCostSettings::new(1.5).validate().unwrap_err();
    assert!(
        matches!(&err, regimewatch::Error::Setting { name, .. } if name == "gamma"),
        "{err}"
    );
}

/// The monitor's weight intervals (resampling the episodes the Σ-GIRL interval cost keeps)
/// equal those of the raw episodes through `fit` (replay's), draw for draw.
#[test]
fn weight_intervals_from_the_interval_cost_equal_those_from_the_episodes() {
    use regimewatch::cost::bootstrap::bootstrap_cost_regimes;
    use regimewatch::fit::uncertainty::{bootstrap_regimes, BootstrapSettings};
    let d = history();
    let irl = IrlSettings::default();
    let cost = SigmaGirlCost::with_episodes(
        SigmaGirlCostSettings::with_irl(d.gamma, irl.clone(), 1),
        d.episodes.clone(),
    )
    .unwrap();
    let regimes = [(0, 24), (25, 59)];
    let b = BootstrapSettings {
        replicates: 30,
        ..BootstrapSettings::default()
    };
    let from_cost = bootstrap_cost_regimes(&cost, &regimes, &b).unwrap();
    let from_episodes = bootstrap_regimes(&d.episodes, d.gamma, &regimes, &irl, &b).unwrap();
    assert_eq!(from_cost.len(), 2);
    for (a, e) in from_cost.iter().zip(&from_episodes) {
        assert_eq!(a.failed, e.failed);
        for (x, y) in a.intervals.iter().zip(&e.intervals) {
            assert!(
                (x[0] - y[0]).abs() < 1e-6 && (x[1] - y[1]).abs() < 1e-6,
                "{x:?} vs {y:?}"
            );
        }
    }
    assert!(bootstrap_cost_regimes(&cost, &[(50, 60)], &b).is_err());
}
