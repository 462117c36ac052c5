//! Helpers shared by the integration tests (`mod common;` in each test file that uses them).
//! Each test binary uses some of them, so the others are dead code there.
#![allow(dead_code)]

use std::sync::atomic::{AtomicUsize, Ordering};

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
