//! Segmentation results as a readable table and as the JSON object of `regimewatch segment`.
//!
//! JSON (one object):
//!
//! ```text
//! {"episodes": T, "min_len": m, "max_regimes": K,
//!  "segmentations": [{"k": 1, "feasible": true, "change_points": [...],
//!                     "regimes": [{"start": u, "end": v, "weights": [...] | null, "cost": c,
//!                                  "not_identified": [reasons]  (only when ω is not identified:
//!                                                                 weights null)}, ...],
//!                     "total_cost": c}, ...],          // infeasible k: feasible false, the rest null
//!  "selected_k": k | null, "penalty": β | null,
//!  "penalty_choice": {...}, "penalized": {...segmentation..., "objective": P} | null,
//!  "diagnostics": {...}}
//! ```
//!
//! `change_points` are the 0-based first episodes of regimes 2..k; `end` is inclusive.
//!
//! With change-point intervals ([`ResultIntervals`], `search::change_interval`) each
//! segmentation they were computed for gains `"change_points_ci": [[lo, hi], …]` (one pair per
//! change point, 0-based episodes, inclusive) and the object gains
//! `"change_intervals": {"method", "confidence", "replicates", "seed", "computed_for"}`; where
//! they were not computed the fields are absent.

use std::fmt::Write as _;

use serde_json::{json, Value};

use crate::cost::RegimeSolution;
use crate::resops::Warning;
use crate::search::{Calibration, ChangeIntervals, KSegmentation, SegmentResult, Segmentation};
use crate::studies::segment::DataSegment;
pub use crate::studies::segment::ResultIntervals;

/// `to_json(result)` with the change-point intervals added (module docs).
pub fn to_json_with_intervals<S: RegimeSolution>(
    result: &SegmentResult<S>,
    intervals: &ResultIntervals,
) -> Value {
    let mut v = to_json(result);
    add_intervals(&mut v, intervals);
    v
}

/// Adds `change_points_ci` to the segmentations of a [`to_json`] object that have intervals,
/// and the shared `change_intervals` description.
pub fn add_intervals(v: &mut Value, intervals: &ResultIntervals) {
    let Some(first) = intervals.any() else {
        return;
    };
    if let Some(segs) = v["segmentations"].as_array_mut() {
        for (s, ci) in segs.iter_mut().zip(&intervals.by_k) {
            if let Some(ci) = ci {
                s["change_points_ci"] = json!(ci.intervals);
            }
        }
    }
    if let Some(ci) = &intervals.selected {
        if v["penalized"].is_object() {
            v["penalized"]["change_points_ci"] = json!(ci.intervals);
        }
    }
    v["change_intervals"] = json!({
        "method": first.method,
        "confidence": first.confidence,
        "replicates": first.replicates,
        "seed": first.seed,
        "computed_for": intervals.computed_for,
    });
}

/// A change point and its interval as text: `name [lo–hi]`, where lo and hi are shown by their
/// labels when there are labels (`43 (1989) [1987–1991]`).
fn with_interval(name: String, ci: Option<[usize; 2]>, labels: &[String]) -> String {
    let label = |i: usize| labels.get(i).cloned().unwrap_or_else(|| i.to_string());
    match ci {
        Some([lo, hi]) => format!("{name} [{}–{}]", label(lo), label(hi)),
        None => name,
    }
}

fn segmentation_json<S: RegimeSolution>(s: &Segmentation<S>) -> Value {
    json!({
        "k": s.k,
        "feasible": true,
        "change_points": s.change_points,
        "regimes": s.regimes.iter().map(|r| {
            // weights the regime's episodes do not identify are said to be, not shown
            let why = r.solution.not_identified();
            let mut g = json!({
                "start": r.start,
                "end": r.end,
                "weights": r.solution.shown_weights(),
                "cost": r.cost,
            });
            if !why.is_empty() {
                g["not_identified"] = json!(why);
            }
            g
        }).collect::<Vec<_>>(),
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
    table(result, labels, None, None)
}

/// [`to_table`] (or [`to_table_calibrated`] when `calibration` is given) showing the
/// change-point intervals next to the change points, or why there are none.
pub fn to_table_with_intervals<S: RegimeSolution>(
    result: &SegmentResult<S>,
    labels: &[String],
    calibration: Option<&crate::search::Calibration>,
    intervals: &ResultIntervals,
) -> String {
    let given_as = calibration.map(|_| "calibrated: see below");
    let mut out = table(result, labels, given_as, Some(intervals));
    if let Some(c) = calibration {
        out.push_str(&calibration_text(c));
    }
    out
}

/// [`to_table`] of a search whose penalty was calibrated, followed by the calibration's evidence.
pub fn to_table_calibrated<S: RegimeSolution>(
    result: &SegmentResult<S>,
    labels: &[String],
    calibration: &crate::search::Calibration,
) -> String {
    let mut out = table(result, labels, Some("calibrated: see below"), None);
    out.push_str(&calibration_text(calibration));
    out
}

fn table<S: RegimeSolution>(
    result: &SegmentResult<S>,
    labels: &[String],
    given_as: Option<&str>,
    intervals: Option<&ResultIntervals>,
) -> String {
    let ci_of =
        |ci: Option<&ChangeIntervals>, j: usize| ci.and_then(|c| c.intervals.get(j).copied());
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
                let ci = intervals
                    .and_then(|i| i.by_k.get(k.k - 1))
                    .and_then(Option::as_ref);
                let cps: Vec<String> = s
                    .change_points
                    .iter()
                    .enumerate()
                    .map(|(j, &c)| with_interval(name(c), ci_of(ci, j), labels))
                    .collect();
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
                    match r.solution.not_identified() {
                        [] => super::weights::vector(r.solution.weights()),
                        why => format!("not identified: {}", why.join("; ")),
                    }
                );
            }
        }
        None => {
            let _ = writeln!(out, "Selected: none (no allowed segmentation)");
        }
    }
    if let Some(iv) = intervals {
        match (iv.missing.as_deref(), &iv.selected, result.selected()) {
            (Some(why), _, _) => {
                let _ = writeln!(out, "No change-point intervals: {why}");
            }
            (None, Some(ci), Some(s)) if !s.change_points.is_empty() => {
                let cps: Vec<String> = s
                    .change_points
                    .iter()
                    .enumerate()
                    .map(|(j, &c)| with_interval(name(c), ci_of(Some(ci), j), labels))
                    .collect();
                let _ = writeln!(
                    out,
                    "Change points with {:.0}% intervals: {}\n  [{} of {} replicates, seed {}; \
                     intervals for {}]",
                    100.0 * ci.confidence,
                    cps.join(", "),
                    ci.method,
                    ci.replicates,
                    ci.seed,
                    iv.computed_for
                );
            }
            _ => {}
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

/// The `segment --json` object of a result: [`to_json_with_intervals`], the episodes' `labels`
/// and the loader's `warnings` when `warnings` is given (a cost matrix has neither), and the
/// `calibration` when there is one.
pub fn to_json_full<S: RegimeSolution>(
    result: &SegmentResult<S>,
    calibration: Option<&Calibration>,
    intervals: &ResultIntervals,
    labels: &[String],
    warnings: Option<&[Warning]>,
) -> Value {
    let mut v = to_json_with_intervals(result, intervals);
    if let Some(w) = warnings {
        v["labels"] = json!(labels);
        v["warnings"] = json!(w);
    }
    if let Some(c) = calibration {
        v["calibration"] = json!(c);
    }
    v
}

/// The JSON object of a behaviour segmentation ([`crate::studies::segment::segment_data`]):
/// [`to_json_full`], and in each regime of `penalized` its Σ-GIRL `weights` (or a
/// `weights_note` saying why there are none), `weights_method`, and with the bootstrap
/// `weights_ci` and `uncertainty`.
pub fn behaviour_json(seg: &DataSegment, labels: &[String], warnings: &[Warning]) -> Value {
    let mut v = to_json_full(
        &seg.result,
        seg.calibration.as_ref(),
        &seg.intervals,
        labels,
        Some(warnings),
    );
    if let Some(regimes) = v["penalized"]["regimes"].as_array_mut() {
        for (g, r) in regimes.iter_mut().zip(&seg.weights) {
            match &r.weights {
                Ok(w) => g["weights"] = json!(w),
                Err(why) => g["weights_note"] = json!(why),
            }
            g["weights_method"] = json!("sigma-girl on the regime's episodes");
            if let Some(u) = &r.uncertainty {
                g["weights_ci"] = json!(u.intervals);
                g["uncertainty"] = json!(u);
            }
            if let Some(why) = &r.uncertainty_note {
                g["uncertainty_note"] = json!(why);
            }
        }
    }
    v
}

/// The table of a behaviour segmentation: [`to_table_with_intervals`], then what each
/// selected regime balances.
pub fn behaviour_text(seg: &DataSegment, labels: &[String], features: &[String]) -> String {
    let mut s = to_table_with_intervals(
        &seg.result,
        labels,
        seg.calibration.as_ref(),
        &seg.intervals,
    );
    if seg.weights.is_empty() {
        return s;
    }
    let _ = writeln!(
        s,
        "\nWhat each selected regime balances (Σ-GIRL on its episodes):"
    );
    for r in &seg.weights {
        let span = super::watch::span_text(labels, r.span.0, r.span.1, "ep");
        match &r.weights {
            Ok(w) => {
                let _ = writeln!(
                    s,
                    "  {span:<24} {}{}",
                    super::weights::named_with_intervals(
                        features,
                        Some(w),
                        r.uncertainty.as_ref().map(|u| u.intervals.as_slice())
                    ),
                    r.uncertainty_note
                        .as_ref()
                        .map_or(String::new(), |why| format!(" (no interval: {why})"))
                );
            }
            Err(why) => {
                let _ = writeln!(s, "  {span:<24} no weights: {why}");
            }
        }
    }
    if let Some(Some(u)) = seg.weights.first().map(|r| &r.uncertainty) {
        let _ = writeln!(
            s,
            "  [intervals: {:.0}% episode-bootstrap percentile intervals, {} replicates per \
             regime]",
            100.0 * u.confidence,
            u.replicates
        );
    }
    s
}
