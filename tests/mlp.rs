//! The MLP policy in the one IRL pipeline: an MLP expert recovers the same intention as the
//! linear policy on data whose truth is known.

mod common;

use common::l1;
use regimewatch::base::rng;
use regimewatch::data::{Actions, Dataset, Episode};
use regimewatch::fit::{self, IrlSettings, PolicyKind};
use regimewatch::policy::{Activation, ClassWeights, LinearSoftmax, MlpBcOptions};
use regimewatch::testkit::lqg::Lqg;

/// A seeded discrete-action task whose true intention is identifiable for **every** policy
/// class: states s ∈ [−1, 1]² drawn independently of the actions, K = 3 actions drawn from a
/// known linear softmax, and features
///
/// ```text
/// φ₁ = f(s,a),   φ₂ = c(s) − f(s,a),   φ₃ = [a = 0](1 + s₁/2)
/// f(s,a) = [a = 1](1 + s₀) + [a = 2](1 − s₁)/2,   c(s) = s₀ + s₁
/// ```
///
/// Under ω* = (½, ½, 0) the reward is c(s)/2, the same for every action, so the expert (any
/// policy) is a stationary point of J(ω*) and ∇θJ ω* = 0 in expectation whatever θ parameterises:
/// Σ-GIRL must find ω* from the linear softmax and from the MLP alike. Any other ω rewards some
/// action over the others, and the softmax expert is not optimal for it.
fn indifferent_expert(n_episodes: usize, len: usize, seed: u64) -> Dataset {
    let truth = LinearSoftmax::new(2, 3, vec![0.0, 0.0, 0.0, 1.5, -1.0, 0.3, -1.0, 2.0, -0.2])
        .expect("valid θ");
    let mut r = rng::seeded(seed);
    let mut p = [0.0; 3];
    let episodes = (0..n_episodes)
        .map(|_| {
            let (mut states, mut actions, mut feats) = (Vec::new(), Vec::new(), Vec::new());
            for _ in 0..len {
                let s = [
                    2.0 * rng::uniform(&mut r) - 1.0,
                    2.0 * rng::uniform(&mut r) - 1.0,
                ];
                truth.probabilities(&s, &mut p);
                let u = rng::uniform(&mut r);
                let a = if u < p[0] {
                    0
                } else if u < p[0] + p[1] {
                    1
                } else {
                    2
                };
                let f = match a {
                    1 => 1.0 + s[0],
                    2 => 0.5 * (1.0 - s[1]),
                    _ => 0.0,
                };
                let c = s[0] + s[1];
                let g = if a == 0 { 1.0 + 0.5 * s[1] } else { 0.0 };
                states.extend(s);
                actions.push(a);
                feats.extend([f, c - f, g]);
            }
            Episode::new(
                "indifferent expert",
                2,
                states,
                Actions::Discrete {
                    n_actions: 3,
                    values: actions,
                },
                3,
                feats,
            )
            .expect("valid episode")
        })
        .collect();
    Dataset::new("indifferent expert", episodes, vec![], vec![], vec![], 0.99).expect("dataset")
}

#[test]
fn an_mlp_expert_recovers_the_linear_softmax_intention() {
    let data = indifferent_expert(1000, 10, 21);
    let truth = [0.5, 0.5, 0.0];
    let linear = fit::fit_dataset(
        &data,
        &IrlSettings {
            policy: PolicyKind::Softmax,
            ..IrlSettings::default()
        },
    )
    .unwrap();
    let w_lin = &linear.solution.weights;
    eprintln!("linear softmax: ω = {w_lin:.4?}");
    assert!(l1(w_lin, &truth) < 0.02, "linear: {w_lin:?}");
    // Tolerances (L1 on the simplex): 0.02 against the linear policy for the unweighted fits
    // (observed 0.0003 tanh, 0.0095 relu), 0.1 with balanced class weights, whose cloned policy
    // is deliberately not the data's (observed 0.064: still stationary for ω*, but other scores
    // and a noisier estimate). The linear softmax itself is within 0.01 of ω*.
    for (activation, class_weights, tol) in [
        (Activation::Tanh, ClassWeights::None, 0.02),
        (Activation::Relu, ClassWeights::None, 0.02),
        (Activation::Tanh, ClassWeights::Balanced, 0.1),
    ] {
        let settings = IrlSettings {
            policy: PolicyKind::Mlp,
            mlp: MlpBcOptions {
                hidden: 8,
                activation,
                class_weights: class_weights.clone(),
                seed: 3,
                ..MlpBcOptions::default()
            },
            ..IrlSettings::default()
        };
        let mlp = fit::fit_dataset(&data, &settings).unwrap();
        let w = &mlp.solution.weights;
        let bc = mlp.bc.as_ref().unwrap();
        eprintln!(
            "mlp {activation} {class_weights:?}: ω = {w:.4?}, |ω − ω_lin|₁ = {:.4}, d = {}, \
             accuracy {:.3}, per action {:?}, mean log-lik {:.4}, held-out {:?}",
            l1(w, w_lin),
            mlp.solution.n_params,
            bc.accuracy.unwrap(),
            bc.per_action_accuracy,
            bc.mean_log_likelihood,
            bc.held_out_mean_log_likelihood
        );
        assert_eq!(bc.policy, "mlp-softmax");
        assert_eq!(mlp.solution.n_params, 2 * 8 + 8 + 3 * 8 + 3);
        assert!(
            l1(w, w_lin) < tol,
            "{activation}: {w:?} vs linear {w_lin:?}"
        );
        assert!(l1(w, &truth) < tol, "{activation}: {w:?}");
    }
}

#[test]
fn an_mlp_gaussian_expert_recovers_the_lqg_intention() {
    // The LQG expert's linear gain is optimal among all mean functions (additive Gaussian
    // exploration): the Gaussian-head MLP, fitting that mean, sees the same intention.
    let lqg = Lqg::planar();
    let truth = [0.5, 0.2, 0.3];
    let k = lqg.optimal_gain(&truth).unwrap();
    let data = lqg.simulate(&k, 2000, 5);
    let linear = fit::fit_dataset(&data, &IrlSettings::default()).unwrap();
    let w_lin = &linear.solution.weights;
    let settings = IrlSettings {
        policy: PolicyKind::Mlp,
        mlp: MlpBcOptions {
            seed: 1,
            ..MlpBcOptions::default()
        },
        ..IrlSettings::default()
    };
    let mlp = fit::fit_dataset(&data, &settings).unwrap();
    let w = &mlp.solution.weights;
    let bc = mlp.bc.as_ref().unwrap();
    eprintln!(
        "LQG truth {truth:?}: linear Gaussian ω = {w_lin:.4?}, MLP ω = {w:.4?} \
         (|ω − ω_lin|₁ = {:.4}, R² {:?}, held-out {:?})",
        l1(w, w_lin),
        bc.r2,
        bc.held_out_mean_log_likelihood
    );
    assert_eq!(bc.policy, "mlp-gaussian");
    // 2000 episodes: the linear Gaussian is 0.058 (L1) from the truth, the MLP 0.052; they
    // differ by 0.107 (two estimates with independent-looking errors). Tolerances 0.1 to the
    // truth, 0.15 between them.
    assert!(l1(w_lin, &truth) < 0.1, "linear {w_lin:?}");
    assert!(l1(w, &truth) < 0.1, "{w:?}");
    assert!(l1(w, w_lin) < 0.15, "{w:?} vs linear {w_lin:?}");
}

#[test]
fn the_mlp_is_refused_by_the_interval_cost_not_replaced() {
    use regimewatch::cost::sigma_girl::SigmaGirlCostSettings;
    let irl = IrlSettings {
        policy: PolicyKind::Mlp,
        ..IrlSettings::default()
    };
    let err = SigmaGirlCostSettings::with_irl(0.9, irl, 0)
        .validate()
        .unwrap_err();
    assert!(
        matches!(&err, regimewatch::Error::Setting { name, .. } if name == "policy"),
        "{err}"
    );
    assert!(err.to_string().contains("mlp"), "{err}");
}

#[test]
fn bad_mlp_settings_fail_before_any_fit() {
    let data = indifferent_expert(5, 4, 1);
    let settings = IrlSettings {
        policy: PolicyKind::Mlp,
        mlp: MlpBcOptions {
            hidden: 0,
            ..MlpBcOptions::default()
        },
        ..IrlSettings::default()
    };
    assert!(matches!(
        settings.validate(),
        Err(regimewatch::Error::Setting { ref name, .. }) if name == "hidden"
    ));
    assert!(matches!(
        fit::fit_dataset(&data, &settings),
        Err(regimewatch::Error::Setting { ref name, .. }) if name == "hidden"
    ));
    // The same settings with another policy class do not look at the MLP options.
    let softmax = IrlSettings {
        policy: PolicyKind::Softmax,
        ..settings
    };
    assert!(fit::fit_dataset(&data, &softmax).is_ok());
}

#[test]
fn an_mlp_expert_is_fit_on_its_demonstrations() {
    // One pipeline: the MI-Σ-GIRL expert built from demonstrations under the MLP settings has
    // `fit`'s ω, and a one-expert clustering returns it.
    use regimewatch::cluster::{self, ClusterSettings, Expert};
    let data = indifferent_expert(200, 10, 4);
    let irl = IrlSettings {
        policy: PolicyKind::Mlp,
        mlp: MlpBcOptions {
            hidden: 4,
            seed: 9,
            ..MlpBcOptions::default()
        },
        ..IrlSettings::default()
    };
    let f = fit::fit_dataset(&data, &irl).unwrap();
    let expert = Expert::from_demonstrations("mlp", &data, &irl).unwrap();
    assert_eq!(expert.n_params, f.solution.n_params);
    assert!(l1(&expert.individual_weights, &f.solution.weights) < 1e-12);
    let c = cluster::cluster(
        std::slice::from_ref(&expert),
        1,
        &ClusterSettings::default(),
    )
    .unwrap();
    assert!(l1(&c.clusters[0].weights, &f.solution.weights) < 1e-9);
}
