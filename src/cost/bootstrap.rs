//! Bootstrap intervals of the weights an interval cost fits, from the episodes the cost keeps
//! (what the monitor has, without the raw episodes): the regime's episodes are drawn with
//! replacement through [`Resample`] and the cost's own fit of the draw gives the replicate.

use super::{RegimeSolution, Resample};
use crate::error::{Error, Result};
use crate::fit::intervals::{draw_indices, summarize, BootstrapSettings, WeightIntervals};

/// Bootstrap intervals of the weights an interval cost fits on each of `regimes` (`(start,
/// end)`, inclusive positions of `cost`'s history): the episodes of a regime are drawn with
/// replacement ([`Resample`]) and the cost's own fit of the draw gives the replicate's ω —
/// for the Σ-GIRL cost the `fit` pipeline, from the episodes the cost keeps (what the monitor
/// has, without the raw episodes). Replicate streams per regime as in [`crate::fit::uncertainty::bootstrap_regimes`].
pub fn bootstrap_cost_regimes<C: Resample + Sync>(
    cost: &C,
    regimes: &[(usize, usize)],
    settings: &BootstrapSettings,
) -> Result<Vec<WeightIntervals>> {
    settings.validate()?;
    regimes
        .iter()
        .enumerate()
        .map(|(j, &(start, end))| {
            if start > end || end >= cost.episodes() {
                return Err(Error::Invalid(format!(
                    "regime {start}..={end} outside the {} episodes",
                    cost.episodes()
                )));
            }
            let per_regime = BootstrapSettings {
                seed: settings.seed.wrapping_add(1_000_003 * j as u64),
                ..settings.clone()
            };
            let n = end - start + 1;
            let replicate = |b: usize| -> Option<Vec<f64>> {
                let order: Vec<usize> = draw_indices(n, per_regime.seed, b)
                    .into_iter()
                    .map(|i| start + i)
                    .collect();
                let draw = cost.resampled(&order).ok()?;
                let fit = draw.fit(0, n - 1).ok()?;
                if !fit.cost.is_finite() {
                    return None;
                }
                fit.solution.weights().map(<[f64]>::to_vec)
            };
            summarize(replicate, &per_regime)
        })
        .collect()
}
