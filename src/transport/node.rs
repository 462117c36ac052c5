//! iceoryx2 setup: the configuration (set programmatically, so no config file is needed and
//! iceoryx2 prints no warning), the node of a process, and dead-node cleanup.
//!
//! Set `REGIMEWATCH_IOX2_CONFIG=/path/iceoryx2.toml` to use a config file instead, and
//! `IOX2_LOG_LEVEL` (trace … fatal) to see iceoryx2's own log; it defaults to errors only.

use std::sync::Once;

use iceoryx2::config::Config;
use iceoryx2::node::NodeState;
use iceoryx2::prelude::*;

use crate::error::{Error, Result};

/// The iceoryx2 service variant regimewatch uses: inter-process, shared memory.
pub type Ipc = ipc::Service;

static LOG: Once = Once::new();

/// The iceoryx2 configuration: the library defaults, or the TOML file named by
/// `REGIMEWATCH_IOX2_CONFIG`.
pub fn config() -> Result<Config> {
    LOG.call_once(|| set_log_level_from_env_or(LogLevel::Error));
    match std::env::var("REGIMEWATCH_IOX2_CONFIG") {
        Ok(path) if !path.is_empty() => {
            let file = FilePath::new(path.as_bytes()).map_err(|e| {
                Error::setting(
                    "REGIMEWATCH_IOX2_CONFIG",
                    &path,
                    format!("a file path ({e:?})"),
                )
            })?;
            Config::from_file(&file)
                .map_err(|e| Error::Transport(format!("cannot read iceoryx2 config {path}: {e:?}")))
        }
        _ => Ok(Config::default()),
    }
}

/// Creates this process's node. Signal handling is left to regimewatch
/// ([`crate::transport::signal`]), so iceoryx2 installs no handlers of its own.
pub fn create_node(name: &str) -> Result<Node<Ipc>> {
    let config = config()?;
    let node_name =
        NodeName::new(name).map_err(|e| Error::Invalid(format!("node name {name:?}: {e:?}")))?;
    NodeBuilder::new()
        .name(&node_name)
        .config(&config)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Ipc>()
        .map_err(|e| Error::Transport(format!("cannot create iceoryx2 node {name}: {e:?}")))
}

/// Removes the shared-memory resources left by processes that died without cleaning up (a
/// SIGKILLed monitor or producer). Returns how many dead nodes were cleaned.
pub fn cleanup_dead_nodes() -> Result<usize> {
    let config = config()?;
    let mut cleaned = 0;
    Node::<Ipc>::list(&config, |state| {
        if let NodeState::Dead(view) = state {
            if view.try_remove_stale_resources().is_ok() {
                cleaned += 1;
            }
        }
        CallbackProgression::Continue
    })
    .map_err(|e| Error::Transport(format!("cannot list iceoryx2 nodes: {e:?}")))?;
    Ok(cleaned)
}

/// Turns a service name into an iceoryx2 [`ServiceName`], with a clear error
/// ([`Error::Setting`] `service`).
pub fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|e| {
        Error::setting(
            "service",
            format!("{name:?}"),
            format!(
                "a name iceoryx2 accepts ({e:?}; 1 to {} bytes)",
                ServiceName::max_len()
            ),
        )
    })
}

/// Checks that `name` is a valid service name ([`service_name`]) without keeping it.
pub fn check_service(name: &str) -> Result<()> {
    service_name(name).map(drop)
}
