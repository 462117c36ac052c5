//! Opening a stream's iceoryx2 publish-subscribe service: the producer creates it with the
//! declaration as attributes (or opens it and checks the declaration), the consumer opens it and
//! reads the declaration.

use iceoryx2::node::Node;
use iceoryx2::prelude::PortFactory as _;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError,
};
use iceoryx2::service::port_factory::publish_subscribe::PortFactory;

use super::decl::StreamDecl;
use super::node::{service_name, Ipc};
use super::payload::SampleHeader;
use crate::error::{Error, Result};

/// The port factory of a stream service.
pub type StreamService = PortFactory<Ipc, [f64], SampleHeader>;

/// Samples a subscriber can hold before a blocking publisher waits.
pub const SUBSCRIBER_BUFFER: usize = 1024;
/// Subscribers a stream admits (monitors and other consumers).
pub const MAX_SUBSCRIBERS: usize = 4;
/// Publishers a stream admits (a restarted producer may overlap a dying one).
pub const MAX_PUBLISHERS: usize = 2;

fn builder(
    node: &Node<Ipc>,
    name: &iceoryx2::prelude::ServiceName,
) -> iceoryx2::service::builder::publish_subscribe::Builder<[f64], SampleHeader, Ipc> {
    node.service_builder(name)
        .publish_subscribe::<[f64]>()
        .user_header::<SampleHeader>()
        .enable_safe_overflow(false)
        .subscriber_max_buffer_size(SUBSCRIBER_BUFFER)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_publishers(MAX_PUBLISHERS)
        .history_size(0)
}

fn open_error(name: &str, e: PublishSubscribeOpenError) -> Error {
    let why = match e {
        PublishSubscribeOpenError::IncompatibleTypes => {
            "it exists with another payload type (not a regimewatch stream, or another format)".into()
        }
        PublishSubscribeOpenError::IncompatibleOverflowBehavior => {
            "it exists with overflow enabled (not a regimewatch stream)".into()
        }
        PublishSubscribeOpenError::ExceedsMaxNumberOfNodes
        | PublishSubscribeOpenError::DoesNotSupportRequestedAmountOfSubscribers
        | PublishSubscribeOpenError::DoesNotSupportRequestedAmountOfPublishers => format!(
            "too many processes use it (at most {MAX_PUBLISHERS} producers and {MAX_SUBSCRIBERS} consumers)"
        ),
        e => format!("{e:?}"),
    };
    Error::Transport(format!("cannot open stream service '{name}': {why}"))
}

/// Producer side: creates the stream `name` declaring `decl`, or opens the existing one and
/// checks that it declares the same dimensions.
/// `feature_names` (empty, or one per feature) are declared beside the dimensions when this call
/// creates the service.
pub fn create_or_open(
    node: &Node<Ipc>,
    name: &str,
    decl: &StreamDecl,
    feature_names: &[String],
) -> Result<StreamService> {
    let sname = service_name(name)?;
    for _ in 0..50 {
        match builder(node, &sname).open() {
            Ok(service) => {
                let declared = StreamDecl::from_attributes(name, service.attributes())?;
                declared.check(name, decl, "the dataset being fed")?;
                return Ok(service);
            }
            Err(PublishSubscribeOpenError::DoesNotExist) => {}
            Err(PublishSubscribeOpenError::InsufficientPermissions) => {
                return Err(open_error(
                    name,
                    PublishSubscribeOpenError::InsufficientPermissions,
                ))
            }
            Err(
                PublishSubscribeOpenError::IsMarkedForDestruction
                | PublishSubscribeOpenError::ServiceInCorruptedState
                | PublishSubscribeOpenError::HangsInCreation,
            ) => {
                // a dying service of a previous run: let its owner finish, then retry
                std::thread::sleep(std::time::Duration::from_millis(20));
                continue;
            }
            Err(e) => return Err(open_error(name, e)),
        }
        match builder(node, &sname)
            .create_with_attributes(&decl.to_attributes_named(feature_names)?)
        {
            Ok(service) => return Ok(service),
            Err(
                PublishSubscribeCreateError::AlreadyExists
                | PublishSubscribeCreateError::IsBeingCreatedByAnotherInstance,
            ) => std::thread::sleep(std::time::Duration::from_millis(5)),
            Err(e) => {
                return Err(Error::Transport(format!(
                    "cannot create stream service '{name}': {e:?}"
                )))
            }
        }
    }
    Err(Error::Transport(format!(
        "cannot open or create stream service '{name}': it keeps changing (another process creates and removes it)"
    )))
}

/// The reward features' names `service` (declaring `decl`) declares; empty when none.
pub fn feature_names(service: &StreamService, decl: &StreamDecl) -> Vec<String> {
    decl.feature_names(service.attributes())
}

/// Consumer side: opens the stream `name` and reads its declaration; `None` while no producer
/// has created it yet.
pub fn open(node: &Node<Ipc>, name: &str) -> Result<Option<(StreamService, StreamDecl)>> {
    let sname = service_name(name)?;
    match builder(node, &sname).open() {
        Ok(service) => {
            let decl = StreamDecl::from_attributes(name, service.attributes())?;
            Ok(Some((service, decl)))
        }
        Err(
            PublishSubscribeOpenError::DoesNotExist
            | PublishSubscribeOpenError::IsMarkedForDestruction
            | PublishSubscribeOpenError::HangsInCreation
            | PublishSubscribeOpenError::ServiceInCorruptedState,
        ) => Ok(None),
        Err(e) => Err(open_error(name, e)),
    }
}
