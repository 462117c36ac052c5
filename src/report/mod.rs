//! Reports: human text and JSON renderings of results. Every command prints through here.

pub mod cluster;
pub mod fit;
pub mod segment;
