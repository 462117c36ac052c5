//! θ*(ω): the operator that is optimal for a regime's weights ω within the linear-Gaussian
//! policy class.
//!
//! **Objective on common random numbers (CRN).** The training years are drawn once: `chains`
//! independent runs of one warm-up year followed by `years_per_chain` episodes, each episode
//! starting from the lake the previous year left; the inflows q_t and the standard-normal decision
//! noises ε_t are fixed. For those fixed numbers
//!
//! ```text
//! ψ̂(θ) = (1/n) Σ_i Σ_t γ^t φ(r_{i,t}(θ), d_t)        (n episodes, the feature expectations)
//! J(θ) = ωᵀ ψ̂(θ)
//! ```
//!
//! is a deterministic, piecewise-smooth function of θ (the decisions a_t = θᵀx_t + σε_t move
//! continuously with θ; the features and the release function have kinks). Its derivatives are
//! estimated by central finite differences with step h on the same numbers:
//!
//! ```text
//! Ĵ(θ)[u,v] = (ψ̂_v(θ + h e_u) − ψ̂_v(θ − h e_u)) / 2h           (d×q, the Jacobian)
//! ∇J = Ĵ(θ) ω
//! H_uu = (J(θ + h e_u) − 2J(θ) + J(θ − h e_u)) / h²
//! H_uv = (J(θ+he_u+he_v) − J(θ+he_u−he_v) − J(θ−he_u+he_v) + J(θ−he_u−he_v)) / 4h²
//! ```
//!
//! (1 + 2d + 2d(d − 1) = 73 evaluations of ψ̂ for d = 6, shared out over the worker threads;
//! every evaluation is independent, so the values do not depend on the thread count).
//!
//! **Ascent.** Saddle-free Newton: with H = Σ_k λ_k v_k v_kᵀ, the step
//! Δ = Σ_k (v_kᵀ∇J) / max(|λ_k|, λ_floor) v_k (an ascent direction for any H), its largest
//! component capped at `max_step`, then backtracking (Δ, Δ/2, …) until J increases by at least
//! a tenth of the step's linear prediction (Armijo). Converged when ‖∇J‖ ≤ `tolerance` and H is
//! negative definite (a strict local maximum of the CRN objective).
//!
//! **Check on fresh years.** At θ* the gradient is estimated again on years the ascent never saw
//! (their own seed streams): by the same finite differences (per-chain values give its standard
//! error), and by the G(PO)MDP estimator of the IRL pipeline ([`crate::gradient::gpomdp()`] with
//! baseline, on the decisions), whose standard error is SE = √(Σ_u Var_i(Ĵ_i ω)_u / n). The issue's
//! "estimated gradient statistically zero" is ‖g‖ / SE of the latter.
//!
//! | file | job |
//! |---|---|
//! | `years.rs` | the common random numbers: training and check years, episodic starts, feature sums |
//! | `objective.rs` | J_ω(θ) on CRN and its finite-difference stencil (Jacobian, gradient, SE, Hessian) |
//! | `ascent.rs` | the saddle-free Newton / BFGS ascent on fixed years |
//! | `check.rs` | the G(PO)MDP gradient check on fresh years |
//! | `search.rs` | θ*(ω): the episodic fixed point around the ascent, and its report |

use serde::{Deserialize, Serialize};

mod ascent;
mod check;
mod objective;
mod search;
mod years;

pub use check::{gpomdp_gradient, GpomdpCheck};
pub use objective::{objective, stencil, Stencil};
pub use search::{initial_theta, optimise, OptimiserReport};
pub use years::TrainingYears;

/// Number of features.
const Q: usize = 3;

/// Settings of the operator optimisation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OptimiserSettings {
    /// Independent training runs.
    pub chains: usize,
    /// Episodes (years) per run, after one warm-up year.
    pub years_per_chain: usize,
    /// Iteration cap of the quasi-Newton ascent.
    pub max_iterations: usize,
    /// Finite-difference step h (m³/s per unit of scaled state; m³/s for the bias).
    pub step: f64,
    /// Largest change of one θ component in one step (m³/s).
    pub max_step: f64,
    /// Converged when ‖∇J‖ ≤ tolerance · SE(∇J) on the training years: the remaining gradient is
    /// a fraction of its own sampling error (what another draw of training years would change).
    pub tolerance: f64,
    /// Discount γ of the objective.
    pub gamma: f64,
    /// Fresh runs of the check at θ* (each a warm-up year and `years_per_chain` episodes).
    pub check_chains: usize,
    /// Worker threads (0 = all cores). Does not change any value.
    pub threads: usize,
    /// Cap on the rounds of the episodic fixed point.
    pub fixed_point_iterations: usize,
    /// The fixed point is reached when no θ component moves by more than this (m³/s).
    pub fixed_point_tolerance: f64,
}

impl Default for OptimiserSettings {
    fn default() -> Self {
        OptimiserSettings {
            chains: 20,
            years_per_chain: 20,
            max_iterations: 60,
            step: 2.0,
            max_step: 100.0,
            tolerance: 0.25,
            gamma: 0.9999,
            check_chains: 20,
            threads: 2,
            fixed_point_iterations: 6,
            fixed_point_tolerance: 1.0,
        }
    }
}
