//! A replay as text a dam operator can read, and as the JSON object of `regimewatch replay`.
//!
//! Text: one status line per year as it is pushed, an event block when the monitor's answer
//! changes, and at the end the segmentations for every k, the selected k and its regimes with
//! their years and weights (in percent: deficit, flood, drought).
//!
//! JSON: the `segment --json` object ([`super::segment::to_json`]) plus
//! `"start_year"`, `"events"` (the `regime_shift` events, docs/search.md), `"years"` (the
//! calendar year of each episode), `"statuses"` (one per year, [`crate::watch::watcher::Status`]), `"source"` and
//! `"settings"`; with the bootstrap, the selected regimes' `"weights_ci"` and the selected
//! segmentation's `"change_points_ci"` (`penalized.change_points_ci` and on the matching k of
//! `segmentations`, as `segment --json` gives them) and `"change_intervals"`.

use std::fmt::Write as _;

use serde_json::{json, Value};

use super::watch::{regime_status, span_text};
use super::weights::named_with_intervals;
use crate::fit::uncertainty::WeightIntervals;
use crate::search::ConfirmStatus;
use crate::search::Segmentation;
use crate::watch::replay::ReplayResult;
use crate::watch::watcher::Status;

/// What one episode of a Como replay is: a year.
pub const UNIT: &str = "yr";

/// The status line of one year: `1987  regime 3 since 1964 (24 yr): deficit … · drought …`;
/// `min_len` is the minimum regime length in years.
pub fn status_line(status: &Status, names: &[String], min_len: usize) -> String {
    format!(
        "{}  {}",
        status.label,
        regime_status(status, names, min_len, UNIT)
    )
}

/// The status line of one year with confirmation: the calibrated test, the confirmed changes
/// and the candidates, then the provisional (knee) answer.
pub fn status_line_confirmed(
    status: &Status,
    confirm: &ConfirmStatus,
    names: &[String],
    min_len: usize,
) -> String {
    format!(
        "{}  {} · provisional: {}",
        status.label,
        super::watch::confirm_status(confirm),
        regime_status(status, names, min_len, UNIT)
    )
}

fn regimes_lines(
    out: &mut String,
    s: &Segmentation<crate::cost::registry::EpisodeSolution>,
    r: &ReplayResult,
    intervals: &[WeightIntervals],
) {
    use crate::cost::RegimeSolution;
    let regimes = s.regimes.iter().map(|g| {
        let why = g.solution.not_identified();
        ((g.start, g.end), g.solution.shown_weights(), g.cost, why)
    });
    regime_rows(out, regimes, r, intervals);
}

/// One line per regime `((start, end), weights, cost, why not identified)` with its weight
/// intervals (or the reasons its years do not identify ω), then the intervals' method.
fn regime_rows<'a>(
    out: &mut String,
    regimes: impl Iterator<Item = ((usize, usize), Option<&'a [f64]>, f64, &'a [String])>,
    r: &ReplayResult,
    intervals: &[WeightIntervals],
) {
    let labels: Vec<String> = r.years.iter().map(i32::to_string).collect();
    for (j, ((a, b), w, cost, why)) in regimes.enumerate() {
        let ci = intervals.get(j).map(|u| u.intervals.as_slice());
        let weights = if why.is_empty() {
            named_with_intervals(&r.feature_names, w, ci)
        } else {
            format!("ω not identified ({})", why.join("; "))
        };
        let _ = writeln!(
            out,
            "  {:<20} {weights}   (cost {:.4})",
            span_text(&labels, a, b, UNIT),
            cost
        );
    }
    if let Some(u) = intervals.first() {
        let _ = writeln!(
            out,
            "  [intervals: {:.0}% episode-bootstrap percentile intervals, {} replicates per regime]",
            100.0 * u.confidence,
            u.replicates
        );
    }
}

/// The closing summary: segmentations for every k, the selected k and its regimes.
pub fn summary(r: &ReplayResult) -> String {
    let res = &r.result;
    let y = |i: usize| r.years[i].to_string();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\nSegmentations of {} years ({}–{}), regimes of at least {} years:",
        res.episodes,
        r.start_year(),
        r.years.last().copied().unwrap_or_default(),
        res.min_len
    );
    let _ = writeln!(out, "{:>4}  {:>12}  regimes start in", "k", "total cost");
    for k in &res.segmentations {
        match &k.segmentation {
            Some(s) => {
                let mut starts = vec![y(0)];
                starts.extend(s.change_points.iter().map(|&c| y(c)));
                let mark = if Some(k.k) == res.selected_k {
                    "  <- selected"
                } else {
                    ""
                };
                let _ = writeln!(
                    out,
                    "{:>4}  {:>12.4}  {}{mark}",
                    k.k,
                    s.total_cost,
                    starts.join(", ")
                );
            }
            None => {
                let _ = writeln!(out, "{:>4}  {:>12}  (not possible)", k.k, "—");
            }
        }
    }
    if let Some(choice) = &res.penalty {
        let how = match choice.knee_k {
            Some(knee) => format!("automatic, knee of the loss curve at k = {knee}"),
            None => "given".into(),
        };
        let _ = writeln!(
            out,
            "\nPenalty per regime β = {:.4} ({how})",
            choice.penalty
        );
    }
    match (
        &r.confirmed,
        res.penalized.as_ref().and_then(|p| p.segmentation.as_ref()),
    ) {
        (Some(c), knee) => {
            if let Some(s) = knee {
                let _ = writeln!(
                    out,
                    "Provisional (knee): k = {} (not evidence of {} regimes: see the calibrated \
                     test)",
                    s.k, s.k
                );
            }
            confirmed_lines(&mut out, c, r);
        }
        (None, Some(s)) => {
            let _ = writeln!(out, "Selected: k = {} regimes", s.k);
            regimes_lines(&mut out, s, r, &r.regime_intervals);
            if let Some(ci) = &r.change_intervals {
                let changes: Vec<String> = s
                    .change_points
                    .iter()
                    .zip(&ci.intervals)
                    .map(|(&c, &[lo, hi])| format!("{} [{}–{}]", y(c), y(lo), y(hi)))
                    .collect();
                if !changes.is_empty() {
                    let _ = writeln!(
                        out,
                        "  changes: {}\n  [change years: {:.0}% within-regime bootstrap \
                         intervals, {} replicates]",
                        changes.join(", "),
                        100.0 * ci.confidence,
                        ci.replicates
                    );
                }
            }
        }
        (None, None) => {
            let _ = writeln!(out, "Selected: none (no allowed segmentation)");
        }
    }
    let _ = writeln!(
        out,
        "\n{} regime-shift events{}; {} interval costs evaluated",
        r.events.len(),
        if r.confirmed.is_some() {
            " of the provisional answer (not alarms)"
        } else {
            ""
        },
        res.diagnostics.intervals_evaluated
    );
    out
}

fn confirmed_lines(out: &mut String, c: &crate::watch::replay::ConfirmedRegimes, r: &ReplayResult) {
    let labels: Vec<String> = r.years.iter().map(i32::to_string).collect();
    let last = r.tests.iter().rev().flatten().next();
    let appeared = r
        .alarms
        .iter()
        .filter(|a| a.kind == crate::search::events::ChangeKind::Appeared)
        .count();
    let _ = writeln!(
        out,
        "\nConfirmed: {} regime{} ({} confirmed alarm{}, {} withdrawn){}",
        c.regimes.len(),
        if c.regimes.len() == 1 { "" } else { "s" },
        appeared,
        if appeared == 1 { "" } else { "s" },
        r.alarms
            .iter()
            .filter(|a| a.kind == crate::search::events::ChangeKind::Withdrawn)
            .count(),
        match last {
            Some(t) => format!(
                "; last test p = {:.3} at α = {} ({})",
                t.p_value,
                t.alarm_level,
                if t.significant {
                    "significant"
                } else {
                    "no change detected: consistent with one regime"
                }
            ),
            None => String::new(),
        }
    );
    if !c.change_points.is_empty() {
        let y = |i: usize| labels[i].clone();
        let changes: Vec<String> = match &r.change_intervals {
            Some(ci) => c
                .change_points
                .iter()
                .zip(&ci.intervals)
                .map(|(&p, &[lo, hi])| format!("{} [{}–{}]", y(p), y(lo), y(hi)))
                .collect(),
            None => c.change_points.iter().map(|&p| y(p)).collect(),
        };
        let _ = writeln!(out, "  confirmed changes: {}", changes.join(", "));
        if let Some(ci) = &r.change_intervals {
            let _ = writeln!(
                out,
                "  [change years: {:.0}% within-regime bootstrap intervals (behaviour cost), {} \
                 replicates]",
                100.0 * ci.confidence,
                ci.replicates
            );
        }
    }
    let none: &[String] = &[];
    let regimes = c
        .regimes
        .iter()
        .zip(&c.weights)
        .zip(&c.costs)
        .enumerate()
        .map(|(j, ((&span, w), &cost))| {
            let why = c.not_identified.get(j).map_or(none, Vec::as_slice);
            (span, w.as_deref(), cost, why)
        });
    regime_rows(out, regimes, r, &r.regime_intervals);
}

/// The regimes of the optimal segmentation into exactly `k` regimes, as text (`None` if k is
/// out of range or infeasible).
pub fn regimes_of_k(r: &ReplayResult, k: usize) -> Option<String> {
    let s = r
        .result
        .segmentations
        .get(k.checked_sub(1)?)?
        .segmentation
        .as_ref()?;
    let mut out = String::new();
    let _ = writeln!(out, "k = {k}:");
    regimes_lines(&mut out, s, r, &[]);
    Some(out)
}

/// The JSON object of `regimewatch replay --json`.
pub fn to_json(r: &ReplayResult) -> Value {
    let mut v = super::segment::to_json(&r.result);
    v["start_year"] = json!(r.start_year());
    v["years"] = json!(r.years);
    v["feature_names"] = json!(r.feature_names);
    v["events"] = json!(r.events);
    v["statuses"] = json!(r.statuses);
    v["source"] = json!(r.source);
    v["settings"] = json!(r.settings);
    match &r.confirmed {
        Some(c) => {
            v["alarms"] = json!(r.alarms);
            v["tests"] = json!(r.tests);
            let labels = |i: usize| r.years[i].to_string();
            v["confirmed"] = json!({
                "change_points": c.change_points,
                "change_labels": c.change_points.iter().map(|&i| labels(i)).collect::<Vec<_>>(),
                "change_points_ci": r.change_intervals.as_ref().map(|ci| &ci.intervals),
                "change_intervals": r.change_intervals,
                "regimes": c.regimes.iter().enumerate().map(|(j, &(a, b))| {
                    let why = c.not_identified.get(j).filter(|w| !w.is_empty());
                    let u = r.regime_intervals.get(j).filter(|_| why.is_none());
                    let mut g = json!({
                        "start": a, "end": b, "start_label": labels(a), "end_label": labels(b),
                        "weights": c.weights[j], "cost": c.costs[j],
                        "weights_ci": u.map(|u| &u.intervals), "uncertainty": u,
                    });
                    if let Some(why) = why {
                        g["not_identified"] = json!(why);
                    }
                    g
                }).collect::<Vec<_>>(),
            });
        }
        None => {
            if let Some(regimes) = v["penalized"]["regimes"].as_array_mut() {
                for (g, u) in regimes.iter_mut().zip(&r.regime_intervals) {
                    // no interval for weights the regime's years do not identify
                    if g.get("not_identified").is_none() {
                        g["weights_ci"] = json!(u.intervals);
                        g["uncertainty"] = json!(u);
                    }
                }
            }
        }
    }
    super::segment::add_intervals(&mut v, &result_intervals(r));
    v
}

/// The replay's change-point intervals in the form `segment` reports them: on the selected
/// segmentation and on the k whose change points are the same.
pub fn result_intervals(r: &ReplayResult) -> super::segment::ResultIntervals {
    if r.confirmed.is_some() {
        return super::segment::ResultIntervals::none(
            "with confirmation the change-year intervals are those of the confirmed changes \
             (`confirmed.change_points_ci`)",
        );
    }
    let Some(ci) = &r.change_intervals else {
        return super::segment::ResultIntervals::none("no bootstrap (--bootstrap 0)");
    };
    let selected = r.result.selected().map(|s| s.change_points.as_slice());
    super::segment::ResultIntervals {
        by_k: r
            .result
            .segmentations
            .iter()
            .map(|k| {
                let same = k.segmentation.as_ref().map(|s| s.change_points.as_slice()) == selected;
                (same && selected.is_some()).then(|| ci.clone())
            })
            .collect(),
        selected: Some(ci.clone()),
        computed_for: "the selected segmentation only (Σ-GIRL cost)".into(),
        missing: None,
    }
}
