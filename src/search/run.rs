//! Batch segmentation: every k = 1..=K and the penalized optimum, from any interval cost.

use serde::{Deserialize, Serialize};

use super::cache::CostCache;
use super::dynp::DpTable;
use super::penalized::{check_penalty, OpTable, PenalizedResult};
use super::penalty::{choose_auto, PenaltyChoice, PenaltyMode};
use super::{KSegmentation, Segmentation};
use crate::cost::IntervalCost;
use crate::error::{Error, Result};

/// What to search for.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SegmentSettings {
    /// K: segmentations are computed for k = 1..=K (default 10).
    pub max_regimes: usize,
    /// Minimum regime length in episodes (default 2: a single episode has no covariance).
    pub min_len: usize,
    /// β of the penalized search, or automatic (default).
    pub penalty: PenaltyMode,
}

impl Default for SegmentSettings {
    fn default() -> Self {
        SegmentSettings {
            max_regimes: 10,
            min_len: 2,
            penalty: PenaltyMode::Auto,
        }
    }
}

impl SegmentSettings {
    /// Checks every setting is in range: [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        if self.max_regimes == 0 {
            return Err(Error::setting("max_regimes", self.max_regimes, "≥ 1"));
        }
        if self.min_len == 0 {
            return Err(Error::setting("min_len", self.min_len, "≥ 1 episode"));
        }
        if let PenaltyMode::Fixed(beta) = self.penalty {
            check_penalty(beta)?;
        }
        Ok(())
    }
}

/// How a segmentation result was obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct SearchDiagnostics {
    /// Interval costs evaluated (calls to the cost) to fill the cache.
    pub intervals_evaluated: u64,
    /// DP candidate sums evaluated for the k-table.
    pub dp_cells: u64,
    /// Penalized searches (over the cache) run to choose and apply β.
    pub penalized_searches: u32,
}

/// Everything the batch search (or the engine after a push) knows about a prefix 0..T.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct SegmentResult<S> {
    pub episodes: usize,
    pub min_len: usize,
    pub max_regimes: usize,
    /// k = 1..=K in order; infeasible k carry `segmentation: None`.
    pub segmentations: Vec<KSegmentation<S>>,
    /// β and how it was chosen (`None` when auto has no feasible k to work with).
    pub penalty: Option<PenaltyChoice>,
    /// The penalized optimum for that β.
    pub penalized: Option<PenalizedResult<S>>,
    /// Number of regimes of the penalized optimum.
    pub selected_k: Option<usize>,
    pub diagnostics: SearchDiagnostics,
}

impl<S> SegmentResult<S> {
    /// The selected segmentation: the penalized optimum for the chosen β (`None` when no
    /// segmentation is feasible).
    pub fn selected(&self) -> Option<&Segmentation<S>> {
        self.penalized.as_ref()?.segmentation.as_ref()
    }
}

/// Batch search on any interval cost: fills the cost cache (all intervals of ≥ `min_len`
/// episodes), runs the k-DP and the penalized search. The Σ-GIRL cost, a matrix or the L2 cost
/// all go through here.
///
/// ```
/// use regimewatch::cost::l2::L2Cost;
/// use regimewatch::search::{run_segment, SegmentSettings};
///
/// // A signal whose mean jumps after the fifth value: the L2 cost finds the change point.
/// let signal = [0.1, -0.2, 0.0, 0.2, -0.1, 5.1, 4.9, 5.2, 4.8, 5.0];
/// let cost = L2Cost::from_scalars(&signal)?;
/// let settings = SegmentSettings { max_regimes: 3, ..SegmentSettings::default() };
///
/// let result = run_segment(&cost, &settings)?;
/// assert_eq!(result.selected_k, Some(2));
/// assert_eq!(result.selected().unwrap().change_points, vec![5]);
/// # Ok::<(), regimewatch::Error>(())
/// ```
pub fn run_segment<C: IntervalCost>(
    cost: &C,
    settings: &SegmentSettings,
) -> Result<SegmentResult<C::Solution>> {
    settings.validate()?;
    let cache = CostCache::from_cost(cost, settings.min_len)?;
    let dp = DpTable::build(&cache, settings.max_regimes)?;
    let op = match settings.penalty {
        PenaltyMode::Fixed(beta) => Some(OpTable::build(&cache, beta)?),
        PenaltyMode::Auto => None,
    };
    summarize(&cache, &dp, op.as_ref(), settings)
}

/// The result of a prefix from its cache and DP tables (shared by batch and engine, so both
/// give identical answers). `fixed_op` is the OP table when β is fixed.
pub(crate) fn summarize<S: Clone>(
    cache: &CostCache<S>,
    dp: &DpTable,
    fixed_op: Option<&OpTable>,
    settings: &SegmentSettings,
) -> Result<SegmentResult<S>> {
    let segmentations = dp.segmentations(cache)?;
    let t = cache.episodes();
    let mut searches = 0u32;
    let (penalty, penalized) = match (settings.penalty, fixed_op) {
        (PenaltyMode::Fixed(beta), Some(op)) => {
            (Some(PenaltyChoice::fixed(beta)), Some(op.result(cache)?))
        }
        (PenaltyMode::Fixed(beta), None) => {
            searches += 1;
            let op = OpTable::build(cache, beta)?;
            (Some(PenaltyChoice::fixed(beta)), Some(op.result(cache)?))
        }
        (PenaltyMode::Auto, _) => {
            let curve: Vec<(usize, f64)> = (1..=dp.max_regimes())
                .map(|k| (k, dp.optimum(k)))
                .filter(|(_, l)| l.is_finite())
                .collect();
            if curve.is_empty() {
                (None, None)
            } else {
                let choice = choose_auto(&curve, t / settings.min_len, |beta| {
                    searches += 1;
                    Ok(OpTable::build(cache, beta)?.optimum_summary(cache))
                })?;
                searches += 1;
                let op = OpTable::build(cache, choice.penalty)?;
                (Some(choice), Some(op.result(cache)?))
            }
        }
    };
    let selected_k = penalized
        .as_ref()
        .and_then(|p| p.segmentation.as_ref())
        .map(|s| s.k);
    Ok(SegmentResult {
        episodes: t,
        min_len: settings.min_len,
        max_regimes: settings.max_regimes,
        segmentations,
        penalty,
        penalized,
        selected_k,
        diagnostics: SearchDiagnostics {
            intervals_evaluated: cache.intervals_evaluated(),
            dp_cells: dp.cells_evaluated(),
            penalized_searches: searches,
        },
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn setting(e: Error) -> (String, String) {
        match e {
            Error::Setting { name, value, .. } => (name, value),
            other => panic!("expected Error::Setting, got {other:?}"),
        }
    }

    #[test]
    fn bad_segment_settings_name_the_library_field_not_a_flag() {
        let s = SegmentSettings {
            max_regimes: 0,
            ..SegmentSettings::default()
        };
        let e = s.validate().unwrap_err();
        assert!(!e.to_string().contains("--"), "{e}");
        assert_eq!(setting(e), ("max_regimes".into(), "0".into()));
        let s = SegmentSettings {
            min_len: 0,
            ..SegmentSettings::default()
        };
        assert_eq!(
            setting(s.validate().unwrap_err()),
            ("min_len".into(), "0".into())
        );
        let s = SegmentSettings {
            penalty: PenaltyMode::Fixed(f64::NAN),
            ..SegmentSettings::default()
        };
        assert_eq!(setting(s.validate().unwrap_err()).0, "penalty");
        assert!(SegmentSettings::default().validate().is_ok());
        // A penalty that does not parse is a setting too.
        assert_eq!(
            setting("abc".parse::<PenaltyMode>().unwrap_err()),
            ("penalty".into(), "abc".into())
        );
        // The batch entry point checks first.
        let cost = crate::cost::l2::L2Cost::new(1).unwrap();
        let s = SegmentSettings {
            max_regimes: 0,
            ..SegmentSettings::default()
        };
        assert_eq!(
            setting(run_segment(&cost, &s).unwrap_err()).0,
            "max_regimes"
        );
    }
}
