//! Zero-copy streaming of episodes over iceoryx2 shared memory, and the monitor built on it.
//!
//! | module | what it is |
//! |---|---|
//! | [`payload`] | the `#[repr(C)]` sample header and the wire layout of steps and episodes |
//! | `bridge` | (feature `bridge`) streams across hosts over zenoh: `bridge out`, `bridge in` |
//! | [`cpu`] | pinning a thread to one CPU (busy-polling on a dedicated core) |
//! | [`decl`] | a stream's declared dimensions (service attributes), checked on both sides |
//! | [`node`] | iceoryx2 configuration, the process's node, dead-node cleanup |
//! | [`service`] | creating/opening a stream's publish-subscribe service |
//! | [`publisher`] | the producer's port: one write per value into loaned memory; flow control |
//! | [`feeder`] | publishing a dataset in order, per step or per episode, at a rate |
//! | [`reassembly`] | samples back into episodes; gaps, duplicates and cut episodes reported |
//! | [`sink`] | the seam to the math: [`sink::EpisodeSink`], one per stream |
//! | [`monitor`] | ingest thread → channel → solver thread; snapshots; records |
//! | [`record`] | what the monitor prints (human or JSON) and republishes |
//! | [`events`] | the `NAME/events` service |
//! | [`position`] | the `NAME/position` service: where a consumer stands, for producers to resume |
//! | [`state`] | atomic per-stream snapshots in `--state-dir` |
//! | [`signal`] | Ctrl-C / SIGTERM as a flag |
//! | [`latency`] | percentiles of hdrhistogram recordings |
//!
//! The transport never looks inside an episode beyond its dimensions: what an episode means is
//! the sink's business.

#[cfg(feature = "bridge")]
pub mod bridge;
pub mod cpu;
pub mod decl;
pub mod events;
pub mod feeder;
pub mod latency;
pub mod monitor;
pub mod node;
pub mod payload;
pub mod position;
pub mod publisher;
pub mod reassembly;
pub mod record;
pub mod service;
pub mod signal;
pub mod sink;
pub mod state;

pub use decl::StreamDecl;
pub use feeder::{feed, FeedEnd, FeedOutcome, FeedSettings};
pub use monitor::{MonitorOutcome, MonitorSettings};
pub use payload::SampleHeader;
pub use publisher::FlowControl;
pub use reassembly::{CompletedEpisode, StreamCounters, StreamReport};
pub use signal::Shutdown;
pub use sink::{
    CountingSink, CountingSinkFactory, EpisodeMeta, EpisodeSink, SinkEvent, SinkFactory,
    SinkStatus, StreamInfo,
};
