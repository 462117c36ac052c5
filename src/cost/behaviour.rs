//! The behaviour interval cost: how well one linear-Gaussian policy explains the actions of an
//! interval — the negative maximised log-likelihood of its steps.
//!
//! For episodes u..=v with N steps, inputs x = [s; 1] and actions a ∈ R^da, the policy
//! a ~ N(θᵀx, σ²I) fitted by least squares (θ = (XᵀX)⁻¹XᵀA, the same BC as the Σ-GIRL cost's)
//! and σ̂² = SSE/(N·da) at its maximum-likelihood value gives
//!
//! ```text
//! C_beh(u, v) = −max_{θ,σ} log p(a_u..v | s_u..v) = (N·da/2) · (1 + log(2π σ̂²))
//! ```
//!
//! exact from prefix sums of the least-squares statistics (Σxxᵀ, Σxaᵀ, Σaaᵀ): O(ds³) per
//! interval, no pass over the data. It asks whether the operator's *behaviour* (the state →
//! action rule) changed, not whether their *intention* did: a regime change of ω that leaves
//! the policy unchanged is invisible to it, and a new policy under the same priorities is
//! visible. Splitting an interval never increases the cost (each part fits its own θ, σ), so
//! more regimes always fit better and the penalty decides k.
//!
//! An interval whose actions are fitted exactly (σ̂ = 0, e.g. a flat-lined sensor) has no
//! likelihood; it gets `+inf` ("not allowed") with the reason in the solution's `note`.

use serde::{Deserialize, Serialize};

use super::{IncrementalCost, IntervalCost, IntervalFit, RegimeSolution, Resample};
use crate::data::Episode;
use crate::error::{Error, Result};
use crate::policy::{GaussianBcOptions, GaussianStats, LinearGaussian, SigmaRule};

/// What the behaviour cost fits on an interval: the regime's policy.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct BehaviourSolution {
    /// θ of the interval's policy ((ds+1)×da, see [`LinearGaussian`]).
    pub theta: Vec<f64>,
    /// σ̂ at its maximum-likelihood value.
    pub sigma: f64,
    /// Steps N of the interval.
    pub n_steps: usize,
    /// R² of each action dimension.
    #[serde(with = "crate::base::nonfinite::vec")]
    pub r2: Vec<f64>,
    /// Why the interval is not allowed, when it is not.
    pub note: Option<String>,
}

impl RegimeSolution for BehaviourSolution {
    /// A policy is not a weight vector: reports show none.
    fn weights(&self) -> Option<&[f64]> {
        None
    }

    fn heap_bytes(&self) -> usize {
        8 * (self.theta.len() + self.r2.len()) + self.note.as_ref().map_or(0, String::len)
    }
}

/// The behaviour cost over a growing history of episodes (continuous actions).
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct BehaviourCost {
    /// prefix[i] = Σ of the least-squares statistics of episodes 0..i.
    prefix: Vec<GaussianStats>,
}

impl BehaviourCost {
    /// An empty history.
    pub fn new() -> Self {
        BehaviourCost::default()
    }

    /// A history of the given episodes.
    pub fn with_episodes(episodes: impl IntoIterator<Item = Episode>) -> Result<Self> {
        let mut c = Self::new();
        for e in episodes {
            c.push_episode(e)?;
        }
        Ok(c)
    }

    /// The least-squares statistics of one episode, what the cost keeps of it (continuous
    /// actions only; `t` numbers the episode in the error).
    pub fn episode_stats(e: &Episode, t: usize) -> Result<GaussianStats> {
        GaussianStats::of_episode(e).ok_or_else(|| {
            Error::Invalid(format!(
                "episode {t}: the behaviour cost fits a linear-Gaussian policy and needs \
                 continuous actions"
            ))
        })
    }

    /// A history of episodes given by their statistics ([`BehaviourCost::episode_stats`]):
    /// the same cost, bit for bit, as [`BehaviourCost::with_episodes`] on the episodes, without
    /// a pass over their steps (resampling reuses the statistics).
    pub fn with_episode_stats(stats: impl IntoIterator<Item = GaussianStats>) -> Result<Self> {
        let mut c = Self::new();
        for s in stats {
            c.push_stats(s)?;
        }
        Ok(c)
    }

    fn push_stats(&mut self, stats: GaussianStats) -> Result<()> {
        let t = self.episodes();
        if let Some(last) = self.prefix.last() {
            if (last.state_dim, last.action_dim) != (stats.state_dim, stats.action_dim) {
                return Err(Error::Invalid(format!(
                    "episode {t} has (state, action) dimensions ({}, {}), the history ({}, {})",
                    stats.state_dim, stats.action_dim, last.state_dim, last.action_dim
                )));
            }
        } else {
            self.prefix
                .push(GaussianStats::zeros(stats.state_dim, stats.action_dim));
        }
        let mut next = self.prefix.last().expect("nonempty").clone();
        next.add(&stats);
        self.prefix.push(next);
        Ok(())
    }
}

impl IntervalCost for BehaviourCost {
    type Solution = BehaviourSolution;

    fn episodes(&self) -> usize {
        self.prefix.len().saturating_sub(1)
    }

    /// The same maximised log-likelihood with no solution built: one Cholesky factorisation
    /// of the augmented moment matrix M = [[XᵀX, XᵀA], [AᵀX, AᵀA]] ((dx+da)², lower triangle),
    /// whose trailing block L₂₂ satisfies L₂₂L₂₂ᵀ = AᵀA − AᵀX(XᵀX)⁻¹XᵀA (the Schur
    /// complement), so SSE = Σ_j SSE_j = ‖L₂₂‖²_F. A failed factorisation (an XᵀX that needs
    /// a ridge, or an exact fit) goes through [`IntervalCost::fit`].
    fn cost_value(&self, u: usize, v: usize) -> Result<f64> {
        if u > v || v >= self.episodes() {
            return Err(Error::Invalid(format!(
                "interval {u}..={v} outside the {} episodes",
                self.episodes()
            )));
        }
        let (lo, hi) = (&self.prefix[u], &self.prefix[v + 1]);
        let (dx, da) = (lo.state_dim + 1, lo.action_dim);
        let m = dx + da;
        // Small designs (m ≤ 10, every one this project ships) work on the stack: the
        // permutation tests evaluate millions of intervals.
        const SMALL: usize = 10;
        let mut stack = [0.0; SMALL * SMALL];
        let mut heap;
        let l: &mut [f64] = if m <= SMALL {
            &mut stack[..m * m]
        } else {
            heap = vec![0.0; m * m];
            &mut heap
        };
        for r in 0..dx {
            for c in 0..=r {
                l[r * m + c] = hi.xx[r * dx + c] - lo.xx[r * dx + c];
            }
        }
        for j in 0..da {
            let r = dx + j;
            for c in 0..dx {
                l[r * m + c] = hi.xa[c * da + j] - lo.xa[c * da + j];
            }
            for k in 0..=j {
                l[r * m + dx + k] = hi.aa[j * da + k] - lo.aa[j * da + k];
            }
        }
        if crate::base::linalg::cholesky(l, m).is_err() {
            return Ok(self.fit(u, v)?.cost);
        }
        let mut sse = 0.0;
        for j in 0..da {
            for k in 0..=j {
                let x = l[(dx + j) * m + dx + k];
                sse += x * x;
            }
        }
        let n = (hi.n - lo.n) as f64 * da as f64;
        let sigma = (sse / n).sqrt().max(1e-12);
        Ok(if sigma <= 1e-12 {
            f64::INFINITY
        } else {
            0.5 * n * (1.0 + (2.0 * std::f64::consts::PI * sigma * sigma).ln())
        })
    }

    fn fit(&self, u: usize, v: usize) -> Result<IntervalFit<BehaviourSolution>> {
        if u > v || v >= self.episodes() {
            return Err(Error::Invalid(format!(
                "interval {u}..={v} outside the {} episodes",
                self.episodes()
            )));
        }
        let stats = self.prefix[v + 1].sub(&self.prefix[u]);
        let options = GaussianBcOptions {
            ridge: 0.0,
            sigma: SigmaRule::MaxLikelihood,
        };
        let (policy, bc) = LinearGaussian::from_stats(&stats, &options)?;
        let n = stats.n as f64;
        let da = stats.action_dim as f64;
        // from_stats floors σ̂ at 1e-12: an exact fit has no likelihood.
        let exact = policy.sigma <= 1e-12;
        let cost = if exact {
            f64::INFINITY
        } else {
            0.5 * n * da * (1.0 + (2.0 * std::f64::consts::PI * policy.sigma * policy.sigma).ln())
        };
        Ok(IntervalFit {
            cost,
            solution: BehaviourSolution {
                theta: policy.theta,
                sigma: policy.sigma,
                n_steps: stats.n,
                r2: bc.r2,
                note: exact.then(|| {
                    format!(
                        "episodes {u}..={v}: the actions are fitted exactly (σ̂ = 0), so the \
                         interval has no likelihood (a flat or copied signal?)"
                    )
                }),
            },
        })
    }
}

impl Resample for BehaviourCost {
    fn resampled(&self, order: &[usize]) -> Result<Self> {
        Ok(BehaviourCost {
            prefix: super::resample_prefix(&self.prefix, order)?,
        })
    }
}

impl IncrementalCost for BehaviourCost {
    type Episode = Episode;

    fn push_episode(&mut self, e: Episode) -> Result<()> {
        let stats = Self::episode_stats(&e, self.episodes())?;
        self.push_stats(stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::search::{run_segment, PenaltyMode, SegmentSettings};
    use crate::testkit::lqg::Lqg;

    /// Episodes of the scalar LQG under gain `k`.
    fn episodes(k: f64, n: usize, seed: u64) -> Vec<Episode> {
        Lqg::scalar().simulate(&[k], n, seed).episodes
    }

    #[test]
    fn a_history_from_episode_statistics_is_the_history_from_the_episodes_bit_for_bit() {
        let eps = episodes(-0.7, 9, 5);
        let a = BehaviourCost::with_episodes(eps.clone()).unwrap();
        let stats: Vec<_> = eps
            .iter()
            .enumerate()
            .map(|(t, e)| BehaviourCost::episode_stats(e, t).unwrap())
            .collect();
        let b = BehaviourCost::with_episode_stats(stats).unwrap();
        for (u, v) in [(0, 8), (3, 4), (2, 7)] {
            assert_eq!(
                a.fit(u, v).unwrap().cost.to_bits(),
                b.fit(u, v).unwrap().cost.to_bits()
            );
        }
    }

    #[test]
    fn the_cost_from_prefix_sums_is_the_maximised_gaussian_log_likelihood_of_a_fresh_fit() {
        let eps = episodes(-0.9, 12, 3);
        let cost = BehaviourCost::with_episodes(eps.clone()).unwrap();
        for &(u, v) in &[(0, 11), (2, 7), (5, 5), (10, 11)] {
            let fit = cost.fit(u, v).unwrap();
            let options = GaussianBcOptions {
                ridge: 0.0,
                sigma: SigmaRule::MaxLikelihood,
            };
            let (p, bc) = LinearGaussian::fit(&eps[u..=v], &options).unwrap();
            let direct = -(bc.n_steps as f64) * bc.mean_log_likelihood;
            assert!(
                (fit.cost - direct).abs() <= 1e-9 * direct.abs(),
                "{u}..={v}: {} vs {direct}",
                fit.cost
            );
            assert!((fit.solution.sigma - p.sigma).abs() <= 1e-9 * p.sigma);
        }
    }

    #[test]
    fn the_lean_cost_value_equals_the_fitted_cost_and_resampling_rebuilds_the_history() {
        let lqg = Lqg::planar();
        let k = lqg.optimal_gain(&[0.5, 0.2, 0.3]).unwrap();
        let eps = lqg.simulate(&k, 14, 3).episodes;
        let cost = BehaviourCost::with_episodes(eps.clone()).unwrap();
        for u in 0..14 {
            for v in u..14 {
                let (a, b) = (cost.cost_value(u, v).unwrap(), cost.fit(u, v).unwrap().cost);
                assert!(
                    (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                    "C({u}, {v}): {a} vs {b}"
                );
            }
        }
        // reordered (with a repeat) = pushed in that order
        let order = [5, 2, 2, 13, 0, 7];
        let re = cost.resampled(&order).unwrap();
        let pushed = BehaviourCost::with_episodes(order.iter().map(|&i| eps[i].clone())).unwrap();
        for (u, v) in [(0, 5), (1, 3), (2, 2), (3, 5)] {
            let (a, b) = (re.fit(u, v).unwrap().cost, pushed.fit(u, v).unwrap().cost);
            assert!(
                (a - b).abs() <= 1e-9 * b.abs().max(1.0),
                "C({u}, {v}): {a} vs {b}"
            );
        }
        assert!(cost.resampled(&[14]).is_err());
    }

    #[test]
    fn a_strong_change_of_policy_is_placed_exactly() {
        // 30 episodes of the planar operator optimal for one intention, then 30 for another:
        // the k = 2 change lands on episode 30.
        let lqg = Lqg::planar();
        let before = lqg.optimal_gain(&[0.8, 0.1, 0.1]).unwrap();
        let after = lqg.optimal_gain(&[0.1, 0.1, 0.8]).unwrap();
        for seed in 0..5 {
            let mut eps = lqg.simulate(&before, 30, 100 + seed).episodes;
            eps.extend(lqg.simulate(&after, 30, 200 + seed).episodes);
            let cost = BehaviourCost::with_episodes(eps).unwrap();
            let settings = SegmentSettings {
                max_regimes: 3,
                min_len: 2,
                penalty: PenaltyMode::Fixed(10.0),
            };
            let r = run_segment(&cost, &settings).unwrap();
            let k2 = r.segmentations[1].segmentation.as_ref().unwrap();
            assert_eq!(k2.change_points, vec![30], "seed {seed}");
        }
    }

    #[test]
    fn discrete_actions_and_other_dimensions_are_refused() {
        let mut cost = BehaviourCost::new();
        cost.push_episode(episodes(-0.9, 1, 1).remove(0)).unwrap();
        let planar = Lqg::planar();
        let k = planar.optimal_gain(&[0.3, 0.3, 0.4]).unwrap();
        let e = planar.simulate(&k, 1, 1).episodes.remove(0);
        let err = cost.push_episode(e).unwrap_err().to_string();
        assert!(err.contains("dimensions"), "{err}");
        assert_eq!(cost.episodes(), 1);
    }
}
