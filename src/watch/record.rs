//! What the watcher says, as typed records: built once here, used by every producer and every
//! reader of them.
//!
//! The monitor's sink (`sinks::ns_girl`, feature `transport`) and a replay's dashboard feed
//! (`dashboard::records`, feature `dashboard`) build the same types from the same watcher and confirmer,
//! the monitor's JSON lines and `NAME/events` carry them, and the dashboard's hub reads them
//! back as these types (not by key strings). Their JSON is documented in docs/formats.md,
//! "Records", under the version [`crate::base::RECORD_SCHEMA`], which every record carries as
//! `schema`.
//!
//! | record (`event`) | facts | built by |
//! |---|---|---|
//! | `episode` (its `status`) | [`StatusFacts`]: the watched regime, the loss curve, the confirmation | [`StatusFacts::of`] |
//! | `regime_shift`, confirmed | [`crate::search::Alarm`] (an appeared or withdrawn change with its evidence) | the confirmer |
//! | `regime_shift`, provisional | [`crate::search::RegimeShift`] | the watcher |
//! | `regime_weights` | [`RegimeWeights`]: the confirmed regimes standing, their weights and intervals | [`RegimeWeights::new`] |
//! | `summary` (its `sink`) | [`SinkSummary`]: episodes, labels, alarms, the confirmed regimes, the segmentation | the monitor's sink |

use serde::{Deserialize, Serialize};

use crate::fit::WeightIntervals;
use crate::search::confirm::{Candidate, ConfirmedChange};
use crate::search::{ChangeTest, ConfirmStatus};
use crate::watch::watcher::Status;

/// The label of position `i`, when one is known.
fn label_of(labels: &[String], i: usize) -> Option<String> {
    labels.get(i).cloned()
}

/// The regime the watched segmentation puts the newest episode in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegimeFacts {
    /// Its first episode (position) and label.
    pub since: usize,
    pub since_label: String,
    /// Its weights (`None`: the cost fits none, the interval is not allowed, or its episodes
    /// do not identify them).
    pub weights: Option<Vec<f64>>,
    /// Why its episodes do not identify the weights (absent when they do).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub not_identified: Vec<String>,
    /// C(since, newest episode) (`None` when not finite).
    pub cost: Option<f64>,
    /// The watched change points and their labels.
    pub change_points: Vec<usize>,
    pub change_labels: Vec<String>,
    /// The penalty β in force (`None` when a fixed number of regimes is watched).
    pub penalty: Option<f64>,
}

/// The confirmation facts of an episode: the last test, the confirmed changes standing, the
/// candidates, and how many episodes the confirmation is behind the watcher.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConfirmationFacts {
    pub test: Option<ChangeTest>,
    pub confirmed: Vec<ConfirmedChange>,
    pub candidates: Option<Vec<Candidate>>,
    pub behind: usize,
}

impl ConfirmationFacts {
    /// From the confirmer's last status (`None` before its first episode), the confirmed
    /// changes standing and the episodes still queued for it.
    pub fn new(last: Option<&ConfirmStatus>, confirmed: &[ConfirmedChange], behind: usize) -> Self {
        ConfirmationFacts {
            test: last.and_then(|c| c.test.clone()),
            confirmed: confirmed.to_vec(),
            candidates: last.map(|c| c.candidates.clone()),
            behind,
        }
    }
}

/// What the watcher knows after an episode: the `status` of an `episode` record.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StatusFacts {
    /// Episodes pushed so far.
    pub episodes: usize,
    /// Regimes of the watched segmentation (`None` while none is allowed yet).
    pub regimes: Option<usize>,
    /// The current regime (absent while none is allowed yet).
    #[serde(flatten)]
    pub regime: Option<RegimeFacts>,
    /// The loss curve: the optimal total cost for k = 1..=K (`None` where infeasible).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<Vec<Option<f64>>>,
    /// With confirmation, the watcher's regime is provisional: only the confirmer's alarms
    /// are findings.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub provisional: bool,
    /// With confirmation: its facts.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confirmation: Option<ConfirmationFacts>,
}

impl StatusFacts {
    /// Before any episode.
    pub fn empty() -> Self {
        StatusFacts {
            episodes: 0,
            regimes: None,
            regime: None,
            loss: None,
            provisional: false,
            confirmation: None,
        }
    }

    /// The facts of the watcher's `status` (labels of the episodes pushed, for the change
    /// points).
    pub fn of(status: &Status, labels: &[String]) -> Self {
        StatusFacts {
            episodes: status.episode + 1,
            regimes: status.regime.as_ref().map(|r| r.regimes),
            regime: status.regime.as_ref().map(|r| RegimeFacts {
                since: r.since_episode,
                since_label: r.since_label.clone(),
                weights: r.weights.clone(),
                not_identified: r.not_identified.clone(),
                cost: Some(r.cost).filter(|c| c.is_finite()),
                change_points: r.change_points.clone(),
                change_labels: r
                    .change_points
                    .iter()
                    .map(|&c| crate::watch::watcher::label(labels, c))
                    .collect(),
                penalty: status.penalty,
            }),
            loss: None,
            provisional: false,
            confirmation: None,
        }
    }

    /// With the loss curve.
    pub fn with_loss(mut self, loss: &[Option<f64>]) -> Self {
        self.loss = Some(loss.iter().map(|x| x.filter(|v| v.is_finite())).collect());
        self
    }

    /// With confirmation (the watcher's answer is then provisional).
    pub fn with_confirmation(mut self, confirmation: ConfirmationFacts) -> Self {
        self.provisional = true;
        self.confirmation = Some(confirmation);
        self
    }
}

/// One confirmed regime standing after an alarm, with the weights the watched cost fits on its
/// episodes and their bootstrap intervals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConfirmedRegime {
    /// First and last episode (positions, inclusive) and their labels.
    pub start: usize,
    pub end: usize,
    pub start_label: Option<String>,
    pub end_label: Option<String>,
    /// `None`: the cost fits no weights, the interval is not allowed, or its episodes do not
    /// identify them.
    pub weights: Option<Vec<f64>>,
    /// Why the regime's episodes do not identify the weights (absent when they do).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub not_identified: Vec<String>,
    /// The intervals of the weights and how they were obtained, when the bootstrap ran.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_ci: Option<Vec<[f64; 2]>>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub uncertainty: Option<WeightIntervals>,
    /// Why there are no intervals, when the bootstrap failed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weights_ci_note: Option<String>,
}

impl ConfirmedRegime {
    /// The regime `start..=end` with its `weights` (shown only when `not_identified` is
    /// empty) and the bootstrap's outcome.
    pub fn new(
        (start, end): (usize, usize),
        labels: &[String],
        (weights, not_identified): (Option<Vec<f64>>, Vec<String>),
        intervals: Result<&WeightIntervals, String>,
    ) -> Self {
        let shown = not_identified.is_empty();
        let (weights_ci, uncertainty, weights_ci_note) = match intervals {
            Ok(u) if shown => (Some(u.intervals.clone()), Some(u.clone()), None),
            Ok(_) => (None, None, None),
            Err(why) => (None, None, Some(why)),
        };
        let weights = weights.filter(|_| shown);
        ConfirmedRegime {
            start,
            end,
            start_label: label_of(labels, start),
            end_label: label_of(labels, end),
            weights,
            not_identified,
            weights_ci,
            uncertainty,
            weights_ci_note,
        }
    }
}

/// The `regime_weights` record: the confirmed regimes standing after an alarm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RegimeWeights {
    /// The confirmed change points (positions) and their labels.
    pub change_points: Vec<usize>,
    pub change_labels: Vec<Option<String>>,
    pub regimes: Vec<ConfirmedRegime>,
}

impl RegimeWeights {
    /// The regimes between the confirmed change points `positions`.
    pub fn new(positions: &[usize], labels: &[String], regimes: Vec<ConfirmedRegime>) -> Self {
        RegimeWeights {
            change_points: positions.to_vec(),
            change_labels: positions.iter().map(|&p| label_of(labels, p)).collect(),
            regimes,
        }
    }
}

/// The ns-girl sink's final summary (the `sink` field of the monitor's `summary` record).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SinkSummary {
    /// The sink's name (`ns-girl`).
    pub sink: String,
    /// Episodes decided, and the label of each in order (an episode lost or processed twice
    /// would show here).
    pub episodes: usize,
    pub labels: Vec<String>,
    /// Provisional regime shifts of the watched segmentation.
    pub regime_shifts: usize,
    /// With confirmation: the confirmed alarms, the confirmed change points standing, and the
    /// regimes between them with their weights and intervals.
    pub confirmed_alarms: Option<Vec<crate::search::Alarm>>,
    pub confirmed_change_points: Option<Vec<usize>>,
    pub confirmed_regimes: Option<Vec<ConfirmedRegime>>,
    /// The `segment --json` object of the watcher's result (docs/search.md).
    pub segmentation: Option<serde_json::Value>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn status_facts_read_back_as_written_with_and_without_a_regime() {
        let empty = StatusFacts::empty();
        let v = serde_json::to_value(&empty).unwrap();
        assert_eq!(v, serde_json::json!({ "episodes": 0, "regimes": null }));
        assert_eq!(serde_json::from_value::<StatusFacts>(v).unwrap(), empty);
        let full = StatusFacts {
            episodes: 5,
            regimes: Some(2),
            regime: Some(RegimeFacts {
                since: 3,
                since_label: "1990".into(),
                weights: Some(vec![0.25, 0.75]),
                not_identified: Vec::new(),
                cost: None,
                change_points: vec![3],
                change_labels: vec!["1990".into()],
                penalty: Some(1.5),
            }),
            loss: Some(vec![Some(2.0), None]),
            provisional: true,
            confirmation: Some(ConfirmationFacts::new(None, &[], 1)),
        };
        let v = serde_json::to_value(&full).unwrap();
        // flat, as the page reads it
        assert_eq!(v["since_label"], "1990");
        assert_eq!(v["cost"], serde_json::Value::Null);
        assert_eq!(v["confirmation"]["behind"], 1);
        assert_eq!(serde_json::from_value::<StatusFacts>(v).unwrap(), full);
    }
}
