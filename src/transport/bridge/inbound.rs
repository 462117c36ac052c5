//! `bridge in`: receives a stream from zenoh and republishes it into the local iceoryx2 service
//! the monitor reads, forwarding every step once and in order (see [`super`] for the protocol).

use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use zenoh::handlers::FifoChannel;
use zenoh::Wait;

use super::wire::{self, Frame};
use super::{key_prefix, put, MonitorPosition, Tip, Upstream, ZenohSettings, HEARTBEAT};
use crate::error::{Error, Result};
use crate::transport::node::{check_service, cleanup_dead_nodes, create_node};
use crate::transport::payload::stream_id;
use crate::transport::position::{instance_id, Position, PositionSubscriber};
use crate::transport::publisher::{PublishError, StreamPublisher};
use crate::transport::signal::Shutdown;

/// Frames zenoh holds for bridge in before the link pushes back.
const RECEIVE_QUEUE: usize = 8192;
/// A resume request not answered within this time is asked again (under a new epoch).
const REWIND_RETRY: Duration = Duration::from_secs(1);
/// Bridge out's tip ahead with nothing arriving for this long means frames were lost in the
/// link (a reconnect): ask for them again.
const STALL: Duration = Duration::from_millis(500);

/// How `bridge in` runs.
#[derive(Clone, Debug)]
pub struct InSettings {
    /// The stream's name on zenoh (bridge out's `--service`).
    pub service: String,
    /// The local iceoryx2 service to publish into (default: the same name).
    pub local_service: Option<String>,
    pub zenoh: ZenohSettings,
    /// Monitors (subscribers) to wait for before forwarding.
    pub subscribers: usize,
    /// Stop once the monitor has received the end of the stream.
    pub until_end: bool,
}

impl InSettings {
    /// The local service name.
    pub fn local(&self) -> &str {
        self.local_service.as_deref().unwrap_or(&self.service)
    }
}

/// What `bridge in` did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct InStats {
    /// Sample frames received from zenoh.
    pub frames_received: u64,
    /// Samples published into the local stream (the end-of-stream marker included).
    pub samples_forwarded: u64,
    pub steps_forwarded: u64,
    /// Samples received again that had been forwarded already: dropped.
    pub duplicates_dropped: u64,
    /// Samples received while a resume request was outstanding: dropped (they come again).
    pub in_flight_dropped: u64,
    /// Resume requests sent (the first one included).
    pub rewinds_requested: u64,
    /// Steps bridge out could no longer resend: the monitor reports them as a gap.
    pub lost_steps: u64,
    /// Times a new monitor run (or the first one) was found.
    pub monitors: u64,
    /// Frames that could not be decoded (each is logged).
    pub malformed_frames: u64,
}

enum Phase {
    /// Waiting for a monitor of a run other than `lost` (the one that disappeared).
    Monitor { lost: Option<u64> },
    /// Forwarding to the monitor run `instance`.
    Forwarding { instance: u64 },
}

/// Runs `bridge in` until Ctrl-C/SIGTERM or, with `until_end`, the monitor's receipt of the end
/// of the stream.
pub fn run(
    settings: &InSettings,
    shutdown: &Shutdown,
    log: &mut dyn FnMut(String),
) -> Result<InStats> {
    let key = key_prefix(&settings.service)?;
    let local = settings.local().to_string();
    check_service(&local)?;
    let session = settings.zenoh.open()?;
    let data = session
        .declare_subscriber(format!("{key}/data"))
        .with(FifoChannel::new(RECEIVE_QUEUE))
        .wait()
        .map_err(|e| Error::Transport(format!("cannot declare the zenoh subscriber: {e}")))?;
    let upstream = session
        .declare_publisher(format!("{key}/position"))
        .wait()
        .map_err(|e| Error::Transport(format!("cannot declare the zenoh publisher: {e}")))?;
    let me = instance_id();
    let mut stats = InStats::default();
    let remote_id = stream_id(&settings.service);

    // 1. the declaration, from bridge out's first tip
    log(format!("waiting for bridge out on zenoh key {key}"));
    let mut tip: Tip = loop {
        if shutdown.requested() {
            return Ok(stats);
        }
        match data.recv_timeout(Duration::from_millis(50)) {
            Ok(Some(sample)) => match wire::decode(&sample.payload().to_bytes()) {
                Ok(Frame::Tip(t)) => break t,
                Ok(_) => stats.in_flight_dropped += 1,
                Err(e) => {
                    stats.malformed_frames += 1;
                    log(e.to_string());
                }
            },
            Ok(None) => {}
            Err(e) => return Err(Error::Transport(format!("zenoh receive failed: {e}"))),
        }
    };
    log(format!(
        "bridge out is connected: '{}' declares {}",
        settings.service,
        tip.decl.describe()
    ));
    let decl = tip.decl;
    let cleaned = cleanup_dead_nodes()?;
    if cleaned > 0 {
        log(format!("cleaned up {cleaned} dead iceoryx2 node(s)"));
    }
    let node = create_node("regimewatch-bridge-in")?;
    let mut publisher =
        StreamPublisher::relay(&node, &local, decl, &tip.feature_names, shutdown.clone())?;
    let mut positions = PositionSubscriber::new(&node, &local)?;
    log(format!("publishing into the local stream '{local}'"));

    let mut phase = Phase::Monitor { lost: None };
    let mut announced_wait = false;
    let mut expected = 0u64;
    let mut epoch = 0u64;
    // a resume request waiting for its answer, and when it was sent
    let mut awaiting: Option<Instant> = None;
    let mut last_progress = Instant::now();
    let mut last_up: Option<Instant> = None;
    let mut last_cleanup = Instant::now();
    let mut forwarded_end: Option<u64> = None;
    let mut done_at: Option<Instant> = None;

    loop {
        if shutdown.requested() {
            break;
        }
        let monitor = positions.latest();
        let mut rewind_to: Option<u64> = None;
        match phase {
            Phase::Monitor { lost } => {
                if let Some(p) = monitor.filter(|p| Some(p.instance) != lost) {
                    if publisher.subscribers() >= settings.subscribers
                        && publisher
                            .wait_for_subscribers(settings.subscribers, Duration::from_secs(1))
                    {
                        let p = positions.latest().unwrap_or(p);
                        stats.monitors += 1;
                        log(format!(
                            "the monitor stands at seq {}{}",
                            p.next_seq,
                            if lost.is_some() { " (a new run)" } else { "" }
                        ));
                        phase = Phase::Forwarding {
                            instance: p.instance,
                        };
                        expected = p.next_seq;
                        rewind_to = Some(expected);
                    }
                } else if !announced_wait {
                    announced_wait = true;
                    log(format!("waiting for a monitor on '{local}'"));
                }
                if last_cleanup.elapsed() > Duration::from_millis(500) {
                    let _ = cleanup_dead_nodes();
                    last_cleanup = Instant::now();
                }
            }
            Phase::Forwarding { instance } => {
                if monitor.is_some_and(|p| p.instance != instance) {
                    // a new monitor run while nothing was being sent: the old one is gone, and
                    // the next pass takes the new one as any monitor found (its subscribers
                    // waited for and watched, then a resume from where it stands)
                    phase = Phase::Monitor {
                        lost: Some(instance),
                    };
                }
            }
        }
        // 2. frames from bridge out
        let mut busy = false;
        for _ in 0..1024 {
            if rewind_to.is_some() {
                break;
            }
            let sample = match data.try_recv() {
                Ok(Some(s)) => s,
                Ok(None) => break,
                Err(e) => return Err(Error::Transport(format!("zenoh receive failed: {e}"))),
            };
            busy = true;
            let frame = match wire::decode(&sample.payload().to_bytes()) {
                Ok(f) => f,
                Err(e) => {
                    stats.malformed_frames += 1;
                    log(e.to_string());
                    continue;
                }
            };
            match frame {
                Frame::Tip(t) => {
                    if t.bridge != tip.bridge {
                        log("bridge out restarted".to_string());
                    }
                    if t.decl != decl {
                        return Err(Error::Invalid(format!(
                            "bridge out now declares {} for '{}', not {}: restart bridge in for the new stream",
                            t.decl.describe(),
                            settings.service,
                            decl.describe()
                        )));
                    }
                    tip = t;
                }
                Frame::Rewound(r) => {
                    if r.bridge == me && r.epoch == epoch {
                        awaiting = None;
                        last_progress = Instant::now();
                        if r.unrecoverable_steps > 0 {
                            stats.lost_steps += r.unrecoverable_steps;
                            log(format!(
                                "bridge out no longer holds seq {expected}..{}: {} steps lost (the monitor reports the gap)",
                                r.from_seq, r.unrecoverable_steps
                            ));
                        }
                        expected = expected.max(r.from_seq);
                    }
                }
                Frame::Sample(h, values) => {
                    stats.frames_received += 1;
                    if !matches!(phase, Phase::Forwarding { .. }) || awaiting.is_some() {
                        stats.in_flight_dropped += 1;
                        continue;
                    }
                    if h.stream_id != remote_id {
                        stats.malformed_frames += 1;
                        log(format!(
                            "a frame of another stream (id {:#x}) arrived on {key}: ignored",
                            h.stream_id
                        ));
                        continue;
                    }
                    let n = u64::from(h.n_steps);
                    let end = h.ends_stream();
                    if (!end && h.seq + n <= expected) || (end && h.seq < expected) {
                        stats.duplicates_dropped += 1;
                        continue;
                    }
                    if h.seq > expected {
                        // frames were lost in the link: ask for them again
                        rewind_to = Some(expected);
                        continue;
                    }
                    match publisher.publish_sample(&h, &values) {
                        Ok(()) => {
                            stats.samples_forwarded += 1;
                            stats.steps_forwarded += n;
                            expected = h.seq + n;
                            last_progress = Instant::now();
                            if end {
                                forwarded_end = Some(h.seq);
                            }
                        }
                        Err(PublishError::SubscriberLost) => {
                            let lost = match phase {
                                Phase::Forwarding { instance } => Some(instance),
                                Phase::Monitor { lost } => lost,
                            };
                            log(format!(
                                "the monitor disappeared after seq {}: waiting for it to come back",
                                expected.saturating_sub(1)
                            ));
                            phase = Phase::Monitor { lost };
                            announced_wait = true;
                            break;
                        }
                        Err(PublishError::Interrupted) => break,
                        Err(PublishError::Failed(e)) => return Err(e),
                    }
                }
            }
        }
        // 3. what to ask of bridge out
        if let Phase::Forwarding { .. } = phase {
            let stalled = awaiting.is_none()
                && tip.sent_seq.is_some_and(|s| s > expected)
                && last_progress.elapsed() > STALL;
            let unanswered = awaiting.is_some_and(|t| t.elapsed() > REWIND_RETRY);
            if rewind_to.is_none() && (stalled || unanswered) {
                rewind_to = Some(expected);
            }
        }
        let mut changed = false;
        if let Some(from) = rewind_to {
            epoch += 1;
            stats.rewinds_requested += 1;
            awaiting = Some(Instant::now());
            last_progress = Instant::now();
            expected = from;
            changed = true;
        }
        if changed || last_up.is_none_or(|t| t.elapsed() >= HEARTBEAT) {
            let up = Upstream {
                bridge: me,
                epoch,
                from_seq: expected,
                monitor: match phase {
                    Phase::Forwarding { .. } => monitor.map(MonitorPosition::from),
                    Phase::Monitor { .. } => None,
                },
            };
            // serializing this plain struct cannot fail
            let bytes = serde_json::to_vec(&up).unwrap_or_default();
            put(&upstream, bytes)?;
            last_up = Some(Instant::now());
        }
        // 4. the end: the monitor has the end-of-stream marker, bridge out has been told
        if settings.until_end {
            let received = |p: &Position| p.ended() && Some(p.next_seq) == forwarded_end;
            if done_at.is_none() && monitor.as_ref().is_some_and(received) {
                done_at = Some(Instant::now());
            }
            if done_at.is_some_and(|t| t.elapsed() > 3 * HEARTBEAT) {
                break;
            }
        }
        if !busy {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    let _ = session.close().wait();
    Ok(stats)
}
