//! Renderings of a MI-Σ-GIRL clustering: a readable table and one JSON object, from the same
//! [`ClusterReport`].
//!
//! JSON: `{"k", "assignment": {NAME: cluster}, "clusters": [{"weights", "members", "loss",
//! "alpha"}], "total_loss", "restarts", "search": {"used", "requested", "partitions",
//! "auto_max_partitions", "restarts", "seed"}, "covariance", "source", "features",
//! "experts": […], "em": {…}, "exact": {…}|null, "loss_curve": […]|null,
//! "kmeans_baseline": {…}|null, "group_solves", "warnings": {NAME: [loader warnings]}}`
//! (`warnings` has every expert; its list is empty except for ResOpsUS experts).

use std::fmt::Write;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::cluster::{Clustering, CurvePoint, ExpertSummary, KMeansBaseline, Search};
use crate::girl::CovarianceKind;
use crate::resops::Warning;

/// Where the experts' Jacobians came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Source {
    Jacobians,
    Demonstrations,
}

/// Everything `regimewatch cluster` reports.
pub struct ClusterReport<'a> {
    pub clustering: &'a Clustering,
    pub experts: Vec<ExpertSummary>,
    pub feature_names: Vec<String>,
    pub covariance: CovarianceKind,
    pub source: Source,
    pub curve: Option<Vec<CurvePoint>>,
    pub baseline: Option<KMeansBaseline>,
    /// The loader's warnings per expert (ResOpsUS experts; empty for the others).
    pub warnings: Vec<(String, Vec<Warning>)>,
}

/// A count as a JSON number: exact up to u64::MAX, beyond that (a saturated S(m, k)) a float.
fn count(x: u128) -> Value {
    u64::try_from(x).map_or_else(|_| json!(x as f64), |v| json!(v))
}

/// The JSON object.
pub fn json(r: &ClusterReport) -> Value {
    let c = r.clustering;
    let assignment: serde_json::Map<String, Value> = c
        .names
        .iter()
        .zip(&c.labels)
        .map(|(n, &l)| (n.clone(), json!(l)))
        .collect();
    json!({
        "k": c.k,
        "assignment": assignment,
        "clusters": c.clusters,
        "total_loss": c.total_loss,
        "restarts": c.restarts,
        "search": {
            "used": c.search,
            "requested": c.search_requested,
            "partitions": count(c.partitions),
            "auto_max_partitions": count(c.auto_max_partitions),
            "restarts": c.restarts,
            "seed": c.seed,
        },
        "covariance": r.covariance,
        "source": r.source,
        "features": r.feature_names,
        "expert_losses": c.names.iter().zip(&c.expert_losses)
            .map(|(n, &l)| (n.clone(), json!(l)))
            .collect::<serde_json::Map<String, Value>>(),
        "experts": r.experts,
        "em": c.em,
        "exact": c.exact,
        "group_solves": c.group_solves,
        "loss_curve": r.curve,
        "kmeans_baseline": r.baseline,
        "warnings": r.warnings.iter()
            .map(|(n, w)| (n.clone(), json!(w)))
            .collect::<serde_json::Map<String, Value>>(),
    })
}

/// The readable table.
pub fn text(r: &ClusterReport) -> String {
    let c = r.clustering;
    let mut s = String::new();
    let search = match c.search {
        Search::Exact => "exact".to_string(),
        _ => format!("EM, {} restarts, seed {}", c.restarts, c.seed),
    };
    let why = match c.search_requested {
        Search::Auto => format!(
            "auto: S(m,k) = {} {} {}",
            c.partitions,
            if c.search == Search::Exact {
                "≤"
            } else {
                ">"
            },
            c.auto_max_partitions
        ),
        _ => "as asked".to_string(),
    };
    let _ = writeln!(
        s,
        "MI-Σ-GIRL: {} experts, k = {}; search: {search} ({why})",
        c.names.len(),
        c.k,
    );
    let _ = writeln!(
        s,
        "EM: {} restarts, seed {}, E-step {}{}; covariance {}",
        c.restarts,
        c.seed,
        c.em.likelihood.name(),
        if c.em.hard { ", hard" } else { "" },
        r.covariance.name()
    );
    let _ = writeln!(s, "weights over [{}]", r.feature_names.join(", "));
    let _ = writeln!(s);
    let _ = writeln!(s, "{:>3}  {:<34} {:>10}  members", "j", "weights", "loss");
    for (j, cl) in c.clusters.iter().enumerate() {
        let _ = writeln!(
            s,
            "{j:>3}  {:<34} {:>10.4}  {}",
            super::weights::vector(Some(&cl.weights)),
            cl.loss,
            if cl.members.is_empty() {
                "(empty)".to_string()
            } else {
                cl.members.join(", ")
            }
        );
    }
    let _ = writeln!(s, "total loss {:.6}", c.total_loss);
    let em = &c.em;
    let _ =
        writeln!(
        s,
        "EM: best restart {} ({} iterations, {}), {}/{} restarts converged, {} repeated starts; \
         log-likelihood {}; EM partition loss {:.6}{}",
        em.best_restart,
        em.iterations,
        if em.converged { "converged" } else { "iteration cap" },
        em.converged_restarts,
        c.restarts,
        em.repeated_restarts,
        em.log_likelihood
            .map_or("n/a (singular covariance)".to_string(), |l| format!("{l:.4}")),
        em.partition_loss,
        if em.empty_clusters > 0 {
            format!(
                "; {} empty cluster(s) repaired ({} moves, partition loss {:.6})",
                em.empty_clusters, em.repair_moves, em.repaired_loss
            )
        } else {
            String::new()
        }
    );
    if let Some(x) = &c.exact {
        let _ = writeln!(
            s,
            "exact: S(m,k) = {} partitions, {} evaluated, {} nodes pruned, {} groups solved",
            x.partitions, x.partitions_evaluated, x.nodes_pruned, x.groups_solved
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<12} {:>6} {:>6}  {:<34} {:>10} {:>10}",
        "expert", "n", "d", "own weights", "own loss", "in cluster"
    );
    for (i, e) in r.experts.iter().enumerate() {
        let _ = writeln!(
            s,
            "{:<12} {:>6} {:>6}  {:<34} {:>10.4} {:>10.4}",
            e.name,
            e.n_episodes,
            e.n_params,
            super::weights::vector(Some(&e.individual_weights)),
            e.individual_loss,
            c.expert_losses[i]
        );
    }
    let warned: Vec<String> = r
        .warnings
        .iter()
        .filter(|(_, w)| !w.is_empty())
        .map(|(n, w)| format!("{n} {}", w.len()))
        .collect();
    if !warned.is_empty() {
        let _ = writeln!(
            s,
            "loader warnings (listed on stderr and in --json): {}",
            warned.join(", ")
        );
    }
    if let Some(curve) = &r.curve {
        let _ = writeln!(s);
        let _ = writeln!(s, "loss vs k:");
        for p in curve {
            let _ = writeln!(s, "  k = {:>2}  loss {:.6}", p.k, p.total_loss);
        }
    }
    if let Some(b) = &r.baseline {
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "k-means on feature expectations (baseline): Σ-GIRL loss of its partition {:.6}",
            b.total_loss
        );
        for (j, m) in b.members.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {j}: {} {}",
                super::weights::vector(Some(&b.weights[j])),
                m.join(", ")
            );
        }
    }
    s
}
