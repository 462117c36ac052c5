//! A penalty calibrated on the data itself: under "no change" the probability of reporting any
//! change is at most α.
//!
//! The penalized search with β per regime reports a change (k ≥ 2) exactly when some k gains
//! more than β per extra regime:
//!
//! ```text
//! S = max_{k=2..K} (F(1) − F(k)) / (k − 1)        F(k) = optimal total cost with k regimes
//! ```
//!
//! so "no change" is reported iff β ≥ S. Under the hypothesis of no change the episodes are
//! exchangeable (each starts from its own initial state; the Como year restarts on 1 January),
//! so permuting whole episodes and recomputing S gives draws from S's null distribution
//! conditional on the episodes seen — the scan statistic's maximum over positions *and* k, as
//! the null must be (calibrating one position would multiply false alarms). With B permutations
//! S_1..S_B:
//!
//! ```text
//! p = (1 + #{b : S_b ≥ S}) / (B + 1)          β_α = the ⌊α(B+1)⌋-th largest S_b
//! ```
//!
//! and a change is reported iff p ≤ α, i.e. iff S > β_α; the search then runs with β = β_α.
//! Under no change P(p ≤ α) ≤ α exactly (a permutation test), whatever the cost. The cost is
//! B + 1 full cost tables (the observed one serves the final search too): cheap for costs from prefix sums (the behaviour cost), about B + 1
//! times a batch run for the Σ-GIRL cost. Permutation b uses its own ChaCha8 stream of the
//! seed, and the permutations run on all cores, so the answer does not depend on the thread
//! count. The search never looks inside the cost: the caller says how to build one from
//! reordered episodes.

use serde::{Deserialize, Serialize};

use super::cache::CostCache;
use super::dynp::DpTable;
use super::penalized::OpTable;
use super::penalty::PenaltyMode;
use super::run::{summarize, SegmentResult, SegmentSettings};
use crate::base::rng;
use crate::cost::IntervalCost;
use crate::error::{Error, Result};

/// Settings of the permutation calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CalibrationSettings {
    /// α: the largest acceptable probability of reporting a change on change-free data
    /// (default 0.05).
    pub alarm_level: f64,
    /// Number of permutations B (default 199).
    pub permutations: usize,
    /// Seed of the permutations.
    pub seed: u64,
    /// Worker threads over permutations (0 = all cores). Changes no value.
    #[serde(default)]
    pub threads: usize,
}

impl Default for CalibrationSettings {
    fn default() -> Self {
        CalibrationSettings {
            alarm_level: 0.05,
            permutations: 199,
            seed: 1,
            threads: 0,
        }
    }
}

impl CalibrationSettings {
    /// Checks 0 < α < 1 and that B is large enough for α (⌊α(B+1)⌋ ≥ 1).
    pub fn validate(&self) -> Result<()> {
        if !(self.alarm_level > 0.0 && self.alarm_level < 1.0) {
            return Err(Error::setting(
                "alarm_level",
                self.alarm_level,
                "a probability strictly between 0 and 1 (e.g. 0.05)",
            ));
        }
        let needed = (1.0 / self.alarm_level).ceil() as usize - 1;
        if self.permutations < needed.max(1) {
            return Err(Error::setting(
                "permutations",
                self.permutations,
                format!(
                    "at least {needed} permutations for an alarm level of {}",
                    self.alarm_level
                ),
            ));
        }
        Ok(())
    }
}

/// The calibrated penalty and the evidence for or against a change.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Calibration {
    /// `"episode-permutation"`.
    pub method: String,
    pub alarm_level: f64,
    pub permutations: usize,
    pub seed: u64,
    /// S on the data, and the k attaining it.
    pub statistic: f64,
    pub statistic_k: Option<usize>,
    /// β_α: the calibrated penalty per regime.
    pub threshold: f64,
    /// The permutation p-value of S.
    pub p_value: f64,
    /// p ≤ α: a change is reported.
    pub change_detected: bool,
    /// The 50%, 90%, 95% and 99% quantiles of the null statistics (what S is compared with).
    pub null_quantiles: [f64; 4],
}

/// S_t = max_{k ≥ 2} (F(1, t) − F(k, t))/(k − 1) over the feasible k, read from the k-DP of
/// the first `t` episodes (F(k, t) = [`DpTable::optimum_at`]), and the k attaining it (ties:
/// the smallest k); `(0, None)` when only k = 1 (or nothing) is feasible. The batch test uses
/// t = T; the online test ([`super::confirm`]) every prefix.
pub fn max_gain_per_regime(dp: &DpTable, t: usize) -> (f64, Option<usize>) {
    let f1 = dp.optimum_at(1, t);
    if !f1.is_finite() {
        return (0.0, None);
    }
    let mut best = (f64::NEG_INFINITY, None);
    for k in 2..=dp.max_regimes() {
        let fk = dp.optimum_at(k, t);
        if fk.is_finite() {
            let g = (f1 - fk) / (k - 1) as f64;
            if g > best.0 {
                best = (g, Some(k));
            }
        }
    }
    if best.1.is_none() {
        (0.0, None)
    } else {
        best
    }
}

/// Calibrates the penalty of `settings` on `episodes` by permutations (module docs) and runs the
/// penalized search with it. `make_cost` builds the interval cost of episodes in a given order
/// (the observed order first, then each permutation).
pub fn calibrated_segment<E, C>(
    episodes: &[E],
    make_cost: impl Fn(Vec<E>) -> Result<C> + Sync,
    settings: &SegmentSettings,
    calibration: &CalibrationSettings,
) -> Result<(SegmentResult<C::Solution>, Calibration)>
where
    E: Clone + Sync,
    C: IntervalCost,
{
    settings.validate()?;
    calibration.validate()?;
    let n = episodes.len();
    // The k-curve of a cost: its cost table and k-DP only (no penalized search).
    let tables = |cost: &C| -> Result<(CostCache<C::Solution>, DpTable)> {
        let cache = CostCache::from_cost(cost, settings.min_len)?;
        let dp = DpTable::build(&cache, settings.max_regimes)?;
        Ok((cache, dp))
    };
    // The observed order: its tables serve both the statistic and the final search.
    let (cache, dp) = tables(&make_cost(episodes.to_vec())?)?;
    let (statistic, statistic_k) = max_gain_per_regime(&dp, n);
    let nulls: Vec<Result<f64>> =
        crate::base::parallel::map(calibration.permutations, calibration.threads, |b| {
            let mut order: Vec<usize> = (0..n).collect();
            let mut r = rng::stream(calibration.seed, b as u64);
            for i in (1..n).rev() {
                order.swap(i, rng::index(&mut r, i + 1));
            }
            let (_, dp) = tables(&make_cost(
                order.iter().map(|&i| episodes[i].clone()).collect(),
            )?)?;
            Ok(max_gain_per_regime(&dp, n).0)
        });
    let mut nulls: Vec<f64> = nulls.into_iter().collect::<Result<_>>()?;
    nulls.sort_by(f64::total_cmp); // ascending
    let b = nulls.len();
    let m = ((calibration.alarm_level * (b + 1) as f64).floor() as usize).clamp(1, b);
    let threshold = nulls[b - m].max(0.0); // the m-th largest
    let exceed = nulls.iter().filter(|&&s| s >= statistic).count();
    let p_value = (1 + exceed) as f64 / (b + 1) as f64;
    let quantile = |p: f64| crate::base::stats::quantile(&nulls, p);
    let calibration_result = Calibration {
        method: "episode-permutation".into(),
        alarm_level: calibration.alarm_level,
        permutations: b,
        seed: calibration.seed,
        statistic,
        statistic_k,
        threshold,
        p_value,
        change_detected: p_value <= calibration.alarm_level,
        null_quantiles: [quantile(0.5), quantile(0.9), quantile(0.95), quantile(0.99)],
    };
    let op = OpTable::build(&cache, threshold)?;
    let result = summarize(
        &cache,
        &dp,
        Some(&op),
        &SegmentSettings {
            penalty: PenaltyMode::Fixed(threshold),
            ..settings.clone()
        },
    )?;
    Ok((result, calibration_result))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::l2::L2Cost;
    use crate::search::run_segment;

    fn normals(n: usize, seed: u64, mean: f64) -> Vec<f64> {
        let mut r = rng::seeded(seed);
        (0..n)
            .map(|_| mean + rng::standard_normal(&mut r))
            .collect()
    }

    fn l2(values: Vec<f64>) -> Result<L2Cost> {
        L2Cost::from_scalars(&values)
    }

    fn settings() -> SegmentSettings {
        SegmentSettings {
            max_regimes: 5,
            min_len: 2,
            penalty: PenaltyMode::Auto,
        }
    }

    #[test]
    fn the_statistic_is_the_largest_gain_per_extra_regime() {
        let cost = L2Cost::from_scalars(&[0.0, 0.1, 5.0, 5.1, 5.0, 0.0]).unwrap();
        let r = run_segment(&cost, &settings()).unwrap();
        let cache = CostCache::from_cost(&cost, 2).unwrap();
        let dp = DpTable::build(&cache, 5).unwrap();
        // from the DP's optima, equal to the segmentations' totals summed regime by regime
        let (s, k) = max_gain_per_regime(&dp, 6);
        let f1 = r.segmentations[0].segmentation.as_ref().unwrap().total_cost;
        let (by_hand, k_by_hand) = r
            .segmentations
            .iter()
            .filter_map(|s| Some((s.k, s.segmentation.as_ref()?.total_cost)))
            .filter(|&(k, _)| k >= 2)
            .map(|(k, f)| ((f1 - f) / (k - 1) as f64, k))
            .fold((f64::NEG_INFINITY, 0), |b, x| if x.0 > b.0 { x } else { b });
        assert_eq!(s, by_hand);
        assert_eq!(k, Some(k_by_hand));
        assert!(s > 0.0);
    }

    #[test]
    fn change_free_signals_raise_few_alarms_and_a_clear_shift_is_found() {
        let cal = CalibrationSettings {
            permutations: 99,
            threads: 1,
            ..CalibrationSettings::default()
        };
        // 40 change-free signals of 40 values: at α = 0.05 a binomial(40, 0.05) count exceeds
        // 6 with probability < 1.5%.
        let alarms = (0..40)
            .filter(|&s| {
                let (_, c) =
                    calibrated_segment(&normals(40, 900 + s, 0.0), l2, &settings(), &cal).unwrap();
                assert!((0.0..=1.0).contains(&c.p_value));
                c.change_detected
            })
            .count();
        assert!(
            alarms <= 6,
            "{alarms} of 40 change-free signals raised an alarm"
        );
        // A mean shift of 2σ after 20 of 40 values is found, at the right place.
        let mut x = normals(20, 7, 0.0);
        x.extend(normals(20, 8, 2.0));
        let (r, c) = calibrated_segment(&x, l2, &settings(), &cal).unwrap();
        assert!(c.change_detected && c.p_value <= 0.05, "{c:?}");
        assert_eq!(r.selected().unwrap().change_points, vec![20]);
        // the same seed gives the same calibration, whatever the thread count
        let (_, c2) = calibrated_segment(
            &x,
            l2,
            &settings(),
            &CalibrationSettings {
                threads: 2,
                ..cal.clone()
            },
        )
        .unwrap();
        assert_eq!(c, c2);
    }

    #[test]
    fn too_few_permutations_for_the_alarm_level_are_refused() {
        let cal = CalibrationSettings {
            alarm_level: 0.01,
            permutations: 50,
            ..CalibrationSettings::default()
        };
        let err = calibrated_segment(&normals(10, 1, 0.0), l2, &settings(), &cal).unwrap_err();
        assert!(
            matches!(&err, Error::Setting { name, .. } if name == "permutations"),
            "{err}"
        );
    }
}
