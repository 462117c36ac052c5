//! How sure we are of *where* a change happened: an interval of plausible positions for each
//! change point of a segmentation (the within-regime bootstrap of a change location).
//!
//! Take change j at position c of a segmentation, with neighbours a (the previous change point,
//! or 0) and b (the next one, or T). Conditional on the other changes, episodes a..b−1 hold one
//! change, at c. Replicate r draws, with replacement, c − a episodes from a..c−1 and b − c
//! episodes from c..b−1 (each regime resampled within itself, so the replicate has a change at
//! c − a by construction but the *evidence* for it is as noisy as the data's), puts the left draw
//! before the right one, builds the cost on those n = b − a episodes and finds the best single
//! split again:
//!
//! ```text
//! τ*_r = argmin_{τ = m..n−m} C(0, τ−1) + C(τ, n−1)      (m = min_len, ties: the earliest τ)
//! ĉ_r  = a + τ*_r
//! ```
//!
//! The interval at confidence 1 − α is the percentile interval of ĉ_1..ĉ_B (the same
//! interpolated quantile as [`crate::fit::uncertainty`]), rounded outward to whole episodes:
//!
//! ```text
//! [ ⌊q_{α/2}(ĉ)⌋,  ⌈q_{1−α/2}(ĉ)⌉ ]            0-based episode indices, both inclusive
//! ```
//!
//! A change is the first episode of the new regime, so [lo, hi] says "the new regime started
//! somewhere in episodes lo..=hi". The interval is *not* forced to contain c: it reports what
//! the bootstrap gives (on strong changes it does; when the data barely support a change the
//! replicates scatter and the interval is wide, which is the honest answer).
//!
//! Only the 2·(n − 2m + 1) intervals a replicate's split needs are fitted (through
//! [`IntervalCost::fit`], not a full cost table). Intervals with cost `+inf` ("not allowed")
//! are skipped in the argmin; a replicate with no allowed split keeps c. A replicate whose cost
//! cannot be built or fitted (an error of the cost on a degenerate draw) is counted in `failed`
//! and left out; a change all of whose replicates fail is an error.
//!
//! Replicate r of change j draws from ChaCha8 stream r of seed `seed + 1_000_003·j` (as
//! [`crate::fit::uncertainty::bootstrap_regimes`] separates regimes), and the replicates of all
//! changes run on [`crate::base::parallel::map`], so the result does not depend on the thread count.
//! As in [`super::calibrate`], the search never looks inside the cost: the caller says how to
//! build one from episodes in a given order.
//!
//! What it cannot do: it is conditional on the other change points (each change is located
//! within its neighbours' span, so it says nothing about whether the number of changes is
//! right, and two nearby changes are not located jointly), and the bootstrap of an argmin is a
//! known-imperfect approximation (measured coverage: docs/detection.md, "Change-point
//! intervals").

use serde::{Deserialize, Serialize};

use crate::base::rng;
use crate::cost::IntervalCost;
use crate::error::{Error, Result};

/// Settings of the change-point intervals.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ChangeIntervalSettings {
    /// Confidence level 1 − α of the intervals (default 0.9).
    pub confidence: f64,
    /// Bootstrap replicates B per change point (default 200).
    pub replicates: usize,
    /// Seed of the resampling (default 1).
    pub seed: u64,
    /// Worker threads over replicates (0 = all cores). Changes no value.
    #[serde(default)]
    pub threads: usize,
}

impl Default for ChangeIntervalSettings {
    fn default() -> Self {
        ChangeIntervalSettings {
            confidence: 0.9,
            replicates: 200,
            seed: 1,
            threads: 0,
        }
    }
}

impl ChangeIntervalSettings {
    /// Checks 0 < confidence < 1 and B ≥ 10.
    pub fn validate(&self) -> Result<()> {
        if !(self.confidence > 0.0 && self.confidence < 1.0) {
            return Err(Error::setting(
                "confidence",
                self.confidence,
                "a level strictly between 0 and 1 (e.g. 0.9)",
            ));
        }
        if self.replicates < 10 {
            return Err(Error::setting(
                "replicates",
                self.replicates,
                "at least 10 bootstrap replicates",
            ));
        }
        Ok(())
    }
}

/// The change-point intervals of one segmentation, with how they were obtained.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ChangeIntervals {
    /// `"within-regime bootstrap"`.
    pub method: String,
    pub confidence: f64,
    /// Replicates asked for per change point.
    pub replicates: usize,
    pub seed: u64,
    /// [lo, hi] per change point (0-based episodes, inclusive), in change-point order.
    pub intervals: Vec<[usize; 2]>,
    /// Replicates left out (their cost failed), per change point.
    pub failed: Vec<usize>,
}

impl ChangeIntervals {
    /// Whether interval j contains position `c`.
    pub fn covers(&self, j: usize, c: usize) -> bool {
        self.intervals
            .get(j)
            .is_some_and(|&[lo, hi]| lo <= c && c <= hi)
    }
}

/// The best single split of a cost over `n` episodes: the τ in `min_len..=n − min_len`
/// minimising C(0, τ−1) + C(τ, n−1) (ties: the earliest), `None` when no split is allowed.
fn best_split<C: IntervalCost>(cost: &C, min_len: usize) -> Result<Option<usize>> {
    let n = cost.episodes();
    let mut best: Option<(f64, usize)> = None;
    if n < 2 * min_len {
        return Ok(None);
    }
    for tau in min_len..=n - min_len {
        let left = cost.fit(0, tau - 1)?.cost;
        if left == f64::INFINITY {
            continue;
        }
        let right = cost.fit(tau, n - 1)?.cost;
        let total = left + right;
        if total.is_nan() || total == f64::NEG_INFINITY {
            return Err(Error::Degenerate(format!(
                "the split at {tau} of {n} resampled episodes has cost {total}"
            )));
        }
        if total < f64::INFINITY && best.is_none_or(|(b, _)| total < b) {
            best = Some((total, tau));
        }
    }
    Ok(best.map(|(_, tau)| tau))
}

/// Intervals of plausible positions for each of `change_points` (module docs) of a segmentation
/// of `episodes` into regimes of at least `min_len` episodes. `make_cost` builds the interval
/// cost of episodes in a given order.
pub fn change_intervals<E, C>(
    episodes: &[E],
    make_cost: impl Fn(Vec<E>) -> Result<C> + Sync,
    change_points: &[usize],
    min_len: usize,
    settings: &ChangeIntervalSettings,
) -> Result<ChangeIntervals>
where
    E: Clone + Sync,
    C: IntervalCost,
{
    settings.validate()?;
    if min_len == 0 {
        return Err(Error::setting("min_len", min_len, "≥ 1 episode"));
    }
    let t = episodes.len();
    // (a, c, b) of every change.
    let mut spans = Vec::with_capacity(change_points.len());
    for (j, &c) in change_points.iter().enumerate() {
        let a = if j == 0 { 0 } else { change_points[j - 1] };
        let b = change_points.get(j + 1).copied().unwrap_or(t);
        if !(a + min_len <= c && c + min_len <= b && b <= t) {
            return Err(Error::Invalid(format!(
                "change point {c} (number {}) of {change_points:?} does not leave regimes of at \
                 least {min_len} episodes within the {t} episodes",
                j + 1
            )));
        }
        spans.push((a, c, b));
    }
    let reps = settings.replicates;
    // One item per (change, replicate): all changes share the workers.
    let positions: Vec<Option<usize>> =
        crate::base::parallel::map(spans.len() * reps, settings.threads, |i| {
            let (j, r) = (i / reps, i % reps);
            let (a, c, b) = spans[j];
            let mut rng = rng::stream(settings.seed.wrapping_add(1_000_003 * j as u64), r as u64);
            let mut draw = Vec::with_capacity(b - a);
            for _ in a..c {
                draw.push(episodes[a + rng::index(&mut rng, c - a)].clone());
            }
            for _ in c..b {
                draw.push(episodes[c + rng::index(&mut rng, b - c)].clone());
            }
            let cost = make_cost(draw).ok()?;
            match best_split(&cost, min_len) {
                Ok(Some(tau)) => Some(a + tau),
                Ok(None) => Some(c),
                Err(_) => None,
            }
        });
    let alpha = 1.0 - settings.confidence;
    let mut intervals = Vec::with_capacity(spans.len());
    let mut failed = Vec::with_capacity(spans.len());
    for (j, chunk) in positions.chunks(reps.max(1)).enumerate() {
        let mut xs: Vec<f64> = chunk.iter().flatten().map(|&p| p as f64).collect();
        failed.push(reps - xs.len());
        if xs.is_empty() {
            return Err(Error::Degenerate(format!(
                "every one of the {reps} bootstrap replicates of change point {} failed to fit \
                 its cost",
                spans[j].1
            )));
        }
        xs.sort_by(f64::total_cmp);
        let lo = crate::base::stats::quantile(&xs, alpha / 2.0).floor() as usize;
        let hi = crate::base::stats::quantile(&xs, 1.0 - alpha / 2.0).ceil() as usize;
        intervals.push([lo, hi]);
    }
    Ok(ChangeIntervals {
        method: "within-regime bootstrap".into(),
        confidence: settings.confidence,
        replicates: reps,
        seed: settings.seed,
        intervals,
        failed,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::l2::L2Cost;

    /// n₁ values of N(0, 1) then n₂ of N(shift, 1).
    fn shifted(n1: usize, n2: usize, shift: f64, seed: u64) -> Vec<f64> {
        let mut r = rng::seeded(seed);
        (0..n1 + n2)
            .map(|i| rng::standard_normal(&mut r) + if i >= n1 { shift } else { 0.0 })
            .collect()
    }

    fn l2(values: Vec<f64>) -> Result<L2Cost> {
        L2Cost::from_scalars(&values)
    }

    #[test]
    fn the_best_split_is_the_brute_force_argmin_with_ties_to_the_earliest() {
        let xs = shifted(12, 9, 2.0, 4);
        let cost = l2(xs.clone()).unwrap();
        let n = xs.len();
        let sse = |s: &[f64]| {
            let m = s.iter().sum::<f64>() / s.len() as f64;
            s.iter().map(|x| (x - m).powi(2)).sum::<f64>()
        };
        let by_hand = (3..=n - 3)
            .min_by(|&p, &q| {
                (sse(&xs[..p]) + sse(&xs[p..])).total_cmp(&(sse(&xs[..q]) + sse(&xs[q..])))
            })
            .unwrap();
        assert_eq!(best_split(&cost, 3).unwrap(), Some(by_hand));
        // A constant signal: every split ties, the earliest wins.
        let flat = l2(vec![1.0; 10]).unwrap();
        assert_eq!(best_split(&flat, 2).unwrap(), Some(2));
        assert_eq!(best_split(&flat, 6).unwrap(), None);
    }

    #[test]
    fn bad_settings_and_change_points_are_refused() {
        let xs = shifted(30, 30, 3.0, 1);
        let run = |cps: &[usize], m: usize, s: &ChangeIntervalSettings| {
            change_intervals(&xs, l2, cps, m, s)
        };
        let ok = ChangeIntervalSettings::default();
        for (s, name) in [
            (
                ChangeIntervalSettings {
                    confidence: 1.0,
                    ..ok.clone()
                },
                "confidence",
            ),
            (
                ChangeIntervalSettings {
                    confidence: f64::NAN,
                    ..ok.clone()
                },
                "confidence",
            ),
            (
                ChangeIntervalSettings {
                    replicates: 9,
                    ..ok.clone()
                },
                "replicates",
            ),
        ] {
            match run(&[30], 2, &s) {
                Err(Error::Setting { name: n, .. }) => assert_eq!(n, name),
                other => panic!("{name}: {other:?}"),
            }
        }
        assert!(matches!(run(&[30], 0, &ok), Err(Error::Setting { .. })));
        for cps in [&[1usize][..], &[59], &[60], &[30, 31], &[40, 30]] {
            assert!(
                matches!(run(cps, 2, &ok), Err(Error::Invalid(_))),
                "{cps:?}"
            );
        }
        // No change points: nothing to locate.
        assert!(run(&[], 2, &ok).unwrap().intervals.is_empty());
    }

    #[test]
    fn a_strong_shift_is_located_within_a_few_episodes() {
        let xs = shifted(30, 30, 3.0, 11);
        let ci = change_intervals(&xs, l2, &[30], 2, &ChangeIntervalSettings::default()).unwrap();
        let [lo, hi] = ci.intervals[0];
        assert!(ci.covers(0, 30), "{lo}..={hi}");
        assert!(lo >= 27 && hi <= 33, "{lo}..={hi}");
        assert_eq!(ci.failed, vec![0]);
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count_and_repeat_per_seed() {
        let xs = shifted(20, 25, 1.0, 3);
        let ys: Vec<f64> = xs.iter().chain(&shifted(15, 0, 0.0, 9)).copied().collect();
        let with = |threads: usize, seed: u64| {
            let s = ChangeIntervalSettings {
                threads,
                seed,
                replicates: 60,
                ..Default::default()
            };
            change_intervals(&ys, l2, &[20, 45], 3, &s).unwrap()
        };
        let one = with(1, 5);
        assert_eq!(one, with(2, 5));
        assert_eq!(one, with(7, 5));
        assert_eq!(one.intervals.len(), 2);
        // Another seed resamples differently (a 1σ change is not located exactly).
        let wide = |c: &ChangeIntervals| c.intervals.iter().any(|[lo, hi]| hi > lo);
        assert!(wide(&one), "{:?}", one.intervals);
    }
}
