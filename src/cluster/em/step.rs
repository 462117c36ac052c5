//! The E-step and the M-step of MI-Σ-GIRL's EM (the equations in the parent module's docs):
//! the loss matrix L_ij = f_i(ω_j), responsibilities in log space, and the memoised weighted
//! Σ-GIRL fits of the M-step. The restart scheduler that runs them is the parent module.

use super::*;

pub(super) fn row_min(l: &[f64], i: usize, k: usize) -> f64 {
    l[i * k..(i + 1) * k]
        .iter()
        .copied()
        .fold(f64::INFINITY, f64::min)
}

/// L_ij = f_i(ω_j).
pub(super) fn loss_matrix(experts: &[Expert], weights: &[Vec<f64>]) -> Vec<f64> {
    experts
        .iter()
        .flat_map(|e| weights.iter().map(move |w| e.loss(w)))
        .collect()
}

/// log α_j − ½ L_ij.
pub(super) fn eq11_log_r(l: &[f64], alpha: &[f64], m: usize, k: usize) -> Vec<f64> {
    let mut out = vec![0.0; m * k];
    for i in 0..m {
        for j in 0..k {
            out[i * k + j] = alpha[j].ln() - 0.5 * l[i * k + j];
        }
    }
    out
}

/// The unnormalised log responsibilities of the chosen E-step.
pub(super) fn log_r(l: &[f64], alpha: &[f64], m: usize, k: usize, s: &EmSettings) -> Vec<f64> {
    match s.likelihood {
        Likelihood::Eq11 => eq11_log_r(l, alpha, m, k),
        Likelihood::Authors => l.iter().map(|x| -s.lambda * x).collect(),
    }
}

/// log Σ exp(x), −∞ for an empty or all −∞ slice.
pub fn lse(x: &[f64]) -> f64 {
    let max = x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY || max.is_nan() {
        return max;
    }
    max + x.iter().map(|v| (v - max).exp()).sum::<f64>().ln()
}

/// z from the loss matrix (see the module docs). A row whose log-responsibilities are all −∞
/// or NaN (an expert no intention explains) goes to the cluster of least loss.
pub(super) fn e_step(l: &[f64], alpha: &[f64], m: usize, k: usize, s: &EmSettings) -> Vec<f64> {
    let lr = log_r(l, alpha, m, k, s);
    let mut z = vec![0.0; m * k];
    for i in 0..m {
        let row = &lr[i * k..(i + 1) * k];
        let out = &mut z[i * k..(i + 1) * k];
        let norm = lse(row);
        if s.hard || !norm.is_finite() {
            let mut best = 0;
            for j in 1..k {
                if row[j] > row[best] || (row[best].is_nan() && !row[j].is_nan()) {
                    best = j;
                }
            }
            if !norm.is_finite() {
                best = (0..k)
                    .min_by(|&a, &b| l[i * k + a].total_cmp(&l[i * k + b]))
                    .unwrap_or(0);
            }
            out[best] = 1.0;
        } else {
            for j in 0..k {
                out[j] = (row[j] - norm).exp();
            }
        }
    }
    z
}

pub(super) struct MStep<'a> {
    pub(super) simplex: &'a SimplexSettings,
    pub(super) cache: &'a mut GroupCache,
    pub(super) solves: usize,
    pub(super) hits: usize,
}

impl MStep<'_> {
    /// ω_j = argmin Σ_i z_ij f_i(ω) for each j, α_j = mean_i z_ij.
    ///
    /// Hard: the group fit of the cluster's members (global, memoised by member set). Soft,
    /// first step: a global solve. Soft, later steps (generalised EM): a local descent from the
    /// previous ω_j, plus one from the best grid point of F_j when that point is below F_j at the
    /// previous ω_j; the lower end point wins, so F_j never increases.
    pub(super) fn step(
        &mut self,
        experts: &[Expert],
        z: &[f64],
        k: usize,
        s: &EmSettings,
        previous: Option<&[Vec<f64>]>,
    ) -> (Vec<Vec<f64>>, Vec<f64>) {
        let m = experts.len();
        let mut weights = Vec::with_capacity(k);
        let mut alpha = Vec::with_capacity(k);
        for j in 0..k {
            let col: Vec<f64> = (0..m).map(|i| z[i * k + j]).collect();
            alpha.push(col.iter().sum::<f64>() / m as f64);
            let zmax = col.iter().copied().fold(0.0, f64::max);
            let terms: Vec<(usize, f64)> = col
                .iter()
                .enumerate()
                .filter(|&(_, &x)| x > 0.0 && x >= 1e-8 * zmax)
                .map(|(i, &x)| (i, x))
                .collect();
            if terms.is_empty() {
                // Empty (only before a re-seed can act): keep the previous intention.
                weights.push(match previous {
                    Some(p) => p[j].clone(),
                    None => vec![1.0 / experts[0].n_features() as f64; experts[0].n_features()],
                });
                continue;
            }
            if s.hard {
                let members: Vec<usize> = terms.iter().map(|&(i, _)| i).collect();
                let before = self.cache.solves;
                let fit = self.cache.fit(experts, &members, self.simplex);
                weights.push(fit.weights.clone());
                if self.cache.solves > before {
                    self.solves += 1;
                } else {
                    self.hits += 1;
                }
                continue;
            }
            self.solves += 1;
            let Some(prev) = previous.map(|p| &p[j]) else {
                weights.push(fit_group(experts, &terms, self.simplex, &[]).weights);
                continue;
            };
            let f = WeightedSum::new(experts, &terms);
            let f_prev = f.value(prev);
            let mut best = girl::simplex::refine_from(&f, prev, self.simplex);
            if let Some((g, fg)) = f.grid_best() {
                if fg < f_prev {
                    let alt = girl::simplex::refine_from(&f, &g, self.simplex);
                    if alt.value < best.value {
                        best = alt;
                    }
                }
            }
            weights.push(best.weights);
        }
        (weights, alpha)
    }
}
