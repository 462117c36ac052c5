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

use serde::{Deserialize, Serialize};

use super::features::FEATURE_NAMES;
use super::operator::{Operator, N_PARAMS, STATE_DIM};
use super::random::{Random, Stream};
use super::world::{Carry, World, DAYS};
use crate::data::{Actions, Episode};
use crate::error::Result;
use crate::gradient::{gpomdp, Baseline};
use crate::policy::LinearGaussian;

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

impl OptimiserSettings {
    fn threads(&self) -> usize {
        match self.threads {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            t => t,
        }
    }
}

/// The common random numbers of a set of training (or check) years.
#[derive(Clone, Debug)]
pub struct TrainingYears {
    chains: usize,
    years_per_chain: usize,
    inflow: Vec<f64>,
    noise: Vec<f64>,
    /// Episodic mode: the state on 1 January of every episode (run-major), fixed whatever the
    /// operator; `None`: each episode starts where the operator left the previous one.
    starts: Option<Vec<Carry>>,
}

impl TrainingYears {
    /// Draws `chains` runs of a warm-up year and `years_per_chain` episodes from the streams
    /// `inflow_stream` and `noise_stream` of `seed`.
    pub fn draw_streams(
        world: &World,
        chains: usize,
        years_per_chain: usize,
        seed: u64,
        inflow_stream: Stream,
        noise_stream: Stream,
    ) -> Self {
        let per_chain = (years_per_chain + 1) * DAYS;
        let mut rq = Random::new(seed, inflow_stream);
        let mut inflow = Vec::with_capacity(chains * per_chain);
        for _ in 0..chains {
            inflow.extend(world.inflow.generate(years_per_chain + 1, &mut rq));
        }
        let mut rn = Random::new(seed, noise_stream);
        let noise = (0..chains * per_chain).map(|_| rn.normal()).collect();
        TrainingYears {
            chains,
            years_per_chain,
            inflow,
            noise,
            starts: None,
        }
    }

    /// The same years in episodic mode, every episode starting from the 1 January state that
    /// `op` reaches when it runs the years in sequence (see [`optimise`]).
    pub fn with_starts_of(&self, world: &World, op: &Operator) -> Self {
        let d_max = world.demand_max();
        let mut starts = Vec::with_capacity(self.n_episodes());
        for c in 0..self.chains {
            let (q, e) = self.chain(c);
            let mut carry = Carry::calm(0.4, q[0]);
            for y in 0..self.years_per_chain {
                let r = y * DAYS..(y + 1) * DAYS;
                world.run_year(op, &q[r.clone()], &e[r], &mut carry, d_max, |_| {});
                starts.push(carry);
            }
        }
        TrainingYears {
            starts: Some(starts),
            ..self.clone()
        }
    }

    /// The start of episode `y` (1-based) of run `c` given the carry the previous year left.
    fn start(&self, c: usize, y: usize, carry: Carry) -> Carry {
        match &self.starts {
            Some(s) => s[c * self.years_per_chain + y - 1],
            None => carry,
        }
    }

    /// The training years of `seed` (streams `TrainingInflow`, `TrainingOperator`).
    pub fn draw(world: &World, settings: &OptimiserSettings, seed: u64) -> Self {
        Self::draw_streams(
            world,
            settings.chains,
            settings.years_per_chain,
            seed,
            Stream::TrainingInflow,
            Stream::TrainingOperator,
        )
    }

    /// The check years of `seed` (streams `CheckInflow`, `CheckOperator`), never used by the
    /// ascent.
    pub fn draw_check(world: &World, settings: &OptimiserSettings, seed: u64) -> Self {
        Self::draw_streams(
            world,
            settings.check_chains,
            settings.years_per_chain,
            seed,
            Stream::CheckInflow,
            Stream::CheckOperator,
        )
    }

    /// Number of runs.
    pub fn n_chains(&self) -> usize {
        self.chains
    }

    /// Number of episodes.
    pub fn n_episodes(&self) -> usize {
        self.chains * self.years_per_chain
    }

    fn chain(&self, c: usize) -> (&[f64], &[f64]) {
        let per_chain = (self.years_per_chain + 1) * DAYS;
        let r = c * per_chain..(c + 1) * per_chain;
        (&self.inflow[r.clone()], &self.noise[r])
    }

    /// Σ over the episodes of run `c` of Σ_t γ^t φ_t under `op`, and the days on which the
    /// release function bound. No allocation.
    pub fn chain_feature_sums(
        &self,
        world: &World,
        op: &Operator,
        gamma: f64,
        c: usize,
    ) -> ([f64; Q], usize) {
        let d_max = world.demand_max();
        let (q, e) = self.chain(c);
        let mut carry = Carry::calm(0.4, q[0]);
        world.run_year(op, &q[..DAYS], &e[..DAYS], &mut carry, d_max, |_| {});
        let mut sum = [0.0; Q];
        let mut bound = 0usize;
        for y in 1..=self.years_per_chain {
            let r = y * DAYS..(y + 1) * DAYS;
            carry = self.start(c, y, carry);
            let mut disc = 1.0;
            world.run_year(op, &q[r.clone()], &e[r], &mut carry, d_max, |d| {
                for v in 0..Q {
                    sum[v] += disc * d.features[v];
                }
                disc *= gamma;
                bound += d.bound as usize;
            });
        }
        (sum, bound)
    }

    /// Per-run feature sums of `op` (one row per run) and the fraction of days bound.
    pub fn feature_sums(&self, world: &World, op: &Operator, gamma: f64) -> (Vec<[f64; Q]>, f64) {
        let mut bound = 0;
        let sums = (0..self.chains)
            .map(|c| {
                let (s, b) = self.chain_feature_sums(world, op, gamma, c);
                bound += b;
                s
            })
            .collect();
        (sums, bound as f64 / (self.n_episodes() * DAYS) as f64)
    }

    /// The episodes of `op` for the G(PO)MDP estimator: scaled states, decisions, features of
    /// the releases.
    pub fn episodes(&self, world: &World, op: &Operator) -> Result<Vec<Episode>> {
        let d_max = world.demand_max();
        let mut out = Vec::with_capacity(self.n_episodes());
        for c in 0..self.chains {
            let (q, e) = self.chain(c);
            let mut carry = Carry::calm(0.4, q[0]);
            world.run_year(op, &q[..DAYS], &e[..DAYS], &mut carry, d_max, |_| {});
            for y in 1..=self.years_per_chain {
                let r = y * DAYS..(y + 1) * DAYS;
                carry = self.start(c, y, carry);
                let mut states = Vec::with_capacity(DAYS * STATE_DIM);
                let mut decisions = Vec::with_capacity(DAYS);
                let mut phi = Vec::with_capacity(DAYS * Q);
                world.run_year(op, &q[r.clone()], &e[r], &mut carry, d_max, |d| {
                    states.extend_from_slice(&d.x[..STATE_DIM]);
                    decisions.push(d.decision);
                    phi.extend_from_slice(&d.features);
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
        Ok(out)
    }
}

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

/// Per-run feature sums at every point, computed on `threads` workers (points interleaved).
fn evaluate_points(
    world: &World,
    sigma: f64,
    years: &TrainingYears,
    gamma: f64,
    points: &[[f64; N_PARAMS]],
    threads: usize,
) -> Vec<(Vec<[f64; Q]>, f64)> {
    let eval = |p: &[f64; N_PARAMS]| {
        let op = Operator { theta: *p, sigma };
        years.feature_sums(world, &op, gamma)
    };
    let threads = threads.clamp(1, points.len().max(1));
    if threads == 1 {
        return points.iter().map(eval).collect();
    }
    let mut out: Vec<Option<(Vec<[f64; Q]>, f64)>> = vec![None; points.len()];
    std::thread::scope(|s| {
        let handles: Vec<_> = (0..threads)
            .map(|k| {
                let eval = &eval;
                s.spawn(move || {
                    (k..points.len())
                        .step_by(threads)
                        .map(|i| (i, eval(&points[i])))
                        .collect::<Vec<_>>()
                })
            })
            .collect();
        for h in handles {
            for (i, r) in h.join().expect("evaluation worker panicked") {
                out[i] = Some(r);
            }
        }
    });
    out.into_iter()
        .map(|x| x.expect("every point evaluated"))
        .collect()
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
        settings.threads(),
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

/// Eigen-decomposition of a symmetric n×n matrix by cyclic Jacobi rotations: (eigenvalues,
/// eigenvectors as the columns of a row-major n×n matrix).
pub fn symmetric_eigen(a: &[f64], n: usize) -> (Vec<f64>, Vec<f64>) {
    let mut a = a.to_vec();
    let mut v = vec![0.0; n * n];
    for i in 0..n {
        v[i * n + i] = 1.0;
    }
    for _sweep in 0..100 {
        let off: f64 = (0..n)
            .flat_map(|i| (0..n).filter(move |&j| j != i).map(move |j| (i, j)))
            .map(|(i, j)| a[i * n + j] * a[i * n + j])
            .sum();
        let scale: f64 = a.iter().map(|x| x * x).sum();
        if off <= 1e-30 * scale.max(1e-300) {
            break;
        }
        for p in 0..n {
            for q in p + 1..n {
                let apq = a[p * n + q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q * n + q] - a[p * n + p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..n {
                    let (akp, akq) = (a[k * n + p], a[k * n + q]);
                    a[k * n + p] = c * akp - s * akq;
                    a[k * n + q] = s * akp + c * akq;
                }
                for k in 0..n {
                    let (apk, aqk) = (a[p * n + k], a[q * n + k]);
                    a[p * n + k] = c * apk - s * aqk;
                    a[q * n + k] = s * apk + c * aqk;
                }
                for k in 0..n {
                    let (vkp, vkq) = (v[k * n + p], v[k * n + q]);
                    v[k * n + p] = c * vkp - s * vkq;
                    v[k * n + q] = s * vkp + c * vkq;
                }
            }
        }
    }
    ((0..n).map(|i| a[i * n + i]).collect(), v)
}

/// The G(PO)MDP estimate of ∇θJ = Ĵ(θ)ω (decisions as actions, with baseline) on `years`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GpomdpCheck {
    /// g = Ĵ(θ)ω.
    pub gradient: Vec<f64>,
    /// ‖g‖.
    pub norm: f64,
    /// SE = √(Σ_u Var_i(Ĵ_i ω)_u / n).
    pub standard_error: f64,
    /// ‖g‖ / SE: ≲ 1 means statistically zero.
    pub ratio: f64,
    /// Number of episodes.
    pub n_episodes: usize,
}

/// G(PO)MDP gradient of `op` for weights `w` on `years`, with its standard error.
pub fn gpomdp_gradient(
    world: &World,
    op: &Operator,
    w: &[f64; Q],
    years: &TrainingYears,
    gamma: f64,
) -> Result<GpomdpCheck> {
    let episodes = years.episodes(world, op)?;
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
    let norm = g.iter().map(|x| x * x).sum::<f64>().sqrt();
    let standard_error = (var / n as f64).sqrt();
    Ok(GpomdpCheck {
        gradient: g,
        norm,
        standard_error,
        ratio: norm / standard_error,
        n_episodes: n,
    })
}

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

/// The saddle-free inverse Σ_k v_k v_kᵀ / max(|λ_k|, floor) of a symmetric d×d matrix H (for
/// the Hessian of J: a positive-definite M with M∇J an ascent direction; equal to (−H)⁻¹ where
/// H is negative definite).
fn saddle_free_inverse(hessian: &[f64], d: usize) -> Vec<f64> {
    let (lam, vecs) = symmetric_eigen(hessian, d);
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
fn ascend(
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
    let hessian_eigenvalues = crate::linalg::symmetric_eigenvalues(&at_optimum.hessian, N_PARAMS);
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
        jacobian_singular_values: crate::linalg::singular_values(&st.jacobian, N_PARAMS, Q),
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
