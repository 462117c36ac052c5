//! The Σ-GIRL pipeline on one dataset: behavioural cloning → per-episode Jacobians →
//! zero-parameter filter → Σ-GIRL (or GIRL). The CLI's `fit`, the clustering of raw
//! demonstrations and the tests all go through here.

use serde::{Deserialize, Serialize};

use crate::data::{ActionSpace, Dataset};
use crate::error::{Error, Result};
use crate::girl::{self, Solution};
use crate::gradient::{gpomdp, Baseline, Jacobians};
use crate::policy::{
    BcReport, GaussianBcOptions, LinearGaussian, LinearSoftmax, Policy, SoftmaxBcOptions,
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
}

/// Settings of the whole pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct FitSettings {
    pub policy: PolicyKind,
    pub gaussian: GaussianBcOptions,
    pub softmax: SoftmaxBcOptions,
    pub baseline: Baseline,
    pub girl: girl::Settings,
}

/// Jacobians of a dataset under its cloned policy, with how they were obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClonedJacobians {
    /// After the zero-parameter filter.
    pub jacobians: Jacobians,
    pub bc: BcReport,
    /// Names of the parameters the filter dropped.
    pub dropped_params: Vec<String>,
}

/// BC on the dataset, then per-episode G(PO)MDP Jacobians, then the authors' filter (drop a
/// parameter whose Jacobian mean and std over episodes are within 1e-8 of zero for every
/// feature).
pub fn cloned_jacobians(data: &Dataset, settings: &FitSettings) -> Result<ClonedJacobians> {
    let kind = match (settings.policy, data.action_space()) {
        (PolicyKind::Auto, ActionSpace::Continuous { .. }) => PolicyKind::Gaussian,
        (PolicyKind::Auto, ActionSpace::Discrete { .. }) => PolicyKind::Softmax,
        (k, _) => k,
    };
    let (jac, bc, names) = match kind {
        PolicyKind::Gaussian => {
            let (p, bc) = LinearGaussian::fit(&data.episodes, &settings.gaussian)?;
            let jac = gpomdp(&data.episodes, &p, data.gamma, settings.baseline)?;
            (jac, bc, p.param_names(&data.state_names))
        }
        PolicyKind::Softmax => {
            let (p, bc) = LinearSoftmax::fit(&data.episodes, &settings.softmax)?;
            let jac = gpomdp(&data.episodes, &p, data.gamma, settings.baseline)?;
            (jac, bc, p.param_names(&data.state_names))
        }
        PolicyKind::Auto => unreachable!("resolved above"),
    };
    let (jacobians, dropped) = jac.filter_zero_params(1e-8)?;
    Ok(ClonedJacobians {
        jacobians,
        bc,
        dropped_params: dropped.iter().map(|&u| names[u].clone()).collect(),
    })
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
}

/// The whole pipeline on a dataset.
pub fn fit_dataset(data: &Dataset, settings: &FitSettings) -> Result<FitReport> {
    let cj = cloned_jacobians(data, settings)?;
    let solution = girl::solve(&cj.jacobians, &settings.girl)?;
    Ok(FitReport {
        solution,
        features: data.feature_names.clone(),
        bc: Some(cj.bc),
        dropped_params: cj.dropped_params,
    })
}

/// Σ-GIRL on precomputed per-episode Jacobians (after the zero filter).
pub fn fit_jacobians(
    jac: &Jacobians,
    features: Vec<String>,
    settings: &girl::Settings,
) -> Result<FitReport> {
    let (jac, dropped) = jac.filter_zero_params(1e-8)?;
    let features = if features.is_empty() {
        (0..jac.n_features()).map(|v| format!("phi{v}")).collect()
    } else if features.len() != jac.n_features() {
        return Err(Error::Invalid(format!(
            "{} feature names for Jacobians with {} features",
            features.len(),
            jac.n_features()
        )));
    } else {
        features
    };
    let solution = girl::solve(&jac, settings)?;
    Ok(FitReport {
        solution,
        features,
        bc: None,
        dropped_params: dropped.iter().map(|u| format!("param {u}")).collect(),
    })
}
