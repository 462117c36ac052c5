//! Change-point search over interval costs (NS-Σ-GIRL's search half).
//!
//! The search sees costs only through [`crate::cost::IntervalCost`] /
//! [`crate::cost::IncrementalCost`]: C(u, v) for episodes u..=v and an opaque solution.
//!
//! - [`cache`]: the cost cache, C(u, v) and solutions for every interval of ≥ `min_len` episodes;
//! - [`dynp`]: optimal segmentation for every number of regimes k = 1..K (prefix table C_k(0, v));
//! - [`penalized`]: minimise Σ C + β·(number of regimes), optimal partitioning with optional PELT;
//! - [`change_interval`]: intervals of plausible positions of each change (within-regime
//!   bootstrap);
//! - [`penalty`]: automatic β from the k-curve (knee rule + exact β interval from the hull);
//! - [`run`]: the batch entry point [`run::run_segment`] and its result;
//! - [`incremental`]: the streaming engine, `push(episode)` = one new column;
//! - [`events`]: `regime_shift` events between consecutive answers;
//! - [`snapshot`]: versioned serde snapshots;
//! - [`metrics`]: Hausdorff distance and precision/recall of change points.
//!
//! Conventions: episodes are 0-based; a regime is `start..=end`; the change points of a
//! segmentation into k regimes are the first episodes of regimes 2..k.

use serde::{Deserialize, Serialize};

pub mod cache;
pub mod calibrate;
pub mod change_interval;
pub mod confirm;
pub mod dynp;
pub mod events;
pub mod incremental;
pub mod metrics;
pub mod penalized;
pub mod penalty;
pub mod run;
pub mod snapshot;

pub use cache::CostCache;
pub use calibrate::{calibrated_segment, Calibration, CalibrationSettings};
pub use change_interval::{change_intervals, ChangeIntervalSettings, ChangeIntervals};
pub use confirm::{Alarm, ChangeTest, ConfirmSettings, ConfirmStatus, Confirmer};
pub use dynp::DpTable;
pub use events::{RegimeShift, Watch};
pub use incremental::{Engine, EngineSettings, PushOutcome};
pub use penalized::{pelt, PenalizedResult, Pruning};
pub use penalty::{PenaltyChoice, PenaltyMode};
pub use run::{run_segment, SegmentResult, SegmentSettings};

/// "No argmin" in DP back-pointer tables.
pub(crate) const NONE: usize = usize::MAX;

/// One regime of a segmentation: episodes `start..=end`, its cost and fitted solution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Regime<S> {
    pub start: usize,
    pub end: usize,
    pub cost: f64,
    pub solution: S,
}

/// A segmentation of episodes 0..T into `regimes.len()` regimes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Segmentation<S> {
    /// Number of regimes.
    pub k: usize,
    /// First episodes of regimes 2..k (0-based, increasing).
    pub change_points: Vec<usize>,
    pub regimes: Vec<Regime<S>>,
    /// Σ of the regimes' costs, summed left to right.
    pub total_cost: f64,
}

/// The optimal segmentation into exactly `k` regimes, or `None` when no segmentation into `k`
/// regimes of at least `min_len` episodes with finite costs exists.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct KSegmentation<S> {
    pub k: usize,
    pub segmentation: Option<Segmentation<S>>,
}

/// The regimes `(start, end)` (inclusive) of `episodes` episodes split at `change_points`
/// (increasing first episodes of regimes 2..k); empty for no episodes.
pub fn regime_spans(change_points: &[usize], episodes: usize) -> Vec<(usize, usize)> {
    if episodes == 0 {
        return Vec::new();
    }
    let starts: Vec<usize> = std::iter::once(0)
        .chain(change_points.iter().copied())
        .collect();
    starts
        .iter()
        .enumerate()
        .map(|(j, &a)| (a, starts.get(j + 1).map_or(episodes, |&b| b) - 1))
        .collect()
}

/// Builds a segmentation from regime starts (first episode of each regime, starting with 0) by
/// looking the regimes up in the cache.
pub(crate) fn segmentation_from_starts<S: Clone>(
    cache: &CostCache<S>,
    starts: &[usize],
    episodes: usize,
) -> crate::Result<Segmentation<S>> {
    let mut regimes = Vec::with_capacity(starts.len());
    let mut total = 0.0;
    for (i, &start) in starts.iter().enumerate() {
        let end = starts.get(i + 1).map_or(episodes, |&s| s) - 1;
        let solution = cache.solution(start, end).cloned().ok_or_else(|| {
            crate::Error::Degenerate(format!(
                "regime {start}..={end} has no fitted solution in the cost cache"
            ))
        })?;
        let cost = cache.cost(start, end);
        total += cost;
        regimes.push(Regime {
            start,
            end,
            cost,
            solution,
        });
    }
    Ok(Segmentation {
        k: regimes.len(),
        change_points: starts[1..].to_vec(),
        regimes,
        total_cost: total,
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn regime_spans_cover_every_episode_once() {
        assert_eq!(super::regime_spans(&[], 5), vec![(0, 4)]);
        assert_eq!(
            super::regime_spans(&[2, 4], 6),
            vec![(0, 1), (2, 3), (4, 5)]
        );
        assert!(super::regime_spans(&[], 0).is_empty());
    }
}
