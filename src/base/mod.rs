//! The base layer: small pieces every other module may use and which use nothing of the crate
//! but [`crate::error`] — the one seeded random source, dense kernels, the one parallel map,
//! settings chosen by name, the lossless float codec of snapshots, and order statistics.

/// The version of the records' JSON schema (docs/formats.md, "Records"): every JSON line of
/// the monitor and every record of a replay's dashboard feed carries it as `schema`. Raised when
/// a field changes meaning or is removed; adding a field does not raise it.
pub const RECORD_SCHEMA: u32 = 1;

pub mod choice;
pub mod linalg;
pub mod nonfinite;
pub mod parallel;
pub mod rng;
pub mod stats;
