//! Segmentation results as a readable table and as the JSON object of `regimewatch segment`.
//!
//! JSON (one object):
//!
//! ```text
//! {"episodes": T, "min_len": m, "max_regimes": K,
//!  "segmentations": [{"k": 1, "feasible": true, "change_points": [...],
//!                     "regimes": [{"start": u, "end": v, "weights": [...] | null, "cost": c}, ...],
//!                     "total_cost": c}, ...],          // infeasible k: feasible false, the rest null
//!  "selected_k": k | null, "penalty": β | null,
//!  "penalty_choice": {...}, "penalized": {...segmentation..., "objective": P} | null,
//!  "diagnostics": {...}}
//! ```
//!
//! `change_points` are the 0-based first episodes of regimes 2..k; `end` is inclusive.

use std::fmt::Write as _;

use serde_json::{json, Value};

use crate::cost::RegimeSolution;
use crate::search::{KSegmentation, SegmentResult, Segmentation};

fn segmentation_json<S: RegimeSolution>(s: &Segmentation<S>) -> Value {
    json!({
        "k": s.k,
        "feasible": true,
        "change_points": s.change_points,
        "regimes": s.regimes.iter().map(|r| json!({
            "start": r.start,
            "end": r.end,
            "weights": r.solution.weights(),
            "cost": r.cost,
        })).collect::<Vec<_>>(),
        "total_cost": s.total_cost,
    })
}

fn k_json<S: RegimeSolution>(k: &KSegmentation<S>) -> Value {
    match &k.segmentation {
        Some(s) => segmentation_json(s),
        None => json!({
            "k": k.k, "feasible": false, "change_points": null, "regimes": null, "total_cost": null
        }),
    }
}

/// The JSON object of a segmentation result.
pub fn to_json<S: RegimeSolution>(result: &SegmentResult<S>) -> Value {
    let penalized = result.penalized.as_ref().and_then(|p| {
        p.segmentation.as_ref().map(|s| {
            let mut v = segmentation_json(s);
            v["objective"] = json!(p.objective);
            v["diagnostics"] = json!(p.diagnostics);
            v
        })
    });
    json!({
        "episodes": result.episodes,
        "min_len": result.min_len,
        "max_regimes": result.max_regimes,
        "segmentations": result.segmentations.iter().map(k_json).collect::<Vec<_>>(),
        "selected_k": result.selected_k,
        "penalty": result.penalty.as_ref().map(|p| p.penalty),
        "penalty_choice": result.penalty,
        "penalized": penalized,
        "diagnostics": result.diagnostics,
    })
}

/// A readable table; `labels[i]` (e.g. a year) is shown next to episode i when given.
pub fn to_table<S: RegimeSolution>(result: &SegmentResult<S>, labels: &[String]) -> String {
    table(result, labels, None)
}

/// [`to_table`] of a search whose penalty was calibrated, followed by the calibration's evidence.
pub fn to_table_calibrated<S: RegimeSolution>(
    result: &SegmentResult<S>,
    labels: &[String],
    calibration: &crate::search::Calibration,
) -> String {
    let mut out = table(result, labels, Some("calibrated: see below"));
    out.push_str(&calibration_text(calibration));
    out
}

fn table<S: RegimeSolution>(
    result: &SegmentResult<S>,
    labels: &[String],
    given_as: Option<&str>,
) -> String {
    let name = |i: usize| match labels.get(i) {
        Some(l) => format!("{i} ({l})"),
        None => i.to_string(),
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "Segmentation of {} episodes (regimes of ≥ {} episodes, k = 1..{})",
        result.episodes, result.min_len, result.max_regimes
    );
    let _ = writeln!(out, "{:>3}  {:>14}  change points", "k", "total cost");
    for k in &result.segmentations {
        match &k.segmentation {
            Some(s) => {
                let cps: Vec<String> = s.change_points.iter().map(|&c| name(c)).collect();
                let cps = if cps.is_empty() {
                    "—".into()
                } else {
                    cps.join(", ")
                };
                let _ = writeln!(out, "{:>3}  {:>14.6e}  {}", k.k, s.total_cost, cps);
            }
            None => {
                let _ = writeln!(out, "{:>3}  {:>14}  —", k.k, "infeasible");
            }
        }
    }
    if let Some(choice) = &result.penalty {
        let how = match (choice.knee_k, &choice.interval) {
            (Some(knee), Some(iv)) => format!(
                "automatic: knee at k = {knee}, hull {:?}, β ∈ [{}, {}]",
                choice.hull,
                iv.lower.map_or("-inf".into(), |x| format!("{x:.6e}")),
                iv.upper.map_or("+inf".into(), |x| format!("{x:.6e}")),
            ),
            (Some(knee), None) => {
                format!("automatic: knee at k = {knee}, but no β selects it (allow more regimes)")
            }
            _ => given_as.unwrap_or("given").into(),
        };
        let _ = writeln!(out, "\nPenalty β = {:.6e} ({how})", choice.penalty);
    }
    match result
        .penalized
        .as_ref()
        .and_then(|p| p.segmentation.as_ref().map(|s| (p, s)))
    {
        Some((p, s)) => {
            let _ = writeln!(
                out,
                "Selected: k = {} regimes, Σ cost {:.6e}, penalized objective {:.6e}",
                s.k,
                s.total_cost,
                p.objective.unwrap_or(f64::NAN)
            );
            let _ = writeln!(
                out,
                "{:>12}  {:>12}  {:>8}  {:>14}  weights",
                "start", "end", "episodes", "cost"
            );
            for r in &s.regimes {
                let _ = writeln!(
                    out,
                    "{:>12}  {:>12}  {:>8}  {:>14.6e}  {}",
                    name(r.start),
                    name(r.end),
                    r.end - r.start + 1,
                    r.cost,
                    super::weights::vector(r.solution.weights())
                );
            }
        }
        None => {
            let _ = writeln!(out, "Selected: none (no allowed segmentation)");
        }
    }
    let d = &result.diagnostics;
    let _ = writeln!(
        out,
        "\n{} interval costs evaluated, {} DP cells, {} penalized searches",
        d.intervals_evaluated, d.dp_cells, d.penalized_searches
    );
    out
}

/// The evidence of a calibrated penalty, as text.
fn calibration_text(c: &crate::search::Calibration) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\nCalibrated penalty β = {:.6e}: the {:.0}% false-alarm threshold of {} permutations of \
         whole episodes (seed {})",
        c.threshold,
        100.0 * c.alarm_level,
        c.permutations,
        c.seed
    );
    let _ = writeln!(
        out,
        "Evidence: largest gain per extra regime S = {:.6e}{} against the null's 95% quantile \
         {:.6e}; p = {:.3} → {}",
        c.statistic,
        c.statistic_k
            .map_or(String::new(), |k| format!(" (at k = {k})")),
        c.null_quantiles[2],
        c.p_value,
        if c.change_detected {
            "a change is reported"
        } else {
            "no change detected: the data are consistent with one regime"
        }
    );
    out
}

/// The answer operators ask for, from a calibrated behaviour test and a calibrated intention
/// (Σ-GIRL) test on the same episodes: did the behaviour change, did the priorities?
pub fn behaviour_and_intention(
    behaviour: &crate::search::Calibration,
    intention: &crate::search::Calibration,
) -> String {
    let p = |c: &crate::search::Calibration| format!("p = {:.3}", c.p_value);
    match (behaviour.change_detected, intention.change_detected) {
        (true, true) => format!(
            "the behaviour changed ({}) and so did the priorities ({})",
            p(behaviour),
            p(intention)
        ),
        (true, false) => format!(
            "new behaviour ({}), but no evidence that the priorities changed ({}; the Σ-GIRL test \
             has little power on short histories, docs/detection.md)",
            p(behaviour),
            p(intention)
        ),
        (false, true) => format!(
            "the priorities changed ({}) without a detectable change of behaviour ({})",
            p(intention),
            p(behaviour)
        ),
        (false, false) => format!(
            "no change detected: neither the behaviour ({}) nor the priorities ({}) differ from a \
             single regime at the chosen alarm level",
            p(behaviour),
            p(intention)
        ),
    }
}
