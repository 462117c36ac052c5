//! Σ-GIRL on demonstrations whose reward weights are known: an LQG expert (from
//! `regimewatch::testkit`) trading state cost against action cost with ω = (0.7, 0.3).
//! Behavioural cloning, G(PO)MDP Jacobians and Σ-GIRL give back ω̂.
//!
//! `cargo run --release --example fit`

use regimewatch::fit::{fit_dataset, FitSettings};
use regimewatch::testkit::Lqg;

fn main() -> regimewatch::Result<()> {
    let truth = [0.7, 0.3];
    let lqg = Lqg::scalar();
    let gain = lqg.optimal_gain(&truth)?;
    let demonstrations = lqg.simulate(&gain, 5000, 5); // 5000 episodes of 20 steps, seed 5

    let report = fit_dataset(&demonstrations, &FitSettings::default())?;

    let estimate = &report.solution.weights;
    let l1: f64 = estimate
        .iter()
        .zip(&truth)
        .map(|(a, b)| (a - b).abs())
        .sum();
    for (name, (w, t)) in report.features.iter().zip(estimate.iter().zip(&truth)) {
        println!("{name:>12}: ω̂ = {w:.3}   (truth {t:.3})");
    }
    println!(
        "L1 error {l1:.3} over {} episodes",
        report.solution.n_episodes
    );
    Ok(())
}
