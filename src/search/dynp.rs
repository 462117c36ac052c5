//! Optimal segmentation into k = 1..K regimes at once (the paper's Algorithm 2, the "Opt"
//! dynamic programme), over the prefix table only.
//!
//! With m = `min_len` and C the cached interval costs:
//!
//! ```text
//! C_1(0, v) = C(0, v)
//! C_k(0, v) = min_{s = (k−1)m ..= v+1−m}  C_{k−1}(0, s−1) + C(s, v)      (k ≥ 2)
//! ```
//!
//! where s is the first episode of the k-th (last) regime. The argmin s is kept as a back
//! pointer; the segmentation into k regimes of 0..T is recovered by following them from
//! v = T−1. One column v costs O(K·T) additions, the whole table O(K·T²) given the costs; the
//! authors' all-pairs table C_k(u, v) (O(K·T³)) is never built.
//!
//! **Tie rule.** s is scanned upwards and replaced only on a strictly smaller value, so the
//! smallest optimal s wins. Because every prefix of an optimal segmentation is optimal, the
//! result is, among all optimal segmentations, the one whose last change point is earliest;
//! among those, the one whose second-to-last change point is earliest; and so on
//! (lexicographic minimum of the reversed change-point vector). It is the authors' rule
//! ("backtrack from the last episode taking the smallest t on ties").
//!
//! Infinite candidates never win (`inf < inf` is false), so C_k(0, v) = +inf with no back
//! pointer means "no segmentation of 0..=v into k allowed regimes".

use serde::{Deserialize, Serialize};

use super::cache::CostCache;
use super::{segmentation_from_starts, KSegmentation, NONE};
use crate::base::nonfinite;
use crate::error::{Error, Result};

/// The DP prefix tables C_k(0, v) and back pointers, for k = 1..=K and v = 0..T.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DpTable {
    max_regimes: usize,
    min_len: usize,
    episodes: usize,
    /// `values[k−1][v]` = C_k(0, v).
    #[serde(with = "nonfinite::vec2")]
    values: Vec<Vec<f64>>,
    /// `starts[k−1][v]` = first episode of the last regime in the optimum of C_k(0, v)
    /// (`usize::MAX` when infeasible).
    starts: Vec<Vec<usize>>,
    /// Candidate sums evaluated so far.
    cells_evaluated: u64,
}

impl DpTable {
    /// An empty table for up to `max_regimes` ≥ 1 regimes of ≥ `min_len` ≥ 1 episodes.
    pub fn new(max_regimes: usize, min_len: usize) -> Result<Self> {
        if max_regimes == 0 {
            return Err(Error::setting("max_regimes", max_regimes, "≥ 1"));
        }
        if min_len == 0 {
            return Err(Error::setting("min_len", min_len, "≥ 1 episode"));
        }
        Ok(DpTable {
            max_regimes,
            min_len,
            episodes: 0,
            values: vec![Vec::new(); max_regimes],
            starts: vec![Vec::new(); max_regimes],
            cells_evaluated: 0,
        })
    }

    /// The whole table over a cache (batch): [`DpTable::extend`] for every column.
    pub fn build<S: Clone>(cache: &CostCache<S>, max_regimes: usize) -> Result<Self> {
        let mut dp = Self::new(max_regimes, cache.min_len())?;
        while dp.episodes < cache.episodes() {
            dp.extend(cache)?;
        }
        Ok(dp)
    }

    /// Adds column v = (episodes so far) from the cache's column v: O(K·v).
    pub fn extend<S: Clone>(&mut self, cache: &CostCache<S>) -> Result<()> {
        let v = self.episodes;
        if cache.episodes() <= v || cache.min_len() != self.min_len {
            return Err(Error::Invalid(format!(
                "DP column {v} needs a cache of > {v} episodes with min_len {}",
                self.min_len
            )));
        }
        let column = cache.column(v);
        let m = self.min_len;
        let first = column[0];
        self.values[0].push(first);
        self.starts[0].push(if first < f64::INFINITY { 0 } else { NONE });
        for k in 2..=self.max_regimes {
            let mut best = f64::INFINITY;
            let mut arg = NONE;
            let lo = (k - 1) * m;
            if v + 1 >= m && lo <= v + 1 - m {
                let previous = &self.values[k - 2];
                let before = &previous[lo - 1..=v - m];
                let last = &column[lo..=v + 1 - m];
                for (i, (&p, &c)) in before.iter().zip(last).enumerate() {
                    let candidate = p + c;
                    if candidate < best {
                        best = candidate;
                        arg = lo + i;
                    }
                }
                self.cells_evaluated += (v + 2 - m - lo) as u64;
            }
            self.values[k - 1].push(best);
            self.starts[k - 1].push(arg);
        }
        self.episodes += 1;
        Ok(())
    }

    /// Reserves room for `episodes` more columns.
    pub fn reserve(&mut self, episodes: usize) {
        self.values.iter_mut().for_each(|r| r.reserve(episodes));
        self.starts.iter_mut().for_each(|r| r.reserve(episodes));
    }

    /// Episodes covered.
    pub fn episodes(&self) -> usize {
        self.episodes
    }

    /// K.
    pub fn max_regimes(&self) -> usize {
        self.max_regimes
    }

    /// Candidate sums evaluated so far.
    pub fn cells_evaluated(&self) -> u64 {
        self.cells_evaluated
    }

    /// C_k(0, T−1): the optimal total cost with exactly k regimes (`+inf` when infeasible).
    pub fn optimum(&self, k: usize) -> f64 {
        match (k, self.episodes) {
            (0, _) | (_, 0) => f64::INFINITY,
            _ if k > self.max_regimes => f64::INFINITY,
            _ => self.values[k - 1][self.episodes - 1],
        }
    }

    /// F(k, t): the optimal total cost of the first `t` ≥ 1 episodes in exactly `k` regimes
    /// (`+inf` when infeasible or out of range); `optimum_at(k, T) = optimum(k)`.
    pub fn optimum_at(&self, k: usize, t: usize) -> f64 {
        if k == 0 || k > self.max_regimes || t == 0 {
            return f64::INFINITY;
        }
        self.values[k - 1]
            .get(t - 1)
            .copied()
            .unwrap_or(f64::INFINITY)
    }

    /// Regime starts of the optimal k-segmentation of 0..T, by back pointers.
    pub fn starts(&self, k: usize) -> Option<Vec<usize>> {
        if k == 0 || k > self.max_regimes || self.episodes == 0 {
            return None;
        }
        let mut starts = vec![0; k];
        let mut end = self.episodes - 1;
        for j in (1..=k).rev() {
            let s = self.starts[j - 1][end];
            if s == NONE {
                return None;
            }
            starts[j - 1] = s;
            if j > 1 {
                end = s - 1;
            }
        }
        Some(starts)
    }

    /// The optimal segmentations of 0..T for every k = 1..=K, infeasible ones included.
    pub fn segmentations<S: Clone>(&self, cache: &CostCache<S>) -> Result<Vec<KSegmentation<S>>> {
        (1..=self.max_regimes)
            .map(|k| {
                let segmentation = match self.starts(k) {
                    Some(starts) => Some(segmentation_from_starts(cache, &starts, self.episodes)?),
                    None => None,
                };
                Ok(KSegmentation { k, segmentation })
            })
            .collect()
    }

    /// Bytes held by the tables.
    pub fn memory_bytes(&self) -> usize {
        self.values
            .iter()
            .map(|r| r.capacity() * 8)
            .chain(self.starts.iter().map(|r| r.capacity() * 8))
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::matrix::MatrixCost;

    #[test]
    fn ties_go_to_the_earliest_change_point() {
        // Every 2-segmentation of 4 episodes costs 2; the earliest change point (1) wins.
        let rows = vec![vec![1.0; 4]; 4];
        let cache = CostCache::from_cost(&MatrixCost::from_rows(&rows).unwrap(), 1).unwrap();
        let dp = DpTable::build(&cache, 3).unwrap();
        assert_eq!(dp.starts(2), Some(vec![0, 1]));
        assert_eq!(dp.starts(3), Some(vec![0, 1, 2]));
        assert_eq!(dp.optimum(3), 3.0);
    }

    #[test]
    fn too_many_regimes_for_min_len_are_infeasible() {
        let rows = vec![vec![1.0; 5]; 5];
        let cache = CostCache::from_cost(&MatrixCost::from_rows(&rows).unwrap(), 2).unwrap();
        let dp = DpTable::build(&cache, 3).unwrap();
        assert!(dp.starts(2).is_some());
        assert_eq!(dp.starts(3), None);
        assert_eq!(dp.optimum(3), f64::INFINITY);
    }
}
