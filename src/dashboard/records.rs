//! The records of a replay, in the shape the monitor emits them (`{"event", "stream", …}`), so
//! that the hub reads one format whatever plays the history.

use serde_json::{json, Value};

use crate::report;
use crate::search::{ConfirmStatus, RegimeShift};
use crate::watch::record::{ConfirmationFacts, StatusFacts};
use crate::watch::watcher::Update;

fn with(stream: &str, event: &str, mut v: Value) -> Value {
    if !v.is_object() {
        v = json!({ "value": v });
    }
    v["event"] = json!(event);
    v["stream"] = json!(stream);
    v["schema"] = json!(crate::base::RECORD_SCHEMA);
    v
}

/// The stream opens: what plays it, what an episode is, the reward feature names.
pub fn opened(stream: &str, source: &str, unit: &str, feature_names: &[String]) -> Value {
    with(
        stream,
        "stream_open",
        json!({ "source": source, "unit": unit, "feature_names": feature_names }),
    )
}

/// An episode decided: the monitor's `episode` record with the sink's status facts (the
/// watched regime, the loss curve and, with confirmation, the test).
pub fn episode(
    stream: &str,
    update: &Update,
    confirm: Option<&ConfirmStatus>,
    labels: &[String],
) -> Value {
    let mut status = StatusFacts::of(&update.status, labels).with_loss(&update.loss);
    if let Some(c) = confirm {
        status = status.with_confirmation(ConfirmationFacts::new(Some(c), &c.confirmed, 0));
    }
    with(
        stream,
        "episode",
        json!({
            "episode": update.status.episode,
            "label": update.status.label,
            "status": status,
        }),
    )
}

/// Every record of one push, as the monitor emits them: the sink's events (with confirmation its
/// alarms; without, the watcher's provisional shift), then the episode's status line.
pub fn of_push(
    stream: &str,
    update: &Update,
    confirm: Option<&ConfirmStatus>,
    labels: &[String],
    unit: &str,
) -> Vec<Value> {
    let mut out: Vec<Value> = match confirm {
        Some(c) => c.alarms.iter().map(|a| alarm(stream, a, unit)).collect(),
        None => update.event.iter().map(|e| shift(stream, e)).collect(),
    };
    out.push(episode(stream, update, confirm, labels));
    out
}

/// A confirmed alarm (or withdrawal) with its evidence.
pub fn alarm(stream: &str, alarm: &crate::search::Alarm, unit: &str) -> Value {
    let mut v = serde_json::to_value(alarm).unwrap_or_else(|e| json!({ "error": e.to_string() }));
    v["message"] = json!(report::watch::alarm_lines(alarm, unit).trim_end());
    with(stream, "regime_shift", v)
}

/// A provisional shift of the watched segmentation (`--penalty knee`: not a test).
pub fn shift(stream: &str, shift: &RegimeShift) -> Value {
    let v = serde_json::to_value(shift).unwrap_or_else(|e| json!({ "error": e.to_string() }));
    with(stream, "regime_shift", v)
}

/// The end of the history: the whole result (segmentations, answer, intervals).
pub fn result(stream: &str, result: Value) -> Value {
    with(stream, "summary", json!({ "result": result }))
}
