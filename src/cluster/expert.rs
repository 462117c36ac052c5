//! One demonstrator as MI-Σ-GIRL sees it: its Σ-GIRL objective f_i, the normalising constant of
//! its likelihood (eq. 11), its own Σ-GIRL solution ω̂_i, and f_i on the simplex search grid
//! (computed once and reused by every weighted sum, see [`super::loss`]).

use serde::{Deserialize, Serialize};

use crate::data::{ActionSpace, Dataset};
use crate::error::{Error, Result};
use crate::girl::{self, CovarianceKind, SigmaGirlObjective, SimplexObjective, SimplexSettings};
use crate::gradient::{gpomdp, Baseline, Jacobians};
use crate::policy::{GaussianBcOptions, LinearGaussian, LinearSoftmax, SoftmaxBcOptions};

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
    objective: SigmaGirlObjective,
    /// f_i at every point of the simplex grid of resolution `grid_n`, in
    /// [`girl::simplex::grid_points`] order.
    grid_values: Vec<f64>,
    grid_n: usize,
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
        let problem = girl::Problem::new(jac, covariance, name)?;
        let log_normaliser = problem.log_likelihood(0.0);
        let objective = problem.objective.clone();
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
        let mut expert = Expert {
            name: name.to_string(),
            n_episodes: jac.n_episodes(),
            n_params: jac.n_params(),
            log_normaliser,
            individual_weights: Vec::new(),
            individual_loss: f64::INFINITY,
            feature_expectations: None,
            objective,
            grid_values,
            grid_n,
        };
        let fit = super::loss::fit_group(std::slice::from_ref(&expert), &[(0, 1.0)], simplex, &[]);
        if !fit.loss.is_finite() {
            return Err(Error::Degenerate(format!(
                "expert `{name}`: the Σ-GIRL objective is undefined everywhere on the simplex \
                 under the {} covariance",
                covariance.name()
            )));
        }
        expert.individual_weights = fit.weights;
        expert.individual_loss = fit.loss;
        Ok(expert)
    }

    /// The expert of demonstrations: behavioural cloning (linear softmax for discrete actions,
    /// linear Gaussian for continuous ones), per-episode G(PO)MDP Jacobians with the optimal
    /// baseline at the dataset's γ, the parameter filter at `filter_tol`, then
    /// [`from_jacobians`](Self::from_jacobians). Records the feature expectations.
    pub fn from_demonstrations(
        name: &str,
        data: &Dataset,
        bc: &BcOptions,
        covariance: CovarianceKind,
        simplex: &SimplexSettings,
    ) -> Result<Self> {
        let jac = match data.action_space() {
            ActionSpace::Discrete { .. } => {
                let (policy, _) = LinearSoftmax::fit(&data.episodes, &bc.softmax)?;
                gpomdp(&data.episodes, &policy, data.gamma, Baseline::Optimal)?
            }
            ActionSpace::Continuous { .. } => {
                let (policy, _) = LinearGaussian::fit(&data.episodes, &bc.gaussian)?;
                gpomdp(&data.episodes, &policy, data.gamma, Baseline::Optimal)?
            }
        };
        let (jac, _dropped) = jac
            .filter_zero_params(bc.filter_tol)
            .map_err(|e| Error::Degenerate(format!("expert `{name}`: {e}")))?;
        let mut expert = Expert::from_jacobians(name, &jac, covariance, simplex)?;
        expert.feature_expectations = Some(data.feature_expectations());
        Ok(expert)
    }

    /// Number of reward features q.
    pub fn n_features(&self) -> usize {
        self.objective.dim()
    }

    /// The Σ-GIRL objective f_i.
    pub fn objective(&self) -> &SigmaGirlObjective {
        &self.objective
    }

    /// f_i(ω): the expert's loss under the intention ω.
    pub fn loss(&self, w: &[f64]) -> f64 {
        self.objective.value(w)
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

/// Behavioural-cloning options for experts given as demonstrations.
#[derive(Clone, Debug, PartialEq)]
pub struct BcOptions {
    /// Softmax BC (discrete actions).
    pub softmax: SoftmaxBcOptions,
    /// Linear-Gaussian BC (continuous actions).
    pub gaussian: GaussianBcOptions,
    /// Parameter filter tolerance ([`Jacobians::filter_zero_params`]); default 1e-8, the
    /// authors' `isclose` against zero.
    pub filter_tol: f64,
}

impl Default for BcOptions {
    fn default() -> Self {
        BcOptions {
            softmax: SoftmaxBcOptions::default(),
            gaussian: GaussianBcOptions::default(),
            filter_tol: 1e-8,
        }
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
