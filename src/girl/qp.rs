//! GIRL as a convex quadratic programme, solved with clarabel:
//!
//! ```text
//! min_ω ‖Ĵ̄ω‖²  s.t.  Σ ω = 1, ω ≥ 0
//! ```
//!
//! i.e. ½ωᵀPω with P = 2Ĵ̄ᵀĴ̄ (q×q, positive semidefinite), one equality (zero cone) and q
//! nonnegativity constraints (nonnegative cone, written −ω + s = 0, s ≥ 0).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT, SolverStatus, ZeroConeT,
};

use crate::error::{Error, Result};

/// The GIRL QP's answer.
#[derive(Clone, Debug, PartialEq)]
pub struct QpSolution {
    pub weights: Vec<f64>,
    /// ‖Ĵ̄ω‖² at the answer.
    pub objective: f64,
    /// clarabel's status, as text.
    pub status: String,
}

/// Solves min ‖Ĵ̄ω‖² on the simplex given the q×q Gram matrix Ĵ̄ᵀĴ̄ (row-major).
pub fn solve_girl_qp(gram: &[f64], q: usize) -> Result<QpSolution> {
    // Upper triangle of P = 2·gram, column by column (CSC).
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..q {
        for i in 0..=j {
            rowval.push(i);
            nzval.push(2.0 * gram[i * q + j]);
        }
        colptr.push(rowval.len());
    }
    let p = CscMatrix::new(q, q, colptr, rowval, nzval);
    let c = vec![0.0; q];
    // A = [1ᵀ; −I], b = [1; 0].
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for j in 0..q {
        rowval.push(0);
        nzval.push(1.0);
        rowval.push(1 + j);
        nzval.push(-1.0);
        colptr.push(rowval.len());
    }
    let a = CscMatrix::new(q + 1, q, colptr, rowval, nzval);
    let mut b = vec![0.0; q + 1];
    b[0] = 1.0;
    let cones = [ZeroConeT(1), NonnegativeConeT(q)];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .tol_gap_abs(1e-12)
        .tol_gap_rel(1e-12)
        .tol_feas(1e-12)
        .build()
        .map_err(|e| Error::Degenerate(format!("GIRL QP solver settings: {e}")))?;
    let mut solver = DefaultSolver::new(&p, &c, &a, &b, &cones, settings)
        .map_err(|e| Error::Degenerate(format!("GIRL QP setup: {e}")))?;
    solver.solve();
    let status = solver.solution.status;
    let ok = matches!(status, SolverStatus::Solved | SolverStatus::AlmostSolved);
    if !ok {
        return Err(Error::Degenerate(format!(
            "GIRL QP: clarabel returned {status:?}"
        )));
    }
    // Clean tiny negative entries from the interior-point answer and renormalise.
    let mut w: Vec<f64> = solver.solution.x.iter().map(|x| x.max(0.0)).collect();
    let s: f64 = w.iter().sum();
    w.iter_mut().for_each(|x| *x /= s);
    let objective = (0..q)
        .map(|i| (0..q).map(|j| w[i] * gram[i * q + j] * w[j]).sum::<f64>())
        .sum();
    Ok(QpSolution {
        weights: w,
        objective,
        status: format!("{status:?}"),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn qp_finds_the_null_direction_on_the_simplex() {
        // Ĵ̄ = [[1, −1, 0], [0, 0, 1]] has null vector (0.5, 0.5, 0) on the simplex.
        let j = [1.0, -1.0, 0.0, 0.0, 0.0, 1.0];
        let mut gram = vec![0.0; 9];
        for k in 0..3 {
            for l in 0..3 {
                gram[k * 3 + l] = (0..2).map(|u| j[u * 3 + k] * j[u * 3 + l]).sum();
            }
        }
        let s = solve_girl_qp(&gram, 3).unwrap();
        assert!((s.weights[0] - 0.5).abs() < 1e-6, "{:?}", s.weights);
        assert!((s.weights[1] - 0.5).abs() < 1e-6);
        assert!(s.weights[2].abs() < 1e-6);
        assert!(s.objective < 1e-10);
    }
}
