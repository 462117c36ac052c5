//! G(PO)MDP for the linear-Gaussian policy on a compact episode layout: the hot path of the
//! NS-Σ-GIRL interval cost, which needs the Jacobians of every interval under that interval's
//! own BC parameters.
//!
//! Same estimator as [`super::gpomdp()`] (eq. 10 with the optimal baseline, or without), with
//! the score written out: for u = i·da + j, ∇θ_u log π(a_t|s_t) = x_{t,i} r_{t,j},
//! r_t = (a_t − θᵀx_t)/σ². Episodes are stored once as contiguous x_t = [s_t; 1],
//! a_t and γ^t φ_t rows, so the two passes over the interval's steps (cumulative scores with
//! the baseline's sums; then the baseline correction) run on flat arrays.
//!
//! The baseline-free part is affine in θ: Σ_t G_ij(t) γ^tφ_v(t) = [PA_ijv − Σ_k θ_kj QX_ikv]/σ²
//! with PA and QX precomputed once per episode (Γ_v the reverse cumulative sum of γ^tφ_v), so
//! without the baseline an interval's Jacobians cost O(n·q·dx²·da) — no pass over the steps. With
//! the baseline one pass remains, O(n·L·d·q): b couples the interval's episodes through
//! Σ_i G_{i,t}², which depends on θ at every t (see docs/algorithms.md).

use serde::{Deserialize, Serialize};

use super::{Baseline, Jacobians};
use crate::base::linalg::dot;
use crate::data::{Actions, Episode};
use crate::error::{Error, Result};

/// An episode laid out for [`gpomdp_linear`]: every quantity as a contiguous time series
/// (column-major), so that the estimator's loops run over t and vectorise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearEpisode {
    len: usize,
    dx: usize,
    da: usize,
    q: usize,
    /// x_i(t), i = 0..dx (the last input is the constant 1): dx × len.
    x: Vec<f64>,
    /// a_j(t): da × len.
    a: Vec<f64>,
    /// γ^t φ_v(t): q × len.
    gphi: Vec<f64>,
    /// PA[i][j][v] = Σ_l x_i(l) a_j(l) Γ_v(l) with Γ_v(l) = Σ_{t≥l} γ^t φ_v(t): dx × da × q.
    pa: Vec<f64>,
    /// QX[i][k][v] = Σ_l x_i(l) x_k(l) Γ_v(l): dx × dx × q.
    qx: Vec<f64>,
}

impl LinearEpisode {
    /// The compact layout of an episode with continuous actions (`None` for discrete ones).
    pub fn new(e: &Episode, gamma: f64) -> Option<Self> {
        let da = match e.actions() {
            Actions::Continuous { dim, .. } => *dim,
            Actions::Discrete { .. } => return None,
        };
        let (len, ds, q) = (e.len(), e.state_dim(), e.n_features());
        let dx = ds + 1;
        let mut x = vec![1.0; dx * len];
        let mut a = vec![0.0; da * len];
        let mut gphi = vec![0.0; q * len];
        let mut disc = 1.0;
        for t in 0..len {
            for (i, s) in e.state(t).iter().enumerate() {
                x[i * len + t] = *s;
            }
            for (j, v) in e.continuous_action(t).iter().enumerate() {
                a[j * len + t] = *v;
            }
            for (v, f) in e.features(t).iter().enumerate() {
                gphi[v * len + t] = disc * f;
            }
            disc *= gamma;
        }
        // The baseline-free part of the estimator is affine in θ:
        // Σ_t G_ij(t) γ^tφ_v(t) = Σ_l x_i(l) r_j(l) Γ_v(l) = [PA_ijv − Σ_k θ_kj QX_ikv]/σ².
        let mut tail = vec![0.0; q * len];
        for v in 0..q {
            let mut acc = 0.0;
            for t in (0..len).rev() {
                acc += gphi[v * len + t];
                tail[v * len + t] = acc;
            }
        }
        let mut pa = vec![0.0; dx * da * q];
        let mut qx = vec![0.0; dx * dx * q];
        let mut w = vec![0.0; len];
        for i in 0..dx {
            for v in 0..q {
                for (o, (xi, g)) in w.iter_mut().zip(
                    x[i * len..(i + 1) * len]
                        .iter()
                        .zip(&tail[v * len..(v + 1) * len]),
                ) {
                    *o = xi * g;
                }
                for j in 0..da {
                    pa[(i * da + j) * q + v] = dot(&w, &a[j * len..(j + 1) * len]);
                }
                for k in 0..dx {
                    qx[(i * dx + k) * q + v] = dot(&w, &x[k * len..(k + 1) * len]);
                }
            }
        }
        Some(LinearEpisode {
            len,
            dx,
            da,
            q,
            x,
            a,
            gphi,
            pa,
            qx,
        })
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.len
    }

    /// Always false (an episode has steps).
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }
}

/// Per-episode G(PO)MDP Jacobians of the linear-Gaussian policy (θ: dx×da row-major, σ).
pub fn gpomdp_linear(
    eps: &[LinearEpisode],
    theta: &[f64],
    sigma: f64,
    baseline: Baseline,
) -> Result<Jacobians> {
    let first = eps
        .first()
        .ok_or_else(|| Error::Invalid("Jacobians of no episodes".into()))?;
    let (dx, da, q) = (first.dx, first.da, first.q);
    let d = dx * da;
    let n = eps.len();
    let lmax = eps.iter().map(|e| e.len).max().unwrap_or(0);
    let inv = 1.0 / (sigma * sigma);
    let with_b = baseline == Baseline::Optimal;
    let total: usize = eps.iter().map(|e| e.len).sum();
    // Cumulative scores G_u(t), per episode u-major (d × len), kept for the baseline pass.
    let mut cum = if with_b {
        vec![0.0; total * d]
    } else {
        Vec::new()
    };
    // Baseline sums: den_u(t) = Σ_i G², num_{u,v}(t) = Σ_i G² γ^tφ_v; u-major, length lmax.
    let mut num = if with_b {
        vec![0.0; d * q * lmax]
    } else {
        Vec::new()
    };
    let mut den = if with_b {
        vec![0.0; d * lmax]
    } else {
        Vec::new()
    };
    let mut out = vec![0.0; n * d * q];
    let mut r = vec![0.0; da * lmax];
    let mut off = 0;
    for (e, ji) in eps.iter().zip(out.chunks_exact_mut(d * q)) {
        let l = e.len;
        // First term from the per-episode precomputation (affine in θ).
        for i in 0..dx {
            for j in 0..da {
                let u = i * da + j;
                for v in 0..q {
                    let mut s = e.pa[u * q + v];
                    for k in 0..dx {
                        s -= theta[k * da + j] * e.qx[(i * dx + k) * q + v];
                    }
                    ji[u * q + v] = s * inv;
                }
            }
        }
        if !with_b {
            continue;
        }
        // Residuals r_j(t) = (a_j(t) − Σ_k θ_kj x_k(t)) / σ².
        for j in 0..da {
            let rj = &mut r[j * l..(j + 1) * l];
            for (o, a) in rj.iter_mut().zip(&e.a[j * l..(j + 1) * l]) {
                *o = a * inv;
            }
            for k in 0..dx {
                let c = theta[k * da + j] * inv;
                for (o, x) in rj.iter_mut().zip(&e.x[k * l..(k + 1) * l]) {
                    *o -= c * x;
                }
            }
        }
        let g_ep = &mut cum[off * d..(off + l) * d];
        for i in 0..dx {
            let xi = &e.x[i * l..(i + 1) * l];
            for j in 0..da {
                let u = i * da + j;
                let gu = &mut g_ep[u * l..(u + 1) * l];
                let mut acc = 0.0;
                for ((g, x), rr) in gu.iter_mut().zip(xi).zip(&r[j * l..(j + 1) * l]) {
                    acc += x * rr;
                    *g = acc;
                }
            }
        }
        // Baseline sums Σ_i G² and Σ_i G² γ^tφ_v.
        for u in 0..d {
            let gu = &g_ep[u * l..(u + 1) * l];
            let du = &mut den[u * lmax..u * lmax + l];
            for (o, g) in du.iter_mut().zip(gu) {
                *o += g * g;
            }
            for v in 0..q {
                let nuv = &mut num[(u * q + v) * lmax..(u * q + v) * lmax + l];
                for ((o, g), f) in nuv.iter_mut().zip(gu).zip(&e.gphi[v * l..(v + 1) * l]) {
                    *o += g * g * f;
                }
            }
        }
        off += l;
    }
    if with_b {
        // b_{u,v}(t) = num/den (0 where den = 0).
        for u in 0..d {
            let du = &den[u * lmax..(u + 1) * lmax];
            for v in 0..q {
                let nuv = &mut num[(u * q + v) * lmax..(u * q + v + 1) * lmax];
                for (o, dd) in nuv.iter_mut().zip(du) {
                    *o = if *dd > 0.0 { *o / dd } else { 0.0 };
                }
            }
        }
        let mut off = 0;
        for (e, ji) in eps.iter().zip(out.chunks_exact_mut(d * q)) {
            let l = e.len;
            let g_ep = &cum[off * d..(off + l) * d];
            for u in 0..d {
                let gu = &g_ep[u * l..(u + 1) * l];
                for v in 0..q {
                    ji[u * q + v] -= dot(gu, &num[(u * q + v) * lmax..(u * q + v) * lmax + l]);
                }
            }
            off += l;
        }
    }
    Jacobians::new("G(PO)MDP estimate", n, d, q, out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gradient::gpomdp;
    use crate::testkit::Lqg;

    #[test]
    fn fast_path_equals_the_generic_estimator() {
        for lqg in [Lqg::scalar(), Lqg::planar()] {
            let w: Vec<f64> = (0..lqg.n_features())
                .map(|_| 1.0 / lqg.n_features() as f64)
                .collect();
            let k = lqg.optimal_gain(&w).unwrap();
            let data = lqg.simulate(&k, 7, 3);
            let mut policy = lqg.policy(&k);
            // A bias and a σ ≠ 1 so that every term is exercised.
            let da = policy.action_dim;
            let ds = policy.state_dim;
            for j in 0..da {
                policy.theta[ds * da + j] = 0.1 * (j + 1) as f64;
            }
            policy.sigma = 0.7;
            let fast: Vec<LinearEpisode> = data
                .episodes
                .iter()
                .map(|e| LinearEpisode::new(e, data.gamma).unwrap())
                .collect();
            for b in [Baseline::Optimal, Baseline::None] {
                let a = gpomdp(&data.episodes, &policy, data.gamma, b).unwrap();
                let f = gpomdp_linear(&fast, &policy.theta, policy.sigma, b).unwrap();
                for (x, y) in a.as_slice().iter().zip(f.as_slice()) {
                    assert!(
                        (x - y).abs() <= 1e-12 * (1.0 + x.abs()),
                        "{b:?}: {x} vs {y}"
                    );
                }
            }
        }
    }
}
