//! Recoverability of a regime's weights from its simulated years: does the real pipeline
//! ([`crate::como::build_dataset`] → [`crate::fit::fit_dataset`], linear-Gaussian BC,
//! G(PO)MDP with baseline, Σ-GIRL with Ledoit–Wolf) give back the ω the operator was optimised
//! for?
//!
//! For one operator θ*(ω) and a number of years n: simulate n years of that operator alone (one
//! warm-up year, the history streams of `seed`), run the pipeline on the daily table and compare
//! ω̂ with ω (L1 distance). Reported with it: the mean Jacobian's singular values, rank, null-space
//! dimension and condition (as `fit` prints them), and the Σ-GIRL objective at the truth and at ω̂
//! scaled by n (the interval cost n·f of NS-Σ-GIRL): when n·[f(ω) − f(ω̂)] is a few units, the
//! data cannot tell the truth from the estimate — a data-size limit, not a solver failure.

use serde::{Deserialize, Serialize};

use crate::base::rng::Stream;
use crate::como::operator::{Operator, STATE_DIM};
use crate::como::optimise::TrainingYears;
use crate::como::pipeline::{build_dataset, PipelineSettings};
use crate::como::schedule::{Regime, Schedule};
use crate::como::simulate::{simulate_history, SimulationSettings};
use crate::como::world::World;
use crate::error::Result;
use crate::fit::{cloned_jacobians, IrlSettings};
use crate::girl::{self, CovarianceKind, SimplexObjective};
use crate::gradient::{gpomdp, Baseline};
use crate::policy::LinearGaussian;

/// One row of the recoverability table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Recovery {
    /// Number of simulated years.
    pub years: usize,
    /// The truth ω.
    pub truth: [f64; 3],
    /// ω̂ from the pipeline.
    pub recovered: Vec<f64>,
    /// ‖ω̂ − ω‖₁.
    pub l1: f64,
    /// Singular values of the mean Jacobian (d×q), nonincreasing.
    pub singular_values: Vec<f64>,
    pub rank: usize,
    pub null_space_dim: usize,
    pub condition: f64,
    /// f(ω) at the truth and f(ω̂) at the estimate (the Σ-GIRL objective).
    pub cost_at_truth: f64,
    pub cost_at_estimate: f64,
    /// The covariance estimate and its Ledoit–Wolf shrinkage intensity (pipeline).
    pub covariance: CovarianceKind,
    pub shrinkage: f64,
    /// BC: R² of the release.
    pub bc_r2: f64,
    /// Fraction of days on which the release function bound.
    pub bound_fraction: f64,
    /// Oracle: Σ-GIRL on the G(PO)MDP Jacobians of the true policy (θ*, σ) with the operator's
    /// decisions as actions, on n fresh years: what an estimator that saw the decisions and knew
    /// the policy would give (no BC, no release function between action and features).
    pub oracle: Vec<f64>,
    pub oracle_l1: f64,
    /// f at the truth and at the oracle's estimate.
    pub oracle_cost_at_truth: f64,
    pub oracle_cost_at_estimate: f64,
}

fn l1(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(a, b)| (a - b).abs()).sum()
}

/// Simulates `years` years of `op` (seed streams of `seed`) and recovers ω with the pipeline
/// under the covariance estimate `covariance` (the oracle uses the same).
pub fn recover(
    world: &World,
    op: &Operator,
    truth: [f64; 3],
    years: usize,
    seed: u64,
    covariance: CovarianceKind,
) -> Result<Recovery> {
    let schedule = Schedule {
        regimes: vec![Regime {
            start_year: 1,
            weights: truth,
        }],
    };
    let settings = SimulationSettings {
        seed,
        start_year: 1,
        years,
        sigma: op.sigma,
        ..SimulationSettings::default()
    };
    let (table, bound) = simulate_history(world, &schedule, std::slice::from_ref(op), &settings)?;
    let data = build_dataset(&table, "simulated years", PipelineSettings::default())?;
    let fit = IrlSettings {
        girl: girl::Settings::default().covariance(covariance),
        ..IrlSettings::default()
    };
    let cj = cloned_jacobians(&data.dataset, &fit)?;
    let solution = girl::solve(&cj.jacobians, &fit.girl)?;
    let problem = girl::Problem::new(&cj.jacobians, fit.girl.covariance, "simulated years")?;
    let d = &solution.diagnostics;
    // The oracle: decisions as actions, the true policy, fresh years (one run).
    let years_o = TrainingYears::draw_streams(
        world,
        1,
        years,
        seed,
        Stream::CheckInflow,
        Stream::CheckOperator,
    );
    let episodes = years_o.episodes(world, op)?;
    let policy = LinearGaussian::new(STATE_DIM, 1, op.theta.to_vec(), op.sigma)?;
    let jac = gpomdp(&episodes, &policy, data.dataset.gamma, Baseline::Optimal)?;
    let oracle = girl::solve(&jac, &fit.girl)?;
    let oracle_problem = girl::Problem::new(&jac, fit.girl.covariance, "oracle years")?;
    Ok(Recovery {
        years,
        truth,
        l1: l1(&solution.weights, &truth),
        oracle_l1: l1(&oracle.weights, &truth),
        oracle_cost_at_truth: oracle_problem.objective.value(&truth),
        oracle_cost_at_estimate: oracle_problem.objective.value(&oracle.weights),
        oracle: oracle.weights,
        bound_fraction: bound[0],
        covariance,
        shrinkage: d.shrinkage,
        singular_values: d.mean_jacobian_singular_values.clone(),
        rank: d.mean_jacobian_rank,
        null_space_dim: d.null_space_dim,
        condition: d.mean_jacobian_condition,
        cost_at_truth: problem.objective.value(&truth),
        cost_at_estimate: problem.objective.value(&solution.weights),
        recovered: solution.weights,
        bc_r2: cj.bc.r2.first().copied().unwrap_or(f64::NAN),
    })
}
