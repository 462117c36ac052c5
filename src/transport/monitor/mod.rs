//! The monitor: subscribes to streams, reassembles episodes on the ingest thread, and hands each
//! completed episode over a crossbeam channel to the solver thread, which runs one
//! [`EpisodeSink`](super::sink::EpisodeSink) per stream, snapshots it, prints records and
//! republishes them on `NAME/events`. Ingest never waits on the math: the channel is unbounded
//! and its depth is in every status line.
//!
//! Ingest polls its subscribers: between samples it yields the CPU (sched_yield, about a
//! microsecond, and the producer or the solver may need the core on a 2-core machine), and
//! after 5 ms without a sample it sleeps 0.5 ms at a time, so an idle monitor costs nothing.
//!
//! | file | job |
//! |---|---|
//! | `settings.rs` | [`MonitorSettings`] and their validation |
//! | `ingest.rs` | the ingest thread: opening streams, polling, reassembly, dead producers |
//! | `solver.rs` | the solver thread: sinks, snapshots in the state dir, records and events |
//! | `mod.rs` | [`run`]: the two threads and the channel between them; what a run returns |

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Arc;
use std::thread;

use hdrhistogram::Histogram;

use super::node::{cleanup_dead_nodes, create_node};
use super::position;
use super::reassembly::{CompletedEpisode, StreamCounters, StreamReport};
use super::record::{Output, Record};
use super::signal::Shutdown;
use super::sink::{SinkFactory, StreamInfo};
use super::state::StreamSnapshot;
use crate::error::{Error, Result};

mod ingest;
mod settings;
mod solver;

pub use settings::MonitorSettings;
pub use solver::EVENTS_LINGER;

/// Latencies measured by a monitor run with [`MonitorSettings::measure`].
#[non_exhaustive]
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
#[non_exhaustive]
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
#[non_exhaustive]
pub struct MonitorOutcome {
    pub streams: Vec<StreamOutcome>,
    pub measurements: Option<Measurements>,
}

/// How far the solver has decided each stream (its `next_seq` after the last decided episode,
/// on disk with a state dir): written by the solver thread, published by ingest on
/// `NAME/position`.
pub(super) struct Decided {
    seqs: Vec<AtomicU64>,
    /// Whether the decided positions are in a state dir.
    durable: bool,
    /// This monitor run ([`position::instance_id`]).
    instance: u64,
}

impl Decided {
    fn new(n: usize, durable: bool) -> Self {
        Decided {
            seqs: (0..n).map(|_| AtomicU64::new(0)).collect(),
            durable,
            instance: position::instance_id(),
        }
    }

    fn get(&self, idx: usize) -> u64 {
        self.seqs[idx].load(Ordering::Acquire)
    }

    fn set(&self, idx: usize, seq: u64) {
        self.seqs[idx].store(seq, Ordering::Release);
    }
}

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid histogram bounds")
}

/// What the ingest thread hands the solver thread.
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

/// Runs a monitor until Ctrl-C/SIGTERM (`shutdown`) or, with `until_end`, the end of every
/// stream. Records go to `output`.
pub fn run(
    settings: &MonitorSettings,
    factory: Arc<dyn SinkFactory>,
    output: Output,
    shutdown: Shutdown,
) -> Result<MonitorOutcome> {
    settings.validate()?;
    let mut streams = ingest::streams(settings)?;
    let cleaned = cleanup_dead_nodes()?;
    let node = create_node("regimewatch-monitor")?;
    let (tx, rx) = crossbeam_channel::unbounded::<Work>();
    let decided = Arc::new(Decided::new(
        settings.services.len(),
        settings.state_dir.is_some(),
    ));
    if cleaned > 0 {
        let _ = tx.send(Work::Record(Record::cleaned(cleaned)));
    }
    let solver = {
        let settings = settings.clone();
        let factory = Arc::clone(&factory);
        let shutdown = shutdown.clone();
        let decided = Arc::clone(&decided);
        thread::Builder::new()
            .name("regimewatch-solver".into())
            .spawn(move || {
                let result = solver::solve(settings, factory, output, rx, &decided);
                if result.is_err() {
                    shutdown.request(); // stop ingest: nothing would decide its episodes
                }
                result
            })
            .map_err(|e| Error::io("cannot start the solver thread", e))?
    };
    // after the solver thread started, so that only ingest is pinned
    let ingest = match settings.ingest_cpu.map(super::cpu::pin_current_thread) {
        Some(Err(e)) => Err(e),
        _ => ingest::ingest(settings, &node, &mut streams, &tx, &decided, &shutdown),
    };
    if ingest.is_err() {
        shutdown.request();
    }
    ingest::close(&mut streams, &tx);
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
