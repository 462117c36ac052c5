//! Per-episode Jacobians Ĵ_i (the type the gradient layer estimates and the solver reads), and
//! precomputed ones loaded from a `.npy` of shape (n_episodes, d, q).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::npy::{self, shape_text};
use crate::error::{Error, Result};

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

    /// The Jacobians of the episodes `rows` (in that order, repeats allowed: a bootstrap
    /// draw), with the same parameters.
    pub fn select_episodes(&self, rows: &[usize]) -> Result<Jacobians> {
        if rows.is_empty() {
            return Err(Error::Invalid("a selection of no episodes".into()));
        }
        if let Some(&i) = rows.iter().find(|&&i| i >= self.n) {
            return Err(Error::Invalid(format!(
                "episode {i} selected from Jacobians of {} episodes",
                self.n
            )));
        }
        let mut data = Vec::with_capacity(rows.len() * self.d * self.q);
        for &i in rows {
            data.extend_from_slice(self.episode(i));
        }
        Ok(Jacobians {
            n: rows.len(),
            d: self.d,
            q: self.q,
            data,
            params: self.params.clone(),
        })
    }

    /// Original indices of the kept parameters.
    pub fn param_indices(&self) -> &[usize] {
        &self.params
    }

    /// The authors' parameter filter: drops parameter u when, for every feature v, both
    /// |mean_i Ĵ_i\[u,v\]| ≤ `tol` and std_i Ĵ_i\[u,v\] ≤ `tol` (population std, ddof 0) over the
    /// episodes i. Returns the kept Jacobians (their [`param_indices`](Self::param_indices) are
    /// the original indices) and the original indices of the dropped parameters. An error when
    /// every parameter would be dropped (the demonstrations carry no gradient information).
    pub fn filter_zero_params(&self, tol: f64) -> Result<(Jacobians, Vec<usize>)> {
        let (n, d, q) = (self.n, self.d, self.q);
        let mut keep = vec![false; d];
        let mut sum = vec![0.0; d * q];
        let mut sq = vec![0.0; d * q];
        for i in 0..n {
            for (k, &x) in self.episode(i).iter().enumerate() {
                sum[k] += x;
            }
        }
        let nf = n as f64;
        let mean: Vec<f64> = sum.iter().map(|s| s / nf).collect();
        for i in 0..n {
            for (k, &x) in self.episode(i).iter().enumerate() {
                sq[k] += (x - mean[k]) * (x - mean[k]);
            }
        }
        for (k, (&m, &s)) in mean.iter().zip(&sq).enumerate() {
            if m.abs() > tol || (s / nf).sqrt() > tol {
                keep[k / q] = true;
            }
        }
        let kept: Vec<usize> = (0..d).filter(|&u| keep[u]).collect();
        let dropped: Vec<usize> = (0..d)
            .filter(|&u| !keep[u])
            .map(|u| self.params[u])
            .collect();
        if kept.is_empty() {
            return Err(Error::Degenerate(format!(
                "every one of the {d} policy parameters has Jacobian mean and std within {tol:e} of zero for every feature: the demonstrations carry no gradient information"
            )));
        }
        let mut data = Vec::with_capacity(n * kept.len() * q);
        for i in 0..n {
            let e = self.episode(i);
            for &u in &kept {
                data.extend_from_slice(&e[u * q..(u + 1) * q]);
            }
        }
        let params = kept.iter().map(|&u| self.params[u]).collect();
        Ok((
            Jacobians {
                n,
                d: kept.len(),
                q,
                data,
                params,
            },
            dropped,
        ))
    }
}
