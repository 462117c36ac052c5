//! Replay of a Lake Como history, year by year, through the incremental NS-Σ-GIRL engine.
//!
//! This is the product's main job in one function: a daily table (simulated or the real one)
//! goes through the paper's pipeline ([`crate::como::pipeline`]: one episode per year), and the
//! years are pushed one at a time into a [`watcher::Watcher`] over the Σ-GIRL interval cost
//! ([`crate::cost::sigma_girl::SigmaGirlCost`]) — the same watcher, with the same settings type,
//! as the monitor's — exactly as a monitor would receive them. After each push we record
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
//! With `settings.bootstrap`, the selected segmentation also gets an interval of plausible
//! years for each change point ([`crate::search::change_interval`], the Σ-GIRL cost), from
//! at most [`CHANGE_INTERVAL_REPLICATES`] replicates: each replicate refits ~2·n Σ-GIRL
//! intervals, and 200 of them would take the replay from ~4 s to ~25 s on two cores
//! (docs/detection.md, "Change-point intervals").
//!
//! Defaults (the paper's): γ = 0.9999, raw features, Ledoit–Wolf covariance, optimal baseline,
//! σ = 1 for the BC policy, K = 10, regimes of at least 2 years, automatic penalty.

use serde::{Deserialize, Serialize};

use crate::como::{build_dataset, ComoDataset, DailyTable, PipelineSettings};
use crate::cost::registry::{EpisodeCost, EpisodeSolution};
use crate::cost::{IntervalCost, RegimeSolution};
use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::uncertainty::{bootstrap_regimes, BootstrapSettings, WeightIntervals};
use crate::search::{
    change_intervals, Alarm, ChangeIntervalSettings, ChangeIntervals, ChangeTest, ConfirmSettings,
    ConfirmStatus, RegimeShift, SegmentResult, Watch,
};
use crate::watch::watcher::{self, Status, WatcherSettings};

/// The most bootstrap replicates the change-point intervals of a replay use (the weight
/// intervals use all of `bootstrap.replicates`): the Σ-GIRL change intervals cost about
/// 0.1 s of two cores per replicate on the 65-year fixture.
pub const CHANGE_INTERVAL_REPLICATES: usize = 50;

/// Everything a replay is configured by.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplaySettings {
    /// Daily table → episodes (γ, feature scaling).
    pub pipeline: PipelineSettings,
    /// The watcher: K, minimum regime length, penalty, and each interval's IRL pipeline
    /// (the monitor's settings type, so replay and monitor agree). Replay always watches the
    /// penalized optimum.
    pub watcher: WatcherSettings,
    /// Weight intervals of the selected segmentation's regimes (episode bootstrap within each
    /// regime); `None`: no intervals.
    #[serde(default)]
    pub bootstrap: Option<BootstrapSettings>,
    /// Confirmed alarms ([`crate::search::confirm`]: the calibrated permutation test after
    /// every year, on the behaviour cost, and the settle rule); K and the minimum regime length
    /// are the watcher's. `None`: no confirmation (every change of the watched answer is a
    /// provisional event, today's `--penalty knee`).
    #[serde(default)]
    pub confirm: Option<ConfirmSettings>,
}

impl Default for ReplaySettings {
    /// The paper's pipeline and search, with 90% weight intervals from 200 replicates.
    fn default() -> Self {
        ReplaySettings {
            pipeline: PipelineSettings::default(),
            watcher: WatcherSettings::default(),
            bootstrap: Some(BootstrapSettings::default()),
            confirm: Some(ConfirmSettings::default()),
        }
    }
}

impl ReplaySettings {
    /// Checks the pipeline, the watcher and the bootstrap settings.
    pub fn validate(&self) -> Result<()> {
        self.pipeline.validate()?;
        self.watcher.validate()?;
        self.bootstrap
            .as_ref()
            .map_or(Ok(()), BootstrapSettings::validate)?;
        self.confirm
            .as_ref()
            .map_or(Ok(()), |c| self.watcher.confirm_settings(c).validate())
    }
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
    /// One status per year, in order (labels are the years).
    pub statuses: Vec<Status>,
    /// Every regime-shift event, in the order they happened.
    pub events: Vec<RegimeShift>,
    /// The engine's result on the whole history (= the batch search's).
    pub result: SegmentResult<EpisodeSolution>,
    /// Weight intervals of each regime of the answer — the confirmed regimes with
    /// confirmation, the selected (penalized) segmentation without — in order (empty without
    /// `settings.bootstrap`).
    pub regime_intervals: Vec<WeightIntervals>,
    /// [lo, hi] (0-based episodes, inclusive) of each change point of the answer (the confirmed
    /// changes with confirmation, the selected segmentation's without), in order (empty without `settings.bootstrap`).
    pub change_points_ci: Vec<[usize; 2]>,
    /// How `change_points_ci` was obtained (`None` without `settings.bootstrap`).
    pub change_intervals: Option<ChangeIntervals>,
    /// With confirmation: the confirmed alarms, in order.
    #[serde(default)]
    pub alarms: Vec<Alarm>,
    /// With confirmation: the calibrated test of every year (`None` before 2·min_len years).
    #[serde(default)]
    pub tests: Vec<Option<ChangeTest>>,
    /// With confirmation: the confirmed regimes standing at the end, with their Σ-GIRL fits.
    #[serde(default)]
    pub confirmed: Option<ConfirmedRegimes>,
}

/// The answer of a replay with confirmation: the regimes between the confirmed changes
/// standing at the end, each with the Σ-GIRL weights of its years.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ConfirmedRegimes {
    /// First episode of regimes 2..k.
    pub change_points: Vec<usize>,
    /// `(start, end)` of each regime (inclusive) and its Σ-GIRL fit (`None` when the interval
    /// is not allowed).
    pub regimes: Vec<(usize, usize)>,
    /// Each regime's weights; `None` when the interval is not allowed or its years do not
    /// identify ω (`not_identified` says why).
    pub weights: Vec<Option<Vec<f64>>>,
    pub costs: Vec<f64>,
    /// Why each regime's years do not identify ω (empty: they do).
    #[serde(default)]
    pub not_identified: Vec<Vec<String>>,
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

/// [`replay`] calling `on_year(update, confirmation)` after every push, as it happens
/// (`confirmation` is `None` without `settings.confirm`).
pub fn replay_with(
    table: &DailyTable,
    what: &str,
    settings: &ReplaySettings,
    on_year: impl FnMut(&watcher::Update, Option<&ConfirmStatus>),
) -> Result<ReplayResult> {
    let data = build_dataset(table, what, settings.pipeline)?;
    replay_dataset(&data, what, settings, on_year)
}

/// Replays an already built Como dataset (one episode per year) through a [`watcher::Watcher`].
pub fn replay_dataset(
    data: &ComoDataset,
    what: &str,
    settings: &ReplaySettings,
    on_year: impl FnMut(&watcher::Update, Option<&ConfirmStatus>),
) -> Result<ReplayResult> {
    replay_years(&data.dataset, &data.years, what, settings, on_year)
}

/// Replays any dataset of one episode per year (`years[i]` labels episode i: calendar years
/// for Lake Como, water years for a ResOpsUS reservoir) through a [`watcher::Watcher`].
/// `settings.pipeline` is only recorded (the dataset is already built).
pub fn replay_years(
    dataset: &Dataset,
    years: &[i32],
    what: &str,
    settings: &ReplaySettings,
    mut on_year: impl FnMut(&watcher::Update, Option<&ConfirmStatus>),
) -> Result<ReplayResult> {
    settings.validate()?;
    let episodes = &dataset.episodes;
    if episodes.len() != years.len() {
        return Err(Error::Invalid(format!(
            "{what}: {} episodes but {} years",
            episodes.len(),
            years.len()
        )));
    }
    let mut ws = settings.watcher.clone();
    ws.engine.watch = Watch::Penalized;
    let mut w = watcher::build(&ws, dataset.gamma)?;
    w.reserve(episodes.len());
    let mut confirmer = match &settings.confirm {
        Some(c) => Some(ws.confirmer(c, dataset.gamma)?),
        None => None,
    };
    let mut statuses = Vec::with_capacity(episodes.len());
    let mut tests = Vec::new();
    for (e, year) in episodes.iter().zip(years) {
        let label = year.to_string();
        let u = w.push(e.clone(), label.clone())?;
        let c = match &mut confirmer {
            Some(c) => Some(c.push(e.clone(), label)?),
            None => None,
        };
        on_year(&u, c.as_ref());
        statuses.push(u.status);
        if let Some(c) = c {
            tests.push(c.test);
        }
    }
    let result = w
        .result()
        .cloned()
        .ok_or_else(|| Error::Invalid(format!("{what}: the table has no years to replay")))?;
    let confirmed = match &confirmer {
        Some(c) => Some(confirmed_regimes(
            w.engine().cost(),
            c.confirmed().iter().map(|c| c.position).collect(),
        )?),
        None => None,
    };
    let answer = match &confirmed {
        Some(c) => Some(c.regimes.clone()),
        None => selected_regimes(&result),
    };
    let regime_intervals = match (&settings.bootstrap, answer) {
        (Some(b), Some(regimes)) => {
            bootstrap_regimes(episodes, dataset.gamma, &regimes, &ws.irl, b)?
        }
        _ => Vec::new(),
    };
    // Change-year intervals of the answer: the confirmed changes (found by the confirmer's cost,
    // the behaviour cost by default, so resampled with it: all B replicates, milliseconds), or
    // the selected segmentation's under the watched cost (at most CHANGE_INTERVAL_REPLICATES
    // replicates).
    let change = match (&settings.bootstrap, &confirmed, result.selected()) {
        (Some(b), Some(c), _) => {
            let ci = ChangeIntervalSettings {
                confidence: b.confidence,
                replicates: b.replicates,
                seed: b.seed,
                threads: b.threads,
            };
            let confirm_cost = ws.confirm_cost_settings(dataset.gamma);
            Some(change_intervals(
                episodes,
                |eps| confirm_cost.build(eps),
                &c.change_points,
                result.min_len,
                &ci,
            )?)
        }
        (Some(b), None, Some(s)) => {
            // The watcher's own interval cost (its threads are unused: the replicates call
            // `fit` directly, in parallel).
            let cost_settings = ws.cost_settings(dataset.gamma);
            let ci = ChangeIntervalSettings {
                confidence: b.confidence,
                replicates: b.replicates.min(CHANGE_INTERVAL_REPLICATES),
                seed: b.seed,
                threads: b.threads,
            };
            Some(change_intervals(
                episodes,
                |eps| cost_settings.build(eps),
                &s.change_points,
                result.min_len,
                &ci,
            )?)
        }
        _ => None,
    };
    Ok(ReplayResult {
        source: what.to_string(),
        settings: ReplaySettings {
            pipeline: settings.pipeline,
            watcher: ws,
            bootstrap: settings.bootstrap.clone(),
            confirm: settings
                .confirm
                .as_ref()
                .map(|c| settings.watcher.confirm_settings(c)),
        },
        years: years.to_vec(),
        feature_names: dataset.feature_names.clone(),
        statuses,
        events: w.events().to_vec(),
        result,
        regime_intervals,
        change_points_ci: change
            .as_ref()
            .map_or_else(Vec::new, |c| c.intervals.clone()),
        change_intervals: change,
        alarms: confirmer
            .as_ref()
            .map_or(Vec::new(), |c| c.alarms().to_vec()),
        tests,
        confirmed,
    })
}

/// The regimes between `change_points` and their fits from the watcher's cost.
fn confirmed_regimes(cost: &EpisodeCost, change_points: Vec<usize>) -> Result<ConfirmedRegimes> {
    let regimes = crate::search::regime_spans(&change_points, cost.episodes());
    let fits = regimes
        .iter()
        .map(|&(a, b)| cost.fit(a, b))
        .collect::<Result<Vec<_>>>()?;
    Ok(ConfirmedRegimes {
        change_points,
        regimes,
        weights: fits
            .iter()
            .map(|f| f.solution.shown_weights().map(<[f64]>::to_vec))
            .collect(),
        costs: fits.iter().map(|f| f.cost).collect(),
        not_identified: fits
            .iter()
            .map(|f| f.solution.not_identified().to_vec())
            .collect(),
    })
}

/// `(start, end)` of every regime of the selected (penalized) segmentation.
fn selected_regimes(result: &SegmentResult<EpisodeSolution>) -> Option<Vec<(usize, usize)>> {
    let s = result.selected()?;
    Some(s.regimes.iter().map(|r| (r.start, r.end)).collect())
}
