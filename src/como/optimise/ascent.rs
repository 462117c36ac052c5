//! The ascent on fixed training years: saddle-free Newton from the Hessian's eigen-decomposition,
//! BFGS updates of the inverse curvature, a capped step and Armijo backtracking.

use super::objective::{objective, stencil, Stencil};
use super::years::TrainingYears;
use super::{OptimiserSettings, Q};
use crate::como::operator::{Operator, N_PARAMS};
use crate::como::world::World;

/// The saddle-free inverse Σ_k v_k v_kᵀ / max(|λ_k|, floor) of a symmetric d×d matrix H (for
/// the Hessian of J: a positive-definite M with M∇J an ascent direction; equal to (−H)⁻¹ where
/// H is negative definite).
fn saddle_free_inverse(hessian: &[f64], d: usize) -> Vec<f64> {
    let (lam, vecs) = crate::base::linalg::symmetric_eigen(hessian, d);
    let lmax = lam.iter().fold(0.0f64, |m, l| m.max(l.abs()));
    let floor = (1e-8 * lmax).max(1e-12);
    let mut m = vec![0.0; d * d];
    for k in 0..d {
        let inv = 1.0 / lam[k].abs().max(floor);
        for i in 0..d {
            for j in 0..d {
                m[i * d + j] += inv * vecs[i * d + k] * vecs[j * d + k];
            }
        }
    }
    m
}

/// BFGS update of the inverse curvature M of f = −J with the step s = Δθ and y = −Δ∇J:
/// M ← (I − ρsyᵀ) M (I − ρysᵀ) + ρssᵀ, ρ = 1/(yᵀs); skipped unless yᵀs > 0.
fn bfgs_update(m: &mut [f64], s: &[f64], y: &[f64]) {
    let d = s.len();
    let ys: f64 = y.iter().zip(s).map(|(a, b)| a * b).sum();
    if !(ys
        > 1e-12
            * (s.iter().map(|x| x * x).sum::<f64>() * y.iter().map(|x| x * x).sum::<f64>()).sqrt())
    {
        return;
    }
    let rho = 1.0 / ys;
    let my: Vec<f64> = (0..d)
        .map(|i| (0..d).map(|j| m[i * d + j] * y[j]).sum())
        .collect();
    let ymy: f64 = y.iter().zip(&my).map(|(a, b)| a * b).sum();
    for i in 0..d {
        for j in 0..d {
            m[i * d + j] +=
                -rho * (my[i] * s[j] + s[i] * my[j]) + (rho * rho * ymy + rho) * s[i] * s[j];
        }
    }
}

/// The quasi-Newton ascent on fixed training years: (θ, stencil at θ, iterations, why it
/// stopped, J at the start).
pub(super) fn ascend(
    world: &World,
    w: &[f64; Q],
    start: Operator,
    years: &TrainingYears,
    settings: &OptimiserSettings,
) -> (Operator, Stencil, usize, String, f64) {
    let mut op = start;
    let mut st = stencil(world, &op, w, years, settings, true);
    let initial_return = st.value;
    let mut inverse = saddle_free_inverse(&st.hessian, N_PARAMS);
    let mut iterations = 0;
    let mut stop = String::from("iteration cap");
    loop {
        if st.gradient_norm <= settings.tolerance * st.gradient_standard_error {
            stop = format!(
                "‖∇J‖ = {:.2e} ≤ {} × SE = {:.2e}",
                st.gradient_norm,
                settings.tolerance,
                settings.tolerance * st.gradient_standard_error
            );
            break;
        }
        if iterations >= settings.max_iterations {
            break;
        }
        iterations += 1;
        let mut dir: Vec<f64> = (0..N_PARAMS)
            .map(|i| {
                (0..N_PARAMS)
                    .map(|j| inverse[i * N_PARAMS + j] * st.gradient[j])
                    .sum()
            })
            .collect();
        let big = dir.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        if big > settings.max_step {
            dir.iter_mut().for_each(|x| *x *= settings.max_step / big);
        }
        let slope: f64 = dir.iter().zip(&st.gradient).map(|(a, b)| a * b).sum();
        let mut alpha = 1.0;
        let mut accepted = None;
        for _ in 0..20 {
            let mut cand = op.clone();
            for u in 0..N_PARAMS {
                cand.theta[u] += alpha * dir[u];
            }
            let j = objective(world, &cand, w, years, settings.gamma);
            if j >= st.value + 0.1 * alpha * slope {
                accepted = Some(cand);
                break;
            }
            alpha *= 0.5;
        }
        let Some(cand) = accepted else {
            stop = format!(
                "line search found no increase at ‖∇J‖ = {:.2e} (the finite-difference resolution)",
                st.gradient_norm
            );
            break;
        };
        let next = stencil(world, &cand, w, years, settings, false);
        let s_step: Vec<f64> = (0..N_PARAMS).map(|u| cand.theta[u] - op.theta[u]).collect();
        let y: Vec<f64> = (0..N_PARAMS)
            .map(|u| st.gradient[u] - next.gradient[u])
            .collect();
        bfgs_update(&mut inverse, &s_step, &y);
        op = cand;
        st = next;
    }
    (op, st, iterations, stop, initial_return)
}
