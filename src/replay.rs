//! Replay of a Lake Como history, year by year, through the incremental NS-Σ-GIRL engine.
//!
//! This is the product's main job in one function: a daily table (simulated or the real one)
//! goes through the paper's pipeline ([`crate::como::pipeline`]: one episode per year), and the
//! years are pushed one at a time into an [`Engine`] over the Σ-GIRL interval cost
//! ([`SigmaGirlCost`]), exactly as a monitor would receive them. After each push we record
//!
//! - the year's **status**: the regime the watched segmentation (the penalized optimum,
//!   β automatic by default) puts the new year in, the year that regime started, and its reward
//!   weights ω (deficit, flood, drought);
//! - the **regime-shift event** of the push, if the watched change points moved
//!   ([`crate::search::events`]).
//!
//! At the end the engine's result covers the whole history: the optimal segmentation for every
//! k = 1..=K, the selected k and each regime's weights. Because the engine's updates are the
//! batch search's own column updates, that result is bit for bit the one
//! [`crate::search::run_segment`] gives on the same table (tested in `tests/replay.rs`).
//!
//! Defaults (the paper's): γ = 0.9999, raw features, Ledoit–Wolf covariance, optimal baseline,
//! σ = 1 for the BC policy, K = 10, regimes of at least 2 years, automatic penalty.

use serde::{Deserialize, Serialize};

use crate::como::{build_dataset, ComoDataset, DailyTable, PipelineSettings};
use crate::cost::sigma_girl::{IntervalSolution, SigmaGirlCost, SigmaGirlCostSettings};
use crate::error::{Error, Result};
use crate::girl::CovarianceKind;
use crate::search::events::watched;
use crate::search::{Engine, EngineSettings, RegimeShift, SegmentResult, SegmentSettings, Watch};

/// Everything a replay is configured by.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplaySettings {
    /// Daily table → episodes (γ, feature scaling).
    pub pipeline: PipelineSettings,
    /// Covariance estimate of the per-episode Jacobians in each interval's Σ-GIRL.
    pub covariance: CovarianceKind,
    /// K, the minimum regime length and the penalty.
    pub segment: SegmentSettings,
    /// Worker threads per cost column (0 = all cores). Changes no value.
    #[serde(default)]
    pub threads: usize,
}

impl Default for ReplaySettings {
    fn default() -> Self {
        ReplaySettings {
            pipeline: PipelineSettings::default(),
            covariance: CovarianceKind::LedoitWolf,
            segment: SegmentSettings::default(),
            threads: 0,
        }
    }
}

impl ReplaySettings {
    /// The Σ-GIRL interval cost settings for a dataset of discount `gamma`.
    pub fn cost_settings(&self, gamma: f64) -> SigmaGirlCostSettings {
        let mut s = SigmaGirlCostSettings::new(gamma);
        s.covariance = self.covariance;
        s.threads = self.threads;
        s
    }
}

/// The regime a year belongs to in the watched segmentation after its push.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurrentRegime {
    /// Number of regimes of the watched segmentation (the current one is the last).
    pub regimes: usize,
    /// First episode and year of the regime.
    pub since_episode: usize,
    pub since_year: i32,
    /// ω of the regime (deficit, flood, drought); `None` if the cost fitted none.
    pub weights: Option<Vec<f64>>,
    /// C(since, this year).
    pub cost: f64,
}

/// What the monitor knew right after a year was pushed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct YearStatus {
    /// Episode index (0-based) and calendar year.
    pub episode: usize,
    pub year: i32,
    /// `None` while no segmentation is allowed yet (fewer years than the minimum regime length).
    pub regime: Option<CurrentRegime>,
    /// The penalty β in force after this push (automatic β moves as years arrive).
    pub penalty: Option<f64>,
    /// Whether this push raised a regime-shift event (it is in [`ReplayResult::events`]).
    pub event: bool,
}

/// The outcome of a replay.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ReplayResult {
    /// Where the table came from (file name or "embedded fixture").
    pub source: String,
    pub settings: ReplaySettings,
    /// Calendar year of each episode.
    pub years: Vec<i32>,
    /// Reward feature names (deficit, flood, drought).
    pub feature_names: Vec<String>,
    /// One status per year, in order.
    pub statuses: Vec<YearStatus>,
    /// Every regime-shift event, in the order they happened.
    pub events: Vec<RegimeShift>,
    /// The engine's result on the whole history (= the batch search's).
    pub result: SegmentResult<IntervalSolution>,
}

impl ReplayResult {
    /// First calendar year.
    pub fn start_year(&self) -> i32 {
        self.years.first().copied().unwrap_or_default()
    }

    /// The calendar year of episode `i`.
    pub fn year(&self, i: usize) -> i32 {
        self.years[i]
    }
}

/// Runs the pipeline on `table` (`what` names it in errors) and replays it.
pub fn replay(table: &DailyTable, what: &str, settings: &ReplaySettings) -> Result<ReplayResult> {
    replay_with(table, what, settings, |_, _| {})
}

/// [`replay`] calling `on_year(status, event)` after every push, as it happens.
pub fn replay_with(
    table: &DailyTable,
    what: &str,
    settings: &ReplaySettings,
    on_year: impl FnMut(&YearStatus, Option<&RegimeShift>),
) -> Result<ReplayResult> {
    let data = build_dataset(table, what, settings.pipeline)?;
    replay_dataset(&data, what, settings, on_year)
}

/// Replays an already built Como dataset (one episode per year).
pub fn replay_dataset(
    data: &ComoDataset,
    what: &str,
    settings: &ReplaySettings,
    mut on_year: impl FnMut(&YearStatus, Option<&RegimeShift>),
) -> Result<ReplayResult> {
    let episodes = &data.dataset.episodes;
    if episodes.len() != data.years.len() {
        return Err(Error::Invalid(format!(
            "{what}: {} episodes but {} years",
            episodes.len(),
            data.years.len()
        )));
    }
    let cost = SigmaGirlCost::new(settings.cost_settings(data.dataset.gamma));
    let engine_settings = EngineSettings {
        segment: settings.segment.clone(),
        watch: Watch::Penalized,
    };
    let mut engine = Engine::new(cost, engine_settings)?;
    engine.reserve(episodes.len());
    let mut statuses = Vec::with_capacity(episodes.len());
    let mut last = None;
    for (i, (episode, &year)) in episodes.iter().zip(&data.years).enumerate() {
        let outcome = engine.push(episode.clone(), year.to_string())?;
        let regime = watched(&outcome.result, Watch::Penalized).and_then(|(s, _)| {
            let r = s.regimes.last()?;
            Some(CurrentRegime {
                regimes: s.regimes.len(),
                since_episode: r.start,
                since_year: data.years[r.start],
                weights: (!r.solution.weights.is_empty()).then(|| r.solution.weights.clone()),
                cost: r.cost,
            })
        });
        let status = YearStatus {
            episode: i,
            year,
            regime,
            penalty: outcome.result.penalty.as_ref().map(|p| p.penalty),
            event: outcome.event.is_some(),
        };
        on_year(&status, outcome.event.as_ref());
        statuses.push(status);
        last = Some(outcome.result);
    }
    let result =
        last.ok_or_else(|| Error::Invalid(format!("{what}: the table has no years to replay")))?;
    Ok(ReplayResult {
        source: what.to_string(),
        settings: settings.clone(),
        years: data.years.clone(),
        feature_names: data.dataset.feature_names.clone(),
        statuses,
        events: engine.events().to_vec(),
        result,
    })
}
