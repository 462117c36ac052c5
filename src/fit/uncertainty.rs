//! How sure we are of a recovered intention: bootstrap confidence intervals of ω.
//!
//! The episodes are the exchangeable units of the data (each starts from its own initial state
//! and the estimator treats them as i.i.d.), so the bootstrap resamples **whole episodes**:
//! replicate b draws n of the n episodes with replacement and re-runs the whole IRL pipeline on
//! them — BC → Jacobians → filter → Σ-GIRL ([`crate::fit`]), or, for precomputed Jacobians, the
//! filter and the solver on the drawn rows. The interval of feature k at confidence 1 − α is the
//! percentile interval of the replicates' ω_k:
//!
//! ```text
//! [ q_{α/2}(ω_k^(1..B)),  q_{1−α/2}(ω_k^(1..B)) ]      (linear interpolation between order statistics)
//! ```
//!
//! Replicates whose fit fails (e.g. a draw with too few distinct episodes for an estimated
//! covariance) are counted in `failed` and left out; the intervals say how many replicates they
//! rest on. Replicate b draws from its own ChaCha8 stream of the seed, so the result does not
//! depend on the number of threads and is reproducible bit for bit.
//!
//! What the interval means: where ω is identifiable (the mean Jacobian has a one-dimensional
//! null space on the simplex) the replicates spread like the estimator and the interval covers
//! the truth at about its nominal rate (measured in docs/detection.md); where it is not, the
//! replicates wander over the simplex and the interval is wide — which is the honest answer.

pub use super::intervals::{BootstrapSettings, WeightIntervals};
pub use crate::base::stats::quantile;

use super::intervals::{draw_indices, summarize};
use crate::data::Episode;
use crate::error::{Error, Result};
use crate::fit::{self, IrlSettings};
use crate::gradient::Jacobians;

/// Bootstrap intervals of ω from `episodes` through the whole pipeline `irl`.
pub fn bootstrap_episodes(
    episodes: &[Episode],
    gamma: f64,
    irl: &IrlSettings,
    settings: &BootstrapSettings,
) -> Result<WeightIntervals> {
    settings.validate()?;
    let n = episodes.len();
    let replicate = |b: usize| -> Option<Vec<f64>> {
        let draw: Vec<Episode> = draw_indices(n, settings.seed, b)
            .into_iter()
            .map(|i| episodes[i].clone())
            .collect();
        fit::fit_episodes(&draw, gamma, &[], Vec::new(), irl)
            .ok()
            .map(|f| f.solution.weights)
    };
    summarize(replicate, settings)
}

/// Bootstrap intervals of every regime's ω: for each regime `(start, end)` (inclusive episode
/// positions) the episodes of that regime alone are resampled and refitted, as
/// [`bootstrap_episodes`] does for one dataset. Replicate streams differ between regimes.
pub fn bootstrap_regimes(
    episodes: &[Episode],
    gamma: f64,
    regimes: &[(usize, usize)],
    irl: &IrlSettings,
    settings: &BootstrapSettings,
) -> Result<Vec<WeightIntervals>> {
    regimes
        .iter()
        .enumerate()
        .map(|(j, &(start, end))| {
            let eps = episodes.get(start..=end).ok_or_else(|| {
                Error::Invalid(format!(
                    "regime {start}..={end} outside the {} episodes",
                    episodes.len()
                ))
            })?;
            let per_regime = BootstrapSettings {
                seed: settings.seed.wrapping_add(1_000_003 * j as u64),
                ..settings.clone()
            };
            bootstrap_episodes(eps, gamma, irl, &per_regime)
        })
        .collect()
}

/// Bootstrap intervals of ω from precomputed per-episode Jacobians: rows resampled, then the
/// filter and solver of `irl`.
pub fn bootstrap_jacobians(
    jac: &Jacobians,
    irl: &IrlSettings,
    settings: &BootstrapSettings,
) -> Result<WeightIntervals> {
    settings.validate()?;
    let n = jac.n_episodes();
    let replicate = |b: usize| -> Option<Vec<f64>> {
        let rows = draw_indices(n, settings.seed, b);
        let draw = jac.select_episodes(&rows).ok()?;
        fit::filter_and_solve(&draw, irl)
            .ok()
            .map(|(s, _)| s.weights)
    };
    summarize(replicate, settings)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_repeat_per_seed_and_replicate_and_differ_between_replicates() {
        assert_eq!(draw_indices(50, 3, 7), draw_indices(50, 3, 7));
        assert_ne!(draw_indices(50, 3, 7), draw_indices(50, 3, 8));
        assert!(draw_indices(50, 3, 7).iter().all(|&i| i < 50));
    }
}
