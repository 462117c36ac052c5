//! Helpers shared by the integration tests (`mod common;` in each test file that uses them).
//! Each test binary uses some of them, so the others are dead code there.
#![allow(dead_code)]

use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde_json::Value;

#[cfg(feature = "cli")]
pub mod bin;

static COUNTER: AtomicUsize = AtomicUsize::new(0);

/// A name no other test of any running test binary uses: `{prefix}/{what}/{pid}-{n}` (iceoryx2
/// service names, scratch folders).
pub fn unique(prefix: &str, what: &str) -> String {
    format!(
        "{prefix}/{what}/{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// The L1 distance Σ|a_k − b_k| (weights against their truth).
pub fn l1(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

/// A scratch directory under the system's temporary directory, named by [`unique`], removed
/// on drop.
pub struct Scratch(pub PathBuf);

impl Scratch {
    pub fn new(prefix: &str, what: &str) -> Self {
        let p = std::env::temp_dir().join(unique(prefix, what).replace('/', "_"));
        std::fs::create_dir_all(&p).unwrap();
        Scratch(p)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// A process's output as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// The monitor's `summary` record of `stream` among its JSON lines.
pub fn summary<'a>(records: &'a [Value], stream: &str) -> &'a Value {
    records
        .iter()
        .find(|v| v["event"] == "summary" && v["stream"] == stream)
        .unwrap_or_else(|| panic!("no summary of {stream} in {records:#?}"))
}
