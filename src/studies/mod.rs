//! Studies built on the math: one history segmented under a registered cost with its intervals
//! and each regime's weights ([`segment`]), a folder of reservoirs segmented, clustered and
//! compared with their GRanD use ([`fleet`]), and the detection benchmark's scenarios with a
//! known truth (`detection`, feature `como`).

#[cfg(feature = "como")]
pub mod detection;
pub mod fleet;
pub mod segment;
