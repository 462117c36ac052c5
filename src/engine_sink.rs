//! The incremental NS-Σ-GIRL engine as the monitor's episode sink (`--sink ns-girl`, the
//! default): the seam where the transport's completed episodes meet the math.
//!
//! One [`NsSink`] per stream owns an [`Engine`] over the Σ-GIRL interval cost
//! ([`SigmaGirlCost`], discount γ from the stream's declaration). For every completed episode:
//!
//! 1. `engine.push(episode, label)` — the cost model takes the episode, the cost cache gains the
//!    column C(u, T−1), the k-DP and the penalized search are brought up to date (see
//!    [`crate::search::incremental`]); the result on the prefix 0..T is bit for bit the batch
//!    search's ([`crate::search::run_segment`]) on the same episodes;
//! 2. if the watched change points changed, the engine's [`RegimeShift`] becomes a
//!    `regime_shift` [`SinkEvent`]: a human message (old → new change points by label, what
//!    appeared/moved/disappeared, each regime's span and weights ω) and the engine's event JSON
//!    as its detail;
//! 3. the status (shown in the episode's status line): the regime the watched segmentation puts
//!    the new episode in, the label it started at, its weights ω and the β in force.
//!
//! The sink's state is the engine's versioned snapshot ([`Engine::snapshot`]) plus the sink's
//! settings and γ; a restore refuses a snapshot made with other settings (a different K,
//! minimum length, penalty, watch, covariance or γ would silently give another answer).
//!
//! Positions: the engine numbers the episodes it was given 0, 1, …; change points and regime
//! bounds in events, status and summary are those positions. They equal the stream's episode
//! indices unless the transport skipped an episode (a gap, a cut episode); the labels (years) are
//! always the episodes' own.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::cost::sigma_girl::{IntervalSolution, SigmaGirlCost, SigmaGirlCostSettings};
use crate::cost::RegimeSolution;
use crate::data::{ActionSpace, Episode};
use crate::error::{Error, Result};
use crate::girl::CovarianceKind;
use crate::search::events::{watched, ChangeKind};
use crate::search::{Engine, EngineSettings, RegimeShift, SegmentResult, Segmentation};
use crate::transport::sink::{
    EpisodeMeta, EpisodeSink, SinkEvent, SinkFactory, SinkStatus, StreamInfo,
};

/// The name of this sink in records, snapshots and on the command line.
pub const SINK_NAME: &str = "ns-girl";

/// Everything an NS-Σ-GIRL sink is configured by (besides γ, which the stream declares).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct NsSinkSettings {
    /// K, the minimum regime length, the penalty, and the watched segmentation.
    pub engine: EngineSettings,
    /// Covariance estimate of the per-episode Jacobians in each interval's Σ-GIRL.
    pub covariance: CovarianceKind,
    /// Worker threads per cost column (0 = all cores). Changes no value.
    pub threads: usize,
}

impl Default for NsSinkSettings {
    /// The paper's (and `replay`'s) defaults: K = 10, regimes of ≥ 2 episodes, automatic β,
    /// the penalized optimum watched, Ledoit–Wolf.
    fn default() -> Self {
        NsSinkSettings {
            engine: EngineSettings::default(),
            covariance: CovarianceKind::LedoitWolf,
            threads: 0,
        }
    }
}

impl NsSinkSettings {
    /// The Σ-GIRL interval cost settings for discount `gamma` (as `replay` builds them).
    pub fn cost_settings(&self, gamma: f64) -> SigmaGirlCostSettings {
        let mut s = SigmaGirlCostSettings::new(gamma);
        s.covariance = self.covariance;
        s.threads = self.threads;
        s
    }

    /// The settings that change results (all but `threads`), for comparing with a snapshot.
    fn identity(&self) -> (EngineSettings, CovarianceKind) {
        (self.engine.clone(), self.covariance)
    }
}

/// Makes one [`NsSink`] per stream.
pub struct NsSinkFactory {
    settings: NsSinkSettings,
}

impl NsSinkFactory {
    /// Checks the settings (an engine is built once to validate them).
    pub fn new(settings: NsSinkSettings) -> Result<Self> {
        Engine::new(
            SigmaGirlCost::new(settings.cost_settings(0.99)),
            settings.engine.clone(),
        )?;
        Ok(NsSinkFactory { settings })
    }
}

impl SinkFactory for NsSinkFactory {
    fn name(&self) -> &str {
        SINK_NAME
    }

    fn create(&self, stream: &StreamInfo) -> Result<Box<dyn EpisodeSink>> {
        if let ActionSpace::Discrete { n_actions } = stream.decl.actions {
            return Err(Error::Invalid(format!(
                "stream '{}' declares discrete actions ({n_actions} actions): the NS-Σ-GIRL sink \
                 clones a linear-Gaussian policy and needs continuous actions (watch this stream \
                 with --sink count)",
                stream.service
            )));
        }
        let gamma = stream.decl.gamma;
        if !(gamma > 0.0 && gamma <= 1.0) {
            return Err(Error::Invalid(format!(
                "stream '{}' declares the discount gamma = {gamma}, expected 0 < gamma ≤ 1",
                stream.service
            )));
        }
        Ok(Box::new(NsSink::new(
            &stream.service,
            self.settings.clone(),
            gamma,
        )?))
    }
}

/// The snapshot of an [`NsSink`]: its settings, γ and the engine's versioned snapshot.
#[derive(Serialize, Deserialize)]
struct SinkState {
    settings: NsSinkSettings,
    gamma: f64,
    engine: Value,
}

/// The NS-Σ-GIRL engine of one stream.
pub struct NsSink {
    service: String,
    settings: NsSinkSettings,
    gamma: f64,
    engine: Engine<SigmaGirlCost>,
    /// The result after the last push (`None` before the first).
    last: Option<SegmentResult<IntervalSolution>>,
}

impl NsSink {
    /// An empty engine for the stream `service` with discount `gamma`.
    pub fn new(service: &str, settings: NsSinkSettings, gamma: f64) -> Result<Self> {
        let engine = Engine::new(
            SigmaGirlCost::new(settings.cost_settings(gamma)),
            settings.engine.clone(),
        )?;
        Ok(NsSink {
            service: service.to_string(),
            settings,
            gamma,
            engine,
            last: None,
        })
    }

    /// The engine (for its events, labels, memory).
    pub fn engine(&self) -> &Engine<SigmaGirlCost> {
        &self.engine
    }

    /// The result on the episodes pushed so far (`None` before the first).
    pub fn result(&self) -> Option<&SegmentResult<IntervalSolution>> {
        self.last.as_ref()
    }

    fn label(&self, i: usize) -> String {
        self.engine
            .labels()
            .get(i)
            .cloned()
            .unwrap_or_else(|| i.to_string())
    }

    fn labels(&self, points: &[usize]) -> String {
        let l: Vec<String> = points.iter().map(|&c| self.label(c)).collect();
        format!("[{}]", l.join(", "))
    }

    fn span(&self, start: usize, end: usize) -> String {
        if start == end {
            self.label(start)
        } else {
            format!("{}–{}", self.label(start), self.label(end))
        }
    }

    /// The human message of a regime shift.
    fn shift_message(&self, e: &RegimeShift) -> String {
        let changes: Vec<String> = e
            .changes
            .iter()
            .map(|c| match (c.kind, c.old, c.new) {
                (ChangeKind::Moved, Some(o), Some(n)) => {
                    format!("{} moved to {}", self.label(o), self.label(n))
                }
                (ChangeKind::Appeared, _, Some(n)) => format!("{} appeared", self.label(n)),
                (ChangeKind::Disappeared, Some(o), _) => {
                    format!("{} disappeared", self.label(o))
                }
                _ => String::new(),
            })
            .collect();
        let regimes: Vec<String> = e
            .regimes
            .iter()
            .map(|r| {
                format!(
                    "{} ω = {}",
                    self.span(r.start, r.end),
                    fmt_weights(r.weights.as_deref())
                )
            })
            .collect();
        format!(
            "change points {} → {} ({}); {} regimes: {}",
            self.labels(&e.old_change_points),
            self.labels(&e.new_change_points),
            changes.join(", "),
            e.regimes.len(),
            regimes.join(" | ")
        )
    }

    /// The watched segmentation of the last result and its β.
    fn watched(&self) -> Option<(&Segmentation<IntervalSolution>, f64)> {
        watched(self.last.as_ref()?, self.settings.engine.watch)
    }
}

/// ω as `(0.200, 0.700, 0.100)`, or `—` when the cost fitted none.
pub fn fmt_weights(w: Option<&[f64]>) -> String {
    match w {
        None => "—".into(),
        Some(w) => {
            let parts: Vec<String> = w.iter().map(|x| format!("{x:.3}")).collect();
            format!("({})", parts.join(", "))
        }
    }
}

/// A number with 4 significant digits, without an exponent for ordinary magnitudes.
fn fmt_number(x: f64) -> String {
    if x == 0.0 || (1e-3..1e5).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

impl EpisodeSink for NsSink {
    fn on_episode(&mut self, meta: &EpisodeMeta, episode: Episode) -> Result<Vec<SinkEvent>> {
        let outcome = self.engine.push(episode, meta.label.clone())?;
        self.last = Some(outcome.result);
        Ok(outcome
            .event
            .map(|e| {
                let message = self.shift_message(&e);
                let detail = serde_json::to_value(&e)
                    .unwrap_or_else(|err| json!({ "serialization_error": err.to_string() }));
                SinkEvent {
                    kind: "regime_shift".into(),
                    message,
                    detail,
                }
            })
            .into_iter()
            .collect())
    }

    fn status(&self) -> Option<SinkStatus> {
        let t = self.engine.episodes();
        let penalty = self
            .last
            .as_ref()
            .and_then(|r| r.penalty.as_ref())
            .map(|p| p.penalty);
        let Some((seg, _)) = self.watched() else {
            return Some(SinkStatus {
                message: format!(
                    "no segmentation yet ({t} episode(s); regimes need ≥ {})",
                    self.settings.engine.segment.min_len
                ),
                detail: json!({ "episodes": t, "regimes": null }),
            });
        };
        let r = seg.regimes.last()?;
        let beta = match penalty {
            Some(b) if self.settings.engine.watch == crate::search::Watch::Penalized => {
                format!("; β = {}", fmt_number(b))
            }
            _ => String::new(),
        };
        Some(SinkStatus {
            message: format!(
                "regime {} of {} since {} (position {}), ω = {}{beta}",
                seg.regimes.len(),
                seg.regimes.len(),
                self.label(r.start),
                r.start,
                fmt_weights(r.solution.weights())
            ),
            detail: json!({
                "episodes": t,
                "regimes": seg.regimes.len(),
                "since": r.start,
                "since_label": self.label(r.start),
                "weights": r.solution.weights(),
                "cost": r.cost,
                "change_points": seg.change_points,
                "change_labels": seg.change_points.iter().map(|&c| self.label(c)).collect::<Vec<_>>(),
                "penalty": penalty,
            }),
        })
    }

    fn snapshot(&self) -> Result<Value> {
        let engine: Value = serde_json::from_str(&self.engine.snapshot()?)
            .map_err(|e| Error::Invalid(format!("engine snapshot is not JSON: {e}")))?;
        serde_json::to_value(SinkState {
            settings: self.settings.clone(),
            gamma: self.gamma,
            engine,
        })
        .map_err(|e| Error::Invalid(format!("NS-Σ-GIRL sink state: {e}")))
    }

    fn restore(&mut self, state: Value) -> Result<()> {
        let name = format!("the NS-Σ-GIRL snapshot of stream '{}'", self.service);
        let state: SinkState = serde_json::from_value(state)
            .map_err(|e| Error::Invalid(format!("{name} does not parse: {e}")))?;
        if state.settings.identity() != self.settings.identity() || state.gamma != self.gamma {
            return Err(Error::Invalid(format!(
                "{name} was made with other settings ({}, gamma {}) than this monitor's ({}, \
                 gamma {}): restart with the same --max-regimes/--min-len/--penalty/--watch/\
                 --covariance, or use another --state-dir",
                describe(&state.settings),
                state.gamma,
                describe(&self.settings),
                self.gamma
            )));
        }
        let engine = Engine::restore(Path::new(&name), &state.engine.to_string())?;
        self.last = if engine.episodes() > 0 {
            Some(engine.result()?)
        } else {
            None
        };
        self.engine = engine;
        Ok(())
    }

    fn summary(&self) -> Value {
        json!({
            "sink": SINK_NAME,
            "episodes": self.engine.episodes(),
            "labels": self.engine.labels(),
            "regime_shifts": self.engine.events().len(),
            "segmentation": self.last.as_ref().map(crate::report::segment::to_json),
        })
    }

    fn summary_line(&self) -> String {
        let t = self.engine.episodes();
        let shifts = self.engine.events().len();
        match self.watched() {
            None => format!("NS-Σ-GIRL over {t} episode(s): no segmentation yet"),
            Some((seg, _)) => {
                let regimes: Vec<String> = seg
                    .regimes
                    .iter()
                    .map(|r| {
                        format!(
                            "{} ω = {}",
                            self.span(r.start, r.end),
                            fmt_weights(r.solution.weights())
                        )
                    })
                    .collect();
                format!(
                    "NS-Σ-GIRL over {t} episodes: {} regimes: {}; {shifts} regime shift(s)",
                    seg.regimes.len(),
                    regimes.join(" | ")
                )
            }
        }
    }
}

fn describe(s: &NsSinkSettings) -> String {
    let seg = &s.engine.segment;
    format!(
        "K = {}, min_len = {}, penalty {:?}, watch {:?}, covariance {}",
        seg.max_regimes,
        seg.min_len,
        seg.penalty,
        s.engine.watch,
        s.covariance.name()
    )
}
