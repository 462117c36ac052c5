//! The watcher: one incremental NS-Σ-GIRL engine over a stream of labelled episodes, with the
//! current regime and the regime-shift events — the state every front end shows.
//!
//! ```text
//! (episode, label) ─push→ Engine (cost cache, k-DP, penalized search) ─→ SegmentResult
//!                                                                     ├→ Status (current regime)
//!                                                                     └→ RegimeShift (if the watched change points moved)
//! ```
//!
//! A [`Watcher`] does not care where episodes come from: `regimewatch replay` feeds it the years
//! of a daily table (`replay`, feature `como`), the monitor's sink feeds it the episodes the transport
//! reassembles (`engine_sink`, feature `transport`), and any other source (another file format, a web
//! front end's test harness) pushes `(episode, label)` pairs the same way, one at a time with
//! [`Watcher::push`] or from any iterator with [`Watcher::watch`]. Labels are free text (a year,
//! a water year "1987/88", an episode id); positions are the 0-based order of the pushes.
//!
//! The result after every push is bit for bit the batch search's on the same prefix
//! ([`crate::search::run_segment`]); the status and the events are derived from it, so two
//! watchers fed the same episodes with the same settings agree exactly (replay = monitor).
//! Human text for all of it lives in [`crate::report::watch`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::cost::registry::{CostKind, EpisodeCost, EpisodeCostSettings};
use crate::cost::{IncrementalCost, RegimeSolution};
use crate::error::Result;
use crate::fit::IrlSettings;
use crate::search::events::watched;
use crate::search::{Engine, EngineSettings, RegimeShift, SegmentResult, Segmentation};

/// Everything a watcher is configured by, besides the discount γ of its data: the search (K,
/// minimum regime length, penalty, watched segmentation), the interval cost it watches and the
/// one its confirmer tests (by name, [`crate::cost::registry`]), the IRL pipeline of every
/// Σ-GIRL interval, and the worker threads. `replay` and the monitor share this type, so the
/// same settings give them the same answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WatcherSettings {
    /// K, the minimum regime length, the penalty, and the watched segmentation.
    pub engine: EngineSettings,
    /// BC, baseline, filter, covariance and solver of each interval's Σ-GIRL.
    pub irl: IrlSettings,
    /// Worker threads per cost column (0 = all cores). Changes no value.
    #[serde(default)]
    pub threads: usize,
    /// The interval cost the watcher searches (default: the paper's Σ-GIRL cost). Left out of
    /// the JSON when it is the default, so records and snapshots written before costs were
    /// chosen by name read the same.
    #[serde(default, skip_serializing_if = "CostKind::is_paper")]
    pub cost: CostKind,
    /// The interval cost the confirmer's permutation test runs on (default: the behaviour
    /// cost); left out of the JSON when it is the default.
    #[serde(
        default = "CostKind::behaviour",
        skip_serializing_if = "CostKind::is_behaviour"
    )]
    pub confirm_cost: CostKind,
}

impl Default for WatcherSettings {
    /// The paper's: K = 10, regimes of ≥ 2 episodes, automatic β, the penalized optimum watched,
    /// Σ-GIRL under Ledoit–Wolf with the optimal baseline and σ = 1.
    fn default() -> Self {
        WatcherSettings {
            engine: EngineSettings::default(),
            irl: IrlSettings::default(),
            threads: 0,
            cost: CostKind::Paper,
            confirm_cost: CostKind::Behaviour,
        }
    }
}

impl WatcherSettings {
    /// The watched interval cost's settings for data of discount `gamma`.
    pub fn cost_settings(&self, gamma: f64) -> EpisodeCostSettings {
        EpisodeCostSettings::new(self.cost, gamma, self.irl.clone(), self.threads)
    }

    /// The confirmer's interval cost's settings for data of discount `gamma`.
    pub fn confirm_cost_settings(&self, gamma: f64) -> EpisodeCostSettings {
        EpisodeCostSettings::new(self.confirm_cost, gamma, self.irl.clone(), self.threads)
    }

    /// Checks the search, the two costs and the pipeline settings.
    pub fn validate(&self) -> Result<()> {
        self.engine.validate()?;
        self.cost_settings(0.99).validate()?;
        self.confirm_cost_settings(0.99).validate()
    }

    /// The confirmer beside a watcher of these settings on data of discount `gamma`, with the
    /// confirmation settings `c` (K and the minimum length are the watcher's).
    pub fn confirmer(
        &self,
        c: &crate::search::ConfirmSettings,
        gamma: f64,
    ) -> Result<crate::search::Confirmer<EpisodeCost>> {
        crate::search::Confirmer::new(
            self.confirm_cost_settings(gamma).empty()?,
            self.confirm_settings(c),
        )
    }

    /// The confirmation settings `c` with this watcher's K and minimum regime length, so the
    /// confirmer beside the watcher (`replay`, the monitor's sink) searches the same k-range.
    pub fn confirm_settings(
        &self,
        c: &crate::search::ConfirmSettings,
    ) -> crate::search::ConfirmSettings {
        crate::search::ConfirmSettings {
            max_regimes: self.engine.segment.max_regimes,
            min_len: self.engine.segment.min_len,
            ..c.clone()
        }
    }

    /// Whether `other` gives the same results (every setting but `threads` equal).
    pub fn same_results_as(&self, other: &WatcherSettings) -> bool {
        self.engine == other.engine
            && self.irl == other.irl
            && self.cost == other.cost
            && self.confirm_cost == other.confirm_cost
    }
}

/// The regime the watched segmentation puts the newest episode in (always its last regime).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct CurrentRegime {
    /// Number of regimes of the watched segmentation; the current one is regime `regimes`.
    pub regimes: usize,
    /// First episode (position) of the current regime, and its label.
    pub since_episode: usize,
    pub since_label: String,
    /// ω of the current regime; `None` if the cost fitted none, or if its episodes do not
    /// identify ω (`not_identified` says why: a vertex of noise is not a finding).
    pub weights: Option<Vec<f64>>,
    /// Why the current regime's episodes do not identify ω (empty: they do, or the cost has no
    /// such test).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub not_identified: Vec<String>,
    /// C(since, newest episode).
    pub cost: f64,
    /// The watched change points (positions).
    pub change_points: Vec<usize>,
}

/// What the watcher knows right after a push.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Status {
    /// Position (0-based) and label of the newest episode.
    pub episode: usize,
    pub label: String,
    /// `None` while no segmentation is allowed yet (fewer episodes than the minimum regime
    /// length).
    pub regime: Option<CurrentRegime>,
    /// The penalty β in force (automatic β moves as episodes arrive); `None` when watching a
    /// fixed number of regimes.
    pub penalty: Option<f64>,
    /// Whether this push raised a regime-shift event.
    pub event: bool,
}

/// The outcome of one push: the status, and the event if the watched change points moved.
#[derive(Clone, Debug, PartialEq)]
#[non_exhaustive]
pub struct Update {
    pub status: Status,
    pub event: Option<RegimeShift>,
    /// The loss curve after this push: the optimal total cost for k = 1..=K regimes (`None`
    /// where no segmentation into k regimes exists yet).
    pub loss: Vec<Option<f64>>,
}

/// An incremental change-point engine with its episode labels, current regime and events:
/// generic over the interval cost; [`build`] makes the watcher of a registered cost.
#[derive(Clone, Debug)]
pub struct Watcher<C: IncrementalCost> {
    engine: Engine<C>,
    /// The result after the last push (`None` before the first).
    result: Option<SegmentResult<C::Solution>>,
    status: Option<Status>,
}

/// The label of position `i` (the position itself when no label is known): how every status,
/// record and report names an episode.
pub fn label(labels: &[String], i: usize) -> String {
    labels.get(i).cloned().unwrap_or_else(|| i.to_string())
}

/// The loss curve of a result: the optimal total cost for k = 1..=K regimes (`None` where no
/// segmentation into k regimes exists).
pub fn loss_curve<S>(result: &SegmentResult<S>) -> Vec<Option<f64>> {
    result
        .segmentations
        .iter()
        .map(|k| k.segmentation.as_ref().map(|s| s.total_cost))
        .collect()
}

/// The watcher of `settings` (its registered cost, [`WatcherSettings::cost`]) on data with
/// discount `gamma` (the cost and the engine check their settings).
pub fn build(settings: &WatcherSettings, gamma: f64) -> Result<Watcher<EpisodeCost>> {
    Watcher::new(
        settings.cost_settings(gamma).empty()?,
        settings.engine.clone(),
    )
}

impl<C: IncrementalCost> Watcher<C>
where
    C::Solution: RegimeSolution,
{
    /// A watcher over an empty cost model.
    pub fn new(cost: C, settings: EngineSettings) -> Result<Self> {
        Ok(Watcher {
            engine: Engine::new(cost, settings)?,
            result: None,
            status: None,
        })
    }

    /// Adds one episode with its label: the engine's update, then the new status and event.
    pub fn push(&mut self, episode: C::Episode, label: impl Into<String>) -> Result<Update> {
        let outcome = self.engine.push(episode, label)?;
        let status = self.status_of(&outcome.result, outcome.event.is_some());
        let loss = loss_curve(&outcome.result);
        self.result = Some(outcome.result);
        self.status = Some(status.clone());
        Ok(Update {
            status,
            event: outcome.event,
            loss,
        })
    }

    /// Pushes every `(episode, label)` of `source` in order, calling `on_update` after each.
    pub fn watch<I>(&mut self, source: I, mut on_update: impl FnMut(&Update)) -> Result<()>
    where
        I: IntoIterator<Item = (C::Episode, String)>,
    {
        for (episode, label) in source {
            on_update(&self.push(episode, label)?);
        }
        Ok(())
    }

    fn status_of(&self, result: &SegmentResult<C::Solution>, event: bool) -> Status {
        let t = self.engine.episodes();
        let labels = self.engine.labels();
        let label = |i: usize| label(labels, i);
        let regime = watched(result, self.engine.settings().watch).and_then(|(s, _)| {
            let r = s.regimes.last()?;
            Some(CurrentRegime {
                regimes: s.regimes.len(),
                since_episode: r.start,
                since_label: label(r.start),
                weights: r.solution.shown_weights().map(<[f64]>::to_vec),
                not_identified: r.solution.not_identified().to_vec(),
                cost: r.cost,
                change_points: s.change_points.clone(),
            })
        });
        let penalty = match self.engine.settings().watch {
            crate::search::Watch::Penalized => result.penalty.as_ref().map(|p| p.penalty),
            crate::search::Watch::Regimes(_) => None,
        };
        Status {
            episode: t.saturating_sub(1),
            label: label(t.saturating_sub(1)),
            regime,
            penalty,
            event,
        }
    }

    /// The status after the last push (`None` before the first).
    pub fn status(&self) -> Option<&Status> {
        self.status.as_ref()
    }

    /// The result on the episodes pushed so far (`None` before the first).
    pub fn result(&self) -> Option<&SegmentResult<C::Solution>> {
        self.result.as_ref()
    }

    /// The watched segmentation of the last result and its β per regime (0 for a fixed k).
    pub fn watched(&self) -> Option<(&Segmentation<C::Solution>, f64)> {
        watched(self.result.as_ref()?, self.engine.settings().watch)
    }

    /// Every regime-shift event so far, in order.
    pub fn events(&self) -> &[RegimeShift] {
        self.engine.events()
    }

    /// The label of every episode pushed, in order.
    pub fn labels(&self) -> &[String] {
        self.engine.labels()
    }

    /// Number of episodes pushed.
    pub fn episodes(&self) -> usize {
        self.engine.episodes()
    }

    /// The engine (its settings, memory, cost model).
    pub fn engine(&self) -> &Engine<C> {
        &self.engine
    }

    /// Reserves room for `episodes` more episodes.
    pub fn reserve(&mut self, episodes: usize) {
        self.engine.reserve(episodes);
    }

    /// The engine's versioned snapshot ([`Engine::snapshot`]); status and result are derived
    /// from it on restore.
    pub fn snapshot(&self) -> Result<String> {
        self.engine.snapshot()
    }

    /// A watcher from a snapshot written by [`Watcher::snapshot`]; `name` names it in errors.
    /// Its result and status equal those of the watcher that wrote it.
    pub fn restore(name: &Path, text: &str) -> Result<Self> {
        let engine = Engine::<C>::restore(name, text)?;
        let mut w = Watcher {
            engine,
            result: None,
            status: None,
        };
        if w.engine.episodes() > 0 {
            let result = w.engine.result()?;
            let last = w.engine.episodes() - 1;
            let event = w.engine.events().last().is_some_and(|e| e.episode == last);
            w.status = Some(w.status_of(&result, event));
            w.result = Some(result);
        }
        Ok(w)
    }
}
