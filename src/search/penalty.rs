//! Choosing the penalty β of the penalized search automatically from the k-curve.
//!
//! The k-curve is L_k = C_k(0, T−1), the optimal total cost with exactly k regimes, for the
//! feasible k in 1..=K. A β makes k the penalized optimum (among k ≤ K) iff
//! L_k + βk ≤ L_j + βj for all j, i.e. iff k is a vertex of the **lower convex hull** of the
//! points (k, L_k), and then exactly for
//!
//! ```text
//! β ∈ [ (L_k − L_next)/(next − k),  (L_prev − L_k)/(k − prev) ]
//! ```
//!
//! with prev/next the neighbouring hull vertices (−∞/+∞ when there is none).
//!
//! **Knee rule** (Kneedle, Satopää et al. 2011, on the log loss): with y_k = ln L_k (or L_k
//! itself when some L_k ≤ 0), the selected k is the hull vertex farthest *below* the chord
//! joining the first and the last feasible points of (k, y_k): maximise
//! chord(k) − y_k, ties to the smallest k. Kneedle's normalisation of both axes does not change
//! this argmax. Restricting to hull vertices guarantees a β exists. (On the Lake Como costs this
//! selects k = 4, within the 4–5 regimes the paper picks by elbow analysis.)
//!
//! **Exactness beyond K.** The penalized search itself is unconstrained in k, so a
//! segmentation with more than K regimes could beat the knee at the hull's lower end. The lower
//! end is therefore refined (as in CROPS, Haynes et al. 2017): solve the penalized problem at
//! β = lower end; if its optimum (k′, L′) has a strictly lower line L′ + βk′, move the lower end
//! to the intersection (L_k − L′)/(k′ − k) and repeat. The interval reported is then exact for
//! the unconstrained problem (up to a relative tolerance of 1e-9 in the comparison). If it
//! becomes empty, no β selects the knee (a larger K is needed) and `interval` is `None`.
//!
//! **The β used** is the midpoint of the interval; with one end infinite, the finite end moved
//! inwards by max(|end|, 1); with both infinite, 0.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// How β is set.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PenaltyMode {
    /// Chosen from the k-curve by the knee rule.
    Auto,
    /// Given by the user.
    Fixed(f64),
}

impl std::str::FromStr for PenaltyMode {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        if s == "auto" || s == "knee" {
            return Ok(PenaltyMode::Auto);
        }
        match s.parse::<f64>() {
            Ok(beta) if beta.is_finite() => Ok(PenaltyMode::Fixed(beta)),
            _ => Err(Error::setting(
                "penalty",
                s,
                "`knee` (or `auto`), `calibrated` or a finite number",
            )),
        }
    }
}

/// An interval of β; `None` ends are unbounded.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BetaInterval {
    pub lower: Option<f64>,
    pub upper: Option<f64>,
}

/// The β used and how it was chosen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct PenaltyChoice {
    pub mode: PenaltyMode,
    /// β used by the penalized search.
    pub penalty: f64,
    /// The k chosen by the knee rule (auto only).
    pub knee_k: Option<usize>,
    /// The k on the lower convex hull of the k-curve (auto only).
    pub hull: Vec<usize>,
    /// The β for which the penalized optimum has `knee_k` regimes (auto only; `None` if empty).
    pub interval: Option<BetaInterval>,
    /// Penalized searches run to refine the lower end beyond K.
    pub refinements: u32,
}

impl PenaltyChoice {
    /// A user-given β.
    pub fn fixed(beta: f64) -> Self {
        PenaltyChoice {
            mode: PenaltyMode::Fixed(beta),
            penalty: beta,
            knee_k: None,
            hull: Vec::new(),
            interval: None,
            refinements: 0,
        }
    }
}

/// Indices (into `curve`, sorted by k) of the vertices of the lower convex hull; collinear
/// points are not vertices.
pub fn lower_hull(curve: &[(usize, f64)]) -> Vec<usize> {
    let mut hull: Vec<usize> = Vec::with_capacity(curve.len());
    let cross = |o: (usize, f64), a: (usize, f64), b: (usize, f64)| {
        (a.0 as f64 - o.0 as f64) * (b.1 - o.1) - (a.1 - o.1) * (b.0 as f64 - o.0 as f64)
    };
    for i in 0..curve.len() {
        while hull.len() >= 2
            && cross(
                curve[hull[hull.len() - 2]],
                curve[hull[hull.len() - 1]],
                curve[i],
            ) <= 0.0
        {
            hull.pop();
        }
        hull.push(i);
    }
    hull
}

/// Position in `hull` of the knee (see the module docs).
pub fn knee(curve: &[(usize, f64)], hull: &[usize]) -> usize {
    let use_log = curve.iter().all(|&(_, l)| l > 0.0);
    let y = |i: usize| if use_log { curve[i].1.ln() } else { curve[i].1 };
    let (first, last) = (0, curve.len() - 1);
    let (x0, x1) = (curve[first].0 as f64, curve[last].0 as f64);
    let (y0, y1) = (y(first), y(last));
    let chord = |x: f64| {
        if x1 == x0 {
            y0
        } else {
            y0 + (y1 - y0) * (x - x0) / (x1 - x0)
        }
    };
    let mut best = (0, f64::NEG_INFINITY);
    for (pos, &i) in hull.iter().enumerate() {
        let d = chord(curve[i].0 as f64) - y(i);
        if d > best.1 {
            best = (pos, d);
        }
    }
    best.0
}

/// The β interval (lower, upper; ±inf when unbounded) for which hull vertex `pos` is optimal
/// among the curve's points.
pub fn hull_interval(curve: &[(usize, f64)], hull: &[usize], pos: usize) -> (f64, f64) {
    let slope = |a: usize, b: usize| {
        let (pa, pb) = (curve[a], curve[b]);
        (pa.1 - pb.1) / (pb.0 as f64 - pa.0 as f64)
    };
    let upper = if pos == 0 {
        f64::INFINITY
    } else {
        slope(hull[pos - 1], hull[pos])
    };
    let lower = if pos + 1 == hull.len() {
        f64::NEG_INFINITY
    } else {
        slope(hull[pos], hull[pos + 1])
    };
    (lower, upper)
}

/// Chooses β automatically. `curve` holds the feasible (k, L_k), sorted by k (non-empty);
/// `max_possible` bounds the number of regimes any segmentation can have (⌊T/min_len⌋);
/// `solve(β)` runs the unconstrained penalized search and returns the optimum's
/// (number of regimes, total cost), `None` if infeasible.
pub fn choose_auto(
    curve: &[(usize, f64)],
    max_possible: usize,
    mut solve: impl FnMut(f64) -> Result<Option<(usize, f64)>>,
) -> Result<PenaltyChoice> {
    if curve.is_empty() {
        return Err(Error::Invalid(
            "automatic penalty needs a feasible k".into(),
        ));
    }
    let hull = lower_hull(curve);
    let pos = knee(curve, &hull);
    let (k_star, l_star) = curve[hull[pos]];
    let (mut lower, upper) = hull_interval(curve, &hull, pos);
    let mut refinements = 0u32;
    let beats = |k: usize, l: f64, beta: f64| {
        let (ours, theirs) = (l_star + beta * k_star as f64, l + beta * k as f64);
        k > k_star && theirs < ours - 1e-9 * (ours.abs() + theirs.abs())
    };
    if lower == f64::NEG_INFINITY && k_star < max_possible {
        // Probe downwards for a segmentation with more regimes than the curve shows.
        let start = if upper.is_finite() { upper } else { 0.0 };
        let mut step = start.abs().max(1.0);
        for _ in 0..64 {
            let beta = start - step;
            refinements += 1;
            if let Some((k, l)) = solve(beta)? {
                if beats(k, l, beta) {
                    lower = (l_star - l) / (k - k_star) as f64;
                    break;
                }
            }
            step *= 2.0;
        }
    }
    while lower.is_finite() && lower < upper && refinements < 200 {
        refinements += 1;
        match solve(lower)? {
            Some((k, l)) if beats(k, l, lower) => lower = (l_star - l) / (k - k_star) as f64,
            _ => break,
        }
    }
    let (interval, penalty) = if lower < upper {
        let beta = match (lower.is_finite(), upper.is_finite()) {
            (true, true) => 0.5 * (lower + upper),
            (true, false) => lower + lower.abs().max(1.0),
            (false, true) => upper - upper.abs().max(1.0),
            (false, false) => 0.0,
        };
        let finite = |x: f64| x.is_finite().then_some(x);
        (
            Some(BetaInterval {
                lower: finite(lower),
                upper: finite(upper),
            }),
            beta,
        )
    } else {
        let (lo, hi) = hull_interval(curve, &hull, pos);
        let beta = if lo.is_finite() && hi.is_finite() {
            0.5 * (lo + hi)
        } else {
            lower
        };
        (None, beta)
    };
    Ok(PenaltyChoice {
        mode: PenaltyMode::Auto,
        penalty,
        knee_k: Some(k_star),
        hull: hull.iter().map(|&i| curve[i].0).collect(),
        interval,
        refinements,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_drops_points_above_and_on_the_chord() {
        let curve = [(1, 10.0), (2, 4.0), (3, 3.0), (4, 2.0), (5, 1.9)];
        // (3, 3) lies on the segment (2, 4)–(4, 2).
        assert_eq!(lower_hull(&curve), vec![0, 1, 3, 4]);
    }

    #[test]
    fn knee_of_an_elbow_curve_and_its_interval() {
        let curve = [(1, 100.0), (2, 10.0), (3, 9.0), (4, 8.5)];
        let hull = lower_hull(&curve);
        let pos = knee(&curve, &hull);
        assert_eq!(curve[hull[pos]].0, 2);
        assert_eq!(hull_interval(&curve, &hull, pos), (1.0, 90.0));
        let choice = choose_auto(&curve, 4, |_| Ok(None)).unwrap();
        assert_eq!(choice.penalty, 45.5);
        assert_eq!(
            choice.interval,
            Some(BetaInterval {
                lower: Some(1.0),
                upper: Some(90.0)
            })
        );
    }
}
