//! One typed record for what the watcher says (`regimewatch::watch::record`): a replay (the
//! dashboard's feed of `regimewatch replay`) and the monitor's sink emit equal records for the
//! same history — the status after every episode, every confirmed alarm, and the final status —
//! and every record reads back as its type.

use regimewatch::dashboard::records;
use regimewatch::search::ConfirmSettings;
use regimewatch::simulators::lqg::Lqg;
use regimewatch::sinks::ns_girl::NsSink;
use regimewatch::transport::sink::{EpisodeMeta, EpisodeSink};
use regimewatch::watch::record::StatusFacts;
use regimewatch::watch::replay::{replay_years, ReplaySettings};
use regimewatch::watch::watcher::WatcherSettings;
use serde_json::Value;

/// 12 LQG episodes optimal for ω = (0.9, 0.1), then 12 for ω = (0.1, 0.9).
fn history() -> (regimewatch::data::Dataset, Vec<i32>) {
    let lqg = Lqg::scalar();
    let mut data: Option<regimewatch::data::Dataset> = None;
    for (i, w) in [[0.9, 0.1], [0.1, 0.9]].iter().enumerate() {
        let k = lqg.optimal_gain(w).unwrap();
        let d = lqg.simulate(&k, 12, 7 + i as u64);
        match &mut data {
            None => data = Some(d),
            Some(all) => all.episodes.extend(d.episodes),
        }
    }
    let data = data.unwrap();
    let years = (0..data.episodes.len() as i32).map(|i| 2000 + i).collect();
    (data, years)
}

fn meta(i: usize, year: i32) -> EpisodeMeta {
    EpisodeMeta {
        index: i as u64,
        label: year.to_string(),
        first_seq: 0,
    }
}

/// The replay's records of every push, in order.
fn replay_records(settings: &ReplaySettings) -> (Vec<Vec<Value>>, Vec<String>) {
    let (data, years) = history();
    let labels: Vec<String> = years.iter().map(i32::to_string).collect();
    let mut out = Vec::new();
    let mut seen = Vec::new();
    replay_years(&data, &years, "lqg", settings, |u, c| {
        seen.push(u.status.label.clone());
        out.push(records::of_push("s", u, c, &seen, "ep"));
    })
    .unwrap();
    (out, labels)
}

fn watcher() -> WatcherSettings {
    WatcherSettings {
        threads: 1,
        ..WatcherSettings::default()
    }
}

fn without(mut v: Value, keys: &[&str]) -> Value {
    for k in keys {
        v.as_object_mut().unwrap().remove(*k);
    }
    v
}

#[test]
fn without_confirmation_replay_and_monitor_say_the_same_after_every_episode() {
    let settings = ReplaySettings {
        watcher: watcher(),
        bootstrap: None,
        confirm: None,
        ..ReplaySettings::default()
    };
    let (replayed, _) = replay_records(&settings);
    let (data, years) = history();
    let mut sink = NsSink::new("s", watcher(), None, data.gamma).unwrap();
    for (i, (e, y)) in data.episodes.iter().zip(&years).enumerate() {
        let events = sink.on_episode(&meta(i, *y), e.clone()).unwrap();
        let status = sink.status().unwrap().detail;
        let here = &replayed[i];
        let episode = here.last().unwrap();
        assert_eq!(episode["event"], "episode");
        assert_eq!(episode["schema"], regimewatch::base::RECORD_SCHEMA);
        assert_eq!(episode["status"], status, "status after episode {i}");
        // it reads back as its type
        let facts: StatusFacts = serde_json::from_value(status.clone()).unwrap();
        assert_eq!(serde_json::to_value(&facts).unwrap(), status);
        // the provisional shifts: the same facts
        let shifts: Vec<Value> = here[..here.len() - 1]
            .iter()
            .map(|r| without(r.clone(), &["stream", "schema"]))
            .collect();
        let details: Vec<Value> = events.iter().map(|e| e.detail.clone()).collect();
        assert_eq!(shifts, details, "shifts of episode {i}");
    }
}

#[test]
fn with_confirmation_replay_and_monitor_raise_the_same_alarms_and_end_in_the_same_status() {
    let confirm = ConfirmSettings {
        calibration: regimewatch::search::CalibrationSettings {
            permutations: 39,
            threads: 1,
            ..ConfirmSettings::default().calibration
        },
        ..ConfirmSettings::default()
    };
    let settings = ReplaySettings {
        watcher: watcher(),
        bootstrap: None,
        confirm: Some(confirm.clone()),
        ..ReplaySettings::default()
    };
    let (replayed, _) = replay_records(&settings);
    let replay_alarms: Vec<Value> = replayed
        .iter()
        .flat_map(|push| push[..push.len() - 1].to_vec())
        .map(|r| without(r, &["stream", "schema", "message"]))
        .collect();
    assert!(
        !replay_alarms.is_empty(),
        "the history has a confirmed change"
    );
    let (data, years) = history();
    let mut sink = NsSink::new("s", watcher(), Some(confirm), data.gamma).unwrap();
    let mut events = Vec::new();
    for (i, (e, y)) in data.episodes.iter().zip(&years).enumerate() {
        events.extend(sink.on_episode(&meta(i, *y), e.clone()).unwrap());
    }
    events.extend(sink.finish().unwrap());
    let sink_alarms: Vec<Value> = events
        .iter()
        .filter(|e| e.kind == "regime_shift")
        .map(|e| e.detail.clone())
        .collect();
    assert_eq!(sink_alarms, replay_alarms);
    // after the stream, nothing is behind: the final status is the replay's last
    let last = replayed.last().unwrap().last().unwrap();
    assert_eq!(sink.status().unwrap().detail, last["status"]);
    // the regime weights after the last alarm read back as their type
    let weights = events
        .iter()
        .rfind(|e| e.kind == "regime_weights")
        .expect("weights after an alarm");
    let typed: regimewatch::watch::record::RegimeWeights =
        serde_json::from_value(weights.detail.clone()).unwrap();
    assert_eq!(serde_json::to_value(&typed).unwrap(), weights.detail);
    assert!(!typed.regimes.is_empty());
}
