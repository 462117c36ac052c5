//! Whether the data identify ω, measured per fit (not only from the design's dimensions):
//!
//! 1. **Silent features.** A reward feature whose Jacobian column is 0 in every episode (it
//!    never fires in the window, or no policy parameter moves it) adds nothing to Ĵ̄ω for any
//!    weight: its weight is not identified. [`super::solve`] solves without it and gives it
//!    weight 0; when fewer than two features fire, ω is a vertex by construction and nothing
//!    is learned.
//! 2. **No significant mean gradient.** If the expected policy gradient of every feature is
//!    indistinguishable from 0 (the policy's parameters do not move any return), every ω makes
//!    the gradient vanish. Hotelling's test of H₀: vec(E Ĵ) = 0 with the fit's covariance
//!    estimate, T² = n x̄ᵀ Σ̂⁻¹ x̄ (x̄ = vec Ĵ̄), referred to χ²_p (p = the coordinates with
//!    Σ̂_jj > 0; asymptotic, as Σ̂ is a shrinkage estimate). H₀ not rejected at
//!    [`GRADIENT_TEST_LEVEL`] → not identified.
//!    The same test on one feature's column alone: when ω* puts ≥ [`VERTEX_SHARE`] on a
//!    feature whose own mean gradient is not significant, ω* is that feature's vertex because
//!    the vertex makes the gradient vanish whatever the operator wants, not because the
//!    operator weighs it: not identified.
//! 3. **Too few episodes.** n ≤ d + 1: the per-parameter covariance rests on fewer episodes
//!    than parameters and is mostly its shrinkage target.
//! 4. **The design** ([`super::Identifiability`]): d < q − 1 parameters leave a set of ω.
//!
//! Σ̂⁻¹ is applied from the structure Σ̂ = Λ + w YᵀY (Λ = cI + diag D): by Woodbury when there
//! are fewer episodes than coordinates, T²/n = x̄ᵀΛ⁻¹x̄ − bᵀ(I/w + YΛ⁻¹Yᵀ)⁻¹b with b = YΛ⁻¹x̄
//! (an n×n solve), and by a p×p Cholesky of Σ̂ itself otherwise, so the cost is
//! O(min(n, p)²·max(n, p)).

use serde::{Deserialize, Serialize};

use super::covariance::{Centred, Covariance};
use crate::base::linalg::{cholesky, cholesky_solve, dot};

/// The level of the mean-gradient test: a p-value above it leaves ω not identified.
pub const GRADIENT_TEST_LEVEL: f64 = 0.05;

/// The weight on one feature from which ω* counts as that feature's vertex.
pub const VERTEX_SHARE: f64 = 0.95;

/// Hotelling's test that the mean Jacobian is 0.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct GradientTest {
    /// T² = n x̄ᵀ Σ̂⁻¹ x̄.
    pub statistic: f64,
    /// Degrees of freedom p (coordinates with positive variance).
    pub dof: usize,
    /// P(χ²_p ≥ T²).
    pub p_value: f64,
}

/// Hotelling's T² of H₀: E vec(Ĵ) = 0 under Σ̂ (module docs); `None` when Σ̂ has no positive
/// diagonal part to invert (the sample covariance).
pub fn gradient_test(
    cov: &Covariance,
    centred: &Centred,
    n: usize,
    d: usize,
    q: usize,
) -> Option<GradientTest> {
    gradient_test_of(cov, centred, n, d, q, None)
}

/// [`gradient_test`] of one feature's column alone, H₀: E Ĵ[:, v] = 0 (d coordinates): when
/// it is not rejected, the vertex e_v makes the gradient vanish whatever the operator wants.
pub fn feature_gradient_test(
    cov: &Covariance,
    centred: &Centred,
    n: usize,
    d: usize,
    q: usize,
    v: usize,
) -> Option<GradientTest> {
    gradient_test_of(cov, centred, n, d, q, Some(v))
}

fn gradient_test_of(
    cov: &Covariance,
    centred: &Centred,
    n: usize,
    d: usize,
    q: usize,
    feature: Option<usize>,
) -> Option<GradientTest> {
    let p = d * q;
    // Λ in storage order [u][v] (the covariance keeps D in vec order v·d + u).
    let mut lambda = vec![cov.c; p];
    if !cov.diag.is_empty() {
        for u in 0..d {
            for v in 0..q {
                lambda[u * q + v] += cov.diag[v * d + u];
            }
        }
    }
    let keep: Vec<usize> = (0..p)
        .filter(|&j| lambda[j] > 0.0 && feature.is_none_or(|v| j % q == v))
        .collect();
    if keep.is_empty() {
        return None;
    }
    let x = &centred.mean;
    let y = &centred.centred;
    let scaled = |v: &[f64]| -> Vec<f64> { keep.iter().map(|&j| v[j] / lambda[j]).collect() };
    let xs = scaled(x);
    let xk: Vec<f64> = keep.iter().map(|&j| x[j]).collect();
    let k = keep.len();
    let mut t = dot(&xk, &xs);
    if cov.w > 0.0 && n > k {
        // More episodes than coordinates: Σ̂ restricted to the kept coordinates (k×k) directly.
        let mut a = vec![0.0; k * k];
        for i in 0..n {
            let row = &y[i * p..(i + 1) * p];
            for (r, &jr) in keep.iter().enumerate() {
                let yr = cov.w * row[jr];
                for (c, &jc) in keep.iter().enumerate().take(r + 1) {
                    a[r * k + c] += yr * row[jc];
                }
            }
        }
        for r in 0..k {
            a[r * k + r] += lambda[keep[r]];
            for c in 0..r {
                a[c * k + r] = a[r * k + c];
            }
        }
        cholesky(&mut a, k).ok()?;
        let mut h = xk.clone();
        cholesky_solve(&a, k, &mut h);
        t = dot(&xk, &h);
    } else if cov.w > 0.0 {
        let rows: Vec<Vec<f64>> = (0..n)
            .map(|i| keep.iter().map(|&j| y[i * p + j]).collect())
            .collect();
        let b: Vec<f64> = rows.iter().map(|r| dot(r, &xs)).collect();
        let mut m = vec![0.0; n * n];
        for i in 0..n {
            let ri = scaled(&y[i * p..(i + 1) * p]);
            for k in 0..=i {
                let v = dot(&ri, &rows[k]) + if i == k { 1.0 / cov.w } else { 0.0 };
                m[i * n + k] = v;
                m[k * n + i] = v;
            }
        }
        cholesky(&mut m, n).ok()?;
        let mut h = b.clone();
        cholesky_solve(&m, n, &mut h);
        t -= dot(&b, &h);
    }
    let statistic = (n as f64 * t).max(0.0);
    Some(GradientTest {
        statistic,
        dof: keep.len(),
        p_value: chi2_sf(statistic, keep.len()),
    })
}

/// P(χ²_k ≥ x) = Q(k/2, x/2), the regularised upper incomplete gamma function (series below
/// a + 1, Lentz's continued fraction above; Numerical Recipes §6.2), to ~1e-14.
pub fn chi2_sf(x: f64, k: usize) -> f64 {
    if !(x > 0.0) {
        return 1.0;
    }
    let a = k as f64 / 2.0;
    let x = x / 2.0;
    let ln_front = a * x.ln() - x - ln_gamma(a);
    if x < a + 1.0 {
        // P(a, x) by its series; Q = 1 − P.
        let (mut sum, mut term, mut ap) = (1.0 / a, 1.0 / a, a);
        for _ in 0..1000 {
            ap += 1.0;
            term *= x / ap;
            sum += term;
            if term.abs() < sum.abs() * 1e-16 {
                break;
            }
        }
        (1.0 - sum * ln_front.exp()).clamp(0.0, 1.0)
    } else {
        let tiny = 1e-300;
        let mut b = x + 1.0 - a;
        let mut c = 1.0 / tiny;
        let mut dd = 1.0 / b;
        let mut h = dd;
        for i in 1..1000 {
            let an = -(i as f64) * (i as f64 - a);
            b += 2.0;
            dd = an * dd + b;
            if dd.abs() < tiny {
                dd = tiny;
            }
            c = b + an / c;
            if c.abs() < tiny {
                c = tiny;
            }
            dd = 1.0 / dd;
            let del = dd * c;
            h *= del;
            if (del - 1.0).abs() < 1e-16 {
                break;
            }
        }
        (ln_front.exp() * h).clamp(0.0, 1.0)
    }
}

/// ln Γ(a), a > 0 (Lanczos, g = 7, n = 9; relative error < 1e-15).
fn ln_gamma(a: f64) -> f64 {
    const C: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if a < 0.5 {
        let pi = std::f64::consts::PI;
        return (pi / (pi * a).sin()).ln() - ln_gamma(1.0 - a);
    }
    let a = a - 1.0;
    let mut s = C[0];
    for (i, c) in C.iter().enumerate().skip(1) {
        s += c / (a + i as f64);
    }
    let t = a + 7.5;
    0.5 * (2.0 * std::f64::consts::PI).ln() + (a + 0.5) * t.ln() - t + s.ln()
}

/// The features whose Jacobian column is 0 in every episode.
pub fn silent_features(jac: &crate::gradient::Jacobians) -> Vec<usize> {
    let (n, d, q) = (jac.n_episodes(), jac.n_params(), jac.n_features());
    (0..q)
        .filter(|&v| (0..n).all(|i| (0..d).all(|u| jac.episode(i)[u * q + v] == 0.0)))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_survival_matches_known_values() {
        // Quantiles of χ²: P(χ²_1 ≥ 3.841459) = 0.05, P(χ²_10 ≥ 18.307038) = 0.05,
        // P(χ²_2 ≥ x) = e^{−x/2}, P(χ²_30 ≥ 50.892181) = 0.01.
        for (x, k, p) in [
            (3.841_458_820_694_124, 1, 0.05),
            (18.307_038_053_275_146, 10, 0.05),
            (50.892_181_311_517_8, 30, 0.01),
            (1.0, 2, (-0.5f64).exp()),
            (40.0, 2, (-20.0f64).exp()),
        ] {
            let got = chi2_sf(x, k);
            assert!(
                (got - p).abs() < 1e-9 * p.max(1e-3),
                "χ²_{k}({x}): {got} vs {p}"
            );
        }
        assert_eq!(chi2_sf(0.0, 3), 1.0);
    }

    #[test]
    fn hotelling_t2_equals_the_dense_formula_with_fewer_and_more_episodes_than_coordinates() {
        use crate::girl::covariance::{centre, estimate, CovarianceKind};
        for (n, d, q, seed) in [(5usize, 4usize, 3usize, 1u64), (30, 2, 3, 2)] {
            let mut r = crate::base::rng::seeded(seed);
            let data: Vec<f64> = (0..n * d * q)
                .map(|i| 0.4 + (i % q) as f64 * 0.2 + crate::base::rng::standard_normal(&mut r))
                .collect();
            let jac = crate::gradient::Jacobians::new("t", n, d, q, data).unwrap();
            let cen = centre(&jac);
            for kind in [CovarianceKind::LedoitWolfDiag, CovarianceKind::LedoitWolf] {
                let cov = estimate(&jac, &cen, kind, "t").unwrap();
                let p = d * q;
                // Σ̂ in storage order [u][v], formed.
                let mut a = vec![0.0; p * p];
                for i in 0..n {
                    let y = &cen.centred[i * p..(i + 1) * p];
                    for r in 0..p {
                        for c in 0..p {
                            a[r * p + c] += cov.w * y[r] * y[c];
                        }
                    }
                }
                for u in 0..d {
                    for v in 0..q {
                        let j = u * q + v;
                        a[j * p + j] += cov.c + cov.diag.get(v * d + u).copied().unwrap_or(0.0);
                    }
                }
                cholesky(&mut a, p).unwrap();
                let mut h = cen.mean.clone();
                cholesky_solve(&a, p, &mut h);
                let dense = n as f64 * dot(&cen.mean, &h);
                let t = gradient_test(&cov, &cen, n, d, q).unwrap();
                assert!(
                    (t.statistic - dense).abs() < 1e-8 * dense.max(1.0),
                    "n={n} {kind:?}: {} vs {dense}",
                    t.statistic
                );
                assert_eq!(t.dof, p);
            }
        }
    }

    #[test]
    fn ln_gamma_matches_factorials() {
        let mut f = 1.0f64;
        for k in 1..20 {
            assert!((ln_gamma(k as f64) - f.ln()).abs() < 1e-12, "Γ({k})");
            f *= k as f64;
        }
        assert!((ln_gamma(0.5) - std::f64::consts::PI.sqrt().ln()).abs() < 1e-13);
    }
}
