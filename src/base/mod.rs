//! The base layer: small pieces every other module may use and which use nothing of the crate
//! but [`crate::error`] — the one seeded random source, dense kernels, the one parallel map,
//! settings chosen by name, the lossless float codec of snapshots, and order statistics.

pub mod choice;
pub mod linalg;
pub mod nonfinite;
pub mod parallel;
pub mod rng;
pub mod stats;
