//! Reports: human text and JSON renderings of results. Every command prints through here.

pub mod cluster;
pub mod figures;
pub mod fit;
pub mod replay;
pub mod segment;
pub mod watch;
pub mod weights;
