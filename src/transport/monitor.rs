//! The monitor: subscribes to streams, reassembles episodes on the ingest thread, and hands each
//! completed episode over a crossbeam channel to the solver thread, which runs one
//! [`EpisodeSink`] per stream, snapshots it, prints records and republishes them on
//! `NAME/events`. Ingest never waits on the math: the channel is unbounded and its depth is in
//! every status line.
//!
//! Ingest polls its subscribers: between samples it yields the CPU (sched_yield, about a
//! microsecond, and the producer or the solver may need the core on a 2-core machine), and
//! after 5 ms without a sample it sleeps 0.5 ms at a time, so an idle monitor costs nothing.

use std::path::PathBuf;
use std::sync::Arc;
use std::thread;
use std::time::{Duration, Instant};

use crossbeam_channel::{Receiver, Sender};
use hdrhistogram::Histogram;
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::PortFactory as _;

use super::events::EventPublisher;
use super::node::{cleanup_dead_nodes, create_node, Ipc};
use super::payload::{now_ns, SampleHeader};
use super::reassembly::{CompletedEpisode, Reassembled, Reassembler, StreamCounters, StreamReport};
use super::record::{Output, Record};
use super::service::{self, StreamService};
use super::signal::Shutdown;
use super::sink::{EpisodeMeta, EpisodeSink, SinkFactory, StreamInfo};
use super::state::{self, StreamSnapshot, SNAPSHOT_FORMAT};
use crate::error::{Error, Result};

/// How a monitor runs.
#[derive(Clone, Debug, Default)]
pub struct MonitorSettings {
    /// The streams (iceoryx2 service names).
    pub services: Vec<String>,
    /// Where snapshots go; `None` keeps no state.
    pub state_dir: Option<PathBuf>,
    /// Stop once every stream has sent its end-of-stream marker (and all is decided).
    pub until_end: bool,
    /// Republish records on `NAME/events`.
    pub publish_events: bool,
    /// Record latencies (for `bench latency`).
    pub measure: bool,
}

/// Latencies measured by a monitor run with [`MonitorSettings::measure`].
pub struct Measurements {
    /// Per sample: source timestamp → taken by ingest, ns.
    pub publish_to_ingest_ns: Histogram<u64>,
    /// Per episode: source timestamp of its last sample → the sink's decision done, ns.
    pub episode_decision_ns: Histogram<u64>,
    /// Per episode: time spent inside the sink's `on_episode` alone (the math, no queueing), ns.
    pub sink_ns: Histogram<u64>,
    /// Wall-clock ns of the first and last sample ingested.
    pub first_ingest_ns: u64,
    pub last_ingest_ns: u64,
}

/// The end state of one stream.
#[derive(Clone, Debug, PartialEq)]
pub struct StreamOutcome {
    pub service: String,
    pub counters: StreamCounters,
    /// Where a continuation resumes: the step after the last processed episode.
    pub resume_seq: u64,
    pub sink_summary: serde_json::Value,
    /// Why the stream was refused or stopped, if it was.
    pub failure: Option<String>,
}

/// What a monitor run returns.
pub struct MonitorOutcome {
    pub streams: Vec<StreamOutcome>,
    pub measurements: Option<Measurements>,
}

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

enum Work {
    Record(Record),
    Opened {
        idx: usize,
        info: StreamInfo,
        resume_seq: u64,
        snapshot: Option<StreamSnapshot>,
    },
    Episode {
        idx: usize,
        ep: CompletedEpisode,
        counters: StreamCounters,
    },
    Report {
        idx: usize,
        report: StreamReport,
    },
    Closing {
        idx: usize,
        counters: StreamCounters,
        failure: Option<String>,
    },
}

struct Port {
    service: StreamService,
    subscriber: Subscriber<Ipc, [f64], SampleHeader>,
    reassembler: Reassembler,
}

struct IngestStream {
    name: String,
    port: Option<Port>,
    next_try: Instant,
    announced_wait: bool,
    refused: Option<String>,
    snapshot: Option<StreamSnapshot>,
}

/// Runs a monitor until Ctrl-C/SIGTERM (`shutdown`) or, with `until_end`, the end of every
/// stream. Records go to `output`.
pub fn run(
    settings: &MonitorSettings,
    factory: Arc<dyn SinkFactory>,
    output: Output,
    shutdown: Shutdown,
) -> Result<MonitorOutcome> {
    if settings.services.is_empty() {
        return Err(Error::Invalid(
            "the monitor needs at least one --service".into(),
        ));
    }
    for (i, s) in settings.services.iter().enumerate() {
        if settings.services[..i].contains(s) {
            return Err(Error::Invalid(format!("--service {s} is given twice")));
        }
    }
    if let Some(dir) = &settings.state_dir {
        std::fs::create_dir_all(dir)
            .map_err(|e| Error::io(format!("cannot create the state dir {}", dir.display()), e))?;
    }
    let mut streams = Vec::new();
    for name in &settings.services {
        super::node::service_name(name)?;
        let snapshot = match &settings.state_dir {
            Some(dir) => state::load(dir, name)?,
            None => None,
        };
        streams.push(IngestStream {
            name: name.clone(),
            port: None,
            next_try: Instant::now(),
            announced_wait: false,
            refused: None,
            snapshot,
        });
    }
    let cleaned = cleanup_dead_nodes()?;
    let node = create_node("regimewatch-monitor")?;
    let (tx, rx) = crossbeam_channel::unbounded::<Work>();
    if cleaned > 0 {
        let _ = tx.send(Work::Record(Record::cleaned(cleaned)));
    }
    let solver = {
        let settings = settings.clone();
        let factory = Arc::clone(&factory);
        let shutdown = shutdown.clone();
        thread::Builder::new()
            .name("regimewatch-solver".into())
            .spawn(move || {
                let result = solve(settings, factory, output, rx);
                if result.is_err() {
                    shutdown.request(); // stop ingest: nothing would decide its episodes
                }
                result
            })
            .map_err(|e| Error::io("cannot start the solver thread", e))?
    };
    let ingest = ingest(settings, &node, &mut streams, &tx, &shutdown);
    if ingest.is_err() {
        shutdown.request();
    }
    for (idx, s) in streams.iter_mut().enumerate() {
        let counters = match &mut s.port {
            Some(p) => {
                let mut out = Vec::new();
                p.reassembler.flush(&mut out);
                if p.reassembler.in_episode() {
                    p.reassembler.abandon("the monitor stopped", &mut out);
                }
                forward(idx, out, &p.reassembler, &tx);
                p.reassembler.counters()
            }
            None => s.snapshot.as_ref().map(|s| s.counters).unwrap_or_default(),
        };
        let _ = tx.send(Work::Closing {
            idx,
            counters,
            failure: s.refused.clone(),
        });
    }
    drop(tx);
    let (first, last, ingest_hist) = ingest?;
    let (outcomes, decision_hist, sink_hist) = solver
        .join()
        .map_err(|_| Error::Transport("the solver thread panicked".into()))??;
    Ok(MonitorOutcome {
        streams: outcomes,
        measurements: settings.measure.then_some(Measurements {
            publish_to_ingest_ns: ingest_hist,
            episode_decision_ns: decision_hist,
            sink_ns: sink_hist,
            first_ingest_ns: first,
            last_ingest_ns: last,
        }),
    })
}

fn forward(idx: usize, out: Vec<Reassembled>, r: &Reassembler, tx: &Sender<Work>) {
    for o in out {
        let _ = match o {
            Reassembled::Episode(ep) => tx.send(Work::Episode {
                idx,
                ep,
                counters: r.counters(),
            }),
            Reassembled::Report(report) => tx.send(Work::Report { idx, report }),
        };
    }
}

/// The ingest loop. Returns the first/last ingest time and the publish → ingest histogram.
fn ingest(
    settings: &MonitorSettings,
    node: &Node<Ipc>,
    streams: &mut [IngestStream],
    tx: &Sender<Work>,
    shutdown: &Shutdown,
) -> Result<(u64, u64, Histogram<u64>)> {
    let mut hist = histogram();
    let (mut first, mut last) = (0u64, 0u64);
    let mut out = Vec::new();
    let mut idle_since = Instant::now();
    let mut last_cleanup = Instant::now();
    loop {
        if shutdown.requested() {
            return Ok((first, last, hist));
        }
        let mut got = false;
        for (idx, s) in streams.iter_mut().enumerate() {
            if s.refused.is_some() {
                continue;
            }
            let Some(port) = &mut s.port else {
                if Instant::now() >= s.next_try {
                    open_stream(idx, s, node, tx)?;
                }
                continue;
            };
            // at most 256 samples per stream per round, so several streams are served fairly
            for _ in 0..256 {
                let sample = port.subscriber.receive().map_err(|e| {
                    Error::Transport(format!("cannot receive on '{}': {e:?}", s.name))
                })?;
                let Some(sample) = sample else { break };
                got = true;
                if settings.measure {
                    let now = now_ns();
                    let h = sample.user_header();
                    if h.n_steps > 0 {
                        let _ = hist.record(now.saturating_sub(h.source_ts_ns).max(1));
                        if first == 0 {
                            first = now;
                        }
                        last = now;
                    }
                }
                port.reassembler
                    .accept(sample.user_header(), sample.payload(), &mut out);
                drop(sample);
                if !out.is_empty() {
                    forward(idx, std::mem::take(&mut out), &port.reassembler, tx);
                }
            }
        }
        if got {
            idle_since = Instant::now();
            continue;
        }
        let idle = idle_since.elapsed();
        if idle > Duration::from_millis(200) {
            check_producers(node, streams, tx, &mut last_cleanup);
        }
        if settings.until_end
            && streams.iter().all(|s| {
                s.refused.is_some() || s.port.as_ref().is_some_and(|p| p.reassembler.ended())
            })
        {
            return Ok((first, last, hist));
        }
        if idle < Duration::from_millis(5) {
            thread::yield_now();
        } else {
            thread::sleep(Duration::from_micros(500));
        }
    }
}

/// An episode in progress whose producer is gone (ended, or died and was cleaned up) is
/// dropped and reported; a producer restarted from the episode's start is then accepted.
fn check_producers(
    node: &Node<Ipc>,
    streams: &mut [IngestStream],
    tx: &Sender<Work>,
    last_cleanup: &mut Instant,
) {
    if !streams
        .iter()
        .any(|s| s.port.as_ref().is_some_and(|p| p.reassembler.in_episode()))
    {
        return;
    }
    if last_cleanup.elapsed() > Duration::from_millis(500) {
        node.try_cleanup_dead_nodes();
        *last_cleanup = Instant::now();
    }
    for (idx, s) in streams.iter_mut().enumerate() {
        if let Some(p) = &mut s.port {
            if p.reassembler.in_episode() && p.service.dynamic_config().number_of_publishers() == 0
            {
                let mut out = Vec::new();
                p.reassembler
                    .abandon("its producer is gone (ended or died mid-episode)", &mut out);
                forward(idx, out, &p.reassembler, tx);
            }
        }
    }
}

fn open_stream(
    idx: usize,
    s: &mut IngestStream,
    node: &Node<Ipc>,
    tx: &Sender<Work>,
) -> Result<()> {
    let Some((service, decl)) = service::open(node, &s.name)? else {
        if !s.announced_wait {
            s.announced_wait = true;
            let _ = tx.send(Work::Record(Record::waiting(&s.name)));
        }
        s.next_try = Instant::now() + Duration::from_millis(20);
        return Ok(());
    };
    if let Some(snap) = &s.snapshot {
        if let Err(e) = snap
            .decl
            .check(&s.name, &decl, "the snapshot in the state dir")
        {
            let reason = format!(
                "{e} (the snapshot was made for {}; the service now declares {}: use another --state-dir, or feed the original data)",
                snap.decl.describe(),
                decl.describe()
            );
            let _ = tx.send(Work::Record(Record::refused(&s.name, &reason)));
            s.refused = Some(reason);
            return Ok(());
        }
    }
    let subscriber = service
        .subscriber_builder()
        .buffer_size(service::SUBSCRIBER_BUFFER)
        .create()
        .map_err(|e| Error::Transport(format!("cannot subscribe to '{}': {e:?}", s.name)))?;
    let (resume_seq, counters) = s
        .snapshot
        .as_ref()
        .map(|snap| (snap.next_seq, snap.counters))
        .unwrap_or_default();
    let _ = tx.send(Work::Opened {
        idx,
        info: StreamInfo {
            service: s.name.clone(),
            decl,
        },
        resume_seq,
        snapshot: s.snapshot.clone(),
    });
    s.port = Some(Port {
        service,
        subscriber,
        reassembler: if s.snapshot.is_some() {
            Reassembler::new(&s.name, decl, resume_seq, counters).strict_resume()
        } else {
            Reassembler::new(&s.name, decl, resume_seq, counters)
        },
    });
    Ok(())
}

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
fn solve(
    settings: MonitorSettings,
    factory: Arc<dyn SinkFactory>,
    mut output: Output,
    rx: Receiver<Work>,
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
    let emit = |output: &mut Output, events: &Option<EventPublisher>, r: &Record| {
        output.emit(r);
        if let Some(p) = events {
            let _ = p.publish(r.to_json().to_string().as_bytes());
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
                output.emit(&r);
                if let Some(p) = events {
                    let _ = p.publish(r.to_json().to_string().as_bytes());
                }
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
                        return Err(Error::Invalid(format!(
                            "the snapshot of '{}' was made by sink '{}', this monitor runs sink '{}': use another --state-dir",
                            info.service, snap.sink, factory.name()
                        )));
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
                    resume_seq,
                    episodes,
                    factory.name(),
                );
                emit(&mut output, &events, &r);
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
                        &s.events,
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
                let decided = s.sink.on_episode(&meta, episode);
                let _ = sink_hist.record((started.elapsed().as_nanos() as u64).max(1));
                let events = match decided {
                    Ok(events) => events,
                    Err(e) => {
                        let r = Record::sink_failed(&s.info.service, &meta, &e.to_string());
                        emit(&mut output, &s.events, &r);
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
                let decision_ns = now_ns().saturating_sub(end_ts_ns).max(1);
                let _ = hist.record(decision_ns);
                for e in &events {
                    emit(
                        &mut output,
                        &s.events,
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
                emit(&mut output, &s.events, &r);
            }
            Work::Closing {
                idx,
                counters,
                failure,
            } => {
                let name = &settings.services[idx];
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
                output.emit(&r);
                if let Some(p) = events {
                    let _ = p.publish(r.to_json().to_string().as_bytes());
                }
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
