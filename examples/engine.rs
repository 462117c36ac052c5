//! The incremental NS-Σ-GIRL watcher, as the monitor runs it: the shipped Lake Como history
//! arrives one year at a time, and every push that moves the change points of the selected
//! segmentation raises a regime-shift event.
//!
//! `cargo run --release --example engine`

use regimewatch::como::{build_dataset, fixture, PipelineSettings};
use regimewatch::report::watch;
use regimewatch::watch::watcher::{self, WatcherSettings};

fn main() -> regimewatch::Result<()> {
    let table = fixture::fixture_table()?;
    let como = build_dataset(&table, fixture::FIXTURE_NAME, PipelineSettings::default())?;
    let names = como.dataset.feature_names.clone();

    // K = 10, regimes of ≥ 2 years, automatic penalty, Σ-GIRL under Ledoit–Wolf: the paper's.
    let mut w = watcher::build(&WatcherSettings::default(), como.dataset.gamma)?;
    let years = como.years.iter().map(i32::to_string);
    for (episode, year) in como.dataset.episodes.into_iter().zip(years) {
        let update = w.push(episode, year)?;
        if let Some(shift) = &update.event {
            println!(
                "{}: {}",
                update.status.label,
                watch::shift_message(shift, w.labels(), &names, "yr")
            );
        }
    }

    let status = w.status().expect("65 years were pushed");
    println!(
        "after {} years, {} regime shifts: {}",
        w.episodes(),
        w.events().len(),
        watch::regime_status(status, &names, 2, "yr")
    );
    Ok(())
}
