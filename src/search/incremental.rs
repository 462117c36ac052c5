//! The incremental NS-Σ-GIRL engine: one episode in, one column out.
//!
//! `push(episode, label)` (T − 1 = the new episode's index):
//!
//! 1. the cost model takes the episode ([`IncrementalCost::push_episode`]);
//! 2. the cost cache gains the column C(u, T−1), u = 0..=T−min_len — O(T) interval costs;
//! 3. the k-DP gains column T−1 for every k ≤ K — O(K·T) additions ([`DpTable::extend`]);
//! 4. with a fixed β the OP table gains P(T) — O(T); with an automatic β the penalized search is
//!    re-run over the cache (O(T²) additions, no cost evaluations) because β itself moves;
//! 5. the result is assembled exactly as the batch search does (`run::summarize`) and
//!    compared with the previous watched answer ([`super::events`]).
//!
//! Because steps 2–4 are the very column updates the batch search performs, the result after
//! every push is identical (bit for bit) to [`super::run_segment`] on the same prefix.
//!
//! State (all serde, see [`super::snapshot`]): settings, the cost model, the cost cache with
//! solutions, the DP and OP tables, the labels, the watched change points and the event
//! history. If a push fails after the cost model took the episode, the engine refuses further
//! pushes (restore the last snapshot).

use serde::{Deserialize, Serialize};

use super::cache::CostCache;
use super::dynp::DpTable;
use super::events::{detect, watched, RegimeShift, Watch};
use super::penalized::OpTable;
use super::penalty::PenaltyMode;
use super::run::{summarize, SegmentResult, SegmentSettings};
use super::snapshot;
use crate::cost::{IncrementalCost, RegimeSolution};
use crate::error::{Error, Result};

/// Engine settings: what to search for and what to watch.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EngineSettings {
    pub segment: SegmentSettings,
    /// The segmentation whose change points raise events (default: the penalized one).
    pub watch: Watch,
}

impl EngineSettings {
    /// Checks every setting is in range ([`SegmentSettings::validate`], and a watched number
    /// of regimes in 1..=`max_regimes`): [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        self.segment.validate()?;
        if let Watch::Regimes(k) = self.watch {
            if k == 0 || k > self.segment.max_regimes {
                return Err(Error::setting(
                    "watch",
                    format!("k={k}"),
                    format!(
                        "k in 1..={}, at most the largest number of regimes",
                        self.segment.max_regimes
                    ),
                ));
            }
        }
        Ok(())
    }
}

impl Default for EngineSettings {
    fn default() -> Self {
        EngineSettings {
            segment: SegmentSettings::default(),
            watch: Watch::Penalized,
        }
    }
}

/// What one push produced.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct PushOutcome<S> {
    /// The result on the prefix 0..T (identical to the batch search).
    pub result: SegmentResult<S>,
    /// The event of this push, if the watched change points changed.
    pub event: Option<RegimeShift>,
}

/// Bytes held by the engine's tables.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EngineMemory {
    pub cost_cache_bytes: usize,
    pub dp_bytes: usize,
    pub op_bytes: usize,
}

/// The streaming engine over an incremental cost `C`.
///
/// ```
/// use regimewatch::cost::l2::L2Cost;
/// use regimewatch::search::{Engine, EngineSettings};
///
/// let mut engine = Engine::new(L2Cost::new(1)?, EngineSettings::default())?;
/// let mut shifts = Vec::new();
/// for (t, x) in [0.1, -0.2, 0.0, 0.2, -0.1, 5.1, 4.9, 5.2, 4.8, 5.0].into_iter().enumerate() {
///     let pushed = engine.push(vec![x], format!("t{t}"))?;
///     if let Some(shift) = pushed.event {
///         shifts.push(shift);
///     }
/// }
/// // The jump is announced once enough values after it have arrived.
/// let last = shifts.last().expect("a regime shift");
/// assert_eq!(last.new_change_points, vec![5]);
/// assert_eq!(last.new_change_labels, vec!["t5"]);
/// # Ok::<(), regimewatch::Error>(())
/// ```
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Engine<C: IncrementalCost> {
    settings: EngineSettings,
    cost: C,
    cache: CostCache<C::Solution>,
    dp: DpTable,
    op: Option<OpTable>,
    labels: Vec<String>,
    watched_change_points: Vec<usize>,
    events: Vec<RegimeShift>,
    failed: Option<String>,
}

impl<C: IncrementalCost> Engine<C> {
    /// An engine over an empty cost model.
    pub fn new(cost: C, settings: EngineSettings) -> Result<Self> {
        settings.validate()?;
        if cost.episodes() != 0 {
            return Err(Error::Invalid(format!(
                "the engine starts from an empty cost model; this one already has {} episodes",
                cost.episodes()
            )));
        }
        let min_len = settings.segment.min_len;
        let op = match settings.segment.penalty {
            PenaltyMode::Fixed(beta) => Some(OpTable::new(beta, min_len)?),
            PenaltyMode::Auto => None,
        };
        Ok(Engine {
            cache: CostCache::new(min_len)?,
            dp: DpTable::new(settings.segment.max_regimes, min_len)?,
            op,
            cost,
            settings,
            labels: Vec::new(),
            watched_change_points: Vec::new(),
            events: Vec::new(),
            failed: None,
        })
    }

    /// Adds one episode with its label (e.g. the year) and returns the new result and event.
    pub fn push(
        &mut self,
        episode: C::Episode,
        label: impl Into<String>,
    ) -> Result<PushOutcome<C::Solution>> {
        if let Some(why) = &self.failed {
            return Err(Error::EngineStopped {
                reason: why.clone(),
            });
        }
        self.cost.push_episode(episode)?;
        let outcome = self.advance(label.into());
        if let Err(e) = &outcome {
            self.failed = Some(e.to_string());
        }
        outcome
    }

    fn advance(&mut self, label: String) -> Result<PushOutcome<C::Solution>> {
        self.cache.extend_from(&self.cost)?;
        self.dp.extend(&self.cache)?;
        if let Some(op) = &mut self.op {
            op.extend(&self.cache)?;
        }
        self.labels.push(label);
        let result = self.result()?;
        let event = match watched(&result, self.settings.watch) {
            Some((segmentation, beta)) => {
                let event = detect(
                    &self.watched_change_points,
                    segmentation,
                    beta,
                    &self.cache,
                    &self.labels,
                    self.settings.watch,
                );
                self.watched_change_points = segmentation.change_points.clone();
                event
            }
            None => None,
        };
        if let Some(e) = &event {
            self.events.push(e.clone());
        }
        Ok(PushOutcome { result, event })
    }

    /// The result on the episodes pushed so far.
    pub fn result(&self) -> Result<SegmentResult<C::Solution>> {
        summarize(
            &self.cache,
            &self.dp,
            self.op.as_ref(),
            &self.settings.segment,
        )
    }

    /// Reserves room for `episodes` more pushes in the cache and tables, so that no push pays
    /// for re-allocating them (growth is otherwise amortized O(1) per entry).
    pub fn reserve(&mut self, episodes: usize) {
        self.cache.reserve(episodes);
        self.dp.reserve(episodes);
        if let Some(op) = &mut self.op {
            op.reserve(episodes);
        }
        self.labels.reserve(episodes);
    }

    /// Episodes pushed.
    pub fn episodes(&self) -> usize {
        self.cache.episodes()
    }

    /// Every event so far, oldest first.
    pub fn events(&self) -> &[RegimeShift] {
        &self.events
    }

    /// The labels pushed, by episode.
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// The settings.
    pub fn settings(&self) -> &EngineSettings {
        &self.settings
    }

    /// Bytes held by the cache and tables (the cost model's own state not included).
    pub fn memory(&self) -> EngineMemory
    where
        C::Solution: RegimeSolution,
    {
        EngineMemory {
            cost_cache_bytes: self.cache.memory_bytes(),
            dp_bytes: self.dp.memory_bytes(),
            op_bytes: self.op.as_ref().map_or(0, OpTable::memory_bytes),
        }
    }

    /// The cost model (its episodes and settings).
    pub fn cost(&self) -> &C {
        &self.cost
    }

    /// The whole state as a versioned JSON snapshot.
    pub fn snapshot(&self) -> Result<String> {
        snapshot::to_json(self)
    }

    /// Restores an engine from [`Engine::snapshot`] output; `name` names the source in errors.
    /// A snapshot that cannot be used (see [`snapshot::from_json`], settings out of range,
    /// tables of different lengths) is an [`Error::Snapshot`].
    pub fn restore(name: &std::path::Path, text: &str) -> Result<Self> {
        let engine: Self = snapshot::from_json(name, text)?;
        engine
            .settings
            .validate()
            .map_err(|e| snapshot::refused(name, "engine.settings", e.to_string()))?;
        if engine.cost.episodes() != engine.cache.episodes()
            || engine.dp.episodes() != engine.cache.episodes()
            || engine.labels.len() != engine.cache.episodes()
        {
            return Err(snapshot::refused(
                name,
                "engine",
                "inconsistent snapshot: cost model, cache, DP and labels cover different numbers of episodes",
            ));
        }
        Ok(engine)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::l2::{L2Cost, SegmentMean};
    use crate::cost::{IntervalCost, IntervalFit};

    /// The L2 cost, except that every interval ending at or after `fail_at` fails to fit.
    #[derive(Debug, Clone, Serialize, Deserialize)]
    struct FailsAt {
        inner: L2Cost,
        fail_at: usize,
    }

    impl IntervalCost for FailsAt {
        type Solution = SegmentMean;
        fn episodes(&self) -> usize {
            self.inner.episodes()
        }
        fn fit(&self, u: usize, v: usize) -> Result<IntervalFit<SegmentMean>> {
            if v >= self.fail_at {
                return Err(Error::Degenerate("no fit past the test's limit".into()));
            }
            self.inner.fit(u, v)
        }
    }

    impl IncrementalCost for FailsAt {
        type Episode = Vec<f64>;
        fn push_episode(&mut self, row: Vec<f64>) -> Result<()> {
            self.inner.push_episode(row)
        }
    }

    fn setting_name(e: Error) -> String {
        match e {
            Error::Setting { name, .. } => name,
            other => panic!("expected Error::Setting, got {other:?}"),
        }
    }

    #[test]
    fn a_push_after_a_failed_push_is_engine_stopped() {
        let cost = FailsAt {
            inner: L2Cost::new(1).unwrap(),
            fail_at: 3,
        };
        let mut engine = Engine::new(cost, EngineSettings::default()).unwrap();
        for t in 0..3 {
            engine.push(vec![t as f64], t.to_string()).unwrap();
        }
        let first = engine.push(vec![3.0], "3").unwrap_err();
        assert!(matches!(first, Error::Degenerate(_)), "{first:?}");
        match engine.push(vec![4.0], "4").unwrap_err() {
            Error::EngineStopped { reason } => {
                assert!(reason.contains("no fit past the test's limit"), "{reason}")
            }
            other => panic!("expected Error::EngineStopped, got {other:?}"),
        }
    }

    #[test]
    fn bad_engine_settings_are_setting_errors_naming_the_field() {
        let cost = || L2Cost::new(1).unwrap();
        let mut s = EngineSettings::default();
        s.segment.max_regimes = 0;
        assert_eq!(
            setting_name(Engine::new(cost(), s).unwrap_err()),
            "max_regimes"
        );
        let mut s = EngineSettings::default();
        s.segment.min_len = 0;
        assert_eq!(setting_name(Engine::new(cost(), s).unwrap_err()), "min_len");
        let mut s = EngineSettings::default();
        s.segment.penalty = PenaltyMode::Fixed(f64::INFINITY);
        assert_eq!(setting_name(Engine::new(cost(), s).unwrap_err()), "penalty");
        for k in [0, 11] {
            let s = EngineSettings {
                watch: Watch::Regimes(k),
                ..EngineSettings::default()
            };
            match Engine::new(cost(), s).unwrap_err() {
                Error::Setting { name, value, .. } => {
                    assert_eq!((name.as_str(), value), ("watch", format!("k={k}")))
                }
                other => panic!("expected Error::Setting, got {other:?}"),
            }
        }
    }

    #[test]
    fn refused_snapshots_are_snapshot_errors() {
        let name = std::path::Path::new("engine.json");
        let restore = |text: &str| Engine::<L2Cost>::restore(name, text).unwrap_err();
        let what_of = |e: Error| match e {
            Error::Snapshot { what, .. } => what,
            other => panic!("expected Error::Snapshot, got {other:?}"),
        };
        assert_eq!(what_of(restore("not json")), "engine.json");
        assert_eq!(
            what_of(restore(r#"{"format": "other", "version": 1}"#)),
            "engine.json, field `format`"
        );
        assert_eq!(
            what_of(restore(
                r#"{"format": "regimewatch-engine-snapshot", "version": 99}"#
            )),
            "engine.json, field `version`"
        );
        // A real snapshot whose settings were edited out of range.
        let mut engine = Engine::new(L2Cost::new(1).unwrap(), EngineSettings::default()).unwrap();
        engine.push(vec![1.0], "a").unwrap();
        let text = engine
            .snapshot()
            .unwrap()
            .replace("\"max_regimes\":10", "\"max_regimes\":0");
        assert!(text.contains("\"max_regimes\":0"), "{text}");
        assert_eq!(
            what_of(restore(&text)),
            "engine.json, field `engine.settings`"
        );
        // And the untouched snapshot still restores.
        let ok = Engine::<L2Cost>::restore(name, &engine.snapshot().unwrap()).unwrap();
        assert_eq!(ok.episodes(), 1);
    }
}
