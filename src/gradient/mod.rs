//! Gradient layer: per-episode policy-gradient Jacobians ∇θψ.
//!
//! [`gpomdp()`] estimates them from episodes and a policy; [`Jacobians`] also comes from
//! precomputed files (the authors' `.npy` of shape (n, d, q), [`crate::data::jacobians::load_jacobians`]).

pub mod gpomdp;
pub mod linear;

pub use gpomdp::{gpomdp, Baseline};
pub use linear::{gpomdp_linear, LinearEpisode};

/// The Jacobians type lives with the data it is read as ([`crate::data::jacobians`]); this path
/// is the one the gradient code and its callers use.
pub use crate::data::jacobians::Jacobians;
