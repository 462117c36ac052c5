//! Policy layer: behavioural cloning (BC) of the operator's policy, and its score function
//! ∇θ log π_θ(a|s), which the gradient layer turns into Jacobians.
//!
//! - [`gaussian::LinearGaussian`]: a ~ N(θᵀx, σ²I), x = [s; 1], for continuous actions;
//!   fitted by least squares from additive sufficient statistics (so intervals of episodes
//!   can be fitted from prefix sums).
//! - [`softmax::LinearSoftmax`]: π(a|s) ∝ exp(θ_aᵀx) for discrete actions; fitted by Newton's
//!   method with L2 regularisation and optional class weights.
//! - [`mlp::Mlp`]: one hidden layer (tanh or relu) with a softmax head (discrete actions) or a
//!   Gaussian head of fixed σ (continuous actions); fitted by L-BFGS with L2, class weights and
//!   early stopping on held-out episodes; score by backpropagation.

pub mod gaussian;
pub mod lbfgs;
pub mod mlp;
pub mod softmax;

use serde::{Deserialize, Serialize};

use crate::data::Episode;
use crate::error::Result;

pub use gaussian::{GaussianBcOptions, GaussianStats, LinearGaussian, SigmaRule};
pub use mlp::{Activation, Mlp, MlpBcOptions, MlpHead, MlpTraining};
pub use softmax::{ClassWeights, LinearSoftmax, SoftmaxBcOptions};

/// A differentiable stochastic policy π_θ with d parameters.
///
/// A policy scores only episodes of its own action kind and dimensions. [`Policy::check_episode`]
/// says whether an episode is one (an [`crate::Error::Invalid`] naming the mismatch if not);
/// callers check once per episode, before the per-step loop (as [`crate::gradient::gpomdp()`]
/// does), so the per-step [`Policy::score`] and [`Policy::log_prob`] stay branch-free. Given an
/// episode that fails the check they do not panic on the action kind, but their values are
/// meaningless.
pub trait Policy {
    /// Number of parameters d.
    fn n_params(&self) -> usize;
    /// Checks that `episode` has this policy's action kind (continuous or discrete), state
    /// dimension and action dimension (or number of actions).
    fn check_episode(&self, episode: &Episode) -> Result<()>;
    /// ∇θ log π_θ(a_t|s_t) at step `t` of `episode`, written into `out` (length d). `episode`
    /// must pass [`Policy::check_episode`].
    fn score(&self, episode: &Episode, t: usize, out: &mut [f64]);
    /// log π_θ(a_t|s_t) at step `t` of `episode` (which must pass [`Policy::check_episode`]).
    fn log_prob(&self, episode: &Episode, t: usize) -> f64;
    /// A name for each parameter (for reports of filtered parameters).
    fn param_names(&self, state_names: &[String]) -> Vec<String>;
}

/// The name of input i of x = [s; 1]: the state column's name, or `bias` for the last input.
pub(crate) fn input_name(i: usize, state_dim: usize, state_names: &[String]) -> String {
    if i == state_dim {
        "bias".to_string()
    } else {
        state_names
            .get(i)
            .cloned()
            .unwrap_or_else(|| format!("s{i}"))
    }
}

/// Per action, the fraction of its `counts[a]` steps predicted correctly (`correct[a]`), `None`
/// where the action never occurs ([`BcReport::per_action_accuracy`]).
pub(crate) fn per_action_accuracy(counts: &[usize], correct: &[usize]) -> Vec<Option<f64>> {
    counts
        .iter()
        .zip(correct)
        .map(|(&c, &ok)| (c > 0).then(|| ok as f64 / c as f64))
        .collect()
}

/// How well the cloned policy explains the demonstrations — the paper's check for a bad
/// state or policy design.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct BcReport {
    /// "gaussian", "softmax", "mlp-softmax" or "mlp-gaussian".
    pub policy: String,
    /// Number of steps fitted.
    pub n_steps: usize,
    /// Mean log-likelihood per step, (1/N) Σ log π(a_t|s_t).
    pub mean_log_likelihood: f64,
    /// Gaussian: R² of each action dimension.
    pub r2: Vec<f64>,
    /// Gaussian: the σ used (fixed or ML).
    pub sigma: Option<f64>,
    /// Softmax: fraction of steps whose most likely action is the demonstrated one.
    pub accuracy: Option<f64>,
    /// Softmax: per action, fraction of its steps predicted correctly (recall), `None` where
    /// the action never occurs.
    pub per_action_accuracy: Vec<Option<f64>>,
    /// Softmax: how often each action occurs.
    pub action_counts: Vec<usize>,
    /// Ridge / L2 strength actually used (a singular design raises it; see docs).
    pub regularization: f64,
    /// Optimiser iterations (softmax) — 0 for closed-form fits.
    pub iterations: usize,
    /// Whether the optimiser met its tolerance (MLP: or stopped early on the held-out loss).
    pub converged: bool,
    /// MLP: mean log-likelihood per held-out step (class-weighted as in training) at the kept
    /// parameters; `None` without a held-out share and for the linear policies.
    #[serde(default)]
    pub held_out_mean_log_likelihood: Option<f64>,
}
