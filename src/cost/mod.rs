//! Interval costs over episodes.
//!
//! An **interval cost** C(u, v) scores the hypothesis "episodes u..=v (0-based, both inclusive)
//! form one regime"; the lower, the better the regime explains its episodes. Every cost also
//! returns the **solution** fitted on the interval (for Σ-GIRL the regime's reward weights ω and
//! its BC parameters), so that reports can say what each regime optimizes.
//!
//! The search ([`crate::search`]) sees only these traits — the split `ruptures` makes between
//! costs and search methods:
//!
//! - [`IntervalCost`]: a cost over a fixed number of episodes (batch search, PELT);
//! - [`IncrementalCost`]: an [`IntervalCost`] that grows by one episode at a time and hands the
//!   new column C(u, T−1) to the incremental engine; it serializes for snapshots.
//!
//! Contract on cost values: `f64::INFINITY` means "this interval is not allowed"; NaN and
//! `-inf` are errors (the search rejects them with an error naming the interval). Searches never
//! ask for intervals shorter than their minimum regime length, so a cost only needs a rule for
//! the lengths it accepts.
//!
//! Implementations: [`sigma_girl::SigmaGirlCost`] (NS-Σ-GIRL's cost: BC, Jacobians and
//! Σ-GIRL on the interval), [`behaviour::BehaviourCost`] (the negative maximised likelihood of
//! the interval's actions under one linear-Gaussian policy: did the behaviour change?),
//! [`matrix::MatrixCost`] (a precomputed (T, T) `.npy` matrix) and [`l2::L2Cost`]
//! (Gaussian-mean / L2 cost, the test cost).

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::Result;

pub mod behaviour;
pub mod bootstrap;
pub mod l2;
pub mod matrix;
pub mod registry;
pub mod sigma_girl;

/// What a cost fits on an interval, as far as reports are concerned.
///
/// Search code clones and serializes solutions but never looks inside them.
pub trait RegimeSolution: Clone + std::fmt::Debug + Serialize + DeserializeOwned {
    /// The regime's parameter vector shown in reports: the reward weights ω for Σ-GIRL, the
    /// segment mean for [`l2::L2Cost`], `None` when the cost has no parameters (a matrix).
    fn weights(&self) -> Option<&[f64]>;

    /// Why the interval's data do not identify [`RegimeSolution::weights`] (empty: identified,
    /// or the cost has no identifiability test). Front ends show these reasons instead of the
    /// weights (`girl::identify`).
    fn not_identified(&self) -> &[String] {
        &[]
    }

    /// The weights front ends show: [`RegimeSolution::weights`] when the interval's data
    /// identify them, `None` when they do not (the reasons are
    /// [`RegimeSolution::not_identified`]). Searches and bootstraps use `weights`.
    fn shown_weights(&self) -> Option<&[f64]> {
        self.weights().filter(|_| self.not_identified().is_empty())
    }

    /// Heap bytes owned by this solution (for the engine's memory report); 0 by default.
    fn heap_bytes(&self) -> usize {
        0
    }
}

/// The solution of a cost that fits nothing (a precomputed matrix): no weights.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct NoSolution;

impl RegimeSolution for NoSolution {
    fn weights(&self) -> Option<&[f64]> {
        None
    }
}

/// The cost of one interval and the solution fitted on it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IntervalFit<S> {
    /// C(u, v); `f64::INFINITY` = not allowed.
    pub cost: f64,
    /// What the cost fitted on the interval.
    pub solution: S,
}

/// A cost C(u, v) over the episodes 0..T of a history.
pub trait IntervalCost {
    /// What is fitted on an interval.
    type Solution: RegimeSolution;

    /// The number of episodes T the cost covers.
    fn episodes(&self) -> usize;

    /// The cost of episodes `u..=v` and its solution. Callers guarantee `u ≤ v < episodes()` and
    /// `v − u + 1 ≥ min_len` of the search asking.
    fn fit(&self, u: usize, v: usize) -> Result<IntervalFit<Self::Solution>>;

    /// C(u, v) alone, for searches that need no solutions (the permutation tests of
    /// [`crate::search::confirm`]): the value of `fit(u, v).cost` up to rounding. The default
    /// calls [`IntervalCost::fit`]; a cost may compute it without building the solution.
    fn cost_value(&self, u: usize, v: usize) -> Result<f64> {
        Ok(self.fit(u, v)?.cost)
    }

    /// The fits of every interval ending at `v` with at least `min_len` episodes: element `u`
    /// is `fit(u, v)` for `u = 0..=v+1−min_len`. The default calls [`IntervalCost::fit`] in
    /// order; a cost may compute them in parallel, but must return the same values.
    fn fit_column(&self, v: usize, min_len: usize) -> Result<Vec<IntervalFit<Self::Solution>>> {
        let count = (v + 2).saturating_sub(min_len.max(1));
        (0..count).map(|u| self.fit(u, v)).collect()
    }
}

/// A cost model that can rebuild itself over its own episodes in another order, repeats allowed:
/// what a permutation test (episodes reordered) or a bootstrap (episodes drawn with replacement)
/// needs, without the caller keeping the episodes. The rebuilt model has the same settings, and
/// its fits are those of a model built by pushing the episodes in that order (up to rounding of
/// the prefix sums, ~1e-15 relative).
pub trait Resample: IntervalCost + Sized {
    /// The same cost model over the episodes `order` (indices into this history).
    fn resampled(&self, order: &[usize]) -> Result<Self>;
}

/// Checks that every index of `order` names one of `episodes` episodes.
pub(crate) fn check_order(order: &[usize], episodes: usize) -> Result<()> {
    match order.iter().find(|&&i| i >= episodes) {
        Some(i) => Err(crate::error::Error::Invalid(format!(
            "resampling: episode {i} of a history of {episodes} episodes"
        ))),
        None => Ok(()),
    }
}

/// The prefix sums of additive statistics `prefix` (prefix[i] = Σ of episodes 0..i) rebuilt for
/// the episodes `order`.
pub(crate) fn resample_prefix(
    prefix: &[crate::policy::GaussianStats],
    order: &[usize],
) -> Result<Vec<crate::policy::GaussianStats>> {
    check_order(order, prefix.len().saturating_sub(1))?;
    let Some(first) = prefix.first() else {
        return Ok(Vec::new());
    };
    let mut out = Vec::with_capacity(order.len() + 1);
    out.push(crate::policy::GaussianStats::zeros(
        first.state_dim,
        first.action_dim,
    ));
    for &i in order {
        let mut next = out.last().expect("nonempty").clone();
        next.add(&prefix[i + 1].sub(&prefix[i]));
        out.push(next);
    }
    Ok(out)
}

/// A cost model extended one episode at a time (the incremental engine's view of a cost).
///
/// After `push_episode` the cost covers one more episode, T; [`IncrementalCost::new_column`]
/// returns the fits of the intervals ending at the new last episode. The whole model serializes
/// (serde) so the engine's snapshot can carry it; restoring it must give bit-identical costs.
pub trait IncrementalCost: IntervalCost + Serialize + DeserializeOwned {
    /// What one push brings: an episode of the dataset for Σ-GIRL, a signal row for L2, a
    /// column of costs for a matrix.
    type Episode;

    /// Appends an episode: afterwards `episodes()` is one larger. On error the model must be
    /// left as it was.
    fn push_episode(&mut self, episode: Self::Episode) -> Result<()>;

    /// The new column after a push: element `u` is the fit of `u..=T−1` for
    /// `u = 0..=T−min_len` (only intervals of at least `min_len` episodes; empty when
    /// `T < min_len`). The default is [`IntervalCost::fit_column`] of the last episode.
    fn new_column(&self, min_len: usize) -> Result<Vec<IntervalFit<Self::Solution>>> {
        match self.episodes() {
            0 => Ok(Vec::new()),
            t => self.fit_column(t - 1, min_len),
        }
    }
}
