//! The G(PO)MDP estimator of the Jacobian of the feature expectations (paper eq. 10), one
//! estimate per episode:
//!
//! ```text
//! Ĵ_i[u,v] = Σ_t G_{i,t,u} (γ^t φ_v(s_{i,t}, a_{i,t}) − b_{u,v,t}),   G_{i,t} = Σ_{l≤t} ∇θ log π(a_{i,l}|s_{i,l})
//! b_{u,v,t} = Σ_i G_{i,t,u}² γ^t φ_{i,t,v} / Σ_i G_{i,t,u}²          (0 where the denominator is 0)
//! ```
//!
//! The cumulative score G_t includes step t (as the authors' `cumsum`). The baseline is the
//! variance-minimising one of G(PO)MDP extended to Jacobians; it is computed over the episodes
//! passed in (so it depends on the whole set), averaging at step t over the episodes that are
//! longer than t. `Baseline::None` gives the plain estimator, which is affine in θ for the
//! linear-Gaussian policy. The authors add 1e-7 to the baseline's denominator; we use the exact
//! ratio and define b = 0 where Σ G² = 0 (a parameter whose score is identically zero there).

use serde::{Deserialize, Serialize};

use super::Jacobians;
use crate::data::Episode;
use crate::error::{Error, Result};
use crate::policy::Policy;

/// Whether to use the variance-reducing baseline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Baseline {
    /// b_{u,v,t} as above (the paper's estimator).
    #[default]
    Optimal,
    /// No baseline.
    None,
}

crate::base::choice::choice!(Baseline, "baseline", [
    Optimal => "optimal": "b_{u,v,t} as above (the paper's estimator)",
    None => "none": "No baseline",
]);

/// Per-episode G(PO)MDP Jacobians of `policy` on `episodes` with discount `gamma`. An episode
/// the policy cannot score (another action kind or dimensions, [`Policy::check_episode`]) is an
/// [`Error::Invalid`] naming it, found before any work is done.
pub fn gpomdp<P: Policy + ?Sized>(
    episodes: &[Episode],
    policy: &P,
    gamma: f64,
    baseline: Baseline,
) -> Result<Jacobians> {
    let n = episodes.len();
    if n == 0 {
        return Err(Error::Invalid("Jacobians of no episodes".into()));
    }
    // Once per episode, before any step is scored: the policy's action kind and dimensions.
    for (i, e) in episodes.iter().enumerate() {
        policy.check_episode(e).map_err(|err| match err {
            Error::Invalid(why) => Error::Invalid(format!("episode {i}: {why}")),
            other => other,
        })?;
    }
    let d = policy.n_params();
    let q = episodes[0].n_features();
    let lmax = episodes.iter().map(Episode::len).max().unwrap_or(0);
    // Cumulative scores of every episode, [episode][t][u], and γ^t.
    let total: usize = episodes.iter().map(Episode::len).sum();
    let mut cum = vec![0.0; total * d];
    let mut offsets = Vec::with_capacity(n);
    let mut score = vec![0.0; d];
    let mut off = 0;
    for e in episodes {
        offsets.push(off);
        for t in 0..e.len() {
            policy.score(e, t, &mut score);
            let (prev, cur) = cum.split_at_mut((off + t) * d);
            let cur = &mut cur[..d];
            if t == 0 {
                cur.copy_from_slice(&score);
            } else {
                let p = &prev[(off + t - 1) * d..];
                for ((c, s), p) in cur.iter_mut().zip(&score).zip(p) {
                    *c = p + s;
                }
            }
        }
        off += e.len();
    }
    let mut disc = vec![1.0; lmax];
    for t in 1..lmax {
        disc[t] = disc[t - 1] * gamma;
    }
    // Baseline b[t][u][v].
    let mut b = Vec::new();
    if baseline == Baseline::Optimal {
        let mut num = vec![0.0; lmax * d * q];
        let mut den = vec![0.0; lmax * d];
        for (e, &off) in episodes.iter().zip(&offsets) {
            for t in 0..e.len() {
                let g = &cum[(off + t) * d..(off + t + 1) * d];
                let phi = e.features(t);
                let nrow = &mut num[t * d * q..(t + 1) * d * q];
                let drow = &mut den[t * d..(t + 1) * d];
                for u in 0..d {
                    let g2 = g[u] * g[u];
                    drow[u] += g2;
                    let w = g2 * disc[t];
                    for (nv, f) in nrow[u * q..(u + 1) * q].iter_mut().zip(phi) {
                        *nv += w * f;
                    }
                }
            }
        }
        for t in 0..lmax {
            for u in 0..d {
                let dd = den[t * d + u];
                for v in 0..q {
                    let k = (t * d + u) * q + v;
                    num[k] = if dd > 0.0 { num[k] / dd } else { 0.0 };
                }
            }
        }
        b = num;
    }
    let mut out = vec![0.0; n * d * q];
    let mut dphi = vec![0.0; q];
    for (i, (e, &off)) in episodes.iter().zip(&offsets).enumerate() {
        let ji = &mut out[i * d * q..(i + 1) * d * q];
        for t in 0..e.len() {
            let g = &cum[(off + t) * d..(off + t + 1) * d];
            for (dp, f) in dphi.iter_mut().zip(e.features(t)) {
                *dp = disc[t] * f;
            }
            if b.is_empty() {
                for u in 0..d {
                    let gu = g[u];
                    for (jv, dp) in ji[u * q..(u + 1) * q].iter_mut().zip(&dphi) {
                        *jv += gu * dp;
                    }
                }
            } else {
                let bt = &b[t * d * q..(t + 1) * d * q];
                for u in 0..d {
                    let gu = g[u];
                    let bu = &bt[u * q..(u + 1) * q];
                    for ((jv, dp), bv) in ji[u * q..(u + 1) * q].iter_mut().zip(&dphi).zip(bu) {
                        *jv += gu * (dp - bv);
                    }
                }
            }
        }
    }
    Jacobians::new("G(PO)MDP estimate", n, d, q, out)
}
