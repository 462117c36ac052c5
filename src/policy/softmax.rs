//! The linear softmax (Boltzmann) policy for K discrete actions:
//!
//! ```text
//! π(a|s) = exp(θ_aᵀx) / Σ_b exp(θ_bᵀx),   x = [s; 1],
//! ∇θ_{b,i} log π(a|s) = (δ_ab − π(b|s)) x_i            (score (e_a − π) ⊗ x)
//! ```
//!
//! θ ∈ R^{K×(ds+1)} flattened as u = b·(ds+1) + i. BC minimises the weighted, L2-regularised
//! negative log-likelihood
//!
//! ```text
//! L(θ) = −(1/W) Σ_t w_{a_t} log π(a_t|s_t) + (λ/2)‖θ‖²,   W = Σ_t w_{a_t}
//! ```
//!
//! by Newton's method with the exact Hessian (1/W) Σ_t w (diag π − ππᵀ) ⊗ xxᵀ + λI and a
//! backtracking (Armijo) line search; λ > 0 makes L strictly convex, so the minimiser is unique.
//! Class weights w_a: none (1), `balanced` (N/(K·N_a), for demonstrations as unbalanced as the
//! highway's 20675 "keep lane" of 20800), or given.

use serde::{Deserialize, Serialize};

use super::{BcReport, Policy};
use crate::base::linalg;
use crate::data::{Actions, Episode};
use crate::error::{Error, Result};

/// Class weights of the BC likelihood.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ClassWeights {
    /// Every step weighs 1.
    #[default]
    None,
    /// w_a = N/(K·N_a) for actions that occur.
    Balanced,
    /// Given weights, one per action.
    Given(Vec<f64>),
}

impl ClassWeights {
    /// Checks that given weights are finite and nonnegative (their number is checked against
    /// the data by [`ClassWeights::weights`]).
    pub(crate) fn validate(&self) -> Result<()> {
        if let ClassWeights::Given(w) = self {
            if w.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                return Err(Error::setting(
                    "class_weights",
                    format!("{w:?}"),
                    "finite nonnegative numbers",
                ));
            }
        }
        Ok(())
    }

    /// The weight of each of the k = `counts.len()` actions, where action a occurs in
    /// `counts[a]` of the `n_steps` steps; an error when given weights are not k finite
    /// nonnegative numbers.
    pub(crate) fn weights(&self, counts: &[usize], n_steps: usize) -> Result<Vec<f64>> {
        let k = counts.len();
        Ok(match self {
            ClassWeights::None => vec![1.0; k],
            ClassWeights::Balanced => counts
                .iter()
                .map(|&c| {
                    if c > 0 {
                        n_steps as f64 / (k as f64 * c as f64)
                    } else {
                        0.0
                    }
                })
                .collect(),
            ClassWeights::Given(w) => {
                if w.len() != k || w.iter().any(|x| !(x.is_finite() && *x >= 0.0)) {
                    return Err(Error::Invalid(format!(
                        "class weights {w:?}: expected {k} finite nonnegative numbers"
                    )));
                }
                w.clone()
            }
        })
    }
}

/// BC options of the softmax policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SoftmaxBcOptions {
    /// L2 strength λ > 0 (default 1e-3).
    pub l2: f64,
    pub class_weights: ClassWeights,
    /// Newton iteration cap (default 100).
    pub max_iter: usize,
    /// Stop when ‖∇L‖∞ < tol (default 1e-10).
    pub tol: f64,
}

impl SoftmaxBcOptions {
    /// Checks every setting is in range — L2 strength finite and > 0, at least one Newton
    /// iteration, tol finite and ≥ 0, given class weights finite and ≥ 0: [`Error::Setting`]
    /// names the first that is not. (That there is one weight per action depends on the data
    /// and is checked by [`LinearSoftmax::fit`].)
    pub fn validate(&self) -> Result<()> {
        if !(self.l2.is_finite() && self.l2 > 0.0) {
            return Err(Error::setting("l2", self.l2, "a finite number > 0"));
        }
        if self.max_iter == 0 {
            return Err(Error::setting("softmax.max_iter", self.max_iter, "≥ 1"));
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return Err(Error::setting(
                "softmax.tol",
                self.tol,
                "a finite number ≥ 0",
            ));
        }
        self.class_weights.validate()
    }
}

impl Default for SoftmaxBcOptions {
    fn default() -> Self {
        SoftmaxBcOptions {
            l2: 1e-3,
            class_weights: ClassWeights::None,
            max_iter: 100,
            tol: 1e-10,
        }
    }
}

/// The linear softmax policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearSoftmax {
    pub state_dim: usize,
    pub n_actions: usize,
    /// θ, K×(ds+1) row-major.
    pub theta: Vec<f64>,
}

impl LinearSoftmax {
    /// A policy with given parameters.
    pub fn new(state_dim: usize, n_actions: usize, theta: Vec<f64>) -> Result<Self> {
        if theta.len() != n_actions * (state_dim + 1) {
            return Err(Error::Invalid(format!(
                "θ has {} entries, expected K·(ds+1) = {}",
                theta.len(),
                n_actions * (state_dim + 1)
            )));
        }
        Ok(LinearSoftmax {
            state_dim,
            n_actions,
            theta,
        })
    }

    /// Why `episode` cannot be scored by this policy (`None` when it can).
    fn mismatch(&self, episode: &Episode) -> Option<String> {
        match episode.actions() {
            Actions::Discrete { n_actions, .. }
                if *n_actions == self.n_actions && episode.state_dim() == self.state_dim =>
            {
                None
            }
            Actions::Discrete { n_actions, .. } => Some(format!(
                "the softmax policy has ds = {}, K = {} actions; the episode has ds = {}, \
                 K = {n_actions}",
                self.state_dim,
                self.n_actions,
                episode.state_dim()
            )),
            Actions::Continuous { .. } => Some(
                "the softmax policy scores discrete actions; the episode's are continuous".into(),
            ),
        }
    }

    /// π(·|s) into `out` (length K), computed stably.
    pub fn probabilities(&self, s: &[f64], out: &mut [f64]) {
        let dx = self.state_dim + 1;
        let mut max = f64::NEG_INFINITY;
        for (a, o) in out.iter_mut().enumerate() {
            let th = &self.theta[a * dx..(a + 1) * dx];
            let z = th[dx - 1] + th[..dx - 1].iter().zip(s).map(|(t, x)| t * x).sum::<f64>();
            *o = z;
            max = max.max(z);
        }
        let mut sum = 0.0;
        for o in out.iter_mut() {
            *o = (*o - max).exp();
            sum += *o;
        }
        for o in out.iter_mut() {
            *o /= sum;
        }
    }

    /// BC by regularised Newton (see the module docs).
    pub fn fit(episodes: &[Episode], opts: &SoftmaxBcOptions) -> Result<(Self, BcReport)> {
        opts.validate()?;
        let first = episodes
            .first()
            .ok_or_else(|| Error::Invalid("behavioural cloning on no episodes".into()))?;
        let k = match first.actions() {
            Actions::Discrete { n_actions, .. } => *n_actions,
            Actions::Continuous { .. } => {
                return Err(Error::Invalid(
                    "the softmax policy needs discrete actions; these are continuous (clone \
                     the Gaussian policy instead)"
                        .into(),
                ))
            }
        };
        let ds = first.state_dim();
        let dx = ds + 1;
        let d = k * dx;
        // Every episode is checked once against the shape of episode 0, so the loops below
        // (and the Newton iterations) only see discrete actions in 0..k.
        let shape = LinearSoftmax::new(ds, k, vec![0.0; d])?;
        let mut counts = vec![0usize; k];
        for (i, e) in episodes.iter().enumerate() {
            if let Some(why) = shape.mismatch(e) {
                return Err(Error::Invalid(format!("episode {i}: {why}")));
            }
            if let Actions::Discrete { values, .. } = e.actions() {
                for &a in values {
                    counts[a] += 1;
                }
            }
        }
        let n_steps: usize = counts.iter().sum();
        let cw = opts.class_weights.weights(&counts, n_steps)?;
        let wsum: f64 = counts.iter().zip(&cw).map(|(&c, w)| c as f64 * w).sum();
        if !(wsum > 0.0) {
            return Err(Error::Invalid("every step has class weight 0".into()));
        }
        let mut pol = LinearSoftmax::new(ds, k, vec![0.0; d])?;
        let mut p = vec![0.0; k];
        let mut x = vec![1.0; dx];
        // L, ∇L and (optionally) the Hessian at the current θ.
        let eval =
            |pol: &LinearSoftmax, grad: Option<&mut [f64]>, hess: Option<&mut [f64]>| -> f64 {
                let mut p = vec![0.0; k];
                let mut x = vec![1.0; dx];
                let mut loss = 0.0;
                let mut g = vec![0.0; d];
                let want_g = grad.is_some();
                let mut h = hess;
                if let Some(h) = h.as_deref_mut() {
                    h.iter_mut().for_each(|v| *v = 0.0);
                }
                for e in episodes {
                    for t in 0..e.len() {
                        // Checked above: every episode has discrete actions in 0..k.
                        let Some(a) = e.discrete_action(t) else {
                            continue;
                        };
                        let w = cw[a];
                        if w == 0.0 {
                            continue;
                        }
                        x[..ds].copy_from_slice(e.state(t));
                        pol.probabilities(e.state(t), &mut p);
                        loss -= w * p[a].max(1e-300).ln();
                        if want_g {
                            for b in 0..k {
                                let coef = w * (p[b] - if a == b { 1.0 } else { 0.0 });
                                for (gi, xi) in g[b * dx..(b + 1) * dx].iter_mut().zip(&x) {
                                    *gi += coef * xi;
                                }
                            }
                        }
                        if let Some(h) = h.as_deref_mut() {
                            for b in 0..k {
                                for c in 0..=b {
                                    let cbc = w * (if b == c { p[b] } else { 0.0 } - p[b] * p[c]);
                                    if cbc == 0.0 {
                                        continue;
                                    }
                                    for i in 0..dx {
                                        let ci = cbc * x[i];
                                        let row = &mut h[(b * dx + i) * d + c * dx
                                            ..(b * dx + i) * d + c * dx + dx];
                                        for (r, xj) in row.iter_mut().zip(&x) {
                                            *r += ci * xj;
                                        }
                                    }
                                }
                            }
                        }
                    }
                }
                let reg: f64 = pol.theta.iter().map(|t| t * t).sum::<f64>() * 0.5 * opts.l2;
                if let Some(grad) = grad {
                    for (gi, (g0, th)) in grad.iter_mut().zip(g.iter().zip(&pol.theta)) {
                        *gi = g0 / wsum + opts.l2 * th;
                    }
                }
                if let Some(h) = h {
                    // Fill the upper blocks by symmetry, scale, add λI.
                    for r in 0..d {
                        for c in 0..r {
                            h[c * d + r] = h[r * d + c];
                        }
                    }
                    for r in 0..d {
                        for c in 0..d {
                            h[r * d + c] /= wsum;
                        }
                        h[r * d + r] += opts.l2;
                    }
                }
                loss / wsum + reg
            };
        let mut grad = vec![0.0; d];
        let mut hess = vec![0.0; d * d];
        let mut loss = eval(&pol, Some(&mut grad), Some(&mut hess));
        let mut iterations = 0;
        let mut converged = false;
        while iterations < opts.max_iter {
            let gmax = grad.iter().map(|g| g.abs()).fold(0.0, f64::max);
            if gmax < opts.tol {
                converged = true;
                break;
            }
            iterations += 1;
            let mut l = hess.clone();
            let mut step: Vec<f64> = grad.iter().map(|g| -g).collect();
            if linalg::cholesky(&mut l, d).is_ok() {
                linalg::cholesky_solve(&l, d, &mut step);
            }
            let slope: f64 = step.iter().zip(&grad).map(|(s, g)| s * g).sum();
            let mut t = 1.0;
            let mut accepted = false;
            let base = pol.theta.clone();
            for _ in 0..50 {
                for ((th, b), s) in pol.theta.iter_mut().zip(&base).zip(&step) {
                    *th = b + t * s;
                }
                let trial = eval(&pol, None, None);
                if trial <= loss + 1e-4 * t * slope {
                    accepted = true;
                    break;
                }
                t *= 0.5;
            }
            if !accepted {
                pol.theta = base;
                converged = gmax < opts.tol.sqrt();
                break;
            }
            loss = eval(&pol, Some(&mut grad), Some(&mut hess));
        }
        // Report: accuracy and log-likelihood (unweighted).
        let mut correct = vec![0usize; k];
        let mut ll = 0.0;
        for e in episodes {
            for t in 0..e.len() {
                let Some(a) = e.discrete_action(t) else {
                    continue;
                };
                x[..ds].copy_from_slice(e.state(t));
                pol.probabilities(e.state(t), &mut p);
                ll += p[a].max(1e-300).ln();
                let best = (0..k)
                    .max_by(|&i, &j| p[i].total_cmp(&p[j]).then(j.cmp(&i)))
                    .unwrap_or(0);
                if best == a {
                    correct[a] += 1;
                }
            }
        }
        let total_correct: usize = correct.iter().sum();
        let report = BcReport {
            policy: "softmax".into(),
            n_steps,
            mean_log_likelihood: ll / n_steps as f64,
            r2: Vec::new(),
            sigma: None,
            accuracy: Some(total_correct as f64 / n_steps as f64),
            per_action_accuracy: super::per_action_accuracy(&counts, &correct),
            action_counts: counts,
            regularization: opts.l2,
            iterations,
            converged,
            held_out_mean_log_likelihood: None,
        };
        Ok((pol, report))
    }
}

impl Policy for LinearSoftmax {
    fn n_params(&self) -> usize {
        self.n_actions * (self.state_dim + 1)
    }

    fn check_episode(&self, episode: &Episode) -> Result<()> {
        match self.mismatch(episode) {
            None => Ok(()),
            Some(why) => Err(Error::Invalid(why)),
        }
    }

    fn score(&self, episode: &Episode, t: usize, out: &mut [f64]) {
        let dx = self.state_dim + 1;
        let k = self.n_actions;
        let s = episode.state(t);
        // A checked episode has a discrete action here; an unchecked continuous one scores as
        // if no action matched (meaningless, but no panic).
        let a = episode.discrete_action(t).unwrap_or(usize::MAX);
        let mut pbuf = [0.0f64; 16];
        let mut pvec;
        let p: &mut [f64] = if k <= 16 {
            &mut pbuf[..k]
        } else {
            pvec = vec![0.0; k];
            &mut pvec
        };
        self.probabilities(s, p);
        for b in 0..k {
            let coef = if a == b { 1.0 } else { 0.0 } - p[b];
            let row = &mut out[b * dx..(b + 1) * dx];
            for (r, x) in row[..dx - 1].iter_mut().zip(s) {
                *r = coef * x;
            }
            row[dx - 1] = coef;
        }
    }

    fn log_prob(&self, episode: &Episode, t: usize) -> f64 {
        let mut p = vec![0.0; self.n_actions];
        self.probabilities(episode.state(t), &mut p);
        // NaN for an episode that fails `check_episode` (no panic on the action kind).
        match episode.discrete_action(t).and_then(|a| p.get(a)) {
            Some(pa) => pa.max(1e-300).ln(),
            None => f64::NAN,
        }
    }

    fn param_names(&self, state_names: &[String]) -> Vec<String> {
        let mut out = Vec::with_capacity(self.n_params());
        for b in 0..self.n_actions {
            for i in 0..=self.state_dim {
                let input = super::input_name(i, self.state_dim, state_names);
                out.push(format!("theta[a{b}, {input}]"));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::base::rng;

    fn discrete(n_actions: usize, values: Vec<usize>) -> Episode {
        let n = values.len();
        Episode::new(
            "d",
            1,
            (0..n).map(|t| t as f64).collect(),
            Actions::Discrete { n_actions, values },
            1,
            vec![1.0; n],
        )
        .unwrap()
    }

    fn continuous() -> Episode {
        Episode::new(
            "c",
            1,
            vec![0.0, 1.0],
            Actions::Continuous {
                dim: 1,
                values: vec![0.5, -0.5],
            },
            1,
            vec![1.0, 1.0],
        )
        .unwrap()
    }

    #[test]
    fn bc_options_out_of_range_are_setting_errors() {
        assert!(SoftmaxBcOptions::default().validate().is_ok());
        let cases = [
            (
                SoftmaxBcOptions {
                    l2: 0.0,
                    ..Default::default()
                },
                "l2",
            ),
            (
                SoftmaxBcOptions {
                    l2: f64::INFINITY,
                    ..Default::default()
                },
                "l2",
            ),
            (
                SoftmaxBcOptions {
                    max_iter: 0,
                    ..Default::default()
                },
                "softmax.max_iter",
            ),
            (
                SoftmaxBcOptions {
                    tol: f64::NAN,
                    ..Default::default()
                },
                "softmax.tol",
            ),
            (
                SoftmaxBcOptions {
                    class_weights: ClassWeights::Given(vec![1.0, -1.0]),
                    ..Default::default()
                },
                "class_weights",
            ),
        ];
        for (opts, want) in cases {
            for e in [
                opts.validate().unwrap_err(),
                LinearSoftmax::fit(&[discrete(2, vec![0, 1])], &opts).unwrap_err(),
            ] {
                match e {
                    Error::Setting { name, .. } => assert_eq!(name, want),
                    other => panic!("expected Error::Setting, got {other:?}"),
                }
            }
        }
    }

    #[test]
    fn episodes_of_another_kind_or_shape_are_errors_not_panics() {
        let policy = LinearSoftmax::new(1, 2, vec![0.0; 4]).unwrap();
        assert!(policy.check_episode(&discrete(2, vec![0, 1])).is_ok());
        assert!(matches!(
            policy.check_episode(&continuous()),
            Err(Error::Invalid(_))
        ));
        assert!(matches!(
            policy.check_episode(&discrete(3, vec![2])),
            Err(Error::Invalid(_))
        ));
        let eps = [discrete(2, vec![0, 1]), continuous()];
        match crate::gradient::gpomdp(&eps, &policy, 0.9, Default::default()) {
            Err(Error::Invalid(why)) => assert!(why.starts_with("episode 1:"), "{why}"),
            other => panic!("expected Error::Invalid, got {other:?}"),
        }
        let opts = SoftmaxBcOptions::default();
        assert!(matches!(
            LinearSoftmax::fit(&[continuous()], &opts),
            Err(Error::Invalid(_))
        ));
        // A later episode of another kind or number of actions, too.
        for later in [continuous(), discrete(3, vec![2])] {
            match LinearSoftmax::fit(&[discrete(2, vec![0, 1]), later], &opts) {
                Err(Error::Invalid(why)) => assert!(why.starts_with("episode 1:"), "{why}"),
                other => panic!("expected Error::Invalid, got {other:?}"),
            }
        }
    }

    #[test]
    fn newton_recovers_a_softmax_policy_from_its_samples() {
        // True θ for 3 actions on 1 state dim: logits (0, 2s, −1 − s).
        let truth = LinearSoftmax::new(1, 3, vec![0.0, 0.0, 2.0, 0.0, -1.0, -1.0]).unwrap();
        let mut r = rng::seeded(3);
        let mut states = Vec::new();
        let mut actions = Vec::new();
        let mut p = [0.0; 3];
        for _ in 0..20000 {
            let s = rng::uniform(&mut r) * 4.0 - 2.0;
            truth.probabilities(&[s], &mut p);
            let u = rng::uniform(&mut r);
            let a = if u < p[0] {
                0
            } else if u < p[0] + p[1] {
                1
            } else {
                2
            };
            states.push(s);
            actions.push(a);
        }
        let n = states.len();
        let e = Episode::new(
            "t",
            1,
            states,
            Actions::Discrete {
                n_actions: 3,
                values: actions,
            },
            1,
            vec![0.0; n],
        )
        .unwrap();
        let opts = SoftmaxBcOptions {
            l2: 1e-8,
            ..Default::default()
        };
        let (fit, rep) = LinearSoftmax::fit(&[e], &opts).unwrap();
        assert!(rep.converged, "{rep:?}");
        // Logit differences are identified: compare θ_b − θ_0.
        for b in 1..3 {
            for i in 0..2 {
                let est = fit.theta[b * 2 + i] - fit.theta[i];
                let tru = truth.theta[b * 2 + i] - truth.theta[i];
                assert!((est - tru).abs() < 0.1, "b={b} i={i}: {est} vs {tru}");
            }
        }
    }
}
