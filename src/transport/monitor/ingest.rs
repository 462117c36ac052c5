//! The ingest thread: opens each stream when its service appears (checking a snapshot's
//! declaration), polls the subscribers fairly, reassembles episodes and forwards them to the
//! solver; drops and reports an episode whose producer is gone.

use std::thread;
use std::time::{Duration, Instant};

use crossbeam_channel::Sender;
use hdrhistogram::Histogram;
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::PortFactory as _;

use super::{histogram, Decided, MonitorSettings, Work};
use crate::error::{Error, Result};
use crate::transport::node::Ipc;
use crate::transport::payload::{now_ns, SampleHeader};
use crate::transport::position::{PositionPublisher, DURABLE, ENDED};
use crate::transport::reassembly::{Reassembled, Reassembler};
use crate::transport::record::Record;
use crate::transport::service::{self, StreamService};
use crate::transport::signal::Shutdown;
use crate::transport::sink::StreamInfo;
use crate::transport::state::{self, StreamSnapshot};

pub(super) struct Port {
    service: StreamService,
    subscriber: Subscriber<Ipc, [f64], SampleHeader>,
    reassembler: Reassembler,
    /// `NAME/position`: where this stream stands, for its producer to resume by itself.
    position: PositionPublisher,
}

impl Port {
    /// Publishes where the stream stands (when it changed, and at every heartbeat).
    fn publish_position(&mut self, decided: &Decided, idx: usize, force: bool) {
        let r = &self.reassembler;
        let mut flags = if decided.durable { DURABLE } else { 0 };
        if r.ended() {
            flags |= ENDED;
        }
        self.position
            .update(r.next_needed_seq(), decided.get(idx), flags, force);
    }
}

pub(super) struct IngestStream {
    name: String,
    port: Option<Port>,
    next_try: Instant,
    announced_wait: bool,
    refused: Option<String>,
    snapshot: Option<StreamSnapshot>,
}

/// One ingest entry per service (its snapshot loaded from the state dir, if any); the names
/// are checked here.
pub(super) fn streams(settings: &MonitorSettings) -> Result<Vec<IngestStream>> {
    let mut streams = Vec::new();
    for name in &settings.services {
        crate::transport::node::service_name(name)?;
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
    Ok(streams)
}

/// After ingest stops: flushes every stream (an episode in progress is abandoned) and sends
/// each stream's closing counters.
pub(super) fn close(streams: &mut [IngestStream], tx: &Sender<Work>) {
    for (idx, s) in streams.iter_mut().enumerate() {
        let counters = match &mut s.port {
            Some(p) => {
                let mut out = Vec::new();
                p.reassembler.flush(&mut out);
                if p.reassembler.in_episode() {
                    p.reassembler.abandon("the monitor stopped", &mut out);
                }
                forward(idx, out, &p.reassembler, tx);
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
pub(super) fn ingest(
    settings: &MonitorSettings,
    node: &Node<Ipc>,
    streams: &mut [IngestStream],
    tx: &Sender<Work>,
    decided: &Decided,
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
                    open_stream(idx, s, node, tx, decided)?;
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
            port.publish_position(decided, idx, false);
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
        if settings.spin {
            // busy-poll, but hand the core at once to any other runnable thread (the solver,
            // the producer): on a core of its own this returns at once; on a shared one a pure
            // spin would hold the core until the scheduler preempts it, milliseconds later
            thread::yield_now();
        } else if idle < Duration::from_millis(5) {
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
    decided: &Decided,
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
                "{e} (the snapshot was made for {}; the service now declares {}: use another state directory, or feed the original data)",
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
            feature_names: super::super::service::feature_names(&service, &decl),
        },
        resume_seq,
        snapshot: s.snapshot.clone(),
    });
    decided.set(idx, resume_seq);
    let mut port = Port {
        service,
        subscriber,
        reassembler: if s.snapshot.is_some() {
            Reassembler::new(&s.name, decl, resume_seq, counters).strict_resume()
        } else {
            Reassembler::new(&s.name, decl, resume_seq, counters)
        },
        position: PositionPublisher::new(node, &s.name, decided.instance)?,
    };
    port.publish_position(decided, idx, true);
    s.port = Some(port);
    Ok(())
}
