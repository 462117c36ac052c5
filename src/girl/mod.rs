//! The Σ-GIRL solver (and GIRL): the reward weights ω on the simplex that make the expected
//! policy gradient vanish, weighted by the Jacobian's estimated covariance.
//!
//! Given per-episode Jacobians Ĵ_i (d×q), i = 1..n, with mean Ĵ̄ and covariance estimate Σ̂ of
//! vec(Ĵ_i) (see [`covariance`]), Σ = Σ̂/n:
//!
//! ```text
//! Σ-GIRL:  min_{ω∈Δ} f(ω) = (Ĵ̄ω)ᵀ [(ω⊗I_d)ᵀ Σ (ω⊗I_d)]⁻¹ (Ĵ̄ω)
//!          log p(D|ω) = −½ f(ω) − ½ log det(2πΣ)                    (paper eq. 11)
//! GIRL:    min_{ω∈Δ} ‖Ĵ̄ω‖²                                           (convex QP, clarabel)
//! ```
//!
//! f is minimised globally for q ≤ 4 by [`simplex::minimize`] (grid, discrete local minima,
//! projected Newton), started also from the GIRL QP solution.

pub mod covariance;
pub mod identify;
pub mod objective;
pub mod qp;
pub mod simplex;

use serde::{Deserialize, Serialize};

pub use covariance::{Covariance, CovarianceKind};
pub use identify::GradientTest;

pub use objective::SigmaGirlObjective;
pub use simplex::{SimplexMinimum, SimplexObjective, SimplexSettings};

use crate::error::{Error, Result};
use crate::gradient::Jacobians;

/// Which IRL criterion to minimise.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Method {
    /// Σ-GIRL: the gradient's Mahalanobis norm under the Jacobian's covariance.
    #[default]
    SigmaGirl,
    /// GIRL: the gradient's Euclidean norm (a convex QP).
    Girl,
}

crate::base::choice::choice!(Method, "method", [
    SigmaGirl => "sigma-girl": "Σ-GIRL: the gradient's Mahalanobis norm under the Jacobian's covariance",
    Girl => "girl": "GIRL: the gradient's Euclidean norm (a convex QP)",
]);

impl Method {
    /// The name used on the command line and in reports.
    pub fn name(self) -> &'static str {
        crate::base::choice::Choice::name(self)
    }
}

/// Solver settings; `Settings::default()` is Σ-GIRL with Ledoit–Wolf shrinkage.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct Settings {
    pub method: Method,
    pub covariance: CovarianceKind,
    pub simplex: SimplexSettings,
}

impl Settings {
    /// Sets the method.
    pub fn method(mut self, m: Method) -> Self {
        self.method = m;
        self
    }

    /// Sets the covariance estimate.
    pub fn covariance(mut self, c: CovarianceKind) -> Self {
        self.covariance = c;
        self
    }

    /// Sets the simplex search settings.
    pub fn simplex(mut self, s: SimplexSettings) -> Self {
        self.simplex = s;
        self
    }

    /// Checks every setting is in range ([`SimplexSettings::validate`]): [`Error::Setting`]
    /// names the first that is not.
    pub fn validate(&self) -> Result<()> {
        self.simplex.validate()
    }
}

/// How the solve ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Status {
    /// Converged to a KKT point (within tolerance).
    Converged,
    /// The best point found when the iteration cap was reached.
    IterationCap,
}

/// Whether the data can pin down ω at all, from the design's dimensions alone: the expected
/// policy gradient ∇θJ(ω) = Ĵ̄ω vanishes on the null space of the d×q mean Jacobian, which has
/// dimension ≥ q − d whatever the data.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Identifiability {
    /// d ≥ q: the data decide whether some ω on the simplex makes the gradient vanish.
    Identified,
    /// d = q − 1: a generic Ĵ̄ has a one-dimensional null space, so *every* policy is optimal for
    /// some ω — ω is found, but a change of intention leaves the Σ-GIRL cost near 0 and cannot be
    /// seen (a change of behaviour still can).
    ChangeInvisible,
    /// d < q − 1: a (q − d)-dimensional set of weights makes the gradient vanish: ω is not
    /// identifiable and the reported one is one of many.
    NotIdentifiable,
}

impl Identifiability {
    /// The class of a design with `d` policy parameters and `q` reward features.
    pub fn of(d: usize, q: usize) -> Self {
        if d >= q {
            Identifiability::Identified
        } else if d + 1 == q {
            Identifiability::ChangeInvisible
        } else {
            Identifiability::NotIdentifiable
        }
    }

    /// What it means, for reports (`None` when identified).
    pub fn warning(self, d: usize, q: usize) -> Option<String> {
        match self {
            Identifiability::Identified => None,
            Identifiability::ChangeInvisible => Some(format!(
                "{d} policy parameter(s) for {q} reward features: every policy is optimal for some \
                 ω, so a change of intention is invisible to the Σ-GIRL cost (use a richer policy, \
                 or look at behaviour)"
            )),
            Identifiability::NotIdentifiable => Some(format!(
                "{d} policy parameter(s) for {q} reward features: a {}-dimensional set of weights \
                 makes the gradient vanish, so ω is not identifiable from these data",
                q - d
            )),
        }
    }
}

/// What the solve saw on the way: the facts the paper uses to judge a design.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Diagnostics {
    /// Whether ω can be identified from a design of these dimensions ([`Identifiability`]).
    pub identifiability: Identifiability,
    /// Singular values of the mean Jacobian Ĵ̄ (d×q), nonincreasing.
    pub mean_jacobian_singular_values: Vec<f64>,
    /// Numerical rank of Ĵ̄ (σ > max(d,q)·ε·σ_max).
    pub mean_jacobian_rank: usize,
    /// q − rank: dimension of Ĵ̄'s null space (≥ 1 means an exact zero-gradient ω may exist).
    pub null_space_dim: usize,
    /// σ_max/σ_min of Ĵ̄.
    pub mean_jacobian_condition: f64,
    /// Condition number of (ω*⊗I)ᵀΣ̂(ω*⊗I) (Σ-GIRL only).
    pub covariance_condition_at_optimum: Option<f64>,
    /// Ledoit–Wolf shrinkage intensity used (0 for other estimates).
    pub shrinkage: f64,
    /// True when ω* lies on a face of the simplex ("extreme weights", which the paper links
    /// to poor feature design).
    pub extreme_weights: bool,
    /// Features whose weight is exactly 0 at ω*.
    pub zero_weights: Vec<usize>,
    /// KKT violation at ω*, relative to f(ω*).
    pub kkt_residual: f64,
    /// The GIRL QP solution (also a start of the Σ-GIRL search).
    pub girl_weights: Vec<f64>,
    /// Simplex search facts.
    pub grid: usize,
    pub grid_points: usize,
    pub starts: usize,
    pub evaluations: usize,
    /// Which evaluation path the objective used.
    pub path: String,
    /// Features whose Jacobian column is 0 in every episode: solved without, weight 0, not
    /// identified ([`identify`]).
    #[serde(default)]
    pub silent_features: Vec<usize>,
    /// Hotelling's test that the mean Jacobian is 0 (`None` for GIRL, or when Σ̂ has no
    /// invertible part).
    #[serde(default)]
    pub gradient_test: Option<GradientTest>,
    /// Why the data do not identify ω (empty: identified): silent features leaving fewer than
    /// two, no significant mean gradient, too few episodes, or the design ([`identify`]).
    #[serde(default)]
    pub not_identified: Vec<String>,
    /// How the start point was obtained when the GIRL QP failed (retried on the normalised
    /// Gram matrix, or the simplex's centre), `None` when it did not.
    #[serde(default)]
    pub start_note: Option<String>,
}

impl Diagnostics {
    /// True when the data identify ω (no reason against it).
    pub fn identified(&self) -> bool {
        self.not_identified.is_empty()
    }
}

/// A Σ-GIRL (or GIRL) solution.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Solution {
    pub method: Method,
    pub covariance: CovarianceKind,
    /// ω* on the simplex.
    pub weights: Vec<f64>,
    /// f(ω*).
    pub objective: f64,
    /// log p(D|ω*) (eq. 11); `None` when Σ̂ is singular or for GIRL.
    pub log_likelihood: Option<f64>,
    pub n_episodes: usize,
    pub n_params: usize,
    pub n_features: usize,
    pub status: Status,
    pub diagnostics: Diagnostics,
}

/// A prepared Σ-GIRL problem: the objective with its covariance, ready to evaluate or solve.
pub struct Problem {
    pub objective: SigmaGirlObjective,
    pub covariance: Covariance,
    centred: covariance::Centred,
    n: usize,
    d: usize,
    q: usize,
}

impl Problem {
    /// Prepares the objective of `jac` under the covariance estimate `kind`.
    pub fn new(jac: &Jacobians, kind: CovarianceKind, what: &str) -> Result<Self> {
        Self::from_centred(jac, covariance::centre(jac), kind, what)
    }

    /// As [`Problem::new`], given the centred Jacobians of `jac` already computed.
    fn from_centred(
        jac: &Jacobians,
        centred: covariance::Centred,
        kind: CovarianceKind,
        what: &str,
    ) -> Result<Self> {
        let (n, d, q) = (jac.n_episodes(), jac.n_params(), jac.n_features());
        let cov = covariance::estimate(jac, &centred, kind, what)?;
        let objective = SigmaGirlObjective::new(n, d, q, &centred, &cov);
        Ok(Problem {
            objective,
            covariance: cov,
            centred,
            n,
            d,
            q,
        })
    }

    /// log p(D|ω) = −½ f(ω) − ½ [p log(2π/n) + log det Σ̂], p = dq.
    pub fn log_likelihood(&self, f: f64) -> Option<f64> {
        let p = self.d * self.q;
        let ld = covariance::log_det(&self.covariance, &self.centred, self.n, self.d, self.q)?;
        Some(-0.5 * f - 0.5 * (p as f64 * (2.0 * std::f64::consts::PI / self.n as f64).ln() + ld))
    }
}

/// Solves Σ-GIRL or GIRL on per-episode Jacobians.
///
/// The search starts from the grid's discrete local minima and from the GIRL QP solution
/// (the same starts for `fit`, an expert's own ω̂ and every interval of NS-Σ-GIRL).
///
/// ```
/// use regimewatch::girl::{self, Settings};
/// use regimewatch::gradient::Jacobians;
///
/// // Six episodes, one policy parameter, two reward features: every episode's Jacobian row is
/// // close to c·(3, −7), whose null space on the simplex is ω = (0.7, 0.3).
/// let rows = [[3.0, -7.0], [3.3, -7.6], [2.7, -6.4], [3.1, -7.3], [2.9, -6.7], [3.2, -7.5]];
/// let data: Vec<f64> = rows.iter().flatten().copied().collect();
/// let jac = Jacobians::new("example", rows.len(), 1, 2, data)?;
///
/// let solution = girl::solve(&jac, &Settings::default())?; // Σ-GIRL, Ledoit–Wolf
/// assert!((solution.weights[0] - 0.7).abs() < 0.02, "{:?}", solution.weights);
/// # Ok::<(), regimewatch::Error>(())
/// ```
pub fn solve(jac: &Jacobians, settings: &Settings) -> Result<Solution> {
    let (n, d, q) = (jac.n_episodes(), jac.n_params(), jac.n_features());
    let silent = identify::silent_features(jac);
    if silent.is_empty() {
        return solve_with_problem(jac, settings).map(|(s, _)| s);
    }
    if silent.len() == q {
        return Err(Error::Degenerate(format!(
            "Jacobians: every feature's Jacobian column is 0 in all {n} episodes (no feature \
             fires, or no parameter moves any return): ω is not identified"
        )));
    }
    // Solve on the features that fire; the silent ones get weight 0 and are named.
    let keep: Vec<usize> = (0..q).filter(|v| !silent.contains(v)).collect();
    let k = keep.len();
    let mut data = Vec::with_capacity(n * d * k);
    for i in 0..n {
        let e = jac.episode(i);
        for u in 0..d {
            data.extend(keep.iter().map(|&v| e[u * q + v]));
        }
    }
    let sub = Jacobians::new("Jacobians of the features that fire", n, d, k, data)?;
    let (mut s, _) = solve_with_problem(&sub, settings)?;
    let expand = |w: &[f64]| {
        let mut full = vec![0.0; q];
        for (&v, &x) in keep.iter().zip(w) {
            full[v] = x;
        }
        full
    };
    s.weights = expand(&s.weights);
    s.diagnostics.girl_weights = expand(&s.diagnostics.girl_weights);
    s.diagnostics.zero_weights = (0..q).filter(|&v| s.weights[v] == 0.0).collect();
    s.diagnostics.extreme_weights = true;
    // The silent columns are zero columns of Ĵ̄: the rank is the sub-problem's, the null
    // space gains one dimension per silent feature.
    s.diagnostics.null_space_dim = q - s.diagnostics.mean_jacobian_rank.min(q);
    s.n_features = q;
    if k < 2 {
        s.diagnostics.not_identified.insert(
            0,
            format!(
                "only feature {} fires: ω is its vertex by construction (features {silent:?} \
                 have a zero Jacobian in every episode)",
                keep[0]
            ),
        );
    }
    s.diagnostics.silent_features = silent;
    Ok(s)
}

/// [`solve`], also returning the prepared Σ-GIRL problem (its objective and covariance) so a
/// caller that evaluates f again (an MI-Σ-GIRL expert) does not estimate the covariance twice;
/// `None` for GIRL.
pub fn solve_with_problem(
    jac: &Jacobians,
    settings: &Settings,
) -> Result<(Solution, Option<Problem>)> {
    settings.validate()?;
    let (n, d, q) = (jac.n_episodes(), jac.n_params(), jac.n_features());
    let what = "Jacobians";
    let centred = covariance::centre(jac);
    let mean = centred.mean.clone();
    let mut gram = vec![0.0; q * q];
    for k in 0..q {
        for l in 0..q {
            gram[k * q + l] = (0..d).map(|u| mean[u * q + k] * mean[u * q + l]).sum();
        }
    }
    let sv = crate::base::linalg::singular_values(&mean, d, q);
    let smax = sv.first().copied().unwrap_or(0.0);
    let tol = d.max(q) as f64 * f64::EPSILON * smax;
    let rank = sv.iter().filter(|&&s| s > tol).count();
    let cond = match sv.last() {
        Some(&lo) if lo > 0.0 => smax / lo,
        _ => f64::INFINITY,
    };
    let (girl, start_note) = match qp::solve_girl_qp(&gram, q) {
        Ok(g) => (g, None),
        Err(first) => {
            // The QP's optimum does not depend on the Gram matrix's scale; clarabel's
            // iterations do (measured: ResOpsUS 416 under standardised features). Retry on the
            // matrix divided by its largest diagonal entry, then start from the centre.
            let scale = (0..q).map(|k| gram[k * q + k]).fold(0.0, f64::max);
            let normalised: Vec<f64> = gram.iter().map(|g| g / scale).collect();
            match qp::solve_girl_qp(&normalised, q) {
                Ok(mut g) if scale > 0.0 && scale.is_finite() => {
                    g.objective *= scale;
                    (
                        g,
                        Some(format!(
                            "the GIRL QP failed ({first}); solved on the Gram matrix divided by \
                             {scale:.3e}"
                        )),
                    )
                }
                _ if settings.method == Method::SigmaGirl => {
                    let centre = vec![1.0 / q as f64; q];
                    let objective = (0..q)
                        .map(|k| {
                            (0..q)
                                .map(|l| centre[k] * gram[k * q + l] * centre[l])
                                .sum::<f64>()
                        })
                        .sum();
                    (
                        qp::QpSolution {
                            weights: centre,
                            objective,
                            status: "not solved: the centre of the simplex".to_string(),
                        },
                        Some(format!(
                            "the GIRL QP failed ({first}); the Σ-GIRL search started from the \
                             simplex's centre and its grid"
                        )),
                    )
                }
                _ => return Err(first),
            }
        }
    };
    let mut prepared = None;
    let (weights, objective, log_likelihood, status, cov_cond, shrinkage, kkt, search, path) =
        match settings.method {
            Method::Girl => {
                let kkt = girl_kkt(&gram, &girl.weights, q);
                (
                    girl.weights.clone(),
                    girl.objective,
                    None,
                    Status::Converged,
                    None,
                    0.0,
                    kkt,
                    None,
                    "GIRL QP (clarabel)".to_string(),
                )
            }
            Method::SigmaGirl => {
                let problem = Problem::from_centred(jac, centred, settings.covariance, what)?;
                let m = simplex::minimize(
                    &problem.objective,
                    &settings.simplex,
                    std::slice::from_ref(&girl.weights),
                );
                if !m.value.is_finite() {
                    return Err(Error::Degenerate(format!(
                        "{what}: the Σ-GIRL objective is undefined everywhere on the simplex \
                         under the {} covariance",
                        settings.covariance.name()
                    )));
                }
                let ll = problem.log_likelihood(m.value);
                let cc = problem.objective.condition_at(&m.weights);
                let status = if m.converged {
                    Status::Converged
                } else {
                    Status::IterationCap
                };
                let shrinkage = problem.covariance.shrinkage;
                let path = problem.objective.path_name().to_string();
                prepared = Some(problem);
                (
                    m.weights.clone(),
                    m.value,
                    ll,
                    status,
                    Some(cc),
                    shrinkage,
                    m.kkt_residual,
                    Some(m),
                    path,
                )
            }
        };
    let gradient_test = prepared
        .as_ref()
        .and_then(|p: &Problem| identify::gradient_test(&p.covariance, &p.centred, n, d, q));
    let mut not_identified = Vec::new();
    // The design alone (d < q − 1); d = q − 1 still identifies ω, it only hides changes.
    if Identifiability::of(d, q) == Identifiability::NotIdentifiable {
        not_identified.extend(Identifiability::NotIdentifiable.warning(d, q));
    }
    if let Some(t) = gradient_test
        .as_ref()
        .filter(|t| t.p_value > identify::GRADIENT_TEST_LEVEL)
    {
        not_identified.push(format!(
            "no significant mean policy gradient (Hotelling T² = {:.1} on {} coordinates, p = \
             {:.2} > {}): every ω makes it vanish",
            t.statistic,
            t.dof,
            t.p_value,
            identify::GRADIENT_TEST_LEVEL
        ));
    }
    if let (Some(problem), Some(v)) = (
        prepared.as_ref(),
        (0..q).find(|&v| weights[v] >= identify::VERTEX_SHARE),
    ) {
        if let Some(t) =
            identify::feature_gradient_test(&problem.covariance, &problem.centred, n, d, q, v)
                .filter(|t| t.p_value > identify::GRADIENT_TEST_LEVEL)
        {
            not_identified.push(format!(
                "ω* is the vertex of feature {v} ({:.3}), whose own mean policy gradient is not \
                 significant (T² = {:.1} on {} coordinates, p = {:.2}): that vertex makes the \
                 gradient vanish whatever the operator wants",
                weights[v], t.statistic, t.dof, t.p_value
            ));
        }
    }
    if n <= d + 1 {
        not_identified.push(format!(
            "{n} episodes for {d} policy parameters (n ≤ d + 1): the Jacobians' covariance is \
             mostly its shrinkage target"
        ));
    }
    let zero_weights: Vec<usize> = (0..q).filter(|&k| weights[k] == 0.0).collect();
    let (grid, grid_points, starts, evaluations) = match &search {
        Some(m) => (m.grid, m.grid_points, m.starts, m.evaluations),
        None => (0, 0, 0, 0),
    };
    let solution = Solution {
        method: settings.method,
        covariance: settings.covariance,
        objective,
        log_likelihood,
        n_episodes: n,
        n_params: d,
        n_features: q,
        status,
        diagnostics: Diagnostics {
            identifiability: Identifiability::of(d, q),
            mean_jacobian_singular_values: sv,
            mean_jacobian_rank: rank,
            null_space_dim: q - rank.min(q),
            mean_jacobian_condition: cond,
            covariance_condition_at_optimum: cov_cond,
            shrinkage,
            extreme_weights: !zero_weights.is_empty(),
            zero_weights,
            kkt_residual: kkt,
            girl_weights: girl.weights,
            grid,
            grid_points,
            starts,
            evaluations,
            path,
            silent_features: Vec::new(),
            gradient_test,
            not_identified,
            start_note,
        },
        weights,
    };
    Ok((solution, prepared))
}

/// KKT violation of the GIRL QP answer (∇ = 2Gω).
fn girl_kkt(gram: &[f64], w: &[f64], q: usize) -> f64 {
    struct Quad<'a>(&'a [f64], usize);
    impl SimplexObjective for Quad<'_> {
        fn dim(&self) -> usize {
            self.1
        }
        fn value(&self, w: &[f64]) -> f64 {
            let q = self.1;
            (0..q)
                .map(|i| (0..q).map(|j| w[i] * self.0[i * q + j] * w[j]).sum::<f64>())
                .sum()
        }
        fn value_grad(&self, w: &[f64], g: &mut [f64]) -> f64 {
            let q = self.1;
            for i in 0..q {
                g[i] = 2.0 * (0..q).map(|j| self.0[i * q + j] * w[j]).sum::<f64>();
            }
            self.value(w)
        }
    }
    simplex::kkt_residual(&Quad(gram, q), w)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Jacobians of `n` episodes, `d` parameters, `q` features, rows c·(pattern) + noise.
    fn jacobians(n: usize, d: usize, q: usize) -> Jacobians {
        let mut r = crate::base::rng::seeded(5);
        let data: Vec<f64> = (0..n * d * q)
            .map(|i| {
                let v = i % q;
                (if v == 0 { 1.0 } else { -1.0 }) + 0.3 * crate::base::rng::standard_normal(&mut r)
            })
            .collect();
        Jacobians::new("test", n, d, q, data).unwrap()
    }

    #[test]
    fn the_design_says_whether_omega_can_be_identified() {
        let cases = [
            (3, 2, Identifiability::Identified),
            (2, 2, Identifiability::Identified),
            (1, 2, Identifiability::ChangeInvisible),
            (2, 3, Identifiability::ChangeInvisible),
            (1, 3, Identifiability::NotIdentifiable),
        ];
        for (d, q, expected) in cases {
            let s = solve(&jacobians(30, d, q), &Settings::default()).unwrap();
            assert_eq!(s.diagnostics.identifiability, expected, "d = {d}, q = {q}");
            assert_eq!(
                expected.warning(d, q).is_none(),
                expected == Identifiability::Identified
            );
        }
        // with one parameter and two features the gradient vanishes at some ω: f ≈ 0
        let s = solve(&jacobians(30, 1, 2), &Settings::default()).unwrap();
        assert!(s.objective < 1e-6, "{}", s.objective);
        let w = Identifiability::NotIdentifiable.warning(1, 3).unwrap();
        assert!(w.contains("2-dimensional"), "{w}");
    }

    /// Jacobians of episodes whose mean gradient vanishes at `omega` (d parameters), with
    /// feature columns multiplied by `scales`.
    fn optimal_jacobians(
        n: usize,
        d: usize,
        omega: &[f64],
        scales: &[f64],
        seed: u64,
    ) -> Jacobians {
        let q = omega.len();
        let mut r = crate::base::rng::seeded(seed);
        let mut data = Vec::with_capacity(n * d * q);
        for _ in 0..n {
            for u in 0..d {
                // Columns with Σ_v ω_v J_uv = 0 on average: J_u,q−1 balances the others.
                let mut row: Vec<f64> = (0..q - 1)
                    .map(|v| {
                        (1.0 + u as f64 * 0.3 + v as f64)
                            * if (u + v) % 2 == 0 { 1.0 } else { -1.0 }
                    })
                    .collect();
                let last = -row.iter().zip(omega).map(|(j, w)| j * w).sum::<f64>() / omega[q - 1];
                row.push(last);
                for (v, j) in row.iter().enumerate() {
                    let noise = 0.4 * crate::base::rng::standard_normal(&mut r);
                    data.push((j + noise) * scales[v]);
                }
            }
        }
        Jacobians::new("optimal", n, d, q, data).unwrap()
    }

    #[test]
    fn rescaling_one_feature_maps_the_estimate_accordingly() {
        // Multiplying feature v's reward by a multiplies its Jacobian column by a, so the
        // same policy is optimal for ω'_v ∝ ω_v / a. The default (ledoit-wolf-diag) estimate
        // follows exactly; the textbook m·I target does not.
        let omega = [0.5, 0.3, 0.2];
        let settings = Settings::default();
        assert_eq!(settings.covariance, CovarianceKind::LedoitWolfDiag);
        let base = solve(&optimal_jacobians(40, 5, &omega, &[1.0; 3], 11), &settings).unwrap();
        assert!(
            base.weights
                .iter()
                .zip(&omega)
                .all(|(a, b)| (a - b).abs() < 0.08),
            "{:?}",
            base.weights
        );
        for a in [10.0, 0.1] {
            let scales = [1.0, a, 1.0];
            let s = solve(&optimal_jacobians(40, 5, &omega, &scales, 11), &settings).unwrap();
            let mut mapped: Vec<f64> = base
                .weights
                .iter()
                .zip(&scales)
                .map(|(w, a)| w / a)
                .collect();
            let total: f64 = mapped.iter().sum();
            mapped.iter_mut().for_each(|w| *w /= total);
            for (got, want) in s.weights.iter().zip(&mapped) {
                assert!(
                    (got - want).abs() < 1e-6,
                    "×{a}: {:?}, mapped {:?}",
                    s.weights,
                    mapped
                );
            }
        }
    }

    #[test]
    fn a_feature_that_never_fires_is_left_out_and_named_instead_of_taking_the_vertex() {
        let omega = [0.6, 0.4];
        let two = optimal_jacobians(30, 4, &omega, &[1.0; 2], 3);
        // A third feature with a zero Jacobian column in every episode.
        let mut data = Vec::new();
        for i in 0..30 {
            for u in 0..4 {
                data.extend_from_slice(&two.episode(i)[u * 2..u * 2 + 2]);
                data.push(0.0);
            }
        }
        let three = Jacobians::new("silent", 30, 4, 3, data).unwrap();
        for kind in [CovarianceKind::LedoitWolfDiag, CovarianceKind::LedoitWolf] {
            let settings = Settings::default().covariance(kind);
            let s = solve(&three, &settings).unwrap();
            let w2 = solve(&two, &settings).unwrap().weights;
            assert_eq!(s.diagnostics.silent_features, [2]);
            assert_eq!(s.weights[2], 0.0, "{kind:?}: {:?}", s.weights);
            assert!((s.weights[0] - w2[0]).abs() < 1e-12, "{kind:?}");
            assert!(
                s.diagnostics.identified(),
                "{:?}",
                s.diagnostics.not_identified
            );
        }
        // Only one feature fires: its vertex, said to be no finding.
        let mut data = Vec::new();
        for i in 0..30 {
            for u in 0..4 {
                data.extend_from_slice(&[two.episode(i)[u * 2], 0.0, 0.0]);
            }
        }
        let one = Jacobians::new("one", 30, 4, 3, data).unwrap();
        let s = solve(&one, &Settings::default()).unwrap();
        assert_eq!(s.weights, [1.0, 0.0, 0.0]);
        assert!(!s.diagnostics.identified());
        assert!(
            s.diagnostics.not_identified[0].contains("only feature 0 fires"),
            "{:?}",
            s.diagnostics.not_identified
        );
    }

    #[test]
    fn a_mean_gradient_indistinguishable_from_zero_is_not_identified() {
        // Episodes in pairs ±J: the mean Jacobian is exactly 0, T² = 0, p = 1.
        let mut r = crate::base::rng::seeded(21);
        let half: Vec<f64> = (0..20 * 4 * 3)
            .map(|_| crate::base::rng::standard_normal(&mut r))
            .collect();
        let data: Vec<f64> = half
            .iter()
            .copied()
            .chain(half.iter().map(|x| -x))
            .collect();
        let noise = Jacobians::new("noise", 40, 4, 3, data).unwrap();
        let s = solve(&noise, &Settings::default()).unwrap();
        let t = s.diagnostics.gradient_test.clone().unwrap();
        assert!(t.p_value > 0.99, "{t:?}");
        assert!(!s.diagnostics.identified());
        assert!(
            s.diagnostics.not_identified[0].contains("no significant mean policy gradient"),
            "{:?}",
            s.diagnostics.not_identified
        );
        // A real gradient is significant.
        let s = solve(
            &optimal_jacobians(40, 4, &[0.5, 0.5], &[1.0; 2], 2),
            &Settings::default(),
        )
        .unwrap();
        let t = s.diagnostics.gradient_test.clone().unwrap();
        assert!(t.p_value < 1e-6, "{t:?}");
        assert!(
            s.diagnostics.identified(),
            "{:?}",
            s.diagnostics.not_identified
        );
    }

    #[test]
    fn the_mean_gradient_test_holds_its_level_on_zero_mean_jacobians() {
        // 200 data sets of pure noise (n = 60 > p = 9): rejections at 5% within a wide band.
        let mut rejected = 0;
        for seed in 0..200u64 {
            let mut r = crate::base::rng::seeded(1000 + seed);
            let data: Vec<f64> = (0..60 * 3 * 3)
                .map(|_| crate::base::rng::standard_normal(&mut r))
                .collect();
            let jac = Jacobians::new("noise", 60, 3, 3, data).unwrap();
            let problem = Problem::new(&jac, CovarianceKind::LedoitWolfDiag, "t").unwrap();
            let t =
                identify::gradient_test(&problem.covariance, &problem.centred, 60, 3, 3).unwrap();
            rejected += usize::from(t.p_value < 0.05);
        }
        eprintln!("Hotelling T² on zero-mean Jacobians: {rejected} of 200 rejected at 5%");
        assert!(
            (2..=25).contains(&rejected),
            "{rejected} of 200 rejected at 5%"
        );
    }
}
