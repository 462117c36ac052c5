//! The linear-Gaussian policy a ~ N(θᵀx, σ²I), x = [s; 1].
//!
//! Parameters θ ∈ R^{(ds+1)×da}, flattened row-major: u = i·da + j for input i (the last input
//! is the bias) and action dimension j. Score, for **all** parameters (bias included):
//!
//! ```text
//! ∇θ_{ij} log π(a|s) = x_i (a_j − θ_jᵀx) / σ²
//! ```
//!
//! BC by least squares: θ = (XᵀX + λI)⁻¹ XᵀA from the additive statistics
//! Σ xxᵀ, Σ xaᵀ, Σ aaᵀ, Σ a, N ([`GaussianStats`]), so the fit of any interval of episodes is
//! a difference of prefix sums and an O(ds³) solve. σ is fixed (default 1: the Σ-GIRL weights
//! do not depend on it — it scales every Jacobian by 1/σ², and f(ω) is invariant to a common
//! scale of Ĵ and Σ̂) or the ML estimate σ² = SSE/(N·da).
//!
//! A singular design (a constant state column is collinear with the bias; fewer steps than
//! inputs) is handled deliberately: the smallest ridge λ ∈ {λ₀, 1e-12·τ, 1e-10·τ, …}
//! (τ = tr(XᵀX)/(ds+1)) that makes XᵀX + λI positive definite is used, and reported.

use serde::{Deserialize, Serialize};

use super::{BcReport, Policy};
use crate::base::linalg;
use crate::data::{Actions, Episode};
use crate::error::{Error, Result};

/// How σ is chosen.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SigmaRule {
    /// A fixed σ.
    Fixed(f64),
    /// σ² = SSE/(N·da), the maximum-likelihood estimate.
    MaxLikelihood,
}

/// BC options of the linear-Gaussian policy.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussianBcOptions {
    /// Ridge λ₀ ≥ 0 added to XᵀX (default 0).
    pub ridge: f64,
    /// σ rule (default fixed 1).
    pub sigma: SigmaRule,
}

impl GaussianBcOptions {
    /// Checks every setting is in range — ridge finite and ≥ 0, a fixed σ finite and > 0:
    /// [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        if !(self.ridge.is_finite() && self.ridge >= 0.0) {
            return Err(Error::setting("ridge", self.ridge, "a finite number ≥ 0"));
        }
        if let SigmaRule::Fixed(sigma) = self.sigma {
            check_sigma(sigma)?;
        }
        Ok(())
    }
}

/// σ must be finite and > 0: [`Error::Setting`] `sigma` otherwise.
fn check_sigma(sigma: f64) -> Result<()> {
    if sigma > 0.0 && sigma.is_finite() {
        Ok(())
    } else {
        Err(Error::setting("sigma", sigma, "σ > 0"))
    }
}

impl Default for GaussianBcOptions {
    fn default() -> Self {
        GaussianBcOptions {
            ridge: 0.0,
            sigma: SigmaRule::Fixed(1.0),
        }
    }
}

/// Additive sufficient statistics of least squares over a set of steps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GaussianStats {
    pub state_dim: usize,
    pub action_dim: usize,
    /// Σ x xᵀ, (ds+1)×(ds+1).
    pub xx: Vec<f64>,
    /// Σ x aᵀ, (ds+1)×da.
    pub xa: Vec<f64>,
    /// Σ a aᵀ, da×da.
    pub aa: Vec<f64>,
    /// Σ a, da.
    pub a_sum: Vec<f64>,
    /// Number of steps N.
    pub n: usize,
}

impl GaussianStats {
    /// Zero statistics.
    pub fn zeros(state_dim: usize, action_dim: usize) -> Self {
        let dx = state_dim + 1;
        GaussianStats {
            state_dim,
            action_dim,
            xx: vec![0.0; dx * dx],
            xa: vec![0.0; dx * action_dim],
            aa: vec![0.0; action_dim * action_dim],
            a_sum: vec![0.0; action_dim],
            n: 0,
        }
    }

    /// Statistics of one episode (continuous actions). `None` for discrete actions.
    pub fn of_episode(e: &Episode) -> Option<Self> {
        let da = match e.actions() {
            Actions::Continuous { dim, .. } => *dim,
            Actions::Discrete { .. } => return None,
        };
        let ds = e.state_dim();
        let dx = ds + 1;
        let mut st = GaussianStats::zeros(ds, da);
        let mut x = vec![1.0; dx];
        for t in 0..e.len() {
            x[..ds].copy_from_slice(e.state(t));
            let a = e.continuous_action(t);
            for i in 0..dx {
                let xi = x[i];
                let row = &mut st.xx[i * dx..(i + 1) * dx];
                for (r, xj) in row.iter_mut().zip(&x) {
                    *r += xi * xj;
                }
                for (r, aj) in st.xa[i * da..(i + 1) * da].iter_mut().zip(a) {
                    *r += xi * aj;
                }
            }
            for j in 0..da {
                st.a_sum[j] += a[j];
                for k in 0..da {
                    st.aa[j * da + k] += a[j] * a[k];
                }
            }
        }
        st.n = e.len();
        Some(st)
    }

    /// self += other.
    pub fn add(&mut self, other: &GaussianStats) {
        for (a, b) in self.xx.iter_mut().zip(&other.xx) {
            *a += b;
        }
        for (a, b) in self.xa.iter_mut().zip(&other.xa) {
            *a += b;
        }
        for (a, b) in self.aa.iter_mut().zip(&other.aa) {
            *a += b;
        }
        for (a, b) in self.a_sum.iter_mut().zip(&other.a_sum) {
            *a += b;
        }
        self.n += other.n;
    }

    /// self − other (prefix-sum differences).
    pub fn sub(&self, other: &GaussianStats) -> GaussianStats {
        let d = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| x - y).collect();
        GaussianStats {
            state_dim: self.state_dim,
            action_dim: self.action_dim,
            xx: d(&self.xx, &other.xx),
            xa: d(&self.xa, &other.xa),
            aa: d(&self.aa, &other.aa),
            a_sum: d(&self.a_sum, &other.a_sum),
            n: self.n - other.n,
        }
    }
}

/// The linear-Gaussian policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LinearGaussian {
    pub state_dim: usize,
    pub action_dim: usize,
    /// θ, (ds+1)×da row-major (u = i·da + j; input i = ds is the bias).
    pub theta: Vec<f64>,
    pub sigma: f64,
}

impl LinearGaussian {
    /// A policy with given parameters.
    pub fn new(state_dim: usize, action_dim: usize, theta: Vec<f64>, sigma: f64) -> Result<Self> {
        if theta.len() != (state_dim + 1) * action_dim {
            return Err(Error::Invalid(format!(
                "θ has {} entries, expected (ds+1)·da = {}",
                theta.len(),
                (state_dim + 1) * action_dim
            )));
        }
        check_sigma(sigma)?;
        Ok(LinearGaussian {
            state_dim,
            action_dim,
            theta,
            sigma,
        })
    }

    /// BC on episodes (continuous actions, one state and action dimension).
    pub fn fit(episodes: &[Episode], opts: &GaussianBcOptions) -> Result<(Self, BcReport)> {
        let first = episodes
            .first()
            .ok_or_else(|| Error::Invalid("behavioural cloning on no episodes".into()))?;
        let mut st = match first.actions() {
            Actions::Continuous { dim, .. } => GaussianStats::zeros(first.state_dim(), *dim),
            Actions::Discrete { .. } => {
                return Err(Error::Invalid(
                    "the Gaussian policy needs continuous actions; these are discrete (clone \
                     the softmax policy instead)"
                        .into(),
                ))
            }
        };
        for (i, e) in episodes.iter().enumerate() {
            let es = GaussianStats::of_episode(e)
                .filter(|es| es.state_dim == st.state_dim && es.action_dim == st.action_dim)
                .ok_or_else(|| {
                    Error::Invalid(format!(
                        "episode {i} does not have the continuous actions and dimensions of \
                         episode 0 (ds = {}, da = {})",
                        st.state_dim, st.action_dim
                    ))
                })?;
            st.add(&es);
        }
        Self::from_stats(&st, opts)
    }

    /// BC from sufficient statistics: θ = (XᵀX + λI)⁻¹XᵀA.
    pub fn from_stats(st: &GaussianStats, opts: &GaussianBcOptions) -> Result<(Self, BcReport)> {
        opts.validate()?;
        let (ds, da) = (st.state_dim, st.action_dim);
        let dx = ds + 1;
        if st.n == 0 {
            return Err(Error::Invalid("behavioural cloning on no steps".into()));
        }
        let tau = (0..dx).map(|i| st.xx[i * dx + i]).sum::<f64>() / dx as f64;
        let mut lambda = opts.ridge;
        let mut l = Vec::new();
        let mut ok = false;
        for attempt in 0..12 {
            l = st.xx.clone();
            for i in 0..dx {
                l[i * dx + i] += lambda;
            }
            if linalg::cholesky(&mut l, dx).is_ok() {
                ok = true;
                break;
            }
            lambda = opts
                .ridge
                .max(tau.max(1e-300) * 10f64.powi(-12 + 2 * attempt));
        }
        if !ok {
            return Err(Error::Degenerate(format!(
                "behavioural cloning: XᵀX ({dx}×{dx}) is not positive definite even with ridge {lambda:e}"
            )));
        }
        let mut theta = vec![0.0; dx * da];
        let mut col = vec![0.0; dx];
        for j in 0..da {
            for i in 0..dx {
                col[i] = st.xa[i * da + j];
            }
            linalg::cholesky_solve(&l, dx, &mut col);
            for i in 0..dx {
                theta[i * da + j] = col[i];
            }
        }
        // SSE_j = Σa_j² − 2θ_jᵀ(Xᵀa_j) + θ_jᵀ XᵀX θ_j.
        let nf = st.n as f64;
        let mut sse = vec![0.0; da];
        let mut r2 = vec![0.0; da];
        for j in 0..da {
            let th: Vec<f64> = (0..dx).map(|i| theta[i * da + j]).collect();
            let xa: Vec<f64> = (0..dx).map(|i| st.xa[i * da + j]).collect();
            let mut quad = 0.0;
            for i in 0..dx {
                quad += th[i] * (0..dx).map(|k| st.xx[i * dx + k] * th[k]).sum::<f64>();
            }
            let lin: f64 = th.iter().zip(&xa).map(|(a, b)| a * b).sum();
            sse[j] = (st.aa[j * da + j] - 2.0 * lin + quad).max(0.0);
            let sst = st.aa[j * da + j] - st.a_sum[j] * st.a_sum[j] / nf;
            r2[j] = if sst > 0.0 {
                1.0 - sse[j] / sst
            } else {
                f64::NAN
            };
        }
        let sse_total: f64 = sse.iter().sum();
        let sigma = match opts.sigma {
            SigmaRule::Fixed(s) => s,
            SigmaRule::MaxLikelihood => (sse_total / (nf * da as f64)).sqrt().max(1e-12),
        };
        let mll = -0.5 * da as f64 * (2.0 * std::f64::consts::PI * sigma * sigma).ln()
            - sse_total / (2.0 * sigma * sigma * nf);
        let policy = LinearGaussian::new(ds, da, theta, sigma)?;
        Ok((
            policy,
            BcReport {
                policy: "gaussian".into(),
                n_steps: st.n,
                mean_log_likelihood: mll,
                r2,
                sigma: Some(sigma),
                accuracy: None,
                per_action_accuracy: Vec::new(),
                action_counts: Vec::new(),
                regularization: lambda,
                iterations: 0,
                converged: true,
                held_out_mean_log_likelihood: None,
            },
        ))
    }

    /// The mean action θᵀx at state `s`, written into `out` (length da).
    pub fn mean(&self, s: &[f64], out: &mut [f64]) {
        let da = self.action_dim;
        let ds = self.state_dim;
        for j in 0..da {
            let mut m = self.theta[ds * da + j];
            for i in 0..ds {
                m += self.theta[i * da + j] * s[i];
            }
            out[j] = m;
        }
    }
}

impl Policy for LinearGaussian {
    fn n_params(&self) -> usize {
        (self.state_dim + 1) * self.action_dim
    }

    fn check_episode(&self, episode: &Episode) -> Result<()> {
        match episode.actions() {
            Actions::Continuous { dim, .. }
                if *dim == self.action_dim && episode.state_dim() == self.state_dim =>
            {
                Ok(())
            }
            Actions::Continuous { dim, .. } => Err(Error::Invalid(format!(
                "the Gaussian policy has ds = {}, da = {}; the episode has ds = {}, da = {dim}",
                self.state_dim,
                self.action_dim,
                episode.state_dim()
            ))),
            Actions::Discrete { .. } => Err(Error::Invalid(
                "the Gaussian policy scores continuous actions; the episode's are discrete".into(),
            )),
        }
    }

    fn score(&self, episode: &Episode, t: usize, out: &mut [f64]) {
        let (ds, da) = (self.state_dim, self.action_dim);
        let s = episode.state(t);
        let a = episode.continuous_action(t);
        let inv = 1.0 / (self.sigma * self.sigma);
        let mut resid = [0.0f64; 8];
        let mut resid_vec;
        let r: &mut [f64] = if da <= 8 {
            &mut resid[..da]
        } else {
            resid_vec = vec![0.0; da];
            &mut resid_vec
        };
        self.mean(s, r);
        // `a` has da entries for a checked episode (zip: no index panic for an unchecked one).
        for (rj, aj) in r.iter_mut().zip(a) {
            *rj = (aj - *rj) * inv;
        }
        for i in 0..ds {
            for j in 0..da {
                out[i * da + j] = s[i] * r[j];
            }
        }
        out[ds * da..(ds + 1) * da].copy_from_slice(r);
    }

    fn log_prob(&self, episode: &Episode, t: usize) -> f64 {
        let da = self.action_dim;
        let mut m = vec![0.0; da];
        self.mean(episode.state(t), &mut m);
        let a = episode.continuous_action(t);
        let s2 = self.sigma * self.sigma;
        let sq: f64 = m.iter().zip(a).map(|(x, y)| (x - y).powi(2)).sum();
        -0.5 * da as f64 * (2.0 * std::f64::consts::PI * s2).ln() - sq / (2.0 * s2)
    }

    fn param_names(&self, state_names: &[String]) -> Vec<String> {
        let mut out = Vec::with_capacity(self.n_params());
        for i in 0..=self.state_dim {
            for j in 0..self.action_dim {
                let input = super::input_name(i, self.state_dim, state_names);
                out.push(format!("theta[{input}, a{j}]"));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn discrete_episode() -> Episode {
        Episode::new(
            "d",
            2,
            vec![0.0, 1.0, 1.0, 0.0],
            Actions::Discrete {
                n_actions: 2,
                values: vec![0, 1],
            },
            1,
            vec![0.0, 1.0],
        )
        .unwrap()
    }

    fn setting_name(e: Error) -> String {
        match e {
            Error::Setting { name, .. } => name,
            other => panic!("expected Error::Setting, got {other:?}"),
        }
    }

    #[test]
    fn bc_options_out_of_range_are_setting_errors() {
        assert!(GaussianBcOptions::default().validate().is_ok());
        let ridge = GaussianBcOptions {
            ridge: -1.0,
            ..GaussianBcOptions::default()
        };
        assert_eq!(setting_name(ridge.validate().unwrap_err()), "ridge");
        for s in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let sigma = GaussianBcOptions {
                sigma: SigmaRule::Fixed(s),
                ..GaussianBcOptions::default()
            };
            assert_eq!(setting_name(sigma.validate().unwrap_err()), "sigma");
        }
        assert_eq!(
            setting_name(LinearGaussian::new(1, 1, vec![0.0, 0.0], 0.0).unwrap_err()),
            "sigma"
        );
        // BC checks its options before anything else.
        let bad = GaussianBcOptions {
            sigma: SigmaRule::Fixed(0.0),
            ..GaussianBcOptions::default()
        };
        let st = GaussianStats::zeros(1, 1);
        assert_eq!(
            setting_name(LinearGaussian::from_stats(&st, &bad).unwrap_err()),
            "sigma"
        );
    }

    #[test]
    fn a_discrete_episode_is_an_error_not_a_panic() {
        let policy = LinearGaussian::new(2, 1, vec![0.0; 3], 1.0).unwrap();
        let e = discrete_episode();
        assert!(matches!(policy.check_episode(&e), Err(Error::Invalid(_))));
        match crate::gradient::gpomdp(std::slice::from_ref(&e), &policy, 0.9, Default::default()) {
            Err(Error::Invalid(why)) => assert!(why.starts_with("episode 0:"), "{why}"),
            other => panic!("expected Error::Invalid, got {other:?}"),
        }
        assert!(matches!(
            LinearGaussian::fit(&[e], &GaussianBcOptions::default()),
            Err(Error::Invalid(_))
        ));
        // Another state dimension is refused the same way.
        let wide = LinearGaussian::new(3, 1, vec![0.0; 4], 1.0).unwrap();
        let continuous = episode(&[[0.0, 1.0]], &[0.5]);
        assert!(matches!(
            wide.check_episode(&continuous),
            Err(Error::Invalid(_))
        ));
        assert!(policy.check_episode(&continuous).is_ok());
    }

    fn episode(xs: &[[f64; 2]], a: &[f64]) -> Episode {
        Episode::new(
            "t",
            2,
            xs.iter().flatten().copied().collect(),
            Actions::Continuous {
                dim: 1,
                values: a.to_vec(),
            },
            1,
            vec![0.0; a.len()],
        )
        .unwrap()
    }

    #[test]
    fn least_squares_recovers_an_exact_linear_policy() {
        // a = 2 s0 − s1 + 0.5 exactly.
        let xs = [[0.0, 1.0], [1.0, 0.0], [2.0, 3.0], [-1.0, 0.5], [0.3, -2.0]];
        let a: Vec<f64> = xs.iter().map(|s| 2.0 * s[0] - s[1] + 0.5).collect();
        let (p, rep) = LinearGaussian::fit(&[episode(&xs, &a)], &Default::default()).unwrap();
        for (t, want) in p.theta.iter().zip([2.0, -1.0, 0.5]) {
            assert!((t - want).abs() < 1e-10, "{:?}", p.theta);
        }
        assert!((rep.r2[0] - 1.0).abs() < 1e-10);
    }

    #[test]
    fn stats_of_intervals_are_prefix_differences() {
        let e1 = episode(&[[0.0, 1.0], [1.0, 2.0]], &[0.1, 0.2]);
        let e2 = episode(&[[3.0, 1.0], [1.0, -2.0], [0.5, 0.5]], &[1.0, -0.3, 0.7]);
        let mut all = GaussianStats::of_episode(&e1).unwrap();
        all.add(&GaussianStats::of_episode(&e2).unwrap());
        let diff = all.sub(&GaussianStats::of_episode(&e1).unwrap());
        let direct = GaussianStats::of_episode(&e2).unwrap();
        for (a, b) in diff.xx.iter().zip(&direct.xx) {
            assert!((a - b).abs() < 1e-12);
        }
        assert_eq!(diff.n, 3);
    }

    #[test]
    fn a_constant_state_column_gets_a_reported_ridge() {
        // s1 ≡ 1 is collinear with the bias.
        let xs = [[0.0, 1.0], [1.0, 1.0], [2.0, 1.0], [3.0, 1.0]];
        let a = [0.0, 1.0, 2.0, 3.0];
        let (p, rep) = LinearGaussian::fit(&[episode(&xs, &a)], &Default::default()).unwrap();
        assert!(rep.regularization > 0.0);
        assert!((p.theta[0] - 1.0).abs() < 1e-6, "{:?}", p.theta);
    }

    #[test]
    fn score_includes_the_bias_gradient() {
        let e = episode(&[[2.0, -1.0]], &[1.0]);
        let p = LinearGaussian::new(2, 1, vec![0.5, 0.0, 0.25], 2.0).unwrap();
        let mut g = [0.0; 3];
        p.score(&e, 0, &mut g);
        // residual = 1 − (1 + 0.25) = −0.25, /σ² = −0.0625.
        assert!((g[0] - 2.0 * -0.0625).abs() < 1e-15);
        assert!((g[1] - -1.0 * -0.0625).abs() < 1e-15);
        assert!((g[2] - -0.0625).abs() < 1e-15);
    }
}
