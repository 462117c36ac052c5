//! θ*(ω): the operator that is optimal for a regime's weights ω within the linear-Gaussian
//! policy class, by the project's own policy-gradient ascent.
//!
//! ∇θ J_ω(θ) = Ĵ(θ) ω, with Ĵ the mean over simulated years of the per-episode G(PO)MDP
//! Jacobians ([`crate::gradient::gpomdp`], with baseline) of the *decision* a_t (the policy's
//! action, before the release function), while the features are those of the actual release
//! r_t. The training years are drawn once (common random numbers: the same inflows and decision
//! noises ε_t at every iterate), in `chains` independent runs of one warm-up year followed by
//! `years_per_chain` episodes each, so each episode starts from the lake the previous year left.
//!
//! Ascent: Adam on g_k = Ĵ(θ_k)ω with step α_k = α₀ / (1 + k/κ). Stop as soon as the estimated
//! gradient is statistically zero, ‖g‖ ≤ c · SE with SE = √(Σ_u Var_i(Ĵ_i ω)_u / n) (the expected
//! norm of the mean of n zero-mean episode gradients); otherwise after `max_iterations`,
//! returning the iterate of smallest ‖g‖/SE and `converged = false`.

use serde::{Deserialize, Serialize};

use super::features::FEATURE_NAMES;
use super::operator::{Operator, N_PARAMS, STATE_DIM};
use super::random::{Random, Stream};
use super::world::{Carry, World, DAYS};
use crate::data::{Actions, Episode};
use crate::error::Result;
use crate::gradient::{gpomdp, Baseline};
use crate::policy::LinearGaussian;

/// Settings of the policy-gradient ascent.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PgSettings {
    /// Independent training runs.
    pub chains: usize,
    /// Episodes (years) per run, after one warm-up year.
    pub years_per_chain: usize,
    /// Iteration cap.
    pub max_iterations: usize,
    /// Initial Adam step α₀ (m³/s per unit of scaled state).
    pub step: f64,
    /// Step decay κ (iterations).
    pub step_decay: f64,
    /// c of the stopping rule ‖g‖ ≤ c · SE.
    pub tolerance: f64,
    /// Discount γ of the objective.
    pub gamma: f64,
}

impl Default for PgSettings {
    fn default() -> Self {
        PgSettings {
            chains: 10,
            years_per_chain: 20,
            max_iterations: 300,
            step: 1.0,
            step_decay: 100.0,
            tolerance: 0.05,
            gamma: 0.9999,
        }
    }
}

/// The common random numbers of the training years.
#[derive(Clone, Debug)]
pub struct TrainingYears {
    chains: usize,
    years_per_chain: usize,
    inflow: Vec<f64>,
    noise: Vec<f64>,
}

impl TrainingYears {
    /// Draws the training years of `seed` (streams independent of the history's).
    pub fn draw(world: &World, settings: &PgSettings, seed: u64) -> Self {
        let per_chain = (settings.years_per_chain + 1) * DAYS;
        let mut rq = Random::new(seed, Stream::TrainingInflow);
        let mut inflow = Vec::with_capacity(settings.chains * per_chain);
        for _ in 0..settings.chains {
            inflow.extend(world.inflow.generate(settings.years_per_chain + 1, &mut rq));
        }
        let mut rn = Random::new(seed, Stream::TrainingOperator);
        let noise = (0..settings.chains * per_chain)
            .map(|_| rn.normal())
            .collect();
        TrainingYears {
            chains: settings.chains,
            years_per_chain: settings.years_per_chain,
            inflow,
            noise,
        }
    }

    /// Number of training episodes.
    pub fn n_episodes(&self) -> usize {
        self.chains * self.years_per_chain
    }

    /// The training episodes of `op`: scaled states, decisions, features of the releases. Also
    /// returns the fraction of days on which the release function bound.
    pub fn episodes(&self, world: &World, op: &Operator) -> Result<(Vec<Episode>, f64)> {
        let d_max = world.demand_max();
        let per_chain = (self.years_per_chain + 1) * DAYS;
        let mut out = Vec::with_capacity(self.n_episodes());
        let mut bound = 0usize;
        for c in 0..self.chains {
            let q = &self.inflow[c * per_chain..(c + 1) * per_chain];
            let e = &self.noise[c * per_chain..(c + 1) * per_chain];
            let mut carry = Carry::calm(0.4, q[0]);
            world.run_year(op, &q[..DAYS], &e[..DAYS], &mut carry, d_max, |_| {});
            for y in 1..=self.years_per_chain {
                let r = y * DAYS..(y + 1) * DAYS;
                let mut states = Vec::with_capacity(DAYS * STATE_DIM);
                let mut decisions = Vec::with_capacity(DAYS);
                let mut phi = Vec::with_capacity(DAYS * 3);
                world.run_year(op, &q[r.clone()], &e[r], &mut carry, d_max, |d| {
                    states.extend_from_slice(&d.x[..STATE_DIM]);
                    decisions.push(d.decision);
                    phi.extend_from_slice(&d.features);
                    bound += d.bound as usize;
                });
                out.push(Episode::new(
                    "training year",
                    STATE_DIM,
                    states,
                    Actions::Continuous {
                        dim: 1,
                        values: decisions,
                    },
                    FEATURE_NAMES.len(),
                    phi,
                )?);
            }
        }
        let frac = bound as f64 / (self.n_episodes() * DAYS) as f64;
        Ok((out, frac))
    }
}

/// The policy gradient Ĵ(θ)ω at one iterate, with its standard error.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GradientEstimate {
    /// g = Ĵ(θ)ω.
    pub gradient: Vec<f64>,
    /// ‖g‖.
    pub norm: f64,
    /// SE = √(Σ_u Var_i(Ĵ_i ω)_u / n).
    pub standard_error: f64,
    /// Mean discounted return Σ_t γ^t ω·φ_t over the episodes.
    pub expected_return: f64,
    /// Fraction of days on which the release function changed the decision.
    pub bound_fraction: f64,
}

/// Estimates the policy gradient of `op` for weights `w` on the training years.
pub fn gradient(
    world: &World,
    op: &Operator,
    w: &[f64; 3],
    years: &TrainingYears,
    gamma: f64,
) -> Result<GradientEstimate> {
    let (episodes, bound_fraction) = years.episodes(world, op)?;
    let policy = LinearGaussian::new(STATE_DIM, 1, op.theta.to_vec(), op.sigma)?;
    let jac = gpomdp(&episodes, &policy, gamma, Baseline::Optimal)?;
    let (n, d, q) = (jac.n_episodes(), jac.n_params(), jac.n_features());
    let per: Vec<Vec<f64>> = (0..n)
        .map(|i| {
            let j = jac.episode(i);
            (0..d)
                .map(|u| (0..q).map(|v| j[u * q + v] * w[v]).sum())
                .collect()
        })
        .collect();
    let mut g = vec![0.0; d];
    for p in &per {
        for u in 0..d {
            g[u] += p[u] / n as f64;
        }
    }
    let mut var = 0.0;
    for p in &per {
        for u in 0..d {
            var += (p[u] - g[u]).powi(2);
        }
    }
    let var = if n > 1 {
        var / (n - 1) as f64
    } else {
        f64::INFINITY
    };
    let expected_return = episodes
        .iter()
        .map(|e| {
            e.discounted_features(gamma)
                .iter()
                .zip(w)
                .map(|(f, w)| f * w)
                .sum::<f64>()
        })
        .sum::<f64>()
        / n as f64;
    Ok(GradientEstimate {
        norm: g.iter().map(|x| x * x).sum::<f64>().sqrt(),
        gradient: g,
        standard_error: (var / n as f64).sqrt(),
        expected_return,
        bound_fraction,
    })
}

/// How the ascent ended.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PgReport {
    /// Iterations run.
    pub iterations: usize,
    /// True when ‖g‖ ≤ c · SE was reached.
    pub converged: bool,
    /// The gradient at the returned θ.
    pub last: GradientEstimate,
    /// Expected return at the start.
    pub initial_return: f64,
    /// Number of training episodes.
    pub n_episodes: usize,
}

/// A starting operator that keeps the lake in its range: r = q_{t−1} + 200 (h − 0.5) m³/s
/// under the default scaling.
pub fn initial_theta() -> [f64; N_PARAMS] {
    [400.0, 500.0, 0.0, 0.0, 0.0, -200.0]
}

/// Policy-gradient ascent of J_ω from `start` (see the module docs).
pub fn optimise(
    world: &World,
    w: &[f64; 3],
    start: Operator,
    years: &TrainingYears,
    settings: &PgSettings,
) -> Result<(Operator, PgReport)> {
    let (b1, b2) = (0.9f64, 0.999f64);
    let mut m = [0.0; N_PARAMS];
    let mut v = [0.0; N_PARAMS];
    let mut op = start;
    let mut best: Option<(f64, Operator, GradientEstimate)> = None;
    let mut initial_return = f64::NAN;
    for k in 0..settings.max_iterations.max(1) {
        let est = gradient(world, &op, w, years, settings.gamma)?;
        if k == 0 {
            initial_return = est.expected_return;
        }
        let ratio = est.norm / est.standard_error;
        if est.norm <= settings.tolerance * est.standard_error {
            let report = PgReport {
                iterations: k + 1,
                converged: true,
                last: est,
                initial_return,
                n_episodes: years.n_episodes(),
            };
            return Ok((op, report));
        }
        if best.as_ref().is_none_or(|(r, _, _)| ratio < *r) {
            best = Some((ratio, op.clone(), est.clone()));
        }
        let step = settings.step / (1.0 + k as f64 / settings.step_decay);
        let t = (k + 1) as i32;
        for u in 0..N_PARAMS {
            let g = est.gradient[u];
            m[u] = b1 * m[u] + (1.0 - b1) * g;
            v[u] = b2 * v[u] + (1.0 - b2) * g * g;
            let mh = m[u] / (1.0 - b1.powi(t));
            let vh = v[u] / (1.0 - b2.powi(t));
            if vh > 0.0 {
                op.theta[u] += step * mh / vh.sqrt();
            }
        }
    }
    let (_, op, last) = best.expect("at least one iteration");
    let report = PgReport {
        iterations: settings.max_iterations.max(1),
        converged: false,
        last,
        initial_return,
        n_episodes: years.n_episodes(),
    };
    Ok((op, report))
}
