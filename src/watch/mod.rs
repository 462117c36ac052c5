//! Watching a stream: the incremental engine with labels, current regime and events
//! ([`watcher`]), and the main job that plays a history through it (`replay`, feature
//! `como`). The monitor's sink (`crate::sinks::ns_girl`, feature `transport`) holds the same
//! [`watcher::Watcher`] over the registry's cost ([`crate::cost::registry`]) and the same
//! confirmer, built from one [`watcher::WatcherSettings`], so replay and monitor agree.

pub mod record;
#[cfg(feature = "como")]
pub mod replay;
pub mod watcher;
