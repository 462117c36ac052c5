//! The Lake Como pipeline and simulator (paper section 7, issue 4).
//!
//! | module | what it is |
//! |---|---|
//! | [`table`] | the daily table (year, month, day, level, release, inflow, demand), its CSV form, the 29 February merge |
//! | [`features`] | reward features (deficit, flood, drought; eqs. 16–18) and the state (eq. 19) |
//! | [`pipeline`] | daily table → [`crate::data::Dataset`], one episode per year |
//! | [`hydrology`] | storage ↔ level, the release function, the mass balance (eq. 15) |
//! | [`inflow`] | the stochastic cyclostationary inflow |
//! | [`demand`] | the fixed annual demand curve |
//! | [`operator`] | the simulated operator: a linear-Gaussian policy on the scaled state |
//! | [`world`] | lake, inflow, demand and operator day by day |
//! | [`optimise`] | θ*(ω): quasi-Newton ascent on common random numbers, finite-difference Jacobians |
//! | [`schedule`] | regime schedules (JSON, `--regime`) |
//! | [`simulate`] | `simulate como`: θ* per regime, the history, `truth.json` |
//! | [`fixture`] | the shipped 1946–2010 history, embedded (`FIXTURE_DAILY_CSV`, [`fixture_table`]) |

pub mod demand;
pub mod features;
pub mod fixture;
pub mod hydrology;
pub mod inflow;
pub mod operator;
pub mod optimise;
pub mod pipeline;
pub mod schedule;
pub mod simulate;
pub mod table;
pub mod world;

pub use fixture::fixture_table;
pub use pipeline::{build_dataset, ComoDataset, FeatureScaling, MinMaxScaler, PipelineSettings};
pub use table::{CsvPrecision, DailyRecord, DailyTable};
