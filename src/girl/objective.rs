//! The Σ-GIRL objective and its gradient, without ever forming a Kronecker product.
//!
//! For weights ω ∈ R^q, with Ĵ̄ the mean Jacobian (d×q), g = Ĵ̄ω, and Σ = Σ̂/n:
//!
//! ```text
//! f(ω) = gᵀ [(ω⊗I_d)ᵀ Σ (ω⊗I_d)]⁻¹ g = n · gᵀ A(ω)⁻¹ g,
//! A(ω) = (ω⊗I_d)ᵀ Σ̂ (ω⊗I_d) = c‖ω‖² I_d + w Σ_i (Y_i ω)(Y_i ω)ᵀ + Σ_v ω_v² diag(D_v)
//! ```
//!
//! because (ω⊗I_d)ᵀ vec(Y) = Yω. f is invariant to the scale of ω (f(αω) = f(ω)), so its
//! gradient is orthogonal to ω. Three evaluation paths, chosen once:
//!
//! - **low rank** (Σ̂ = cI + w Σ x̃x̃ᵀ with c > 0 and n < d): Woodbury,
//!   gᵀA⁻¹g = (gᵀg − bᵀ(ρI_n + M)⁻¹b)/c', c' = c‖ω‖², ρ = c'/w,
//!   M_ij = ωᵀ(Y_iᵀY_j)ω, b_i = ωᵀ(Y_iᵀĴ̄)ω — an n×n system whose entries come from
//!   q×q Gram blocks computed once, so an evaluation costs O(n²q² + n³), independent of d;
//! - **dense** (otherwise): A assembled from q² precomputed d×d blocks
//!   S_vv' = Σ_i Y_i\[:,v\] Y_i\[:,v'\]ᵀ and factored, O(q²d² + d³);
//! - **diagonal** (w = 0): A is diagonal, O(dq).
//!
//! Gradient: ∂f/∂ω_k = n [2 hᵀĴ̄_{:,k} − hᵀ(∂A/∂ω_k)h] with h = A⁻¹g and
//! hᵀ(∂A/∂ω_k)h = 2cω_k hᵀh + 2w Σ_i (hᵀY_i)_k (hᵀY_iω) + 2ω_k Σ_u D_k\[u\] h_u².

use std::sync::Mutex;

use super::covariance::{Centred, Covariance};
use super::simplex::SimplexObjective;
use crate::base::linalg;

#[derive(Clone, Debug)]
enum Path {
    LowRank {
        /// G^{kl} (n×n), (G^{kl})_ij = Σ_u Y_i[u,k] Y_j[u,l], stored [k][l][i][j].
        gram: Vec<f64>,
        /// Symmetric combinations C^{kk} = G^{kk}, C^{kl} = G^{kl} + G^{lk} (k < l), pair-major
        /// in the order (0,0), (0,1), …, (1,1), …: M(ω) = Σ_{k≤l} ω_k ω_l C^{kl}.
        sym: Vec<f64>,
        /// H^{kl}_i = Σ_u Y_i[u,k] Ĵ̄[u,l], stored [k][l][i].
        cross: Vec<f64>,
    },
    Dense {
        /// S_vv' blocks, [v][v'][u][u'].
        blocks: Vec<f64>,
    },
    Diagonal,
}

/// The Σ-GIRL objective of one set of per-episode Jacobians.
#[derive(Debug)]
pub struct SigmaGirlObjective {
    n: usize,
    d: usize,
    q: usize,
    /// Ĵ̄, d×q row-major.
    mean: Vec<f64>,
    /// P = Ĵ̄ᵀĴ̄, q×q.
    mean_gram: Vec<f64>,
    c: f64,
    w: f64,
    /// D in [v][u] order (empty when none).
    diag: Vec<f64>,
    path: Path,
    /// Reused work space; a thread that finds it taken (another thread evaluating the same
    /// objective) works in a fresh buffer, so the objective is `Sync` without serialising.
    scratch: Mutex<Vec<f64>>,
}

impl Clone for SigmaGirlObjective {
    fn clone(&self) -> Self {
        SigmaGirlObjective {
            n: self.n,
            d: self.d,
            q: self.q,
            mean: self.mean.clone(),
            mean_gram: self.mean_gram.clone(),
            c: self.c,
            w: self.w,
            diag: self.diag.clone(),
            path: self.path.clone(),
            scratch: Mutex::new(Vec::new()),
        }
    }
}

impl SigmaGirlObjective {
    /// Builds the objective of n episodes' Jacobians (d×q each) under covariance `cov`.
    pub fn new(n: usize, d: usize, q: usize, centred: &Centred, cov: &Covariance) -> Self {
        let mean = centred.mean.clone();
        let y = &centred.centred;
        let s = d * q;
        let mut mean_gram = vec![0.0; q * q];
        for k in 0..q {
            for l in 0..q {
                mean_gram[k * q + l] = (0..d).map(|u| mean[u * q + k] * mean[u * q + l]).sum();
            }
        }
        let path = if cov.w == 0.0 {
            Path::Diagonal
        } else if cov.c > 0.0 && cov.diag.is_empty() && n < d {
            // Column k of every Y_i as a d×n matrix; then G^{kl} = Y^{kᵀ} Y^l by faer.
            let cols: Vec<faer::Mat<f64>> = (0..q)
                .map(|k| faer::Mat::from_fn(d, n, |u, i| y[i * s + u * q + k]))
                .collect();
            let mut gram = vec![0.0; q * q * n * n];
            for k in 0..q {
                for l in 0..q {
                    let g = cols[k].transpose() * &cols[l];
                    let blk = &mut gram[(k * q + l) * n * n..(k * q + l + 1) * n * n];
                    for i in 0..n {
                        for j in 0..n {
                            blk[i * n + j] = g[(i, j)];
                        }
                    }
                }
            }
            let mut sym = Vec::with_capacity(q * (q + 1) / 2 * n * n);
            for k in 0..q {
                for l in k..q {
                    let gkl = &gram[(k * q + l) * n * n..(k * q + l + 1) * n * n];
                    if k == l {
                        sym.extend_from_slice(gkl);
                    } else {
                        let glk = &gram[(l * q + k) * n * n..(l * q + k + 1) * n * n];
                        sym.extend(gkl.iter().zip(glk).map(|(a, b)| a + b));
                    }
                }
            }
            let mut cross = vec![0.0; q * q * n];
            for i in 0..n {
                let yi = &y[i * s..(i + 1) * s];
                for u in 0..d {
                    for k in 0..q {
                        for l in 0..q {
                            cross[(k * q + l) * n + i] += yi[u * q + k] * mean[u * q + l];
                        }
                    }
                }
            }
            Path::LowRank { gram, sym, cross }
        } else {
            // Σ_{v,v'} ω_v ω_v' S_vv' = Σ_v ω_v² S_vv + Σ_{v<v'} ω_v ω_v' (S_vv' + S_vv'ᵀ):
            // q(q+1)/2 symmetric blocks, kept as full d×d (the lower triangle is used for A).
            let pairs = q * (q + 1) / 2;
            let mut blocks = vec![0.0; pairs * d * d];
            for i in 0..n {
                let yi = &y[i * s..(i + 1) * s];
                let mut pk = 0;
                for v in 0..q {
                    for v2 in v..q {
                        let blk = &mut blocks[pk * d * d..(pk + 1) * d * d];
                        for u in 0..d {
                            let a = yi[u * q + v];
                            let b = yi[u * q + v2];
                            let row = &mut blk[u * d..(u + 1) * d];
                            for (r, u2) in row.iter_mut().zip(0..d) {
                                *r += if v == v2 {
                                    a * yi[u2 * q + v2]
                                } else {
                                    a * yi[u2 * q + v2] + b * yi[u2 * q + v]
                                };
                            }
                        }
                        pk += 1;
                    }
                }
            }
            Path::Dense { blocks }
        };
        SigmaGirlObjective {
            n,
            d,
            q,
            mean,
            mean_gram,
            c: cov.c,
            w: cov.w,
            diag: cov.diag.clone(),
            path,
            scratch: Mutex::new(Vec::new()),
        }
    }

    /// Number of episodes n.
    pub fn n_episodes(&self) -> usize {
        self.n
    }

    /// The mean Jacobian Ĵ̄, d×q row-major.
    pub fn mean_jacobian(&self) -> &[f64] {
        &self.mean
    }

    /// Name of the evaluation path (for diagnostics).
    pub fn path_name(&self) -> &'static str {
        match self.path {
            Path::LowRank { .. } => "low-rank (Woodbury, n×n)",
            Path::Dense { .. } => "dense (d×d)",
            Path::Diagonal => "diagonal",
        }
    }

    /// Eigenvalues of A(ω) = (ω⊗I)ᵀΣ̂(ω⊗I), nondecreasing; for the condition number at ω.
    pub fn a_eigenvalues(&self, w: &[f64]) -> Vec<f64> {
        let a = self.assemble_dense(w);
        linalg::symmetric_eigenvalues(&a, self.d)
    }

    /// A(ω) as a dense d×d matrix (diagnostics and tests).
    pub fn assemble_dense(&self, w: &[f64]) -> Vec<f64> {
        let mut a = vec![0.0; self.d * self.d];
        self.assemble_into(w, &mut a);
        // Mirror the lower triangle.
        let d = self.d;
        for r in 0..d {
            for c in 0..r {
                a[c * d + r] = a[r * d + c];
            }
        }
        a
    }

    /// The lower triangle of A(ω) into `a` (d×d row-major; the strict upper part is left as
    /// zeros or garbage — Cholesky reads only the lower triangle).
    fn assemble_into(&self, w: &[f64], a: &mut [f64]) {
        let (d, q) = (self.d, self.q);
        let s2: f64 = w.iter().map(|x| x * x).sum();
        a.iter_mut().for_each(|x| *x = 0.0);
        for u in 0..d {
            a[u * d + u] = self.c * s2;
        }
        if !self.diag.is_empty() {
            for v in 0..q {
                for u in 0..d {
                    a[u * d + u] += w[v] * w[v] * self.diag[v * d + u];
                }
            }
        }
        match &self.path {
            Path::Dense { blocks } => {
                let mut pk = 0;
                for v in 0..q {
                    for v2 in v..q {
                        let f = self.w * w[v] * w[v2];
                        let blk = &blocks[pk * d * d..(pk + 1) * d * d];
                        for r in 0..d {
                            let ar = &mut a[r * d..r * d + r + 1];
                            for (x, b) in ar.iter_mut().zip(&blk[r * d..r * d + r + 1]) {
                                *x += f * b;
                            }
                        }
                        pk += 1;
                    }
                }
            }
            Path::LowRank { .. } => {
                unreachable!("A(ω) is never formed on the low-rank path")
            }
            Path::Diagonal => {}
        }
    }

    /// The lower triangle (diagonal included) of M(ω) = Σ_{k≤l} ω_k ω_l C^{kl} into `m` (n×n
    /// row-major; the strict upper part is not written — Cholesky reads only the lower
    /// triangle, and `condition_at` mirrors it).
    #[inline(always)]
    fn assemble_m(&self, sym: &[f64], w: &[f64], m: &mut [f64]) {
        let q = self.q;
        let n = self.n;
        let mut f = [0.0f64; 36];
        let mut fv;
        let f: &mut [f64] = if q <= 8 {
            &mut f[..q * (q + 1) / 2]
        } else {
            fv = vec![0.0; q * (q + 1) / 2];
            &mut fv
        };
        let mut pk = 0;
        for k in 0..q {
            for l in k..q {
                f[pk] = w[k] * w[l];
                pk += 1;
            }
        }
        // Row by row, each entry 0 + f_0 c_0 + f_1 c_1 + … in pair order (the order of the
        // pair-by-pair sweep this replaces, so the same bits); the row stays in L1 meanwhile.
        for i in 0..n {
            let row = &mut m[i * n..i * n + i + 1];
            row.iter_mut().for_each(|x| *x = 0.0);
            for (p, &fp) in f.iter().enumerate() {
                let c = &sym[p * n * n + i * n..p * n * n + i * n + i + 1];
                for (o, x) in row.iter_mut().zip(c) {
                    *o += fp * x;
                }
            }
        }
    }

    /// Condition number of A(ω*) (λ_max/λ_min).
    pub fn condition_at(&self, w: &[f64]) -> f64 {
        match &self.path {
            Path::LowRank { sym, .. } => {
                // A = c'I + w UUᵀ: eigenvalues c' (multiplicity d − rank) and c' + w·eig(M).
                let n = self.n;
                let s2: f64 = w.iter().map(|x| x * x).sum();
                let cp = self.c * s2;
                let mut m = vec![0.0; n * n];
                self.assemble_m(sym, w, &mut m);
                for i in 0..n {
                    for j in 0..i {
                        m[j * n + i] = m[i * n + j];
                    }
                }
                let eig = linalg::symmetric_eigenvalues(&m, n);
                let max = eig.last().copied().unwrap_or(0.0).max(0.0);
                (cp + self.w * max) / cp
            }
            _ => {
                let eig = self.a_eigenvalues(w);
                match (eig.first(), eig.last()) {
                    (Some(&lo), Some(&hi)) if lo > 0.0 => hi / lo,
                    _ => f64::INFINITY,
                }
            }
        }
    }

    /// True when [`value_grad_hess`](Self::value_grad_hess) computes the Hessian (the
    /// low-rank path); elsewhere callers difference the gradient.
    pub fn has_hessian(&self) -> bool {
        matches!(self.path, Path::LowRank { .. })
    }

    /// f(ω), ∇f(ω) into `grad` and, on the low-rank path ([`has_hessian`](Self::has_hessian)),
    /// ∇²f(ω) into `hess` (q×q row-major; left untouched on the other paths). The value and
    /// the gradient are the bits [`SimplexObjective::value_grad`] gives: the Hessian is computed
    /// after them, from their intermediates, and changes neither.
    ///
    /// With v_k = Ĵ̄_{:,k} − (∂A/∂ω_k)h (h = A⁻¹g):
    /// ∂²f/∂ω_k∂ω_l = n [2 v_kᵀA⁻¹v_l − hᵀ(∂²A/∂ω_k∂ω_l)h], every inner product from the Gram
    /// blocks (see the code), at ≈ 1/5 of an evaluation beyond the gradient.
    pub fn value_grad_hess(&self, w: &[f64], grad: &mut [f64], hess: &mut [f64]) -> f64 {
        self.eval_full(w, Some(grad), Some(hess))
    }

    fn eval(&self, w: &[f64], grad: Option<&mut [f64]>) -> f64 {
        self.eval_full(w, grad, None)
    }

    fn eval_full(&self, w: &[f64], grad: Option<&mut [f64]>, hess: Option<&mut [f64]>) -> f64 {
        #[cfg(target_arch = "x86_64")]
        if linalg::avx2() {
            // SAFETY: the CPU has AVX2 (checked just above).
            return unsafe { self.eval_avx2(w, grad, hess) };
        }
        self.eval_with::<linalg::Portable>(w, grad, hess)
    }

    /// The evaluation compiled with AVX2 and its kernels (Cholesky, G^{kl}α): the same
    /// operations in the same order, so the same bits (see [`crate::base::linalg`]).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn eval_avx2(&self, w: &[f64], grad: Option<&mut [f64]>, hess: Option<&mut [f64]>) -> f64 {
        self.eval_with::<linalg::Avx2>(w, grad, hess)
    }

    /// The evaluation with the dot kernels `D` (one CPU-feature check per evaluation, in
    /// [`eval_full`](Self::eval_full), none inside).
    #[inline(always)]
    fn eval_with<D: linalg::Dots>(
        &self,
        w: &[f64],
        grad: Option<&mut [f64]>,
        hess: Option<&mut [f64]>,
    ) -> f64 {
        let (n, d, q) = (self.n, self.d, self.q);
        let nf = n as f64;
        let s2: f64 = w.iter().map(|x| x * x).sum();
        let pw = matvec(&self.mean_gram, w, q);
        let gg: f64 = dotp(&pw, w);
        match &self.path {
            Path::LowRank { gram, sym, cross } => {
                let cp = self.c * s2;
                let rho = cp / self.w;
                let mut guard = self.scratch.try_lock().ok();
                let mut local = Vec::new();
                let scratch: &mut Vec<f64> = match guard.as_deref_mut() {
                    Some(v) => v,
                    None => &mut local,
                };
                let want_hess = hess.is_some() && grad.is_some();
                // K = ρI + M, factored in place; with a Hessian, M's lower triangle is kept.
                let keep = if want_hess { n * n } else { 0 };
                scratch.resize(n * n + 2 * n + keep, 0.0);
                let (m, rest) = scratch.split_at_mut(n * n);
                let (b, rest) = rest.split_at_mut(n);
                let (alpha, m_copy) = rest.split_at_mut(n);
                self.assemble_m(sym, w, m);
                if want_hess {
                    m_copy.copy_from_slice(m);
                }
                for i in 0..n {
                    m[i * n + i] += rho;
                }
                // b = Σ_kl ω_k ω_l H^{kl}.
                b.iter_mut().for_each(|x| *x = 0.0);
                for k in 0..q {
                    for l in 0..q {
                        let f = w[k] * w[l];
                        for (o, h) in b
                            .iter_mut()
                            .zip(&cross[(k * q + l) * n..(k * q + l + 1) * n])
                        {
                            *o += f * h;
                        }
                    }
                }
                if D::cholesky(m, n).is_err() {
                    if let Some(g) = grad {
                        g.iter_mut().for_each(|x| *x = 0.0);
                    }
                    if let Some(hs) = hess {
                        hs.iter_mut().for_each(|x| *x = 0.0);
                    }
                    return f64::INFINITY;
                }
                alpha.copy_from_slice(b);
                linalg::cholesky_solve(m, n, alpha);
                let ba = dotp(b, alpha);
                let value = nf * (gg - ba).max(0.0) / cp;
                if let Some(grad) = grad {
                    // t_k = Σ_l ω_l G^{kl} α; hᵀY_i = [Σ_l ω_l H^{kl}_i − t_k(i)]/c' (row_i);
                    // hᵀĴ̄ = [Pω − Σ_l ω_l H^{lk}·α]/c'.
                    let mut rows = vec![0.0; q * n];
                    let mut hj = pw.clone();
                    // G^{kl}α, [k][l][i] (the Hessian reuses them).
                    let mut ga = vec![0.0; q * q * n];
                    for k in 0..q {
                        let rk = &mut rows[k * n..(k + 1) * n];
                        for l in 0..q {
                            let wl = w[l];
                            let g = &gram[(k * q + l) * n * n..(k * q + l + 1) * n * n];
                            let h = &cross[(k * q + l) * n..(k * q + l + 1) * n];
                            // G^{kl}α (each entry the same `dot`).
                            let t = &mut ga[(k * q + l) * n..(k * q + l + 1) * n];
                            D::gemv(g, alpha, t);
                            for i in 0..n {
                                rk[i] += wl * (h[i] - t[i]);
                            }
                            hj[k] -= wl * dotp(&cross[(l * q + k) * n..(l * q + k + 1) * n], alpha);
                        }
                    }
                    hj.iter_mut().for_each(|x| *x /= cp);
                    // Σ_i (hᵀY_i)_k (hᵀY_i ω), with hᵀY_i = rows[·][i]/c'.
                    let mut lowrank = vec![0.0; q];
                    for i in 0..n {
                        let rw: f64 =
                            (0..q).map(|k| rows[k * n + i] * w[k]).sum::<f64>() / (cp * cp);
                        for k in 0..q {
                            lowrank[k] += rows[k * n + i] * rw;
                        }
                    }
                    // hᵀh = [gg − 2bᵀα + αᵀMα]/c'²; with (ρI + M)α = b: αᵀMα = bᵀα − ρ‖α‖².
                    let aa = dotp(alpha, alpha);
                    let hh = (gg - 2.0 * ba + (ba - rho * aa)) / (cp * cp);
                    for k in 0..q {
                        let dak = 2.0 * self.c * w[k] * hh + 2.0 * self.w * lowrank[k];
                        grad[k] = nf * (2.0 * hj[k] - dak);
                    }
                    if let Some(hess) = hess {
                        let lr = LowRankState {
                            l: m,
                            m_lower: m_copy,
                            alpha,
                            rows: &rows,
                            hj: &hj,
                            ga: &ga,
                            hh,
                            cp,
                        };
                        self.low_rank_hessian(w, cross, &lr, hess);
                    }
                }
                value
            }
            Path::Dense { blocks } => {
                let mut guard = self.scratch.try_lock().ok();
                let mut local = Vec::new();
                let scratch: &mut Vec<f64> = match guard.as_deref_mut() {
                    Some(v) => v,
                    None => &mut local,
                };
                scratch.resize(d * d + 2 * d, 0.0);
                let (a, rest) = scratch.split_at_mut(d * d);
                let (g, h) = rest.split_at_mut(d);
                self.assemble_into(w, a);
                for u in 0..d {
                    g[u] = dotp(&self.mean[u * q..(u + 1) * q], w);
                }
                if D::cholesky(a, d).is_err() {
                    if let Some(gr) = grad {
                        gr.iter_mut().for_each(|x| *x = 0.0);
                    }
                    return f64::INFINITY;
                }
                h.copy_from_slice(g);
                linalg::cholesky_solve(a, d, h);
                let value = nf * dotp(g, h).max(0.0);
                if let Some(grad) = grad {
                    let hh = dotp(h, h);
                    // hᵀ(∂A/∂ω_k)h = 2cω_k hᵀh + 2w Σ_v ω_v hᵀS_kv h + 2ω_k Σ_u D_k[u] h_u²,
                    // with hᵀS_kv h from the symmetric blocks: C_kk = S_kk, C_kv = S_kv + S_vk.
                    let mut lowrank = [0.0f64; 8];
                    let mut lowrank_vec;
                    let lr: &mut [f64] = if q <= 8 {
                        &mut lowrank[..q]
                    } else {
                        lowrank_vec = vec![0.0; q];
                        &mut lowrank_vec
                    };
                    let mut pk = 0;
                    for v in 0..q {
                        for v2 in v..q {
                            let blk = &blocks[pk * d * d..(pk + 1) * d * d];
                            let mut quad_form = 0.0;
                            for u in 0..d {
                                quad_form += h[u] * dotp(&blk[u * d..(u + 1) * d], h);
                            }
                            if v == v2 {
                                lr[v] += w[v] * quad_form;
                            } else {
                                // C_vv' = S_vv' + S_v'v and hᵀS_vv'h = hᵀS_v'vh = C/2.
                                lr[v] += w[v2] * 0.5 * quad_form;
                                lr[v2] += w[v] * 0.5 * quad_form;
                            }
                            pk += 1;
                        }
                    }
                    for k in 0..q {
                        let hjk: f64 = (0..d).map(|u| h[u] * self.mean[u * q + k]).sum();
                        let mut dak = 2.0 * self.c * w[k] * hh + 2.0 * self.w * lr[k];
                        if !self.diag.is_empty() {
                            dak += 2.0
                                * w[k]
                                * (0..d)
                                    .map(|u| self.diag[k * d + u] * h[u] * h[u])
                                    .sum::<f64>();
                        }
                        grad[k] = nf * (2.0 * hjk - dak);
                    }
                }
                value
            }
            Path::Diagonal => {
                let g = matvec_rect(&self.mean, w, d, q);
                let mut value = 0.0;
                let mut h = vec![0.0; d];
                for u in 0..d {
                    let mut a = self.c * s2;
                    if !self.diag.is_empty() {
                        a += (0..q)
                            .map(|v| w[v] * w[v] * self.diag[v * d + u])
                            .sum::<f64>();
                    }
                    if !(a > 0.0) {
                        if let Some(gr) = grad {
                            gr.iter_mut().for_each(|x| *x = 0.0);
                        }
                        return f64::INFINITY;
                    }
                    h[u] = g[u] / a;
                    value += g[u] * h[u];
                }
                if let Some(grad) = grad {
                    let hh = dotp(&h, &h);
                    for k in 0..q {
                        let hjk: f64 = (0..d).map(|u| h[u] * self.mean[u * q + k]).sum();
                        let mut dak = 2.0 * self.c * w[k] * hh;
                        if !self.diag.is_empty() {
                            dak += 2.0
                                * w[k]
                                * (0..d)
                                    .map(|u| self.diag[k * d + u] * h[u] * h[u])
                                    .sum::<f64>();
                        }
                        grad[k] = nf * (2.0 * hjk - dak);
                    }
                }
                nf * value
            }
        }
    }
}

/// The low-rank evaluation's intermediates the Hessian reuses.
struct LowRankState<'a> {
    /// Cholesky factor of K = ρI + M (lower triangle, n×n).
    l: &'a [f64],
    /// M's lower triangle (n×n).
    m_lower: &'a [f64],
    /// α = K⁻¹b.
    alpha: &'a [f64],
    /// c'·(hᵀY_i)_k, [k][i].
    rows: &'a [f64],
    /// hᵀĴ̄_{:,k}.
    hj: &'a [f64],
    /// G^{kl}α, [k][l][i].
    ga: &'a [f64],
    /// hᵀh.
    hh: f64,
    /// c' = c‖ω‖².
    cp: f64,
}

impl SigmaGirlObjective {
    /// ∇²f on the low-rank path. In the d-space of A = c'I + w UUᵀ (U = [Y_1ω … Y_nω],
    /// Y^{(k)} = [Y_1e_k … Y_ne_k]): s = Uᵀh = α/w (from (ρI + M)α = b), R_k = Y^{(k)ᵀ}h,
    /// (∂A/∂ω_k)h = 2cω_k h + w(Y^{(k)}s + U R_k), hᵀ(∂²A/∂ω_k∂ω_l)h = 2cδ_kl hᵀh + 2w R_k·R_l,
    /// v_kᵀA⁻¹v_l = [v_kᵀv_l − t_kᵀK⁻¹t_l]/c' with t_k = Uᵀv_k (Woodbury). Every inner product
    /// of Ĵ̄_{:,k}, h, Y^{(k)}s and U R_k is one of P, H^{kl}, G^{kl} applied to s or R:
    /// UᵀY^{(k)}s = Σ_m ω_m G^{mk}s, UᵀĴ̄_{:,k} = Σ_m ω_m H^{mk}, UᵀU R_k = M R_k.
    #[inline(always)]
    fn low_rank_hessian(&self, w: &[f64], cross: &[f64], st: &LowRankState, hess: &mut [f64]) {
        let (n, q) = (self.n, self.q);
        let (c, wt, cp, hh) = (self.c, self.w, st.cp, st.hh);
        let alpha = st.alpha;
        let inv_cp = 1.0 / cp;
        let r: Vec<f64> = st.rows.iter().map(|x| x * inv_cp).collect();
        let rk = |k: usize| &r[k * n..(k + 1) * n];
        let hkl = |k: usize, l: usize| &cross[(k * q + l) * n..(k * q + l + 1) * n];
        let gakl = |k: usize, l: usize| &st.ga[(k * q + l) * n..(k * q + l + 1) * n];
        // With s = α/w every w·s is α: a_k = w UᵀY^{(k)}s = Σ_m ω_m G^{mk}α,
        // uj_k = UᵀĴ̄_{:,k} = Σ_m ω_m H^{mk}, mr_k = M R_k.
        let mut ak = vec![0.0; q * n];
        let mut uj = vec![0.0; q * n];
        let mut mr = vec![0.0; q * n];
        for k in 0..q {
            let (a_out, u_out) = (&mut ak[k * n..(k + 1) * n], &mut uj[k * n..(k + 1) * n]);
            for m in 0..q {
                let wm = w[m];
                for ((a, u), (g, h)) in a_out
                    .iter_mut()
                    .zip(u_out.iter_mut())
                    .zip(gakl(m, k).iter().zip(hkl(m, k)))
                {
                    *a += wm * g;
                    *u += wm * h;
                }
            }
            // M R_k from M's lower triangle.
            let rv = rk(k);
            let out = &mut mr[k * n..(k + 1) * n];
            for i in 0..n {
                let row = &st.m_lower[i * n..i * n + i + 1];
                out[i] += dotp(row, &rv[..=i]);
                let ri = rv[i];
                for (o, x) in out[..i].iter_mut().zip(&row[..i]) {
                    *o += x * ri;
                }
            }
        }
        // t_k = Uᵀv_k = uj_k − 2cω_k s − a_k − w mr_k, then L⁻¹t_k (t_kᵀK⁻¹t_l is
        // (L⁻¹t_k)·(L⁻¹t_l)).
        let mut lt = vec![0.0; q * n];
        for k in 0..q {
            let t = &mut lt[k * n..(k + 1) * n];
            let f = 2.0 * c * w[k] / wt;
            for i in 0..n {
                t[i] = uj[k * n + i] - f * alpha[i] - ak[k * n + i] - wt * mr[k * n + i];
            }
            linalg::forward_solve(st.l, n, t);
        }
        let ra: Vec<f64> = (0..q).map(|k| dotp(rk(k), alpha)).collect();
        for k in 0..q {
            for l in k..q {
                // v_kᵀv_l, v_k = Ĵ̄_{:,k} − 2cω_k h − w Y^{(k)}s − w U R_k, term by term.
                let vv = self.mean_gram[k * q + l]
                    - 2.0 * c * (w[l] * st.hj[k] + w[k] * st.hj[l])
                    - (dotp(alpha, hkl(l, k)) + dotp(alpha, hkl(k, l)))
                    - wt * (dotp(rk(l), part(&uj, k, n)) + dotp(rk(k), part(&uj, l, n)))
                    + 4.0 * c * c * w[k] * w[l] * hh
                    + 4.0 * c * (w[k] * ra[l] + w[l] * ra[k])
                    + dotp(alpha, gakl(k, l))
                    + wt * (dotp(part(&ak, k, n), rk(l)) + dotp(part(&ak, l, n), rk(k)))
                    + wt * wt * dotp(rk(k), part(&mr, l, n));
                let tkt = dotp(part(&lt, k, n), part(&lt, l, n));
                let second =
                    if k == l { 2.0 * c * hh } else { 0.0 } + 2.0 * wt * dotp(rk(k), rk(l));
                let h = self.n as f64 * (2.0 * (vv - tkt) * inv_cp - second);
                hess[k * q + l] = h;
                hess[l * q + k] = h;
            }
        }
    }
}

impl SimplexObjective for SigmaGirlObjective {
    fn dim(&self) -> usize {
        self.q
    }

    fn value(&self, w: &[f64]) -> f64 {
        self.eval(w, None)
    }

    fn value_grad(&self, w: &[f64], grad: &mut [f64]) -> f64 {
        self.eval(w, Some(grad))
    }
}

#[inline]
fn dotp(a: &[f64], b: &[f64]) -> f64 {
    linalg::dot(a, b)
}

/// Block k (length n) of a [k][i] array.
#[inline]
fn part(v: &[f64], k: usize, n: usize) -> &[f64] {
    &v[k * n..(k + 1) * n]
}

/// B ω for q×q B.
fn matvec(b: &[f64], w: &[f64], q: usize) -> Vec<f64> {
    (0..q).map(|k| dotp(&b[k * q..(k + 1) * q], w)).collect()
}

/// M ω for r×c row-major M.
fn matvec_rect(m: &[f64], w: &[f64], r: usize, c: usize) -> Vec<f64> {
    (0..r).map(|u| dotp(&m[u * c..(u + 1) * c], w)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng;
    use crate::girl::covariance::{self, CovarianceKind};
    use crate::gradient::Jacobians;

    fn random_jacobians(n: usize, d: usize, q: usize, seed: u64) -> Jacobians {
        let mut r = rng::seeded(seed);
        let data: Vec<f64> = (0..n * d * q)
            .map(|_| rng::uniform(&mut r) * 2.0 - 1.0)
            .collect();
        Jacobians::new("test", n, d, q, data).unwrap()
    }

    /// The paper's formula, literally: Σ̂ formed as a p×p matrix, (ω⊗I)ᵀ(Σ̂/n)(ω⊗I) formed,
    /// inverted by a dense solve.
    fn naive(jac: &Jacobians, cov: &covariance::Covariance, w: &[f64]) -> f64 {
        let (n, d, q) = (jac.n_episodes(), jac.n_params(), jac.n_features());
        let p = d * q;
        let c = covariance::centre(jac);
        let x = |i: usize, r: usize| c.centred[i * p + (r % d) * q + r / d]; // vec order v·d+u
        let mut sig = vec![0.0; p * p];
        for r in 0..p {
            for s in 0..p {
                let mut v = (0..n).map(|i| x(i, r) * x(i, s)).sum::<f64>() * cov.w;
                if r == s {
                    v += cov.c
                        + if cov.diag.is_empty() {
                            0.0
                        } else {
                            cov.diag[r]
                        };
                }
                sig[r * p + s] = v / n as f64;
            }
        }
        // K = ω⊗I_d is p×d: K[v·d+u][u'] = ω_v δ_uu'.
        let mut a = vec![0.0; d * d];
        for u in 0..d {
            for u2 in 0..d {
                let mut s = 0.0;
                for v in 0..q {
                    for v2 in 0..q {
                        s += w[v] * w[v2] * sig[(v * d + u) * p + v2 * d + u2];
                    }
                }
                a[u * d + u2] = s;
            }
        }
        let g: Vec<f64> = (0..d)
            .map(|u| (0..q).map(|v| c.mean[u * q + v] * w[v]).sum())
            .collect();
        let mut l = a.clone();
        crate::base::linalg::cholesky(&mut l, d).unwrap();
        let mut h = g.clone();
        crate::base::linalg::cholesky_solve(&l, d, &mut h);
        g.iter().zip(&h).map(|(a, b)| a * b).sum()
    }

    #[test]
    fn every_path_equals_the_kronecker_formula() {
        let kinds = [
            CovarianceKind::LedoitWolfDiag,
            CovarianceKind::LedoitWolf,
            CovarianceKind::Authors,
            CovarianceKind::Sample,
            CovarianceKind::Diag,
            CovarianceKind::Identity,
        ];
        // (n, d): n < d takes the low-rank path for shrinkage kinds, n > d the dense one.
        for &(n, d) in &[(5usize, 9usize), (30, 4)] {
            let jac = random_jacobians(n, d, 3, n as u64);
            let cen = covariance::centre(&jac);
            for &kind in &kinds {
                let cov = match covariance::estimate(&jac, &cen, kind, "t") {
                    Ok(c) => c,
                    Err(_) => {
                        assert!(kind == CovarianceKind::Sample && n - 1 < d);
                        continue;
                    }
                };
                let obj = SigmaGirlObjective::new(n, d, 3, &cen, &cov);
                for w in [[0.2, 0.3, 0.5], [1.0, 0.0, 0.0], [0.05, 0.9, 0.05]] {
                    let f = obj.value(&w);
                    let r = naive(&jac, &cov, &w);
                    assert!(
                        (f - r).abs() <= 1e-9 * r.abs().max(1e-12),
                        "{kind:?} n={n} d={d} {} f={f} naive={r}",
                        obj.path_name()
                    );
                }
            }
        }
    }

    #[test]
    fn hessian_matches_central_differences_of_the_gradient() {
        // n < d: the low-rank path, the one with an analytic Hessian.
        for (n, d, q, seed) in [(6usize, 10usize, 3usize, 3u64), (8, 20, 4, 5), (5, 9, 2, 9)] {
            let jac = random_jacobians(n, d, q, seed);
            let cen = covariance::centre(&jac);
            for kind in [CovarianceKind::LedoitWolf, CovarianceKind::Authors] {
                let cov = covariance::estimate(&jac, &cen, kind, "t").unwrap();
                let obj = SigmaGirlObjective::new(n, d, q, &cen, &cov);
                assert!(obj.has_hessian(), "{}", obj.path_name());
                let mut r = rng::seeded(seed + 100);
                for _ in 0..4 {
                    let mut w: Vec<f64> = (0..q).map(|_| 0.05 + rng::uniform(&mut r)).collect();
                    let sum: f64 = w.iter().sum();
                    w.iter_mut().for_each(|x| *x /= sum);
                    let mut g = vec![0.0; q];
                    let mut hs = vec![f64::NAN; q * q];
                    let v = obj.value_grad_hess(&w, &mut g, &mut hs);
                    // Value and gradient: the bits of value_grad.
                    let mut g2 = vec![0.0; q];
                    assert_eq!(v.to_bits(), obj.value_grad(&w, &mut g2).to_bits());
                    assert_eq!(g, g2);
                    let scale = hs.iter().map(|x| x.abs()).fold(0.0, f64::max).max(1e-12);
                    for l in 0..q {
                        let h = 1e-6;
                        let (mut wp, mut wm) = (w.clone(), w.clone());
                        wp[l] += h;
                        wm[l] -= h;
                        let (mut gp, mut gm) = (vec![0.0; q], vec![0.0; q]);
                        obj.value_grad(&wp, &mut gp);
                        obj.value_grad(&wm, &mut gm);
                        for k in 0..q {
                            let fd = (gp[k] - gm[k]) / (2.0 * h);
                            assert!(
                                (fd - hs[k * q + l]).abs() <= 1e-5 * scale,
                                "{kind:?} n={n} d={d} q={q} ({k},{l}): analytic {} vs fd {fd}",
                                hs[k * q + l]
                            );
                        }
                    }
                    // ∇f is homogeneous of degree −1: ∇²f ω = −∇f.
                    for k in 0..q {
                        let hw: f64 = (0..q).map(|l| hs[k * q + l] * w[l]).sum();
                        assert!(
                            (hw + g[k]).abs() <= 1e-7 * scale,
                            "{kind:?} k={k}: {hw} vs {}",
                            -g[k]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn avx2_and_portable_evaluations_are_the_same_bits() {
        for &(n, d) in &[(6usize, 10usize), (25, 3)] {
            let jac = random_jacobians(n, d, 3, 40 + n as u64);
            let cen = covariance::centre(&jac);
            for kind in [CovarianceKind::LedoitWolf, CovarianceKind::Diag] {
                let cov = covariance::estimate(&jac, &cen, kind, "t").unwrap();
                let obj = SigmaGirlObjective::new(n, d, 3, &cen, &cov);
                let w = [0.3, 0.45, 0.25];
                let (mut g1, mut h1) = ([0.0; 3], [0.0; 9]);
                let (mut g2, mut h2) = ([0.0; 3], [0.0; 9]);
                let v1 = obj.eval_with::<linalg::Portable>(&w, Some(&mut g1), Some(&mut h1));
                let v2 = obj.eval_full(&w, Some(&mut g2), Some(&mut h2));
                assert_eq!(v1.to_bits(), v2.to_bits());
                assert_eq!(g1.map(f64::to_bits), g2.map(f64::to_bits));
                assert_eq!(h1.map(f64::to_bits), h2.map(f64::to_bits));
            }
        }
    }

    #[test]
    fn gradient_matches_central_differences() {
        for &(n, d) in &[(6usize, 10usize), (25, 3)] {
            let jac = random_jacobians(n, d, 3, 7 + n as u64);
            let cen = covariance::centre(&jac);
            for kind in [
                CovarianceKind::LedoitWolf,
                CovarianceKind::Diag,
                CovarianceKind::Identity,
            ] {
                let cov = covariance::estimate(&jac, &cen, kind, "t").unwrap();
                let obj = SigmaGirlObjective::new(n, d, 3, &cen, &cov);
                let w = [0.3, 0.45, 0.25];
                let mut g = [0.0; 3];
                obj.value_grad(&w, &mut g);
                for k in 0..3 {
                    let h = 1e-6;
                    let mut wp = w;
                    let mut wm = w;
                    wp[k] += h;
                    wm[k] -= h;
                    let fd = (obj.value(&wp) - obj.value(&wm)) / (2.0 * h);
                    assert!(
                        (fd - g[k]).abs() <= 1e-5 * (1.0 + fd.abs()),
                        "{kind:?} {} k={k}: analytic {} vs fd {fd}",
                        obj.path_name(),
                        g[k]
                    );
                }
                // Scale invariance: ∇f ⟂ ω.
                let dot: f64 = g.iter().zip(&w).map(|(a, b)| a * b).sum();
                assert!(dot.abs() <= 1e-8 * g.iter().map(|x| x.abs()).sum::<f64>().max(1.0));
            }
        }
    }
}
