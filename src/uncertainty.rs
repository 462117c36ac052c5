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

use serde::{Deserialize, Serialize};

use crate::cost::{RegimeSolution, Resample};
use crate::data::Episode;
use crate::error::{Error, Result};
use crate::fit::{self, IrlSettings};
use crate::gradient::Jacobians;
use crate::rng;

/// Settings of the episode bootstrap.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BootstrapSettings {
    /// Number of replicates B (default 200).
    pub replicates: usize,
    /// Confidence level 1 − α of the intervals (default 0.9).
    pub confidence: f64,
    /// Seed of the resampling.
    pub seed: u64,
    /// Worker threads (0 = all cores). Changes no value.
    #[serde(default)]
    pub threads: usize,
}

impl Default for BootstrapSettings {
    fn default() -> Self {
        BootstrapSettings {
            replicates: 200,
            confidence: 0.9,
            seed: 1,
            threads: 0,
        }
    }
}

impl BootstrapSettings {
    /// Checks B ≥ 10 and 0 < confidence < 1.
    pub fn validate(&self) -> Result<()> {
        if self.replicates < 10 {
            return Err(Error::setting(
                "replicates",
                self.replicates,
                "at least 10 bootstrap replicates",
            ));
        }
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::setting(
                "confidence",
                self.confidence,
                "a level strictly between 0 and 1 (e.g. 0.9)",
            ));
        }
        Ok(())
    }
}

/// Confidence intervals of the weights, with how they were obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct WeightIntervals {
    /// `"episode-bootstrap-percentile"`.
    pub method: String,
    /// The confidence level 1 − α.
    pub confidence: f64,
    /// [lo, hi] per feature, in weight order.
    pub intervals: Vec<[f64; 2]>,
    /// Replicates asked for, and those whose fit failed (left out).
    pub replicates: usize,
    pub failed: usize,
    pub seed: u64,
    /// Bootstrap standard deviation of each weight.
    pub std: Vec<f64>,
    /// The replicates' ω (for figures; not serialized).
    #[serde(skip)]
    pub draws: Vec<Vec<f64>>,
}

impl WeightIntervals {
    /// Whether every interval contains the corresponding weight of `w` (for coverage studies).
    pub fn covers(&self, w: &[f64]) -> bool {
        self.intervals.len() == w.len()
            && self
                .intervals
                .iter()
                .zip(w)
                .all(|(&[lo, hi], &x)| lo <= x && x <= hi)
    }
}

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

/// Bootstrap intervals of the weights an interval cost fits on each of `regimes` (`(start,
/// end)`, inclusive positions of `cost`'s history): the episodes of a regime are drawn with
/// replacement ([`Resample`]) and the cost's own fit of the draw gives the replicate's ω —
/// for the Σ-GIRL cost the `fit` pipeline, from the episodes the cost keeps (what the monitor
/// has, without the raw episodes). Replicate streams per regime as in [`bootstrap_regimes`].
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

/// n indices drawn with replacement from replicate b's own stream of `seed`.
fn draw_indices(n: usize, seed: u64, b: usize) -> Vec<usize> {
    let mut r = rng::stream(seed, b as u64);
    (0..n).map(|_| rng::index(&mut r, n)).collect()
}

fn summarize(
    replicate: impl Fn(usize) -> Option<Vec<f64>> + Sync,
    settings: &BootstrapSettings,
) -> Result<WeightIntervals> {
    let draws: Vec<Option<Vec<f64>>> =
        crate::parallel::map(settings.replicates, settings.threads, replicate);
    let ok: Vec<Vec<f64>> = draws.iter().flatten().cloned().collect();
    let failed = settings.replicates - ok.len();
    if ok.len() < settings.replicates.div_ceil(2) {
        return Err(Error::Degenerate(format!(
            "bootstrap: {failed} of {} replicates failed to fit (too few distinct episodes?); \
             no interval",
            settings.replicates
        )));
    }
    let q = ok[0].len();
    let alpha = 1.0 - settings.confidence;
    let mut intervals = Vec::with_capacity(q);
    let mut std = Vec::with_capacity(q);
    for k in 0..q {
        let mut xs: Vec<f64> = ok.iter().map(|w| w[k]).collect();
        xs.sort_by(f64::total_cmp);
        intervals.push([quantile(&xs, alpha / 2.0), quantile(&xs, 1.0 - alpha / 2.0)]);
        let m = xs.iter().sum::<f64>() / xs.len() as f64;
        let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1).max(1) as f64;
        std.push(v.sqrt());
    }
    Ok(WeightIntervals {
        method: "episode-bootstrap-percentile".into(),
        confidence: settings.confidence,
        intervals,
        replicates: settings.replicates,
        failed,
        seed: settings.seed,
        std,
        draws: ok,
    })
}

/// The p-quantile of sorted `xs` by linear interpolation between order statistics
/// (NumPy's default, type 7).
pub fn quantile(xs: &[f64], p: f64) -> f64 {
    let h = (xs.len() - 1) as f64 * p.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = h.ceil() as usize;
    xs[lo] + (h - lo as f64) * (xs[hi] - xs[lo])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_interpolate_like_numpy() {
        let xs = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&xs, 0.0), 1.0);
        assert_eq!(quantile(&xs, 1.0), 4.0);
        assert!((quantile(&xs, 0.5) - 2.5).abs() < 1e-15);
        assert!((quantile(&xs, 0.05) - 1.15).abs() < 1e-12);
    }

    #[test]
    fn draws_repeat_per_seed_and_replicate_and_differ_between_replicates() {
        assert_eq!(draw_indices(50, 3, 7), draw_indices(50, 3, 7));
        assert_ne!(draw_indices(50, 3, 7), draw_indices(50, 3, 8));
        assert!(draw_indices(50, 3, 7).iter().all(|&i| i < 50));
    }
}
