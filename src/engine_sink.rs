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
//! The sink's state is the engine's versioned snapshot ([`Engine::snapshot`], as its JSON text)
//! plus the sink's settings and γ; a restore refuses a snapshot made with other settings (a different K,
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

/// The snapshot of an [`NsSink`]: its settings, γ and the engine's versioned snapshot, kept as
/// its JSON text (a string): the engine holds every episode (≈ 4.4 MB at 65 Como years), and
/// re-parsing that into a JSON tree after every episode would cost more than the decision.
#[derive(Serialize, Deserialize)]
struct SinkState {
    settings: NsSinkSettings,
    gamma: f64,
    engine: String,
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

    /// "1946–1951 ω = (…)": one regime as the messages show it.
    fn regime_text(&self, start: usize, end: usize, weights: Option<&[f64]>) -> String {
        format!("{} ω = {}", self.span(start, end), fmt_weights(weights))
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
            .map(|r| self.regime_text(r.start, r.end, r.weights.as_deref()))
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
        serde_json::to_value(SinkState {
            settings: self.settings.clone(),
            gamma: self.gamma,
            engine: self.engine.snapshot()?,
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
        let engine = Engine::restore(Path::new(&name), &state.engine)?;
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
                    .map(|r| self.regime_text(r.start, r.end, r.solution.weights()))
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lqg::Lqg;
    use crate::search::{run_segment, PenaltyMode};
    use crate::transport::StreamDecl;

    /// 12 LQG episodes optimal for ω = (0.9, 0.1), then 12 for ω = (0.1, 0.9).
    fn history() -> (Vec<Episode>, f64) {
        let lqg = Lqg::scalar();
        let mut episodes = Vec::new();
        let mut gamma = 0.0;
        for (i, w) in [[0.9, 0.1], [0.1, 0.9]].iter().enumerate() {
            let k = lqg.optimal_gain(w).unwrap();
            let d = lqg.simulate(&k, 12, 7 + i as u64);
            gamma = d.gamma;
            episodes.extend(d.episodes);
        }
        (episodes, gamma)
    }

    fn meta(i: usize) -> EpisodeMeta {
        EpisodeMeta {
            index: i as u64,
            label: format!("{}", 2000 + i),
            first_seq: 0,
        }
    }

    fn fixed() -> NsSinkSettings {
        let mut s = NsSinkSettings::default();
        s.engine.segment.penalty = PenaltyMode::Fixed(1.0);
        s.threads = 1;
        s
    }

    #[test]
    fn events_trace_the_watched_change_points_and_the_sink_ends_with_the_batch_result() {
        let (episodes, gamma) = history();
        let settings = fixed();
        let mut sink = NsSink::new("s", settings.clone(), gamma).unwrap();
        let mut shifts = Vec::new();
        for (i, e) in episodes.iter().enumerate() {
            for ev in sink.on_episode(&meta(i), e.clone()).unwrap() {
                assert_eq!(ev.kind, "regime_shift");
                shifts.push(ev);
            }
            let status = sink.status().unwrap();
            if i == 0 {
                assert!(status.message.contains("no segmentation yet"), "{status:?}");
            } else {
                assert_eq!(status.detail["episodes"], i + 1);
            }
        }
        let batch = run_segment(
            &SigmaGirlCost::with_episodes(settings.cost_settings(gamma), episodes).unwrap(),
            &settings.engine.segment,
        )
        .unwrap();
        let summary = sink.summary();
        assert_eq!(
            summary["segmentation"],
            crate::report::segment::to_json(&batch)
        );
        // the events trace the watched change points up to the final ones
        let cps = batch.penalized.unwrap().segmentation.unwrap().change_points;
        assert!(!cps.is_empty(), "the history has a shift: {cps:?}");
        let last = shifts.last().expect("a regime shift");
        assert_eq!(last.detail["new_change_points"], json!(cps));
        let labels: Vec<String> = cps.iter().map(|c| format!("{}", 2000 + c)).collect();
        assert!(
            last.message.contains(&format!("→ [{}]", labels.join(", "))),
            "{}",
            last.message
        );
        for pair in shifts.windows(2) {
            assert_eq!(
                pair[0].detail["new_change_points"],
                pair[1].detail["old_change_points"]
            );
        }
        let status = sink.status().unwrap();
        let since = labels.last().unwrap();
        assert_eq!(&status.detail["since_label"], since.as_str());
        let k = cps.len() + 1;
        assert!(
            status
                .message
                .starts_with(&format!("regime {k} of {k} since {since}")),
            "{}",
            status.message
        );
        assert!(
            sink.summary_line()
                .contains(&format!("2000–{} ω = (", 2000 + cps[0] - 1)),
            "{}",
            sink.summary_line()
        );
    }

    #[test]
    fn restore_then_continue_equals_an_uninterrupted_run() {
        let (episodes, gamma) = history();
        let mut whole = NsSink::new("s", fixed(), gamma).unwrap();
        let mut first = NsSink::new("s", fixed(), gamma).unwrap();
        let mut events_whole = Vec::new();
        let mut events_split = Vec::new();
        for (i, e) in episodes.iter().enumerate() {
            events_whole.extend(whole.on_episode(&meta(i), e.clone()).unwrap());
            if i < 15 {
                events_split.extend(first.on_episode(&meta(i), e.clone()).unwrap());
            }
        }
        // through the JSON text, as the state file holds it
        let text = serde_json::to_string(&first.snapshot().unwrap()).unwrap();
        let mut second = NsSink::new("s", fixed(), gamma).unwrap();
        second
            .restore(serde_json::from_str(&text).unwrap())
            .unwrap();
        assert_eq!(second.status(), first.status());
        for (i, e) in episodes.iter().enumerate().skip(15) {
            events_split.extend(second.on_episode(&meta(i), e.clone()).unwrap());
        }
        assert_eq!(events_split, events_whole);
        assert_eq!(second.summary(), whole.summary());
        assert_eq!(
            second.engine().snapshot().unwrap(),
            whole.engine().snapshot().unwrap()
        );
    }

    #[test]
    fn a_snapshot_made_with_other_settings_or_gamma_is_refused() {
        let (episodes, gamma) = history();
        let mut sink = NsSink::new("s", fixed(), gamma).unwrap();
        for (i, e) in episodes.iter().take(4).enumerate() {
            sink.on_episode(&meta(i), e.clone()).unwrap();
        }
        let state = sink.snapshot().unwrap();
        let mut other = fixed();
        other.engine.segment.max_regimes = 5;
        let mut s2 = NsSink::new("s", other, gamma).unwrap();
        let err = s2.restore(state.clone()).unwrap_err().to_string();
        assert!(
            err.contains("other settings") && err.contains("K = 10") && err.contains("K = 5"),
            "{err}"
        );
        let mut s3 = NsSink::new("s", fixed(), 0.5).unwrap();
        assert!(s3.restore(state.clone()).is_err());
        // threads change no value: accepted
        let mut threads = fixed();
        threads.threads = 2;
        let mut s4 = NsSink::new("s", threads, gamma).unwrap();
        s4.restore(state).unwrap();
        assert_eq!(s4.engine().episodes(), 4);
    }

    #[test]
    fn a_stream_of_discrete_actions_is_refused_with_a_clear_error() {
        let f = NsSinkFactory::new(NsSinkSettings::default()).unwrap();
        let info = |actions| StreamInfo {
            service: "grid".into(),
            decl: StreamDecl {
                state_dim: 2,
                actions,
                n_features: 2,
                gamma: 0.9,
            },
        };
        let err = f
            .create(&info(ActionSpace::Discrete { n_actions: 4 }))
            .err()
            .unwrap()
            .to_string();
        assert!(
            err.contains("'grid'") && err.contains("continuous actions"),
            "{err}"
        );
        assert!(f.create(&info(ActionSpace::Continuous { dim: 1 })).is_ok());
        let mut bad = NsSinkSettings::default();
        bad.engine.segment.min_len = 0;
        assert!(NsSinkFactory::new(bad).is_err());
    }
}
