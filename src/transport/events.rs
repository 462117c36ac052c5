//! The events service `NAME/events`: the monitor republishes every record about stream `NAME`
//! (episodes decided, sink events such as `regime_shift`, gaps, incomplete episodes, the
//! summary) as one JSON object per sample, `[u8]` UTF-8, for other programs.
//!
//! The service overflows safely: a reader that falls behind loses the oldest events, and the
//! monitor never waits for a reader. A reader that connects late gets the last
//! [`EVENT_HISTORY`] events.

use iceoryx2::node::Node;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use super::node::{service_name, Ipc};
use crate::error::{Error, Result};

/// Events a reader's buffer holds.
pub const EVENT_BUFFER: usize = 256;
/// Events a late reader receives on connecting.
pub const EVENT_HISTORY: usize = 64;

/// The events service name of stream `stream`.
pub fn events_service(stream: &str) -> String {
    format!("{stream}/events")
}

fn open(node: &Node<Ipc>, stream: &str) -> Result<PortFactory<Ipc, [u8], ()>> {
    let name = events_service(stream);
    node.service_builder(&service_name(&name)?)
        .publish_subscribe::<[u8]>()
        .enable_safe_overflow(true)
        .subscriber_max_buffer_size(EVENT_BUFFER)
        .history_size(EVENT_HISTORY)
        .open_or_create()
        .map_err(|e| Error::Transport(format!("cannot open events service '{name}': {e:?}")))
}

/// The monitor's side of `NAME/events`.
pub struct EventPublisher {
    _service: PortFactory<Ipc, [u8], ()>,
    publisher: Publisher<Ipc, [u8], ()>,
}

impl EventPublisher {
    /// Opens (or creates) the events service of `stream`.
    pub fn new(node: &Node<Ipc>, stream: &str) -> Result<Self> {
        let service = open(node, stream)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(4096)
            .allocation_strategy(AllocationStrategy::PowerOfTwo)
            .create()
            .map_err(|e| Error::Transport(format!("cannot publish events of '{stream}': {e:?}")))?;
        Ok(EventPublisher {
            _service: service,
            publisher,
        })
    }

    /// Publishes one JSON object.
    pub fn publish(&self, json: &[u8]) -> Result<()> {
        let sample = self
            .publisher
            .loan_slice_uninit(json.len())
            .map_err(|e| Error::Transport(format!("cannot loan an event sample: {e:?}")))?;
        sample
            .write_from_slice(json)
            .send()
            .map_err(|e| Error::Transport(format!("cannot send an event: {e:?}")))?;
        Ok(())
    }
}

/// A reader of `NAME/events`.
pub struct EventSubscriber {
    _service: PortFactory<Ipc, [u8], ()>,
    subscriber: Subscriber<Ipc, [u8], ()>,
}

impl EventSubscriber {
    /// Subscribes to the events of `stream`.
    pub fn new(node: &Node<Ipc>, stream: &str) -> Result<Self> {
        let service = open(node, stream)?;
        let subscriber = service
            .subscriber_builder()
            .history_request(EVENT_HISTORY)
            .create()
            .map_err(|e| {
                Error::Transport(format!("cannot subscribe to events of '{stream}': {e:?}"))
            })?;
        Ok(EventSubscriber {
            _service: service,
            subscriber,
        })
    }

    /// Publishers of these events (monitors) connected right now.
    pub fn publishers(&self) -> usize {
        use iceoryx2::prelude::PortFactory as _;
        self._service.dynamic_config().number_of_publishers()
    }

    /// The next event, if one is waiting.
    pub fn receive(&self) -> Result<Option<serde_json::Value>> {
        let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| Error::Transport(format!("cannot receive an event: {e:?}")))?
        else {
            return Ok(None);
        };
        serde_json::from_slice(sample.payload())
            .map(Some)
            .map_err(|e| Error::Transport(format!("an event is not JSON: {e}")))
    }
}
