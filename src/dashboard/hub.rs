//! The dashboard's state: what every stream looks like, built from the records the monitor
//! (or a replay) emits, and the feed of changes the pages subscribe to.
//!
//! The engine side hands records over with [`HubSender::send`], which never waits: a bounded
//! channel, `try_send`, and a counter of the records it had to drop (shown in every stream's
//! health; the monitor's own output, snapshots and `NAME/events` are not affected). One
//! applier thread folds the records into [`StreamView`]s under a lock the HTTP handlers only
//! read, and broadcasts one [`Change`] per record; a subscriber that falls behind loses the
//! oldest changes and is told to re-read (`resync`).
//!
//! The hub never computes anything about the math: it keeps what the records say (the sink's
//! status after every episode, its alarms and their evidence, the final summary or result).
//! It reads the watcher's records as their types ([`crate::watch::record`]: [`StatusFacts`],
//! [`RegimeWeights`]), the ones the monitor's sink and a replay build; a record that does not
//! read as its type is logged on its stream, not guessed at.

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, RwLock};
use std::thread;
use std::time::{SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};
use tokio::sync::broadcast;

use crate::watch::record::{RegimeWeights, SinkSummary, StatusFacts};

/// Records the channel from the engine to the hub holds before it drops.
pub const INBOX: usize = 16_384;
/// Changes a subscriber may fall behind by before it is told to re-read.
pub const CHANGES: usize = 1024;
/// Log entries (gaps, incomplete episodes, errors, …) kept per stream (oldest dropped first).
pub const LOG_LIMIT: usize = 1000;
/// Timeline points (one per episode) kept per stream (oldest dropped first).
pub const TIMELINE_LIMIT: usize = 20_000;
/// Episodes the arrival rate is measured over.
const RATE_WINDOW: usize = 20;

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

/// One episode as the watcher saw it when it arrived.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TimelinePoint {
    pub episode: u64,
    pub label: String,
    /// Regimes of the watched (provisional) segmentation, and the label its last one starts at.
    pub regimes: Option<u64>,
    pub since_label: Option<String>,
    /// The current regime's weights ω (`None` when not allowed yet or not identifiable).
    pub weights: Option<Vec<f64>>,
    /// Confirmed change points standing after this episode (labels), with confirmation.
    pub confirmed_labels: Option<Vec<String>>,
    /// Wall-clock arrival, ms since the epoch.
    pub at_ms: u64,
}

/// Something that happened on a stream other than a decided episode.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LogEntry {
    /// The record's `event` (`gap`, `incomplete_episode`, `sink_error`, …).
    pub event: String,
    /// The episode label it is about, if any.
    pub label: Option<String>,
    /// What the record says, in words.
    pub message: String,
    pub at_ms: u64,
}

/// Transport counts of a stream: the monitor's own counters, as its `episode` and `summary`
/// records carry them (they survive a restart), counted up from `gap`, `duplicates`, … records
/// in between.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct Counts {
    pub gaps: u64,
    pub missing_steps: u64,
    pub duplicate_steps: u64,
    pub incomplete_episodes: u64,
    pub invalid_episodes: u64,
    pub malformed_samples: u64,
}

/// Where a stream is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// No producer yet.
    Waiting,
    /// Episodes are arriving.
    Open,
    /// The producer finished (a continuation may follow).
    Ended,
    /// The monitor refused the stream or its sink failed: nothing more is processed.
    Failed,
}

/// Everything the dashboard knows of one stream.
#[derive(Clone, Debug, Serialize)]
pub struct StreamView {
    pub name: String,
    /// `monitor` or `replay`.
    pub source: String,
    pub phase: Phase,
    /// Reward feature names when the source knows them (a replay does; a monitor stream is
    /// declared by its dimensions only, so its features are `ω1 … ωq`).
    pub feature_names: Vec<String>,
    /// What an episode is (`years`, `water years`, `episodes`).
    pub unit: String,
    /// The stream's declaration (`stream_open` record), if any.
    pub decl: Option<Value>,
    pub episodes: u64,
    pub last_label: Option<String>,
    /// The sink's status after the last episode (`status` of the `episode` record): the
    /// watched segmentation, its weights, the loss curve, the confirmation test.
    pub status: Option<StatusFacts>,
    /// Time the last episode took to decide (ms) and the queue behind it.
    pub decision_ms: Option<f64>,
    pub queued: Option<u64>,
    pub timeline: VecDeque<TimelinePoint>,
    /// Every `regime_shift` record (confirmed alarms and withdrawals with their evidence; with
    /// `--penalty knee`, the provisional shifts, marked `confirmed: false`).
    pub alarms: Vec<Value>,
    pub log: VecDeque<LogEntry>,
    pub counts: Counts,
    /// The last `regime_weights` record: the confirmed regimes standing after the last alarm,
    /// with their weights and intervals (the monitor computes them in the background).
    pub confirmed_regimes: Option<RegimeWeights>,
    /// The final summary (`summary` record of the monitor, or the replay's whole result).
    pub summary: Option<Value>,
    pub opened_ms: u64,
    pub last_episode_ms: Option<u64>,
    /// Arrival times (ms) of the last episodes, for the rate.
    #[serde(skip)]
    arrivals: VecDeque<u64>,
}

impl StreamView {
    fn new(name: &str, now: u64) -> Self {
        StreamView {
            name: name.to_string(),
            source: "monitor".into(),
            phase: Phase::Waiting,
            feature_names: Vec::new(),
            unit: "episodes".into(),
            decl: None,
            episodes: 0,
            last_label: None,
            status: None,
            decision_ms: None,
            queued: None,
            timeline: VecDeque::new(),
            alarms: Vec::new(),
            log: VecDeque::new(),
            counts: Counts::default(),
            confirmed_regimes: None,
            summary: None,
            opened_ms: now,
            last_episode_ms: None,
            arrivals: VecDeque::new(),
        }
    }

    /// Episodes per minute over the last arrivals (`None` before two).
    pub fn rate_per_min(&self) -> Option<f64> {
        let (first, last) = (self.arrivals.front()?, self.arrivals.back()?);
        let n = self.arrivals.len();
        (n >= 2 && last > first).then(|| (n - 1) as f64 * 60_000.0 / (last - first) as f64)
    }

    /// The feature names to show: the known ones, or `ω1 … ωq`.
    fn names(&self) -> Vec<String> {
        if !self.feature_names.is_empty() {
            return self.feature_names.clone();
        }
        let q = self
            .decl
            .as_ref()
            .and_then(|d| d["n_features"].as_u64())
            .or_else(|| {
                self.status
                    .as_ref()
                    .and_then(|s| s.regime.as_ref()?.weights.as_ref())
                    .map(|w| w.len() as u64)
            })
            .unwrap_or(0);
        (1..=q).map(|i| format!("ω{i}")).collect()
    }

    /// The last confirmed alarm (or, without confirmation, the last shift).
    fn last_alarm(&self) -> Option<&Value> {
        self.alarms.last()
    }

    /// The health line: lag since the last episode, gaps, rate, dropped records.
    fn health(&self, now: u64, dropped: u64) -> Value {
        json!({
            "lag_s": self.last_episode_ms.map(|t| now.saturating_sub(t) as f64 / 1000.0),
            "rate_per_min": self.rate_per_min(),
            "gaps": self.counts.gaps,
            "missing_steps": self.counts.missing_steps,
            "incomplete_episodes": self.counts.incomplete_episodes,
            "invalid_episodes": self.counts.invalid_episodes,
            "malformed_samples": self.counts.malformed_samples,
            "duplicate_steps": self.counts.duplicate_steps,
            "decision_ms": self.decision_ms,
            "queued": self.queued,
            "dashboard_dropped_records": dropped,
        })
    }

    /// The card of the overview: what the operator balances now, since when, how sure.
    pub fn card(&self, now: u64, dropped: u64) -> Value {
        json!({
            "name": self.name,
            "source": self.source,
            "phase": self.phase,
            "unit": self.unit,
            "feature_names": self.names(),
            "episodes": self.episodes,
            "last_label": self.last_label,
            "current": current_regime(self),
            "last_alarm": self.last_alarm(),
            "alarms": self.alarms.len(),
            "health": self.health(now, dropped),
        })
    }

    /// The whole state (the stream page and `GET /api/streams/NAME`).
    pub fn full(&self, now: u64, dropped: u64) -> Value {
        let mut v =
            serde_json::to_value(self).unwrap_or_else(|e| json!({ "error": e.to_string() }));
        v["feature_names"] = json!(self.names());
        v["card"] = self.card(now, dropped);
        v["health"] = self.health(now, dropped);
        v
    }

    fn push_log(&mut self, entry: LogEntry) {
        if self.log.len() == LOG_LIMIT {
            self.log.pop_front();
        }
        self.log.push_back(entry);
    }
}

/// The current regime as the card shows it: the confirmed one when the sink confirms changes
/// (its start is the last confirmed change; its weights and intervals are known once the
/// stream's result is), and the provisional segmentation's regime beside it.
fn current_regime(v: &StreamView) -> Value {
    let status = v.status.as_ref();
    let provisional = status.map(|s| {
        let r = s.regime.as_ref();
        json!({
            "regimes": s.regimes,
            "since_label": r.map(|r| &r.since_label),
            "weights": r.and_then(|r| r.weights.as_ref()),
            "not_identified": r.map(|r| &r.not_identified),
            "provisional": s.provisional,
        })
    });
    // With confirmation: the regime since the last confirmed change.
    let confirmed = status.and_then(|s| s.confirmation.as_ref()).map(|c| {
        let since = c.confirmed.last().map(|x| json!(x.label));
        // its weights and intervals, once computed for the changes standing now
        let positions: Vec<usize> = c.confirmed.iter().map(|x| x.position).collect();
        let regime = v
            .confirmed_regimes
            .as_ref()
            .filter(|r| r.change_points == positions)
            .and_then(|r| r.regimes.last());
        json!({
            "changes": c.confirmed.len(),
            "since_label": since.unwrap_or_else(|| v.timeline.front().map_or(Value::Null, |p| json!(p.label))),
            "test": c.test,
            "behind": c.behind,
            "regime": regime,
        })
    });
    // The answer's last regime with its interval, once the result is known.
    let answer = v.summary.as_ref().and_then(final_regime);
    json!({ "provisional": provisional, "confirmed": confirmed, "final": answer })
}

/// The last regime of a final result, with its weights and their intervals: a replay's
/// `confirmed.regimes` (or `penalized.regimes`), a monitor summary's `confirmed_regimes`.
fn final_regime(summary: &Value) -> Option<Value> {
    // a monitor's: the ns-girl sink's typed summary
    if let Some(sink) = summary.get("sink").filter(|s| s["sink"] == "ns-girl") {
        let sink = SinkSummary::deserialize(sink).ok()?;
        return sink.confirmed_regimes?.last().map(|r| json!(r));
    }
    // a replay's: its result (`replay --json`)
    let regimes = summary["confirmed"]["regimes"]
        .as_array()
        .or_else(|| summary["penalized"]["regimes"].as_array())?;
    regimes.last().cloned()
}

/// The log entry of a record that does not read as its type ([`crate::watch::record`]).
fn schema_error(event: &str, label: Option<String>, e: &serde_json::Error, now: u64) -> LogEntry {
    LogEntry {
        event: "record_schema_error".into(),
        label,
        message: format!(
            "a `{event}` record does not follow the record schema {} (docs/formats.md): {e}",
            crate::base::RECORD_SCHEMA
        ),
        at_ms: now,
    }
}

/// One change of the hub, as the event feed sends it.
#[derive(Clone, Debug, Serialize)]
pub struct Change {
    pub stream: String,
    /// The record's `event`.
    pub event: String,
    /// The stream's card after the change.
    pub card: Value,
}

/// The state behind the dashboard.
#[derive(Default)]
pub struct HubState {
    streams: BTreeMap<String, StreamView>,
}

impl HubState {
    /// Folds one record (`{"event": …, "stream": …, …}`) into its stream. Records about the
    /// whole monitor (empty `stream`) are ignored. Returns the stream's name.
    pub fn apply(&mut self, record: &Value, now: u64) -> Option<String> {
        let stream = record["stream"].as_str().filter(|s| !s.is_empty())?;
        let event = record["event"].as_str().unwrap_or("");
        let v = self
            .streams
            .entry(stream.to_string())
            .or_insert_with(|| StreamView::new(stream, now));
        let label = record["label"].as_str().map(str::to_string);
        if let Some(c) = record
            .get("counters")
            .and_then(|c| Counts::deserialize(c).ok())
        {
            v.counts = c;
        }
        match event {
            "waiting" => v.phase = Phase::Waiting,
            "stream_open" => {
                v.phase = Phase::Open;
                v.decl = record.get("decl").cloned();
                if let Some(s) = record["source"].as_str() {
                    v.source = s.to_string();
                }
                if let Some(u) = record["unit"].as_str() {
                    v.unit = u.to_string();
                }
                if let Some(names) = record["feature_names"].as_array() {
                    v.feature_names = names
                        .iter()
                        .filter_map(|n| n.as_str().map(str::to_string))
                        .collect();
                }
            }
            "episode" => {
                v.phase = Phase::Open;
                v.episodes = record["episode"].as_u64().map_or(v.episodes + 1, |e| e + 1);
                v.last_label = label.clone();
                v.status = match record.get("status") {
                    None | Some(Value::Null) => None,
                    Some(s) => match StatusFacts::deserialize(s) {
                        Ok(s) => Some(s),
                        Err(e) => {
                            v.push_log(schema_error("episode", label.clone(), &e, now));
                            None
                        }
                    },
                };
                v.decision_ms = record["decision_ns"].as_f64().map(|ns| ns / 1e6);
                v.queued = record["queued"].as_u64();
                v.last_episode_ms = Some(now);
                if v.arrivals.len() == RATE_WINDOW {
                    v.arrivals.pop_front();
                }
                v.arrivals.push_back(now);
                let s = v.status.as_ref();
                let regime = s.and_then(|s| s.regime.as_ref());
                let confirmed_labels = s
                    .and_then(|s| s.confirmation.as_ref())
                    .map(|c| c.confirmed.iter().map(|x| x.label.clone()).collect());
                if v.timeline.len() == TIMELINE_LIMIT {
                    v.timeline.pop_front();
                }
                v.timeline.push_back(TimelinePoint {
                    episode: record["episode"].as_u64().unwrap_or(v.episodes - 1),
                    label: label.unwrap_or_default(),
                    regimes: s.and_then(|s| s.regimes).map(|k| k as u64),
                    since_label: regime.map(|r| r.since_label.clone()),
                    weights: regime.and_then(|r| r.weights.clone()),
                    confirmed_labels,
                    at_ms: now,
                });
            }
            "regime_shift" => v.alarms.push(record.clone()),
            "regime_weights" => match RegimeWeights::deserialize(record) {
                Ok(w) => v.confirmed_regimes = Some(w),
                Err(e) => v.push_log(schema_error("regime_weights", label, &e, now)),
            },
            "summary" => {
                // a replay sends its whole result; a monitor its counters and the sink's summary
                v.summary = Some(match record.get("result") {
                    Some(r) => r.clone(),
                    None => {
                        let mut m = record.as_object().cloned().unwrap_or_default();
                        m.remove("event");
                        m.remove("stream");
                        Value::Object(m)
                    }
                });
                v.phase = Phase::Ended;
            }
            other => {
                match other {
                    "gap" => {
                        v.counts.gaps += 1;
                        v.counts.missing_steps += record["missing_steps"].as_u64().unwrap_or(0);
                    }
                    "duplicates" => {
                        v.counts.duplicate_steps += record["steps"].as_u64().unwrap_or(0)
                    }
                    "incomplete_episode" => v.counts.incomplete_episodes += 1,
                    "invalid_episode" => v.counts.invalid_episodes += 1,
                    "malformed_sample" => v.counts.malformed_samples += 1,
                    "stream_end" => v.phase = Phase::Ended,
                    "stream_refused" | "sink_error" => v.phase = Phase::Failed,
                    _ => {}
                }
                let message = record["message"]
                    .as_str()
                    .or(record["reason"].as_str())
                    .or(record["error"].as_str())
                    .map_or_else(|| other.replace('_', " "), str::to_string);
                v.push_log(LogEntry {
                    event: other.to_string(),
                    label,
                    message,
                    at_ms: now,
                });
            }
        }
        Some(stream.to_string())
    }

    /// The streams, by name.
    pub fn streams(&self) -> impl Iterator<Item = &StreamView> {
        self.streams.values()
    }

    /// One stream.
    pub fn stream(&self, name: &str) -> Option<&StreamView> {
        self.streams.get(name)
    }
}

struct Shared {
    state: RwLock<HubState>,
    changes: broadcast::Sender<Arc<str>>,
    dropped: AtomicU64,
    applied: AtomicU64,
}

/// The dashboard's state and its feed of changes; cheap to clone (one shared state).
#[derive(Clone)]
pub struct Hub {
    shared: Arc<Shared>,
}

/// The engine's side of the hub: [`HubSender::send`] never waits.
#[derive(Clone)]
pub struct HubSender {
    tx: crossbeam_channel::Sender<Value>,
    shared: Arc<Shared>,
}

impl HubSender {
    /// Hands one record to the hub; when the hub is `INBOX` records behind, the record is
    /// dropped and counted (shown in every stream's health) instead of waiting.
    pub fn send(&self, record: Value) {
        if self.tx.try_send(record).is_err() {
            self.shared.dropped.fetch_add(1, Ordering::Relaxed);
        }
    }
}

impl Hub {
    /// A hub with its applier thread; the thread ends when every [`HubSender`] is dropped.
    pub fn start() -> (Hub, HubSender) {
        let (changes, _) = broadcast::channel(CHANGES);
        let shared = Arc::new(Shared {
            state: RwLock::new(HubState::default()),
            changes,
            dropped: AtomicU64::new(0),
            applied: AtomicU64::new(0),
        });
        let (tx, rx) = crossbeam_channel::bounded::<Value>(INBOX);
        let hub = Hub {
            shared: Arc::clone(&shared),
        };
        let applier = hub.clone();
        let _ = thread::Builder::new()
            .name("regimewatch-dashboard-hub".into())
            .spawn(move || {
                for record in rx {
                    applier.apply(&record);
                }
            });
        (hub, HubSender { tx, shared })
    }

    /// Applies one record now (the applier thread's job; tests call it directly).
    pub fn apply(&self, record: &Value) {
        let now = now_ms();
        let dropped = self.dropped();
        let change = {
            let mut state = match self.shared.state.write() {
                Ok(s) => s,
                Err(poisoned) => poisoned.into_inner(),
            };
            state.apply(record, now).and_then(|name| {
                let view = state.stream(&name)?;
                Some(Change {
                    stream: name.clone(),
                    event: record["event"].as_str().unwrap_or("").to_string(),
                    card: view.card(now, dropped),
                })
            })
        };
        self.shared.applied.fetch_add(1, Ordering::Release);
        if let Some(c) = change {
            if let Ok(text) = serde_json::to_string(&c) {
                // no subscriber is not an error
                let _ = self.shared.changes.send(Arc::from(text));
            }
        }
    }

    /// Records dropped because the hub was behind.
    pub fn dropped(&self) -> u64 {
        self.shared.dropped.load(Ordering::Relaxed)
    }

    /// Records applied so far.
    pub fn applied(&self) -> u64 {
        self.shared.applied.load(Ordering::Acquire)
    }

    /// A new subscriber to the changes.
    pub fn subscribe(&self) -> broadcast::Receiver<Arc<str>> {
        self.shared.changes.subscribe()
    }

    /// Reads the state.
    pub fn read<T>(&self, f: impl FnOnce(&HubState) -> T) -> T {
        let state = match self.shared.state.read() {
            Ok(s) => s,
            Err(poisoned) => poisoned.into_inner(),
        };
        f(&state)
    }

    /// Every stream's card.
    pub fn cards(&self) -> Value {
        let (now, dropped) = (now_ms(), self.dropped());
        self.read(|s| Value::Array(s.streams().map(|v| v.card(now, dropped)).collect()))
    }

    /// One stream's whole state, if the hub knows it.
    pub fn stream_json(&self, name: &str) -> Option<Value> {
        let (now, dropped) = (now_ms(), self.dropped());
        self.read(|s| s.stream(name).map(|v| v.full(now, dropped)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode(stream: &str, i: u64, label: &str, since: &str, weights: [f64; 2]) -> Value {
        json!({
            "event": "episode", "stream": stream, "episode": i, "label": label,
            "decision_ns": 2_000_000, "queued": 0,
            "status": { "episodes": i + 1, "regimes": 1, "since": 0, "since_label": since,
                        "weights": weights, "cost": 1.0, "change_points": [],
                        "change_labels": [], "penalty": 0.5, "loss": [1.0, 0.5] },
        })
    }

    #[test]
    fn records_fold_into_the_stream_view() {
        let mut h = HubState::default();
        assert_eq!(
            h.apply(
                &json!({"event": "stale_resources_cleaned", "stream": ""}),
                0
            ),
            None
        );
        h.apply(&json!({"event": "waiting", "stream": "a"}), 0);
        assert_eq!(h.stream("a").unwrap().phase, Phase::Waiting);
        h.apply(
            &json!({"event": "stream_open", "stream": "a", "decl": {"n_features": 2}}),
            10,
        );
        for i in 0..3 {
            h.apply(
                &episode("a", i, &format!("{}", 2000 + i), "2000", [0.25, 0.75]),
                1000 * (i + 1),
            );
        }
        h.apply(&json!({"event": "gap", "stream": "a", "missing_steps": 7, "expected_seq": 1, "got_seq": 8}), 3500);
        h.apply(
            &json!({"event": "regime_shift", "stream": "a", "confirmed": true, "kind": "appeared",
                        "label": "2002", "change_label": "2001"}),
            3600,
        );
        let v = h.stream("a").unwrap();
        assert_eq!((v.episodes, v.last_label.as_deref()), (3, Some("2002")));
        assert_eq!(v.timeline.len(), 3);
        assert_eq!(v.timeline[2].weights, Some(vec![0.25, 0.75]));
        assert_eq!(v.counts.gaps, 1);
        assert_eq!(v.counts.missing_steps, 7);
        assert_eq!(v.log.len(), 1);
        assert_eq!(v.alarms.len(), 1);
        assert_eq!(v.decision_ms, Some(2.0));
        // 3 arrivals 1 s apart: 2 intervals in 2 s = 60 per minute
        assert_eq!(v.rate_per_min(), Some(60.0));
        let card = v.card(4000, 0);
        assert_eq!(
            card["feature_names"],
            json!(["ω1", "ω2"]),
            "names from the declaration"
        );
        assert_eq!(card["health"]["lag_s"], json!(1.0));
        assert_eq!(card["current"]["provisional"]["since_label"], "2000");
        assert_eq!(card["last_alarm"]["change_label"], "2001");
        // the monitor's own counters, when a record carries them, are the counts (a restarted
        // monitor's include what came before the restart)
        let mut e = episode("b", 0, "2000", "2000", [0.5, 0.5]);
        e["counters"] = json!({"episodes": 9, "gaps": 2, "missing_steps": 30, "samples": 1});
        h.apply(&e, 0);
        assert_eq!(
            (
                h.stream("b").unwrap().counts.gaps,
                h.stream("b").unwrap().counts.missing_steps
            ),
            (2, 30)
        );
        h.apply(&json!({"event": "summary", "stream": "a", "counters": {}, "sink": {
            "sink": "ns-girl", "episodes": 3, "labels": ["2000", "2001", "2002"],
            "regime_shifts": 0, "confirmed_alarms": [], "confirmed_change_points": [],
            "segmentation": null,
            "confirmed_regimes": [{"start": 0, "end": 2, "start_label": "2000", "end_label": "2002",
                                   "weights": [0.2, 0.8], "weights_ci": [[0.1, 0.3], [0.7, 0.9]]}]}}), 5000);
        let v = h.stream("a").unwrap();
        assert_eq!(v.phase, Phase::Ended);
        // (the confirmed regime of a `regime_weights` record is tested below)
        assert_eq!(
            v.card(5000, 0)["current"]["final"]["weights_ci"],
            json!([[0.1, 0.3], [0.7, 0.9]]),
            "the final regime's interval, once known"
        );
    }

    #[test]
    fn the_confirmed_regime_gets_its_weights_when_they_match_the_changes_standing() {
        let mut h = HubState::default();
        let status = |changes: Value| {
            json!({"event": "episode", "stream": "w", "episode": 5, "label": "1995",
                   "status": {"episodes": 6, "regimes": 2, "since": 3, "since_label": "1993",
                              "weights": [0.5, 0.5], "cost": 1.0, "change_points": [3],
                              "change_labels": ["1993"], "penalty": 0.5, "provisional": true,
                              "confirmation": {"confirmed": changes, "behind": 0, "test": null,
                                               "candidates": []}}})
        };
        h.apply(
            &status(json!([{"position": 3, "label": "1993", "confirmed_at": 5, "missing": 0}])),
            0,
        );
        h.apply(
            &json!({"event": "regime_weights", "stream": "w", "change_points": [3],
                        "change_labels": ["1993"],
                        "regimes": [{"start": 0, "end": 2, "start_label": "1990",
                                     "end_label": "1992", "weights": [1.0, 0.0]},
                                    {"start": 3, "end": 5, "start_label": "1993",
                                     "end_label": "1995", "weights": [0.2, 0.8],
                                     "weights_ci": [[0.1, 0.3], [0.7, 0.9]]}]}),
            1,
        );
        let card = h.stream("w").unwrap().card(2, 0);
        assert_eq!(card["current"]["confirmed"]["since_label"], "1993");
        assert_eq!(
            card["current"]["confirmed"]["regime"]["weights_ci"],
            json!([[0.1, 0.3], [0.7, 0.9]])
        );
        // a change withdrawn since: those weights no longer describe the regime standing
        h.apply(&status(json!([])), 3);
        let card = h.stream("w").unwrap().card(4, 0);
        assert_eq!(card["current"]["confirmed"]["regime"], Value::Null);
    }

    #[test]
    fn a_record_that_does_not_follow_the_schema_is_logged_not_guessed_at() {
        let mut h = HubState::default();
        h.apply(
            &json!({"event": "episode", "stream": "x", "episode": 0, "label": "1990",
                    "status": {"regimes": "two"}}),
            0,
        );
        let v = h.stream("x").unwrap();
        assert_eq!(v.status, None);
        let entry = v.log.back().expect("a log entry");
        assert_eq!(entry.event, "record_schema_error");
        assert!(
            entry.message.contains("record schema 1"),
            "{}",
            entry.message
        );
    }

    #[test]
    fn logs_and_timelines_are_bounded() {
        let mut h = HubState::default();
        for i in 0..(LOG_LIMIT as u64 + 5) {
            h.apply(
                &json!({"event": "malformed_sample", "stream": "b", "seq": i, "reason": "x"}),
                i,
            );
        }
        let v = h.stream("b").unwrap();
        assert_eq!(v.log.len(), LOG_LIMIT);
        assert_eq!(v.counts.malformed_samples, LOG_LIMIT as u64 + 5);
    }

    #[test]
    fn a_failed_stream_says_so() {
        let mut h = HubState::default();
        h.apply(
            &json!({"event": "sink_error", "stream": "c", "label": "1990", "error": "boom"}),
            0,
        );
        let v = h.stream("c").unwrap();
        assert_eq!(v.phase, Phase::Failed);
        assert_eq!(v.log[0].message, "boom");
    }

    #[test]
    fn a_full_inbox_drops_and_counts_instead_of_waiting() {
        // A sender whose applier never runs: the inbox fills, then every send is counted.
        let (changes, _) = broadcast::channel(4);
        let shared = Arc::new(Shared {
            state: RwLock::new(HubState::default()),
            changes,
            dropped: AtomicU64::new(0),
            applied: AtomicU64::new(0),
        });
        let (tx, _rx) = crossbeam_channel::bounded(2);
        let sender = HubSender {
            tx,
            shared: Arc::clone(&shared),
        };
        for i in 0..5 {
            sender.send(json!({"event": "episode", "stream": "d", "episode": i}));
        }
        assert_eq!(shared.dropped.load(Ordering::Relaxed), 3);
    }
}
