//! A one-hidden-layer perceptron policy (the paper's highway and Twitter BC policy: 25-8-3 with a
//! softmax head, 235 parameters), for discrete (softmax head) or continuous (Gaussian head,
//! fixed σ) actions.
//!
//! ```text
//! z = W₁s + b₁ ∈ R^H,   h = g(z)  (g = tanh or relu, elementwise),   o = W₂h + b₂ ∈ R^K
//! softmax head:   π(a|s) = exp(o_a) / Σ_b exp(o_b)          ∂log π/∂o = e_a − π(·|s)
//! Gaussian head:  a ~ N(o, σ²I)                              ∂log π/∂o = (a − o)/σ²
//! ```
//!
//! The score ∇θ log π(a|s) by backpropagation of δ = ∂log π/∂o:
//!
//! ```text
//! ∂/∂W₂[k,j] = δ_k h_j,   ∂/∂b₂[k] = δ_k,
//! ε_j = g'(z_j) Σ_k W₂[k,j] δ_k,   ∂/∂W₁[j,i] = ε_j s_i,   ∂/∂b₁[j] = ε_j
//! ```
//!
//! with g'(z) = 1 − tanh²(z) or 1(z > 0) (relu's derivative is taken as 0 at the kink z = 0).
//! θ = (W₁ row-major H×ds, b₁, W₂ row-major K×H, b₂): the order of PyTorch's
//! `fc1.weight, fc1.bias, fc2.weight, fc2.bias`, so d = H·ds + H + K·H + K.
//!
//! **BC** ([`Mlp::fit`]) minimises the class-weighted, L2-regularised negative log-likelihood of
//! the training episodes,
//!
//! ```text
//! L(θ) = −(1/W) Σ_t w_{a_t} log π(a_t|s_t) + (λ/2)‖θ‖²     (Gaussian head: −log π ∝ ‖a − o‖²/2σ²)
//! ```
//!
//! by L-BFGS (memory m = 10, two-loop recursion, initial Hessian γI with γ = sᵀy/yᵀy, Armijo
//! backtracking from step 1, pairs with sᵀy ≤ 1e-12·‖s‖‖y‖ skipped), a hand-written optimiser of
//! ~60 lines: the problem is small and dense (hundreds of parameters, full batch) and the crate's
//! dependencies have no maintained quasi-Newton solver that works on plain slices without an
//! array framework. Stopping: ‖∇L‖∞ < tol, `max_iter` iterations, or **early stopping**: a
//! seeded share of the episodes (`holdout`, default 0.2) is held out, its weighted mean negative
//! log-likelihood is evaluated after each iteration, the parameters of the best iteration are
//! kept, and training stops after `patience` iterations without improvement.
//!
//! **Initialisation** (seeded, [`crate::base::rng`] stream 0 of `seed`): W₁\[j,i\] ~ U(±r₁)/sd_i with
//! r₁ = √(6/(ds+H)) (Glorot; √(6/ds) for relu) and sd_i the standard deviation of state column i
//! (1 where it is constant), b₁ = −W₁ s̄ (so every hidden unit starts centred on the data: the
//! parameterisation stays the raw one, only the starting point is scaled); W₂ ~ U(±√(6/(H+K))),
//! b₂ = 0 (softmax) or the mean action (Gaussian). The held-out episodes are drawn by a seeded
//! Fisher–Yates shuffle (stream 1 of `seed`).

use serde::{Deserialize, Serialize};

use super::{lbfgs, BcReport, ClassWeights, Policy, SigmaRule};
use crate::base::rng;
use crate::data::{Actions, Episode};
use crate::error::{Error, Result};

/// The hidden layer's nonlinearity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Activation {
    /// g(z) = tanh z.
    #[default]
    Tanh,
    /// g(z) = max(z, 0).
    Relu,
}

crate::base::choice::choice!(Activation, "activation", [
    Tanh => "tanh": "g(z) = tanh z",
    Relu => "relu": "g(z) = max(z, 0)",
]);

/// The output layer.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum MlpHead {
    /// π(a|s) = softmax(o)_a over K discrete actions.
    Softmax { n_actions: usize },
    /// a ~ N(o, σ²I) in R^da.
    Gaussian { action_dim: usize, sigma: f64 },
}

impl MlpHead {
    /// K or da: the width of the output layer.
    pub fn width(&self) -> usize {
        match *self {
            MlpHead::Softmax { n_actions } => n_actions,
            MlpHead::Gaussian { action_dim, .. } => action_dim,
        }
    }
}

/// BC options of the MLP policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct MlpBcOptions {
    /// Hidden units H ≥ 1 (default 8, the paper's).
    pub hidden: usize,
    pub activation: Activation,
    /// L2 strength λ ≥ 0 on every parameter (default 1e-3).
    pub l2: f64,
    /// Class weights of the likelihood (softmax head).
    pub class_weights: ClassWeights,
    /// σ of the Gaussian head: fixed, or the ML estimate √(SSE/(N·da)) after training (which is
    /// then done at σ = 1: the minimiser of the fixed-σ loss scales with σ only through λ).
    pub sigma: SigmaRule,
    /// L-BFGS iteration cap (default 500).
    pub max_iter: usize,
    /// Stop when ‖∇L‖∞ < tol (default 1e-6).
    pub tol: f64,
    /// L-BFGS memory m (default 10).
    pub memory: usize,
    /// Share of episodes held out for early stopping, in [0, 1) (default 0.2; 0 or fewer than
    /// two episodes: no early stopping).
    pub holdout: f64,
    /// Iterations without a better held-out loss before stopping (default 20).
    pub patience: usize,
    /// Seed of the initialisation and of the held-out split.
    pub seed: u64,
}

impl Default for MlpBcOptions {
    fn default() -> Self {
        MlpBcOptions {
            hidden: 8,
            activation: Activation::Tanh,
            l2: 1e-3,
            class_weights: ClassWeights::None,
            sigma: SigmaRule::Fixed(1.0),
            max_iter: 500,
            tol: 1e-6,
            memory: 10,
            holdout: 0.2,
            patience: 20,
            seed: 0,
        }
    }
}

impl MlpBcOptions {
    /// Checks every setting is in range: [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        if self.hidden == 0 {
            return Err(Error::setting("hidden", self.hidden, "≥ 1 hidden unit"));
        }
        if !(self.l2.is_finite() && self.l2 >= 0.0) {
            return Err(Error::setting("mlp.l2", self.l2, "a finite number ≥ 0"));
        }
        if self.max_iter == 0 {
            return Err(Error::setting("mlp.max_iter", self.max_iter, "≥ 1"));
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return Err(Error::setting("mlp.tol", self.tol, "a finite number ≥ 0"));
        }
        if self.memory == 0 {
            return Err(Error::setting("mlp.memory", self.memory, "≥ 1"));
        }
        if !(self.holdout >= 0.0 && self.holdout < 1.0) {
            return Err(Error::setting("holdout", self.holdout, "0 ≤ share < 1"));
        }
        if self.patience == 0 {
            return Err(Error::setting("patience", self.patience, "≥ 1"));
        }
        if let SigmaRule::Fixed(s) = self.sigma {
            if !(s > 0.0 && s.is_finite()) {
                return Err(Error::setting("sigma", s, "σ > 0"));
            }
        }
        self.class_weights.validate()?;
        Ok(())
    }
}

/// How training went (beyond the [`BcReport`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct MlpTraining {
    /// L(θ) on the training episodes at the start and after each iteration.
    pub train_loss: Vec<f64>,
    /// Weighted mean negative log-likelihood of the held-out episodes at the start and after
    /// each iteration (empty without a held-out share).
    pub held_out_loss: Vec<f64>,
    /// The iteration whose parameters were kept (0: the initialisation).
    pub best_iteration: usize,
    /// Indices of the held-out episodes.
    pub held_out: Vec<usize>,
    /// Why training stopped: `tolerance`, `max-iter`, `early-stop` or `line-search`.
    pub stop: String,
}

/// The MLP policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    pub state_dim: usize,
    pub hidden: usize,
    pub activation: Activation,
    pub head: MlpHead,
    /// θ = (W₁, b₁, W₂, b₂), see the module docs.
    pub theta: Vec<f64>,
}

/// Per-step forward values.
struct Work {
    /// h = g(z), H.
    h: Vec<f64>,
    /// g'(z), H.
    dg: Vec<f64>,
    /// o, then δ = ∂log π/∂o, K.
    o: Vec<f64>,
}

impl Mlp {
    /// Number of parameters of an H-unit network on ds inputs with `width` outputs.
    pub fn n_params_of(state_dim: usize, hidden: usize, width: usize) -> usize {
        hidden * state_dim + hidden + width * hidden + width
    }

    /// A policy with given parameters.
    pub fn new(
        state_dim: usize,
        hidden: usize,
        activation: Activation,
        head: MlpHead,
        theta: Vec<f64>,
    ) -> Result<Self> {
        if hidden == 0 {
            return Err(Error::setting("hidden", hidden, "≥ 1 hidden unit"));
        }
        let width = head.width();
        if width == 0 {
            return Err(Error::Invalid("an MLP head with no outputs".into()));
        }
        if let MlpHead::Gaussian { sigma, .. } = head {
            if !(sigma > 0.0 && sigma.is_finite()) {
                return Err(Error::setting("sigma", sigma, "σ > 0"));
            }
        }
        let d = Self::n_params_of(state_dim, hidden, width);
        if theta.len() != d {
            return Err(Error::Invalid(format!(
                "θ has {} entries, expected H·ds + H + K·H + K = {d}",
                theta.len()
            )));
        }
        Ok(Mlp {
            state_dim,
            hidden,
            activation,
            head,
            theta,
        })
    }

    fn work(&self) -> Work {
        Work {
            h: vec![0.0; self.hidden],
            dg: vec![0.0; self.hidden],
            o: vec![0.0; self.head.width()],
        }
    }

    /// Offsets of b₁, W₂, b₂ in θ.
    fn offsets(&self) -> (usize, usize, usize) {
        let (ds, hn, k) = (self.state_dim, self.hidden, self.head.width());
        let b1 = hn * ds;
        let w2 = b1 + hn;
        (b1, w2, w2 + k * hn)
    }

    /// Forward pass of θ at s: h, g'(z) and o into `w`.
    fn forward_with(&self, theta: &[f64], s: &[f64], w: &mut Work) {
        let (ds, hn) = (self.state_dim, self.hidden);
        let (ob1, ow2, ob2) = self.offsets();
        for j in 0..hn {
            let row = &theta[j * ds..(j + 1) * ds];
            let z = theta[ob1 + j] + row.iter().zip(s).map(|(a, b)| a * b).sum::<f64>();
            match self.activation {
                Activation::Tanh => {
                    let t = z.tanh();
                    w.h[j] = t;
                    w.dg[j] = 1.0 - t * t;
                }
                Activation::Relu => {
                    w.h[j] = z.max(0.0);
                    w.dg[j] = if z > 0.0 { 1.0 } else { 0.0 };
                }
            }
        }
        for (k, o) in w.o.iter_mut().enumerate() {
            let row = &theta[ow2 + k * hn..ow2 + (k + 1) * hn];
            *o = theta[ob2 + k] + row.iter().zip(&w.h).map(|(a, b)| a * b).sum::<f64>();
        }
    }

    /// Turns o into δ = ∂log π/∂o for action `a` (discrete index, or the continuous vector) and
    /// returns log π(a|s). `a_disc` is `usize::MAX` for a continuous action.
    fn head_delta(&self, o: &mut [f64], a_disc: usize, a_cont: &[f64]) -> f64 {
        match self.head {
            MlpHead::Softmax { .. } => {
                let max = o.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                let mut sum = 0.0;
                for v in o.iter_mut() {
                    *v = (*v - max).exp();
                    sum += *v;
                }
                let mut logp = f64::NAN;
                for (b, v) in o.iter_mut().enumerate() {
                    let p = *v / sum;
                    if b == a_disc {
                        logp = p.max(1e-300).ln();
                        *v = 1.0 - p;
                    } else {
                        *v = -p;
                    }
                }
                logp
            }
            MlpHead::Gaussian { action_dim, sigma } => {
                let s2 = sigma * sigma;
                let mut sse = 0.0;
                for (v, a) in o.iter_mut().zip(a_cont) {
                    let r = a - *v;
                    sse += r * r;
                    *v = r / s2;
                }
                -0.5 * action_dim as f64 * (std::f64::consts::TAU * s2).ln() - sse / (2.0 * s2)
            }
        }
    }

    /// Adds `coef`·∇θ log π into `grad` by backpropagation, given the forward values with
    /// `w.o` = δ.
    fn backward_with(&self, theta: &[f64], s: &[f64], w: &Work, coef: f64, grad: &mut [f64]) {
        let (ds, hn) = (self.state_dim, self.hidden);
        let (ob1, ow2, ob2) = self.offsets();
        for (k, &dk) in w.o.iter().enumerate() {
            let c = coef * dk;
            grad[ob2 + k] += c;
            for (g, h) in grad[ow2 + k * hn..ow2 + (k + 1) * hn].iter_mut().zip(&w.h) {
                *g += c * h;
            }
        }
        for j in 0..hn {
            let mut e = 0.0;
            for (k, &dk) in w.o.iter().enumerate() {
                e += theta[ow2 + k * hn + j] * dk;
            }
            let e = coef * e * w.dg[j];
            if e == 0.0 {
                continue;
            }
            grad[ob1 + j] += e;
            for (g, x) in grad[j * ds..(j + 1) * ds].iter_mut().zip(s) {
                *g += e * x;
            }
        }
    }

    /// The action of step t: (index or `usize::MAX`, continuous vector or empty).
    fn action_of(episode: &Episode, t: usize) -> (usize, &[f64]) {
        match episode.actions() {
            Actions::Discrete { .. } => (episode.discrete_action(t).unwrap_or(usize::MAX), &[]),
            Actions::Continuous { .. } => (usize::MAX, episode.continuous_action(t)),
        }
    }

    /// π(·|s) (softmax head) or the mean action (Gaussian head) into `out` (length K or da).
    pub fn output(&self, s: &[f64], out: &mut [f64]) {
        let mut w = self.work();
        self.forward_with(&self.theta, s, &mut w);
        if let MlpHead::Softmax { .. } = self.head {
            let max = w.o.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            let sum: f64 = w.o.iter().map(|v| (v - max).exp()).sum();
            for (o, v) in out.iter_mut().zip(&w.o) {
                *o = (v - max).exp() / sum;
            }
        } else {
            out.copy_from_slice(&w.o);
        }
    }

    /// Why `episode` cannot be scored by this policy (`None` when it can).
    fn mismatch(&self, episode: &Episode) -> Option<String> {
        let ds = episode.state_dim();
        match (episode.actions(), self.head) {
            (Actions::Discrete { n_actions, .. }, MlpHead::Softmax { n_actions: k })
                if *n_actions == k && ds == self.state_dim =>
            {
                None
            }
            (Actions::Continuous { dim, .. }, MlpHead::Gaussian { action_dim, .. })
                if *dim == action_dim && ds == self.state_dim =>
            {
                None
            }
            (Actions::Discrete { n_actions, .. }, MlpHead::Softmax { n_actions: k }) => {
                Some(format!(
                    "the MLP policy has ds = {}, K = {k} actions; the episode has ds = {ds}, \
                     K = {n_actions}",
                    self.state_dim
                ))
            }
            (Actions::Continuous { dim, .. }, MlpHead::Gaussian { action_dim, .. }) => {
                Some(format!(
                    "the MLP policy has ds = {}, da = {action_dim}; the episode has ds = {ds}, \
                     da = {dim}",
                    self.state_dim
                ))
            }
            (Actions::Discrete { .. }, _) => Some(
                "the MLP policy (Gaussian head) scores continuous actions; the episode's are \
                 discrete"
                    .into(),
            ),
            (Actions::Continuous { .. }, _) => Some(
                "the MLP policy (softmax head) scores discrete actions; the episode's are \
                 continuous"
                    .into(),
            ),
        }
    }

    /// BC (see the module docs): the fitted policy and its report.
    pub fn fit(episodes: &[Episode], opts: &MlpBcOptions) -> Result<(Self, BcReport)> {
        let (p, r, _) = Self::fit_detailed(episodes, opts)?;
        Ok((p, r))
    }

    /// [`Mlp::fit`] with the training curves.
    pub fn fit_detailed(
        episodes: &[Episode],
        opts: &MlpBcOptions,
    ) -> Result<(Self, BcReport, MlpTraining)> {
        opts.validate()?;
        let first = episodes
            .first()
            .ok_or_else(|| Error::Invalid("behavioural cloning on no episodes".into()))?;
        let ds = first.state_dim();
        let hn = opts.hidden;
        let train_sigma = match opts.sigma {
            SigmaRule::Fixed(s) => s,
            SigmaRule::MaxLikelihood => 1.0,
        };
        let head = match first.actions() {
            Actions::Discrete { n_actions, .. } => MlpHead::Softmax {
                n_actions: *n_actions,
            },
            Actions::Continuous { dim, .. } => MlpHead::Gaussian {
                action_dim: *dim,
                sigma: train_sigma,
            },
        };
        let k = head.width();
        let d = Self::n_params_of(ds, hn, k);
        let mut pol = Mlp::new(ds, hn, opts.activation, head, vec![0.0; d])?;
        // Every episode checked once against episode 0's shape.
        let mut counts = vec![
            0usize;
            if matches!(head, MlpHead::Softmax { .. }) {
                k
            } else {
                0
            }
        ];
        let mut n_steps = 0usize;
        let mut s_sum = vec![0.0; ds];
        let mut s_sq = vec![0.0; ds];
        let mut a_sum = vec![0.0; k];
        for (i, e) in episodes.iter().enumerate() {
            if let Some(why) = pol.mismatch(e) {
                return Err(Error::Invalid(format!("episode {i}: {why}")));
            }
            for t in 0..e.len() {
                for (j, x) in e.state(t).iter().enumerate() {
                    s_sum[j] += x;
                    s_sq[j] += x * x;
                }
                match e.actions() {
                    Actions::Discrete { values, .. } => counts[values[t]] += 1,
                    Actions::Continuous { .. } => {
                        for (m, a) in a_sum.iter_mut().zip(e.continuous_action(t)) {
                            *m += a;
                        }
                    }
                }
            }
            n_steps += e.len();
        }
        if n_steps == 0 {
            return Err(Error::Invalid("behavioural cloning on no steps".into()));
        }
        // (Given weights are finite and nonnegative: `opts.validate` checked them.)
        let cw: Vec<f64> = match head {
            MlpHead::Gaussian { .. } => vec![1.0; k],
            MlpHead::Softmax { .. } => opts.class_weights.weights(&counts, n_steps)?,
        };
        // Seeded initialisation.
        let nf = n_steps as f64;
        let mut r = rng::stream(opts.seed, 0);
        let r1 = match opts.activation {
            Activation::Tanh => (6.0 / (ds + hn) as f64).sqrt(),
            Activation::Relu => (6.0 / ds.max(1) as f64).sqrt(),
        };
        let r2 = (6.0 / (hn + k) as f64).sqrt();
        let (ob1, ow2, ob2) = pol.offsets();
        for j in 0..hn {
            let mut b = 0.0;
            for i in 0..ds {
                let mean = s_sum[i] / nf;
                let var = (s_sq[i] / nf - mean * mean).max(0.0);
                let sd = if var.sqrt() > 1e-12 { var.sqrt() } else { 1.0 };
                let wji = (2.0 * rng::uniform(&mut r) - 1.0) * r1 / sd;
                pol.theta[j * ds + i] = wji;
                b -= wji * mean;
            }
            pol.theta[ob1 + j] = b;
        }
        for v in &mut pol.theta[ow2..ob2] {
            *v = (2.0 * rng::uniform(&mut r) - 1.0) * r2;
        }
        if let MlpHead::Gaussian { .. } = head {
            for (v, m) in pol.theta[ob2..].iter_mut().zip(&a_sum) {
                *v = m / nf;
            }
        }
        // Seeded held-out split of whole episodes.
        let n_ep = episodes.len();
        let n_hold = if n_ep >= 2 {
            ((opts.holdout * n_ep as f64).round() as usize).min(n_ep - 1)
        } else {
            0
        };
        let mut order: Vec<usize> = (0..n_ep).collect();
        let mut rs = rng::stream(opts.seed, 1);
        for i in (1..n_ep).rev() {
            order.swap(i, rng::index(&mut rs, i + 1));
        }
        let mut held_out: Vec<usize> = order[..n_hold].to_vec();
        held_out.sort_unstable();
        let mut train: Vec<usize> = order[n_hold..].to_vec();
        train.sort_unstable();
        let train_eps: Vec<&Episode> = train.iter().map(|&i| &episodes[i]).collect();
        let hold_eps: Vec<&Episode> = held_out.iter().map(|&i| &episodes[i]).collect();
        let wsum = |eps: &[&Episode]| -> f64 {
            eps.iter()
                .map(|e| match e.actions() {
                    Actions::Discrete { values, .. } => values.iter().map(|&a| cw[a]).sum(),
                    Actions::Continuous { .. } => e.len() as f64,
                })
                .sum()
        };
        let w_train = wsum(&train_eps);
        if !(w_train > 0.0) {
            return Err(Error::Invalid(
                "every training step has class weight 0".into(),
            ));
        }
        let w_hold = wsum(&hold_eps);
        // Weighted mean NLL of `eps` at θ, and (optionally) its gradient.
        let nll = |theta: &[f64], eps: &[&Episode], wtot: f64, grad: Option<&mut [f64]>| -> f64 {
            let mut w = pol.work();
            let mut loss = 0.0;
            let mut g = grad;
            if let Some(g) = g.as_deref_mut() {
                g.iter_mut().for_each(|v| *v = 0.0);
            }
            for e in eps {
                for t in 0..e.len() {
                    let (a, ac) = Self::action_of(e, t);
                    let wt = if a == usize::MAX { 1.0 } else { cw[a] };
                    if wt == 0.0 {
                        continue;
                    }
                    let s = e.state(t);
                    pol.forward_with(theta, s, &mut w);
                    let lp = pol.head_delta(&mut w.o, a, ac);
                    loss -= wt * lp;
                    if let Some(g) = g.as_deref_mut() {
                        pol.backward_with(theta, s, &w, -wt / wtot, g);
                    }
                }
            }
            loss / wtot
        };
        let l2 = opts.l2;
        let objective = |theta: &[f64], grad: Option<&mut [f64]>| -> f64 {
            let reg = 0.5 * l2 * theta.iter().map(|t| t * t).sum::<f64>();
            match grad {
                Some(g) => {
                    let v = nll(theta, &train_eps, w_train, Some(&mut *g));
                    for (gi, th) in g.iter_mut().zip(theta) {
                        *gi += l2 * th;
                    }
                    v + reg
                }
                None => nll(theta, &train_eps, w_train, None) + reg,
            }
        };
        let held = |theta: &[f64]| -> Option<f64> {
            (w_hold > 0.0).then(|| nll(theta, &hold_eps, w_hold, None))
        };

        // L-BFGS with Armijo backtracking and early stopping on the held-out loss.
        let fitted = lbfgs::minimize(
            pol.theta.clone(),
            objective,
            held,
            &lbfgs::LbfgsSettings {
                max_iter: opts.max_iter,
                tol: opts.tol,
                memory: opts.memory,
                patience: opts.patience,
            },
        );
        let lbfgs::LbfgsOutcome {
            theta: best_theta,
            iterations,
            best_iteration,
            train_loss,
            held_out_loss,
            stop,
        } = fitted;
        pol.theta = best_theta;

        // σ by ML after training, if asked.
        let mut sse = vec![0.0; k];
        let mut w = pol.work();
        let mut correct = vec![0usize; counts.len()];
        let mut ll = 0.0;
        let mut a_sq = vec![0.0; k];
        for e in episodes {
            for t in 0..e.len() {
                let (a, ac) = Self::action_of(e, t);
                pol.forward_with(&pol.theta, e.state(t), &mut w);
                if a != usize::MAX {
                    let bestk = (0..k)
                        .max_by(|&i, &j| w.o[i].total_cmp(&w.o[j]).then(j.cmp(&i)))
                        .unwrap_or(0);
                    if bestk == a {
                        correct[a] += 1;
                    }
                } else {
                    for j in 0..k {
                        let r = ac[j] - w.o[j];
                        sse[j] += r * r;
                        a_sq[j] += ac[j] * ac[j];
                    }
                }
                ll += pol.head_delta(&mut w.o, a, ac);
            }
        }
        let mut report_sigma = None;
        let mut r2 = Vec::new();
        if let MlpHead::Gaussian { action_dim, .. } = head {
            let sse_total: f64 = sse.iter().sum();
            let sigma = match opts.sigma {
                SigmaRule::Fixed(s) => s,
                SigmaRule::MaxLikelihood => (sse_total / (nf * k as f64)).sqrt().max(1e-12),
            };
            pol.head = MlpHead::Gaussian { action_dim, sigma };
            ll = -0.5 * k as f64 * (std::f64::consts::TAU * sigma * sigma).ln() * nf
                - sse_total / (2.0 * sigma * sigma);
            report_sigma = Some(sigma);
            r2 = (0..k)
                .map(|j| {
                    let sst = a_sq[j] - a_sum[j] * a_sum[j] / nf;
                    if sst > 0.0 {
                        1.0 - sse[j] / sst
                    } else {
                        f64::NAN
                    }
                })
                .collect();
        }
        let held_out_ll = held_out_loss.get(best_iteration).map(|h| -h);
        let is_softmax = matches!(head, MlpHead::Softmax { .. });
        let total_correct: usize = correct.iter().sum();
        let report = BcReport {
            policy: format!("mlp-{}", if is_softmax { "softmax" } else { "gaussian" }),
            n_steps,
            mean_log_likelihood: ll / nf,
            r2,
            sigma: report_sigma,
            accuracy: is_softmax.then(|| total_correct as f64 / nf),
            per_action_accuracy: super::per_action_accuracy(&counts, &correct),
            action_counts: counts,
            regularization: opts.l2,
            iterations,
            converged: stop == "tolerance" || stop == "early-stop",
            held_out_mean_log_likelihood: held_out_ll,
        };
        let training = MlpTraining {
            train_loss,
            held_out_loss,
            best_iteration,
            held_out,
            stop: stop.to_string(),
        };
        Ok((pol, report, training))
    }
}

impl Policy for Mlp {
    fn n_params(&self) -> usize {
        self.theta.len()
    }

    fn check_episode(&self, episode: &Episode) -> Result<()> {
        match self.mismatch(episode) {
            None => Ok(()),
            Some(why) => Err(Error::Invalid(why)),
        }
    }

    fn score(&self, episode: &Episode, t: usize, out: &mut [f64]) {
        out.iter_mut().for_each(|v| *v = 0.0);
        let mut w = self.work();
        let s = episode.state(t);
        let (a, ac) = Self::action_of(episode, t);
        self.forward_with(&self.theta, s, &mut w);
        self.head_delta(&mut w.o, a, ac);
        self.backward_with(&self.theta, s, &w, 1.0, out);
    }

    fn log_prob(&self, episode: &Episode, t: usize) -> f64 {
        let mut w = self.work();
        let (a, ac) = Self::action_of(episode, t);
        self.forward_with(&self.theta, episode.state(t), &mut w);
        self.head_delta(&mut w.o, a, ac)
    }

    fn param_names(&self, state_names: &[String]) -> Vec<String> {
        let (ds, hn) = (self.state_dim, self.hidden);
        let out_name = match self.head {
            MlpHead::Softmax { .. } => "a",
            MlpHead::Gaussian { .. } => "mean",
        };
        let mut names = Vec::with_capacity(self.n_params());
        for j in 0..hn {
            for i in 0..ds {
                let input = super::input_name(i, ds, state_names);
                names.push(format!("W1[h{j}, {input}]"));
            }
        }
        for j in 0..hn {
            names.push(format!("b1[h{j}]"));
        }
        for k in 0..self.head.width() {
            for j in 0..hn {
                names.push(format!("W2[{out_name}{k}, h{j}]"));
            }
        }
        for k in 0..self.head.width() {
            names.push(format!("b2[{out_name}{k}]"));
        }
        names
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Seeded episodes on ds = 3 states in [−1, 1]: discrete actions from `K` classes drawn from
    /// a linear softmax of the state, or continuous 2-D actions linear in the state plus noise.
    fn episodes(discrete: bool, n_ep: usize, len: usize, seed: u64) -> Vec<Episode> {
        let mut r = rng::seeded(seed);
        (0..n_ep)
            .map(|_| {
                let mut states = Vec::new();
                let mut disc = Vec::new();
                let mut cont = Vec::new();
                for _ in 0..len {
                    let s: Vec<f64> = (0..3).map(|_| 2.0 * rng::uniform(&mut r) - 1.0).collect();
                    let logits = [0.0, 2.0 * s[0] - s[1], 1.5 * s[2] - 0.5];
                    let m = logits.iter().cloned().fold(f64::MIN, f64::max);
                    let z: f64 = logits.iter().map(|l| (l - m).exp()).sum();
                    let u = rng::uniform(&mut r);
                    let mut acc = 0.0;
                    let mut a = 2;
                    for (b, l) in logits.iter().enumerate() {
                        acc += (l - m).exp() / z;
                        if u < acc {
                            a = b;
                            break;
                        }
                    }
                    disc.push(a);
                    cont.push(s[0] * s[1] + 0.3 * rng::standard_normal(&mut r));
                    cont.push((2.0 * s[2]).tanh() + 0.3 * rng::standard_normal(&mut r));
                    states.extend(s);
                }
                let actions = if discrete {
                    Actions::Discrete {
                        n_actions: 3,
                        values: disc,
                    }
                } else {
                    Actions::Continuous {
                        dim: 2,
                        values: cont,
                    }
                };
                Episode::new("t", 3, states, actions, 1, vec![0.0; len]).unwrap()
            })
            .collect()
    }

    fn random_policy(discrete: bool, activation: Activation, seed: u64) -> Mlp {
        let head = if discrete {
            MlpHead::Softmax { n_actions: 3 }
        } else {
            MlpHead::Gaussian {
                action_dim: 2,
                sigma: 0.7,
            }
        };
        let d = Mlp::n_params_of(3, 5, head.width());
        let mut r = rng::seeded(seed);
        let theta = (0..d).map(|_| 2.0 * rng::uniform(&mut r) - 1.0).collect();
        Mlp::new(3, 5, activation, head, theta).unwrap()
    }

    /// Smallest |z_j| of the hidden pre-activations at s.
    fn min_abs_preactivation(p: &Mlp, s: &[f64]) -> f64 {
        (0..p.hidden)
            .map(|j| {
                let z = p.theta[p.offsets().0 + j]
                    + (0..p.state_dim)
                        .map(|i| p.theta[j * p.state_dim + i] * s[i])
                        .sum::<f64>();
                z.abs()
            })
            .fold(f64::INFINITY, f64::min)
    }

    #[test]
    fn score_equals_central_finite_differences_for_every_parameter() {
        let h = 1e-6;
        for discrete in [true, false] {
            for activation in [Activation::Tanh, Activation::Relu] {
                let eps = episodes(discrete, 1, 40, 11);
                let e = &eps[0];
                let mut p = random_policy(discrete, activation, 5);
                let d = p.n_params();
                let mut score = vec![0.0; d];
                let mut worst = 0.0f64;
                let mut checked = 0;
                for t in 0..e.len() {
                    // relu: only steps away from the kink, so that ±h stays on one side.
                    if activation == Activation::Relu
                        && min_abs_preactivation(&p, e.state(t)) < 1e-3
                    {
                        continue;
                    }
                    checked += 1;
                    p.score(e, t, &mut score);
                    for u in 0..d {
                        let th = p.theta[u];
                        p.theta[u] = th + h;
                        let up = p.log_prob(e, t);
                        p.theta[u] = th - h;
                        let down = p.log_prob(e, t);
                        p.theta[u] = th;
                        let fd = (up - down) / (2.0 * h);
                        worst = worst.max((fd - score[u]).abs() / (1.0 + fd.abs()));
                    }
                }
                assert!(checked >= 20, "{discrete} {activation}: {checked} steps");
                eprintln!(
                    "discrete {discrete}, {activation}: {checked} steps × {d} parameters, \
                     worst relative error {worst:.1e}"
                );
                // Observed: 3e-10 (softmax head), 9e-10 (Gaussian head), tanh and relu alike;
                // central differences at h = 1e-6 are accurate to ~1e-9.
                assert!(
                    worst < 1e-7,
                    "{discrete} {activation}: worst error {worst:e}"
                );
            }
        }
    }

    #[test]
    fn log_prob_is_normalised() {
        // Softmax head: Σ_a π(a|s) = 1; Gaussian head: the density of N(o, σ²I).
        let p = random_policy(true, Activation::Tanh, 2);
        let mut out = [0.0; 3];
        p.output(&[0.3, -0.2, 0.9], &mut out);
        assert!((out.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        let e = Episode::new(
            "one",
            3,
            vec![0.3, -0.2, 0.9],
            Actions::Discrete {
                n_actions: 3,
                values: vec![1],
            },
            1,
            vec![0.0],
        )
        .unwrap();
        assert!((p.log_prob(&e, 0) - out[1].ln()).abs() < 1e-12);
        let g = random_policy(false, Activation::Relu, 2);
        let mut mean = [0.0; 2];
        g.output(&[0.3, -0.2, 0.9], &mut mean);
        let e = Episode::new(
            "one",
            3,
            vec![0.3, -0.2, 0.9],
            Actions::Continuous {
                dim: 2,
                values: vec![mean[0] + 0.7, mean[1]],
            },
            1,
            vec![0.0],
        )
        .unwrap();
        let want = -(std::f64::consts::TAU * 0.49).ln() - 0.5;
        assert!((g.log_prob(&e, 0) - want).abs() < 1e-12);
    }

    #[test]
    fn training_is_bit_identical_for_a_seed_and_lowers_the_held_out_loss() {
        for discrete in [true, false] {
            let eps = episodes(discrete, 20, 50, 3);
            let opts = MlpBcOptions {
                hidden: 6,
                seed: 7,
                ..Default::default()
            };
            let (a, ra, ta) = Mlp::fit_detailed(&eps, &opts).unwrap();
            let (b, rb, tb) = Mlp::fit_detailed(&eps, &opts).unwrap();
            let bits = |p: &Mlp| p.theta.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&a), bits(&b));
            assert_eq!(ra, rb);
            assert_eq!(ta, tb);
            let (c, _, tc) = Mlp::fit_detailed(
                &eps,
                &MlpBcOptions {
                    seed: 8,
                    ..opts.clone()
                },
            )
            .unwrap();
            assert_ne!(bits(&a), bits(&c));
            assert_ne!(ta.held_out, tc.held_out, "another seed, another split");
            // 20 episodes, 20 % held out.
            assert_eq!(ta.held_out.len(), 4);
            let h = &ta.held_out_loss;
            assert_eq!(h.len(), ta.train_loss.len());
            assert!(
                h[ta.best_iteration] < 0.9 * h[0],
                "{discrete}: held-out loss {} → {}",
                h[0],
                h[ta.best_iteration]
            );
            assert!(ta.train_loss.last() < ta.train_loss.first());
            eprintln!(
                "discrete {discrete}: held-out loss {:.4} → {:.4} (iteration {}, stop {})",
                h[0], h[ta.best_iteration], ta.best_iteration, ta.stop
            );
            assert!(ra.converged, "{ra:?} {}", ta.stop);
            assert_eq!(ra.held_out_mean_log_likelihood, Some(-h[ta.best_iteration]));
            if discrete {
                // The data come from a softmax whose best accuracy is ≈ 0.6–0.7.
                assert!(ra.accuracy.unwrap() > 0.55, "{ra:?}");
                assert_eq!(ra.per_action_accuracy.len(), 3);
            } else {
                // Both means are smooth functions the network can fit: R² well above 0.
                assert!(ra.r2.iter().all(|&r| r > 0.3), "{ra:?}");
                assert_eq!(ra.sigma, Some(1.0));
            }
        }
    }

    #[test]
    fn class_weights_and_ml_sigma_are_used() {
        let eps = episodes(false, 10, 50, 4);
        let (p, r) = Mlp::fit(
            &eps,
            &MlpBcOptions {
                sigma: SigmaRule::MaxLikelihood,
                ..Default::default()
            },
        )
        .unwrap();
        // Noise sd 0.3 plus the fit's error.
        let s = r.sigma.unwrap();
        assert!(s > 0.25 && s < 0.6, "{s}");
        assert!(matches!(p.head, MlpHead::Gaussian { sigma, .. } if sigma == s));
        let eps = episodes(true, 10, 50, 4);
        let plain = Mlp::fit(&eps, &MlpBcOptions::default()).unwrap().1;
        let heavy = Mlp::fit(
            &eps,
            &MlpBcOptions {
                class_weights: ClassWeights::Given(vec![0.01, 0.01, 10.0]),
                ..Default::default()
            },
        )
        .unwrap()
        .1;
        let recall2 = |r: &BcReport| r.per_action_accuracy[2].unwrap();
        assert!(recall2(&heavy) > recall2(&plain), "{heavy:?} vs {plain:?}");
        match Mlp::fit(
            &eps,
            &MlpBcOptions {
                class_weights: ClassWeights::Given(vec![1.0, 1.0]),
                ..Default::default()
            },
        ) {
            Err(Error::Invalid(why)) => assert!(why.contains("expected 3"), "{why}"),
            other => panic!("expected Error::Invalid, got {other:?}"),
        }
    }

    #[test]
    fn bad_settings_and_mismatched_episodes_are_clear_errors() {
        let eps = episodes(true, 3, 10, 1);
        let cases = [
            (
                MlpBcOptions {
                    hidden: 0,
                    ..Default::default()
                },
                "hidden",
            ),
            (
                MlpBcOptions {
                    holdout: 1.0,
                    ..Default::default()
                },
                "holdout",
            ),
            (
                MlpBcOptions {
                    l2: -1.0,
                    ..Default::default()
                },
                "mlp.l2",
            ),
            (
                MlpBcOptions {
                    max_iter: 0,
                    ..Default::default()
                },
                "mlp.max_iter",
            ),
            (
                MlpBcOptions {
                    sigma: SigmaRule::Fixed(0.0),
                    ..Default::default()
                },
                "sigma",
            ),
        ];
        for (opts, want) in cases {
            match Mlp::fit(&eps, &opts) {
                Err(Error::Setting { name, .. }) => assert_eq!(name, want),
                other => panic!("expected Error::Setting {want}, got {other:?}"),
            }
        }
        match "sigmoid".parse::<Activation>() {
            Err(Error::Setting { name, expected, .. }) => {
                assert_eq!(name, "activation");
                assert!(expected.contains("tanh") && expected.contains("relu"));
            }
            other => panic!("expected Error::Setting, got {other:?}"),
        }
        assert!(matches!(
            Mlp::new(
                3,
                0,
                Activation::Tanh,
                MlpHead::Softmax { n_actions: 3 },
                vec![]
            ),
            Err(Error::Setting { .. })
        ));
        // A softmax-head policy and continuous episodes; a later episode of another shape.
        let p = random_policy(true, Activation::Tanh, 1);
        let cont = episodes(false, 1, 5, 1);
        assert!(matches!(p.check_episode(&cont[0]), Err(Error::Invalid(_))));
        let mixed = vec![eps[0].clone(), cont[0].clone()];
        match Mlp::fit(&mixed, &MlpBcOptions::default()) {
            Err(Error::Invalid(why)) => assert!(why.starts_with("episode 1:"), "{why}"),
            other => panic!("expected Error::Invalid, got {other:?}"),
        }
        assert!(matches!(
            Mlp::fit(&[], &MlpBcOptions::default()),
            Err(Error::Invalid(_))
        ));
    }

    #[test]
    fn parameters_are_named_in_pytorch_order() {
        let p = random_policy(true, Activation::Tanh, 1);
        let names = p.param_names(&["x".into(), "y".into(), "z".into()]);
        assert_eq!(names.len(), 5 * 3 + 5 + 3 * 5 + 3);
        assert_eq!(names[0], "W1[h0, x]");
        assert_eq!(names[15], "b1[h0]");
        assert_eq!(names[20], "W2[a0, h0]");
        assert_eq!(names[35], "b2[a0]");
        // The paper's highway network: 25-8-3 has 235 parameters.
        assert_eq!(Mlp::n_params_of(25, 8, 3), 235);
    }
}
