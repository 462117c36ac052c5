//! Covariance of the per-episode Jacobian estimates, as a structured matrix.
//!
//! With x_i = vec(Ĵ_i) ∈ R^p (p = dq, column stacking: entry (u, v) at index v·d + u), the
//! sample covariance is S = (1/(n−1)) Σ_i x̃_i x̃_iᵀ with x̃_i = x_i − x̄. Every estimate Σ̂ we
//! offer has the form
//!
//! ```text
//! Σ̂ = c·I_p + w·Σ_i x̃_i x̃_iᵀ + diag(D)
//! ```
//!
//! so it is never formed: the Σ-GIRL objective only needs (ω⊗I_d)ᵀ Σ̂ (ω⊗I_d), which this
//! structure turns into sums over episodes (see [`super::objective`]).
//!
//! | kind | c | w | D |
//! |---|---|---|---|
//! | `ledoit-wolf-diag` (default) | 0 | (1−λ)/(n−1) | λ·diag(S) |
//! | `ledoit-wolf` | s·m | (1−s)/(n−1) | 0 |
//! | `authors` | s'·m | (1−s')/(n−1) | 0 |
//! | `sample` | 0 | 1/(n−1) | 0 |
//! | `diag` | 0 | 0 | diag(S) |
//! | `identity` | 1 | 0 | 0 |
//!
//! Ledoit–Wolf (textbook, centred): m = tr(S)/p, δ² = ‖S − mI‖²_F/p,
//! β̄² = (1/n²) Σ_i ‖x̃_i x̃_iᵀ − S‖²_F/p, β² = min(β̄², δ²), s = β²/δ².
//! `authors` is the same formula with the raw x_i in β̄² (the authors' `estimate_cov`).
//!
//! `ledoit-wolf-diag` shrinks towards the diagonal of S instead: the textbook Ledoit–Wolf
//! estimate above computed on the standardised coordinates z_ij = x̃_ij/σ_j (σ_j² = S_jj; a
//! coordinate with σ_j = 0 is 0), whose covariance is the correlation matrix R, then mapped
//! back: Σ̂ = λ·m_z·diag(S) + (1−λ)·S, with λ = min(β̄_z², δ_z²)/δ_z² and m_z = tr(R)/p (1
//! when every coordinate varies). This is Schäfer & Strimmer's (2005) target D with
//! Ledoit–Wolf's intensity. λ depends on the z_i only, so
//! rescaling a reward feature (a Jacobian column) or a policy parameter (a row) by any factor
//! rescales Σ̂ by the same diagonal congruence and maps the Σ-GIRL estimate accordingly
//! (ω_v ∝ ω_v/a when feature v is multiplied by a). Under `ledoit-wolf` the target m·I
//! has one m set by the largest columns, so a feature of small scale is shrunk to nothing at
//! its vertex (docs/algorithms.md, "Covariance").
//! All traces and norms are computed from the n×n Gram matrices of the x_i, never from p×p
//! matrices.

use serde::{Deserialize, Serialize};

use crate::base::linalg::dot;
use crate::error::{Error, Result};
use crate::gradient::Jacobians;

/// Which covariance estimate Σ̂ of the per-episode Jacobians to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CovarianceKind {
    /// Shrinkage of the sample covariance towards its own diagonal (Schäfer–Strimmer target
    /// D: Ledoit–Wolf on standardised coordinates), invariant to the scale of every feature and
    /// parameter.
    #[default]
    LedoitWolfDiag,
    /// Ledoit–Wolf shrinkage of the sample covariance towards m·I (centred, textbook).
    LedoitWolf,
    /// Ledoit–Wolf as the authors' code computes it (raw, uncentred x_i in β̄²).
    Authors,
    /// The sample covariance S (ddof 1); singular when n − 1 < d.
    Sample,
    /// The diagonal of S.
    Diag,
    /// The identity (Σ-GIRL then weighs every Jacobian entry alike).
    Identity,
}

crate::base::choice::choice!(CovarianceKind, "covariance", [
    LedoitWolfDiag => "ledoit-wolf-diag": "Shrinkage towards the sample covariance's own diagonal (Ledoit–Wolf on standardised coordinates): invariant to feature and parameter scale",
    LedoitWolf => "ledoit-wolf": "Ledoit–Wolf shrinkage of the sample covariance towards m·I (centred, textbook)",
    Authors => "authors": "Ledoit–Wolf as the authors' code computes it (raw, uncentred x_i in β̄²)",
    Sample => "sample": "The sample covariance S (ddof 1); singular when n − 1 < d",
    Diag => "diag": "The diagonal of S",
    Identity => "identity": "The identity (Σ-GIRL then weighs every Jacobian entry alike)",
]);

impl CovarianceKind {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        crate::base::choice::Choice::name(self)
    }
}

/// Σ̂ = c·I + w·Σ_i x̃_i x̃_iᵀ + diag(D), with what was estimated on the way.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Covariance {
    /// The estimate's kind.
    pub kind: CovarianceKind,
    /// Coefficient of the identity.
    pub c: f64,
    /// Coefficient of the sum of centred outer products.
    pub w: f64,
    /// Diagonal part, length p in vec order (index v·d + u), or empty.
    pub diag: Vec<f64>,
    /// Shrinkage intensity: s = β²/δ² (Ledoit–Wolf), λ (`ledoit-wolf-diag`), 0 for other kinds.
    pub shrinkage: f64,
    /// m = tr(S)/p.
    pub mean_variance: f64,
}

/// The centred per-episode Jacobians Y_i = Ĵ_i − Ĵ̄ and the raw mean Ĵ̄, d×q row-major.
pub struct Centred {
    pub mean: Vec<f64>,
    pub centred: Vec<f64>,
}

/// Mean and centred copies of per-episode Jacobians.
pub fn centre(jac: &Jacobians) -> Centred {
    let (n, s) = (jac.n_episodes(), jac.n_params() * jac.n_features());
    let mut mean = vec![0.0; s];
    for i in 0..n {
        for (m, x) in mean.iter_mut().zip(jac.episode(i)) {
            *m += x;
        }
    }
    mean.iter_mut().for_each(|m| *m /= n as f64);
    let mut centred = jac.as_slice().to_vec();
    for row in centred.chunks_exact_mut(s) {
        for (x, m) in row.iter_mut().zip(&mean) {
            *x -= m;
        }
    }
    Centred { mean, centred }
}

/// Second moments of the centred rows y_i (n rows of length p) without the p×p matrix when
/// n ≤ p, and without the n×n Gram matrix when n > p.
struct Moments {
    /// tr(Σ y yᵀ) = Σ ‖y_i‖².
    trace: f64,
    /// ‖Σ y yᵀ‖²_F.
    scatter_norm2: f64,
    /// Σ y yᵀ (p×p) when n > p, else empty.
    scatter: Vec<f64>,
    n: usize,
    p: usize,
}

impl Moments {
    fn new(y: &[f64], n: usize, p: usize) -> Self {
        let row = |i: usize| &y[i * p..(i + 1) * p];
        let trace = (0..n).map(|i| dot(row(i), row(i))).sum();
        if n <= p {
            let mut norm2 = 0.0;
            for i in 0..n {
                for j in 0..=i {
                    let v = dot(row(i), row(j));
                    norm2 += if i == j { v * v } else { 2.0 * v * v };
                }
            }
            Moments {
                trace,
                scatter_norm2: norm2,
                scatter: Vec::new(),
                n,
                p,
            }
        } else {
            let scatter = scatter(y, n, p);
            let norm2 = scatter.iter().map(|x| x * x).sum();
            Moments {
                trace,
                scatter_norm2: norm2,
                scatter,
                n,
                p,
            }
        }
    }

    /// xᵀ(Σ y yᵀ)x = Σ_j (xᵀy_j)².
    fn quad(&self, y: &[f64], x: &[f64]) -> f64 {
        let p = self.p;
        if self.scatter.is_empty() {
            (0..self.n)
                .map(|j| dot(x, &y[j * p..(j + 1) * p]).powi(2))
                .sum()
        } else {
            (0..p)
                .map(|r| x[r] * dot(&self.scatter[r * p..(r + 1) * p], x))
                .sum()
        }
    }
}

/// Σ_i y_i y_iᵀ (p×p, full) of n rows.
fn scatter(y: &[f64], n: usize, p: usize) -> Vec<f64> {
    let mut s = vec![0.0; p * p];
    for i in 0..n {
        let x = &y[i * p..(i + 1) * p];
        for r in 0..p {
            let xr = x[r];
            for (o, xs) in s[r * p..(r + 1) * p].iter_mut().zip(x) {
                *o += xr * xs;
            }
        }
    }
    s
}

/// Estimates Σ̂ of the kind asked for. `what` names the data in errors.
///
/// Degenerate cases, handled deliberately:
/// - n = 1: only `identity` is defined (one episode has no spread); the others are an error.
/// - all episodes' Jacobians identical (S = 0): only `identity` is defined.
/// - `sample` with n − 1 < d: S(ω) is singular for every ω; an error that says so.
pub fn estimate(
    jac: &Jacobians,
    centred: &Centred,
    kind: CovarianceKind,
    what: &str,
) -> Result<Covariance> {
    let (n, d, q) = (jac.n_episodes(), jac.n_params(), jac.n_features());
    let p = d * q;
    if kind == CovarianceKind::Identity {
        return Ok(Covariance {
            kind,
            c: 1.0,
            w: 0.0,
            diag: Vec::new(),
            shrinkage: 0.0,
            mean_variance: 0.0,
        });
    }
    if n < 2 {
        return Err(Error::Degenerate(format!(
            "{what}: one episode has no covariance; the {} estimate needs at least 2 episodes \
             (use the identity covariance, or more episodes)",
            kind.name()
        )));
    }
    let y = &centred.centred;
    let row = |i: usize| &y[i * p..(i + 1) * p];
    let nm1 = (n - 1) as f64;
    // Traces and norms through the cheaper of the n×n Gram matrix (n ≤ p) and the p×p
    // scatter matrix (n > p).
    let moments = Moments::new(y, n, p);
    let tr_s = moments.trace / nm1;
    let m = tr_s / p as f64;
    if !(m > 0.0) {
        return Err(Error::Degenerate(format!(
            "{what}: the {n} episodes' Jacobians are identical, so their covariance is zero \
             (use the identity covariance)"
        )));
    }
    match kind {
        CovarianceKind::Sample => {
            if n - 1 < d {
                return Err(Error::Degenerate(format!(
                    "{what}: the sample covariance of {n} episodes has rank ≤ {} < d = {d}, so \
                     (ω⊗I)ᵀS(ω⊗I) is singular for every ω (use the ledoit-wolf covariance)",
                    n - 1
                )));
            }
            Ok(Covariance {
                kind,
                c: 0.0,
                w: 1.0 / nm1,
                diag: Vec::new(),
                shrinkage: 0.0,
                mean_variance: m,
            })
        }
        CovarianceKind::Diag => {
            let mut diag = vec![0.0; p];
            for i in 0..n {
                for (dg, x) in diag.iter_mut().zip(row(i)) {
                    *dg += x * x / nm1;
                }
            }
            // Reorder from the [u][v] storage order to vec order v·d + u.
            let mut vec_order = vec![0.0; p];
            for u in 0..d {
                for v in 0..q {
                    vec_order[v * d + u] = diag[u * q + v];
                }
            }
            if let Some(u) = (0..d).find(|&u| (0..q).all(|v| vec_order[v * d + u] == 0.0)) {
                return Err(Error::Degenerate(format!(
                    "{what}: parameter {u} has zero variance for every feature, so the diagonal \
                     covariance is singular (filter zero parameters or use ledoit-wolf)"
                )));
            }
            Ok(Covariance {
                kind,
                c: 0.0,
                w: 0.0,
                diag: vec_order,
                shrinkage: 0.0,
                mean_variance: m,
            })
        }
        CovarianceKind::LedoitWolfDiag => {
            // Variances σ_j² = S_jj in storage order [u][v].
            let mut var = vec![0.0; p];
            for i in 0..n {
                for (s2, x) in var.iter_mut().zip(row(i)) {
                    *s2 += x * x / nm1;
                }
            }
            let sd: Vec<f64> = var.iter().map(|v| v.sqrt()).collect();
            // Standardised rows z_i (a coordinate with no spread is 0).
            let mut z = vec![0.0; n * p];
            for i in 0..n {
                for j in 0..p {
                    if sd[j] > 0.0 {
                        z[i * p + j] = y[i * p + j] / sd[j];
                    }
                }
            }
            // Textbook Ledoit–Wolf on the z_i: S_z = R, target m_z·I.
            let zm = Moments::new(&z, n, p);
            let m_z = zm.trace / nm1 / p as f64;
            let r_norm2 = zm.scatter_norm2 / (nm1 * nm1);
            let delta2 = (r_norm2 - m_z * m_z * p as f64).max(0.0) / p as f64;
            let mut beta_bar = 0.0;
            for i in 0..n {
                let x = &z[i * p..(i + 1) * p];
                let xx = dot(x, x);
                beta_bar += xx * xx - 2.0 * zm.quad(&z, x) / nm1 + r_norm2;
            }
            let beta_bar = beta_bar.max(0.0) / (n as f64 * n as f64) / p as f64;
            let lambda = if delta2 > 0.0 {
                beta_bar.min(delta2) / delta2
            } else {
                1.0
            };
            // Back on the original scale: Σ̂ = λ m_z diag(S) + (1 − λ) S.
            let lambda_target = lambda * m_z;
            // D = λ·diag(S) in vec order v·d + u.
            let mut vec_order = vec![0.0; p];
            for u in 0..d {
                for v in 0..q {
                    vec_order[v * d + u] = lambda_target * var[u * q + v];
                }
            }
            if let Some(u) = (0..d).find(|&u| (0..q).all(|v| var[u * q + v] == 0.0)) {
                return Err(Error::Degenerate(format!(
                    "{what}: parameter {u} has zero variance for every feature, so the                      ledoit-wolf-diag covariance is singular (filter zero parameters or use                      ledoit-wolf)"
                )));
            }
            Ok(Covariance {
                kind,
                c: 0.0,
                w: (1.0 - lambda) / nm1,
                diag: vec_order,
                shrinkage: lambda,
                mean_variance: m,
            })
        }
        CovarianceKind::LedoitWolf | CovarianceKind::Authors => {
            // ‖S‖²_F = ‖Σ x̃x̃ᵀ‖²_F / (n−1)².
            let s_norm2 = moments.scatter_norm2 / (nm1 * nm1);
            let delta2 = (s_norm2 - m * m * p as f64).max(0.0) / p as f64;
            // Σ_i ‖x xᵀ − S‖² = Σ_i (‖x‖⁴ − 2 xᵀSx + ‖S‖²), with x = x̃_i (textbook) or the
            // raw x_i (authors).
            let raw = jac.as_slice();
            let mut beta_bar = 0.0;
            for i in 0..n {
                let x = if kind == CovarianceKind::LedoitWolf {
                    row(i)
                } else {
                    &raw[i * p..(i + 1) * p]
                };
                let xx = dot(x, x);
                let xsx = moments.quad(y, x) / nm1;
                beta_bar += xx * xx - 2.0 * xsx + s_norm2;
            }
            let beta_bar = beta_bar.max(0.0) / (n as f64 * n as f64) / p as f64;
            let beta2 = beta_bar.min(delta2);
            let s = if delta2 > 0.0 { beta2 / delta2 } else { 1.0 };
            Ok(Covariance {
                kind,
                c: s * m,
                w: (1.0 - s) / nm1,
                diag: Vec::new(),
                shrinkage: s,
                mean_variance: m,
            })
        }
        CovarianceKind::Identity => unreachable!("handled above"),
    }
}

/// log det Σ̂ (p×p) from the structure: p log c + log det(I_n + (w/c) K) for the shrinkage
/// kinds, Σ log D for `diag`, Σ log D + log det(I_n + w Y D⁻¹ Yᵀ) for `ledoit-wolf-diag`; `None` when Σ̂ is singular (`sample` with n − 1 < p).
pub fn log_det(cov: &Covariance, centred: &Centred, n: usize, d: usize, q: usize) -> Option<f64> {
    let p = d * q;
    if !cov.diag.is_empty() && cov.w > 0.0 {
        return log_det_diag_plus_low_rank(cov, centred, n, d, q);
    }
    if !cov.diag.is_empty() {
        return Some(cov.diag.iter().map(|x| x.ln()).sum());
    }
    if cov.w == 0.0 {
        return Some(p as f64 * cov.c.ln());
    }
    let y = &centred.centred;
    let row = |i: usize| &y[i * p..(i + 1) * p];
    if cov.c > 0.0 {
        // det(cI_p + w YᵀY) = c^p det(I + (w/c) G), G the Gram (n×n) or scatter (p×p),
        // whichever is smaller.
        let r = cov.w / cov.c;
        let (mut a, m) = if n <= p {
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..=i {
                    let v = dot(row(i), row(j));
                    a[i * n + j] = v;
                    a[j * n + i] = v;
                }
            }
            (a, n)
        } else {
            (scatter(y, n, p), p)
        };
        for (k, x) in a.iter_mut().enumerate() {
            *x = r * *x + if k / m == k % m { 1.0 } else { 0.0 };
        }
        crate::base::linalg::cholesky(&mut a, m).ok()?;
        Some(p as f64 * cov.c.ln() + crate::base::linalg::cholesky_logdet(&a, m))
    } else {
        // Pure sample covariance: full rank only when n − 1 ≥ p (rare); form it.
        if n < p + 1 {
            return None;
        }
        let mut a = scatter(y, n, p);
        a.iter_mut().for_each(|x| *x *= cov.w);
        crate::base::linalg::cholesky(&mut a, p).ok()?;
        Some(crate::base::linalg::cholesky_logdet(&a, p))
    }
}

/// log det(diag(D) + w YᵀY) = Σ log D + log det(I_n + w Y D⁻¹ Yᵀ) (n ≤ p), or of the p×p matrix
/// itself (n > p); `None` when a D entry is 0 (a coordinate without spread: Σ̂ is singular).
fn log_det_diag_plus_low_rank(
    cov: &Covariance,
    centred: &Centred,
    n: usize,
    d: usize,
    q: usize,
) -> Option<f64> {
    if cov.diag.iter().any(|&x| !(x > 0.0)) {
        return None;
    }
    let p = d * q;
    // D in the rows' storage order [u][v] (the covariance keeps vec order v·d + u).
    let mut dst = vec![0.0; p];
    for u in 0..d {
        for v in 0..q {
            dst[u * q + v] = cov.diag[v * d + u];
        }
    }
    let y = &centred.centred;
    let row = |i: usize| &y[i * p..(i + 1) * p];
    let log_d: f64 = dst.iter().map(|x| x.ln()).sum();
    if n <= p {
        let mut a = vec![0.0; n * n];
        for i in 0..n {
            for j in 0..=i {
                let v: f64 = row(i)
                    .iter()
                    .zip(row(j))
                    .zip(&dst)
                    .map(|((a, b), dd)| a * b / dd)
                    .sum();
                a[i * n + j] = cov.w * v + if i == j { 1.0 } else { 0.0 };
                a[j * n + i] = a[i * n + j];
            }
        }
        crate::base::linalg::cholesky(&mut a, n).ok()?;
        Some(log_d + crate::base::linalg::cholesky_logdet(&a, n))
    } else {
        let mut a = scatter(y, n, p);
        a.iter_mut().for_each(|x| *x *= cov.w);
        for j in 0..p {
            a[j * p + j] += dst[j];
        }
        crate::base::linalg::cholesky(&mut a, p).ok()?;
        Some(crate::base::linalg::cholesky_logdet(&a, p))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng;

    fn random_jacobians(n: usize, d: usize, q: usize, seed: u64, scales: &[f64]) -> Jacobians {
        let mut r = rng::seeded(seed);
        let data: Vec<f64> = (0..n * d * q)
            .map(|i| (rng::uniform(&mut r) * 2.0 - 1.0 + 0.3) * scales[i % q])
            .collect();
        Jacobians::new("test", n, d, q, data).unwrap()
    }

    /// λ: textbook Ledoit–Wolf on the standardised coordinates, entry by entry from p×p
    /// matrices.
    fn naive_lambda(jac: &Jacobians) -> f64 {
        let (n, p) = (jac.n_episodes(), jac.n_params() * jac.n_features());
        let c = centre(jac);
        let y = |i: usize, j: usize| c.centred[i * p + j];
        let nf = n as f64;
        let var: Vec<f64> = (0..p)
            .map(|j| (0..n).map(|i| y(i, j).powi(2)).sum::<f64>() / (nf - 1.0))
            .collect();
        let z = |i: usize, j: usize| {
            if var[j] > 0.0 {
                y(i, j) / var[j].sqrt()
            } else {
                0.0
            }
        };
        let r = |j: usize, k: usize| (0..n).map(|i| z(i, j) * z(i, k)).sum::<f64>() / (nf - 1.0);
        let m = (0..p).map(|j| r(j, j)).sum::<f64>() / p as f64;
        let (mut delta2, mut beta) = (0.0, 0.0);
        for j in 0..p {
            for k in 0..p {
                let t = if j == k { m } else { 0.0 };
                delta2 += (r(j, k) - t).powi(2);
                beta += (0..n)
                    .map(|i| (z(i, j) * z(i, k) - r(j, k)).powi(2))
                    .sum::<f64>();
            }
        }
        let (delta2, beta) = (delta2 / p as f64, beta / (nf * nf) / p as f64);
        beta.min(delta2) / delta2
    }

    #[test]
    fn ledoit_wolf_diag_matches_the_schafer_strimmer_formula_entry_by_entry() {
        // n < p (Gram path of the moments) and n > p (scatter path).
        for (n, d, q, seed) in [
            (6usize, 4usize, 3usize, 1u64),
            (40, 3, 2, 2),
            (12, 5, 3, 3),
            (2, 3, 2, 4),
        ] {
            let jac = random_jacobians(n, d, q, seed, &vec![1.0; q]);
            let cov = estimate(&jac, &centre(&jac), CovarianceKind::LedoitWolfDiag, "t").unwrap();
            let lambda = naive_lambda(&jac);
            assert!(
                (cov.shrinkage - lambda).abs() < 1e-10,
                "n={n} d={d} q={q}: λ {} vs naive {lambda}",
                cov.shrinkage
            );
            assert!(lambda > 0.0 && lambda <= 1.0, "{lambda}");
            assert_eq!(cov.c, 0.0);
            assert!((cov.w - (1.0 - lambda) / (n - 1) as f64).abs() < 1e-15);
        }
    }

    #[test]
    fn ledoit_wolf_diag_follows_the_scale_of_every_feature_and_parameter() {
        let (n, d, q) = (10, 4, 3);
        let base = random_jacobians(n, d, q, 7, &[1.0, 1.0, 1.0]);
        let scaled = random_jacobians(n, d, q, 7, &[1.0, 10.0, 0.01]);
        // Parameter 2 also multiplied by 300.
        let mut data = scaled.as_slice().to_vec();
        for i in 0..n {
            for v in 0..q {
                data[i * d * q + 2 * q + v] *= 300.0;
            }
        }
        let scaled = Jacobians::new("scaled", n, d, q, data).unwrap();
        let kind = CovarianceKind::LedoitWolfDiag;
        let a = estimate(&base, &centre(&base), kind, "t").unwrap();
        let b = estimate(&scaled, &centre(&scaled), kind, "t").unwrap();
        assert!((a.shrinkage - b.shrinkage).abs() < 1e-12);
        for u in 0..d {
            for (v, f) in [1.0, 10.0, 0.01].into_iter().enumerate() {
                let f = f * if u == 2 { 300.0 } else { 1.0 };
                let (x, y) = (a.diag[v * d + u], b.diag[v * d + u]);
                assert!(
                    (y - f * f * x).abs() <= 1e-9 * y.abs(),
                    "u={u} v={v}: {x} {y}"
                );
            }
        }
        // The textbook target m·I is not: its intensity moves with the scales.
        let kind = CovarianceKind::LedoitWolf;
        let a = estimate(&base, &centre(&base), kind, "t").unwrap();
        let b = estimate(&scaled, &centre(&scaled), kind, "t").unwrap();
        assert!((a.shrinkage - b.shrinkage).abs() > 1e-3);
    }

    #[test]
    fn log_det_of_the_diagonal_target_equals_the_dense_determinant() {
        for (n, d, q, seed) in [(5usize, 4usize, 2usize, 4u64), (30, 2, 3, 5)] {
            let jac = random_jacobians(n, d, q, seed, &[1.0, 3.0, 0.5][..q]);
            let cen = centre(&jac);
            let cov = estimate(&jac, &cen, CovarianceKind::LedoitWolfDiag, "t").unwrap();
            let p = d * q;
            // Σ̂ in vec order (v·d + u).
            let x = |i: usize, r: usize| cen.centred[i * p + (r % d) * q + r / d];
            let mut a = vec![0.0; p * p];
            for r in 0..p {
                for s in 0..p {
                    a[r * p + s] = cov.w * (0..n).map(|i| x(i, r) * x(i, s)).sum::<f64>()
                        + if r == s { cov.diag[r] } else { 0.0 };
                }
            }
            crate::base::linalg::cholesky(&mut a, p).unwrap();
            let dense = crate::base::linalg::cholesky_logdet(&a, p);
            let got = log_det(&cov, &cen, n, d, q).unwrap();
            assert!(
                (got - dense).abs() < 1e-9 * dense.abs().max(1.0),
                "{got} {dense}"
            );
        }
    }
}
