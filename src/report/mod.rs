//! Reports: human text and JSON renderings of results. Every command prints through here.

pub mod cluster;
#[cfg(feature = "figures")]
pub mod figures;
pub mod fit;
pub mod fleet;
#[cfg(feature = "como")]
pub mod replay;
pub mod segment;
pub mod watch;
pub mod weights;
