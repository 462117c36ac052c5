//! The exact clustering: the global minimum of the loss over every partition of the m experts
//! into exactly k non-empty groups,
//!
//! ```text
//! min_{G_1..G_k} Σ_j L(G_j),   L(G) = min_{ω∈Δ} Σ_{i∈G} f_i(ω)
//! ```
//!
//! There are S(m, k) such partitions (Stirling numbers of the second kind; m = 10, k = 4:
//! 34 105). They are enumerated as restricted growth strings (expert i joins one of the groups
//! opened by experts 0..i−1 or opens the next one), depth first, and each group's L(G) is
//! solved once and memoised by its member bitmask (at most 2^m − 1 groups).
//!
//! Branch and bound (on by default): adding an expert to a group never lowers its loss
//! (F_{G∪{i}} ≥ F_G pointwise, so their minima are ordered), hence the sum of the losses of the
//! partial groups at a node is a lower bound on every partition below it. A node is pruned when
//! that bound exceeds the best total found so far by more than 1e-9 relative (the slack covers
//! the solver's tolerance). Started from an upper bound (e.g. EM's answer), the search usually
//! visits a small fraction of the partitions; `prune: false` enumerates all of them.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::loss::GroupCache;
use super::Expert;
use crate::error::{Error, Result};
use crate::girl::SimplexSettings;

/// Exact-search settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExactSettings {
    /// Branch and bound on partial groups.
    pub prune: bool,
    /// Refuse when S(m, k) exceeds this.
    pub max_partitions: u128,
    /// `--search auto` searches exactly when S(m, k) is at most this
    /// ([`super::AUTO_EXACT_MAX_PARTITIONS`] by default; [`super::resolve_search`]).
    pub auto_max_partitions: u128,
}

impl Default for ExactSettings {
    fn default() -> Self {
        ExactSettings {
            prune: true,
            max_partitions: 100_000_000,
            auto_max_partitions: super::AUTO_EXACT_MAX_PARTITIONS,
        }
    }
}

/// What the exact search found and how.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ExactResult {
    /// Group of each expert, groups numbered by first member (restricted growth string).
    pub labels: Vec<usize>,
    /// The minimum total loss.
    pub total_loss: f64,
    /// S(m, k).
    pub partitions: u128,
    /// Complete partitions whose loss was summed.
    pub partitions_evaluated: u64,
    /// Search nodes cut by the bound.
    pub nodes_pruned: u64,
    /// Distinct groups whose ω was solved during the search.
    pub groups_solved: usize,
}

/// S(m, k), the number of partitions of m items into k non-empty groups (saturating).
pub fn stirling2(m: usize, k: usize) -> u128 {
    let mut s = vec![vec![0u128; k + 1]; m + 1];
    s[0][0] = 1;
    for n in 1..=m {
        for j in 1..=k.min(n) {
            s[n][j] = (j as u128)
                .saturating_mul(s[n - 1][j])
                .saturating_add(s[n - 1][j - 1]);
        }
    }
    s[m][k]
}

/// The exact search; `upper` is an optional known partition (labels) to start the bound from.
pub fn exact(
    experts: &[Expert],
    k: usize,
    simplex: &SimplexSettings,
    settings: &ExactSettings,
    cache: &mut GroupCache,
    upper: Option<&[usize]>,
) -> Result<ExactResult> {
    let m = experts.len();
    if k == 0 || k > m {
        return Err(Error::setting(
            "clusters",
            k,
            format!("1 ≤ k ≤ {m} (the number of experts) for the exact search"),
        ));
    }
    if m > 64 {
        return Err(Error::Invalid(format!(
            "the exact search handles at most 64 experts ({m} given); use EM"
        )));
    }
    let partitions = stirling2(m, k);
    if partitions > settings.max_partitions {
        return Err(Error::Invalid(format!(
            "the exact search would enumerate S({m}, {k}) = {partitions} partitions (limit {}); \
             use EM instead",
            settings.max_partitions
        )));
    }
    let solved_before = cache.solves;
    let mut search = Search {
        experts,
        k,
        simplex,
        prune: settings.prune,
        cache,
        losses: HashMap::new(),
        best: f64::INFINITY,
        best_labels: Vec::new(),
        labels: vec![0; m],
        blocks: Vec::with_capacity(k),
        evaluated: 0,
        pruned: 0,
    };
    if let Some(u) = upper {
        if u.len() == m && u.iter().all(|&j| j < k) {
            let mut masks = vec![0u64; k];
            for (i, &j) in u.iter().enumerate() {
                masks[j] |= 1 << i;
            }
            if masks.iter().all(|&b| b != 0) {
                let total: f64 = masks.iter().map(|&b| search.loss(b)).sum();
                search.best = total;
                search.best_labels = canonical(u);
            }
        }
    }
    search.dfs(0, 0.0);
    Ok(ExactResult {
        labels: search.best_labels,
        total_loss: search.best,
        partitions,
        partitions_evaluated: search.evaluated,
        nodes_pruned: search.pruned,
        groups_solved: search.cache.solves - solved_before,
    })
}

/// Relabels groups by first appearance.
pub fn canonical(labels: &[usize]) -> Vec<usize> {
    let mut map: HashMap<usize, usize> = HashMap::new();
    labels
        .iter()
        .map(|&l| {
            let next = map.len();
            *map.entry(l).or_insert(next)
        })
        .collect()
}

struct Search<'a> {
    experts: &'a [Expert],
    k: usize,
    simplex: &'a SimplexSettings,
    prune: bool,
    cache: &'a mut GroupCache,
    losses: HashMap<u64, f64>,
    best: f64,
    best_labels: Vec<usize>,
    labels: Vec<usize>,
    blocks: Vec<u64>,
    evaluated: u64,
    pruned: u64,
}

impl Search<'_> {
    fn loss(&mut self, mask: u64) -> f64 {
        if let Some(&v) = self.losses.get(&mask) {
            return v;
        }
        let v = self.cache.loss_of_mask(self.experts, mask, self.simplex);
        self.losses.insert(mask, v);
        v
    }

    /// Places expert i; `bound` = Σ losses of the current (partial) blocks when pruning.
    fn dfs(&mut self, i: usize, bound: f64) {
        let m = self.experts.len();
        if i == m {
            if self.blocks.len() != self.k {
                return;
            }
            self.evaluated += 1;
            let total = if self.prune {
                bound
            } else {
                let blocks = self.blocks.clone();
                blocks.iter().map(|&b| self.loss(b)).sum()
            };
            if total < self.best {
                self.best = total;
                self.best_labels = self.labels.clone();
            }
            return;
        }
        let open = self.blocks.len();
        let need = self.k - open;
        let remaining = m - i;
        // Join an existing block (only if enough experts remain to open the missing blocks).
        if remaining > need {
            for b in 0..open {
                let old = self.blocks[b];
                let new = old | (1 << i);
                let nb = if self.prune {
                    bound - self.loss(old) + self.loss(new)
                } else {
                    0.0
                };
                if self.prune && nb > self.best + 1e-9 * self.best.abs() {
                    self.pruned += 1;
                    continue;
                }
                self.blocks[b] = new;
                self.labels[i] = b;
                self.dfs(i + 1, nb);
                self.blocks[b] = old;
            }
        }
        if open < self.k {
            let new = 1u64 << i;
            let nb = if self.prune {
                bound + self.loss(new)
            } else {
                0.0
            };
            if self.prune && nb > self.best + 1e-9 * self.best.abs() {
                self.pruned += 1;
                return;
            }
            self.blocks.push(new);
            self.labels[i] = open;
            self.dfs(i + 1, nb);
            self.blocks.pop();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stirling_numbers_match_known_values() {
        assert_eq!(stirling2(10, 4), 34_105);
        assert_eq!(stirling2(14, 3), 788_970);
        assert_eq!(stirling2(5, 5), 1);
        assert_eq!(stirling2(5, 1), 1);
        assert_eq!(stirling2(3, 4), 0);
        assert_eq!(stirling2(3, 2), 3);
        // Saturates instead of overflowing (S(200, 100) is far above u128::MAX).
        assert_eq!(stirling2(200, 100), u128::MAX);
        assert_eq!(stirling2(200, 1), 1);
    }

    #[test]
    fn canonical_numbers_groups_by_first_member() {
        assert_eq!(canonical(&[2, 2, 0, 1, 0]), vec![0, 0, 1, 2, 1]);
    }
}
