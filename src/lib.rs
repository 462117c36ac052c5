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
//! | policy | [`policy`] | behavioural cloning and score functions ∇θ log π |
//! | gradient | [`gradient`] | per-episode G(PO)MDP Jacobians ∇θψ |
//! | solver | [`girl`] | Σ-GIRL / GIRL: the reward weights ω on the simplex |
//! | pipeline | [`fit`] | one IRL pipeline: BC → Jacobians → filter → Σ-GIRL, one settings type |
//! | costs | [`cost`] | interval costs `cost(u, v)` over episodes |
//! | search | [`search`] | batch, penalized and incremental change-point search |
//! | clustering | [`cluster`] | MI-Σ-GIRL: experts grouped by intention |
//! | simulator | [`como`] | the Lake Como pipeline and simulator |
//! | transport | [`transport`] | iceoryx2 zero-copy streaming of steps and episodes |
//! | uncertainty | [`uncertainty`] | bootstrap confidence intervals of ω |
//! | watcher | [`watcher`] | the incremental engine, current regime and events of a stream |
//! | replay | [`replay`] | a Lake Como history streamed year by year (the main job) |
//! | monitor | [`engine_sink`] | the watcher as the monitor's episode sink |
//! | reports | [`report`] | text, JSON and SVG renderings of results |
//! | CLI | [`cli`] | argument parsing and wiring only |

pub mod cli;
pub mod cluster;
pub mod como;
pub mod cost;
pub mod data;
pub mod engine_sink;
pub mod error;
pub mod fit;
pub mod girl;
pub mod gradient;
pub mod linalg;
pub mod lqg;
pub mod parallel;
pub mod policy;
pub mod replay;
pub mod report;
pub mod rng;
pub mod search;
pub mod transport;
pub mod uncertainty;
pub mod watcher;

pub use error::{Error, Result};
