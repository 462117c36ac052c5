//! The NS-Σ-GIRL watcher as the monitor's episode sink (`--sink ns-girl`, the default): the
//! seam where the transport's completed episodes meet the math.
//!
//! One [`NsSink`] per stream owns a [`Watcher`] over the registry's interval cost of its
//! settings ([`crate::cost::registry::EpisodeCost`]: the Σ-GIRL cost by default, discount γ
//! from the stream's declaration) — the same watcher, built from the same [`WatcherSettings`],
//! as `regimewatch replay`. For every completed episode:
//!
//! 1. `watcher.push(episode, label)` — the cost model takes the episode, the cost cache gains the
//!    column C(u, T−1), the k-DP and the penalized search are brought up to date (see
//!    [`crate::search::incremental`]); the result on the prefix 0..T is bit for bit the batch
//!    search's ([`crate::search::run_segment`]) on the same episodes;
//! 2. if the watched change points changed, the watcher's [`crate::search::RegimeShift`]
//!    becomes a `regime_shift` [`SinkEvent`]: its one-line text
//!    ([`report::watch::shift_message`]) and the event JSON as its detail;
//! 3. the status (shown in the episode's status line): the watcher's [`crate::watch::watcher::Status`]
//!    as text ([`report::watch::regime_status`]) and JSON.
//!
//! With confirmation ([`crate::search::confirm`], the monitor's default `--penalty calibrated`)
//! the sink also owns a [`Confirmer`] over the behaviour cost of the same episodes — the same
//! one `replay` runs — and then only **confirmed** alarms become `regime_shift` events
//! (`confirmed: true`, with the test that confirmed them as `evidence`); the watcher's
//! provisional changes stay in the status (`provisional`), never as events. Replay and monitor
//! fed the same episodes with the same settings raise the same confirmed alarms.
//!
//! The confirmer runs on its own thread, beside the ingest: `on_episode` pushes the episode
//! into the watcher (the provisional decision) and hands it to the confirmer, then returns
//! the alarms of every episode the confirmer has finished since (each `regime_shift` record
//! names the episode that raised it, [`SinkEvent::about`]). So a slow test (B permutation
//! tables per episode) never delays the decision; alarms may arrive an episode or two later,
//! and the status says how far behind the confirmation is. At the end of the stream
//! [`EpisodeSink::finish`] waits for the rest. The snapshot holds the confirmer's state after
//! the episodes it finished and the episodes still queued, which a restore hands it again: no
//! episode is confirmed twice or lost.
//!
//! The sink's state is the watcher's versioned snapshot (as its JSON text) plus the settings and
//! γ; a restore refuses a snapshot made with other settings (a different K, minimum length,
//! penalty, watch, IRL pipeline or γ would silently give another answer).
//!
//! Positions: the watcher numbers the episodes it was given 0, 1, …; change points and regime
//! bounds in events, status and summary are those positions. They equal the stream's episode
//! indices unless the transport skipped an episode (a gap, a cut episode); the labels (years) are
//! always the episodes' own.

use std::path::Path;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use super::confirm_worker::ConfirmWorker;
use crate::cost::registry::EpisodeCost;
use crate::data::{ActionSpace, Episode};
use crate::error::{Error, Result};
use crate::report;
use crate::search::confirm::ConfirmedChange;
use crate::search::{Alarm, ConfirmSettings, Confirmer};
use crate::transport::sink::{
    EpisodeMeta, EpisodeSink, SinkEvent, SinkFactory, SinkStatus, StreamInfo,
};
use crate::watch::record::{
    ConfirmationFacts, ConfirmedRegime, RegimeWeights, SinkSummary, StatusFacts,
};
use crate::watch::watcher::{self, Watcher, WatcherSettings};

/// The name of this sink in records, snapshots and on the command line.
pub const SINK_NAME: &str = "ns-girl";

use super::UNIT;

/// Makes one [`NsSink`] per stream.
pub struct NsSinkFactory {
    settings: WatcherSettings,
    confirm: Option<ConfirmSettings>,
}

impl NsSinkFactory {
    /// Checks the settings; `confirm` (K and the minimum length are taken from `settings`)
    /// turns confirmation on.
    pub fn new(settings: WatcherSettings, confirm: Option<ConfirmSettings>) -> Result<Self> {
        settings.validate()?;
        let confirm = confirm.map(|c| settings.confirm_settings(&c));
        if let Some(c) = &confirm {
            c.validate()?;
        }
        Ok(NsSinkFactory { settings, confirm })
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
                 with the counting sink)",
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
        let mut sink = NsSink::new(
            &stream.service,
            self.settings.clone(),
            self.confirm.clone(),
            gamma,
        )?;
        sink.feature_names = stream.feature_names.clone();
        Ok(Box::new(sink))
    }
}

/// The snapshot of an [`NsSink`]: its settings, γ and the watcher's versioned snapshot, kept as
/// its JSON text (a string): the engine holds every episode (≈ 4.4 MB at 65 Como years), and
/// re-parsing that into a JSON tree after every episode would cost more than the decision.
#[derive(Serialize, Deserialize)]
struct SinkState {
    settings: WatcherSettings,
    gamma: f64,
    engine: String,
    /// The confirmation settings and the confirmer's state (absent without confirmation).
    #[serde(default)]
    confirm: Option<ConfirmSettings>,
    #[serde(default)]
    confirmer: Option<Value>,
    /// Episodes handed to the confirmer and not finished yet, in order.
    #[serde(default)]
    pending: Vec<(Episode, EpisodeMeta)>,
}

/// The NS-Σ-GIRL watcher of one stream.
pub struct NsSink {
    service: String,
    settings: WatcherSettings,
    gamma: f64,
    watcher: Watcher<EpisodeCost>,
    confirmer: Option<ConfirmWorker>,
    /// Weight jobs started after alarms ([`NsSink::start_weights`]) and their results.
    weights_tx: WeightsSender,
    weights_rx: crossbeam_channel::Receiver<WeightsDone>,
    weights_pending: usize,
    /// The reward features' names the stream declared (for the reports' text; may be empty).
    feature_names: Vec<String>,
}

/// A finished weight job: the alarm's episode and the confirmed regimes.
type WeightsDone = (EpisodeMeta, RegimeWeights);
type WeightsSender = crossbeam_channel::Sender<WeightsDone>;

impl NsSink {
    /// An empty watcher for the stream `service` with discount `gamma`; with `confirm`, a
    /// confirmer beside it (K and the minimum length from `settings`).
    pub fn new(
        service: &str,
        settings: WatcherSettings,
        confirm: Option<ConfirmSettings>,
        gamma: f64,
    ) -> Result<Self> {
        let watcher = watcher::build(&settings, gamma)?;
        let confirmer = match confirm {
            Some(c) => Some(ConfirmWorker::start(settings.confirmer(&c, gamma)?)?),
            None => None,
        };
        let (weights_tx, weights_rx) = crossbeam_channel::unbounded();
        Ok(NsSink {
            service: service.to_string(),
            settings,
            gamma,
            watcher,
            confirmer,
            weights_tx,
            weights_rx,
            weights_pending: 0,
            feature_names: Vec::new(),
        })
    }

    /// The status facts: the watched regime and the loss curve.
    fn status_facts(&self, status: &crate::watch::watcher::Status) -> StatusFacts {
        let facts = StatusFacts::of(status, self.watcher.labels());
        match self.watcher.result() {
            Some(r) => facts.with_loss(&crate::watch::watcher::loss_curve(r)),
            None => facts,
        }
    }

    /// The regimes between the confirmed changes standing, with weights and intervals
    /// ([`confirmed_regimes`]).
    fn confirmed_regimes(&self, confirmed: &[ConfirmedChange]) -> Vec<ConfirmedRegime> {
        let positions: Vec<usize> = confirmed.iter().map(|x| x.position).collect();
        confirmed_regimes(
            self.watcher.engine().cost(),
            self.watcher.labels(),
            &positions,
        )
    }

    /// After alarms: the confirmed regimes' weights and intervals, computed on a thread of
    /// their own from a copy of the interval cost, so the decision never waits for the
    /// bootstrap; reported as a `regime_weights` event about the episode of the alarm.
    fn start_weights(&mut self, about: EpisodeMeta) {
        let Some(c) = &self.confirmer else { return };
        let positions: Vec<usize> = c.confirmed.iter().map(|x| x.position).collect();
        let cost = self.watcher.engine().cost().clone();
        let labels = self.watcher.labels().to_vec();
        let tx = self.weights_tx.clone();
        self.weights_pending += 1;
        let spawned = std::thread::Builder::new()
            .name("regime-weights".into())
            .spawn(move || {
                let regimes = confirmed_regimes(&cost, &labels, &positions);
                let _ = tx.send((about, RegimeWeights::new(&positions, &labels, regimes)));
            });
        if spawned.is_err() {
            // no thread: nothing to wait for; the summary still has the weights
            self.weights_pending -= 1;
        }
    }

    /// The `regime_weights` events finished since the last call; with `wait`, all of them.
    fn drain_weights(&mut self, wait: bool) -> Vec<SinkEvent> {
        let mut events = Vec::new();
        while self.weights_pending > 0 {
            let got = if wait {
                self.weights_rx.recv().ok()
            } else {
                self.weights_rx.try_recv().ok()
            };
            let Some((about, weights)) = got else {
                break;
            };
            self.weights_pending -= 1;
            events.push(weights_event(about, &self.feature_names, &weights));
        }
        events
    }

    /// The confirmed alarms so far (of the episodes the confirmer has finished), when
    /// confirmation is on.
    pub fn confirmed_alarms(&self) -> Option<&[Alarm]> {
        self.confirmer.as_ref().map(|c| c.alarms.as_slice())
    }

    /// The watcher (its result, events, labels, engine).
    pub fn watcher(&self) -> &Watcher<EpisodeCost> {
        &self.watcher
    }

    fn min_len(&self) -> usize {
        self.settings.engine.segment.min_len
    }
}

/// The regimes between the confirmed change points `positions`, each with the weights the
/// watched cost fits on its episodes (Σ-GIRL's ω by default) and their 90% episode-bootstrap
/// intervals (200 replicates, seed 1; resampled from the episodes the interval cost keeps).
fn confirmed_regimes(
    cost: &EpisodeCost,
    labels: &[String],
    positions: &[usize],
) -> Vec<ConfirmedRegime> {
    use crate::cost::{IntervalCost, RegimeSolution};
    let t = cost.episodes();
    if t == 0 {
        return Vec::new();
    }
    let spans = crate::search::regime_spans(positions, t);
    let intervals = crate::cost::bootstrap::bootstrap_cost_regimes(
        cost,
        &spans,
        &crate::fit::uncertainty::BootstrapSettings::default(),
    );
    spans
        .iter()
        .enumerate()
        .map(|(j, &span)| {
            let (weights, not_identified) = match cost.fit(span.0, span.1) {
                Ok(f) => (
                    f.solution.weights().map(<[f64]>::to_vec),
                    f.solution.not_identified().to_vec(),
                ),
                Err(_) => (None, Vec::new()),
            };
            let interval = match &intervals {
                Ok(u) => Ok(&u[j]),
                Err(e) => Err(e.to_string()),
            };
            ConfirmedRegime::new(span, labels, (weights, not_identified), interval)
        })
        .collect()
}

/// The `regime_weights` event: the confirmed regimes standing after an alarm, with their
/// weights and intervals.
fn weights_event(about: EpisodeMeta, names: &[String], weights: &RegimeWeights) -> SinkEvent {
    let text: Vec<String> = weights
        .regimes
        .iter()
        .map(|r| {
            format!(
                "{}–{}: {}",
                r.start_label.as_deref().unwrap_or("?"),
                r.end_label.as_deref().unwrap_or("?"),
                report::weights::named_with_intervals(
                    names,
                    r.weights.as_deref(),
                    r.weights_ci.as_deref()
                )
            )
        })
        .collect();
    SinkEvent {
        kind: "regime_weights".into(),
        message: format!(
            "confirmed regimes' weights (90% intervals): {}",
            text.join(" | ")
        ),
        detail: serde_json::to_value(weights)
            .unwrap_or_else(|err| json!({ "serialization_error": err.to_string() })),
        about: Some(about),
    }
}

/// A record's facts as the JSON object the transport carries.
fn facts_json(facts: &impl Serialize) -> Value {
    serde_json::to_value(facts)
        .unwrap_or_else(|err| json!({ "serialization_error": err.to_string() }))
}

impl EpisodeSink for NsSink {
    fn on_episode(&mut self, meta: &EpisodeMeta, episode: Episode) -> Result<Vec<SinkEvent>> {
        if let Some(c) = &mut self.confirmer {
            self.watcher.push(episode.clone(), meta.label.clone())?;
            c.send(episode, meta)?;
            let mut events = c.drain(false)?;
            if let Some(about) = events.iter().rev().find_map(|e| e.about.clone()) {
                self.start_weights(about);
            }
            events.extend(self.drain_weights(false));
            return Ok(events);
        }
        let update = self.watcher.push(episode, meta.label.clone())?;
        let Some(e) = update.event else {
            return Ok(Vec::new());
        };
        let message = report::watch::shift_message(&e, self.watcher.labels(), &[], UNIT);
        let detail = serde_json::to_value(&e)
            .unwrap_or_else(|err| json!({ "serialization_error": err.to_string() }));
        Ok(vec![SinkEvent {
            kind: "regime_shift".into(),
            message,
            detail,
            about: None,
        }])
    }

    fn status(&self) -> Option<SinkStatus> {
        Some(match self.watcher.status() {
            None => SinkStatus {
                message: report::watch::no_episode_yet(self.min_len(), UNIT),
                detail: facts_json(&StatusFacts::empty()),
            },
            Some(status) => match &self.confirmer {
                None => SinkStatus {
                    message: report::watch::regime_status(status, &[], self.min_len(), UNIT),
                    detail: facts_json(&self.status_facts(status)),
                },
                // With confirmation the watcher's answer is provisional, whether or not the
                // confirmer has finished an episode yet.
                Some(w) => {
                    let detail = facts_json(&self.status_facts(status).with_confirmation(
                        ConfirmationFacts::new(w.status.as_ref(), &w.confirmed, w.pending.len()),
                    ));
                    let behind = match w.pending.len() {
                        0 => String::new(),
                        n => format!(" (confirmation {n} ep behind)"),
                    };
                    let confirmation = match &w.status {
                        Some(c) => report::watch::confirm_status(c),
                        None => "test: not run yet".to_string(),
                    };
                    SinkStatus {
                        message: format!(
                            "{confirmation}{behind} · provisional: {}",
                            report::watch::regime_status(status, &[], self.min_len(), UNIT)
                        ),
                        detail,
                    }
                }
            },
        })
    }

    fn snapshot(&self) -> Result<Value> {
        serde_json::to_value(SinkState {
            settings: self.settings.clone(),
            gamma: self.gamma,
            engine: self.watcher.snapshot()?,
            confirm: self.confirmer.as_ref().map(|c| c.settings.clone()),
            confirmer: self.confirmer.as_ref().map(|c| c.state.clone()),
            pending: self
                .confirmer
                .as_ref()
                .map_or_else(Vec::new, |c| c.pending.iter().cloned().collect()),
        })
        .map_err(|e| Error::Serialize {
            what: "NS-Σ-GIRL sink state".into(),
            detail: e.to_string(),
        })
    }

    fn restore(&mut self, state: Value) -> Result<()> {
        let name = format!("the NS-Σ-GIRL snapshot of stream '{}'", self.service);
        let state: SinkState = serde_json::from_value(state).map_err(|e| Error::Snapshot {
            what: name.clone(),
            detail: format!("does not parse: {e}"),
        })?;
        let confirm_here = self.confirmer.as_ref().map(|c| &c.settings);
        let same_confirm = match (state.confirm.as_ref(), confirm_here) {
            (None, None) => true,
            (Some(a), Some(b)) => a.same_results_as(b),
            _ => false,
        };
        if !state.settings.same_results_as(&self.settings)
            || state.gamma != self.gamma
            || !same_confirm
        {
            return Err(Error::Snapshot {
                what: name,
                detail: format!(
                    "made with other settings ({}, gamma {}) than this monitor's ({}, gamma {}): \
                     restart with the same settings, or use another state directory",
                    report::watch::settings_text(&state.settings),
                    state.gamma,
                    report::watch::settings_text(&self.settings),
                    self.gamma
                ),
            });
        }
        let watcher = Watcher::<EpisodeCost>::restore(Path::new(&name), &state.engine)?;
        watcher
            .engine()
            .cost()
            .check_kind(state.settings.cost, &name)?;
        if let Some(value) = state.confirmer {
            let c = Confirmer::<EpisodeCost>::from_json(Path::new(&name), value)?;
            c.cost().check_kind(state.settings.confirm_cost, &name)?;
            if c.episodes() + state.pending.len() != watcher.episodes() {
                return Err(Error::Snapshot {
                    what: name,
                    detail: format!(
                        "the confirmer covers {} episodes and {} are queued for it, the watcher {}",
                        c.episodes(),
                        state.pending.len(),
                        watcher.episodes()
                    ),
                });
            }
            let mut w = ConfirmWorker::start(c)?;
            for (episode, meta) in state.pending {
                w.send(episode, &meta)?;
            }
            self.confirmer = Some(w);
        }
        self.watcher = watcher;
        Ok(())
    }

    fn finish(&mut self) -> Result<Vec<SinkEvent>> {
        let mut events = match &mut self.confirmer {
            Some(c) => c.drain(true)?,
            None => Vec::new(),
        };
        if let Some(about) = events.iter().rev().find_map(|e| e.about.clone()) {
            self.start_weights(about);
        }
        events.extend(self.drain_weights(true));
        Ok(events)
    }

    fn summary(&self) -> Value {
        facts_json(&SinkSummary {
            sink: SINK_NAME.into(),
            episodes: self.watcher.episodes(),
            labels: self.watcher.labels().to_vec(),
            regime_shifts: self.watcher.events().len(),
            confirmed_alarms: self.confirmer.as_ref().map(|c| c.alarms.clone()),
            confirmed_change_points: self
                .confirmer
                .as_ref()
                .map(|c| c.confirmed.iter().map(|x| x.position).collect()),
            confirmed_regimes: self
                .confirmer
                .as_ref()
                .map(|c| self.confirmed_regimes(&c.confirmed)),
            segmentation: self.watcher.result().map(crate::report::segment::to_json),
        })
    }

    fn summary_line(&self) -> String {
        report::watch::summary_line(
            self.watcher.episodes(),
            self.watcher.events().len(),
            self.watcher.watched().map(|(s, _)| s),
            self.watcher.labels(),
            &[],
            UNIT,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::{run_segment, PenaltyMode};
    use crate::testkit::lqg::Lqg;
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

    fn fixed() -> WatcherSettings {
        let mut s = WatcherSettings::default();
        s.engine.segment.penalty = PenaltyMode::Fixed(1.0);
        s.threads = 1;
        s
    }

    #[test]
    fn events_trace_the_watched_change_points_and_the_sink_ends_with_the_batch_result() {
        let (episodes, gamma) = history();
        let settings = fixed();
        let mut sink = NsSink::new("s", settings.clone(), None, gamma).unwrap();
        let mut shifts = Vec::new();
        for (i, e) in episodes.iter().enumerate() {
            for ev in sink.on_episode(&meta(i), e.clone()).unwrap() {
                assert_eq!(ev.kind, "regime_shift");
                shifts.push(ev);
            }
            let status = sink.status().unwrap();
            if i == 0 {
                assert!(
                    status.message.contains("waiting for more episodes"),
                    "{status:?}"
                );
            } else {
                assert_eq!(status.detail["episodes"], i + 1);
            }
        }
        let batch = run_segment(
            &settings.cost_settings(gamma).build(episodes).unwrap(),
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
            last.message
                .contains(&format!("change points now {} (were", labels.join(", "))),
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
                .starts_with(&format!("regime {k} since {since} (")),
            "{}",
            status.message
        );
        assert!(
            sink.summary_line().contains(&format!(
                "2000–{} ({} ep) phi0 ",
                2000 + cps[0] - 1,
                cps[0]
            )),
            "{}",
            sink.summary_line()
        );
    }

    #[test]
    fn restore_then_continue_equals_an_uninterrupted_run() {
        let (episodes, gamma) = history();
        let mut whole = NsSink::new("s", fixed(), None, gamma).unwrap();
        let mut first = NsSink::new("s", fixed(), None, gamma).unwrap();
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
        let mut second = NsSink::new("s", fixed(), None, gamma).unwrap();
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
            second.watcher().snapshot().unwrap(),
            whole.watcher().snapshot().unwrap()
        );
    }

    #[test]
    fn a_snapshot_made_with_other_settings_or_gamma_is_refused() {
        let (episodes, gamma) = history();
        let mut sink = NsSink::new("s", fixed(), None, gamma).unwrap();
        for (i, e) in episodes.iter().take(4).enumerate() {
            sink.on_episode(&meta(i), e.clone()).unwrap();
        }
        let state = sink.snapshot().unwrap();
        let mut other = fixed();
        other.engine.segment.max_regimes = 5;
        let mut s2 = NsSink::new("s", other, None, gamma).unwrap();
        let err = s2.restore(state.clone()).unwrap_err();
        assert!(matches!(err, Error::Snapshot { .. }), "{err:?}");
        let err = err.to_string();
        assert!(
            err.contains("other settings") && err.contains("K = 10") && err.contains("K = 5"),
            "{err}"
        );
        let mut s3 = NsSink::new("s", fixed(), None, 0.5).unwrap();
        assert!(s3.restore(state.clone()).is_err());
        // threads change no value: accepted
        let mut threads = fixed();
        threads.threads = 2;
        let mut s4 = NsSink::new("s", threads, None, gamma).unwrap();
        s4.restore(state).unwrap();
        assert_eq!(s4.watcher().episodes(), 4);
    }

    #[test]
    fn a_stream_of_discrete_actions_is_refused_with_a_clear_error() {
        let f = NsSinkFactory::new(WatcherSettings::default(), None).unwrap();
        let info = |actions| StreamInfo {
            service: "grid".into(),
            decl: StreamDecl {
                state_dim: 2,
                actions,
                n_features: 2,
                gamma: 0.9,
            },
            feature_names: vec![],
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
        let mut bad = WatcherSettings::default();
        bad.engine.segment.min_len = 0;
        assert!(NsSinkFactory::new(bad, None).is_err());
    }
}
