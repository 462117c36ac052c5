//! The operator's dashboard: a read-only web page over the monitor (or a replay).
//!
//! The page renders what the watcher said — the records the monitor prints and republishes
//! (the status after every episode, confirmed alarms with their evidence, gaps, the final
//! summary) — and never computes anything itself. Records reach the [`Hub`] through a
//! [`HubSender`] that never waits, so a slow browser cannot stall ingest or the engine; the
//! [`server`] serves the pages, a JSON API and a server-sent-events feed (docs/dashboard.md).
//!
//! | file | job |
//! |---|---|
//! | `hub.rs` | [`Hub`]: the streams' state built from records, and the feed of changes |
//! | `records.rs` | a replay's records, in the monitor's shape |
//! | `server.rs` | [`serve`]: routes, token, rate limit, bounded event feeds |
//! | `assets/` | the page (HTML, CSS, JS; embedded, no outside URL) |

pub mod hub;
pub mod records;
pub mod server;

pub use hub::{Hub, HubSender, StreamView};
pub use server::{serve, Server, ServerSettings};
