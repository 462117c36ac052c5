//! θ*(ω): the episodic fixed point (starts of θ_k → ascent → θ_{k+1}) from the starting operator,
//! then the Hessian, Jacobian and fresh-year checks at θ*, gathered in an [`OptimiserReport`].

use serde::{Deserialize, Serialize};

use super::ascent::ascend;
use super::check::{gpomdp_gradient, GpomdpCheck};
use super::objective::stencil;
use super::years::TrainingYears;
use super::{OptimiserSettings, Q};
use crate::como::operator::{Operator, N_PARAMS};
use crate::como::world::World;
use crate::error::Result;

/// How the ascent ended and what θ* looks like.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimiserReport {
    /// Quasi-Newton iterations run (over all fixed-point rounds).
    pub iterations: usize,
    /// Rounds of the episodic fixed point (starts of θ_k → ascent → θ_{k+1}).
    pub fixed_point_rounds: usize,
    /// ‖∇J‖ ≤ tolerance · SE(∇J) on the training years.
    pub converged: bool,
    /// Why the ascent stopped.
    pub stop: String,
    /// J at the start (training years).
    pub initial_return: f64,
    /// J(θ*) (training years).
    pub expected_return: f64,
    /// ψ̂(θ*) (training years).
    pub feature_expectations: [f64; Q],
    /// ∇J(θ*) on the training years (finite differences on CRN).
    pub gradient: Vec<f64>,
    /// ‖∇J(θ*)‖ on the training years.
    pub gradient_norm: f64,
    /// Its standard error from the spread over the training runs.
    pub gradient_standard_error: f64,
    /// Eigenvalues of the Hessian of J at θ*, nondecreasing (all < 0: a strict maximum).
    pub hessian_eigenvalues: Vec<f64>,
    /// Ĵ(θ*) (d×q, row-major) on the training years.
    pub jacobian: Vec<f64>,
    /// Singular values of Ĵ(θ*), nonincreasing.
    pub jacobian_singular_values: Vec<f64>,
    /// Finite-difference ∇J(θ*) on the fresh check years: norm and standard error.
    pub check_fd_norm: f64,
    pub check_fd_standard_error: f64,
    /// G(PO)MDP ∇J(θ*) on the fresh check years.
    pub check_gpomdp: GpomdpCheck,
    /// Fraction of training days on which the release function bound at θ*.
    pub bound_fraction: f64,
    /// Number of training episodes.
    pub n_episodes: usize,
}

/// A starting operator that keeps the lake in its range: r = q_{t−1} + 200 (h − 0.5) m³/s
/// under the default scaling.
pub fn initial_theta() -> [f64; N_PARAMS] {
    [400.0, 500.0, 0.0, 0.0, 0.0, -200.0]
}

/// θ*(ω) from `start` on the training years `years`; then the check on `check` (fresh years).
///
/// The ascent runs in episodic mode, as the IRL pipeline sees the data: every year is an episode
/// whose 1 January state is given (the G(PO)MDP estimator holds the start distribution fixed).
/// The starts are those θ itself reaches, so θ* is a fixed point: starts of θ_k → ascent → θ_{k+1},
/// until no component of θ moves by more than `fixed_point_tolerance` (m³/s).
pub fn optimise(
    world: &World,
    w: &[f64; Q],
    start: Operator,
    years: &TrainingYears,
    check: &TrainingYears,
    settings: &OptimiserSettings,
) -> Result<(Operator, OptimiserReport)> {
    let mut op = start;
    let mut iterations = 0;
    let mut initial_return = f64::NAN;
    let mut outer = 0;
    let mut last = None;
    while outer < settings.fixed_point_iterations.max(1) {
        outer += 1;
        let episodic = years.with_starts_of(world, &op);
        let (next, st, it, stop, j0) = ascend(world, w, op.clone(), &episodic, settings);
        if outer == 1 {
            initial_return = j0;
        }
        iterations += it;
        let change = (0..N_PARAMS).fold(0.0f64, |m, u| m.max((next.theta[u] - op.theta[u]).abs()));
        op = next;
        last = Some((st, stop, episodic));
        if change <= settings.fixed_point_tolerance {
            break;
        }
    }
    let (st, stop, years) = last.expect("at least one round");
    let years = &years;
    let check = &check.with_starts_of(world, &op);
    // The Hessian at θ*: a strict maximum when it is negative definite.
    let at_optimum = stencil(world, &op, w, years, settings, true);
    let hessian_eigenvalues =
        crate::base::linalg::symmetric_eigenvalues(&at_optimum.hessian, N_PARAMS);
    let converged = st.gradient_norm <= settings.tolerance * st.gradient_standard_error;
    let fresh = stencil(world, &op, w, check, settings, false);
    let check_gpomdp = gpomdp_gradient(world, &op, w, check, settings.gamma)?;
    let report = OptimiserReport {
        iterations,
        fixed_point_rounds: outer,
        converged,
        stop,
        initial_return,
        expected_return: st.value,
        feature_expectations: st.psi,
        jacobian_singular_values: crate::base::linalg::singular_values(&st.jacobian, N_PARAMS, Q),
        jacobian: st.jacobian.clone(),
        gradient_norm: st.gradient_norm,
        gradient_standard_error: st.gradient_standard_error,
        gradient: st.gradient.clone(),
        hessian_eigenvalues,
        check_fd_norm: fresh.gradient_norm,
        check_fd_standard_error: fresh.gradient_standard_error,
        check_gpomdp,
        bound_fraction: st.bound_fraction,
        n_episodes: years.n_episodes(),
    };
    Ok((op, report))
}
