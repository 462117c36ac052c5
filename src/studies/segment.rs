//! One segmentation of a history of demonstrations, from episodes to what each regime balances:
//! the code path of `regimewatch segment --cost behaviour` (its default, and `--resops`'s) and
//! of the fleet report ([`crate::studies::fleet`]), written once.
//!
//! 1. The behaviour cost C(u, v) = −log-likelihood of the actions of episodes u..=v under one
//!    linear-Gaussian policy ([`BehaviourCost`]), searched for k = 1..=K regimes; the penalty
//!    β per regime is calibrated by permutations of whole episodes
//!    ([`calibrated_segment`]: change-free data report a change with probability ≤ α) or
//!    given ([`SegmentSettings::penalty`]).
//! 2. Each change point's interval of plausible positions ([`change_intervals`]): the
//!    replicates resample the episodes' least-squares statistics within each regime, for every
//!    segmentation (prefix sums make them cheap).
//! 3. Each selected regime's Σ-GIRL weights ω ([`crate::fit::fit_episodes`] on its episodes)
//!    with episode-bootstrap percentile intervals ([`bootstrap_regimes`]).
//!
//! Every step is seeded and its parallel loops ([`crate::base::parallel::map`]) give the same numbers
//! for any thread count, so a fleet run with one thread per reservoir reproduces `segment`.

use crate::cost::behaviour::BehaviourCost;
use crate::cost::registry::{CostKind, EpisodeCostSettings, EpisodeSolution};
use crate::cost::IntervalCost;
use crate::data::{Dataset, Episode};
use crate::error::{Error, Result};
use crate::fit::uncertainty::{bootstrap_regimes, BootstrapSettings, WeightIntervals};
use crate::fit::IrlSettings;
use crate::search::{
    calibrated_segment, change_intervals, run_segment, Calibration, CalibrationSettings,
    ChangeIntervalSettings, ChangeIntervals, SegmentResult, SegmentSettings,
};

/// The change-point intervals of a segmentation result, as reports show them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ResultIntervals {
    /// The intervals of the optimal segmentation into k regimes at index k − 1 (`None`: not
    /// computed, or k infeasible).
    pub by_k: Vec<Option<ChangeIntervals>>,
    /// The intervals of the selected (penalized) segmentation.
    pub selected: Option<ChangeIntervals>,
    /// Which segmentations have intervals, e.g. "every segmentation" (JSON `computed_for`).
    pub computed_for: String,
    /// Why there are no intervals (shown in the text; the JSON fields are then absent).
    pub missing: Option<String>,
}

impl ResultIntervals {
    /// No intervals, for the reason given.
    pub fn none(why: impl Into<String>) -> Self {
        ResultIntervals {
            missing: Some(why.into()),
            ..Default::default()
        }
    }

    /// Any computed intervals (for the method, level and replicates they share).
    pub fn any(&self) -> Option<&ChangeIntervals> {
        self.selected
            .as_ref()
            .or_else(|| self.by_k.iter().flatten().next())
    }
}

/// Which segmentations of a result get change-point intervals.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntervalScope {
    /// Every feasible k and the selected segmentation (cheap costs).
    EveryK,
    /// The selected segmentation only (and the k whose change points are the same): the
    /// Σ-GIRL cost refits ~2·n intervals per replicate.
    Selected,
}

/// The search of the cost `make_cost` builds from the episodes: calibrated when
/// `calibration` is given, else with the penalty of `settings`.
pub fn search_data<E, C>(
    episodes: &[E],
    make_cost: impl Fn(Vec<E>) -> Result<C> + Sync,
    settings: &SegmentSettings,
    calibration: Option<&CalibrationSettings>,
) -> Result<(SegmentResult<C::Solution>, Option<Calibration>)>
where
    E: Clone + Sync,
    C: IntervalCost,
{
    Ok(match calibration {
        None => (run_segment(&make_cost(episodes.to_vec())?, settings)?, None),
        Some(c) => {
            let (result, calibration) = calibrated_segment(episodes, &make_cost, settings, c)?;
            (result, Some(calibration))
        }
    })
}

/// The change-point intervals of `result` (settings `None`: turned off). Segmentations with
/// the same change points share one computation.
pub fn result_intervals<E: Clone + Sync, C: IntervalCost, S>(
    episodes: &[E],
    make_cost: impl Fn(Vec<E>) -> Result<C> + Sync,
    result: &SegmentResult<S>,
    (settings, scope): (Option<&ChangeIntervalSettings>, IntervalScope),
) -> Result<ResultIntervals> {
    let Some(settings) = settings else {
        return Ok(ResultIntervals::none("turned off (--bootstrap 0)"));
    };
    let mut done: Vec<(Vec<usize>, ChangeIntervals)> = Vec::new();
    let mut of = |cps: &[usize]| -> Result<ChangeIntervals> {
        if let Some((_, ci)) = done.iter().find(|(c, _)| c == cps) {
            return Ok(ci.clone());
        }
        let ci = change_intervals(episodes, &make_cost, cps, result.min_len, settings)?;
        done.push((cps.to_vec(), ci.clone()));
        Ok(ci)
    };
    let selected = result
        .selected()
        .map(|s| of(&s.change_points))
        .transpose()?;
    let selected_cps = result.selected().map(|s| s.change_points.as_slice());
    let mut by_k = Vec::with_capacity(result.segmentations.len());
    for k in &result.segmentations {
        by_k.push(match &k.segmentation {
            Some(s)
                if scope == IntervalScope::EveryK
                    || Some(s.change_points.as_slice()) == selected_cps =>
            {
                Some(of(&s.change_points)?)
            }
            _ => None,
        });
    }
    Ok(ResultIntervals {
        by_k,
        selected,
        computed_for: match scope {
            IntervalScope::EveryK => "every segmentation".into(),
            IntervalScope::Selected => "the selected segmentation only (Σ-GIRL cost)".into(),
        },
        missing: None,
    })
}

/// The change-point intervals of a behaviour-cost result, for every segmentation: the
/// replicates resample the episodes' least-squares statistics (the same costs as resampling
/// the episodes, without a pass over their steps per replicate).
pub fn behaviour_intervals<S>(
    episodes: &[Episode],
    result: &SegmentResult<S>,
    settings: Option<&ChangeIntervalSettings>,
) -> Result<ResultIntervals> {
    let stats = episodes
        .iter()
        .enumerate()
        .map(|(t, e)| BehaviourCost::episode_stats(e, t))
        .collect::<Result<Vec<_>>>()?;
    result_intervals(
        &stats,
        BehaviourCost::with_episode_stats,
        result,
        (settings, IntervalScope::EveryK),
    )
}

/// What one selected regime balances.
#[derive(Clone, Debug, PartialEq)]
pub struct RegimeWeight {
    /// First and last episode (inclusive).
    pub span: (usize, usize),
    /// Σ-GIRL's ω on the regime's episodes, or why there is none.
    pub weights: std::result::Result<Vec<f64>, String>,
    /// Episode-bootstrap intervals of ω (`None`: turned off, some regime had no fit, or the
    /// bootstrap failed: `uncertainty_note`).
    pub uncertainty: Option<WeightIntervals>,
    /// Why there are no intervals although the bootstrap was asked for (e.g. most replicates
    /// failed to fit: ω is not stable under resampling of the regime's episodes).
    pub uncertainty_note: Option<String>,
}

/// Σ-GIRL on the episodes of each selected regime of `result` (the `fit` pipeline of `irl`),
/// with episode-bootstrap intervals when `bootstrap` is given and every regime has a fit.
pub fn regime_weights<S>(
    data: &Dataset,
    irl: &IrlSettings,
    bootstrap: Option<&BootstrapSettings>,
    result: &SegmentResult<S>,
) -> Result<Vec<RegimeWeight>> {
    let Some(s) = result.selected() else {
        return Ok(Vec::new());
    };
    let spans: Vec<(usize, usize)> = s.regimes.iter().map(|r| (r.start, r.end)).collect();
    let fits: Vec<std::result::Result<Vec<f64>, String>> = spans
        .iter()
        .map(|&(a, b)| {
            crate::fit::fit_episodes(
                &data.episodes[a..=b],
                data.gamma,
                &data.state_names,
                data.feature_names.clone(),
                irl,
            )
            .map_err(|e| e.to_string())
            .and_then(|f| {
                // A regime whose data do not identify ω shows why, never a vertex of noise.
                let d = &f.solution.diagnostics;
                if d.identified() {
                    Ok(f.solution.weights)
                } else {
                    Err(format!("not identified: {}", d.not_identified.join("; ")))
                }
            })
        })
        .collect();
    // A bootstrap that cannot fit most of its replicates is a finding about the regimes (ω is
    // not stable under resampling), not a failure of the segmentation: it is reported with
    // the weights instead of ending the run.
    // Intervals for the regimes with weights (a regime without is left out of the bootstrap).
    let shown: Vec<usize> = (0..spans.len()).filter(|&g| fits[g].is_ok()).collect();
    let mut intervals: Vec<Option<WeightIntervals>> = vec![None; spans.len()];
    let mut note = None;
    if let (Some(b), false) = (bootstrap, shown.is_empty()) {
        let sub: Vec<(usize, usize)> = shown.iter().map(|&g| spans[g]).collect();
        match bootstrap_regimes(&data.episodes, data.gamma, &sub, irl, b) {
            Ok(v) => {
                for (&g, u) in shown.iter().zip(v) {
                    intervals[g] = Some(u);
                }
            }
            Err(Error::Degenerate(why)) => note = Some(why),
            Err(e) => return Err(e),
        }
    }
    Ok(spans
        .into_iter()
        .zip(fits)
        .zip(intervals)
        .map(|((span, weights), uncertainty)| RegimeWeight {
            uncertainty_note: note.clone().filter(|_| weights.is_ok()),
            span,
            weights,
            uncertainty,
        })
        .collect())
}

/// How a history of demonstrations is segmented: under which registered cost, with which
/// penalty, intervals and regime weights.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentDataSettings {
    /// The interval cost searched, by its registry name ([`crate::cost::registry`]; default:
    /// the behaviour cost).
    pub cost: CostKind,
    /// K, the minimum length and (without `calibration`) the penalty.
    pub search: SegmentSettings,
    /// The calibrated penalty (`None`: the penalty of `search`).
    pub calibration: Option<CalibrationSettings>,
    /// The change-point intervals (`None`: none).
    pub intervals: Option<ChangeIntervalSettings>,
    /// The bootstrap of each regime's weights (`None`: no weight intervals).
    pub bootstrap: Option<BootstrapSettings>,
    /// Each Σ-GIRL interval's (and regime's) IRL pipeline.
    pub irl: IrlSettings,
    /// Whether the selected regimes of a cost whose solutions carry no reward weights (the
    /// behaviour cost) get Σ-GIRL's ω fitted on their episodes ([`regime_weights`]); a cost
    /// whose solutions carry ω (Σ-GIRL's) shows those.
    pub regime_weights: bool,
}

/// The settings of the behaviour-cost segmentation, under their former name (kept for one
/// release).
pub type BehaviourSegmentSettings = SegmentDataSettings;

impl Default for SegmentDataSettings {
    /// The behaviour cost under the default search (no calibration, intervals or bootstrap),
    /// with regime weights.
    fn default() -> Self {
        SegmentDataSettings {
            cost: CostKind::Behaviour,
            search: SegmentSettings::default(),
            calibration: None,
            intervals: None,
            bootstrap: None,
            irl: IrlSettings::default(),
            regime_weights: true,
        }
    }
}

impl SegmentDataSettings {
    /// Checks every setting is in range: [`crate::Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        self.search.validate()?;
        if let Some(c) = &self.calibration {
            c.validate()?;
        }
        if let Some(i) = &self.intervals {
            i.validate()?;
        }
        self.irl.validate()?;
        self.cost_settings(0.99).validate()
    }

    /// The interval cost's settings on data of discount `gamma`. Under calibration the
    /// permutations already run on every core, so each cost table computes its columns on one
    /// thread.
    pub fn cost_settings(&self, gamma: f64) -> EpisodeCostSettings {
        let threads = usize::from(self.calibration.is_some());
        EpisodeCostSettings::new(self.cost, gamma, self.irl.clone(), threads)
    }

    /// The same settings with every parallel loop on `threads` workers (no value changes).
    pub fn with_threads(mut self, threads: usize) -> Self {
        if let Some(c) = &mut self.calibration {
            c.threads = threads;
        }
        if let Some(i) = &mut self.intervals {
            i.threads = threads;
        }
        if let Some(b) = &mut self.bootstrap {
            b.threads = threads;
        }
        self
    }
}

/// A segmentation of demonstrations and what each selected regime balances.
#[derive(Clone, Debug)]
pub struct DataSegment {
    /// The cost searched.
    pub cost: CostKind,
    pub result: SegmentResult<EpisodeSolution>,
    /// The calibration, when the penalty was calibrated.
    pub calibration: Option<Calibration>,
    pub intervals: ResultIntervals,
    /// One per regime of the selected segmentation, when the cost's solutions carry no weights
    /// and [`SegmentDataSettings::regime_weights`] asks for them; else empty.
    pub weights: Vec<RegimeWeight>,
}

/// The behaviour segmentation, under its former name (kept for one release).
pub type BehaviourSegment = DataSegment;

/// Segments `data` under the registered cost of `settings` (module docs, steps 1–3): the
/// search, calibrated or not; the change-point intervals (for every segmentation under a cost
/// of prefix sums, the behaviour cost's; for the selected one under the Σ-GIRL cost, whose
/// replicates refit ~2·n intervals each); and each selected regime's Σ-GIRL weights when the
/// cost fits none.
pub fn segment_data(data: &Dataset, settings: &SegmentDataSettings) -> Result<DataSegment> {
    let cost = settings.cost_settings(data.gamma);
    cost.validate()?;
    let make = |e: Vec<Episode>| cost.build(e);
    let (result, calibration) = search_data(
        &data.episodes,
        make,
        &settings.search,
        settings.calibration.as_ref(),
    )?;
    let intervals = match settings.cost {
        // the behaviour cost's replicates resample the episodes' statistics (same values)
        CostKind::Behaviour => {
            behaviour_intervals(&data.episodes, &result, settings.intervals.as_ref())?
        }
        _ => result_intervals(
            &data.episodes,
            make,
            &result,
            (settings.intervals.as_ref(), IntervalScope::Selected),
        )?,
    };
    let weights = if settings.regime_weights && !settings.cost.entry().weights {
        regime_weights(data, &settings.irl, settings.bootstrap.as_ref(), &result)?
    } else {
        Vec::new()
    };
    Ok(DataSegment {
        cost: settings.cost,
        result,
        calibration,
        intervals,
        weights,
    })
}

/// Both questions on one history (`segment --cost both`): did the behaviour change (the
/// behaviour cost), did the priorities (the Σ-GIRL cost)? Each under its own calibrated
/// penalty (`settings.calibration` is required), with its change-point intervals and without
/// regime weights; the verdict says what the two tests found together.
pub fn segment_both(
    data: &Dataset,
    settings: &SegmentDataSettings,
) -> Result<(DataSegment, DataSegment)> {
    if settings.calibration.is_none() {
        return Err(Error::setting(
            "penalty",
            "not calibrated",
            "calibrated (the two answers are two calibrated tests)",
        ));
    }
    let with = |cost| SegmentDataSettings {
        cost,
        regime_weights: false,
        ..settings.clone()
    };
    Ok((
        segment_data(data, &with(CostKind::Behaviour))?,
        segment_data(data, &with(CostKind::Paper))?,
    ))
}
