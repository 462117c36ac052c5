//! Σ-GIRL on demonstrations whose reward weights are known: an LQG expert (from
//! `regimewatch::testkit`) trading state cost against action cost with ω = (0.7, 0.3).
//! Behavioural cloning, G(PO)MDP Jacobians and Σ-GIRL give back ω̂, and the episode bootstrap
//! says how sure that is.
//!
//! `cargo run --release --example fit`

use regimewatch::fit::uncertainty::{bootstrap_episodes, BootstrapSettings};
use regimewatch::fit::{fit_dataset, IrlSettings};
use regimewatch::testkit::Lqg;

fn main() -> regimewatch::Result<()> {
    let truth = [0.7, 0.3];
    let lqg = Lqg::scalar();
    let gain = lqg.optimal_gain(&truth)?;
    let demonstrations = lqg.simulate(&gain, 5000, 5); // 5000 episodes of 20 steps, seed 5

    let settings = IrlSettings::default(); // the paper's pipeline: BC, G(PO)MDP, Σ-GIRL (Ledoit–Wolf)
    let report = fit_dataset(&demonstrations, &settings)?;
    let intervals = bootstrap_episodes(
        &demonstrations.episodes,
        demonstrations.gamma,
        &settings,
        &BootstrapSettings {
            replicates: 100,
            ..BootstrapSettings::default()
        },
    )?;

    let estimate = &report.solution.weights;
    for (k, name) in report.features.iter().enumerate() {
        let [lo, hi] = intervals.intervals[k];
        println!(
            "{name:>12}: ω̂ = {:.3}  90% interval [{lo:.3}, {hi:.3}]  (truth {:.3})",
            estimate[k], truth[k]
        );
    }
    let l1: f64 = estimate
        .iter()
        .zip(&truth)
        .map(|(a, b)| (a - b).abs())
        .sum();
    println!(
        "L1 error {l1:.3} over {} episodes; the truth is {} the intervals",
        report.solution.n_episodes,
        if intervals.covers(&truth) {
            "inside"
        } else {
            "outside"
        }
    );
    Ok(())
}
