//! The human text of a watcher — one vocabulary for `replay`, the monitor and every report:
//!
//! - weights: `deficit 5% · flood 70% · drought 25%` ([`weights_text`] =
//!   [`super::weights::named`]; unnamed features are `phi0, phi1, …` as in `fit`);
//! - a regime: `1946–1951 (6 yr) deficit 5% · …` ([`span_text`], [`regime_text`]);
//! - a change point's change ([`change_text`]): `new change at 1964`,
//!   `change moved from 1958 to 1964`, `change at 1995 withdrawn` — the event JSON's kinds
//!   `appeared`, `moved`, `withdrawn`;
//! - the status of the newest episode ([`regime_status`]): `regime 3 since 1995 (12 yr):
//!   deficit … ; β = 0.0123`.
//!
//! Labels are the episodes' own (years, water years, ids); `unit` names what an episode is
//! (`yr` for a year, `ep` otherwise).

use std::fmt::Write as _;

use serde_json::{json, Value};

use crate::cost::RegimeSolution;
use crate::search::events::{ChangeKind, ChangePointChange, RegimeShift};
use crate::search::Segmentation;
use crate::watch::watcher::{Status, WatcherSettings};

/// Weights as percentages with their names (see [`super::weights::named`]).
pub fn weights_text(names: &[String], w: Option<&[f64]>) -> String {
    super::weights::named(names, w)
}

/// The label of position `i` (the position itself when no label is known).
pub fn label(labels: &[String], i: usize) -> String {
    crate::watch::watcher::label(labels, i)
}

/// `1946–1951 (6 yr)`: the labels of a regime's first and last episodes and its length.
pub fn span_text(labels: &[String], start: usize, end: usize, unit: &str) -> String {
    let n = end + 1 - start.min(end + 1);
    if start == end {
        format!("{} (1 {unit})", label(labels, start))
    } else {
        format!(
            "{}–{} ({n} {unit})",
            label(labels, start),
            label(labels, end)
        )
    }
}

/// One regime: its span and weights.
pub fn regime_text(
    labels: &[String],
    names: &[String],
    start: usize,
    end: usize,
    weights: Option<&[f64]>,
    unit: &str,
) -> String {
    format!(
        "{} {}",
        span_text(labels, start, end, unit),
        weights_text(names, weights)
    )
}

/// What happened to one change point, in the event vocabulary.
pub fn change_text(c: &ChangePointChange, labels: &[String]) -> String {
    match (c.kind, c.old, c.new) {
        (ChangeKind::Appeared, _, Some(n)) => format!("new change at {}", label(labels, n)),
        (ChangeKind::Moved, Some(o), Some(n)) => format!(
            "change moved from {} to {}",
            label(labels, o),
            label(labels, n)
        ),
        (ChangeKind::Withdrawn, Some(o), _) => format!("change at {} withdrawn", label(labels, o)),
        (kind, o, n) => format!("change {kind:?} ({o:?} → {n:?})"),
    }
}

/// Change points as their labels, `none` when there are none.
pub fn change_points_text(labels: &[String], points: &[usize]) -> String {
    if points.is_empty() {
        "none".into()
    } else {
        points
            .iter()
            .map(|&c| label(labels, c))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A regime shift in one line (the monitor's event message, after its own
/// `regime_shift after episode 7 (1953): ` prefix): `new change at 1952; change points now
/// 1948, 1952 (were 1948); 3 regimes: 1946–1947 (2 yr) … | …`.
pub fn shift_message(e: &RegimeShift, labels: &[String], names: &[String], unit: &str) -> String {
    let what: Vec<String> = e.changes.iter().map(|c| change_text(c, labels)).collect();
    let regimes: Vec<String> = e
        .regimes
        .iter()
        .map(|r| regime_text(labels, names, r.start, r.end, r.weights.as_deref(), unit))
        .collect();
    format!(
        "{}; change points now {} (were {}); {} regimes: {}",
        what.join("; "),
        change_points_text(labels, &e.new_change_points),
        change_points_text(labels, &e.old_change_points),
        e.regimes.len(),
        regimes.join(" | ")
    )
}

/// A regime shift as the indented block `replay` prints under the year that caused it.
pub fn shift_lines(e: &RegimeShift, labels: &[String], names: &[String], unit: &str) -> String {
    let what: Vec<String> = e.changes.iter().map(|c| change_text(c, labels)).collect();
    let mut out = String::new();
    let _ = writeln!(
        out,
        "      >> REGIME SHIFT after {}: {}",
        e.label,
        what.join("; ")
    );
    let _ = writeln!(
        out,
        "         change points now: {} (were: {}){}",
        change_points_text(labels, &e.new_change_points),
        change_points_text(labels, &e.old_change_points),
        e.cost_gain
            .map_or(String::new(), |g| format!(", cost gain {g:.4}"))
    );
    for r in &e.regimes {
        let _ = writeln!(
            out,
            "         {:<22} {}",
            span_text(labels, r.start, r.end, unit),
            weights_text(names, r.weights.as_deref())
        );
    }
    out
}

/// The current regime of a status: `regime 3 since 1995 (12 yr): deficit … ; β = 0.0123`, or
/// what the watcher is waiting for (`min_len`: the minimum regime length).
pub fn regime_status(status: &Status, names: &[String], min_len: usize, unit: &str) -> String {
    match &status.regime {
        None => format!(
            "waiting for more episodes (a regime needs at least {min_len} {unit}, have {})",
            status.episode + 1
        ),
        Some(r) => {
            let n = status.episode + 1 - r.since_episode;
            let beta = status
                .penalty
                .map_or(String::new(), |b| format!("; β = {}", number(b)));
            let weights = if r.not_identified.is_empty() {
                weights_text(names, r.weights.as_deref())
            } else {
                format!("ω not identified ({})", r.not_identified.join("; "))
            };
            format!(
                "regime {} since {} ({n} {unit}): {weights}{beta}",
                r.regimes, r.since_label,
            )
        }
    }
}

/// A number with 4 significant digits, without an exponent for ordinary magnitudes.
pub fn number(x: f64) -> String {
    if !x.is_finite() {
        format!("{x}")
    } else if x == 0.0 || (1e-3..1e5).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize;
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// The status before any episode: what the watcher is waiting for.
pub fn no_episode_yet(min_len: usize, unit: &str) -> String {
    format!("no episode yet (regimes need ≥ {min_len} {unit})")
}

/// A status as the monitor's JSON `status` object: {episodes, regimes, since, since_label,
/// weights, cost, change_points, change_labels, penalty} (`regimes` null while waiting).
pub fn status_json(status: &Status, labels: &[String]) -> Value {
    json!(crate::watch::record::StatusFacts::of(status, labels))
}

/// The confirmation facts of a status line: the last test, the confirmed changes standing, the
/// candidates, and how many episodes the confirmation is behind the watcher.
pub fn confirmation_json(
    last: Option<&crate::search::ConfirmStatus>,
    confirmed: &[crate::search::confirm::ConfirmedChange],
    behind: usize,
) -> Value {
    json!(crate::watch::record::ConfirmationFacts::new(
        last, confirmed, behind
    ))
}

/// The closing line of a watcher: `NS-Σ-GIRL over 65 episodes: 5 regimes: … | …; 35 regime
/// shift(s)`.
pub fn summary_line<S: RegimeSolution>(
    episodes: usize,
    shifts: usize,
    watched: Option<&Segmentation<S>>,
    labels: &[String],
    names: &[String],
    unit: &str,
) -> String {
    match watched {
        None => format!("NS-Σ-GIRL over {episodes} episode(s): no segmentation yet"),
        Some(seg) => {
            let regimes: Vec<String> = seg
                .regimes
                .iter()
                .map(|r| {
                    regime_text(
                        labels,
                        names,
                        r.start,
                        r.end,
                        r.solution.shown_weights(),
                        unit,
                    )
                })
                .collect();
            format!(
                "NS-Σ-GIRL over {episodes} episodes: {} regimes: {}; {shifts} regime shift(s)",
                seg.regimes.len(),
                regimes.join(" | ")
            )
        }
    }
}

/// The settings of a watcher that change results, in one line.
pub fn settings_text(s: &WatcherSettings) -> String {
    let seg = &s.engine.segment;
    format!(
        "K = {}, min_len = {}, penalty {:?}, watch {:?}, covariance {}, baseline {:?}, policy {}",
        seg.max_regimes,
        seg.min_len,
        seg.penalty,
        s.engine.watch,
        s.irl.girl.covariance.name(),
        s.irl.baseline,
        s.irl.policy.name()
    )
}

/// The confirmation part of a status line: `test p = 0.035 (significant) · confirmed: 1964 ·
/// candidate 1989 (2/3)`.
pub fn confirm_status(c: &crate::search::ConfirmStatus) -> String {
    let mut parts = Vec::new();
    match &c.test {
        None => parts.push("test: waiting for 2 regimes' worth of episodes".to_string()),
        Some(t) => parts.push(format!(
            "test p = {:.3}{}",
            t.p_value,
            if t.significant { " (significant)" } else { "" }
        )),
    }
    if c.confirmed.is_empty() {
        parts.push("no confirmed change".into());
    } else {
        let list: Vec<&str> = c.confirmed.iter().map(|x| x.label.as_str()).collect();
        parts.push(format!("confirmed: {}", list.join(", ")));
    }
    for k in &c.candidates {
        parts.push(format!("candidate {} ({} in a row)", k.label, k.streak));
    }
    parts.join(" · ")
}

/// A confirmed alarm as text: `*** ALARM 1971: regime shift at 1964 confirmed (…reason…)`.
pub fn alarm_lines(a: &crate::search::Alarm, unit: &str) -> String {
    let what = match a.kind {
        crate::search::events::ChangeKind::Withdrawn => "WITHDRAWN",
        _ => "ALARM",
    };
    let standing = if a.change_points.is_empty() {
        "none".to_string()
    } else {
        format!("{} change(s) standing", a.change_points.len())
    };
    let since = match a.kind {
        crate::search::events::ChangeKind::Withdrawn => String::new(),
        _ => format!(
            " (first significant {} {unit} ago)",
            a.episode - a.first_significant
        ),
    };
    let interval = match &a.interval_labels {
        Some([lo, hi]) => format!(" [{lo}–{hi}]"),
        None => String::new(),
    };
    format!(
        "*** {what} {}: regime shift at {}{interval}{since} — {}; {standing}\n",
        a.label, a.change_label, a.reason
    )
}
