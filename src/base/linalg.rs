//! Small dense kernels for the hot paths.
//!
//! The Σ-GIRL objective is evaluated thousands of times per solve on matrices of order ≤ a few
//! hundred (usually 3–60), where call overhead dominates; these loops are plain row-major
//! `&[f64]` code. Decompositions for diagnostics (SVD, eigenvalues) use faer.
//!
//! **Wider vectors, same bits.** The hot kernels ([`cholesky`], and the Σ-GIRL evaluation that
//! calls [`dot`] in its loops) are compiled twice on x86-64: for the baseline target (SSE2) and
//! with AVX2, chosen at run time by [`avx2`]. Each operation is the same IEEE add, multiply,
//! divide or square root in the same order — Rust never contracts a multiply and an add into an
//! FMA, nor reassociates a sum, and AVX2 alone enables no FMA — so both builds give the same
//! bits (tested); AVX2 only does four of [`dot`]'s accumulators in one instruction instead of
//! two.

/// True when the CPU has AVX2 (x86-64; cached by std after the first call).
#[inline]
pub fn avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Dot product with four accumulators: vectorises, and its summation order is fixed, so the
/// result is the same on every run.
#[inline(always)]
pub fn dot(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    let (a, b) = (&a[..n], &b[..n]);
    let mut acc = [0.0f64; 4];
    let split = n - n % 4;
    for (x, y) in a[..split].chunks_exact(4).zip(b[..split].chunks_exact(4)) {
        for k in 0..4 {
            acc[k] += x[k] * y[k];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in a[split..].iter().zip(&b[split..]) {
        s += x * y;
    }
    s
}

/// Four dot products with one right-hand side, `[dot(a0, b), dot(a1, b), dot(a2, b), dot(a3,
/// b)]` bit for bit (each in [`dot`]'s order), computed together: `b` is loaded once per chunk
/// and the four chains overlap. The four `a`s must be as long as `b`.
#[inline(always)]
pub fn dot4(a: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
    let n = b.len();
    let a = a.map(|x| &x[..n]);
    let mut acc = [[0.0f64; 4]; 4];
    let split = n - n % 4;
    for c in (0..split).step_by(4) {
        let y = &b[c..c + 4];
        for r in 0..4 {
            let x = &a[r][c..c + 4];
            for k in 0..4 {
                acc[r][k] += x[k] * y[k];
            }
        }
    }
    let mut out = [0.0; 4];
    for r in 0..4 {
        let mut s = (acc[r][0] + acc[r][1]) + (acc[r][2] + acc[r][3]);
        for (x, y) in a[r][split..].iter().zip(&b[split..]) {
            s += x * y;
        }
        out[r] = s;
    }
    out
}

/// The dot kernels a hot loop is instantiated with: [`Portable`] (the plain loops above) or,
/// on x86-64, `Avx2` (the same operations written with 256-bit intrinsics, lane k holding
/// accumulator k — the same bits).
pub(crate) trait Dots {
    fn dot(a: &[f64], b: &[f64]) -> f64;
    fn dot4(a: [&[f64]; 4], b: &[f64]) -> [f64; 4];
    /// (x_r − d_r) / y for r = 0..4, each the IEEE subtraction and division.
    fn sub_div4(x: [f64; 4], d: [f64; 4], y: f64) -> [f64; 4];
    /// [`cholesky`] with these kernels.
    fn cholesky(a: &mut [f64], n: usize) -> Result<(), usize>;
    /// [`gemv`] with these kernels.
    fn gemv(a: &[f64], x: &[f64], out: &mut [f64]);
}

/// [`dot`] and [`dot4`] as written.
pub(crate) struct Portable;

impl Dots for Portable {
    #[inline(always)]
    fn dot(a: &[f64], b: &[f64]) -> f64 {
        dot(a, b)
    }
    #[inline(always)]
    fn dot4(a: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
        dot4(a, b)
    }
    #[inline(always)]
    fn sub_div4(x: [f64; 4], d: [f64; 4], y: f64) -> [f64; 4] {
        [0, 1, 2, 3].map(|r| (x[r] - d[r]) / y)
    }
    fn cholesky(a: &mut [f64], n: usize) -> Result<(), usize> {
        cholesky_with::<Portable>(a, n)
    }
    fn gemv(a: &[f64], x: &[f64], out: &mut [f64]) {
        gemv_with::<Portable>(a, x, out)
    }
}

/// [`dot`] and [`dot4`] in AVX intrinsics; only used inside functions compiled with AVX2,
/// reached after [`avx2`] said yes.
#[cfg(target_arch = "x86_64")]
pub(crate) struct Avx2;

#[cfg(target_arch = "x86_64")]
impl Dots for Avx2 {
    #[inline(always)]
    fn dot(a: &[f64], b: &[f64]) -> f64 {
        // SAFETY: Avx2 is only instantiated in #[target_feature(enable = "avx2")] functions,
        // which run only after `avx2()` confirmed the CPU has it.
        unsafe { avx::dot(a, b) }
    }
    #[inline(always)]
    fn dot4(a: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
        // SAFETY: as for `dot`.
        unsafe { avx::dot4(a, b) }
    }
    #[inline(always)]
    fn sub_div4(x: [f64; 4], d: [f64; 4], y: f64) -> [f64; 4] {
        // SAFETY: as for `dot`.
        unsafe { avx::sub_div4(x, d, y) }
    }
    #[inline(always)]
    fn cholesky(a: &mut [f64], n: usize) -> Result<(), usize> {
        // SAFETY: as for `dot`.
        unsafe { cholesky_avx2(a, n) }
    }
    #[inline(always)]
    fn gemv(a: &[f64], x: &[f64], out: &mut [f64]) {
        // SAFETY: as for `dot`.
        unsafe { gemv_avx2(a, x, out) }
    }
}

#[cfg(target_arch = "x86_64")]
mod avx {
    use std::arch::x86_64::{
        __m256d, _mm256_add_pd, _mm256_div_pd, _mm256_loadu_pd, _mm256_mul_pd, _mm256_set1_pd,
        _mm256_setzero_pd, _mm256_storeu_pd, _mm256_sub_pd,
    };

    /// Four (x − d)/y in one subtraction and one division instruction (a division unit takes
    /// four lanes in about the time of two scalar ones).
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn sub_div4(x: [f64; 4], d: [f64; 4], y: f64) -> [f64; 4] {
        let mut out = [0.0f64; 4];
        // SAFETY: every array has 4 lanes.
        unsafe {
            let v = _mm256_sub_pd(_mm256_loadu_pd(x.as_ptr()), _mm256_loadu_pd(d.as_ptr()));
            _mm256_storeu_pd(out.as_mut_ptr(), _mm256_div_pd(v, _mm256_set1_pd(y)));
        }
        out
    }

    /// (l0 + l1) + (l2 + l3) of the lanes, then the tail in order: [`super::dot`]'s ending.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn finish(acc: __m256d, a: &[f64], b: &[f64], split: usize) -> f64 {
        let mut l = [0.0f64; 4];
        // SAFETY: `l` has 4 lanes.
        unsafe { _mm256_storeu_pd(l.as_mut_ptr(), acc) };
        let mut s = (l[0] + l[1]) + (l[2] + l[3]);
        for (x, y) in a[split..].iter().zip(&b[split..]) {
            s += x * y;
        }
        s
    }

    /// [`super::dot`], lane k accumulating the products of index ≡ k (mod 4).
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn dot(a: &[f64], b: &[f64]) -> f64 {
        let n = a.len().min(b.len());
        let (a, b) = (&a[..n], &b[..n]);
        let split = n - n % 4;
        let mut acc = _mm256_setzero_pd();
        let mut c = 0;
        while c < split {
            // SAFETY: c + 4 ≤ split ≤ n = len of a and b.
            let (x, y) = unsafe {
                (
                    _mm256_loadu_pd(a.as_ptr().add(c)),
                    _mm256_loadu_pd(b.as_ptr().add(c)),
                )
            };
            acc = _mm256_add_pd(acc, _mm256_mul_pd(x, y));
            c += 4;
        }
        finish(acc, a, b, split)
    }

    /// [`super::dot4`] likewise.
    #[inline]
    #[target_feature(enable = "avx2")]
    pub(super) fn dot4(a: [&[f64]; 4], b: &[f64]) -> [f64; 4] {
        let n = b.len();
        let a = [&a[0][..n], &a[1][..n], &a[2][..n], &a[3][..n]];
        let split = n - n % 4;
        let mut acc = [_mm256_setzero_pd(); 4];
        let mut c = 0;
        while c < split {
            // SAFETY: c + 4 ≤ split ≤ n, the length of b and of every a[r].
            unsafe {
                let y = _mm256_loadu_pd(b.as_ptr().add(c));
                for r in 0..4 {
                    let x = _mm256_loadu_pd(a[r].as_ptr().add(c));
                    acc[r] = _mm256_add_pd(acc[r], _mm256_mul_pd(x, y));
                }
            }
            c += 4;
        }
        let mut out = [0.0; 4];
        for r in 0..4 {
            out[r] = finish(acc[r], a[r], b, split);
        }
        out
    }
}

/// `out[i] = dot(row i of a, x)` for the rows×x.len() row-major `a`, bit for bit, four rows at a
/// time (AVX2 where the CPU has it, the same bits).
pub fn gemv(a: &[f64], x: &[f64], out: &mut [f64]) {
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { gemv_avx2(a, x, out) };
    }
    gemv_with::<Portable>(a, x, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn gemv_avx2(a: &[f64], x: &[f64], out: &mut [f64]) {
    gemv_with::<Avx2>(a, x, out)
}

#[inline(always)]
fn gemv_with<D: Dots>(a: &[f64], x: &[f64], out: &mut [f64]) {
    let c = x.len();
    let rows = out.len();
    debug_assert!(a.len() >= rows * c);
    let row = |i: usize| &a[i * c..(i + 1) * c];
    let mut i = 0;
    while i + 4 <= rows {
        let d = D::dot4([row(i), row(i + 1), row(i + 2), row(i + 3)], x);
        out[i..i + 4].copy_from_slice(&d);
        i += 4;
    }
    for k in i..rows {
        out[k] = D::dot(row(k), x);
    }
}

/// In-place Cholesky factorisation A = L Lᵀ of a symmetric positive-definite n×n row-major
/// matrix; only the lower triangle is read, and L overwrites it (the strict upper triangle is
/// left untouched). Returns `Err(k)` when the leading minor of order k+1 is not positive
/// (pivot ≤ `tiny`·max diagonal), i.e. the matrix is singular or indefinite to working accuracy;
/// the matrix is then partly overwritten (rows ≥ k as well as rows < k).
pub fn cholesky(a: &mut [f64], n: usize) -> Result<(), usize> {
    #[cfg(target_arch = "x86_64")]
    if avx2() {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { cholesky_avx2(a, n) };
    }
    cholesky_with::<Portable>(a, n)
}

/// [`cholesky`] compiled with AVX2 (the same operations in the same order, so the same bits).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn cholesky_avx2(a: &mut [f64], n: usize) -> Result<(), usize> {
    cholesky_with::<Avx2>(a, n)
}

/// [`cholesky`] with the dot kernels `D`.
#[inline(always)]
fn cholesky_with<D: Dots>(a: &mut [f64], n: usize) -> Result<(), usize> {
    debug_assert_eq!(a.len(), n * n);
    let max_diag = (0..n).map(|i| a[i * n + i].abs()).fold(0.0, f64::max);
    let tiny = max_diag * 1e-14;
    // Cholesky–Banachiewicz, row by row: L_ij = (A_ij − Σ_{k<j} L_ik L_jk) / L_jj, each entry
    // with the same `dot` as the plain row-by-row loop (so the same bits). Rows are taken
    // CHOL_BLOCK at a time: their entries left of the block depend only on finished rows, so
    // the block's rows are computed together, independent chains the CPU overlaps (the plain
    // loop waits on every division).
    let mut i0 = 0;
    while i0 < n {
        let rows = CHOL_BLOCK.min(n - i0);
        let (upper, lower) = a.split_at_mut(i0 * n);
        let block = &mut lower[..rows * n];
        for j in 0..i0 {
            let row_j = &upper[j * n..j * n + j + 1];
            let (head, ljj) = (&row_j[..j], row_j[j]);
            let mut r = 0;
            while r + 4 <= rows {
                let quad = &mut block[r * n..(r + 4) * n];
                let (r0, rest) = quad.split_at_mut(n);
                let (r1, rest) = rest.split_at_mut(n);
                let (r2, r3) = rest.split_at_mut(n);
                let d = D::dot4([&r0[..j], &r1[..j], &r2[..j], &r3[..j]], head);
                let v = D::sub_div4([r0[j], r1[j], r2[j], r3[j]], d, ljj);
                (r0[j], r1[j], r2[j], r3[j]) = (v[0], v[1], v[2], v[3]);
                r += 4;
            }
            for row_i in block[r * n..].chunks_exact_mut(n) {
                let s = row_i[j] - D::dot(&row_i[..j], head);
                row_i[j] = s / ljj;
            }
        }
        for r in 0..rows {
            let i = i0 + r;
            let (done, rest) = block.split_at_mut(r * n);
            let row_i = &mut rest[..n];
            for j in i0..i {
                let row_j = &done[(j - i0) * n..(j - i0) * n + j + 1];
                let s = row_i[j] - D::dot(&row_i[..j], &row_j[..j]);
                row_i[j] = s / row_j[j];
            }
            let d = row_i[i] - D::dot(&row_i[..i], &row_i[..i]);
            if d <= tiny || !d.is_finite() {
                return Err(i);
            }
            row_i[i] = d.sqrt();
        }
        i0 += rows;
    }
    Ok(())
}

/// Rows factored together by [`cholesky`].
const CHOL_BLOCK: usize = 8;

/// Solves L y = b in place (forward substitution) with the factor from [`cholesky`].
#[inline]
pub fn forward_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in 0..n {
        let s = b[i] - dot(&l[i * n..i * n + i], &b[..i]);
        b[i] = s / l[i * n + i];
    }
}

/// Solves Lᵀ x = y in place (back substitution) with the factor from [`cholesky`].
pub fn backward_solve(l: &[f64], n: usize, b: &mut [f64]) {
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= l[k * n + i] * b[k];
        }
        b[i] = s / l[i * n + i];
    }
}

/// Solves A x = b in place given the Cholesky factor of A.
pub fn cholesky_solve(l: &[f64], n: usize, b: &mut [f64]) {
    forward_solve(l, n, b);
    backward_solve(l, n, b);
}

/// log det A from its Cholesky factor: 2 Σ log L_ii.
pub fn cholesky_logdet(l: &[f64], n: usize) -> f64 {
    (0..n).map(|i| l[i * n + i].ln()).sum::<f64>() * 2.0
}

/// Singular values of a row-major r×c matrix, nonincreasing (faer SVD).
pub fn singular_values(a: &[f64], r: usize, c: usize) -> Vec<f64> {
    let m = faer::Mat::<f64>::from_fn(r, c, |i, j| a[i * c + j]);
    m.singular_values().unwrap_or_default()
}

/// Eigenvalues of a symmetric row-major n×n matrix, nondecreasing (faer).
pub fn symmetric_eigenvalues(a: &[f64], n: usize) -> Vec<f64> {
    let m = faer::Mat::<f64>::from_fn(n, n, |i, j| a[i * n + j]);
    m.self_adjoint_eigenvalues(faer::Side::Lower)
        .unwrap_or_default()
}

/// Eigen-decomposition of a symmetric row-major n×n matrix (faer's self-adjoint solver, lower
/// triangle read): (eigenvalues nondecreasing, eigenvectors as the columns of a row-major n×n
/// matrix, column k for eigenvalue k). Each eigenvector is normalised to unit length with its
/// largest-magnitude component positive (the first such on ties), so the result does not depend
/// on the solver's sign convention. Empty vectors when the solver fails (non-finite input).
pub fn symmetric_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let m = faer::Mat::<f64>::from_fn(n, n, |i, j| a[i * n + j]);
    let Ok(evd) = m.self_adjoint_eigen(faer::Side::Lower) else {
        return (Vec::new(), Vec::new());
    };
    let (u, s) = (evd.U(), evd.S().column_vector());
    let values: Vec<f64> = (0..n).map(|k| s[k]).collect();
    let mut vectors = vec![0.0; n * n];
    for k in 0..n {
        let big = (0..n).fold(0, |b, i| {
            if u[(i, k)].abs() > u[(b, k)].abs() {
                i
            } else {
                b
            }
        });
        let sign = if u[(big, k)] < 0.0 { -1.0 } else { 1.0 };
        for i in 0..n {
            vectors[i * n + k] = sign * u[(i, k)];
        }
    }
    (values, vectors)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_a_spd_system() {
        // A = M Mᵀ + I for a fixed M.
        let m = [1.0, 2.0, 0.5, -1.0, 0.3, 2.0, 0.0, 1.0, -0.7];
        let n = 3;
        let mut a = vec![0.0; 9];
        for i in 0..n {
            for j in 0..n {
                a[i * n + j] = (0..n).map(|k| m[i * n + k] * m[j * n + k]).sum::<f64>()
                    + if i == j { 1.0 } else { 0.0 };
            }
        }
        let x_true = [0.3, -1.2, 2.5];
        let mut b: Vec<f64> = (0..n)
            .map(|i| (0..n).map(|j| a[i * n + j] * x_true[j]).sum())
            .collect();
        let mut l = a.clone();
        cholesky(&mut l, n).unwrap();
        cholesky_solve(&l, n, &mut b);
        for (x, t) in b.iter().zip(x_true) {
            assert!((x - t).abs() < 1e-12);
        }
        let eig = symmetric_eigenvalues(&a, n);
        let logdet: f64 = eig.iter().map(|e| e.ln()).sum();
        assert!((cholesky_logdet(&l, n) - logdet).abs() < 1e-10);
    }

    #[test]
    fn symmetric_eigen_reconstructs_the_matrix_in_nondecreasing_order() {
        let a = [4.0, 1.0, -2.0, 1.0, 2.0, 0.5, -2.0, 0.5, -3.0];
        let n = 3;
        let (lam, v) = symmetric_eigen(&a, n);
        assert!(lam.windows(2).all(|w| w[0] <= w[1]), "{lam:?}");
        assert_eq!(lam, symmetric_eigenvalues(&a, n));
        for i in 0..n {
            for j in 0..n {
                let r: f64 = (0..n).map(|k| lam[k] * v[i * n + k] * v[j * n + k]).sum();
                assert!((r - a[i * n + j]).abs() < 1e-12, "({i}, {j}): {r}");
                let o: f64 = (0..n).map(|k| v[k * n + i] * v[k * n + j]).sum();
                assert!((o - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12);
            }
        }
        // Sign convention: the largest component of every eigenvector is positive.
        for k in 0..n {
            let col: Vec<f64> = (0..n).map(|i| v[i * n + k]).collect();
            let big = col
                .iter()
                .fold(0.0f64, |m, x| if x.abs() > m.abs() { *x } else { m });
            assert!(big > 0.0, "{col:?}");
        }
        let (lam, v) = symmetric_eigen(&[2.0, 0.0, 0.0, 1.0], 2);
        assert_eq!((lam, v), (vec![1.0, 2.0], vec![0.0, 1.0, 1.0, 0.0]));
    }

    #[test]
    fn dot4_is_four_dots_bit_for_bit() {
        let mut r = crate::base::rng::seeded(5);
        for n in 0..23 {
            let v: Vec<Vec<f64>> = (0..5)
                .map(|_| {
                    (0..n)
                        .map(|_| crate::base::rng::uniform(&mut r) - 0.5)
                        .collect()
                })
                .collect();
            let d = dot4([&v[0], &v[1], &v[2], &v[3]], &v[4]);
            for k in 0..4 {
                assert_eq!(
                    d[k].to_bits(),
                    dot(&v[k], &v[4]).to_bits(),
                    "n = {n}, k = {k}"
                );
            }
        }
    }

    #[test]
    #[cfg(target_arch = "x86_64")]
    fn the_avx2_kernels_are_the_portable_ones_bit_for_bit() {
        if !avx2() {
            return;
        }
        let mut r = crate::base::rng::seeded(6);
        for n in 0..23 {
            let v: Vec<Vec<f64>> = (0..5)
                .map(|_| {
                    (0..n)
                        .map(|_| crate::base::rng::uniform(&mut r) - 0.5)
                        .collect()
                })
                .collect();
            let d = Avx2::dot4([&v[0], &v[1], &v[2], &v[3]], &v[4]);
            for k in 0..4 {
                assert_eq!(
                    d[k].to_bits(),
                    dot(&v[k], &v[4]).to_bits(),
                    "n = {n}, k = {k}"
                );
                assert_eq!(
                    Avx2::dot(&v[k], &v[4]).to_bits(),
                    dot(&v[k], &v[4]).to_bits()
                );
            }
            if n >= 9 {
                let x = [v[0][0], v[0][1], v[0][2], v[0][3]];
                let d = [v[1][0], v[1][1], v[1][2], v[1][3]];
                let (a, p) = (
                    Avx2::sub_div4(x, d, v[2][0]),
                    Portable::sub_div4(x, d, v[2][0]),
                );
                assert_eq!(a.map(f64::to_bits), p.map(f64::to_bits));
            }
        }
    }

    #[test]
    fn cholesky_is_the_same_bits_with_and_without_avx2() {
        let mut r = crate::base::rng::seeded(11);
        for n in [1usize, 3, 4, 5, 8, 13, 50] {
            let m: Vec<f64> = (0..n * n)
                .map(|_| crate::base::rng::uniform(&mut r) - 0.5)
                .collect();
            let mut a = vec![0.0; n * n];
            for i in 0..n {
                for j in 0..n {
                    a[i * n + j] = dot(&m[i * n..(i + 1) * n], &m[j * n..(j + 1) * n])
                        + if i == j { 0.1 } else { 0.0 };
                }
            }
            let mut portable = a.clone();
            let mut chosen = a.clone();
            assert_eq!(cholesky_with::<Portable>(&mut portable, n), Ok(()));
            assert_eq!(cholesky(&mut chosen, n), Ok(()));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&portable), bits(&chosen), "n = {n}");
        }
    }

    #[test]
    fn cholesky_reports_a_singular_matrix() {
        let mut a = vec![1.0, 1.0, 1.0, 1.0];
        assert_eq!(cholesky(&mut a, 2), Err(1));
    }
}
