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
//! | `ledoit-wolf` | s·m | (1−s)/(n−1) | 0 |
//! | `authors` | s'·m | (1−s')/(n−1) | 0 |
//! | `sample` | 0 | 1/(n−1) | 0 |
//! | `diag` | 0 | 0 | diag(S) |
//! | `identity` | 1 | 0 | 0 |
//!
//! Ledoit–Wolf (textbook, centred): m = tr(S)/p, δ² = ‖S − mI‖²_F/p,
//! β̄² = (1/n²) Σ_i ‖x̃_i x̃_iᵀ − S‖²_F/p, β² = min(β̄², δ²), s = β²/δ².
//! `authors` is the same formula with the raw x_i in β̄² (the authors' `estimate_cov`).
//! All traces and norms are computed from the n×n Gram matrices of the x_i, never from p×p
//! matrices.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::gradient::Jacobians;
use crate::linalg::dot;

/// Which covariance estimate Σ̂ of the per-episode Jacobians to use.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum CovarianceKind {
    /// Ledoit–Wolf shrinkage of the sample covariance towards m·I (centred, textbook).
    #[default]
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

crate::choice::choice!(CovarianceKind, "covariance", [
    LedoitWolf => "ledoit-wolf": "Ledoit–Wolf shrinkage of the sample covariance towards m·I (centred, textbook)",
    Authors => "authors": "Ledoit–Wolf as the authors' code computes it (raw, uncentred x_i in β̄²)",
    Sample => "sample": "The sample covariance S (ddof 1); singular when n − 1 < d",
    Diag => "diag": "The diagonal of S",
    Identity => "identity": "The identity (Σ-GIRL then weighs every Jacobian entry alike)",
]);

impl CovarianceKind {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        crate::choice::Choice::name(self)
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
    /// Ledoit–Wolf shrinkage intensity s = β²/δ² (0 for other kinds).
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
/// kinds, Σ log D for `diag`; `None` when Σ̂ is singular (`sample` with n − 1 < p).
pub fn log_det(cov: &Covariance, centred: &Centred, n: usize, p: usize) -> Option<f64> {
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
        crate::linalg::cholesky(&mut a, m).ok()?;
        Some(p as f64 * cov.c.ln() + crate::linalg::cholesky_logdet(&a, m))
    } else {
        // Pure sample covariance: full rank only when n − 1 ≥ p (rare); form it.
        if n < p + 1 {
            return None;
        }
        let mut a = scatter(y, n, p);
        a.iter_mut().for_each(|x| *x *= cov.w);
        crate::linalg::cholesky(&mut a, p).ok()?;
        Some(crate::linalg::cholesky_logdet(&a, p))
    }
}
