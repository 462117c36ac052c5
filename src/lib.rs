//! # regimewatch
//!
//! Truly batch, model-free inverse reinforcement learning with the Σ-GIRL family
//! (Ramponi et al. 2020; Likmeta et al. 2021), and a streaming monitor that notices when a
//! human operator's intention changes.
//!
//! The modules mirror the math, from data to decisions:
//!
//! | layer | module | what it is |
//! |---|---|---|
//! | data | [`data`] | episodes, datasets and their loaders |
//! | reservoirs | [`resops`] | ResOpsUS daily files → one episode per water year, with repairs and quality warnings |
//! | policy | [`policy`] | behavioural cloning and score functions ∇θ log π |
//! | gradient | [`gradient`] | per-episode G(PO)MDP Jacobians ∇θψ |
//! | solver | [`girl`] | Σ-GIRL / GIRL: the reward weights ω on the simplex |
//! | pipeline | [`fit`] | one IRL pipeline: BC → Jacobians → filter → Σ-GIRL, one settings type |
//! | uncertainty | [`uncertainty`] | bootstrap confidence intervals of ω |
//! | costs | [`cost`] | interval costs `cost(u, v)` over episodes |
//! | search | [`search`] | batch, penalized and incremental change-point search |
//! | segmentation | [`segment`] | one history segmented: calibrated search, change-point intervals, each regime's weights |
//! | watcher | [`watcher`] | the incremental engine, current regime and events of a stream |
//! | clustering | [`cluster`] | MI-Σ-GIRL: experts grouped by intention |
//! | simulator | `como` | the Lake Como pipeline and simulator (feature `como`) |
//! | transport | `transport` | iceoryx2 zero-copy streaming of steps and episodes (feature `transport`) |
//! | replay | `replay` | a Lake Como history streamed year by year, the main job (feature `como`) |
//! | monitor | `engine_sink` | the watcher as the monitor's episode sink (feature `transport`) |
//! | reports | [`report`] | text and JSON renderings of results; SVG with feature `figures` |
//! | tests | `testkit` | ground truths and reference-data helpers for tests (feature `testkit`) |
//!
//! ## Features
//!
//! The default feature `cli` builds the `regimewatch` binary and turns on `transport`, `como`
//! and `figures`. A library user who wants the math alone depends on
//! `regimewatch = { version = "0.1", default-features = false }`: no clap, anyhow, indicatif,
//! iceoryx2, signal-hook or plotters, and no embedded fixture. `testkit` is for tests. The
//! command line itself is not part of the library. See `docs/architecture.md`, "Packaging",
//! and the runnable programs in `examples/`.

pub mod base;
pub mod cluster;
#[cfg(feature = "como")]
pub mod como;
pub mod cost;
#[cfg(feature = "dashboard")]
pub mod dashboard;
pub mod data;
pub mod error;
pub mod fit;
pub mod girl;
pub mod gradient;
pub mod policy;
pub mod report;
pub mod resops;
pub mod search;
pub mod simulators;
#[cfg(feature = "transport")]
pub mod sinks;
pub mod studies;
#[cfg(feature = "testkit")]
pub mod testkit;
#[cfg(feature = "transport")]
pub mod transport;
pub mod watch;

pub use base::choice::Choice;
pub use error::{Error, Result};

// Former paths, kept for one release (examples and callers outside the crate use them).
pub use base::{choice, linalg, parallel, rng};
#[cfg(feature = "transport")]
pub use sinks::ns_girl as engine_sink;
#[cfg(feature = "como")]
pub use studies::detection;
pub use studies::segment;
#[cfg(feature = "como")]
pub use watch::replay;
pub use watch::watcher;

/// Bootstrap intervals of ω, former path (kept for one release): [`fit::uncertainty`] (refitting
/// the pipeline), [`fit::intervals`] (settings and intervals) and [`cost::bootstrap`]
/// (resampling an interval cost).
pub mod uncertainty {
    pub use crate::base::stats::quantile;
    pub use crate::cost::bootstrap::bootstrap_cost_regimes;
    pub use crate::fit::intervals::{BootstrapSettings, WeightIntervals};
    pub use crate::fit::uncertainty::*;
}
