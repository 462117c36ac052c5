//! MI-Σ-GIRL: six experts, two intentions. Each expert is an LQG operator (from
//! `regimewatch::testkit`) optimal for one of two known reward weights; clustering their
//! demonstrations by intention recovers the groups and each group's ω.
//!
//! `cargo run --release --example cluster`

use regimewatch::cluster::{cluster, ClusterSettings, Expert};
use regimewatch::fit::IrlSettings;
use regimewatch::testkit::Lqg;

fn main() -> regimewatch::Result<()> {
    let intentions = [[0.8, 0.2], [0.3, 0.7]];
    let lqg = Lqg::scalar();
    let mut experts = Vec::new();
    for e in 0..6 {
        let truth = intentions[e % 2];
        let demonstrations = lqg.simulate(&lqg.optimal_gain(&truth)?, 2000, e as u64);
        let name = format!("expert{e} (ω = {truth:?})");
        // the same IRL pipeline as `fit` (BC → Jacobians → filter → Σ-GIRL, Ledoit–Wolf)
        experts.push(Expert::from_demonstrations(
            &name,
            &demonstrations,
            &IrlSettings::default(),
        )?);
    }

    let clustering = cluster(&experts, 2, &ClusterSettings::default())?;
    for (j, group) in clustering.clusters.iter().enumerate() {
        let w: Vec<String> = group.weights.iter().map(|x| format!("{x:.2}")).collect();
        println!(
            "intention {j}: ω = [{}]  {}",
            w.join(", "),
            group.members.join(", ")
        );
    }
    Ok(())
}
