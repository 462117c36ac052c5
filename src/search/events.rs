//! `regime_shift` events: what changed in the watched segmentation after a push.
//!
//! The engine watches one segmentation ([`Watch`]): the penalized optimum (default) or the
//! optimum with a fixed number of regimes. After every push it compares the watched change
//! points with those after the previous push and, when they differ, emits one [`RegimeShift`]
//! (schema in docs/search.md). Matching old to new change points: points in both are
//! unchanged; the rest are paired nearest-first (ties: smallest old, then smallest new) without
//! crossing earlier pairs, as many pairs as the smaller side has — these "moved"; unpaired old
//! points are "withdrawn", unpaired new points "appeared".
//!
//! The cost gain is the watched objective of the *old* change points re-scored on the new
//! prefix (their last regime extended to the new episode) minus the objective of the new
//! answer: ≥ 0, how much the update improves the explanation. Objective = Σ C for a fixed k,
//! Σ C + β·k for the penalized search (current β). `None` when the old change points are not
//! an allowed segmentation of the new prefix.

use serde::{Deserialize, Serialize};

use super::cache::CostCache;
use super::run::SegmentResult;
use super::Segmentation;
use crate::cost::RegimeSolution;

/// Which segmentation the engine watches for events.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Watch {
    /// The penalized optimum (its β fixed or automatic).
    Penalized,
    /// The optimum with exactly this many regimes.
    Regimes(usize),
}

/// What happened to one change point.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ChangeKind {
    Appeared,
    Moved,
    Withdrawn,
}

/// One change point's change.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ChangePointChange {
    pub kind: ChangeKind,
    /// Old position (first episode of the regime), `None` when it appeared.
    pub old: Option<usize>,
    /// New position, `None` when it was withdrawn.
    pub new: Option<usize>,
}

/// A regime of the new answer as reported in an event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct RegimeSummary {
    pub start: usize,
    pub end: usize,
    pub start_label: String,
    pub end_label: String,
    pub cost: f64,
    /// The regime's weights (`None`: the cost fits none, or its episodes do not identify them).
    pub weights: Option<Vec<f64>>,
    /// Why its episodes do not identify the weights (absent from the JSON when they do).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub not_identified: Vec<String>,
}

/// A `regime_shift` event.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct RegimeShift {
    /// Always `"regime_shift"`.
    pub event: String,
    /// Always `false`: a change of the watched answer is provisional; confirmed alarms are
    /// [`crate::search::confirm::Alarm`]s.
    #[serde(default)]
    pub confirmed: bool,
    /// Index of the episode whose push caused the event (T − 1).
    pub episode: usize,
    /// Its label (e.g. the year).
    pub label: String,
    /// Episodes covered after the push (T).
    pub episodes: usize,
    pub watch: Watch,
    pub old_change_points: Vec<usize>,
    pub new_change_points: Vec<usize>,
    /// Labels of the new change points' episodes.
    pub new_change_labels: Vec<String>,
    pub changes: Vec<ChangePointChange>,
    pub regimes: Vec<RegimeSummary>,
    /// Watched objective of the new answer.
    pub objective: f64,
    /// Watched objective of the old change points on the new prefix.
    pub old_objective: Option<f64>,
    /// `old_objective − objective`.
    pub cost_gain: Option<f64>,
}

/// Matches old and new change points (see the module docs). Sorted by position.
pub fn diff_change_points(old: &[usize], new: &[usize]) -> Vec<ChangePointChange> {
    let only_old: Vec<usize> = old.iter().copied().filter(|c| !new.contains(c)).collect();
    let only_new: Vec<usize> = new.iter().copied().filter(|c| !old.contains(c)).collect();
    let mut pairs: Vec<(usize, usize, usize)> = only_old
        .iter()
        .flat_map(|&o| only_new.iter().map(move |&n| (o.abs_diff(n), o, n)))
        .collect();
    pairs.sort_unstable();
    let mut moved: Vec<(usize, usize)> = Vec::new();
    let limit = only_old.len().min(only_new.len());
    for (_, o, n) in pairs {
        if moved.len() == limit {
            break;
        }
        let free = moved.iter().all(|&(po, pn)| po != o && pn != n);
        let uncrossed = moved.iter().all(|&(po, pn)| (o < po) == (n < pn));
        if free && uncrossed {
            moved.push((o, n));
        }
    }
    let mut changes: Vec<ChangePointChange> = moved
        .iter()
        .map(|&(o, n)| ChangePointChange {
            kind: ChangeKind::Moved,
            old: Some(o),
            new: Some(n),
        })
        .collect();
    changes.extend(
        only_old
            .iter()
            .filter(|o| !moved.iter().any(|m| m.0 == **o))
            .map(|&o| ChangePointChange {
                kind: ChangeKind::Withdrawn,
                old: Some(o),
                new: None,
            }),
    );
    changes.extend(
        only_new
            .iter()
            .filter(|n| !moved.iter().any(|m| m.1 == **n))
            .map(|&n| ChangePointChange {
                kind: ChangeKind::Appeared,
                old: None,
                new: Some(n),
            }),
    );
    changes.sort_by_key(|c| c.new.or(c.old));
    changes
}

/// The watched segmentation of a result and its β per regime (0 for a fixed k).
pub(crate) fn watched<S>(
    result: &SegmentResult<S>,
    watch: Watch,
) -> Option<(&Segmentation<S>, f64)> {
    match watch {
        Watch::Penalized => {
            let p = result.penalized.as_ref()?;
            Some((p.segmentation.as_ref()?, p.penalty))
        }
        Watch::Regimes(k) => result
            .segmentations
            .get(k.checked_sub(1)?)?
            .segmentation
            .as_ref()
            .map(|s| (s, 0.0)),
    }
}

/// Objective Σ C + β·k of the segmentation with these change points of 0..T.
fn rescore<S: Clone>(cache: &CostCache<S>, change_points: &[usize], beta: f64) -> Option<f64> {
    let t = cache.episodes();
    let mut starts = vec![0];
    starts.extend_from_slice(change_points);
    let mut objective = 0.0;
    for (i, &start) in starts.iter().enumerate() {
        let end = starts.get(i + 1).map_or(t, |&s| s).checked_sub(1)?;
        if end < start {
            return None;
        }
        objective = objective + cache.cost(start, end) + beta;
    }
    objective.is_finite().then_some(objective)
}

/// The event for a push, if the watched change points changed.
pub(crate) fn detect<S: RegimeSolution>(
    old: &[usize],
    new: &Segmentation<S>,
    beta: f64,
    cache: &CostCache<S>,
    labels: &[String],
    watch: Watch,
) -> Option<RegimeShift> {
    if old == new.change_points.as_slice() {
        return None;
    }
    let t = cache.episodes();
    let label = |i: usize| labels.get(i).cloned().unwrap_or_else(|| i.to_string());
    let objective = new.regimes.iter().fold(0.0, |acc, r| acc + r.cost + beta);
    let old_objective = rescore(cache, old, beta);
    Some(RegimeShift {
        event: "regime_shift".into(),
        confirmed: false,
        episode: t - 1,
        label: label(t - 1),
        episodes: t,
        watch,
        old_change_points: old.to_vec(),
        new_change_points: new.change_points.clone(),
        new_change_labels: new.change_points.iter().map(|&c| label(c)).collect(),
        changes: diff_change_points(old, &new.change_points),
        regimes: new
            .regimes
            .iter()
            .map(|r| RegimeSummary {
                start: r.start,
                end: r.end,
                start_label: label(r.start),
                end_label: label(r.end),
                cost: r.cost,
                weights: r.solution.shown_weights().map(<[f64]>::to_vec),
                not_identified: r.solution.not_identified().to_vec(),
            })
            .collect(),
        objective,
        old_objective,
        cost_gain: old_objective.map(|o| o - objective),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn kinds(c: &[ChangePointChange]) -> Vec<(ChangeKind, Option<usize>, Option<usize>)> {
        c.iter().map(|c| (c.kind, c.old, c.new)).collect()
    }

    #[test]
    fn moves_appearances_and_disappearances() {
        use ChangeKind::*;
        assert_eq!(
            kinds(&diff_change_points(&[10], &[12, 30])),
            vec![(Moved, Some(10), Some(12)), (Appeared, None, Some(30))]
        );
        assert_eq!(
            kinds(&diff_change_points(&[5, 20], &[20])),
            vec![(Withdrawn, Some(5), None)]
        );
        // Nearest first: 20→18 pairs; 10→30 would cross it, so 10 disappears and 30 appears.
        assert_eq!(
            kinds(&diff_change_points(&[10, 20], &[18, 30])),
            vec![
                (Withdrawn, Some(10), None),
                (Moved, Some(20), Some(18)),
                (Appeared, None, Some(30))
            ]
        );
        assert!(diff_change_points(&[3], &[3]).is_empty());
    }
}
