//! Penalized search: the segmentation minimising Σ_regimes C + β·(number of regimes), over any
//! number of regimes, by optimal partitioning (OP), optionally with PELT pruning.
//!
//! With P(0) = 0 and n the length of the prefix 0..n:
//!
//! ```text
//! P(n) = min_{s ∈ {0} ∪ [m, n−m]}  P(s) + C(s, n−1) + β
//! ```
//!
//! (s = first episode of the last regime; m = `min_len`; the sum is evaluated as
//! `(P(s) + C(s, n−1)) + β`). Candidates are scanned in increasing s and replaced only on a
//! strictly smaller value: the same tie rule as [`super::dynp`] (earliest last change point
//! first, then recursively; "no change point" counts as the earliest).
//!
//! **PELT** (Killick et al. 2012). If a constant K ≥ 0 exists with
//! C(a, t) + C(t+1, b) + K ≤ C(a, b) for all a ≤ t < b with both parts of ≥ m episodes, then a
//! candidate s with P(s) + C(s, n−1) + K > P(n) can never be the optimal last start for any
//! prefix n′ ≥ n + m (candidate n beats it there), so it is dropped from n + m on. Pruning is
//! strict (`>`), so tied candidates survive and the pruned answer equals the unpruned one,
//! including the tie rule. A relative slack of 1e-10 on the test guards against rounding. The
//! condition holds with K = 0 for the L2 cost and for any cost that never increases when an
//! interval is split; it does **not** hold in general for a matrix with `inf` entries or for
//! the Σ-GIRL cost (use [`Pruning::None`] there, or a K known to bound the violation).

use serde::{Deserialize, Serialize};

use super::cache::CostCache;
use super::{segmentation_from_starts, Regime, Segmentation, NONE};
use crate::base::nonfinite;
use crate::cost::IntervalCost;
use crate::error::{Error, Result};

/// Whether and how [`pelt`] prunes candidates.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub enum Pruning {
    /// Plain optimal partitioning: O(T²) interval costs.
    None,
    /// PELT with the constant K of C(a, t) + C(t+1, b) + K ≤ C(a, b).
    Pelt { constant: f64 },
}

/// How a penalized search was obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PenalizedDiagnostics {
    /// Interval costs evaluated by the search (plus `refits` for the final regimes' solutions).
    pub intervals_evaluated: u64,
    /// Interval costs the unpruned search evaluates on the same input.
    pub intervals_unpruned: u64,
    /// 1 − evaluated / unpruned (0 without pruning).
    pub pruned_fraction: f64,
    /// Interval fits repeated at the end to attach solutions to the chosen regimes.
    pub refits: u64,
}

/// The optimum of the penalized problem.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct PenalizedResult<S> {
    /// β.
    pub penalty: f64,
    /// `None` when no segmentation into allowed regimes exists (e.g. T < min_len).
    pub segmentation: Option<Segmentation<S>>,
    /// P(T) = Σ C + β·k, `None` when infeasible.
    pub objective: Option<f64>,
    pub diagnostics: PenalizedDiagnostics,
}

/// β must be finite: [`Error::Setting`] `penalty` otherwise.
pub(crate) fn check_penalty(penalty: f64) -> Result<()> {
    if penalty.is_finite() {
        Ok(())
    } else {
        Err(Error::setting("penalty", penalty, "a finite β or `auto`"))
    }
}

/// Regime starts from OP back pointers (`starts[n]` = start of the last regime of 0..n).
fn backtrack(starts: &[usize], episodes: usize) -> Option<Vec<usize>> {
    let mut out = Vec::new();
    let mut n = episodes;
    while n > 0 {
        let s = starts[n];
        if s == NONE {
            return None;
        }
        out.push(s);
        n = s;
    }
    out.reverse();
    (!out.is_empty()).then_some(out)
}

/// The OP table over a cost cache, extendable by one column (the engine's penalized search
/// with a fixed β: O(T) per new episode, no cost evaluations beyond the cache's).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OpTable {
    penalty: f64,
    min_len: usize,
    /// `objective[n]` = P(n), n = 0..=T.
    #[serde(with = "nonfinite::vec")]
    objective: Vec<f64>,
    /// `starts[n]` = first episode of the last regime of the optimum of P(n).
    starts: Vec<usize>,
    candidates: u64,
}

impl OpTable {
    /// An empty table for penalty β and regimes of ≥ `min_len` episodes.
    pub fn new(penalty: f64, min_len: usize) -> Result<Self> {
        check_penalty(penalty)?;
        Ok(OpTable {
            penalty,
            min_len,
            objective: vec![0.0],
            starts: vec![NONE],
            candidates: 0,
        })
    }

    /// The whole table over a cache.
    pub fn build<S: Clone>(cache: &CostCache<S>, penalty: f64) -> Result<Self> {
        let mut op = Self::new(penalty, cache.min_len())?;
        while op.episodes() < cache.episodes() {
            op.extend(cache)?;
        }
        Ok(op)
    }

    /// Episodes covered.
    pub fn episodes(&self) -> usize {
        self.objective.len() - 1
    }

    /// Reserves room for `episodes` more columns.
    pub fn reserve(&mut self, episodes: usize) {
        self.objective.reserve(episodes);
        self.starts.reserve(episodes);
    }

    /// Adds P(n) for n = episodes + 1 from the cache's column n − 1.
    pub fn extend<S: Clone>(&mut self, cache: &CostCache<S>) -> Result<()> {
        let n = self.episodes() + 1;
        if cache.episodes() < n || cache.min_len() != self.min_len {
            return Err(Error::Invalid(format!(
                "OP column {n} needs a cache of ≥ {n} episodes with min_len {}",
                self.min_len
            )));
        }
        let column = cache.column(n - 1);
        let (mut best, mut arg) = (f64::INFINITY, NONE);
        if n >= self.min_len {
            let last = n - self.min_len;
            for (s, (&p, &c)) in self.objective[..=last]
                .iter()
                .zip(&column[..=last])
                .enumerate()
            {
                let candidate = p + c + self.penalty;
                if candidate < best {
                    best = candidate;
                    arg = s;
                }
            }
            self.candidates += (last + 1) as u64;
        }
        self.objective.push(best);
        self.starts.push(arg);
        Ok(())
    }

    /// The optimum of the prefix covered, solutions looked up in the cache.
    pub fn result<S: Clone>(&self, cache: &CostCache<S>) -> Result<PenalizedResult<S>> {
        let t = self.episodes();
        let segmentation = match backtrack(&self.starts, t) {
            Some(starts) => Some(segmentation_from_starts(cache, &starts, t)?),
            None => None,
        };
        Ok(PenalizedResult {
            penalty: self.penalty,
            objective: segmentation.as_ref().map(|_| self.objective[t]),
            segmentation,
            diagnostics: PenalizedDiagnostics {
                intervals_evaluated: 0,
                intervals_unpruned: self.candidates,
                pruned_fraction: 0.0,
                refits: 0,
            },
        })
    }

    /// (number of regimes, Σ C) of the optimum, without touching solutions; `None` if
    /// infeasible.
    pub fn optimum_summary<S: Clone>(&self, cache: &CostCache<S>) -> Option<(usize, f64)> {
        let t = self.episodes();
        let starts = backtrack(&self.starts, t)?;
        let mut total = 0.0;
        for (i, &start) in starts.iter().enumerate() {
            let end = starts.get(i + 1).map_or(t, |&s| s) - 1;
            total += cache.cost(start, end);
        }
        Some((starts.len(), total))
    }

    /// Bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.objective.capacity() * 8 + self.starts.capacity() * 8
    }
}

struct Candidate {
    start: usize,
    /// First prefix length n at which this candidate is no longer considered.
    dead_from: usize,
    cost: f64,
}

/// Optimal partitioning straight on a cost, evaluating only the intervals it needs (all of
/// them without pruning, fewer with PELT); the final regimes are fitted once more for their
/// solutions.
pub fn pelt<C: IntervalCost>(
    cost: &C,
    penalty: f64,
    min_len: usize,
    pruning: Pruning,
) -> Result<PenalizedResult<C::Solution>> {
    check_penalty(penalty)?;
    if min_len == 0 {
        return Err(Error::setting("min_len", min_len, "≥ 1 episode"));
    }
    let constant = match pruning {
        Pruning::None => None,
        Pruning::Pelt { constant } if constant.is_finite() && constant >= 0.0 => Some(constant),
        Pruning::Pelt { constant } => {
            return Err(Error::setting(
                "pelt_constant",
                constant,
                "a finite number ≥ 0",
            ))
        }
    };
    let t = cost.episodes();
    let m = min_len;
    let mut objective = vec![f64::INFINITY; t + 1];
    objective[0] = 0.0;
    let mut starts = vec![NONE; t + 1];
    let mut candidates: Vec<Candidate> = Vec::new();
    let (mut evaluated, mut unpruned, mut finite_starts) = (0u64, 0u64, 0u64);
    for n in 1..=t {
        if n >= m && objective[n - m].is_finite() {
            candidates.push(Candidate {
                start: n - m,
                dead_from: usize::MAX,
                cost: f64::INFINITY,
            });
            finite_starts += 1;
        }
        unpruned += finite_starts;
        let (mut best, mut arg) = (f64::INFINITY, NONE);
        for cand in candidates.iter_mut().filter(|c| c.dead_from > n) {
            let c = cost.fit(cand.start, n - 1)?.cost;
            if c.is_nan() || c == f64::NEG_INFINITY {
                return Err(Error::Degenerate(format!(
                    "interval cost C({}, {}) is {c}; a cost must be finite or +inf",
                    cand.start,
                    n - 1
                )));
            }
            evaluated += 1;
            cand.cost = c;
            let value = objective[cand.start] + c + penalty;
            if value < best {
                best = value;
                arg = cand.start;
            }
        }
        objective[n] = best;
        starts[n] = arg;
        if let Some(k) = constant {
            for cand in candidates.iter_mut().filter(|c| c.dead_from > n) {
                let lhs = objective[cand.start] + cand.cost + k;
                let slack = 1e-10 * (objective[cand.start].abs() + cand.cost.abs() + best.abs());
                if lhs > best + slack && cand.dead_from == usize::MAX {
                    cand.dead_from = n + m;
                }
            }
            candidates.retain(|c| c.dead_from > n + 1);
        }
    }
    let mut refits = 0;
    let segmentation = match backtrack(&starts, t) {
        None => None,
        Some(regime_starts) => {
            let mut regimes = Vec::with_capacity(regime_starts.len());
            let mut total = 0.0;
            for (i, &start) in regime_starts.iter().enumerate() {
                let end = regime_starts.get(i + 1).map_or(t, |&s| s) - 1;
                let fit = cost.fit(start, end)?;
                refits += 1;
                total += fit.cost;
                regimes.push(Regime {
                    start,
                    end,
                    cost: fit.cost,
                    solution: fit.solution,
                });
            }
            Some(Segmentation {
                k: regimes.len(),
                change_points: regime_starts[1..].to_vec(),
                regimes,
                total_cost: total,
            })
        }
    };
    Ok(PenalizedResult {
        penalty,
        objective: segmentation.as_ref().map(|_| objective[t]),
        segmentation,
        diagnostics: PenalizedDiagnostics {
            intervals_evaluated: evaluated,
            intervals_unpruned: unpruned,
            pruned_fraction: if unpruned == 0 {
                0.0
            } else {
                1.0 - evaluated as f64 / unpruned as f64
            },
            refits,
        },
    })
}
