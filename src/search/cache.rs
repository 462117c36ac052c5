//! The cost cache: C(u, v) and the fitted solution of every interval the search may use.
//!
//! Stored column by column (the column of v holds u = 0..=v at offset v(v+1)/2 + u), so that
//! the incremental engine appends one column per episode. Intervals shorter than `min_len` are
//! never evaluated; they hold `+inf` and no solution. Memory: T(T+1)/2 costs (8 bytes each)
//! plus one `Option<S>` and the solution's heap per evaluated interval — O(T²).

use serde::{Deserialize, Serialize};

use crate::base::nonfinite;
use crate::cost::{IncrementalCost, IntervalCost, IntervalFit, RegimeSolution};
use crate::error::{Error, Result};

/// Costs and solutions of all intervals of at least `min_len` episodes of a prefix 0..T.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CostCache<S> {
    min_len: usize,
    episodes: usize,
    #[serde(with = "nonfinite::vec")]
    costs: Vec<f64>,
    solutions: Vec<Option<S>>,
    intervals_evaluated: u64,
}

#[inline]
fn offset(u: usize, v: usize) -> usize {
    v * (v + 1) / 2 + u
}

impl<S: Clone> CostCache<S> {
    /// An empty cache for regimes of at least `min_len` ≥ 1 episodes.
    pub fn new(min_len: usize) -> Result<Self> {
        if min_len == 0 {
            return Err(Error::setting("min_len", min_len, "≥ 1 episode"));
        }
        Ok(CostCache {
            min_len,
            episodes: 0,
            costs: Vec::new(),
            solutions: Vec::new(),
            intervals_evaluated: 0,
        })
    }

    /// Evaluates every interval of at least `min_len` episodes of `cost`, column by column.
    pub fn from_cost<C: IntervalCost<Solution = S>>(cost: &C, min_len: usize) -> Result<Self> {
        let mut cache = Self::new(min_len)?;
        let t = cost.episodes();
        cache.costs.reserve(t * (t + 1) / 2);
        cache.solutions.reserve(t * (t + 1) / 2);
        for v in 0..t {
            cache.push_column(cost.fit_column(v, min_len)?)?;
        }
        Ok(cache)
    }

    /// Asks an incremental cost for its new column and appends it.
    pub fn extend_from<C: IncrementalCost<Solution = S>>(&mut self, cost: &C) -> Result<()> {
        if cost.episodes() != self.episodes + 1 {
            return Err(Error::Invalid(format!(
                "cost covers {} episodes, the cache {}: push exactly one episode at a time",
                cost.episodes(),
                self.episodes
            )));
        }
        let column = cost.new_column(self.min_len)?;
        self.push_column(column)
    }

    /// Appends the column of the new last episode v = T: `fits[u]` is the fit of u..=v for
    /// u = 0..=v+1−min_len (exactly that many). Rejects NaN and `-inf` costs.
    pub fn push_column(&mut self, fits: Vec<IntervalFit<S>>) -> Result<()> {
        let v = self.episodes;
        let expected = (v + 2).saturating_sub(self.min_len);
        if fits.len() != expected {
            return Err(Error::Invalid(format!(
                "cost column of episode {v}: expected {expected} interval fits (u in 0..{expected}), got {}",
                fits.len()
            )));
        }
        if let Some((u, fit)) = fits
            .iter()
            .enumerate()
            .find(|(_, f)| f.cost.is_nan() || f.cost == f64::NEG_INFINITY)
        {
            return Err(Error::Degenerate(format!(
                "interval cost C({u}, {v}) is {}; a cost must be finite or +inf (not allowed)",
                fit.cost
            )));
        }
        self.intervals_evaluated += fits.len() as u64;
        for fit in fits {
            self.costs.push(fit.cost);
            self.solutions.push(Some(fit.solution));
        }
        for _ in expected..=v {
            self.costs.push(f64::INFINITY);
            self.solutions.push(None);
        }
        self.episodes += 1;
        Ok(())
    }

    /// Reserves room for `episodes` more columns (avoids re-allocation while streaming).
    pub fn reserve(&mut self, episodes: usize) {
        let t = self.episodes + episodes;
        let more = (t * (t + 1) / 2).saturating_sub(self.costs.len());
        self.costs.reserve(more);
        self.solutions.reserve(more);
    }

    /// Number of episodes T covered.
    pub fn episodes(&self) -> usize {
        self.episodes
    }

    /// Minimum regime length.
    pub fn min_len(&self) -> usize {
        self.min_len
    }

    /// C(u, v) (`+inf` for intervals shorter than `min_len`). Requires u ≤ v < T.
    #[inline]
    pub fn cost(&self, u: usize, v: usize) -> f64 {
        self.costs[offset(u, v)]
    }

    /// C(u, v) for u = 0..=v, contiguous.
    #[inline]
    pub fn column(&self, v: usize) -> &[f64] {
        &self.costs[offset(0, v)..=offset(v, v)]
    }

    /// The solution fitted on u..=v, if that interval was evaluated.
    pub fn solution(&self, u: usize, v: usize) -> Option<&S> {
        self.solutions.get(offset(u, v)).and_then(Option::as_ref)
    }

    /// How many intervals were evaluated (cost calls) to fill the cache.
    pub fn intervals_evaluated(&self) -> u64 {
        self.intervals_evaluated
    }
}

impl<S: RegimeSolution> CostCache<S> {
    /// Approximate bytes held: the cost array, the solution slots and the solutions' heap.
    pub fn memory_bytes(&self) -> usize {
        self.costs.capacity() * std::mem::size_of::<f64>()
            + self.solutions.capacity() * std::mem::size_of::<Option<S>>()
            + self
                .solutions
                .iter()
                .flatten()
                .map(RegimeSolution::heap_bytes)
                .sum::<usize>()
    }
}
