//! `bridge out`: subscribes to a local stream and republishes it over zenoh, keeping what the
//! monitor has not decided for resends (see [`super`] for the protocol).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use iceoryx2::port::subscriber::Subscriber;
use serde::{Deserialize, Serialize};
use zenoh::bytes::ZBytes;
use zenoh::qos::CongestionControl;
use zenoh::Wait;

use super::wire::{self, REWOUND, TIP};
use super::{key_prefix, put, Rewound, Tip, Upstream, ZenohSettings, HEARTBEAT};
use crate::error::{Error, Result};
use crate::transport::events::EventPublisher;
use crate::transport::node::{cleanup_dead_nodes, create_node, Ipc};
use crate::transport::payload::SampleHeader;
use crate::transport::position::{instance_id, PositionPublisher, ENDED};
use crate::transport::service::{self, SUBSCRIBER_BUFFER};
use crate::transport::signal::Shutdown;

/// How `bridge out` runs.
#[derive(Clone, Debug)]
pub struct OutSettings {
    /// The local stream (iceoryx2 service name), also its name on the far side.
    pub service: String,
    pub zenoh: ZenohSettings,
    /// Bytes of samples kept for resends; when full, the local stream is not read (the producer
    /// waits).
    pub buffer_bytes: usize,
    /// Stop once the monitor has acknowledged the end of the stream.
    pub until_end: bool,
}

/// What `bridge out` did.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct OutStats {
    /// Samples read from the local stream (the end-of-stream marker included).
    pub samples_in: u64,
    /// Steps in them.
    pub steps_in: u64,
    /// Sample frames put on zenoh (resends included).
    pub frames_sent: u64,
    /// Of those, frames sent again after a resume request.
    pub frames_resent: u64,
    /// Resume requests answered.
    pub rewinds: u64,
    /// Steps a resume request asked for that were no longer held (a monitor restarted without
    /// its state, or beyond what it had decided): the monitor reports them as a gap.
    pub unrecoverable_steps: u64,
    /// Times the buffer was full, so that reading the local stream paused.
    pub buffer_full: u64,
    /// Most bytes held at once.
    pub buffer_peak_bytes: u64,
    /// Frames still held at the end.
    pub buffered_frames: u64,
    /// Whether the monitor acknowledged the end of the stream.
    pub end_acknowledged: bool,
}

struct Held {
    seq: u64,
    steps: u64,
    ends_stream: bool,
    bytes: ZBytes,
    len: usize,
}

/// Runs `bridge out` until Ctrl-C/SIGTERM or, with `until_end`, the acknowledged end of the
/// stream. `log` receives one line per thing an operator should know (connections, resumes,
/// losses).
pub fn run(
    settings: &OutSettings,
    shutdown: &Shutdown,
    log: &mut dyn FnMut(String),
) -> Result<OutStats> {
    let key = key_prefix(&settings.service)?;
    if settings.buffer_bytes == 0 {
        return Err(Error::setting("buffer_bytes", 0, "a positive size"));
    }
    let session = settings.zenoh.open()?;
    let data = session
        .declare_publisher(format!("{key}/data"))
        .congestion_control(CongestionControl::Block)
        .wait()
        .map_err(|e| Error::Transport(format!("cannot declare the zenoh publisher: {e}")))?;
    let upstream = session
        .declare_subscriber(format!("{key}/position"))
        .wait()
        .map_err(|e| Error::Transport(format!("cannot declare the zenoh subscriber: {e}")))?;
    let cleaned = cleanup_dead_nodes()?;
    if cleaned > 0 {
        log(format!("cleaned up {cleaned} dead iceoryx2 node(s)"));
    }
    let node = create_node("regimewatch-bridge-out")?;
    let me = instance_id();
    let mut stats = OutStats::default();

    // the local stream: wait for its producer to create it
    let mut announced = false;
    let (svc, decl) = loop {
        if shutdown.requested() {
            return Ok(stats);
        }
        if let Some(found) = service::open(&node, &settings.service)? {
            break found;
        }
        if !announced {
            log(format!(
                "waiting for the local stream '{}'",
                settings.service
            ));
            announced = true;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let feature_names = service::feature_names(&svc, &decl);
    // The subscriber is made once bridge in has asked for data: until then the producer sees
    // no subscriber and waits, so that it starts when the whole chain can carry its samples.
    let mut local: Option<Subscriber<Ipc, [f64], SampleHeader>> = None;
    let events = EventPublisher::new(&node, &settings.service)?;
    log(format!(
        "reading '{}' ({}), sending on zenoh key {key}/data",
        settings.service,
        decl.describe()
    ));

    let mut held: VecDeque<Held> = VecDeque::new();
    let mut held_bytes = 0usize;
    // index in `held` of the next frame to send
    let mut cursor = 0usize;
    let mut sent_seq: Option<u64> = None;
    let mut end_seq: Option<u64> = None;
    // what the producer is to send next (`None` until known)
    let mut local_next: Option<u64> = None;
    let mut served: Option<(u64, u64)> = None;
    let mut latest: Option<Upstream> = None;
    let mut position: Option<PositionPublisher> = None;
    let mut full = false;
    let mut last_tip: Option<Instant> = None;
    let mut acked_end = false;
    let mut bridge_seen = false;

    loop {
        if shutdown.requested() {
            break;
        }
        let mut busy = false;
        // 1. upstream: the far side's position and resume requests
        while let Ok(Some(sample)) = upstream.try_recv() {
            busy = true;
            let up: Upstream = match serde_json::from_slice(&sample.payload().to_bytes()) {
                Ok(u) => u,
                Err(e) => {
                    log(format!(
                        "ignored an upstream message that is not this version's: {e}"
                    ));
                    continue;
                }
            };
            if !bridge_seen {
                log("bridge in is connected".to_string());
                bridge_seen = true;
            }
            if let Some(m) = up.monitor {
                // free what the monitor has decided
                while let Some(f) = held.front() {
                    if f.ends_stream || f.seq + f.steps > m.decided_seq {
                        break;
                    }
                    held_bytes -= f.len;
                    held.pop_front();
                    cursor = cursor.saturating_sub(1);
                }
            }
            // epoch 0: bridge in has no monitor yet and asks for nothing
            if up.epoch > 0 && served != Some((up.bridge, up.epoch)) {
                served = Some((up.bridge, up.epoch));
                stats.rewinds += 1;
                let from = up.from_seq;
                let (start, lost) = match held.front() {
                    Some(f) if from < f.seq => (f.seq, f.seq - from),
                    Some(_) => (from, 0),
                    None => match local_next {
                        Some(n) if n > from => (n, n - from),
                        _ => (from, 0),
                    },
                };
                if lost > 0 {
                    stats.unrecoverable_steps += lost;
                    log(format!(
                        "bridge in asks for seq {from}, but seq {from}..{start} is no longer held ({lost} steps, decided by an earlier monitor run or never kept): the monitor will report them as a gap"
                    ));
                }
                let resend_from = held
                    .iter()
                    .position(|f| f.seq + f.steps > from || (f.ends_stream && f.seq >= from))
                    .unwrap_or(held.len());
                stats.frames_resent += cursor.saturating_sub(resend_from) as u64;
                cursor = resend_from;
                let answer = Rewound {
                    bridge: up.bridge,
                    epoch: up.epoch,
                    from_seq: start,
                    unrecoverable_steps: lost,
                };
                put(&data, wire::encode_control(REWOUND, &answer))?;
                if local_next.is_none() {
                    local_next = Some(start);
                }
                log(format!(
                    "resending from seq {start} (resume request {})",
                    up.epoch
                ));
            }
            latest = Some(up);
        }
        // 2. the local stream, while the buffer has room
        if local.is_none() && served.is_some() {
            local = Some(
                svc.subscriber_builder()
                    .buffer_size(SUBSCRIBER_BUFFER)
                    .create()
                    .map_err(|e| {
                        Error::Transport(format!(
                            "cannot subscribe to '{}': {e:?}",
                            settings.service
                        ))
                    })?,
            );
        }
        if let Some(local) = local
            .as_ref()
            .filter(|_| held_bytes < settings.buffer_bytes)
        {
            full = false;
            for _ in 0..256 {
                let Some(sample) = local.receive().map_err(|e| {
                    Error::Transport(format!("cannot receive on '{}': {e:?}", settings.service))
                })?
                else {
                    break;
                };
                busy = true;
                let h = *sample.user_header();
                let bytes = wire::encode_sample(&h, sample.payload());
                drop(sample);
                let n = u64::from(h.n_steps);
                stats.samples_in += 1;
                stats.steps_in += n;
                if h.ends_stream() {
                    end_seq = Some(h.seq);
                }
                local_next = Some(h.seq + n);
                held_bytes += bytes.len();
                stats.buffer_peak_bytes = stats.buffer_peak_bytes.max(held_bytes as u64);
                held.push_back(Held {
                    seq: h.seq,
                    steps: n,
                    ends_stream: h.ends_stream(),
                    len: bytes.len(),
                    bytes: ZBytes::from(bytes),
                });
                if held_bytes >= settings.buffer_bytes {
                    break;
                }
            }
        } else if local.is_some() && !full {
            full = true;
            stats.buffer_full += 1;
            log(format!(
                "the buffer is full ({} MB not yet decided by the monitor): the producer waits",
                held_bytes >> 20
            ));
        }
        // 3. send what is not sent yet
        for _ in 0..256 {
            let Some(f) = held.get(cursor) else { break };
            put(&data, f.bytes.clone())?;
            sent_seq = Some(f.seq + f.steps);
            cursor += 1;
            stats.frames_sent += 1;
            busy = true;
        }
        // 4. heartbeat: the declaration and how far it has sent
        if last_tip.is_none_or(|t| t.elapsed() >= HEARTBEAT) {
            let tip = Tip {
                bridge: me,
                decl,
                feature_names: feature_names.clone(),
                sent_seq,
                end_seq,
            };
            put(&data, wire::encode_control(TIP, &tip))?;
            last_tip = Some(Instant::now());
        }
        // 5. the local position (once the far side has said where it stands) and the end ack
        if let Some(up) = &latest {
            let (decided, flags) = up.monitor.map_or((0, 0), |m| (m.decided_seq, m.flags));
            let next = local_next.unwrap_or(up.from_seq);
            let ended = up
                .monitor
                .is_some_and(|m| m.flags & ENDED != 0 && Some(m.next_seq) == end_seq);
            let p = match &mut position {
                Some(p) => p,
                None => position.insert(PositionPublisher::new(&node, &settings.service, me)?),
            };
            p.update(
                next,
                decided,
                flags & !ENDED | if ended { ENDED } else { 0 },
                false,
            );
            if ended && !acked_end {
                acked_end = true;
                stats.end_acknowledged = true;
                let ack = serde_json::json!({
                    "event": "stream_end",
                    "stream": settings.service,
                    "next_seq": end_seq,
                    "via": "bridge",
                });
                let _ = events.publish(ack.to_string().as_bytes());
                log(format!(
                    "the monitor acknowledged the end of the stream at seq {}",
                    end_seq.unwrap_or(0)
                ));
            }
        }
        if settings.until_end && acked_end && cursor >= held.len() {
            // let the producer read the acknowledgement before its publisher goes
            std::thread::sleep(crate::transport::monitor::EVENTS_LINGER);
            break;
        }
        if !busy {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    stats.buffered_frames = held.len() as u64;
    let _ = session.close().wait();
    Ok(stats)
}
