//! Per-episode precomputed Jacobians: a `.npy` of shape (n_episodes, d, q).

use std::path::Path;

use super::npy::{self, shape_text};
use crate::error::{Error, Result};
use crate::gradient::Jacobians;

/// Loads Jacobians Ĵ_i ∈ R^{d×q}, i = 1..n, from a numeric `.npy` of shape (n, d, q)
/// (episode, policy parameter, reward feature), e.g. the authors' `jacobians.npy`. Every value
/// must be finite.
pub fn load_jacobians(path: &Path) -> Result<Jacobians> {
    let (shape, data) = npy::read_f64(path)?;
    let [n, d, q] = shape[..] else {
        return Err(Error::input(
            path,
            "shape",
            format!(
                "shape {} (expected 3 dimensions: (n_episodes, n_params, n_features))",
                shape_text(&shape)
            ),
        ));
    };
    Jacobians::new(&path.display().to_string(), n, d, q, data)
}
