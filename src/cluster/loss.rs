//! The clustering loss and the weighted Σ-GIRL problem of the M-step.
//!
//! The loss of a partition of the experts into groups G_1..G_k is
//!
//! ```text
//! L(G_1..G_k) = Σ_j min_{ω∈Δ} Σ_{i∈G_j} f_i(ω)
//! ```
//!
//! with f_i each expert's own Σ-GIRL objective (its own covariance Σ̂_i/n_i), i.e. the authors'
//! per-agent loss; their published highway figure (k = 4: 190.317) is this quantity. The M-step
//! of eq. 12 minimises Σ_i z_ij n_i ‖Ĵ̄_iω‖²_{[(ω⊗I)ᵀΣ̂_i(ω⊗I)]⁻¹}, and since
//! f_i = n_i ‖Ĵ̄_iω‖²_{[(ω⊗I)ᵀΣ̂_i(ω⊗I)]⁻¹} already carries n_i, the M-step objective is
//! F_j(ω) = Σ_i z_ij f_i(ω) ([`WeightedSum`]), minimised by [`girl::simplex::minimize`].
//!
//! Every expert's f_i on the search grid is computed once ([`super::Expert`]); F_j on the grid
//! is then a weighted sum of cached values, so a weighted solve costs only its refinements.

use std::collections::HashMap;

use serde::{Deserialize, Serialize};

use super::Expert;
use crate::girl::{self, SimplexObjective, SimplexSettings};

/// F(ω) = Σ_t z_t f_{i_t}(ω) over terms (i_t, z_t) with z_t > 0.
pub struct WeightedSum<'a> {
    experts: &'a [Expert],
    terms: Vec<(usize, f64)>,
    q: usize,
    grid_n: usize,
}

impl<'a> WeightedSum<'a> {
    /// The weighted sum of `experts[i]` with weights z for each `(i, z)`; zero weights are
    /// dropped (0·∞ would poison the sum where some f_i is undefined).
    pub fn new(experts: &'a [Expert], terms: &[(usize, f64)]) -> Self {
        let q = experts.first().map_or(0, Expert::n_features);
        let grid_n = experts.first().map_or(1, Expert::grid_n);
        WeightedSum {
            experts,
            terms: terms.iter().copied().filter(|&(_, z)| z > 0.0).collect(),
            q,
            grid_n,
        }
    }

    /// The best point of the cached grid and F there (`None` without cached values).
    pub fn grid_best(&self) -> Option<(Vec<f64>, f64)> {
        let len = girl::simplex::grid_size(self.q, self.grid_n);
        let mut best: Option<(usize, f64)> = None;
        for idx in 0..len {
            let mut v = 0.0;
            for &(i, z) in &self.terms {
                v += z * self.experts[i].grid_value(self.grid_n, idx)?;
            }
            if v.is_finite() && best.is_none_or(|(_, b)| v < b) {
                best = Some((idx, v));
            }
        }
        let (idx, v) = best?;
        let p = &girl::simplex::grid_points(self.q, self.grid_n)[idx];
        let inv = 1.0 / self.grid_n as f64;
        Some((p.iter().map(|&k| k as f64 * inv).collect(), v))
    }

    /// Index of `w` in the cached grid, when w is one of its points.
    fn grid_index(&self, w: &[f64]) -> Option<usize> {
        let n = self.grid_n as f64;
        let mut p = [0u32; 8];
        if self.q > p.len() {
            return None;
        }
        let mut total = 0u32;
        for (k, &x) in w.iter().enumerate() {
            let y = x * n;
            let r = y.round();
            if (y - r).abs() > 1e-9 || r < 0.0 {
                return None;
            }
            p[k] = r as u32;
            total += p[k];
        }
        (total as usize == self.grid_n).then(|| grid_rank(&p[..self.q], self.grid_n))
    }
}

impl SimplexObjective for WeightedSum<'_> {
    fn dim(&self) -> usize {
        self.q
    }

    fn value(&self, w: &[f64]) -> f64 {
        if let Some(idx) = self.grid_index(w) {
            let cached: Option<f64> = self
                .terms
                .iter()
                .map(|&(i, z)| self.experts[i].grid_value(self.grid_n, idx).map(|v| z * v))
                .sum();
            if let Some(v) = cached {
                return v;
            }
        }
        self.terms
            .iter()
            .map(|&(i, z)| z * self.experts[i].loss(w))
            .sum()
    }

    fn value_grad(&self, w: &[f64], grad: &mut [f64]) -> f64 {
        grad.iter_mut().for_each(|g| *g = 0.0);
        let mut gi = vec![0.0; self.q];
        let mut v = 0.0;
        for &(i, z) in &self.terms {
            v += z * self.experts[i].loss_grad(w, &mut gi);
            for (g, x) in grad.iter_mut().zip(&gi) {
                *g += z * x;
            }
        }
        v
    }

    fn hessian(&self, w: &[f64], hess: &mut [f64]) -> bool {
        let q = self.q;
        let mut hi = vec![0.0; q * q];
        hess.iter_mut().for_each(|h| *h = 0.0);
        for &(i, z) in &self.terms {
            if !self.experts[i].loss_hess(w, &mut hi) {
                return false;
            }
            for (h, x) in hess.iter_mut().zip(&hi) {
                *h += z * x;
            }
        }
        true
    }
}

/// Rank of a composition of n into q parts in [`girl::simplex::grid_points`] order
/// (lexicographic, first coordinate descending).
pub fn grid_rank(p: &[u32], n: usize) -> usize {
    let q = p.len();
    let mut r = 0usize;
    let mut left = n as u32;
    for k in 0..q.saturating_sub(1) {
        for a in (p[k] + 1..=left).rev() {
            r += girl::simplex::grid_size(q - k - 1, (left - a) as usize);
        }
        left -= p[k];
    }
    r
}

/// The answer of one weighted Σ-GIRL solve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GroupFit {
    /// argmin_ω F(ω).
    pub weights: Vec<f64>,
    /// F at the minimiser.
    pub loss: f64,
    /// The refinement met its tolerance.
    pub converged: bool,
    /// Objective evaluations of the weighted sum.
    pub evaluations: usize,
}

/// min_ω Σ_t z_t f_{i_t}(ω) on the simplex, started also from `warm` (e.g. the previous M-step's
/// ω_j) and from every term's individual ω̂_i and GIRL QP solution when at most 3 terms are
/// present (so a one-expert group starts where that expert's own solve did).
pub fn fit_group(
    experts: &[Expert],
    terms: &[(usize, f64)],
    simplex: &SimplexSettings,
    warm: &[Vec<f64>],
) -> GroupFit {
    let f = WeightedSum::new(experts, terms);
    if f.terms.is_empty() {
        let q = f.q.max(1);
        return GroupFit {
            weights: vec![1.0 / q as f64; q],
            loss: 0.0,
            converged: true,
            evaluations: 0,
        };
    }
    let mut starts: Vec<Vec<f64>> = warm.to_vec();
    if f.terms.len() <= 3 {
        for &(i, _) in &f.terms {
            if !experts[i].individual_weights.is_empty() {
                starts.push(experts[i].individual_weights.clone());
            }
            if !experts[i].girl_weights.is_empty() {
                starts.push(experts[i].girl_weights.clone());
            }
        }
    }
    let m = girl::simplex::minimize(&f, simplex, &starts);
    GroupFit {
        weights: m.weights,
        loss: m.value,
        converged: m.converged,
        evaluations: m.evaluations,
    }
}

/// Group fits memoised by member set: the loss of a group G is min_ω Σ_{i∈G} f_i(ω).
#[derive(Debug, Default)]
pub struct GroupCache {
    fits: HashMap<Vec<u64>, GroupFit>,
    /// Number of solves actually run.
    pub solves: usize,
    /// Number of lookups answered from the cache.
    pub hits: usize,
}

impl GroupCache {
    /// An empty cache.
    pub fn new() -> Self {
        GroupCache::default()
    }

    /// The fit of the group `members` (indices into `experts`, any order).
    pub fn fit(
        &mut self,
        experts: &[Expert],
        members: &[usize],
        simplex: &SimplexSettings,
    ) -> &GroupFit {
        let key = bitset(members, experts.len());
        if self.fits.contains_key(&key) {
            self.hits += 1;
        } else {
            self.solves += 1;
            let terms: Vec<(usize, f64)> = members.iter().map(|&i| (i, 1.0)).collect();
            let fit = fit_group(experts, &terms, simplex, &[]);
            self.fits.insert(key.clone(), fit);
        }
        &self.fits[&key]
    }

    /// The loss of the group with bitmask `mask` (experts 0..64).
    pub fn loss_of_mask(
        &mut self,
        experts: &[Expert],
        mask: u64,
        simplex: &SimplexSettings,
    ) -> f64 {
        let members: Vec<usize> = (0..64).filter(|&i| mask >> i & 1 == 1).collect();
        self.fit(experts, &members, simplex).loss
    }
}

fn bitset(members: &[usize], m: usize) -> Vec<u64> {
    let mut words = vec![0u64; m.div_ceil(64).max(1)];
    for &i in members {
        words[i / 64] |= 1 << (i % 64);
    }
    words
}

/// The loss of a hard assignment `labels` (cluster index per expert) into k groups:
/// Σ_j min_ω Σ_{i: labels_i = j} f_i(ω), with each group's fit. Empty groups contribute 0 and
/// get `None`.
pub fn partition_loss(
    experts: &[Expert],
    labels: &[usize],
    k: usize,
    simplex: &SimplexSettings,
    cache: &mut GroupCache,
) -> (f64, Vec<Option<GroupFit>>) {
    let mut total = 0.0;
    let mut fits = Vec::with_capacity(k);
    for j in 0..k {
        let members: Vec<usize> = (0..labels.len()).filter(|&i| labels[i] == j).collect();
        if members.is_empty() {
            fits.push(None);
            continue;
        }
        let fit = cache.fit(experts, &members, simplex).clone();
        total += fit.loss;
        fits.push(Some(fit));
    }
    (total, fits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_rank_inverts_the_grid_order() {
        for (q, n) in [(2, 40), (3, 20), (4, 12), (5, 6)] {
            for (i, p) in girl::simplex::grid_points(q, n).iter().enumerate() {
                assert_eq!(grid_rank(p, n), i, "q={q} n={n} p={p:?}");
            }
        }
    }
}
