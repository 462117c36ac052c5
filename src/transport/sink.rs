//! The seam between transport and math: what the monitor hands each completed episode to.
//!
//! The monitor runs one [`EpisodeSink`] per stream on its solver thread. The incremental
//! NS-Σ-GIRL engine implements this trait (it pushes the episode, updates its DP table and
//! returns `regime_shift` events); the transport knows nothing of what the sink computes. Its
//! state goes into the snapshot as JSON after every episode, so a restarted monitor resumes
//! where it stopped.
//!
//! [`CountingSink`] counts the episodes and checks their order and contents (a digest per
//! episode). It is the transport's own test and benchmark sink, not the product.

use serde::{Deserialize, Serialize};

use super::decl::StreamDecl;
use super::payload::fnv1a;
use crate::data::{Actions, Episode};
use crate::error::{Error, Result};

/// The stream a sink serves.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StreamInfo {
    /// The iceoryx2 service name.
    pub service: String,
    /// Its declared dimensions and discount.
    pub decl: StreamDecl,
    /// The reward features' names, when the producer declared them (else empty).
    #[serde(default)]
    pub feature_names: Vec<String>,
}

/// Where an episode sits in its stream.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct EpisodeMeta {
    /// Episode index in the producer's history.
    pub index: u64,
    /// Its label (e.g. the year).
    pub label: String,
    /// Sequence number of its first step.
    pub first_seq: u64,
}

/// Something a sink concluded, e.g. a `regime_shift`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SinkEvent {
    /// What happened, one snake_case word (`regime_shift`): the `event` field of the JSON line.
    pub kind: String,
    /// One human line saying it.
    pub message: String,
    /// The facts, a JSON object merged into the JSON line.
    pub detail: serde_json::Value,
    /// The episode the event is about when it is not the one just handed to the sink (a sink
    /// that concludes in the background reports it later); `None`: the current episode.
    #[serde(default)]
    pub about: Option<EpisodeMeta>,
}

/// Where a sink stands after an episode, shown in the episode's status line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SinkStatus {
    /// One short human phrase (appended to the status line).
    pub message: String,
    /// The facts, a JSON object (the `status` field of the JSON line).
    pub detail: serde_json::Value,
}

/// Receives the completed episodes of one stream, in order.
pub trait EpisodeSink: Send {
    /// Takes the next episode and returns what it concluded (possibly nothing).
    fn on_episode(&mut self, meta: &EpisodeMeta, episode: Episode) -> Result<Vec<SinkEvent>>;
    /// Where the sink stands after its last episode (default: nothing to say).
    fn status(&self) -> Option<SinkStatus> {
        None
    }
    /// The state to restore after a restart (written atomically after every episode).
    fn snapshot(&self) -> Result<serde_json::Value>;
    /// Restores a state made by [`EpisodeSink::snapshot`].
    fn restore(&mut self, state: serde_json::Value) -> Result<()>;
    /// Called once when the stream ends, before [`EpisodeSink::summary`]: a sink that works in
    /// the background finishes and returns what it still has to report (default: nothing).
    fn finish(&mut self) -> Result<Vec<SinkEvent>> {
        Ok(Vec::new())
    }
    /// The final result, printed in the monitor's summary (e.g. the segmentation).
    fn summary(&self) -> serde_json::Value;
    /// The final result as one human phrase (default: the summary's JSON).
    fn summary_line(&self) -> String {
        self.summary().to_string()
    }
}

/// Makes the sink of each stream.
pub trait SinkFactory: Send + Sync {
    /// Name shown in the status (`count`, `ns-girl`, …).
    fn name(&self) -> &str;
    /// A fresh sink for `stream`.
    fn create(&self, stream: &StreamInfo) -> Result<Box<dyn EpisodeSink>>;
}

/// A digest of an episode's contents (FNV-1a over the bit patterns of its dimensions, states,
/// actions and features): equal digests mean the episode arrived intact.
pub fn episode_digest(e: &Episode) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325;
    h = fnv1a(h, &(e.state_dim() as u64).to_le_bytes());
    h = fnv1a(h, &(e.n_features() as u64).to_le_bytes());
    for x in e.states().iter().chain(e.all_features()) {
        h = fnv1a(h, &x.to_bits().to_le_bytes());
    }
    match e.actions() {
        Actions::Continuous { values, .. } => {
            for x in values {
                h = fnv1a(h, &x.to_bits().to_le_bytes());
            }
        }
        Actions::Discrete { values, .. } => {
            for &a in values {
                h = fnv1a(h, &(a as u64).to_le_bytes());
            }
        }
    }
    h
}

/// One episode as the [`CountingSink`] saw it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct SeenEpisode {
    pub index: u64,
    pub label: String,
    pub first_seq: u64,
    pub steps: usize,
    pub digest: u64,
}

/// Counts episodes and records a digest of each; reports an `order_violation` when an episode
/// index does not follow the previous one. For tests and benchmarks of the transport.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct CountingSink {
    pub seen: Vec<SeenEpisode>,
    pub steps: u64,
}

impl EpisodeSink for CountingSink {
    fn on_episode(&mut self, meta: &EpisodeMeta, episode: Episode) -> Result<Vec<SinkEvent>> {
        let mut events = Vec::new();
        if let Some(last) = self.seen.last() {
            if meta.index != last.index + 1 {
                events.push(SinkEvent {
                    kind: "order_violation".into(),
                    message: format!("episode {} follows episode {}", meta.index, last.index),
                    detail: serde_json::json!({ "previous": last.index, "index": meta.index }),
                    about: None,
                });
            }
        }
        self.steps += episode.len() as u64;
        self.seen.push(SeenEpisode {
            index: meta.index,
            label: meta.label.clone(),
            first_seq: meta.first_seq,
            steps: episode.len(),
            digest: episode_digest(&episode),
        });
        Ok(events)
    }

    fn snapshot(&self) -> Result<serde_json::Value> {
        serde_json::to_value(self).map_err(|e| Error::Serialize {
            what: "the counting sink state".into(),
            detail: e.to_string(),
        })
    }

    fn restore(&mut self, state: serde_json::Value) -> Result<()> {
        *self = serde_json::from_value(state).map_err(|e| Error::Snapshot {
            what: "counting sink snapshot".into(),
            detail: format!("does not parse: {e}"),
        })?;
        Ok(())
    }

    fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "sink": "count",
            "episodes": self.seen.len(),
            "steps": self.steps,
            "seen": self.seen,
        })
    }
}

/// Makes [`CountingSink`]s.
pub struct CountingSinkFactory;

impl SinkFactory for CountingSinkFactory {
    fn name(&self) -> &str {
        "count"
    }

    fn create(&self, _stream: &StreamInfo) -> Result<Box<dyn EpisodeSink>> {
        Ok(Box::new(CountingSink::default()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_counting_sink_refuses_a_snapshot_that_does_not_parse() {
        let mut sink = CountingSink::default();
        let state = sink.snapshot().unwrap();
        assert!(sink.restore(state).is_ok());
        match sink.restore(serde_json::json!("not a sink")).unwrap_err() {
            Error::Snapshot { what, detail } => {
                assert_eq!(what, "counting sink snapshot");
                assert!(detail.starts_with("does not parse"), "{detail}");
            }
            other => panic!("expected Error::Snapshot, got {other:?}"),
        }
    }
}
