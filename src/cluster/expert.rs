//! One demonstrator as MI-Σ-GIRL sees it: its Σ-GIRL objective f_i, the normalising constant of
//! its likelihood (eq. 11), its own Σ-GIRL solution ω̂_i, and f_i on the simplex search grid
//! (computed once and reused by every weighted sum, see [`super::loss`]).

use std::collections::HashMap;
use std::sync::Mutex;

use serde::{Deserialize, Serialize};

use crate::data::Dataset;
use crate::error::{Error, Result};
use crate::fit::{cloned_jacobians, IrlSettings};
use crate::girl::{self, CovarianceKind, SigmaGirlObjective, SimplexObjective, SimplexSettings};
use crate::gradient::Jacobians;

/// An expert E_i with n_i episodes and its Σ-GIRL objective
/// f_i(ω) = (Ĵ̄_iω)ᵀ[(ω⊗I)ᵀ(Σ̂_i/n_i)(ω⊗I)]⁻¹(Ĵ̄_iω).
#[derive(Debug)]
pub struct Expert {
    /// The expert's name (unique within a clustering).
    pub name: String,
    /// n_i.
    pub n_episodes: usize,
    /// Policy parameters d_i kept after filtering.
    pub n_params: usize,
    /// log p(D_i|ω) + ½ f_i(ω) = −½ [p log(2π/n_i) + log det Σ̂_i] (eq. 11), `None` when Σ̂_i is
    /// singular. It cancels in the E-step and only shifts the reported log-likelihood.
    pub log_normaliser: Option<f64>,
    /// ω̂_i = argmin f_i on the simplex (single-expert Σ-GIRL).
    pub individual_weights: Vec<f64>,
    /// f_i(ω̂_i).
    pub individual_loss: f64,
    /// Feature expectations ψ̂_i (for the k-means baseline), when demonstrations were given.
    pub feature_expectations: Option<Vec<f64>>,
    /// The GIRL QP solution of this expert (a start of every group solve it is in, as it is of
    /// its own Σ-GIRL solve).
    pub girl_weights: Vec<f64>,
    objective: SigmaGirlObjective,
    /// f_i at every point of the simplex grid of resolution `grid_n`, in
    /// [`girl::simplex::grid_points`] order.
    grid_values: Vec<f64>,
    grid_n: usize,
    /// f_i (and ∇f_i once asked for) at the points evaluated so far, keyed by the exact bits of
    /// ω: f_i never changes, while EM evaluates it again and again at the same ω — the E-step's
    /// L_ij at the ω_j the M-step has just evaluated, the next M-step's start at that ω_j, the
    /// KKT check at the end point of the refinement, restarts meeting at one fixed point. A
    /// pure function's memo, so every result is bit for bit the same; cleared at
    /// [`MEMO_CAP`] entries.
    /// Behind a mutex so that EM's restarts can run on several threads (one memo shared by
    /// all: an entry is the same whichever thread computed it).
    memo: Mutex<HashMap<MemoKey, MemoEntry>>,
}

/// One memoised evaluation: f_i, and ∇f_i (with ∇²f_i when the objective has it) once asked
/// for.
#[derive(Clone, Copy, Debug)]
struct MemoEntry {
    value: f64,
    grad: Option<MemoGrad>,
    hess: Option<MemoHess>,
}

/// Entries of an expert's evaluation memo before it is cleared (280 bytes an entry with its
/// Hessian: ≈ 9 MB per expert when full, in a hash table of twice as many slots).
pub const MEMO_CAP: usize = 1 << 14;

/// The memo's key: the bits of ω (q ≤ 8; larger q is not memoised).
type MemoKey = [u64; 8];
type MemoGrad = [f64; 8];
/// ∇²f_i, q×q row-major (memoised for q ≤ [`MEMO_HESS_Q`]).
type MemoHess = [f64; MEMO_HESS_Q * MEMO_HESS_Q];
const MEMO_HESS_Q: usize = 4;

fn memo_key(w: &[f64]) -> Option<MemoKey> {
    if w.len() > 8 {
        return None;
    }
    let mut key = [0u64; 8];
    for (k, x) in key.iter_mut().zip(w) {
        *k = x.to_bits();
    }
    Some(key)
}

impl Expert {
    /// The expert of per-episode Jacobians `jac` (already filtered) under the covariance estimate
    /// `covariance`; `simplex` fixes the search grid and refinement of every Σ-GIRL solve.
    pub fn from_jacobians(
        name: &str,
        jac: &Jacobians,
        covariance: CovarianceKind,
        simplex: &SimplexSettings,
    ) -> Result<Self> {
        // ω̂_i by the same solver (and starts) as `fit`.
        let settings = girl::Settings::default()
            .covariance(covariance)
            .simplex(simplex.clone());
        let (own, problem) = girl::solve_with_problem(jac, &settings).map_err(|e| match e {
            Error::Degenerate(m) => Error::Degenerate(format!("expert `{name}`: {m}")),
            e => e,
        })?;
        let problem = problem.ok_or_else(|| {
            Error::Degenerate(format!("expert `{name}`: no Σ-GIRL problem was prepared"))
        })?;
        let log_normaliser = problem.log_likelihood(0.0);
        let objective = problem.objective;
        let q = objective.dim();
        let grid_n = simplex
            .grid
            .unwrap_or_else(|| girl::simplex::default_grid(q))
            .max(1);
        let inv = 1.0 / grid_n as f64;
        let mut w = vec![0.0; q];
        let grid_values = girl::simplex::grid_points(q, grid_n)
            .iter()
            .map(|p| {
                for (x, &k) in w.iter_mut().zip(p) {
                    *x = k as f64 * inv;
                }
                objective.value(&w)
            })
            .collect();
        Ok(Expert {
            name: name.to_string(),
            n_episodes: jac.n_episodes(),
            n_params: jac.n_params(),
            log_normaliser,
            individual_weights: own.weights,
            individual_loss: own.objective,
            feature_expectations: None,
            girl_weights: own.diagnostics.girl_weights,
            objective,
            grid_values,
            grid_n,
            memo: Mutex::new(HashMap::new()),
        })
    }

    /// The expert of demonstrations: the IRL pipeline's BC → Jacobians → filter
    /// ([`crate::fit::cloned_jacobians`], the same path as `fit`), then
    /// [`from_jacobians`](Self::from_jacobians) under the settings' covariance and simplex search.
    /// Records the feature expectations.
    pub fn from_demonstrations(name: &str, data: &Dataset, settings: &IrlSettings) -> Result<Self> {
        Self::check_settings(settings)?;
        let cj = cloned_jacobians(data, settings).map_err(|e| match e {
            Error::Degenerate(m) => Error::Degenerate(format!("expert `{name}`: {m}")),
            e => e,
        })?;
        let mut expert = Expert::from_jacobians(
            name,
            &cj.jacobians,
            settings.girl.covariance,
            &settings.girl.simplex,
        )?;
        expert.feature_expectations = Some(data.feature_expectations());
        Ok(expert)
    }

    /// Checks that `settings` describe experts MI-Σ-GIRL can cluster: valid, and the Σ-GIRL
    /// method (the clustering is by the Σ-GIRL likelihood).
    pub fn check_settings(settings: &IrlSettings) -> Result<()> {
        settings.validate()?;
        if settings.girl.method != girl::Method::SigmaGirl {
            return Err(Error::setting(
                "method",
                settings.girl.method.name(),
                "sigma-girl (MI-Σ-GIRL clusters by the Σ-GIRL likelihood)",
            ));
        }
        Ok(())
    }

    /// Number of reward features q.
    pub fn n_features(&self) -> usize {
        self.objective.dim()
    }

    /// The Σ-GIRL objective f_i.
    pub fn objective(&self) -> &SigmaGirlObjective {
        &self.objective
    }

    /// f_i(ω): the expert's loss under the intention ω (memoised, see [`MEMO_CAP`]).
    pub fn loss(&self, w: &[f64]) -> f64 {
        let Some(key) = memo_key(w) else {
            return self.objective.value(w);
        };
        if let Some(e) = self.memo_lock().get(&key) {
            return e.value;
        }
        let v = self.objective.value(w);
        self.remember(
            key,
            MemoEntry {
                value: v,
                grad: None,
                hess: None,
            },
        );
        v
    }

    /// f_i(ω) and ∇f_i(ω) into `grad` (memoised; the value is the one [`loss`](Self::loss)
    /// gives: the objective computes it before, and independently of, the gradient). Where the
    /// objective has an analytic Hessian (q ≤ 4), it is computed and memoised with the
    /// gradient, for [`loss_hess`](Self::loss_hess): a projected Newton step asks for it at
    /// the point its line search has just accepted, and it costs a fraction of an evaluation
    /// there, against a whole one later.
    pub fn loss_grad(&self, w: &[f64], grad: &mut [f64]) -> f64 {
        let q = grad.len();
        let Some(key) = memo_key(w).filter(|_| q <= 8) else {
            return self.objective.value_grad(w, grad);
        };
        if let Some(&MemoEntry {
            value,
            grad: Some(g),
            ..
        }) = self.memo_lock().get(&key)
        {
            grad.copy_from_slice(&g[..q]);
            return value;
        }
        let e = self.evaluate(w, key, q);
        grad.copy_from_slice(&e.grad.expect("evaluate fills the gradient")[..q]);
        e.value
    }

    /// ∇²f_i(ω) into `hess` (q×q row-major), memoised with [`loss_grad`](Self::loss_grad);
    /// `false` (and `hess` untouched) when the objective has no analytic Hessian (its dense and
    /// diagonal paths) or q > 4.
    pub fn loss_hess(&self, w: &[f64], hess: &mut [f64]) -> bool {
        let q = self.n_features();
        if !self.memoises_hessian(q) || hess.len() != q * q {
            return false;
        }
        let Some(key) = memo_key(w) else {
            return false;
        };
        let cached = self.memo_lock().get(&key).and_then(|e| e.hess);
        let h = match cached {
            Some(h) => h,
            None => self
                .evaluate(w, key, q)
                .hess
                .expect("the objective has a Hessian"),
        };
        hess.copy_from_slice(&h[..q * q]);
        true
    }

    /// Whether ∇²f_i is computed with ∇f_i and memoised (an analytic Hessian, q ≤ 4).
    fn memoises_hessian(&self, q: usize) -> bool {
        self.objective.has_hessian() && q <= MEMO_HESS_Q
    }

    /// f_i, ∇f_i and (where available) ∇²f_i at ω, remembered under `key`.
    fn evaluate(&self, w: &[f64], key: MemoKey, q: usize) -> MemoEntry {
        let mut g = [0.0; 8];
        let (value, hess) = if self.memoises_hessian(q) {
            let mut h = [0.0; MEMO_HESS_Q * MEMO_HESS_Q];
            let v = self
                .objective
                .value_grad_hess(w, &mut g[..q], &mut h[..q * q]);
            (v, Some(h))
        } else {
            (self.objective.value_grad(w, &mut g[..q]), None)
        };
        let e = MemoEntry {
            value,
            grad: Some(g),
            hess,
        };
        self.remember(key, e);
        e
    }

    fn memo_lock(&self) -> std::sync::MutexGuard<'_, HashMap<MemoKey, MemoEntry>> {
        // A poisoned memo still holds only correct entries (each inserted whole).
        self.memo.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn remember(&self, key: MemoKey, e: MemoEntry) {
        let mut memo = self.memo_lock();
        if memo.len() >= MEMO_CAP {
            memo.clear();
        }
        memo.insert(key, e);
    }

    /// f_i at grid point `index` of the search grid, if `w` is that grid's resolution.
    pub(crate) fn grid_value(&self, grid_n: usize, index: usize) -> Option<f64> {
        (grid_n == self.grid_n)
            .then(|| self.grid_values.get(index).copied())
            .flatten()
    }

    /// Resolution of the cached search grid.
    pub(crate) fn grid_n(&self) -> usize {
        self.grid_n
    }
}

/// A short summary of an expert for reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExpertSummary {
    pub name: String,
    pub n_episodes: usize,
    pub n_params: usize,
    pub individual_weights: Vec<f64>,
    pub individual_loss: f64,
    pub feature_expectations: Option<Vec<f64>>,
}

impl From<&Expert> for ExpertSummary {
    fn from(e: &Expert) -> Self {
        ExpertSummary {
            name: e.name.clone(),
            n_episodes: e.n_episodes,
            n_params: e.n_params,
            individual_weights: e.individual_weights.clone(),
            individual_loss: e.individual_loss,
            feature_expectations: e.feature_expectations.clone(),
        }
    }
}
