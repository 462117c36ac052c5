//! The incremental NS-Σ-GIRL engine, as a monitor runs it: the shipped Lake Como history
//! arrives one year at a time, and every push that moves the change points of the selected
//! segmentation raises a regime-shift event.
//!
//! `cargo run --release --example engine`

use regimewatch::como::{build_dataset, fixture, PipelineSettings};
use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
use regimewatch::search::{Engine, EngineSettings};

fn main() -> regimewatch::Result<()> {
    let table = fixture::fixture_table()?;
    let como = build_dataset(&table, fixture::FIXTURE_NAME, PipelineSettings::default())?;
    let data = como.dataset;

    let cost = SigmaGirlCost::new(SigmaGirlCostSettings::new(data.gamma));
    let mut engine = Engine::new(cost, EngineSettings::default())?;
    for (episode, year) in data.episodes.into_iter().zip(&como.years) {
        let pushed = engine.push(episode, year.to_string())?;
        if let Some(shift) = pushed.event {
            let starts: Vec<&str> = shift
                .regimes
                .iter()
                .map(|r| r.start_label.as_str())
                .collect();
            println!(
                "{year}: regime shift, regimes now start in {}",
                starts.join(", ")
            );
        }
    }

    let result = engine.result()?;
    let selected = result.selected().expect("65 years admit a segmentation");
    println!("after {} years: {} regimes", result.episodes, selected.k);
    Ok(())
}
