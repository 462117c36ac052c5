//! `regimewatch segment`: NS-Σ-GIRL change points and per-regime weights over a history.

use std::path::PathBuf;

use anyhow::Context;

use crate::cost::matrix::MatrixCost;
use crate::cost::{IntervalCost, RegimeSolution};
use crate::report;
use crate::search::{run_segment, PenaltyMode, SegmentSettings};

/// Arguments of `regimewatch segment`.
#[derive(Debug, clap::Args)]
pub struct SegmentArgs {
    /// Precomputed interval costs: a (T, T) `.npy` matrix, entry [u][v] = C(u, v), u ≤ v.
    #[arg(long, value_name = "FILE.npy")]
    costs: PathBuf,
    /// Largest number of regimes K: segmentations for k = 1..K.
    #[arg(long, default_value_t = 10)]
    max_regimes: usize,
    /// Minimum regime length in episodes.
    #[arg(long, default_value_t = 2)]
    min_len: usize,
    /// Penalty β per regime of the penalized search, or `auto` (knee of the k-curve).
    #[arg(long, default_value = "auto")]
    penalty: String,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// Runs `regimewatch segment`.
pub fn run(args: SegmentArgs) -> anyhow::Result<()> {
    let settings = SegmentSettings {
        max_regimes: args.max_regimes,
        min_len: args.min_len,
        penalty: args.penalty.parse::<PenaltyMode>()?,
    };
    let cost = MatrixCost::from_npy(&args.costs)?;
    segment_and_print(&cost, &settings, args.json)
        .with_context(|| format!("segmenting {}", args.costs.display()))
}

/// The shared tail of every cost source: search, then print.
fn segment_and_print<C: IntervalCost>(
    cost: &C,
    settings: &SegmentSettings,
    json: bool,
) -> anyhow::Result<()>
where
    C::Solution: RegimeSolution,
{
    let result = run_segment(cost, settings)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report::segment::to_json(&result))?
        );
    } else {
        print!("{}", report::segment::to_table(&result, &[]));
    }
    Ok(())
}
