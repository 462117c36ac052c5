//! Global minimisation of a smooth function on the probability simplex
//! Δ = {ω ∈ R^q : ω ≥ 0, Σ ω = 1}.
//!
//! The Σ-GIRL objective is smooth, scale-invariant and in general non-convex, so a local method
//! alone can stop in the wrong basin. The search here is:
//!
//! 1. **grid**: f on every point of the regular simplex grid {k/N : Σ k = N} (N = 40, 20, 12
//!    for q = 2, 3, 4: 41, 231, 455 points; for q > 4 the largest N with at most 2000 points —
//!    a documented best effort, since no finite grid certifies a global optimum in high
//!    dimension);
//! 2. **starts**: every *discrete local minimum* of the grid (a point no worse than each
//!    neighbour obtained by moving 1/N of mass between two coordinates), best first, up to
//!    `max_starts`, plus caller-supplied points (e.g. the GIRL QP solution);
//! 3. **refinement**: from each start an active-set projected Newton method (below) that only
//!    accepts decreasing steps, so the answer is never worse than the best grid point.
//!
//! Projected Newton on the face F = {k : ω_k > 0}: the multiplier of Σω = 1 is λ = mean_F ∇f,
//! the reduced gradient r_k = ∇f_k − λ (k ∈ F). The Newton step solves H_r p = −r in the
//! coordinates e_k − e_last (k ∈ F), H_r from the objective's Hessian where it has one
//! ([`SimplexObjective::hessian`]), else from central differences of the analytic gradient;
//! a non-positive-definite H_r falls back to steepest descent. A step that reaches the boundary
//! stops there and drops that coordinate from F. At a stationary point of the face, a zero
//! coordinate with ∇f_k − λ < 0 (a violated KKT condition) is released into F. The KKT
//! conditions at the answer: ∇f_k = λ on the support, ∇f_k ≥ λ off it (for a scale-invariant
//! f, λ = 0 by Euler's theorem).

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};

/// A smooth function on (a neighbourhood of) the simplex.
pub trait SimplexObjective {
    /// Dimension q.
    fn dim(&self) -> usize;
    /// f(ω); `f64::INFINITY` where undefined.
    fn value(&self, w: &[f64]) -> f64;
    /// f(ω), writing ∇f(ω) into `grad`.
    fn value_grad(&self, w: &[f64], grad: &mut [f64]) -> f64;
    /// ∇²f(ω) into `hess` (q×q row-major), when f has it analytically; `false` (the default)
    /// makes the refinement difference the gradient instead.
    fn hessian(&self, _w: &[f64], _hess: &mut [f64]) -> bool {
        false
    }
}

/// Settings of the simplex search.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimplexSettings {
    /// Grid resolution N (points k/N); `None` chooses by q as documented above.
    pub grid: Option<usize>,
    /// Maximum number of local refinements (from the best discrete local minima).
    pub max_starts: usize,
    /// Stop when the reduced gradient's norm is below `tol` × max(|f|, f_scale).
    pub tol: f64,
    /// Iteration cap per refinement.
    pub max_iter: usize,
}

impl SimplexSettings {
    /// Checks every setting is in range — a grid of ≥ 1 steps, ≥ 1 refinement, tol finite
    /// and ≥ 0: [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        if self.grid == Some(0) {
            return Err(Error::setting("grid", 0, "≥ 1 (or automatic)"));
        }
        if self.max_starts == 0 {
            return Err(Error::setting("max_starts", 0, "≥ 1"));
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return Err(Error::setting(
                "simplex.tol",
                self.tol,
                "a finite number ≥ 0",
            ));
        }
        Ok(())
    }
}

impl Default for SimplexSettings {
    fn default() -> Self {
        SimplexSettings {
            grid: None,
            max_starts: 4,
            tol: 1e-10,
            max_iter: 100,
        }
    }
}

/// The result of a simplex search, with how it was obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SimplexMinimum {
    /// The minimiser ω*.
    pub weights: Vec<f64>,
    /// f(ω*).
    pub value: f64,
    /// Grid resolution used.
    pub grid: usize,
    /// Number of grid points.
    pub grid_points: usize,
    /// Number of local refinements run.
    pub starts: usize,
    /// Total function (and gradient) evaluations.
    pub evaluations: usize,
    /// Newton iterations of the winning refinement.
    pub iterations: usize,
    /// Largest KKT violation at ω*: max over the support of |∇f_k − λ| and over zeros of
    /// max(0, λ − ∇f_k), relative to max(|f|, 1e-300) — 0 at an exact KKT point.
    pub kkt_residual: f64,
    /// True when the winning refinement met the tolerance (not the iteration cap).
    pub converged: bool,
}

/// Default grid resolution for dimension q.
pub fn default_grid(q: usize) -> usize {
    match q {
        0 | 1 => 1,
        2 => 40,
        3 => 20,
        4 => 12,
        _ => {
            let mut n = 1;
            while grid_size(q, n + 1) <= 2000 {
                n += 1;
            }
            n
        }
    }
}

/// Number of points of the simplex grid of resolution n in dimension q: C(n+q−1, q−1).
pub fn grid_size(q: usize, n: usize) -> usize {
    let mut c: u128 = 1;
    for i in 0..(q as u128 - 1) {
        c = c * (n as u128 + q as u128 - 1 - i) / (i + 1);
    }
    c.min(usize::MAX as u128) as usize
}

/// Every point of the simplex grid of resolution n, as integer compositions of n.
pub fn grid_points(q: usize, n: usize) -> Vec<Vec<u32>> {
    let mut out = Vec::with_capacity(grid_size(q, n));
    let mut cur = vec![0u32; q];
    fn rec(k: usize, left: u32, cur: &mut Vec<u32>, out: &mut Vec<Vec<u32>>) {
        if k + 1 == cur.len() {
            cur[k] = left;
            out.push(cur.clone());
            return;
        }
        for a in (0..=left).rev() {
            cur[k] = a;
            rec(k + 1, left - a, cur, out);
        }
    }
    if q > 0 {
        rec(0, n as u32, &mut cur, &mut out);
    }
    out
}

/// Minimises `f` on the simplex: grid, discrete local minima, projected Newton refinement.
pub fn minimize<F: SimplexObjective + ?Sized>(
    f: &F,
    settings: &SimplexSettings,
    extra_starts: &[Vec<f64>],
) -> SimplexMinimum {
    let q = f.dim();
    if q == 1 {
        let mut g = [0.0];
        let v = f.value_grad(&[1.0], &mut g);
        return SimplexMinimum {
            weights: vec![1.0],
            value: v,
            grid: 1,
            grid_points: 1,
            starts: 0,
            evaluations: 1,
            iterations: 0,
            kkt_residual: 0.0,
            converged: true,
        };
    }
    let n = settings.grid.unwrap_or_else(|| default_grid(q)).max(1);
    let pts = grid_points(q, n);
    let inv = 1.0 / n as f64;
    let mut w = vec![0.0; q];
    let values: Vec<f64> = pts
        .iter()
        .map(|p| {
            for (x, &k) in w.iter_mut().zip(p) {
                *x = k as f64 * inv;
            }
            f.value(&w)
        })
        .collect();
    let mut evaluations = pts.len();
    // Index of each composition, to find neighbours.
    let index = |p: &[u32]| -> usize {
        // Rank of the composition in the generation order (lexicographic, first coordinate
        // descending): computed by counting, O(q·n).
        let mut r = 0usize;
        let mut left = n as u32;
        for k in 0..q - 1 {
            for a in (p[k] + 1..=left).rev() {
                r += grid_size(q - k - 1, (left - a) as usize);
            }
            left -= p[k];
        }
        r
    };
    let mut local_minima: Vec<usize> = Vec::new();
    let mut nb = vec![0u32; q];
    'points: for (i, p) in pts.iter().enumerate() {
        if !values[i].is_finite() {
            continue;
        }
        for a in 0..q {
            if p[a] == 0 {
                continue;
            }
            for b in 0..q {
                if a == b {
                    continue;
                }
                nb.copy_from_slice(p);
                nb[a] -= 1;
                nb[b] += 1;
                let j = index(&nb);
                // Strictly better neighbour, or an equal one earlier in order (plateaus count
                // once).
                if values[j] < values[i] || (values[j] == values[i] && j < i) {
                    continue 'points;
                }
            }
        }
        local_minima.push(i);
    }
    local_minima.sort_by(|&a, &b| values[a].total_cmp(&values[b]).then(a.cmp(&b)));
    let mut starts: Vec<Vec<f64>> = local_minima
        .iter()
        .take(settings.max_starts.max(1))
        .map(|&i| pts[i].iter().map(|&k| k as f64 * inv).collect())
        .collect();
    if starts.is_empty() {
        // Every grid value infinite: start from the barycentre.
        starts.push(vec![1.0 / q as f64; q]);
    }
    for s in extra_starts {
        if s.len() == q && s.iter().all(|x| x.is_finite() && *x >= 0.0) {
            let sum: f64 = s.iter().sum();
            if sum > 0.0 {
                starts.push(s.iter().map(|x| x / sum).collect());
            }
        }
    }
    let mut best: Option<(Vec<f64>, f64, usize, bool)> = None;
    for s in &starts {
        let r = refine(f, s, settings);
        evaluations += r.evaluations;
        let better = match &best {
            None => true,
            Some((_, v, _, _)) => r.value < *v,
        };
        if better {
            best = Some((r.weights, r.value, r.iterations, r.converged));
        }
    }
    let (weights, value, iterations, converged) = best.expect("at least one start");
    let kkt_residual = kkt_residual(f, &weights);
    evaluations += 1;
    SimplexMinimum {
        weights,
        value,
        grid: n,
        grid_points: pts.len(),
        starts: starts.len(),
        evaluations,
        iterations,
        kkt_residual,
        converged,
    }
}

/// The local refinement of [`minimize`] alone (no grid): active-set projected Newton from
/// `start` (normalised onto the simplex), accepting only decreasing steps. For callers that
/// already hold a good start, e.g. an EM M-step warm-started at the previous iterate.
pub fn refine_from<F: SimplexObjective + ?Sized>(
    f: &F,
    start: &[f64],
    settings: &SimplexSettings,
) -> SimplexMinimum {
    let q = f.dim();
    let sum: f64 = start.iter().sum();
    let w0: Vec<f64> = if start.len() == q && sum > 0.0 && start.iter().all(|x| *x >= 0.0) {
        start.iter().map(|x| x / sum).collect()
    } else {
        vec![1.0 / q as f64; q]
    };
    let r = refine(f, &w0, settings);
    let kkt_residual = kkt_residual(f, &r.weights);
    SimplexMinimum {
        weights: r.weights,
        value: r.value,
        grid: 0,
        grid_points: 0,
        starts: 1,
        evaluations: r.evaluations + 1,
        iterations: r.iterations,
        kkt_residual,
        converged: r.converged,
    }
}

/// KKT violation at ω on the simplex, relative to max(|f|, 1e-300).
pub fn kkt_residual<F: SimplexObjective + ?Sized>(f: &F, w: &[f64]) -> f64 {
    let q = f.dim();
    let mut g = vec![0.0; q];
    let v = f.value_grad(w, &mut g);
    let support: Vec<usize> = (0..q).filter(|&k| w[k] > 0.0).collect();
    if support.is_empty() {
        return f64::INFINITY;
    }
    let lambda = support.iter().map(|&k| g[k]).sum::<f64>() / support.len() as f64;
    let mut r: f64 = 0.0;
    for k in 0..q {
        if w[k] > 0.0 {
            r = r.max((g[k] - lambda).abs());
        } else {
            r = r.max(lambda - g[k]);
        }
    }
    r / v.abs().max(1e-300)
}

/// ‖∇f − λ1‖ over the free coordinates (λ their mean gradient).
fn reduced_norm(g: &[f64], free: &[bool]) -> f64 {
    let idx: Vec<usize> = (0..g.len()).filter(|&k| free[k]).collect();
    if idx.is_empty() {
        return 0.0;
    }
    let lambda = idx.iter().map(|&k| g[k]).sum::<f64>() / idx.len() as f64;
    idx.iter()
        .map(|&k| (g[k] - lambda).powi(2))
        .sum::<f64>()
        .sqrt()
}

struct Refined {
    weights: Vec<f64>,
    value: f64,
    evaluations: usize,
    iterations: usize,
    converged: bool,
}

/// Active-set projected Newton from `w0` (see the module docs).
fn refine<F: SimplexObjective + ?Sized>(f: &F, w0: &[f64], settings: &SimplexSettings) -> Refined {
    let q = f.dim();
    let mut w = w0.to_vec();
    let mut g = vec![0.0; q];
    let mut gp = vec![0.0; q];
    let mut gm = vec![0.0; q];
    let mut full_hess = vec![0.0; q * q];
    let mut evaluations = 0;
    let mut fv = f.value_grad(&w, &mut g);
    evaluations += 1;
    let mut free: Vec<bool> = w.iter().map(|&x| x > 0.0).collect();
    let mut converged = false;
    let mut stalled = false;
    let mut iterations = 0;
    if !fv.is_finite() {
        return Refined {
            weights: w,
            value: fv,
            evaluations,
            iterations,
            converged,
        };
    }
    while iterations < settings.max_iter {
        iterations += 1;
        let idx: Vec<usize> = (0..q).filter(|&k| free[k]).collect();
        let lambda = idx.iter().map(|&k| g[k]).sum::<f64>() / idx.len() as f64;
        let rnorm = idx
            .iter()
            .map(|&k| (g[k] - lambda).powi(2))
            .sum::<f64>()
            .sqrt();
        let scale = fv.abs().max(1e-300);
        let mut released = false;
        if idx.len() == 1 || rnorm <= settings.tol * scale || stalled {
            stalled = false;
            // Stationary on this face: release the most violated zero coordinate, if any.
            let release = (0..q)
                .filter(|&k| !free[k])
                .map(|k| (k, g[k] - lambda))
                .filter(|&(_, r)| r < -settings.tol * scale)
                .min_by(|a, b| a.1.total_cmp(&b.1));
            match release {
                Some((k, _)) => {
                    free[k] = true;
                    released = true;
                    // Take a steepest-descent step into the released coordinate below.
                }
                None => {
                    converged = true;
                    break;
                }
            }
        }
        let idx: Vec<usize> = (0..q).filter(|&k| free[k]).collect();
        let m = idx.len();
        let last = idx[m - 1];
        // Reduced coordinates: directions b_i = e_{idx[i]} − e_last, i < m−1.
        let r = m - 1;
        let gr: Vec<f64> = (0..r).map(|i| g[idx[i]] - g[last]).collect();
        let mut dir = vec![0.0; q];
        let mut newton_ok = false;
        // Right after a release the Newton step may point out of the released coordinate (a
        // zero-length step that re-blocks it); steepest descent moves into it.
        if r > 0 && !released {
            let h = 1e-6;
            let mut hess = vec![0.0; r * r];
            if f.hessian(&w, &mut full_hess) {
                // b_iᵀ∇²f b_j, b_i = e_{idx[i]} − e_last.
                let at = |a: usize, b: usize| full_hess[a * q + b];
                for i in 0..r {
                    for j in 0..r {
                        let (a, b) = (idx[i], idx[j]);
                        hess[i * r + j] = at(a, b) - at(a, last) - at(last, b) + at(last, last);
                    }
                }
            } else {
                let mut wp = w.clone();
                let mut wm = w.clone();
                for j in 0..r {
                    wp.copy_from_slice(&w);
                    wm.copy_from_slice(&w);
                    wp[idx[j]] += h;
                    wp[last] -= h;
                    wm[idx[j]] -= h;
                    wm[last] += h;
                    f.value_grad(&wp, &mut gp);
                    f.value_grad(&wm, &mut gm);
                    evaluations += 2;
                    for i in 0..r {
                        let dp = gp[idx[i]] - gp[last];
                        let dm = gm[idx[i]] - gm[last];
                        hess[i * r + j] = (dp - dm) / (2.0 * h);
                    }
                }
            }
            // Symmetrise.
            for i in 0..r {
                for j in 0..i {
                    let s = 0.5 * (hess[i * r + j] + hess[j * r + i]);
                    hess[i * r + j] = s;
                    hess[j * r + i] = s;
                }
            }
            let mut l = hess.clone();
            if crate::base::linalg::cholesky(&mut l, r).is_ok() {
                let mut p: Vec<f64> = gr.iter().map(|x| -x).collect();
                crate::base::linalg::cholesky_solve(&l, r, &mut p);
                if p.iter().all(|x| x.is_finite()) {
                    for i in 0..r {
                        dir[idx[i]] = p[i];
                        dir[last] -= p[i];
                    }
                    newton_ok = true;
                }
            }
        }
        if !newton_ok {
            // Steepest descent in the face: −(∇f_k − λ) for k in F.
            let lam = idx.iter().map(|&k| g[k]).sum::<f64>() / m as f64;
            for &k in &idx {
                dir[k] = -(g[k] - lam);
            }
            // Scale so the step is at most the distance to the nearest vertex.
            let norm = dir.iter().map(|x| x.abs()).fold(0.0, f64::max);
            if norm > 0.0 {
                dir.iter_mut().for_each(|x| *x /= norm);
            }
        }
        let slope: f64 = dir.iter().zip(&g).map(|(d, gg)| d * gg).sum();
        if !(slope < 0.0) {
            if newton_ok {
                // Newton direction not a descent direction: retry with steepest descent next
                // iteration by a tiny perturbation-free fallback.
                let lam = idx.iter().map(|&k| g[k]).sum::<f64>() / m as f64;
                dir.iter_mut().for_each(|x| *x = 0.0);
                for &k in &idx {
                    dir[k] = -(g[k] - lam);
                }
            }
            let slope2: f64 = dir.iter().zip(&g).map(|(d, gg)| d * gg).sum();
            if !(slope2 < 0.0) {
                converged = rnorm <= settings.tol.sqrt() * scale;
                break;
            }
        }
        let slope: f64 = dir.iter().zip(&g).map(|(d, gg)| d * gg).sum();
        // Largest feasible step.
        let mut t_max = f64::INFINITY;
        let mut blocking = None;
        for k in 0..q {
            if dir[k] < 0.0 {
                let t = w[k] / -dir[k];
                if t < t_max {
                    t_max = t;
                    blocking = Some(k);
                }
            }
        }
        let mut t = t_max.min(1.0);
        let mut accepted = false;
        let mut wn = w.clone();
        for _ in 0..60 {
            for k in 0..q {
                wn[k] = (w[k] + t * dir[k]).max(0.0);
            }
            let hit = t == t_max;
            if let (true, Some(k)) = (hit, blocking) {
                wn[k] = 0.0;
            }
            let s: f64 = wn.iter().sum();
            wn.iter_mut().for_each(|x| *x /= s);
            let fnew = f.value_grad(&wn, &mut gp);
            evaluations += 1;
            let armijo = fnew.is_finite() && fnew <= fv + 1e-4 * t * slope;
            // At the limit of f's precision the Armijo test cannot see progress; a step that
            // keeps f within rounding and halves the reduced gradient is still progress.
            let flat = fnew.is_finite()
                && fnew <= fv + 8.0 * f64::EPSILON * fv.abs()
                && reduced_norm(&gp, &free) < 0.5 * rnorm;
            if armijo || flat {
                accepted = true;
                let strict = fnew < fv || flat;
                fv = fnew;
                w.copy_from_slice(&wn);
                g.copy_from_slice(&gp);
                if let (true, Some(k)) = (hit, blocking) {
                    free[k] = false;
                }
                if !strict && !hit {
                    // No progress possible at working precision.
                    converged = true;
                }
                break;
            }
            t *= 0.5;
        }
        if !accepted || converged {
            // Line search failed: we are at a minimum of this face to working precision. A zero
            // coordinate that still violates its KKT condition is released (next iteration);
            // otherwise we are done.
            let idx: Vec<usize> = (0..q).filter(|&k| free[k]).collect();
            let lambda = idx.iter().map(|&k| g[k]).sum::<f64>() / idx.len() as f64;
            let violated = (0..q)
                .any(|k| !free[k] && g[k] - lambda < -settings.tol.sqrt() * fv.abs().max(1e-300));
            if violated {
                converged = false;
                stalled = true;
                continue;
            }
            converged = true;
            break;
        }
    }
    Refined {
        weights: w,
        value: fv,
        evaluations,
        iterations,
        converged,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simplex_settings_out_of_range_are_setting_errors() {
        assert!(SimplexSettings::default().validate().is_ok());
        let cases = [
            (
                SimplexSettings {
                    grid: Some(0),
                    ..SimplexSettings::default()
                },
                "grid",
            ),
            (
                SimplexSettings {
                    max_starts: 0,
                    ..SimplexSettings::default()
                },
                "max_starts",
            ),
            (
                SimplexSettings {
                    tol: -1.0,
                    ..SimplexSettings::default()
                },
                "simplex.tol",
            ),
        ];
        for (s, want) in cases {
            match s.validate().unwrap_err() {
                Error::Setting { name, .. } => assert_eq!(name, want),
                other => panic!("expected Error::Setting, got {other:?}"),
            }
        }
    }

    /// f(ω) = ‖ω − c‖² restricted to the simplex (convex; the projection of c).
    struct Dist(Vec<f64>);
    impl SimplexObjective for Dist {
        fn dim(&self) -> usize {
            self.0.len()
        }
        fn value(&self, w: &[f64]) -> f64 {
            w.iter().zip(&self.0).map(|(a, b)| (a - b).powi(2)).sum()
        }
        fn value_grad(&self, w: &[f64], g: &mut [f64]) -> f64 {
            for k in 0..w.len() {
                g[k] = 2.0 * (w[k] - self.0[k]);
            }
            self.value(w)
        }
    }

    #[test]
    fn grid_has_the_binomial_number_of_points() {
        assert_eq!(grid_points(3, 20).len(), 231);
        assert_eq!(grid_size(3, 20), 231);
        assert_eq!(grid_size(4, 12), 455);
        assert!(grid_points(3, 4).iter().all(|p| p.iter().sum::<u32>() == 4));
    }

    #[test]
    fn projects_onto_the_simplex_interior_and_faces() {
        // Interior: projection of (0.5, 0.3, 0.4) is (0.5, 0.3, 0.4) − 0.0667.
        let f = Dist(vec![0.5, 0.3, 0.4]);
        let m = minimize(&f, &SimplexSettings::default(), &[]);
        let e = 0.2 / 3.0;
        for (w, t) in m.weights.iter().zip([0.5 - e, 0.3 - e, 0.4 - e]) {
            assert!((w - t).abs() < 1e-9, "{:?}", m.weights);
        }
        // Face: projection of (1, 0.9, −1) is (0.55, 0.45, 0).
        let f = Dist(vec![1.0, 0.9, -1.0]);
        let m = minimize(&f, &SimplexSettings::default(), &[]);
        for (w, t) in m.weights.iter().zip([0.55, 0.45, 0.0]) {
            assert!((w - t).abs() < 1e-9, "{:?}", m.weights);
        }
        assert!(m.kkt_residual < 1e-6, "{}", m.kkt_residual);
    }
}
