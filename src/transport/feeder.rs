//! The producer: publishes a dataset on a stream, in order, step by step or episode by episode,
//! as fast as possible or at a fixed rate.
//!
//! Step `t` of episode `e` has the sequence number `Σ_{e' < e} len(e') + t`, so the numbers are
//! a property of the dataset and a producer restarted with `from_seq` continues exactly where a
//! consumer asks it to.

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};

use super::decl::StreamDecl;
use super::events::EventSubscriber;
use super::node::check_service;
use super::node::{cleanup_dead_nodes, create_node};
use super::payload::{encode_label, LABEL_BYTES};
use super::position::{PositionSubscriber, HEARTBEAT};
use super::publisher::{FlowControl, PublishError, PublishStats, StreamPublisher};
use super::signal::Shutdown;
use crate::data::{Dataset, Episode};
use crate::error::{Error, Result};

/// How a dataset is fed.
#[derive(Clone, Debug)]
pub struct FeedSettings {
    /// The stream (iceoryx2 service name).
    pub service: String,
    /// One sample per episode instead of one per step.
    pub per_episode: bool,
    /// Samples per second (steps, or episodes with `per_episode`); `None`: as fast as possible.
    pub rate: Option<f64>,
    /// First sequence number to publish.
    pub from_seq: u64,
    /// What to do when a subscriber is full.
    pub flow: FlowControl,
    /// Wait for this many subscribers before publishing.
    pub subscribers: usize,
    /// How long to wait for them.
    pub wait_timeout: Duration,
    /// After the end-of-stream marker, wait this long for a monitor to acknowledge it on
    /// `NAME/events` (a producer that exits before its subscriber has connected to it would
    /// take its undelivered samples with it).
    pub ack_timeout: Duration,
    /// When a subscriber disappears (its monitor died): keep the stream open, wait for a
    /// consumer to come back, learn where it stands from `NAME/position`, and resume there.
    /// `false`: stop, as before, and say so ([`FeedEnd::SubscriberLost`]).
    pub resume_on_loss: bool,
    /// How long to wait for a lost consumer to come back; `None`: as long as it takes.
    pub reconnect_timeout: Option<Duration>,
}

impl FeedSettings {
    /// Checks every setting is in range — a valid service name, a rate finite and > 0:
    /// [`Error::Setting`] names the first that is not. (That `from_seq` is within the data is
    /// checked by [`feed`].)
    pub fn validate(&self) -> Result<()> {
        check_service(&self.service)?;
        if let Some(r) = self.rate {
            if !(r > 0.0 && r.is_finite()) {
                return Err(Error::setting(
                    "rate",
                    r,
                    "a positive number of samples per second",
                ));
            }
        }
        Ok(())
    }
}

/// How a feed ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FeedEnd {
    /// Everything was published, and the end-of-stream marker.
    Finished,
    /// Ctrl-C / SIGTERM.
    Interrupted,
    /// A subscriber disappeared; publishing stopped so that nothing goes unseen.
    SubscriberLost,
}

/// What a feed did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct FeedOutcome {
    pub service: String,
    pub end: FeedEnd,
    pub stats: PublishStats,
    /// The first sequence number not published.
    pub next_seq: u64,
    /// Steps in the dataset.
    pub total_steps: u64,
    pub elapsed_s: f64,
    /// Samples per second achieved.
    pub rate_per_s: f64,
    /// Whether a monitor acknowledged the end of the stream (`None`: not asked).
    pub acknowledged: Option<bool>,
    /// Warnings (e.g. `from_seq` inside an episode), and each resume.
    pub notes: Vec<String>,
    /// Times the feed lost its consumer and resumed where a new one stood.
    pub resumes: u64,
}

/// Spaces samples `1 / rate` apart: sleeps for long waits, yields the CPU for the last 100 µs.
struct Pacer {
    start: Instant,
    interval_ns: f64,
    n: u64,
}

impl Pacer {
    fn wait(&mut self) {
        let target = Duration::from_nanos((self.n as f64 * self.interval_ns) as u64);
        self.n += 1;
        loop {
            let now = self.start.elapsed();
            if now >= target {
                return;
            }
            let left = target - now;
            if left > Duration::from_micros(200) {
                std::thread::sleep(left - Duration::from_micros(100));
            } else {
                // yield rather than spin: on a busy machine the consumer may need this core
                std::thread::yield_now();
            }
        }
    }
}

/// Publishes `dataset` on the stream of `settings`. The end is reported in the outcome
/// (finished, interrupted, subscriber lost); errors are failures to publish at all.
pub fn feed(
    dataset: &Dataset,
    settings: &FeedSettings,
    shutdown: &Shutdown,
) -> Result<FeedOutcome> {
    feed_until_abort(dataset, settings, shutdown, None)
}

/// [`feed`], aborting the process (as a crash would) once `abort_after_steps` steps are
/// published: the crash tests' hook, reached only through `testkit::feed_then_abort`.
pub(crate) fn feed_until_abort(
    dataset: &Dataset,
    settings: &FeedSettings,
    shutdown: &Shutdown,
    abort_after_steps: Option<u64>,
) -> Result<FeedOutcome> {
    let labels = dataset
        .labels
        .iter()
        .map(|l| encode_label(l))
        .collect::<Result<Vec<[u8; LABEL_BYTES]>>>()?;
    let total: u64 = dataset.n_steps() as u64;
    settings.validate()?;
    if settings.from_seq > total {
        return Err(Error::Invalid(format!(
            "the first seq {} is past the end of the data ({total} steps, seq 0..{total})",
            settings.from_seq
        )));
    }
    let max_len = dataset.episodes.iter().map(Episode::len).max().unwrap_or(1);
    let decl = StreamDecl::of(dataset);
    cleanup_dead_nodes()?;
    let node = create_node("regimewatch-feed")?;
    let max_steps = if settings.per_episode { max_len } else { 1 };
    // The feature names ride in the declaration when they fit (a note says when they do not).
    let mut notes = Vec::new();
    let names: &[String] = if dataset.feature_names.is_empty()
        || decl.declarable_names(&dataset.feature_names).is_some()
    {
        &dataset.feature_names
    } else {
        notes.push(format!(
            "the feature names are not declared on the stream (one per feature, at most {} bytes \
             as JSON): the monitor calls them ω1 … ω{}",
            super::decl::MAX_ATTRIBUTE_BYTES,
            decl.n_features
        ));
        &[]
    };
    let mut publisher = StreamPublisher::new(
        &node,
        &settings.service,
        decl,
        names,
        settings.flow,
        max_steps,
        shutdown.clone(),
    )?;
    if !publisher.wait_for_subscribers(settings.subscribers, settings.wait_timeout) {
        if shutdown.requested() {
            return Ok(outcome(
                settings,
                FeedEnd::Interrupted,
                &publisher,
                settings.from_seq,
                total,
                Instant::now(),
                notes,
            ));
        }
        return Err(Error::Transport(format!(
            "no subscriber on '{}' after {:.1} s (expected {}): start the monitor first, or wait for 0 subscribers",
            settings.service,
            settings.wait_timeout.as_secs_f64(),
            settings.subscribers
        )));
    }
    // acknowledgements come on the events service; drop the history of earlier runs
    let events = if settings.subscribers > 0 {
        let ev = EventSubscriber::new(&node, &settings.service)?;
        // connect to the monitor's events publisher now: one that ends right after the stream
        // (monitor --until-end) would otherwise be gone before this subscriber saw it
        let wait = Instant::now();
        while ev.publishers() == 0
            && wait.elapsed() < settings.ack_timeout.min(Duration::from_secs(2))
            && !shutdown.requested()
        {
            std::thread::sleep(Duration::from_millis(1));
        }
        while ev.receive()?.is_some() {}
        Some(ev)
    } else {
        None
    };
    let start = Instant::now();
    let mut pacer = settings.rate.map(|r| Pacer {
        start,
        interval_ns: 1e9 / r,
        n: 0,
    });
    let mut positions = if settings.subscribers > 0 && settings.resume_on_loss {
        Some(PositionSubscriber::new(&node, &settings.service)?)
    } else {
        None
    };
    // The run of the consumer being fed. A loss is recognised by a position of another run, and
    // a slow feed (a sample a day) may hear of the restarted monitor before it notices the
    // loss, so this is learnt now (a monitor publishes its position as it subscribes, then
    // every HEARTBEAT), not from the newest position at the loss.
    let mut feeding = positions
        .as_mut()
        .and_then(|p| p.wait_for(None, 2 * HEARTBEAT, || shutdown.requested()))
        .map(|p| p.instance);
    let mut from_seq = settings.from_seq;
    let mut published_steps = 0u64;
    let mut resumes = 0u64;
    let finish = |end, publisher: &StreamPublisher, next_seq, notes, resumes| {
        let mut o = outcome(settings, end, publisher, next_seq, total, start, notes);
        o.resumes = resumes;
        o
    };
    loop {
        let run = publish_from(
            dataset,
            &labels,
            settings,
            &mut publisher,
            from_seq,
            &mut pacer,
            &mut published_steps,
            abort_after_steps,
            shutdown,
            &mut notes,
        )?;
        match run {
            Run::Stopped(end, next_seq) => {
                return Ok(finish(end, &publisher, next_seq, notes, resumes))
            }
            Run::Lost(next_seq) => {
                let Some(pos) = positions.as_mut() else {
                    return Ok(finish(
                        FeedEnd::SubscriberLost,
                        &publisher,
                        next_seq,
                        notes,
                        resumes,
                    ));
                };
                match wait_for_consumer(pos, feeding, &mut publisher, settings, shutdown) {
                    Some((instance, seq)) if seq <= total => {
                        feeding = Some(instance);
                        notes.push(format!(
                            "the consumer was lost after seq {}; a new one stands at seq {seq}: resumed there",
                            next_seq.saturating_sub(1)
                        ));
                        resumes += 1;
                        from_seq = seq;
                        if let Some(ev) = &events {
                            while ev.receive()?.is_some() {}
                        }
                    }
                    Some((_, seq)) => {
                        return Err(Error::Transport(format!(
                            "the consumer of '{}' asks for seq {seq}, past the end of the data ({total} steps): it was fed other data",
                            settings.service
                        )))
                    }
                    None => {
                        let end = if shutdown.requested() {
                            FeedEnd::Interrupted
                        } else {
                            notes.push(format!(
                                "no consumer came back within {:.1} s",
                                settings
                                    .reconnect_timeout
                                    .map_or(f64::INFINITY, |t| t.as_secs_f64())
                            ));
                            FeedEnd::SubscriberLost
                        };
                        return Ok(finish(end, &publisher, next_seq, notes, resumes));
                    }
                }
            }
            Run::Published => {
                let mut o = finish(FeedEnd::Finished, &publisher, total, notes, resumes);
                if settings.flow == FlowControl::Block && o.stats.dropped > 0 {
                    o.notes.push(format!(
                        "{} deliveries did not reach a subscriber that was registered but not connected (or gone): consumers report the gap",
                        o.stats.dropped
                    ));
                }
                if let Some(ev) = &events {
                    let acked = wait_for_ack(ev, total, settings.ack_timeout, shutdown)?;
                    if !acked {
                        o.notes.push(format!(
                            "no monitor acknowledged the end of the stream within {:.1} s: a consumer that had not connected yet may have missed samples",
                            settings.ack_timeout.as_secs_f64()
                        ));
                    }
                    o.acknowledged = Some(acked);
                }
                return Ok(o);
            }
        }
    }
}

/// How one pass of publishing ended.
enum Run {
    /// Everything and the end-of-stream marker went out.
    Published,
    /// Interrupted, or a subscriber was lost with nobody to resume with: the end and the first
    /// seq not published.
    Stopped(FeedEnd, u64),
    /// A subscriber disappeared; the first seq it may not have received.
    Lost(u64),
}

/// Publishes the dataset from `from_seq` to its end-of-stream marker.
#[allow(clippy::too_many_arguments)]
fn publish_from(
    dataset: &Dataset,
    labels: &[[u8; LABEL_BYTES]],
    settings: &FeedSettings,
    publisher: &mut StreamPublisher,
    from_seq: u64,
    pacer: &mut Option<Pacer>,
    published_steps: &mut u64,
    abort_after_steps: Option<u64>,
    shutdown: &Shutdown,
    notes: &mut Vec<String>,
) -> Result<Run> {
    let total: u64 = dataset.n_steps() as u64;
    let mut seq = 0u64;
    for (e, episode) in dataset.episodes.iter().enumerate() {
        let len = episode.len() as u64;
        if seq + len <= from_seq {
            seq += len;
            continue;
        }
        let first_t = from_seq.saturating_sub(seq) as usize;
        if first_t > 0 && from_seq == settings.from_seq {
            notes.push(format!(
                "seq {from_seq} is step {first_t} of episode {e} (which starts at seq {seq}): consumers drop that partial episode; starting from seq {seq} would resend it whole"
            ));
        }
        let chunks: Vec<std::ops::Range<usize>> = if settings.per_episode {
            std::iter::once(first_t..episode.len()).collect()
        } else {
            (first_t..episode.len()).map(|t| t..t + 1).collect()
        };
        for steps in chunks {
            let first_seq = seq + steps.start as u64;
            if shutdown.requested() {
                return Ok(Run::Stopped(FeedEnd::Interrupted, first_seq));
            }
            if let Some(p) = pacer {
                p.wait();
            }
            let ends = steps.end == episode.len();
            let n = steps.len() as u64;
            match publisher.publish(episode, e as u64, &labels[e], first_seq, steps, ends) {
                Ok(()) => {}
                Err(PublishError::Interrupted) => {
                    return Ok(Run::Stopped(FeedEnd::Interrupted, first_seq))
                }
                Err(PublishError::SubscriberLost) => return Ok(Run::Lost(first_seq + n)),
                Err(PublishError::Failed(err)) => return Err(err),
            }
            *published_steps += n;
            if abort_after_steps.is_some_and(|k| *published_steps >= k) {
                std::process::abort();
            }
        }
        seq += len;
    }
    match publisher.end_of_stream(total) {
        Ok(()) => Ok(Run::Published),
        Err(PublishError::Interrupted) => Ok(Run::Stopped(FeedEnd::Interrupted, total)),
        Err(PublishError::SubscriberLost) => Ok(Run::Lost(total)),
        Err(PublishError::Failed(err)) => Err(err),
    }
}

/// After a subscriber was lost: waits (cleaning up dead nodes meanwhile) for a consumer of a run
/// other than `lost` (the one fed; `None`: unknown, then the newest heard of) to publish its
/// position, then for the subscribers to be back, and returns that run and the seq it needs.
/// `None`: timed out or interrupted.
fn wait_for_consumer(
    pos: &mut PositionSubscriber,
    lost: Option<u64>,
    publisher: &mut StreamPublisher,
    settings: &FeedSettings,
    shutdown: &Shutdown,
) -> Option<(u64, u64)> {
    let lost = lost.or_else(|| pos.latest().map(|p| p.instance));
    let limit = settings.reconnect_timeout.unwrap_or(Duration::MAX);
    let start = Instant::now();
    let mut last_cleanup = Instant::now();
    loop {
        if let Some(p) = pos.wait_for(lost, Duration::from_millis(100), || shutdown.requested()) {
            let left = limit.saturating_sub(start.elapsed());
            if !publisher.wait_for_subscribers(settings.subscribers, left) {
                return None;
            }
            // the position may have moved while the subscribers connected
            let q = pos
                .latest()
                .filter(|q| q.instance == p.instance)
                .unwrap_or(p);
            return Some((q.instance, q.next_seq));
        }
        if shutdown.requested() || start.elapsed() >= limit {
            return None;
        }
        // a consumer that died leaves its port registered until someone cleans it up
        if last_cleanup.elapsed() > Duration::from_millis(500) {
            let _ = cleanup_dead_nodes();
            last_cleanup = Instant::now();
        }
    }
}

/// Waits for a `stream_end` record with `next_seq` on the events service.
fn wait_for_ack(
    ev: &EventSubscriber,
    next_seq: u64,
    timeout: Duration,
    shutdown: &Shutdown,
) -> Result<bool> {
    let start = Instant::now();
    while start.elapsed() < timeout && !shutdown.requested() {
        match ev.receive()? {
            Some(v) if v["event"] == "stream_end" && v["next_seq"] == next_seq => return Ok(true),
            Some(_) => {}
            None => std::thread::sleep(Duration::from_millis(1)),
        }
    }
    Ok(false)
}

fn outcome(
    settings: &FeedSettings,
    end: FeedEnd,
    publisher: &StreamPublisher,
    next_seq: u64,
    total_steps: u64,
    start: Instant,
    notes: Vec<String>,
) -> FeedOutcome {
    let stats = publisher.stats();
    let elapsed_s = start.elapsed().as_secs_f64();
    FeedOutcome {
        service: settings.service.clone(),
        end,
        stats,
        next_seq,
        total_steps,
        elapsed_s,
        rate_per_s: if elapsed_s > 0.0 {
            stats.samples as f64 / elapsed_s
        } else {
            0.0
        },
        acknowledged: None,
        notes,
        resumes: 0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> FeedSettings {
        FeedSettings {
            service: "regimewatch-test".into(),
            per_episode: false,
            rate: None,
            from_seq: 0,
            flow: FlowControl::Block,
            subscribers: 0,
            wait_timeout: Duration::from_secs(1),
            ack_timeout: Duration::from_secs(1),
            resume_on_loss: false,
            reconnect_timeout: None,
        }
    }

    #[test]
    fn feed_settings_out_of_range_are_setting_errors() {
        assert!(settings().validate().is_ok());
        for rate in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let s = FeedSettings {
                rate: Some(rate),
                ..settings()
            };
            match s.validate().unwrap_err() {
                Error::Setting { name, .. } => assert_eq!(name, "rate"),
                other => panic!("expected Error::Setting, got {other:?}"),
            }
        }
        let s = FeedSettings {
            service: String::new(),
            ..settings()
        };
        match s.validate().unwrap_err() {
            Error::Setting { name, .. } => assert_eq!(name, "service"),
            other => panic!("expected Error::Setting, got {other:?}"),
        }
    }
}
