//! Σ-GIRL on the authors' highway Jacobians (../shared/reference/highway), against the
//! single-agent solutions recomputed with the authors' covariance (reference README).

use regimewatch::data::jacobians::load_jacobians;
use regimewatch::girl::{self, CovarianceKind, Settings};
use regimewatch::testkit::reference_or_skip;

#[test]
fn authors_covariance_reproduces_the_single_agent_highway_weights() {
    let Some(root) = reference_or_skip("highway") else {
        return;
    };
    let text = std::fs::read_to_string(root.join("highway/published_results.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    let values = &json["single_agent_sigma_girl_recomputed_not_published"]["values"];
    let settings = Settings::default().covariance(CovarianceKind::Authors);
    for (agent, want) in values.as_object().unwrap() {
        let jac = load_jacobians(&root.join(format!("highway/{agent}/jacobians.npy"))).unwrap();
        let (jac, _dropped) = jac.filter_zero_params(1e-8).unwrap();
        let sol = girl::solve(&jac, &settings).unwrap();
        let w: Vec<f64> = want["weights"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        let loss = want["loss"].as_f64().unwrap();
        eprintln!(
            "{agent}: {:?} f={} (reference {:?} {loss})",
            sol.weights, sol.objective, w
        );
        // Our optimum may only be better than the reference's, never worse.
        assert!(
            sol.objective <= loss * (1.0 + 1e-6),
            "{agent}: {} > {loss}",
            sol.objective
        );
        for (a, b) in sol.weights.iter().zip(&w) {
            assert!((a - b).abs() < 6e-4, "{agent}: {:?} vs {w:?}", sol.weights);
        }
    }
}
