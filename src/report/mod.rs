//! (under construction)

pub mod cluster;
