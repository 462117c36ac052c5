//! Renderings of a MI-Σ-GIRL clustering: a readable table and one JSON object, from the same
//! [`ClusterReport`].
//!
//! JSON: `{"k", "assignment": {NAME: cluster}, "clusters": [{"weights", "members", "loss",
//! "alpha"}], "total_loss", "restarts", "method", "covariance", "source", "features",
//! "experts": […], "em": {…}, "exact": {…}|null, "loss_curve": […]|null,
//! "kmeans_baseline": {…}|null, "group_solves"}`.

use std::fmt::Write;

use serde::{Deserialize, Serialize};
use serde_json::{json, Value};

use crate::cluster::{Clustering, CurvePoint, ExpertSummary, KMeansBaseline, Method};
use crate::girl::CovarianceKind;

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
        "method": c.method,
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
    })
}

/// The readable table.
pub fn text(r: &ClusterReport) -> String {
    let c = r.clustering;
    let mut s = String::new();
    let method = match c.method {
        Method::Em => "EM",
        Method::Exact => "exact search",
    };
    let _ = writeln!(
        s,
        "MI-Σ-GIRL: {} experts, k = {} ({method}; {} restarts, E-step {}{}; covariance {})",
        c.names.len(),
        c.k,
        c.restarts,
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
         log-likelihood {}; EM partition loss {:.6}",
        em.best_restart,
        em.iterations,
        if em.converged { "converged" } else { "iteration cap" },
        em.converged_restarts,
        c.restarts,
        em.repeated_restarts,
        em.log_likelihood
            .map_or("n/a (singular covariance)".to_string(), |l| format!("{l:.4}")),
        em.partition_loss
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
