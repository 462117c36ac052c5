//! The position service `NAME/position`: where the consumer of stream `NAME` stands, so that a
//! producer resumes by itself after either side restarts.
//!
//! A consumer (the monitor, or `bridge out` relaying the monitor on the far host) publishes a
//! [`Position`] whenever it changes, and every [`HEARTBEAT`] even when it does not. The service
//! keeps the last one as history, so a producer that connects late (a restarted `feed`, a
//! restarted bridge) learns it at once. Two numbers matter:
//! - `next_seq`: the next step the consumer needs. A producer that continues from there loses
//!   nothing and duplicates nothing: it is the consumer's reassembly position, inside an episode
//!   while the consumer holds that episode's first steps;
//! - `decided_seq`: every step before it is decided; with [`DURABLE`] it is also in the
//!   consumer's state directory and survives its restart. Buffers upstream (`bridge out`) free
//!   what lies before it.
//!
//! `instance` changes with every run of the consumer: a producer that lost its consumer waits for
//! a position from a new instance before it rewinds, never for a stale one of the dead run.

use std::time::{Duration, Instant};

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use super::node::{service_name, Ipc};
use super::payload::{now_ns, stream_id};
use crate::error::{Error, Result};

/// Flag: `decided_seq` is on disk (the consumer runs with a state directory).
pub const DURABLE: u32 = 1;
/// Flag: the consumer has received the end-of-stream marker at `next_seq`.
pub const ENDED: u32 = 2;
/// A position is republished at least this often, changed or not.
pub const HEARTBEAT: Duration = Duration::from_millis(100);
/// A changed position is published at most this often (the last change is never held back
/// longer than this).
pub const MIN_INTERVAL: Duration = Duration::from_millis(1);

/// Where a stream's consumer stands (the payload of `NAME/position`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("regimewatch::Position/1")]
pub struct Position {
    /// [`stream_id`] of the stream's service name.
    pub stream_id: u64,
    /// This run of the consumer ([`instance_id`]).
    pub instance: u64,
    /// The next step the consumer needs.
    pub next_seq: u64,
    /// Every step before this one is decided.
    pub decided_seq: u64,
    /// [`DURABLE`], [`ENDED`].
    pub flags: u32,
    pub reserved: u32,
}

impl Position {
    /// True when the consumer has received the end of the stream at `next_seq`.
    pub fn ended(&self) -> bool {
        self.flags & ENDED != 0
    }
}

/// An identifier of this run of a process: its pid and the time it asked, mixed. Not a random
/// number of any result: it only tells one run of a consumer from the next.
pub fn instance_id() -> u64 {
    let pid = u64::from(std::process::id());
    super::payload::fnv1a(now_ns() ^ (pid << 40), &pid.to_le_bytes()).max(1)
}

/// The position service name of stream `stream`.
pub fn position_service(stream: &str) -> String {
    format!("{stream}/position")
}

fn open(node: &Node<Ipc>, stream: &str) -> Result<PortFactory<Ipc, Position, ()>> {
    let name = position_service(stream);
    let sname = service_name(&name)?;
    for _ in 0..50 {
        match node
            .service_builder(&sname)
            .publish_subscribe::<Position>()
            .enable_safe_overflow(true)
            .subscriber_max_buffer_size(4)
            .history_size(1)
            .max_publishers(4)
            .max_subscribers(8)
            .open_or_create()
        {
            Ok(s) => return Ok(s),
            // a dying service of a previous run: let its owner finish, then retry
            Err(_) => std::thread::sleep(Duration::from_millis(20)),
        }
    }
    Err(Error::Transport(format!(
        "cannot open the position service '{name}'"
    )))
}

/// The consumer's side of `NAME/position`.
pub struct PositionPublisher {
    _service: PortFactory<Ipc, Position, ()>,
    publisher: Publisher<Ipc, Position, ()>,
    stream_id: u64,
    instance: u64,
    last: Option<Position>,
    last_sent: Instant,
}

impl PositionPublisher {
    /// Opens (or creates) the position service of `stream` for this run (`instance`).
    pub fn new(node: &Node<Ipc>, stream: &str, instance: u64) -> Result<Self> {
        let service = open(node, stream)?;
        let publisher = service.publisher_builder().create().map_err(|e| {
            Error::Transport(format!("cannot publish the position of '{stream}': {e:?}"))
        })?;
        Ok(PositionPublisher {
            _service: service,
            publisher,
            stream_id: stream_id(stream),
            instance,
            last: None,
            last_sent: Instant::now(),
        })
    }

    /// Publishes the position when it changed (at most every [`MIN_INTERVAL`], at once when its
    /// flags changed) or when the last one is older than [`HEARTBEAT`]; `force` publishes now.
    pub fn update(&mut self, next_seq: u64, decided_seq: u64, flags: u32, force: bool) {
        let p = Position {
            stream_id: self.stream_id,
            instance: self.instance,
            next_seq,
            decided_seq,
            flags,
            reserved: 0,
        };
        let age = self.last_sent.elapsed();
        let changed = self.last != Some(p);
        // a change of flags (the end of the stream) goes out at once: the consumer may stop
        // right after it
        let flags_changed = self.last.is_none_or(|l| l.flags != flags);
        if force || flags_changed || (changed && age >= MIN_INTERVAL) || age >= HEARTBEAT {
            // a failed send is retried at the next heartbeat: positions are state, not events
            if self.publisher.send_copy(p).is_ok() {
                self.last = Some(p);
                self.last_sent = Instant::now();
            }
        }
    }
}

/// A producer's reader of `NAME/position`.
pub struct PositionSubscriber {
    _service: PortFactory<Ipc, Position, ()>,
    subscriber: Subscriber<Ipc, Position, ()>,
    stream_id: u64,
    latest: Option<Position>,
}

impl PositionSubscriber {
    /// Subscribes to the position of `stream`.
    pub fn new(node: &Node<Ipc>, stream: &str) -> Result<Self> {
        let service = open(node, stream)?;
        let subscriber = service
            .subscriber_builder()
            .history_request(1)
            .create()
            .map_err(|e| {
                Error::Transport(format!(
                    "cannot subscribe to the position of '{stream}': {e:?}"
                ))
            })?;
        Ok(PositionSubscriber {
            _service: service,
            subscriber,
            stream_id: stream_id(stream),
            latest: None,
        })
    }

    /// Reads what arrived; returns the newest position of this stream seen so far.
    pub fn latest(&mut self) -> Option<Position> {
        while let Ok(Some(sample)) = self.subscriber.receive() {
            let p = *sample.payload();
            if p.stream_id == self.stream_id {
                self.latest = Some(p);
            }
        }
        self.latest
    }

    /// Waits until a position of an instance other than `not_instance` arrives (`None`: any);
    /// `None` on timeout or when `stop` says so.
    pub fn wait_for(
        &mut self,
        not_instance: Option<u64>,
        timeout: Duration,
        stop: impl Fn() -> bool,
    ) -> Option<Position> {
        let start = Instant::now();
        loop {
            if let Some(p) = self.latest() {
                if Some(p.instance) != not_instance {
                    return Some(p);
                }
            }
            if stop() || start.elapsed() >= timeout {
                return None;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_position_layout_is_fixed() {
        assert_eq!(std::mem::size_of::<Position>(), 40);
        assert_eq!(std::mem::align_of::<Position>(), 8);
        // SAFETY: calling `type_name` only returns the declared name.
        let name = unsafe { <Position as ZeroCopySend>::type_name() };
        assert_eq!(name, "regimewatch::Position/1");
    }

    #[test]
    fn instances_differ_between_calls() {
        let a = instance_id();
        std::thread::sleep(Duration::from_millis(1));
        assert_ne!(a, instance_id());
    }
}
