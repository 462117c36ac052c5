//! The check of θ* on fresh years by the IRL pipeline's own estimator: the G(PO)MDP gradient
//! (with baseline, on the decisions) and its standard error.

use serde::{Deserialize, Serialize};

use super::years::TrainingYears;
use super::Q;
use crate::como::operator::{Operator, STATE_DIM};
use crate::como::world::World;
use crate::error::Result;
use crate::gradient::{gpomdp, Baseline};
use crate::policy::LinearGaussian;

/// The G(PO)MDP estimate of ∇θJ = Ĵ(θ)ω (decisions as actions, with baseline) on `years`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpomdpCheck {
    /// g = Ĵ(θ)ω.
    pub gradient: Vec<f64>,
    /// ‖g‖.
    pub norm: f64,
    /// SE = √(Σ_u Var_i(Ĵ_i ω)_u / n).
    pub standard_error: f64,
    /// ‖g‖ / SE: ≲ 1 means statistically zero.
    pub ratio: f64,
    /// Number of episodes.
    pub n_episodes: usize,
}

/// G(PO)MDP gradient of `op` for weights `w` on `years`, with its standard error.
pub fn gpomdp_gradient(
    world: &World,
    op: &Operator,
    w: &[f64; Q],
    years: &TrainingYears,
    gamma: f64,
) -> Result<GpomdpCheck> {
    let episodes = years.episodes(world, op)?;
    let policy = LinearGaussian::new(STATE_DIM, 1, op.theta.to_vec(), op.sigma)?;
    let jac = gpomdp(&episodes, &policy, gamma, Baseline::Optimal)?;
    let (n, d, q) = (jac.n_episodes(), jac.n_params(), jac.n_features());
    let per: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let j = jac.episode(i);
            (0..d)
                .map(|u| (0..q).map(|v| j[u * q + v] * w[v]).sum())
                .collect()
        })
        .collect();
    let mut g = vec![0.0; d];
    for p in &per {
        for u in 0..d {
            g[u] += p[u] / n as f64;
        }
    }
    let mut var = 0.0;
    for p in &per {
        for u in 0..d {
            var += (p[u] - g[u]).powi(2);
        }
    }
    let var = if n > 1 {
        var / (n - 1) as f64
    } else {
        f64::INFINITY
    };
    let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    let standard_error = (var / n as f64).sqrt();
    Ok(GpomdpCheck {
        gradient: g,
        norm,
        standard_error,
        ratio: norm / standard_error,
        n_episodes: n,
    })
}
