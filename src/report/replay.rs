//! A replay as text a dam operator can read, and as the JSON object of `regimewatch replay`.
//!
//! Text: one status line per year as it is pushed, an event block when the monitor's answer
//! changes, and at the end the segmentations for every k, the selected k and its regimes with
//! their years and weights (in percent: deficit, flood, drought).
//!
//! JSON: the `segment --json` object ([`super::segment::to_json`]) plus
//! `"start_year"`, `"events"` (the `regime_shift` events, docs/search.md), `"years"` (the
//! calendar year of each episode), `"statuses"` (one per year, [`YearStatus`]), `"source"` and
//! `"settings"`.

use std::fmt::Write as _;

use serde_json::{json, Value};

use crate::replay::{ReplayResult, YearStatus};
use crate::search::events::{ChangeKind, RegimeShift};
use crate::search::Segmentation;

/// Weights as percentages with their names: `deficit 5% · flood 70% · drought 25%`.
pub fn weights_text(names: &[String], w: Option<&[f64]>) -> String {
    match w {
        None => "weights not available".into(),
        Some(w) => w
            .iter()
            .enumerate()
            .map(|(j, x)| {
                let name = names
                    .get(j)
                    .map_or_else(|| format!("feature {j}"), Clone::clone);
                format!("{name} {:>3.0}%", 100.0 * x)
            })
            .collect::<Vec<_>>()
            .join(" · "),
    }
}

fn years_text(years: &[i32], first: usize, last: usize) -> String {
    let n = last - first + 1;
    format!(
        "{}–{} ({n} year{})",
        years[first],
        years[last],
        if n == 1 { "" } else { "s" }
    )
}

/// The status line of one year; `min_len` is the minimum regime length in years.
pub fn status_line(status: &YearStatus, names: &[String], min_len: usize) -> String {
    match &status.regime {
        None => format!(
            "{}  waiting for more years (a regime needs at least {min_len})",
            status.year
        ),
        Some(r) => {
            let n = status.year - r.since_year + 1;
            format!(
                "{}  regime {} since {} ({n:>2} yr)  {}",
                status.year,
                r.regimes,
                r.since_year,
                weights_text(names, r.weights.as_deref())
            )
        }
    }
}

/// The lines of a regime-shift event (years from `years`, weights named by `names`).
pub fn event_lines(event: &RegimeShift, years: &[i32], names: &[String]) -> String {
    let y = |i: usize| years.get(i).map_or_else(|| i.to_string(), i32::to_string);
    let list = |cps: &[usize]| {
        if cps.is_empty() {
            "none".to_string()
        } else {
            cps.iter().map(|&c| y(c)).collect::<Vec<_>>().join(", ")
        }
    };
    let mut out = String::new();
    let what: Vec<String> = event
        .changes
        .iter()
        .map(|c| match (c.kind, c.old, c.new) {
            (ChangeKind::Appeared, _, Some(n)) => format!("new regime from {}", y(n)),
            (ChangeKind::Moved, Some(o), Some(n)) => {
                format!("change moved from {} to {}", y(o), y(n))
            }
            (ChangeKind::Disappeared, Some(o), _) => format!("change at {} withdrawn", y(o)),
            _ => "change".into(),
        })
        .collect();
    let _ = writeln!(
        out,
        "      >> REGIME SHIFT after {}: {}",
        event.label,
        what.join("; ")
    );
    let _ = writeln!(
        out,
        "         change years now: {} (were: {}){}",
        list(&event.new_change_points),
        list(&event.old_change_points),
        event
            .cost_gain
            .map_or(String::new(), |g| format!(", cost gain {g:.4}"))
    );
    for r in &event.regimes {
        let _ = writeln!(
            out,
            "         {:<20} {}",
            years_text(years, r.start, r.end),
            weights_text(names, r.weights.as_deref())
        );
    }
    out
}

fn regimes_lines(
    out: &mut String,
    s: &Segmentation<crate::cost::sigma_girl::IntervalSolution>,
    r: &ReplayResult,
) {
    use crate::cost::RegimeSolution;
    for g in &s.regimes {
        let _ = writeln!(
            out,
            "  {:<20} {}   (cost {:.4})",
            years_text(&r.years, g.start, g.end),
            weights_text(&r.feature_names, g.solution.weights()),
            g.cost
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
    match res.penalized.as_ref().and_then(|p| p.segmentation.as_ref()) {
        Some(s) => {
            let _ = writeln!(out, "Selected: k = {} regimes", s.k);
            regimes_lines(&mut out, s, r);
        }
        None => {
            let _ = writeln!(out, "Selected: none (no allowed segmentation)");
        }
    }
    let _ = writeln!(
        out,
        "\n{} regime-shift events; {} interval costs evaluated",
        r.events.len(),
        res.diagnostics.intervals_evaluated
    );
    out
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
    regimes_lines(&mut out, s, r);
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
    v
}
