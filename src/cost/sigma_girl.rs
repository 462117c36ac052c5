//! The Σ-GIRL interval cost of NS-Σ-GIRL (paper eq. 14, Algorithm 2).
//!
//! For the interval of episodes u..=v (n = v − u + 1):
//!
//! 1. BC: the linear-Gaussian policy θ_uv fitted on the interval's steps, from prefix sums of
//!    the least-squares statistics (Σxxᵀ, Σxaᵀ, …): O(ds³), no pass over the data;
//! 2. Jacobians: the per-episode G(PO)MDP estimates Ĵ_i(θ_uv), i = u..=v, with the baseline
//!    computed over the interval's episodes — a pass over the interval's steps,
//!    O(n·L·d·q) (the baseline couples all episodes of the interval, so unlike the
//!    no-baseline estimator it cannot be assembled from per-episode precomputations);
//!    parameters that are zero on every episode are dropped (the authors' filter);
//! 3. Σ-GIRL: ω*_uv = argmin_Δ f(ω) under the chosen covariance, and
//!
//! ```text
//! C(u, v) = n · f(ω*_uv)
//! ```
//!
//! which is the authors' C1 (`loss(u, v+1) · (v − u + 1)`), kept so that published
//! segmentations can be compared. Note that it is not −log p(D_uv|ω*) of eq. 11
//! (= ½f + ½ log det 2πΣ): that adds a log-determinant whose size depends on n and d, and the
//! authors' search (and ours) uses n·f alone.
//!
//! Degenerate intervals get `+inf` ("not allowed") with the reason in the solution's `note`:
//! a single episode (n = 1) under any estimated covariance (no spread to estimate; under the
//! identity covariance it is scored), identical Jacobians, or no parameter left after
//! filtering. The search's minimum regime length (default 2) keeps n = 1 out anyway.
//!
//! A column (all intervals ending at v) is computed on all cores with scoped threads; each
//! interval is computed independently, so the values do not depend on the thread count.

use serde::{Deserialize, Serialize};

use super::{IncrementalCost, IntervalCost, IntervalFit, RegimeSolution, Resample};
use crate::data::{Actions, Episode};
use crate::error::{Error, Result};
use crate::fit::{filter_and_solve, IrlSettings, PolicyKind};
use crate::girl::{CovarianceKind, Method};
use crate::gradient::{gpomdp_linear, LinearEpisode};
use crate::policy::{GaussianStats, LinearGaussian};

/// Settings of the Σ-GIRL interval cost: the IRL pipeline's settings (one type for `fit`,
/// experts and intervals), the discount, and the worker threads.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SigmaGirlCostSettings {
    /// Discount γ.
    pub gamma: f64,
    /// BC (linear-Gaussian: the policy must be `gaussian` or `auto`), baseline, filter,
    /// covariance and solver — the same settings as `fit`.
    pub irl: IrlSettings,
    /// Worker threads per column (0 = all cores). Does not change any value.
    #[serde(default)]
    pub threads: usize,
}

impl SigmaGirlCostSettings {
    /// The pipeline's defaults (Ledoit–Wolf, optimal baseline, σ = 1) for discount `gamma`.
    pub fn new(gamma: f64) -> Self {
        Self::with_irl(gamma, IrlSettings::default(), 0)
    }

    /// The interval cost of the IRL pipeline `irl` at discount `gamma` on `threads` workers.
    pub fn with_irl(gamma: f64, irl: IrlSettings, threads: usize) -> Self {
        SigmaGirlCostSettings {
            gamma,
            irl,
            threads,
        }
    }

    /// Checks γ, the pipeline's settings and that its policy class is the linear Gaussian
    /// (softmax and MLP are refused with an [`Error::Setting`] `policy`, never replaced).
    pub fn validate(&self) -> Result<()> {
        if !(self.gamma > 0.0 && self.gamma <= 1.0) {
            return Err(Error::setting("gamma", self.gamma, "0 < γ ≤ 1"));
        }
        self.irl.validate()?;
        if self.irl.girl.method != Method::SigmaGirl {
            return Err(Error::setting(
                "method",
                self.irl.girl.method.name(),
                "sigma-girl (the NS-Σ-GIRL interval cost is Σ-GIRL's)",
            ));
        }
        if matches!(self.irl.policy, PolicyKind::Softmax | PolicyKind::Mlp) {
            return Err(Error::setting(
                "policy",
                self.irl.policy.name(),
                "gaussian or auto (the interval cost clones a linear-Gaussian policy from \
                 prefix sums; an MLP would be trained afresh on each of the O(T²) intervals, \
                 and a softmax has no sufficient statistics)",
            ));
        }
        Ok(())
    }
}

/// What Σ-GIRL fitted on an interval.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct IntervalSolution {
    /// ω*_uv (empty when the interval is not allowed).
    pub weights: Vec<f64>,
    /// f(ω*_uv); the cost is n times this.
    #[serde(with = "crate::base::nonfinite::scalar")]
    pub objective: f64,
    /// Number of episodes n.
    pub n_episodes: usize,
    /// The BC parameters θ_uv ((ds+1)×da, see [`LinearGaussian`]).
    pub theta: Vec<f64>,
    /// R² of the BC fit per action dimension.
    #[serde(with = "crate::base::nonfinite::vec")]
    pub bc_r2: Vec<f64>,
    /// Parameters dropped as identically zero.
    pub dropped_params: Vec<usize>,
    /// KKT residual of the simplex search.
    #[serde(with = "crate::base::nonfinite::scalar")]
    pub kkt_residual: f64,
    /// Why the interval is not allowed, when it is not.
    pub note: Option<String>,
    /// Why the interval's data do not identify ω (Σ-GIRL's diagnostics, `girl::identify`);
    /// empty (and absent from the JSON) when they do.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub not_identified: Vec<String>,
}

impl RegimeSolution for IntervalSolution {
    fn weights(&self) -> Option<&[f64]> {
        if self.weights.is_empty() {
            None
        } else {
            Some(&self.weights)
        }
    }

    fn not_identified(&self) -> &[String] {
        &self.not_identified
    }

    fn heap_bytes(&self) -> usize {
        8 * (self.weights.len() + self.theta.len() + self.bc_r2.len() + self.dropped_params.len())
            + self.note.as_ref().map_or(0, String::len)
    }
}

/// The Σ-GIRL interval cost over a growing history of episodes (continuous actions).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SigmaGirlCost {
    settings: SigmaGirlCostSettings,
    /// The history's episodes in the compact layout of the Jacobian estimator.
    episodes: Vec<LinearEpisode>,
    /// Dimensions of the first episode (state, actions, features), to check later ones.
    dims: Option<(usize, usize, usize)>,
    /// prefix[i] = Σ of the BC statistics of episodes 0..i.
    prefix: Vec<GaussianStats>,
}

impl SigmaGirlCost {
    /// An empty history; the settings are checked ([`SigmaGirlCostSettings::validate`]).
    pub fn new(settings: SigmaGirlCostSettings) -> Result<Self> {
        settings.validate()?;
        Ok(SigmaGirlCost {
            settings,
            episodes: Vec::new(),
            dims: None,
            prefix: Vec::new(),
        })
    }

    /// A history of the given episodes.
    pub fn with_episodes(settings: SigmaGirlCostSettings, episodes: Vec<Episode>) -> Result<Self> {
        let mut c = Self::new(settings)?;
        for e in episodes {
            c.push_episode(e)?;
        }
        Ok(c)
    }

    /// The settings.
    pub fn settings(&self) -> &SigmaGirlCostSettings {
        &self.settings
    }

    fn not_allowed(
        n: usize,
        theta: Vec<f64>,
        bc_r2: Vec<f64>,
        note: String,
    ) -> IntervalFit<IntervalSolution> {
        IntervalFit {
            cost: f64::INFINITY,
            solution: IntervalSolution {
                weights: Vec::new(),
                objective: f64::INFINITY,
                n_episodes: n,
                theta,
                bc_r2,
                dropped_params: Vec::new(),
                kkt_residual: f64::INFINITY,
                note: Some(note),
                not_identified: Vec::new(),
            },
        }
    }
}

impl IntervalCost for SigmaGirlCost {
    type Solution = IntervalSolution;

    fn episodes(&self) -> usize {
        self.episodes.len()
    }

    fn fit(&self, u: usize, v: usize) -> Result<IntervalFit<IntervalSolution>> {
        if u > v || v >= self.episodes.len() {
            return Err(Error::Invalid(format!(
                "interval {u}..={v} outside the {} episodes",
                self.episodes.len()
            )));
        }
        let n = v - u + 1;
        let stats = self.prefix[v + 1].sub(&self.prefix[u]);
        let irl = &self.settings.irl;
        let (policy, bc) = LinearGaussian::from_stats(&stats, &irl.gaussian)?;
        if n == 1 && irl.girl.covariance != CovarianceKind::Identity {
            return Ok(Self::not_allowed(
                n,
                policy.theta,
                bc.r2,
                format!(
                    "episode {u}: one episode has no covariance under {} (and with the baseline \
                     its Jacobian is identically zero: b equals the episode's own features)",
                    irl.girl.covariance.name()
                ),
            ));
        }
        let eps = &self.episodes[u..=v];
        let jac = gpomdp_linear(eps, &policy.theta, policy.sigma, irl.baseline)?;
        // The pipeline's last two stages, exactly as `fit` runs them.
        let (solution, dropped) = match filter_and_solve(&jac, irl) {
            Ok(x) => x,
            Err(Error::Degenerate(m)) => {
                return Ok(Self::not_allowed(
                    n,
                    policy.theta,
                    bc.r2,
                    format!("episodes {u}..={v}: {m}"),
                ))
            }
            Err(e) => return Err(e),
        };
        Ok(IntervalFit {
            cost: n as f64 * solution.objective,
            solution: IntervalSolution {
                weights: solution.weights,
                objective: solution.objective,
                n_episodes: n,
                theta: policy.theta,
                bc_r2: bc.r2,
                dropped_params: dropped,
                kkt_residual: solution.diagnostics.kkt_residual,
                note: None,
                not_identified: solution.diagnostics.not_identified,
            },
        })
    }

    fn fit_column(&self, v: usize, min_len: usize) -> Result<Vec<IntervalFit<IntervalSolution>>> {
        let count = (v + 2).saturating_sub(min_len.max(1));
        // Each worker takes the next interval, so long and short ones are shared evenly; the first
        // error in u order is returned, whatever the thread count.
        crate::base::parallel::map(count, self.settings.threads, |u| self.fit(u, v))
            .into_iter()
            .collect()
    }
}

impl Resample for SigmaGirlCost {
    fn resampled(&self, order: &[usize]) -> Result<Self> {
        let prefix = super::resample_prefix(&self.prefix, order)?; // checks `order`
        Ok(SigmaGirlCost {
            settings: self.settings.clone(),
            episodes: order.iter().map(|&i| self.episodes[i].clone()).collect(),
            dims: if order.is_empty() { None } else { self.dims },
            prefix,
        })
    }
}

impl IncrementalCost for SigmaGirlCost {
    type Episode = Episode;

    fn push_episode(&mut self, e: Episode) -> Result<()> {
        let stats = GaussianStats::of_episode(&e).ok_or_else(|| {
            Error::Invalid(
                "the Σ-GIRL interval cost uses the linear-Gaussian policy: episodes need \
                 continuous actions"
                    .into(),
            )
        })?;
        let da = match e.actions() {
            Actions::Continuous { dim, .. } => *dim,
            Actions::Discrete { .. } => unreachable!("checked above"),
        };
        let dims = (e.state_dim(), da, e.n_features());
        if let Some(first) = self.dims {
            if first != dims {
                return Err(Error::Invalid(format!(
                    "episode {} has dimensions (ds, da, q) = {dims:?}, the history {first:?}",
                    self.episodes.len()
                )));
            }
        }
        let compact = LinearEpisode::new(&e, self.settings.gamma).expect("continuous actions");
        if self.prefix.is_empty() {
            self.prefix
                .push(GaussianStats::zeros(stats.state_dim, stats.action_dim));
        }
        let mut next = self.prefix.last().expect("nonempty").clone();
        next.add(&stats);
        self.prefix.push(next);
        self.episodes.push(compact);
        self.dims = Some(dims);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testkit::lqg::Lqg;

    #[test]
    fn interval_cost_from_prefix_sums_equals_a_fresh_fit() {
        let lqg = Lqg::scalar();
        let k = lqg.optimal_gain(&[0.6, 0.4]).unwrap();
        let data = lqg.simulate(&k, 12, 9);
        let settings = SigmaGirlCostSettings::new(data.gamma);
        let cost = SigmaGirlCost::with_episodes(settings.clone(), data.episodes.clone()).unwrap();
        for &(u, v) in &[(0, 11), (3, 7), (5, 6), (10, 11)] {
            let a = cost.fit(u, v).unwrap();
            let fresh =
                SigmaGirlCost::with_episodes(settings.clone(), data.episodes[u..=v].to_vec())
                    .unwrap();
            let b = fresh.fit(0, v - u).unwrap();
            assert!(
                (a.cost - b.cost).abs() <= 1e-9 * b.cost.abs(),
                "{u}..={v}: {} vs {}",
                a.cost,
                b.cost
            );
            for (x, y) in a.solution.weights.iter().zip(&b.solution.weights) {
                assert!((x - y).abs() < 1e-7);
            }
        }
        // Parallel and sequential columns agree exactly.
        let mut one = settings.clone();
        one.threads = 1;
        let seq = SigmaGirlCost::with_episodes(one, data.episodes.clone()).unwrap();
        let c1 = cost.fit_column(11, 2).unwrap();
        let c2 = seq.fit_column(11, 2).unwrap();
        assert_eq!(c1, c2);
    }

    #[test]
    fn a_single_episode_interval_is_not_allowed_under_an_estimated_covariance() {
        let lqg = Lqg::scalar();
        let k = lqg.optimal_gain(&[0.6, 0.4]).unwrap();
        let data = lqg.simulate(&k, 3, 1);
        let cost =
            SigmaGirlCost::with_episodes(SigmaGirlCostSettings::new(data.gamma), data.episodes)
                .unwrap();
        let f = cost.fit(1, 1).unwrap();
        assert_eq!(f.cost, f64::INFINITY);
        let note = f.solution.note.unwrap();
        assert!(note.contains("one episode"), "{note}");
    }
}
