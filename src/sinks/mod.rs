//! The sinks of the monitor that know the math: the seam where the transport's completed
//! episodes meet the watcher. [`ns_girl`] (`--sink ns-girl`, the default) holds the same
//! [`crate::watch::watcher::Watcher`] and confirmer as `regimewatch replay`, built from one
//! [`crate::watch::watcher::WatcherSettings`]; the transport knows only the
//! [`crate::transport::EpisodeSink`] trait it implements.

/// What one episode of a stream is called in the sinks' text.
const UNIT: &str = "ep";

mod confirm_worker;
pub mod ns_girl;
