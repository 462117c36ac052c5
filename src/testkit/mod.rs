//! Test support (feature `testkit`): ground truths and helpers for the crate's tests,
//! examples and benches, kept out of the normal API.
//!
//! | module | what it is |
//! |---|---|
//! | [`lqg`] | the LQG problems of [`crate::simulators::lqg`] (re-exported: tests reach them here) |
//! | `recover` | recoverability of a Lake Como regime's ω from its simulated years (with `como`) |
//! | [`reference`](mod@reference) | where the authors' reference data sets are, and visible skip notices |
//!
//! The crate's own tests get this module through a dev-dependency on the crate itself with
//! `features = ["testkit"]`; a plain `cargo build` does not compile it.

pub use crate::simulators::lqg;
#[cfg(feature = "como")]
pub mod recover;
pub mod reference;

pub use lqg::Lqg;
pub use reference::{reference_dir, reference_or_skip, skip_notice};

/// [`crate::transport::feed`], aborting the process (as a crash would) once `after_steps`
/// steps are published: the hook of the crash-and-restart tests (`feed --crash-after-steps`
/// in a `testkit` build of the binary).
#[cfg(feature = "transport")]
pub fn feed_then_abort(
    dataset: &crate::data::Dataset,
    settings: &crate::transport::FeedSettings,
    shutdown: &crate::transport::Shutdown,
    after_steps: u64,
) -> crate::Result<crate::transport::FeedOutcome> {
    crate::transport::feeder::feed_until_abort(dataset, settings, shutdown, Some(after_steps))
}
