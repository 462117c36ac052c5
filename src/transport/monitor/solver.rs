//! The solver thread: one sink per stream, fed the completed episodes in order; after each
//! decision the stream's snapshot goes to the state dir, then its records are printed and
//! republished on `NAME/events`.

use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use crossbeam_channel::Receiver;
use hdrhistogram::Histogram;

use super::{histogram, Decided, MonitorSettings, StreamOutcome, Work};
use crate::error::{Error, Result};
use crate::transport::events::EventPublisher;
use crate::transport::node::create_node;
use crate::transport::payload::now_ns;
use crate::transport::reassembly::CompletedEpisode;
use crate::transport::record::{Output, Record};
use crate::transport::sink::{EpisodeMeta, EpisodeSink, SinkFactory, StreamInfo};
use crate::transport::state::{self, StreamSnapshot, SNAPSHOT_FORMAT};

struct SolverStream {
    info: StreamInfo,
    sink: Box<dyn EpisodeSink>,
    events: Option<EventPublisher>,
    next_seq: u64,
    last_episode: Option<u64>,
    failure: Option<String>,
}

/// The streams' outcomes, the decision and the sink-time histograms.
type SolverResult = Result<(Vec<StreamOutcome>, Histogram<u64>, Histogram<u64>)>;

/// The solver thread: decides each episode, snapshots, prints and republishes.
pub(super) fn solve(
    settings: MonitorSettings,
    factory: Arc<dyn SinkFactory>,
    mut output: Output,
    rx: Receiver<Work>,
    decided: &Decided,
) -> SolverResult {
    let node = if settings.publish_events {
        Some(create_node("regimewatch-monitor-events")?)
    } else {
        None
    };
    let n = settings.services.len();
    let mut streams: Vec<Option<SolverStream>> = (0..n).map(|_| None).collect();
    let mut outcomes: Vec<Option<StreamOutcome>> = vec![None; n];
    let mut hist = histogram();
    let mut sink_hist = histogram();
    // Each record's JSON object is built once, for the output, its taps and `NAME/events`.
    let emit = |output: &mut Output, events: Option<&EventPublisher>, r: &Record| {
        let json = (events.is_some() || output.wants_json()).then(|| r.to_json());
        output.emit_json(r, json.as_ref());
        if let (Some(p), Some(v)) = (events, &json) {
            let _ = p.publish(v.to_string().as_bytes());
        }
    };
    for work in rx.iter() {
        match work {
            Work::Record(r) => {
                let events = streams
                    .iter()
                    .flatten()
                    .find(|s| s.info.service == r.stream)
                    .and_then(|s| s.events.as_ref());
                emit(&mut output, events, &r);
            }
            Work::Opened {
                idx,
                info,
                resume_seq,
                snapshot,
            } => {
                let mut sink = factory.create(&info)?;
                let mut episodes = 0;
                let mut last_episode = None;
                if let Some(snap) = snapshot {
                    if snap.sink != factory.name() {
                        return Err(Error::Snapshot {
                            what: format!("the snapshot of '{}'", info.service),
                            detail: format!(
                                "made by sink '{}', this monitor runs sink '{}': use another state directory",
                                snap.sink,
                                factory.name()
                            ),
                        });
                    }
                    sink.restore(snap.sink_state)?;
                    episodes = snap.counters.episodes;
                    last_episode = snap.last_episode;
                }
                let events = match &node {
                    Some(node) => Some(EventPublisher::new(node, &info.service)?),
                    None => None,
                };
                let r = Record::opened(
                    &info.service,
                    &info.decl,
                    &info.feature_names,
                    resume_seq,
                    episodes,
                    factory.name(),
                );
                emit(&mut output, events.as_ref(), &r);
                streams[idx] = Some(SolverStream {
                    info,
                    sink,
                    events,
                    next_seq: resume_seq,
                    last_episode,
                    failure: None,
                });
            }
            Work::Report { idx, report } => {
                if let Some(s) = &streams[idx] {
                    emit(
                        &mut output,
                        s.events.as_ref(),
                        &Record::report(&s.info.service, &report),
                    );
                }
            }
            Work::Episode { idx, ep, counters } => {
                let Some(s) = streams[idx].as_mut() else {
                    continue;
                };
                if s.failure.is_some() {
                    continue;
                }
                let CompletedEpisode {
                    index,
                    label,
                    first_seq,
                    next_seq,
                    end_ts_ns,
                    episode,
                } = ep;
                let meta = EpisodeMeta {
                    index,
                    label,
                    first_seq,
                };
                let steps = episode.len();
                let started = Instant::now();
                let result = s.sink.on_episode(&meta, episode);
                let _ = sink_hist.record((started.elapsed().as_nanos() as u64).max(1));
                let events = match result {
                    Ok(events) => events,
                    Err(e) => {
                        let r = Record::sink_failed(&s.info.service, &meta, &e.to_string());
                        emit(&mut output, s.events.as_ref(), &r);
                        s.failure = Some(format!("sink error on episode {index}: {e}"));
                        continue;
                    }
                };
                s.next_seq = next_seq;
                s.last_episode = Some(index);
                if let Some(dir) = &settings.state_dir {
                    let snap = StreamSnapshot {
                        format: SNAPSHOT_FORMAT,
                        service: s.info.service.clone(),
                        decl: s.info.decl,
                        next_seq: s.next_seq,
                        last_episode: s.last_episode,
                        counters,
                        sink: factory.name().to_string(),
                        sink_state: s.sink.snapshot()?,
                    };
                    state::save(dir, &snap)?;
                }
                decided.set(idx, s.next_seq);
                let decision_ns = now_ns().saturating_sub(end_ts_ns).max(1);
                let _ = hist.record(decision_ns);
                for e in &events {
                    emit(
                        &mut output,
                        s.events.as_ref(),
                        &Record::sink_event(&s.info.service, &meta, e),
                    );
                }
                let r = Record::episode(
                    &s.info.service,
                    &meta,
                    next_seq,
                    steps,
                    decision_ns,
                    rx.len(),
                    &counters,
                )
                .with_status(s.sink.status().as_ref());
                emit(&mut output, s.events.as_ref(), &r);
            }
            Work::Closing {
                idx,
                counters,
                failure,
            } => {
                let name = &settings.services[idx];
                // What the sink still concludes in the background, before its summary.
                if let Some(s) = streams[idx].as_mut() {
                    if s.failure.is_none() {
                        let last = EpisodeMeta {
                            index: s.last_episode.unwrap_or(0),
                            label: String::new(),
                            first_seq: 0,
                        };
                        match s.sink.finish() {
                            Ok(events) => {
                                for e in &events {
                                    emit(
                                        &mut output,
                                        s.events.as_ref(),
                                        &Record::sink_event(&s.info.service, &last, e),
                                    );
                                }
                            }
                            Err(e) => {
                                let r = Record::sink_failed(&s.info.service, &last, &e.to_string());
                                emit(&mut output, s.events.as_ref(), &r);
                                s.failure = Some(format!("sink error at the end: {e}"));
                            }
                        }
                    }
                }
                let (resume_seq, summary, line, failure, events) = match &streams[idx] {
                    Some(s) => (
                        s.next_seq,
                        s.sink.summary(),
                        s.sink.summary_line(),
                        failure.or_else(|| s.failure.clone()),
                        s.events.as_ref(),
                    ),
                    None => (0, serde_json::Value::Null, "none".into(), failure, None),
                };
                let r = Record::summary(name, &counters, resume_seq, &summary, &line);
                emit(&mut output, events, &r);
                outcomes[idx] = Some(StreamOutcome {
                    service: name.clone(),
                    counters,
                    resume_seq,
                    sink_summary: summary,
                    failure,
                });
            }
        }
    }
    if streams.iter().flatten().any(|s| s.events.is_some()) {
        // A subscriber that has not polled since the last records would lose them with the
        // publisher: give readers of NAME/events a moment before the publishers go.
        thread::sleep(EVENTS_LINGER);
    }
    Ok((outcomes.into_iter().flatten().collect(), hist, sink_hist))
}

/// How long the monitor keeps its events publishers after the last record.
pub const EVENTS_LINGER: Duration = Duration::from_millis(200);
