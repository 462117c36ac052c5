//! Ctrl-C and SIGTERM: a shared flag set by the signal and polled by the loops of `feed` and
//! `monitor`, so both end at a well-defined point with a final summary. signal-hook owns the
//! handlers; iceoryx2's are disabled ([`crate::transport::node::create_node`]).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use crate::error::{Error, Result};

/// A shutdown request, shared between threads.
#[derive(Clone, Debug, Default)]
pub struct Shutdown(Arc<AtomicBool>);

impl Shutdown {
    /// A flag no signal sets (for tests and library use).
    pub fn new() -> Self {
        Self::default()
    }

    /// A flag set by SIGINT or SIGTERM.
    pub fn on_signals() -> Result<Self> {
        let s = Self::new();
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            signal_hook::flag::register(sig, Arc::clone(&s.0))
                .map_err(|e| Error::io("cannot install the SIGINT/SIGTERM handler", e))?;
        }
        Ok(s)
    }

    /// Asks everything holding this flag to stop.
    pub fn request(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// Waits (polling every 50 ms) until a stop is requested.
    pub fn wait(&self) {
        while !self.requested() {
            std::thread::sleep(std::time::Duration::from_millis(50));
        }
    }

    /// True once a stop was requested.
    pub fn requested(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}
