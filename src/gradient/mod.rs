//! Gradient layer: per-episode policy-gradient Jacobians ∇θψ.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Per-episode Jacobian estimates Ĵ_i ∈ R^{d×q}, i = 1..n, stored `[i][u][v]` (episode,
/// parameter, feature) row-major: the layout of the authors' `.npy` files of shape (n, d, q).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Jacobians {
    n: usize,
    d: usize,
    q: usize,
    data: Vec<f64>,
    /// Original index of each kept parameter row (after filtering), length d.
    params: Vec<usize>,
}

impl Jacobians {
    /// Wraps `data` of shape (n, d, q). `what` names the source in errors.
    pub fn new(what: &str, n: usize, d: usize, q: usize, data: Vec<f64>) -> Result<Self> {
        if n == 0 || d == 0 || q == 0 {
            return Err(Error::input(
                what,
                "",
                format!("Jacobians of shape ({n}, {d}, {q}): every dimension must be ≥ 1"),
            ));
        }
        if data.len() != n * d * q {
            return Err(Error::input(
                what,
                "",
                format!("{} values for shape ({n}, {d}, {q})", data.len()),
            ));
        }
        if let Some(k) = data.iter().position(|x| !x.is_finite()) {
            return Err(Error::input(
                what,
                format!(
                    "episode {}, parameter {}, feature {}",
                    k / (d * q),
                    (k / q) % d,
                    k % q
                ),
                format!("value {} is not finite", data[k]),
            ));
        }
        Ok(Jacobians {
            n,
            d,
            q,
            data,
            params: (0..d).collect(),
        })
    }

    /// Number of episodes n.
    pub fn n_episodes(&self) -> usize {
        self.n
    }

    /// Number of policy parameters d (after filtering).
    pub fn n_params(&self) -> usize {
        self.d
    }

    /// Number of reward features q.
    pub fn n_features(&self) -> usize {
        self.q
    }

    /// Episode `i`'s Jacobian, d×q row-major (`[u * q + v]`).
    pub fn episode(&self, i: usize) -> &[f64] {
        let s = self.d * self.q;
        &self.data[i * s..(i + 1) * s]
    }

    /// All values, `[i][u][v]`.
    pub fn as_slice(&self) -> &[f64] {
        &self.data
    }

    /// Original indices of the kept parameters.
    pub fn param_indices(&self) -> &[usize] {
        &self.params
    }
}
