//! The producer's port: writes steps of an episode once, directly into loaned shared memory,
//! with the flow control chosen when the port is created.

use std::ops::Range;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use iceoryx2::identifiers::UniqueSubscriberId;
use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::BackpressureAction;
use iceoryx2::prelude::*;
use serde::{Deserialize, Serialize};

use super::decl::StreamDecl;
use super::node::Ipc;
use super::payload::{now_ns, stream_id, SampleHeader, END_OF_EPISODE, END_OF_STREAM, LABEL_BYTES};
use super::service::{create_or_open, StreamService};
use super::signal::Shutdown;
use crate::data::Episode;
use crate::error::{Error, Result};

/// Steps the samples of a relay port ([`StreamPublisher::relay`]) are first sized for: a year of
/// daily steps, so that a Lake Como episode sent whole (`feed --per-episode`) fits without a
/// reallocation; bigger samples grow the port's memory.
const RELAY_INITIAL_STEPS: usize = 366;

/// What a publisher does when a subscriber's buffer is full.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FlowControl {
    /// Wait until the subscriber has room: nothing is dropped (the default).
    Block,
    /// Drop the sample for that subscriber, count it, and go on.
    Drop,
}

crate::base::choice::choice!(FlowControl, "flow", [
    Block => "block": "Wait until the subscriber has room: nothing is dropped (the default)",
    Drop => "drop": "Drop the sample for that subscriber, count it, and go on",
]);

/// Counters of a publisher.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct PublishStats {
    /// Samples sent.
    pub samples: u64,
    /// Steps sent (a sample carries one step or a whole episode).
    pub steps: u64,
    /// Deliveries that did not reach a connected subscriber: its buffer was full (drop mode),
    /// or it was not connected yet or any more.
    pub dropped: u64,
}

/// Why a publish did not go through.
#[derive(Debug)]
pub enum PublishError {
    /// Ctrl-C / SIGTERM while waiting for a full subscriber.
    Interrupted,
    /// A subscriber this producer was feeding disappeared (its process ended or died).
    SubscriberLost,
    /// Anything else.
    Failed(Error),
}

impl From<Error> for PublishError {
    fn from(e: Error) -> Self {
        PublishError::Failed(e)
    }
}

/// A stream's producer port.
pub struct StreamPublisher {
    name: String,
    service: StreamService,
    publisher: Publisher<Ipc, [f64], SampleHeader>,
    decl: StreamDecl,
    stream_id: u64,
    shutdown: Shutdown,
    /// Set by the backpressure handler when a send had to wait.
    waited: Arc<AtomicBool>,
    /// The subscribers connected when publishing started; losing one stops the producer.
    watched: Vec<UniqueSubscriberId>,
    /// Subscriber count at the last send; a change triggers a check of the watched ones.
    last_count: usize,
    /// When the watched subscribers were last checked.
    last_check: Instant,
    stats: PublishStats,
}

/// The longest a publisher goes without checking that the subscribers it watches are there.
const CHECK_EVERY: Duration = Duration::from_millis(100);

impl StreamPublisher {
    /// Opens (or creates) the stream `name` with declaration `decl` and a publisher able to send
    /// up to `max_steps` steps in one sample.
    pub fn new(
        node: &Node<Ipc>,
        name: &str,
        decl: StreamDecl,
        feature_names: &[String],
        flow: FlowControl,
        max_steps: usize,
        shutdown: Shutdown,
    ) -> Result<Self> {
        let slots = (max_steps * decl.width()).max(1);
        let strategy = AllocationStrategy::Static;
        Self::build(
            node,
            name,
            decl,
            feature_names,
            flow,
            (slots, strategy),
            shutdown,
        )
    }

    /// A port that republishes samples made elsewhere ([`StreamPublisher::publish_sample`]):
    /// their size is not known in advance, so its memory grows (powers of two) as needed.
    pub fn relay(
        node: &Node<Ipc>,
        name: &str,
        decl: StreamDecl,
        feature_names: &[String],
        shutdown: Shutdown,
    ) -> Result<Self> {
        let slots = (RELAY_INITIAL_STEPS * decl.width()).max(1);
        let strategy = AllocationStrategy::PowerOfTwo;
        let flow = FlowControl::Block;
        Self::build(
            node,
            name,
            decl,
            feature_names,
            flow,
            (slots, strategy),
            shutdown,
        )
    }

    fn build(
        node: &Node<Ipc>,
        name: &str,
        decl: StreamDecl,
        feature_names: &[String],
        flow: FlowControl,
        (slots, strategy): (usize, AllocationStrategy),
        shutdown: Shutdown,
    ) -> Result<Self> {
        let service = create_or_open(node, name, &decl, feature_names)?;
        let waited = Arc::new(AtomicBool::new(false));
        let mut builder = service
            .publisher_builder()
            .initial_max_slice_len(slots)
            .allocation_strategy(strategy)
            .max_loaned_samples(2);
        builder = match flow {
            FlowControl::Drop => builder.backpressure_strategy(BackpressureStrategy::DiscardData),
            FlowControl::Block => {
                let (waited, shutdown) = (Arc::clone(&waited), shutdown.clone());
                builder
                    .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
                    .set_backpressure_handler(move |_| {
                        waited.store(true, Ordering::Relaxed);
                        if shutdown.requested() {
                            BackpressureAction::DiscardDataAndFail
                        } else {
                            BackpressureAction::Retry
                        }
                    })
            }
        };
        let publisher = builder.create().map_err(|e| {
            Error::Transport(format!("cannot create a publisher on '{name}': {e:?}"))
        })?;
        Ok(StreamPublisher {
            name: name.to_string(),
            service,
            publisher,
            decl,
            stream_id: stream_id(name),
            shutdown,
            waited,
            watched: Vec::new(),
            last_count: 0,
            last_check: Instant::now(),
            stats: PublishStats::default(),
        })
    }

    /// Subscribers connected right now.
    pub fn subscribers(&self) -> usize {
        self.service.dynamic_config().number_of_subscribers()
    }

    /// Waits until at least `n` subscribers are connected (none: returns at once), then watches
    /// them: if one disappears later, publishing stops with [`PublishError::SubscriberLost`].
    /// Returns false when interrupted or timed out.
    pub fn wait_for_subscribers(&mut self, n: usize, timeout: Duration) -> bool {
        let start = Instant::now();
        while self.subscribers() < n {
            if self.shutdown.requested() || start.elapsed() > timeout {
                return false;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        // A subscriber connects to a new publisher the next time it polls; a monitor polls at
        // least every 0.5 ms, so a short grace makes sure the first samples find it connected
        // (a sample sent to a registered but unconnected subscriber is not delivered; such
        // deliveries are counted in `dropped`).
        if n > 0 {
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut ids = Vec::new();
        self.service.dynamic_config().list_subscribers(|d| {
            ids.push(d.subscriber_id);
            CallbackProgression::Continue
        });
        self.last_count = ids.len();
        self.watched = ids;
        true
    }

    /// The counters so far.
    pub fn stats(&self) -> PublishStats {
        self.stats
    }

    /// Publishes steps `steps` of `episode` (index `episode_index` in the history) as one sample
    /// whose first step has sequence number `first_seq`; `ends_episode` marks the last step.
    pub fn publish(
        &mut self,
        episode: &Episode,
        episode_index: u64,
        label: &[u8; LABEL_BYTES],
        first_seq: u64,
        steps: Range<usize>,
        ends_episode: bool,
    ) -> Result<(), PublishError> {
        let width = self.decl.width();
        let n = steps.len();
        let mut sample = self.publisher.loan_slice_uninit(n * width).map_err(|e| {
            Error::Transport(format!("cannot loan a sample on '{}': {e:?}", self.name))
        })?;
        *sample.user_header_mut() = SampleHeader {
            stream_id: self.stream_id,
            seq: first_seq,
            episode: episode_index,
            source_ts_ns: 0,
            step: steps.start as u32,
            n_steps: n as u32,
            flags: if ends_episode { END_OF_EPISODE } else { 0 },
            width: width as u32,
            label: *label,
        };
        let out = sample.payload_mut();
        let mut k = 0;
        for t in steps {
            for &x in episode.state(t) {
                out[k].write(x);
                k += 1;
            }
            match episode.discrete_action(t) {
                Some(a) => {
                    out[k].write(a as f64);
                    k += 1;
                }
                None => {
                    for &x in episode.continuous_action(t) {
                        out[k].write(x);
                        k += 1;
                    }
                }
            }
            for &x in episode.features(t) {
                out[k].write(x);
                k += 1;
            }
        }
        if k != out.len() {
            return Err(PublishError::Failed(Error::Invalid(format!(
                "episode {episode_index} does not have the stream's dimensions ({})",
                self.decl.describe()
            ))));
        }
        // SAFETY: the loop above wrote every one of the `n * width` elements (checked by `k`).
        let mut sample = unsafe { sample.assume_init() };
        sample.user_header_mut().source_ts_ns = now_ns();
        self.send(sample, n as u64)
    }

    /// Republishes a sample received from elsewhere (a bridge): `header` as it came, but with
    /// this stream's id, and `values` copied once into loaned memory. The caller has checked
    /// that the values fit the header (`n_steps × width`).
    pub fn publish_sample(
        &mut self,
        header: &SampleHeader,
        values: &[f64],
    ) -> Result<(), PublishError> {
        let sample = self
            .publisher
            .loan_slice_uninit(values.len())
            .map_err(|e| {
                Error::Transport(format!("cannot loan a sample on '{}': {e:?}", self.name))
            })?;
        let mut sample = sample.write_from_slice(values);
        *sample.user_header_mut() = SampleHeader {
            stream_id: self.stream_id,
            ..*header
        };
        self.send(sample, u64::from(header.n_steps))
    }

    /// Tells consumers that everything was published; `next_seq` is the sequence number the
    /// next step would have had.
    pub fn end_of_stream(&mut self, next_seq: u64) -> Result<(), PublishError> {
        let mut sample = self.publisher.loan_slice_uninit(0).map_err(|e| {
            Error::Transport(format!("cannot loan a sample on '{}': {e:?}", self.name))
        })?;
        *sample.user_header_mut() = SampleHeader {
            stream_id: self.stream_id,
            seq: next_seq,
            source_ts_ns: now_ns(),
            flags: END_OF_STREAM,
            width: self.decl.width() as u32,
            ..Default::default()
        };
        // SAFETY: the payload has no elements.
        let sample = unsafe { sample.assume_init() };
        self.send(sample, 0)
    }

    fn send(
        &mut self,
        sample: iceoryx2::sample_mut::SampleMut<Ipc, [f64], SampleHeader>,
        steps: u64,
    ) -> Result<(), PublishError> {
        let recipients = match sample.send() {
            Ok(r) => r,
            Err(_) if self.shutdown.requested() => return Err(PublishError::Interrupted),
            Err(e) => {
                return Err(PublishError::Failed(Error::Transport(format!(
                    "cannot send on '{}': {e:?}",
                    self.name
                ))))
            }
        };
        self.stats.samples += 1;
        self.stats.steps += steps;
        // In drop mode these are the drops; in blocking mode a subscriber not reached (one not
        // yet connected, or gone) — counted either way, never silent.
        let count = self.subscribers();
        self.stats.dropped += count.saturating_sub(recipients) as u64;
        // A dead subscriber is removed by whoever cleans up dead nodes (a restarted monitor),
        // which also releases a send waiting on it. Check the watched subscribers after such a
        // send, when the count changes, every 16 samples, and at least every CHECK_EVERY: a
        // monitor restarted between two samples of a slow feed (a daily one) leaves the count
        // as it was, and must be noticed at the next send, not 16 samples later.
        let changed = std::mem::replace(&mut self.last_count, count) != count;
        if self.waited.swap(false, Ordering::Relaxed)
            || changed
            || self.stats.samples.is_multiple_of(16)
            || self.last_check.elapsed() >= CHECK_EVERY
        {
            self.last_check = Instant::now();
            self.check_watched()?;
        }
        Ok(())
    }

    fn check_watched(&self) -> Result<(), PublishError> {
        if self.watched.is_empty() {
            return Ok(());
        }
        let mut present = 0;
        self.service.dynamic_config().list_subscribers(|d| {
            if self.watched.contains(&d.subscriber_id) {
                present += 1;
            }
            CallbackProgression::Continue
        });
        if present < self.watched.len() {
            Err(PublishError::SubscriberLost)
        } else {
            Ok(())
        }
    }
}
