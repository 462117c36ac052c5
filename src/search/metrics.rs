//! Comparing segmentations by their change points (0-based first episodes of regimes 2..k).

use serde::{Deserialize, Serialize};

/// Hausdorff distance in episodes between two sets of change points:
/// max( max_a min_b |a − b|, max_b min_a |a − b| ). 0 when both are empty; `None` when exactly
/// one is empty (infinitely far).
pub fn hausdorff(a: &[usize], b: &[usize]) -> Option<usize> {
    match (a.is_empty(), b.is_empty()) {
        (true, true) => return Some(0),
        (true, false) | (false, true) => return None,
        _ => {}
    }
    let directed = |x: &[usize], y: &[usize]| {
        x.iter()
            .map(|&p| y.iter().map(|&q| p.abs_diff(q)).min().unwrap_or(0))
            .max()
            .unwrap_or(0)
    };
    Some(directed(a, b).max(directed(b, a)))
}

/// Precision and recall of predicted change points against true ones within a margin.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PrecisionRecall {
    /// Predicted points matched to a distinct true point within the margin.
    pub true_positives: usize,
    /// true_positives / predicted (1 when nothing is predicted).
    pub precision: f64,
    /// true_positives / true points (1 when there is nothing to find).
    pub recall: f64,
}

/// A predicted point matches a true point if |p − t| ≤ `margin`; each true point matches at
/// most one predicted point (pairs taken nearest first, ties to the earliest).
pub fn precision_recall(truth: &[usize], predicted: &[usize], margin: usize) -> PrecisionRecall {
    let mut pairs: Vec<(usize, usize, usize)> = truth
        .iter()
        .enumerate()
        .flat_map(|(i, &t)| {
            predicted
                .iter()
                .enumerate()
                .filter(move |(_, &p)| p.abs_diff(t) <= margin)
                .map(move |(j, &p)| (p.abs_diff(t), i, j))
        })
        .collect();
    pairs.sort_unstable();
    let (mut used_t, mut used_p) = (vec![false; truth.len()], vec![false; predicted.len()]);
    let mut tp = 0;
    for (_, i, j) in pairs {
        if !used_t[i] && !used_p[j] {
            used_t[i] = true;
            used_p[j] = true;
            tp += 1;
        }
    }
    let ratio = |n: usize| if n == 0 { 1.0 } else { tp as f64 / n as f64 };
    PrecisionRecall {
        true_positives: tp,
        precision: ratio(predicted.len()),
        recall: ratio(truth.len()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hausdorff_is_the_worst_nearest_distance() {
        assert_eq!(hausdorff(&[10, 50], &[12, 40, 50]), Some(10));
        assert_eq!(hausdorff(&[], &[]), Some(0));
        assert_eq!(hausdorff(&[3], &[]), None);
    }

    #[test]
    fn each_true_point_is_matched_once() {
        let pr = precision_recall(&[10, 30], &[9, 11, 45], 2);
        assert_eq!(pr.true_positives, 1);
        assert!((pr.precision - 1.0 / 3.0).abs() < 1e-15);
        assert_eq!(pr.recall, 0.5);
    }
}
