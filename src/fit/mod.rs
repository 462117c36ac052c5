//! The IRL pipeline — one path from episodes to an intention:
//!
//! ```text
//! episodes ─BC→ π_θ ─G(PO)MDP→ Ĵ_i (per episode) ─filter→ Ĵ_i (kept params) ─Σ-GIRL→ ω*, f(ω*), diagnostics
//! ```
//!
//! One settings type, [`IrlSettings`], configures every stage (policy class and BC options,
//! baseline, parameter filter, covariance, solver), and every user of the pipeline goes
//! through the functions of this module:
//!
//! - `regimewatch fit` — [`fit_dataset`] (demonstrations) or [`fit_jacobians`] (precomputed
//!   Jacobians);
//! - MI-Σ-GIRL experts built from demonstrations ([`crate::cluster::Expert::from_demonstrations`])
//!   — [`cloned_jacobians`], then the same solver;
//! - the Σ-GIRL interval cost of NS-Σ-GIRL ([`crate::cost::sigma_girl`]) — its own prefix-sum
//!   fast path for BC and the Jacobians (the same estimates, computed from sums), then
//!   [`filter_and_solve`].
//!
//! So a regime's ω equals `fit` on the same episodes (tested to 1e-9 in `tests/pipeline.rs`),
//! and a one-expert clustering equals `fit` on that expert.

use serde::{Deserialize, Serialize};

pub mod intervals;
pub mod uncertainty;

pub use intervals::{BootstrapSettings, WeightIntervals};

use crate::data::{ActionSpace, Dataset, Episode};
use crate::error::{Error, Result};
use crate::girl::{self, Solution};
use crate::gradient::{gpomdp, Baseline, Jacobians};
use crate::policy::{
    BcReport, GaussianBcOptions, LinearGaussian, LinearSoftmax, Mlp, MlpBcOptions, Policy,
    SoftmaxBcOptions,
};

/// Which policy class BC fits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// Gaussian for continuous actions, softmax for discrete ones.
    #[default]
    Auto,
    /// Linear-Gaussian a ~ N(θᵀ\[s;1\], σ²I).
    Gaussian,
    /// Linear softmax π(a|s) ∝ exp(θ_aᵀ\[s;1\]).
    Softmax,
    /// A one-hidden-layer perceptron ([`crate::policy::mlp`]): softmax head for discrete
    /// actions, Gaussian head for continuous ones.
    Mlp,
}

crate::base::choice::choice!(PolicyKind, "policy", [
    Auto => "auto": "Gaussian for continuous actions, softmax for discrete ones",
    Gaussian => "gaussian": "Linear-Gaussian a ~ N(θᵀ[s;1], σ²I)",
    Softmax => "softmax": "Linear softmax π(a|s) ∝ exp(θ_aᵀ[s;1])",
    Mlp => "mlp": "One-hidden-layer perceptron: softmax head (discrete) or Gaussian head (continuous)",
]);

impl PolicyKind {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Auto => "auto",
            PolicyKind::Gaussian => "gaussian",
            PolicyKind::Softmax => "softmax",
            PolicyKind::Mlp => "mlp",
        }
    }

    /// The policy class for actions of `space`: `Auto` resolves by the action kind; a class that
    /// cannot model the actions (a Gaussian over discrete indices, a softmax over continuous
    /// vectors) is refused.
    pub fn resolve(self, space: ActionSpace) -> Result<PolicyKind> {
        match (self, space) {
            (PolicyKind::Auto, ActionSpace::Continuous { .. }) => Ok(PolicyKind::Gaussian),
            (PolicyKind::Auto, ActionSpace::Discrete { .. }) => Ok(PolicyKind::Softmax),
            (PolicyKind::Gaussian, ActionSpace::Continuous { .. })
            | (PolicyKind::Softmax, ActionSpace::Discrete { .. })
            | (PolicyKind::Mlp, _) => Ok(self),
            (k, space) => Err(Error::setting(
                "policy",
                k.name(),
                format!(
                    "a policy class for {} actions ({})",
                    match space {
                        ActionSpace::Continuous { .. } => "continuous",
                        ActionSpace::Discrete { .. } => "discrete",
                    },
                    match space {
                        ActionSpace::Continuous { .. } => "gaussian, mlp or auto",
                        ActionSpace::Discrete { .. } => "softmax, mlp or auto",
                    }
                ),
            )),
        }
    }
}

/// The authors' parameter filter: a parameter whose Jacobian mean and std over episodes are
/// within this of zero for every feature is dropped (NumPy `isclose` against 0).
pub const DEFAULT_FILTER_TOL: f64 = 1e-8;

/// Settings of the whole IRL pipeline: BC → Jacobians → filter → Σ-GIRL.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IrlSettings {
    /// The policy class BC fits.
    pub policy: PolicyKind,
    /// Linear-Gaussian BC (continuous actions).
    pub gaussian: GaussianBcOptions,
    /// Linear-softmax BC (discrete actions).
    pub softmax: SoftmaxBcOptions,
    /// MLP BC (either action kind), used when `policy` is [`PolicyKind::Mlp`].
    #[serde(default)]
    pub mlp: MlpBcOptions,
    /// The G(PO)MDP baseline.
    pub baseline: Baseline,
    /// Tolerance of the zero-parameter filter ([`Jacobians::filter_zero_params`]).
    pub filter_tol: f64,
    /// Method (Σ-GIRL or GIRL), covariance estimate and simplex search.
    pub girl: girl::Settings,
}

impl Default for IrlSettings {
    /// The paper's: automatic policy class, σ = 1, optimal baseline, the authors' filter,
    /// Σ-GIRL with Ledoit–Wolf shrinkage.
    fn default() -> Self {
        IrlSettings {
            policy: PolicyKind::Auto,
            gaussian: GaussianBcOptions::default(),
            softmax: SoftmaxBcOptions::default(),
            mlp: MlpBcOptions::default(),
            baseline: Baseline::default(),
            filter_tol: DEFAULT_FILTER_TOL,
            girl: girl::Settings::default(),
        }
    }
}

impl IrlSettings {
    /// Sets the covariance estimate of the solver.
    pub fn covariance(mut self, c: girl::CovarianceKind) -> Self {
        self.girl.covariance = c;
        self
    }

    /// Checks every value (a setting out of range is [`Error::Setting`] with its name). The
    /// softmax options are checked when a softmax policy is cloned, so that they do not matter
    /// to a Gaussian fit; the MLP options are checked when the MLP is the policy class.
    pub fn validate(&self) -> Result<()> {
        if !(self.filter_tol >= 0.0 && self.filter_tol.is_finite()) {
            return Err(Error::setting(
                "filter_tol",
                self.filter_tol,
                "a finite number ≥ 0",
            ));
        }
        self.gaussian.validate()?;
        if self.policy == PolicyKind::Mlp {
            self.mlp.validate()?;
        }
        self.girl.validate()
    }
}

/// Jacobians of a dataset under its cloned policy, with how they were obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ClonedJacobians {
    /// After the zero-parameter filter.
    pub jacobians: Jacobians,
    pub bc: BcReport,
    /// Names of the parameters the filter dropped.
    pub dropped_params: Vec<String>,
}

/// BC → per-episode G(PO)MDP Jacobians → the parameter filter, on `episodes` with discount
/// `gamma`; `state_names` name the parameters in reports.
pub fn clone_episodes(
    episodes: &[Episode],
    gamma: f64,
    state_names: &[String],
    settings: &IrlSettings,
) -> Result<ClonedJacobians> {
    settings.validate()?;
    let first = episodes
        .first()
        .ok_or_else(|| Error::Invalid("behavioural cloning on no episodes".into()))?;
    let (jac, bc, names) = match settings.policy.resolve(first.actions().space())? {
        PolicyKind::Softmax => {
            let (p, bc) = LinearSoftmax::fit(episodes, &settings.softmax)?;
            let jac = gpomdp(episodes, &p, gamma, settings.baseline)?;
            (jac, bc, p.param_names(state_names))
        }
        PolicyKind::Mlp => {
            let (p, bc) = Mlp::fit(episodes, &settings.mlp)?;
            let jac = gpomdp(episodes, &p, gamma, settings.baseline)?;
            (jac, bc, p.param_names(state_names))
        }
        _ => {
            let (p, bc) = LinearGaussian::fit(episodes, &settings.gaussian)?;
            let jac = gpomdp(episodes, &p, gamma, settings.baseline)?;
            (jac, bc, p.param_names(state_names))
        }
    };
    let (jacobians, dropped) = jac.filter_zero_params(settings.filter_tol)?;
    Ok(ClonedJacobians {
        jacobians,
        bc,
        dropped_params: dropped.iter().map(|&u| names[u].clone()).collect(),
    })
}

/// [`clone_episodes`] on a dataset.
pub fn cloned_jacobians(data: &Dataset, settings: &IrlSettings) -> Result<ClonedJacobians> {
    clone_episodes(&data.episodes, data.gamma, &data.state_names, settings)
}

/// The last two stages on unfiltered per-episode Jacobians: the parameter filter, then the
/// solver. Returns the solution and the indices of the dropped parameters.
pub fn filter_and_solve(jac: &Jacobians, settings: &IrlSettings) -> Result<(Solution, Vec<usize>)> {
    let (jac, dropped) = jac.filter_zero_params(settings.filter_tol)?;
    Ok((girl::solve(&jac, &settings.girl)?, dropped))
}

/// The result of `fit`: the solution plus how the Jacobians were obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct FitReport {
    pub solution: Solution,
    /// Feature names, in weight order.
    pub features: Vec<String>,
    /// The BC report (absent for precomputed Jacobians).
    pub bc: Option<BcReport>,
    /// Parameters dropped by the zero filter (names, or indices for precomputed Jacobians).
    pub dropped_params: Vec<String>,
    /// Confidence intervals of the weights, when asked for ([`uncertainty`]).
    #[serde(default)]
    pub uncertainty: Option<WeightIntervals>,
}

/// The whole pipeline on episodes: BC → Jacobians → filter → Σ-GIRL.
pub fn fit_episodes(
    episodes: &[Episode],
    gamma: f64,
    state_names: &[String],
    feature_names: Vec<String>,
    settings: &IrlSettings,
) -> Result<FitReport> {
    let cj = clone_episodes(episodes, gamma, state_names, settings)?;
    let solution = girl::solve(&cj.jacobians, &settings.girl)?;
    Ok(FitReport {
        features: feature_names_or_default(feature_names, solution.n_features)?,
        solution,
        bc: Some(cj.bc),
        dropped_params: cj.dropped_params,
        uncertainty: None,
    })
}

/// The whole pipeline on a dataset.
pub fn fit_dataset(data: &Dataset, settings: &IrlSettings) -> Result<FitReport> {
    fit_episodes(
        &data.episodes,
        data.gamma,
        &data.state_names,
        data.feature_names.clone(),
        settings,
    )
}

/// Σ-GIRL on precomputed per-episode Jacobians: the filter and the solver of `settings`.
pub fn fit_jacobians(
    jac: &Jacobians,
    features: Vec<String>,
    settings: &IrlSettings,
) -> Result<FitReport> {
    settings.validate()?;
    let features = feature_names_or_default(features, jac.n_features())?;
    let (solution, dropped) = filter_and_solve(jac, settings)?;
    Ok(FitReport {
        solution,
        features,
        bc: None,
        dropped_params: dropped.iter().map(|u| format!("param {u}")).collect(),
        uncertainty: None,
    })
}

/// `names`, or `phi0, phi1, …` when empty; refused when the count is not q.
fn feature_names_or_default(names: Vec<String>, q: usize) -> Result<Vec<String>> {
    if names.is_empty() {
        Ok((0..q).map(|v| format!("phi{v}")).collect())
    } else if names.len() != q {
        Err(Error::Invalid(format!(
            "{} feature names for Jacobians with {q} features",
            names.len()
        )))
    } else {
        Ok(names)
    }
}
