//! How a monitor runs, and the checks made before anything starts.

use std::path::PathBuf;

use crate::error::{Error, Result};

/// How a monitor runs.
#[derive(Clone, Debug, Default)]
pub struct MonitorSettings {
    /// The streams (iceoryx2 service names).
    pub services: Vec<String>,
    /// Where snapshots go; `None` keeps no state.
    pub state_dir: Option<PathBuf>,
    /// Stop once every stream has sent its end-of-stream marker (and all is decided).
    pub until_end: bool,
    /// Republish records on `NAME/events`.
    pub publish_events: bool,
    /// Record latencies (for `bench latency`).
    pub measure: bool,
    /// Busy-poll: ingest never sleeps between polls, it only yields the core to other
    /// runnable threads (no sleep delays a sample after a pause; most of a core even when idle).
    pub spin: bool,
    /// Pin the ingest thread (the one that calls [`super::run`]) to this CPU, e.g. a core kept
    /// free for it (isolcpus); the solver thread is not pinned.
    pub ingest_cpu: Option<usize>,
}

impl MonitorSettings {
    /// At least one service, none twice; creates the state dir.
    pub(super) fn validate(&self) -> Result<()> {
        if self.services.is_empty() {
            return Err(Error::setting("services", "[]", "at least one service"));
        }
        for (i, s) in self.services.iter().enumerate() {
            if self.services[..i].contains(s) {
                return Err(Error::setting("services", s, "each service once"));
            }
        }
        if let Some(dir) = &self.state_dir {
            std::fs::create_dir_all(dir).map_err(|e| {
                Error::io(format!("cannot create the state dir {}", dir.display()), e)
            })?;
        }
        Ok(())
    }
}
