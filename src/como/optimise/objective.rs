//! The objective J_ω(θ) = ωᵀψ̂(θ) on common random numbers and its central finite-difference
//! stencil: ψ̂, the Jacobian Ĵ, ∇J with its standard error over the runs, and the Hessian, the
//! stencil's points evaluated in parallel ([`crate::base::parallel::map`]).

use serde::{Deserialize, Serialize};

use super::years::TrainingYears;
use super::{OptimiserSettings, Q};
use crate::como::operator::{Operator, N_PARAMS};
use crate::como::world::World;

/// The finite-difference stencil at one θ on common random numbers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Stencil {
    /// ψ̂(θ) (q).
    pub psi: [f64; Q],
    /// Ĵ(θ) (d×q, row-major: Ĵ[u·q + v] = ∂ψ̂_v/∂θ_u).
    pub jacobian: Vec<f64>,
    /// J(θ) = ωᵀψ̂.
    pub value: f64,
    /// ∇J = Ĵω (d).
    pub gradient: Vec<f64>,
    /// ‖∇J‖.
    pub gradient_norm: f64,
    /// Standard error of ∇J from the spread over the independent runs:
    /// √(Σ_u Var_c(g_{c,u}) / C), g_c the run's own finite-difference gradient per episode.
    pub gradient_standard_error: f64,
    /// Hessian of J (d×d, row-major); empty when not computed.
    pub hessian: Vec<f64>,
    /// Fraction of days on which the release function bound (at θ).
    pub bound_fraction: f64,
}

/// The evaluation points of a stencil: θ, θ ± h e_u, and (with the Hessian) θ ± h e_u ± h e_v.
fn stencil_points(theta: &[f64; N_PARAMS], h: f64, hessian: bool) -> Vec<[f64; N_PARAMS]> {
    let mut pts = vec![*theta];
    for u in 0..N_PARAMS {
        for s in [1.0, -1.0] {
            let mut p = *theta;
            p[u] += s * h;
            pts.push(p);
        }
    }
    if hessian {
        for u in 0..N_PARAMS {
            for v in u + 1..N_PARAMS {
                for (su, sv) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                    let mut p = *theta;
                    p[u] += su * h;
                    p[v] += sv * h;
                    pts.push(p);
                }
            }
        }
    }
    pts
}

/// Per-run feature sums at every point, computed on `threads` workers (0 = all cores; points
/// taken one at a time by the workers, see [`crate::base::parallel::map`]).
fn evaluate_points(
    world: &World,
    sigma: f64,
    years: &TrainingYears,
    gamma: f64,
    points: &[[f64; N_PARAMS]],
    threads: usize,
) -> Vec<(Vec<[f64; Q]>, f64)> {
    crate::base::parallel::map(points.len(), threads, |i| {
        let op = Operator {
            theta: points[i],
            sigma,
        };
        years.feature_sums(world, &op, gamma)
    })
}

fn dot(a: &[f64; Q], w: &[f64; Q]) -> f64 {
    a.iter().zip(w).map(|(a, w)| a * w).sum()
}

/// The stencil of J_ω at θ (with the Hessian when `hessian`).
pub fn stencil(
    world: &World,
    op: &Operator,
    w: &[f64; Q],
    years: &TrainingYears,
    settings: &OptimiserSettings,
    hessian: bool,
) -> Stencil {
    let h = settings.step;
    let d = N_PARAMS;
    let n_ep = years.n_episodes() as f64;
    let per_chain = years.years_per_chain as f64;
    let pts = stencil_points(&op.theta, h, hessian);
    let vals = evaluate_points(
        world,
        op.sigma,
        years,
        settings.gamma,
        &pts,
        settings.threads,
    );
    let total = |i: usize| -> [f64; Q] {
        let mut s = [0.0; Q];
        for c in &vals[i].0 {
            for v in 0..Q {
                s[v] += c[v] / n_ep;
            }
        }
        s
    };
    let psi = total(0);
    let mut jacobian = vec![0.0; d * Q];
    let mut gradient = vec![0.0; d];
    for u in 0..d {
        let (p, m) = (total(1 + 2 * u), total(2 + 2 * u));
        for v in 0..Q {
            jacobian[u * Q + v] = (p[v] - m[v]) / (2.0 * h);
        }
        gradient[u] = (dot(&p, w) - dot(&m, w)) / (2.0 * h);
    }
    // Per-run gradients (per episode) for the standard error.
    let chains = years.n_chains();
    let mut var = 0.0;
    if chains > 1 {
        for u in 0..d {
            let g: Vec<f64> = (0..chains)
                .map(|c| {
                    (dot(&vals[1 + 2 * u].0[c], w) - dot(&vals[2 + 2 * u].0[c], w))
                        / (2.0 * h * per_chain)
                })
                .collect();
            let m = g.iter().sum::<f64>() / chains as f64;
            var += g.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (chains - 1) as f64;
        }
    }
    let mut hess = Vec::new();
    if hessian {
        let j = |i: usize| dot(&total(i), w);
        let j0 = j(0);
        hess = vec![0.0; d * d];
        for u in 0..d {
            hess[u * d + u] = (j(1 + 2 * u) - 2.0 * j0 + j(2 + 2 * u)) / (h * h);
        }
        let mut k = 1 + 2 * d;
        for u in 0..d {
            for v in u + 1..d {
                let x = (j(k) - j(k + 1) - j(k + 2) + j(k + 3)) / (4.0 * h * h);
                hess[u * d + v] = x;
                hess[v * d + u] = x;
                k += 4;
            }
        }
    }
    Stencil {
        value: dot(&psi, w),
        psi,
        jacobian,
        gradient_norm: gradient.iter().map(|x| x * x).sum::<f64>().sqrt(),
        gradient,
        gradient_standard_error: if chains > 1 {
            (var / chains as f64).sqrt()
        } else {
            f64::INFINITY
        },
        hessian: hess,
        bound_fraction: vals[0].1,
    }
}

/// J_ω(θ) = ωᵀψ̂(θ) on the training years (one evaluation).
pub fn objective(
    world: &World,
    op: &Operator,
    w: &[f64; Q],
    years: &TrainingYears,
    gamma: f64,
) -> f64 {
    let (sums, _) = years.feature_sums(world, op, gamma);
    let n = years.n_episodes() as f64;
    sums.iter().map(|s| dot(s, w)).sum::<f64>() / n
}
