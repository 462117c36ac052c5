//! Renderings of the fleet report ([`crate::studies::fleet::Fleet`]): a table and one JSON
//! object from the same result (the SVG figures are in `report::figures`).
//!
//! JSON: `{"dir", "grand", "threads", "seconds", "cluster_seconds", "settings": {…},
//! "reservoirs": [{"name", "file", "id", "dam_name", "main_use", "status": "ok"|"failed",
//! "error", "warnings": […], "seconds", "cluster", "labels", "kept", "left_out", "bc_r2",
//! "confirmed_change_points", "confirmed_years", "regimes": [{"start", "end", "years",
//! "weights", "weights_ci"}], "whole_record": {"weights", "intervals", "uncertainty", "note",
//! "identified", "not_identified"},
//! "segment": {the `segment --resops --json` object}}], "failed": [names], "ignored_files",
//! "k_rule", "clustering": {the `cluster --json` object} | null, "agreement": {…} | null,
//! "agreement_note", "figures": [paths] (added by the caller)}`.

use std::fmt::Write as _;

use serde_json::{json, Value};

use super::cluster::{ClusterReport, Source};
use crate::resops::FEATURE_NAMES;
use crate::studies::fleet::{Fleet, ReservoirReport, ReservoirRun};
use crate::Choice as _;

fn feature_names() -> Vec<String> {
    FEATURE_NAMES.iter().map(|s| s.to_string()).collect()
}

fn label(run: &ReservoirRun, i: usize) -> String {
    run.labels.get(i).cloned().unwrap_or_else(|| i.to_string())
}

fn reservoir_json(fleet: &Fleet, i: usize, r: &ReservoirReport) -> Value {
    let mut v = json!({
        "name": r.name,
        "file": r.path.display().to_string(),
        "id": crate::resops::id_from_file_name(&r.path),
        "dam_name": r.grand.as_ref().map(|g| g.dam_name.clone()),
        "main_use": r.grand.as_ref().and_then(|g| g.main_use.clone()),
        "warnings": r.warnings,
        "seconds": r.seconds,
        "cluster": fleet.cluster_of(i),
    });
    match &r.outcome {
        Err(why) => {
            v["status"] = json!("failed");
            v["error"] = json!(why);
        }
        Ok(run) => {
            v["status"] = json!("ok");
            v["error"] = Value::Null;
            v["labels"] = json!(run.labels);
            v["kept"] = json!(run.summary.kept);
            v["left_out"] = json!(run.summary.left_out);
            v["bc_r2"] = json!(run.summary.bc.r2);
            v["segment_seconds"] = json!(run.segment_seconds);
            v["whole_record_seconds"] = json!(run.whole_seconds);
            v["confirmed_change_points"] = json!(run.confirmed);
            v["confirmed_years"] = json!(run
                .confirmed
                .iter()
                .map(|&c| label(run, c))
                .collect::<Vec<_>>());
            v["regimes"] = run
                .segment
                .weights
                .iter()
                .map(|g| {
                    json!({
                        "start": g.span.0,
                        "end": g.span.1,
                        "years": [label(run, g.span.0), label(run, g.span.1)],
                        "weights": g.weights.as_ref().ok(),
                        "weights_note": g.weights.as_ref().err(),
                        "weights_ci": g.uncertainty.as_ref().map(|u| &u.intervals),
                        "uncertainty_note": g.uncertainty_note,
                    })
                })
                .collect();
            v["whole_record"] = json!({
                "weights": run.whole_weights,
                "intervals": run.whole_intervals.as_ref().map(|u| &u.intervals),
                "uncertainty": run.whole_intervals,
                "note": run.whole_note,
                "identified": run.whole_not_identified.is_empty(),
                "not_identified": run.whole_not_identified,
                "expert": run.expert,
            });
            v["segment"] = super::segment::behaviour_json(&run.segment, &run.labels, &r.warnings);
        }
    }
    v
}

/// The JSON object (module docs).
pub fn json(fleet: &Fleet) -> Value {
    let s = &fleet.segment;
    let clustering = fleet.clustering.as_ref().map(|c| {
        let experts = fleet
            .reservoirs
            .iter()
            .filter_map(|r| r.outcome.as_ref().ok().map(|run| run.expert.clone()))
            .collect();
        super::cluster::json(&ClusterReport {
            clustering: c,
            experts,
            feature_names: feature_names(),
            covariance: fleet.covariance,
            source: Source::Demonstrations,
            curve: None,
            baseline: None,
            warnings: fleet
                .reservoirs
                .iter()
                .filter(|r| r.outcome.is_ok())
                .map(|r| (r.name.clone(), r.warnings.clone()))
                .collect(),
        })
    });
    json!({
        "dir": fleet.dir.display().to_string(),
        "grand": fleet.grand.as_ref().map(|g| g.display().to_string()),
        "threads": fleet.threads,
        "seconds": fleet.seconds,
        "cluster_seconds": fleet.cluster_seconds,
        "settings": {
            "max_regimes": s.search.max_regimes,
            "min_len": s.search.min_len,
            "penalty": if s.calibration.is_some() { json!("calibrated") } else { json!(s.search.penalty) },
            "alarm_level": s.calibration.as_ref().map(|c| c.alarm_level),
            "permutations": s.calibration.as_ref().map(|c| c.permutations),
            "change_point_replicates": s.intervals.as_ref().map(|c| c.replicates),
            "weight_replicates": s.bootstrap.as_ref().map(|b| b.replicates),
            "confidence": s.bootstrap.as_ref().map(|b| b.confidence),
            "covariance": fleet.covariance,
        },
        "reservoirs": fleet.reservoirs.iter().enumerate()
            .map(|(i, r)| reservoir_json(fleet, i, r)).collect::<Vec<_>>(),
        "failed": fleet.reservoirs.iter().filter(|r| r.outcome.is_err())
            .map(|r| r.name.clone()).collect::<Vec<_>>(),
        "ignored_files": fleet.ignored,
        "k_rule": fleet.k_rule,
        "clustering": clustering,
        "agreement": fleet.agreement,
        "agreement_note": fleet.agreement_note,
    })
}

/// The readable report.
pub fn text(fleet: &Fleet) -> String {
    let mut s = String::new();
    let ran = fleet
        .reservoirs
        .iter()
        .filter(|r| r.outcome.is_ok())
        .count();
    let _ = writeln!(
        s,
        "Fleet report: {} reservoir files in {} ({} ran, {} failed); GRanD table: {}; {} \
         workers, {:.1} s",
        fleet.reservoirs.len(),
        fleet.dir.display(),
        ran,
        fleet.reservoirs.len() - ran,
        fleet
            .grand
            .as_ref()
            .map_or("none".to_string(), |g| g.display().to_string()),
        fleet.threads,
        fleet.seconds
    );
    let seg = &fleet.segment;
    if let Some(c) = &seg.calibration {
        let _ = writeln!(
            s,
            "Each reservoir: behaviour cost, calibrated penalty (α = {}, {} permutations, seed \
             {}), Σ-GIRL weights per regime{}",
            c.alarm_level,
            c.permutations,
            c.seed,
            seg.bootstrap.as_ref().map_or(String::new(), |b| format!(
                " with {:.0}% bootstrap intervals ({} replicates)",
                100.0 * b.confidence,
                b.replicates
            ))
        );
    }
    let _ = writeln!(s);
    let _ = writeln!(
        s,
        "{:<20} {:<16} {:>9} {:>4} {:>4} {:>5} {:>3}  {:<22} {:>2}  whole-record weights",
        "reservoir", "main use", "years", "kept", "warn", "R²", "k", "confirmed changes", "c",
    );
    for (i, r) in fleet.reservoirs.iter().enumerate() {
        let name = r.name.trim_end_matches(".csv");
        match &r.outcome {
            Err(why) => {
                let _ = writeln!(s, "{name:<20} {:<16} FAILED: {why}", r.main_use());
            }
            Ok(run) => {
                let sm = &run.summary;
                let confirmed = if run.confirmed.is_empty() {
                    "none".to_string()
                } else {
                    run.confirmed
                        .iter()
                        .map(|&c| label(run, c))
                        .collect::<Vec<_>>()
                        .join(", ")
                };
                let _ = writeln!(
                    s,
                    "{name:<20} {:<16} {:>9} {:>4} {:>4} {:>5.2} {:>3}  {:<22} {:>2}  {}",
                    r.main_use(),
                    format!("{}–{}", sm.span[0], sm.span[1]),
                    sm.kept.len(),
                    r.warnings.len(),
                    sm.bc.r2.first().copied().unwrap_or(f64::NAN),
                    run.segment.weights.len(),
                    confirmed,
                    fleet
                        .cluster_of(i)
                        .map_or("-".to_string(), |c| c.to_string()),
                    if run.whole_not_identified.is_empty() {
                        super::weights::vector(Some(&run.whole_weights))
                    } else {
                        format!(
                            "not identified: {}",
                            run.whole_not_identified
                                .iter()
                                .map(|w| w.split(':').next().unwrap_or(w))
                                .collect::<Vec<_>>()
                                .join("; ")
                        )
                    },
                );
            }
        }
    }
    let _ = writeln!(s, "weights over [{}]", FEATURE_NAMES.join(", "));
    if !fleet.ignored.is_empty() {
        let _ = writeln!(s, "ignored (not .csv): {}", fleet.ignored.join(", "));
    }
    let _ = writeln!(s);
    match &fleet.clustering {
        None => {
            let _ = writeln!(s, "MI-Σ-GIRL: no reservoir ran, nothing to cluster");
        }
        Some(c) => {
            let _ = writeln!(
                s,
                "MI-Σ-GIRL across reservoirs ({}; search {}, total loss {:.4}):",
                fleet.k_rule,
                c.search.name(),
                c.total_loss
            );
            for (j, cl) in c.clusters.iter().enumerate() {
                let _ = writeln!(
                    s,
                    "  c{j}  {:<30} {}",
                    super::weights::vector(Some(&cl.weights)),
                    cl.members
                        .iter()
                        .map(|m| m.trim_end_matches(".csv").trim_start_matches("ResOpsUS_"))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
    }
    let _ = writeln!(s);
    match &fleet.agreement {
        None => {
            let _ = writeln!(
                s,
                "Clusters vs GRanD main use: not compared ({})",
                fleet.agreement_note.as_deref().unwrap_or("no main uses")
            );
        }
        Some(a) => {
            let _ = writeln!(
                s,
                "Clusters × GRanD main use ({} reservoirs with a main use):",
                a.n
            );
            let _ = write!(s, "{:>6}", "");
            for u in &a.uses {
                let _ = write!(s, " {:>14}", u);
            }
            let _ = writeln!(s);
            for (j, row) in a.counts.iter().enumerate() {
                let _ = write!(s, "{:>6}", format!("c{j}"));
                for n in row {
                    let _ = write!(s, " {n:>14}");
                }
                let _ = writeln!(s);
            }
            if !a.unknown_use.is_empty() {
                let _ = writeln!(s, "  no main use (left out): {}", a.unknown_use.join(", "));
            }
            let _ = writeln!(
                s,
                "Adjusted Rand index {:.3}; permutation p = {:.4} ({} shuffles of the main uses, \
                 seed {}): {}",
                a.adjusted_rand_index,
                a.p_value,
                a.permutations,
                a.seed,
                if a.at_chance {
                    "at chance level — the intentions found do not follow the GRanD main use \
                     more than a random assignment would"
                } else {
                    "above chance (p ≤ 0.05)"
                }
            );
        }
    }
    s
}
