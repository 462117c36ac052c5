//! NS-Σ-GIRL on the shipped Lake Como history (1946–2010, one episode per year): the change
//! points of the operator's intention and each regime's weights on (deficit, flood, drought).
//!
//! `cargo run --release --example segment`

use regimewatch::como::{build_dataset, fixture, PipelineSettings};
use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
use regimewatch::search::{run_segment, SegmentSettings};

fn main() -> regimewatch::Result<()> {
    let table = fixture::fixture_table()?;
    let como = build_dataset(&table, fixture::FIXTURE_NAME, PipelineSettings::default())?;
    let data = como.dataset;

    let cost = SigmaGirlCost::with_episodes(SigmaGirlCostSettings::new(data.gamma), data.episodes)?;
    // k = 1..=10 regimes of at least 2 years, penalty β chosen automatically.
    let result = run_segment(&cost, &SegmentSettings::default())?;

    let best = result.selected().expect("65 years admit a segmentation");
    println!("{} regimes in {} years:", best.k, result.episodes);
    for regime in &best.regimes {
        let w = &regime.solution.weights;
        println!(
            "  {}–{}  deficit {:.2}  flood {:.2}  drought {:.2}",
            como.years[regime.start], como.years[regime.end], w[0], w[1], w[2]
        );
    }
    Ok(())
}
