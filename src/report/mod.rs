//! Reports: human text and JSON renderings of results. Every command prints through here.

pub mod fit;
pub mod segment;
