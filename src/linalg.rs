//! Small dense kernels for the hot paths.
//!
//! The Σ-GIRL objective is evaluated thousands of times per solve on matrices of order ≤ a few
//! hundred (usually 3–60), where call overhead dominates; these loops are plain row-major
//! `&[f64]` code. Decompositions for diagnostics (SVD, eigenvalues) use faer.

/// Dot product with four accumulators: vectorises, and its summation order is fixed, so the
/// result is the same on every run.
#[inline]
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

/// In-place Cholesky factorisation A = L Lᵀ of a symmetric positive-definite n×n row-major
/// matrix; only the lower triangle is read, and L overwrites it (the strict upper triangle is
/// left untouched). Returns `Err(k)` when the leading minor of order k+1 is not positive
/// (pivot ≤ `tiny`·max diagonal), i.e. the matrix is singular or indefinite to working accuracy;
/// the matrix is then partly overwritten (rows ≥ k as well as rows < k).
pub fn cholesky(a: &mut [f64], n: usize) -> Result<(), usize> {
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
            for row_i in block.chunks_exact_mut(n) {
                let s = row_i[j] - dot(&row_i[..j], head);
                row_i[j] = s / ljj;
            }
        }
        for r in 0..rows {
            let i = i0 + r;
            let (done, rest) = block.split_at_mut(r * n);
            let row_i = &mut rest[..n];
            for j in i0..i {
                let row_j = &done[(j - i0) * n..(j - i0) * n + j + 1];
                let s = row_i[j] - dot(&row_i[..j], &row_j[..j]);
                row_i[j] = s / row_j[j];
            }
            let d = row_i[i] - dot(&row_i[..i], &row_i[..i]);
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
const CHOL_BLOCK: usize = 4;

/// Solves L y = b in place (forward substitution) with the factor from [`cholesky`].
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
    fn cholesky_reports_a_singular_matrix() {
        let mut a = vec![1.0, 1.0, 1.0, 1.0];
        assert_eq!(cholesky(&mut a, 2), Err(1));
    }
}
