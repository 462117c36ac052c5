//! MI-Σ-GIRL: many experts, few intentions. Groups experts by the reward they optimise and
//! recovers each group's weights (paper §3.2, Algorithm 1; Ramponi et al. 2020).
//!
//! - [`expert`]: an expert's Σ-GIRL objective f_i, from Jacobians or demonstrations;
//! - [`loss`]: the weighted Σ-GIRL problem of the M-step and the loss of a partition,
//!   Σ_j min_ω Σ_{i∈G_j} f_i(ω);
//! - [`em`]: soft and hard EM with restarts and seeding;
//! - [`exact`]: the global minimum over all partitions (branch and bound, memoised groups);
//! - [`kmeans`]: the paper's baseline, k-means on feature expectations.
//!
//! [`cluster`] runs EM, then — when [`Search`] resolves to exact (by default whenever there are
//! at most [`AUTO_EXACT_MAX_PARTITIONS`] partitions, see [`resolve_search`]) — the exact search
//! started from EM's answer, and returns a [`Clustering`]: the hard assignment (always k
//! non-empty clusters), each cluster's Σ-GIRL weights re-solved on its members, the total loss,
//! which search produced it and the diagnostics of how it was found.
//! [`loss_curve`] does so for k = 1..K (the paper's Figure 9).

pub mod em;
pub mod exact;
pub mod expert;
pub mod kmeans;
pub mod loss;

use std::collections::HashSet;

use serde::{Deserialize, Serialize};

pub use em::{EmResult, EmRun, EmSettings, Init, Likelihood};
pub use exact::{ExactResult, ExactSettings};
pub use expert::{Expert, ExpertSummary};
pub use loss::{GroupCache, GroupFit};

use crate::error::{Error, Result};
use crate::girl::SimplexSettings;

/// Which search produces the partition.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum Search {
    /// Exact when S(m, k) ≤ [`ExactSettings::auto_max_partitions`], else EM
    /// ([`resolve_search`]).
    #[default]
    Auto,
    /// The exact search over every partition (seeded with EM's answer as its first bound).
    Exact,
    /// EM alone (its hard assignment, empty clusters repaired).
    Em,
}

crate::base::choice::choice!(Search, "search", [
    Auto => "auto": "Exact when S(m, k) is at most the threshold (1000 partitions), else EM",
    Exact => "exact": "The exact search over every partition (started from EM's answer)",
    Em => "em": "EM alone (its hard assignment, empty clusters repaired)",
]);

/// The default of [`ExactSettings::auto_max_partitions`]: `auto` searches exactly when the m
/// experts have at most this many partitions into k non-empty groups. Chosen from the measured
/// cost of the exact search (docs/cluster.md, "Choosing the search").
pub const AUTO_EXACT_MAX_PARTITIONS: u128 = 1000;

/// The search `requested` resolves to for m experts and k clusters: [`Search::Exact`] or
/// [`Search::Em`] as given; [`Search::Auto`] is exact when S(m, k) ≤ `max_partitions` (and
/// m ≤ 64, the exact search's limit), else EM. S(m, k) saturates, so large m never overflows.
///
/// ```
/// use regimewatch::cluster::{resolve_search, Search, AUTO_EXACT_MAX_PARTITIONS};
///
/// // S(3, 2) = 3 partitions: exact; S(12, 4) = 611 501: EM.
/// assert_eq!(resolve_search(Search::Auto, 3, 2, AUTO_EXACT_MAX_PARTITIONS), Search::Exact);
/// assert_eq!(resolve_search(Search::Auto, 12, 4, AUTO_EXACT_MAX_PARTITIONS), Search::Em);
/// assert_eq!(resolve_search(Search::Em, 3, 2, AUTO_EXACT_MAX_PARTITIONS), Search::Em);
/// ```
pub fn resolve_search(requested: Search, m: usize, k: usize, max_partitions: u128) -> Search {
    match requested {
        Search::Auto if m <= 64 && exact::stirling2(m, k) <= max_partitions => Search::Exact,
        Search::Auto => Search::Em,
        other => other,
    }
}

/// Clustering settings.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, Default)]
pub struct ClusterSettings {
    pub search: Search,
    pub em: EmSettings,
    pub exact: ExactSettings,
    /// Simplex search of the final per-cluster fits and of the exact search's groups.
    pub simplex: SimplexSettings,
}

impl ClusterSettings {
    /// Checks every setting is in range ([`EmSettings::validate`],
    /// [`SimplexSettings::validate`]): [`Error::Setting`] names the first that is not.
    pub fn validate(&self) -> Result<()> {
        self.em.validate()?;
        self.simplex.validate()
    }
}

/// One intention and the experts assigned to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Cluster {
    /// ω_j = argmin_ω Σ_{i∈G_j} f_i(ω) (for an empty cluster: EM's ω_j).
    pub weights: Vec<f64>,
    /// Member names, in input order.
    pub members: Vec<String>,
    /// Σ_{i∈G_j} f_i(ω_j).
    pub loss: f64,
    /// EM's prior α_j (after relabelling).
    pub alpha: Option<f64>,
}

/// EM facts carried into the result (cluster indices relabelled like [`Clustering::labels`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct EmDiagnostics {
    pub likelihood: Likelihood,
    pub hard: bool,
    pub lambda: f64,
    pub init: Init,
    /// Responsibilities z_ij, one row per expert.
    pub responsibilities: Vec<Vec<f64>>,
    /// EM's ω_j (last M-step, soft weights).
    pub weights: Vec<Vec<f64>>,
    /// ℓ of the best restart (None when some Σ̂_i is singular).
    pub log_likelihood: Option<f64>,
    /// Σ_i min_j f_i(ω_j^EM) of the best restart (the authors' reported loss).
    pub hard_loss: f64,
    /// The best restart's score and index.
    pub score: f64,
    pub best_restart: usize,
    pub iterations: usize,
    pub converged: bool,
    pub converged_restarts: usize,
    pub repeated_restarts: usize,
    /// Soft restarts stopped at the end point of an earlier one (`em::JOIN_TOL`).
    pub joined_restarts: usize,
    pub reseeds: usize,
    pub mstep_solves: usize,
    pub mstep_hits: usize,
    /// Partition loss of EM's hard assignment before any repair (it may leave clusters empty).
    pub partition_loss: f64,
    /// Clusters EM's hard assignment left without a member.
    pub empty_clusters: usize,
    /// Experts moved by the repair of those clusters (0 when none was empty).
    pub repair_moves: usize,
    /// Partition loss after the repair (equal to `partition_loss` when nothing was empty, and
    /// never above it; equal to `total_loss` for EM alone).
    pub repaired_loss: f64,
}

/// A clustering of the experts into k intentions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Clustering {
    pub k: usize,
    /// The search that produced the partition: [`Search::Exact`] or [`Search::Em`].
    pub search: Search,
    /// The search asked for (`auto` resolves by `partitions`, see [`resolve_search`]).
    pub search_requested: Search,
    /// S(m, k), the number of partitions into k non-empty groups (saturating).
    pub partitions: u128,
    /// The `auto` threshold in force.
    pub auto_max_partitions: u128,
    /// Seed of EM's restarts.
    pub seed: u64,
    /// Expert names, input order.
    pub names: Vec<String>,
    /// Cluster of each expert; clusters numbered by first member.
    pub labels: Vec<usize>,
    pub clusters: Vec<Cluster>,
    /// Σ_j Σ_{i∈G_j} f_i(ω_j).
    pub total_loss: f64,
    /// f_i(ω_{r_i}) per expert.
    pub expert_losses: Vec<f64>,
    /// EM restarts run.
    pub restarts: usize,
    pub em: EmDiagnostics,
    pub exact: Option<ExactResult>,
    /// Distinct group fits solved (final fits and exact search).
    pub group_solves: usize,
}

/// The k-means baseline and the Σ-GIRL loss of its partition.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct KMeansBaseline {
    pub k: usize,
    pub labels: Vec<usize>,
    pub members: Vec<Vec<String>>,
    pub centroids: Vec<Vec<f64>>,
    pub inertia: f64,
    /// Σ-GIRL weights of each k-means group.
    pub weights: Vec<Vec<f64>>,
    /// Σ_j min_ω Σ_{i∈G_j} f_i(ω) of the k-means partition.
    pub total_loss: f64,
}

/// Checks what every clustering needs: at least one expert, unique names, one feature count,
/// 1 ≤ k ≤ m.
pub fn validate(experts: &[Expert], k: usize) -> Result<()> {
    let m = experts.len();
    if m == 0 {
        return Err(Error::Invalid("no experts to cluster".into()));
    }
    let mut seen = HashSet::new();
    for e in experts {
        if !seen.insert(e.name.as_str()) {
            return Err(Error::Invalid(format!(
                "expert name `{}` given twice (names must be unique)",
                e.name
            )));
        }
    }
    let q = experts[0].n_features();
    if let Some(e) = experts.iter().find(|e| e.n_features() != q) {
        return Err(Error::Invalid(format!(
            "expert `{}` has {} reward features but `{}` has {q} (every expert needs the same features)",
            e.name,
            e.n_features(),
            experts[0].name
        )));
    }
    if k == 0 || k > m {
        return Err(Error::setting(
            "clusters",
            k,
            format!("1 ≤ k ≤ {m} (the number of experts)"),
        ));
    }
    Ok(())
}

/// Clusters `experts` into k intentions. Settings out of range ([`ClusterSettings::validate`])
/// are an [`Error::Setting`], checked before anything else.
///
/// ```
/// use regimewatch::cluster::{cluster, ClusterSettings, Expert};
/// use regimewatch::girl::{CovarianceKind, SimplexSettings};
/// use regimewatch::gradient::Jacobians;
///
/// // Four experts, one policy parameter, two features: the Jacobian rows of the first two are
/// // close to c·(1, −4) (intention ω = (0.8, 0.2)), of the other two to c·(4, −1) (ω = (0.2, 0.8)).
/// let expert = |name: &str, a: f64, b: f64| {
///     let rows = [[a, b], [1.1 * a, 1.1 * b + 0.1], [0.9 * a, 0.9 * b - 0.1], [1.2 * a, 1.2 * b]];
///     let data: Vec<f64> = rows.iter().flatten().copied().collect();
///     let jac = Jacobians::new(name, rows.len(), 1, 2, data)?;
///     Expert::from_jacobians(name, &jac, CovarianceKind::LedoitWolf, &SimplexSettings::default())
/// };
/// let experts = vec![
///     expert("a", 1.0, -4.0)?,
///     expert("b", 1.1, -4.2)?,
///     expert("c", 4.0, -1.0)?,
///     expert("d", 3.8, -1.1)?,
/// ];
///
/// let clustering = cluster(&experts, 2, &ClusterSettings::default())?;
/// assert_eq!(clustering.labels, vec![0, 0, 1, 1]);
/// assert!((clustering.clusters[0].weights[0] - 0.8).abs() < 0.05);
/// # Ok::<(), regimewatch::Error>(())
/// ```
pub fn cluster(experts: &[Expert], k: usize, settings: &ClusterSettings) -> Result<Clustering> {
    cluster_with_cache(experts, k, settings, &mut GroupCache::new())
}

/// [`cluster`] with a caller-owned group cache (shared across k by [`loss_curve`]).
pub fn cluster_with_cache(
    experts: &[Expert],
    k: usize,
    settings: &ClusterSettings,
    cache: &mut GroupCache,
) -> Result<Clustering> {
    settings.validate()?;
    validate(experts, k)?;
    let m = experts.len();
    let solves_before = cache.solves;
    let run = em::em(experts, k, &settings.em, &settings.simplex, cache)?;
    let em_labels: Vec<usize> = (0..m)
        .map(|i| {
            let row = &run.best.z[i * k..(i + 1) * k];
            (0..k).fold(0, |b, j| if row[j] > row[b] { j } else { b })
        })
        .collect();
    let (em_partition_loss, _) =
        loss::partition_loss(experts, &em_labels, k, &settings.simplex, cache);
    let empty_clusters = (0..k).filter(|j| !em_labels.contains(j)).count();
    let (em_labels, repair_moves) = if empty_clusters > 0 {
        repair_empty(experts, em_labels, k, &settings.simplex, cache)
    } else {
        (em_labels, 0)
    };
    let (repaired_loss, _) = if repair_moves > 0 {
        loss::partition_loss(experts, &em_labels, k, &settings.simplex, cache)
    } else {
        (em_partition_loss, Vec::new())
    };
    let partitions = exact::stirling2(m, k);
    let search = resolve_search(settings.search, m, k, settings.exact.auto_max_partitions);
    let (labels, exact_result) = match search {
        Search::Exact => {
            let r = exact::exact(
                experts,
                k,
                &settings.simplex,
                &settings.exact,
                cache,
                Some(&em_labels),
            )?;
            (r.labels.clone(), Some(r))
        }
        _ => (em_labels.clone(), None),
    };
    // Relabel clusters by first member; EM clusters with no member go last, in EM order.
    let mut order: Vec<usize> = Vec::with_capacity(k);
    for &l in &labels {
        if !order.contains(&l) {
            order.push(l);
        }
    }
    for j in 0..k {
        if !order.contains(&j) {
            order.push(j);
        }
    }
    let new_of = |old: usize| order.iter().position(|&o| o == old).expect("every label");
    let labels: Vec<usize> = labels.iter().map(|&l| new_of(l)).collect();
    let (total_loss, fits) = loss::partition_loss(experts, &labels, k, &settings.simplex, cache);
    // EM's cluster j maps to final index new_of(j) only when the final labels are EM's.
    let em_perm: Vec<usize> = if search == Search::Em {
        order.clone()
    } else {
        (0..k).collect()
    };
    let names: Vec<String> = experts.iter().map(|e| e.name.clone()).collect();
    let clusters: Vec<Cluster> = (0..k)
        .map(|j| {
            let members: Vec<String> = (0..m)
                .filter(|&i| labels[i] == j)
                .map(|i| names[i].clone())
                .collect();
            match &fits[j] {
                Some(f) => Cluster {
                    weights: f.weights.clone(),
                    members,
                    loss: f.loss,
                    alpha: (search == Search::Em).then(|| run.best.alpha[em_perm[j]]),
                },
                None => Cluster {
                    weights: run.best.weights[em_perm[j]].clone(),
                    members,
                    loss: 0.0,
                    alpha: (search == Search::Em).then(|| run.best.alpha[em_perm[j]]),
                },
            }
        })
        .collect();
    let expert_losses = (0..m)
        .map(|i| experts[i].loss(&clusters[labels[i]].weights))
        .collect();
    let best = &run.best;
    let em = EmDiagnostics {
        likelihood: settings.em.likelihood,
        hard: settings.em.hard,
        lambda: settings.em.lambda,
        init: settings.em.init,
        responsibilities: (0..m)
            .map(|i| em_perm.iter().map(|&j| best.z[i * k + j]).collect())
            .collect(),
        weights: em_perm.iter().map(|&j| best.weights[j].clone()).collect(),
        log_likelihood: best.log_likelihood,
        hard_loss: best.hard_loss,
        score: best.score,
        best_restart: run.best_restart,
        iterations: best.iterations,
        converged: best.converged,
        converged_restarts: run.converged_restarts,
        repeated_restarts: run.repeated_restarts,
        joined_restarts: run.joined_restarts,
        reseeds: best.reseeds,
        mstep_solves: run.mstep_solves,
        mstep_hits: run.mstep_hits,
        partition_loss: em_partition_loss,
        empty_clusters,
        repair_moves,
        repaired_loss,
    };
    Ok(Clustering {
        k,
        search,
        search_requested: settings.search,
        partitions,
        auto_max_partitions: settings.exact.auto_max_partitions,
        seed: settings.em.seed,
        names,
        labels,
        clusters,
        total_loss,
        expert_losses,
        restarts: settings.em.restarts,
        em,
        exact: exact_result,
        group_solves: cache.solves - solves_before,
    })
}

/// Gives every empty cluster of a hard assignment a member, then improves by single moves;
/// returns the labels (k non-empty clusters, m ≥ k) and the number of moves made.
///
/// While a cluster is empty, the expert worst explained by its own cluster (largest
/// f_i(ω_{r_i}), ω re-solved on the members; among clusters of ≥ 2 members) moves to it.
/// Splitting a group never raises the loss (min_ω Σ_{A∪B} ≥ min_ω Σ_A + min_ω Σ_B), so the
/// partition loss is at most EM's. Then steepest descent: the single move of one expert (from a
/// cluster of ≥ 2 members) to another cluster that lowers the partition loss most, until none
/// lowers it by more than 10⁻¹² relative (at most m·k moves). Group fits come from `cache`.
pub fn repair_empty(
    experts: &[Expert],
    mut labels: Vec<usize>,
    k: usize,
    simplex: &SimplexSettings,
    cache: &mut GroupCache,
) -> (Vec<usize>, usize) {
    let m = labels.len();
    let members =
        |labels: &[usize], j: usize| -> Vec<usize> { (0..m).filter(|&i| labels[i] == j).collect() };
    let mut moves = 0;
    while let Some(empty) = (0..k).find(|j| !labels.contains(j)) {
        let mut worst: Option<(usize, f64)> = None;
        for j in 0..k {
            let g = members(&labels, j);
            if g.len() < 2 {
                continue;
            }
            let w = cache.fit(experts, &g, simplex).weights.clone();
            for &i in &g {
                let l = experts[i].loss(&w);
                if worst.is_none_or(|(_, b)| l > b) {
                    worst = Some((i, l));
                }
            }
        }
        // m ≥ k guarantees a cluster of ≥ 2 members while one is empty.
        let Some((i, _)) = worst else { break };
        labels[i] = empty;
        moves += 1;
    }
    let group_loss = |labels: &[usize], j: usize, cache: &mut GroupCache| -> f64 {
        let g = members(labels, j);
        if g.is_empty() {
            0.0
        } else {
            cache.fit(experts, &g, simplex).loss
        }
    };
    for _ in 0..m * k {
        let mut best: Option<(usize, usize, f64)> = None;
        let current: Vec<f64> = (0..k).map(|j| group_loss(&labels, j, cache)).collect();
        let total: f64 = current.iter().sum();
        for i in 0..m {
            let from = labels[i];
            if labels.iter().filter(|&&l| l == from).count() < 2 {
                continue;
            }
            for to in (0..k).filter(|&h| h != from) {
                let mut trial = labels.clone();
                trial[i] = to;
                let delta = group_loss(&trial, from, cache) + group_loss(&trial, to, cache)
                    - current[from]
                    - current[to];
                if delta < -1e-12 * total.abs() && best.is_none_or(|(_, _, d)| delta < d) {
                    best = Some((i, to, delta));
                }
            }
        }
        let Some((i, to, _)) = best else { break };
        labels[i] = to;
        moves += 1;
    }
    (labels, moves)
}

/// One point of the loss-vs-k curve.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    pub k: usize,
    pub total_loss: f64,
    pub log_likelihood: Option<f64>,
    pub labels: Vec<usize>,
}

/// The clustering loss for k = 1..=max_k (capped at m), sharing one group cache.
pub fn loss_curve(
    experts: &[Expert],
    max_k: usize,
    settings: &ClusterSettings,
    cache: &mut GroupCache,
) -> Result<Vec<CurvePoint>> {
    settings.validate()?;
    validate(experts, max_k)?;
    (1..=max_k)
        .map(|k| {
            let c = cluster_with_cache(experts, k, settings, cache)?;
            Ok(CurvePoint {
                k,
                total_loss: c.total_loss,
                log_likelihood: c.em.log_likelihood,
                labels: c.labels,
            })
        })
        .collect()
}

/// k-means on the experts' feature expectations (10 seeded k-means++ starts), with the Σ-GIRL
/// loss of the resulting partition. `None` when some expert has no feature expectations
/// (experts given as Jacobians only).
pub fn kmeans_baseline(
    experts: &[Expert],
    k: usize,
    seed: u64,
    simplex: &SimplexSettings,
    cache: &mut GroupCache,
) -> Result<Option<KMeansBaseline>> {
    simplex.validate()?;
    validate(experts, k)?;
    let Some(points) = experts
        .iter()
        .map(|e| e.feature_expectations.clone())
        .collect::<Option<Vec<_>>>()
    else {
        return Ok(None);
    };
    let km = kmeans::kmeans(&points, k, 10, seed, 300);
    let labels = exact::canonical(&km.labels);
    let mut order: Vec<usize> = Vec::new();
    for &l in &km.labels {
        if !order.contains(&l) {
            order.push(l);
        }
    }
    let centroids = order.iter().map(|&j| km.centroids[j].clone()).collect();
    let (total_loss, fits) = loss::partition_loss(experts, &labels, k, simplex, cache);
    let members = (0..k)
        .map(|j| {
            (0..experts.len())
                .filter(|&i| labels[i] == j)
                .map(|i| experts[i].name.clone())
                .collect()
        })
        .collect();
    Ok(Some(KMeansBaseline {
        k,
        labels,
        members,
        centroids,
        inertia: km.inertia,
        weights: fits
            .into_iter()
            .map(|f| f.map(|f| f.weights).unwrap_or_default())
            .collect(),
        total_loss,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_searches_exactly_up_to_the_threshold_and_switches_to_em_above_it() {
        let t = AUTO_EXACT_MAX_PARTITIONS;
        // S(8, 3) = 966 ≤ 1000 < S(8, 4) = 1701; S(11, 2) = 1023.
        assert_eq!(resolve_search(Search::Auto, 8, 3, t), Search::Exact);
        assert_eq!(resolve_search(Search::Auto, 8, 4, t), Search::Em);
        assert_eq!(resolve_search(Search::Auto, 10, 2, t), Search::Exact);
        assert_eq!(resolve_search(Search::Auto, 11, 2, t), Search::Em);
        // The threshold itself is inclusive.
        assert_eq!(resolve_search(Search::Auto, 8, 4, 1701), Search::Exact);
        assert_eq!(resolve_search(Search::Auto, 8, 4, 1700), Search::Em);
        // k = 1 and k = m have one partition, whatever m (within the exact search's 64).
        assert_eq!(resolve_search(Search::Auto, 64, 64, t), Search::Exact);
        assert_eq!(resolve_search(Search::Auto, 64, 1, t), Search::Exact);
        assert_eq!(resolve_search(Search::Auto, 65, 1, t), Search::Em);
        // Huge S(m, k) saturates instead of overflowing.
        assert_eq!(resolve_search(Search::Auto, 60, 30, t), Search::Em);
        // Explicit choices are kept.
        assert_eq!(resolve_search(Search::Em, 3, 2, t), Search::Em);
        assert_eq!(resolve_search(Search::Exact, 60, 30, t), Search::Exact);
        assert_eq!("auto".parse::<Search>().unwrap(), Search::Auto);
        assert_eq!(Search::Em.to_string(), "em");
    }

    #[test]
    fn every_clustering_entry_point_checks_the_settings_first() {
        let mut settings = ClusterSettings::default();
        settings.em.restarts = 0;
        let name = |e: Error| match e {
            Error::Setting { name, value, .. } => (name, value),
            other => panic!("expected Error::Setting, got {other:?}"),
        };
        // Even before the experts are looked at (there are none here).
        assert_eq!(
            name(cluster(&[], 1, &settings).unwrap_err()),
            ("restarts".into(), "0".into())
        );
        assert_eq!(
            name(loss_curve(&[], 1, &settings, &mut GroupCache::new()).unwrap_err()).0,
            "restarts"
        );
        let mut settings = ClusterSettings::default();
        settings.em.lambda = 0.0;
        assert_eq!(name(cluster(&[], 1, &settings).unwrap_err()).0, "lambda");
        let simplex = SimplexSettings {
            max_starts: 0,
            ..SimplexSettings::default()
        };
        assert_eq!(
            name(kmeans_baseline(&[], 1, 0, &simplex, &mut GroupCache::new()).unwrap_err()).0,
            "max_starts"
        );
        // Valid settings reach the checks of the experts.
        assert!(matches!(
            cluster(&[], 1, &ClusterSettings::default()),
            Err(Error::Invalid(_))
        ));
    }
}
