//! What a bootstrap of ω is configured by and what it gives: the settings, the percentile
//! intervals, and the two steps every bootstrap shares (the replicate's draw of episodes, the
//! summary of the replicates). The bootstraps themselves are [`super::uncertainty`] (refitting
//! the pipeline) and [`crate::cost::bootstrap`] (resampling an interval cost).

use serde::{Deserialize, Serialize};

use crate::base::rng;
use crate::base::stats::quantile;
use crate::error::{Error, Result};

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

/// n indices drawn with replacement from replicate b's own stream of `seed`.
pub(crate) fn draw_indices(n: usize, seed: u64, b: usize) -> Vec<usize> {
    let mut r = rng::stream(seed, b as u64);
    (0..n).map(|_| rng::index(&mut r, n)).collect()
}

/// The percentile intervals of the replicates `replicate(b)` returns (`None`: the replicate
/// failed), computed in parallel; an error when most failed.
pub(crate) fn summarize(
    replicate: impl Fn(usize) -> Option<Vec<f64>> + Sync,
    settings: &BootstrapSettings,
) -> Result<WeightIntervals> {
    let draws: Vec<Option<Vec<f64>>> =
        crate::base::parallel::map(settings.replicates, settings.threads, replicate);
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
