//! Confirmed alarms: the online form of the calibrated penalty ([`super::calibrate`]).
//!
//! After every episode the [`Confirmer`] asks the calibrated question of the whole history so
//! far — is S_T = max_k (F(1) − F(k))/(k − 1) larger than it would be if the episodes were
//! exchangeable? — and keeps a change only when the answer has been "yes, here" for a while:
//!
//! 1. **Significance at α, over every look.** The statistic of each prefix t = 2·min_len..T,
//!    S_t = max_k (F(1, t) − F(k, t))/(k − 1), is computed for the observed order and for B
//!    random permutations of the T episodes seen (permutation b of episode count T draws from
//!    ChaCha8 stream `T·2³² + b` of the seed, so the answer does not depend on the thread count
//!    or on when the confirmer was restored; with `block` > 1 blocks of consecutive episodes
//!    are permuted, keeping year-to-year dependence in the null). A test at α after every
//!    episode would look at the data dozens of times; so the looks are combined by the
//!    standardized max-T of Westfall and Young: at each look the B + 1 paths are standardized
//!    by their mean and standard deviation there, each path's statistic is the maximum of its
//!    standardized values over the looks, and the observed history is *significant* iff
//!    p = #{paths whose maximum ≥ the observed one}/(B + 1) ≤ α. A significant history is
//!    segmented by the penalized search at the calibrated β_α of the last look (the
//!    ⌊α(B + 1)⌋-th largest permuted S_T), as `segment --penalty calibrated` does.
//! 2. **Settled position.** A change point of the calibrated segmentation becomes a *candidate*;
//!    it is **confirmed** — and only then raises a `regime_shift` alarm — once the calibrated
//!    segmentation has had a change point within ±`tolerance` episodes of it after `settle`
//!    consecutive episodes (defaults 3 and 2). A candidate that misses one episode is dropped.
//! 3. **Withdrawal.** A confirmed change is withdrawn (an alarm of kind `withdrawn`, with the
//!    reason) only after `settle` consecutive episodes without a calibrated change point within
//!    ±`tolerance` of it; while it stands its position follows the nearest calibrated change
//!    point (within the tolerance).
//!
//! Under no change and exchangeable episodes, the probability that the test at T is significant
//! is ≤ α for every look up to T together; an alarm additionally needs `settle` consecutive
//! significant tests agreeing on the position. The tests at successive T are not one sequential
//! test, so the per-history false-alarm rate is measured, not assumed (docs/detection.md). The
//! cost per episode is B + 1 cost tables of the history so far (a cost that rebuilds from prefix
//! sums, like the behaviour cost, makes that milliseconds).

use serde::{Deserialize, Serialize};

use super::cache::CostCache;
use super::calibrate::{max_gain_per_regime, CalibrationSettings};
use super::change_interval::{change_intervals, ChangeIntervalSettings};
use super::dynp::DpTable;
use super::events::ChangeKind;
use super::penalized::OpTable;
use crate::base::rng;
use crate::cost::{IncrementalCost, IntervalCost, IntervalFit, NoSolution, Resample};
use crate::error::{Error, Result};

/// Settings of the confirmation rule (module docs).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ConfirmSettings {
    /// Largest number of regimes K of the test statistic and the calibrated segmentation.
    pub max_regimes: usize,
    /// Minimum regime length (episodes).
    pub min_len: usize,
    /// α, B, the seed and the worker threads of the permutation test.
    pub calibration: CalibrationSettings,
    /// Consecutive episodes a change must be significant at (nearly) the same position before
    /// it is confirmed, and missing before a confirmed change is withdrawn (default 3).
    pub settle: usize,
    /// How far (episodes) a change point may move and still count as the same change
    /// (default 2).
    pub tolerance: usize,
    /// Permute blocks of this many consecutive episodes (default 1: whole episodes). Blocks
    /// keep the dependence between neighbouring episodes (a reservoir carries storage from one
    /// year to the next) in the null.
    #[serde(default = "one")]
    pub block: usize,
    /// The change-point interval of each confirmed alarm (within-regime bootstrap of the same
    /// cost, neighbours = the calibrated segmentation's other changes; default 90%, 200
    /// replicates).
    #[serde(default)]
    pub intervals: ChangeIntervalSettings,
}

fn one() -> usize {
    1
}

impl Default for ConfirmSettings {
    fn default() -> Self {
        ConfirmSettings {
            max_regimes: 10,
            min_len: 2,
            // 99 rather than the batch test's 199: the online test runs after every episode,
            // B cost tables each time (docs/detection.md, "Confirmed alarms": latency).
            calibration: CalibrationSettings {
                permutations: 99,
                ..CalibrationSettings::default()
            },
            settle: 3,
            tolerance: 2,
            block: 1,
            intervals: ChangeIntervalSettings::default(),
        }
    }
}

impl ConfirmSettings {
    /// Whether `other` gives the same results (every setting but the worker threads equal).
    pub fn same_results_as(&self, other: &ConfirmSettings) -> bool {
        let strip = |c: &ConfirmSettings| {
            let mut c = c.clone();
            c.calibration.threads = 0;
            c
        };
        strip(self) == strip(other)
    }

    /// Checks K ≥ 1, the minimum length ≥ 1, the calibration and settle ≥ 1.
    pub fn validate(&self) -> Result<()> {
        if self.max_regimes == 0 {
            return Err(Error::setting("max_regimes", 0, "K ≥ 1"));
        }
        if self.min_len == 0 {
            return Err(Error::setting("min_len", 0, "a minimum regime length ≥ 1"));
        }
        if self.block == 0 {
            return Err(Error::setting("block", 0, "blocks of at least 1 episode"));
        }
        if self.settle == 0 {
            return Err(Error::setting(
                "settle",
                0,
                "at least 1 episode for a change to settle",
            ));
        }
        self.intervals.validate()?;
        self.calibration.validate()
    }
}

/// The calibrated test of one episode count T.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ChangeTest {
    /// Episodes tested (T).
    pub episodes: usize,
    /// S_T and the k attaining it.
    pub statistic: f64,
    pub statistic_k: Option<usize>,
    /// Family-wise permutation p-value over every look so far (standardized max-T over t = 2·min_len..T).
    pub p_value: f64,
    /// The single-look permutation p-value of S_T (what `segment --penalty calibrated` reports
    /// for the same episodes, up to the permutations drawn).
    pub pointwise_p_value: f64,
    /// Permutations B.
    pub permutations: usize,
    pub alarm_level: f64,
    /// β_α of the last look: the calibrated penalty of the segmentation.
    pub threshold: f64,
    /// p ≤ α.
    pub significant: bool,
    /// Change points of the calibrated segmentation (empty unless significant).
    pub change_points: Vec<usize>,
}

/// A confirmed change that stands.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ConfirmedChange {
    /// Current position (first episode of the new regime) and its label.
    pub position: usize,
    pub label: String,
    /// Episode at which it was confirmed.
    pub confirmed_at: usize,
    /// Consecutive episodes it has been missing (withdrawn at `settle`).
    pub missing: usize,
}

/// A change significant at α that has not settled yet.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Candidate {
    pub position: usize,
    pub label: String,
    /// Consecutive significant episodes with a change point within the tolerance.
    pub streak: usize,
    /// Episode at which it was first significant.
    pub first_significant: usize,
}

/// A confirmed `regime_shift` alarm: a change confirmed, or a confirmed change withdrawn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct Alarm {
    /// Always `"regime_shift"`.
    pub event: String,
    /// Always `true` (provisional changes are [`super::RegimeShift`] events with
    /// `confirmed: false`).
    pub confirmed: bool,
    /// `appeared` or `withdrawn`.
    pub kind: ChangeKind,
    /// The push that raised the alarm: its position and label.
    pub episode: usize,
    pub label: String,
    /// The change: first episode of the new regime, and its label.
    pub change_point: usize,
    pub change_label: String,
    /// Episode at which the change was first significant.
    pub first_significant: usize,
    /// Plausible positions of the change at the settings' confidence (0-based, inclusive) and
    /// their labels; `None` for a withdrawal.
    pub interval: Option<[usize; 2]>,
    pub interval_labels: Option<[String; 2]>,
    /// The test of this push (the evidence).
    pub evidence: ChangeTest,
    /// Why, in words.
    pub reason: String,
    /// The confirmed change points standing after this alarm.
    pub change_points: Vec<usize>,
}

/// What the confirmer knows after a push.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ConfirmStatus {
    /// The test of this push (`None` while fewer than 2·min_len episodes arrived).
    pub test: Option<ChangeTest>,
    /// Confirmed changes standing, in order of position.
    pub confirmed: Vec<ConfirmedChange>,
    /// Significant changes not settled yet.
    pub candidates: Vec<Candidate>,
    /// The alarms this push raised.
    pub alarms: Vec<Alarm>,
}

/// A cost seen through [`IntervalCost::cost_value`] only: the tests need costs, not
/// solutions.
struct CostOnly<'a, D>(&'a D);

impl<D: IntervalCost> IntervalCost for CostOnly<'_, D> {
    type Solution = NoSolution;

    fn episodes(&self) -> usize {
        self.0.episodes()
    }

    fn fit(&self, u: usize, v: usize) -> Result<IntervalFit<NoSolution>> {
        Ok(IntervalFit {
            cost: self.0.cost_value(u, v)?,
            solution: NoSolution,
        })
    }
}

/// S_t ([`max_gain_per_regime`]) for every prefix t = first..=last of the DP's episodes.
fn gain_path(dp: &DpTable, first: usize, last: usize) -> Vec<f64> {
    (first..=last)
        .map(|t| max_gain_per_regime(dp, t).0)
        .collect()
}

/// The max-T test over looks (Westfall–Young, standardized): `pool[0]` is the observed path,
/// the others the permutations'. At each look j the values are standardized by the pool's mean
/// and standard deviation there, z_ij = (S_ij − mean_j)/sd_j (so that every look counts alike
/// although S grows with t); each path's statistic is M_i = max_j z_ij, and the observed
/// path's family-wise p-value is #{i : M_i ≥ M_0}/(B+1). Returns it and the observed
/// pointwise p at the last look, #{i : S_i,last ≥ S_0,last}/(B+1). (Rank-based min-p would
/// saturate: with B + 1 paths and dozens of looks, many permuted paths reach the smallest
/// rank somewhere.)
fn max_t(pool: &[Vec<f64>]) -> (f64, f64) {
    let n = pool.len();
    let looks = pool[0].len();
    let mut m = vec![f64::NEG_INFINITY; n];
    for j in 0..looks {
        let mean = pool.iter().map(|p| p[j]).sum::<f64>() / n as f64;
        let var = pool.iter().map(|p| (p[j] - mean).powi(2)).sum::<f64>() / n as f64;
        let sd = var.sqrt();
        for (i, p) in pool.iter().enumerate() {
            let z = if sd > 0.0 { (p[j] - mean) / sd } else { 0.0 };
            m[i] = m[i].max(z);
        }
    }
    let m0 = m[0];
    let family = m.iter().filter(|&&x| x >= m0).count() as f64 / n as f64;
    let last0 = pool[0][looks - 1];
    let pointwise = pool.iter().filter(|p| p[looks - 1] >= last0).count() as f64 / n as f64;
    (family, pointwise)
}

fn placeholder_cache() -> CostCache<NoSolution> {
    CostCache::new(1).expect("min_len 1 is valid")
}

fn placeholder_dp() -> DpTable {
    DpTable::new(1, 1).expect("K = 1, min_len 1 are valid")
}

/// The online calibrated test and the confirmation rule over a growing history (module docs).
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Confirmer<D: IncrementalCost + Resample> {
    settings: ConfirmSettings,
    cost: D,
    /// C(u, v) of the observed order (costs only); not serialized, rebuilt from the cost on
    /// restore.
    #[serde(skip, default = "placeholder_cache")]
    cache: CostCache<NoSolution>,
    #[serde(skip, default = "placeholder_dp")]
    dp: DpTable,
    labels: Vec<String>,
    confirmed: Vec<ConfirmedChange>,
    candidates: Vec<Candidate>,
    alarms: Vec<Alarm>,
    last: Option<ChangeTest>,
}

impl<D: IncrementalCost + Resample + Sync> Confirmer<D> {
    /// A confirmer over an empty cost model.
    pub fn new(cost: D, settings: ConfirmSettings) -> Result<Self> {
        settings.validate()?;
        if cost.episodes() != 0 {
            return Err(Error::Invalid(format!(
                "the confirmer starts from an empty cost model; this one has {} episodes",
                cost.episodes()
            )));
        }
        Ok(Confirmer {
            cache: CostCache::new(settings.min_len)?,
            dp: DpTable::new(settings.max_regimes, settings.min_len)?,
            cost,
            settings,
            labels: Vec::new(),
            confirmed: Vec::new(),
            candidates: Vec::new(),
            alarms: Vec::new(),
            last: None,
        })
    }

    /// Adds one episode: the test of the history so far and the alarms it raises.
    pub fn push(&mut self, episode: D::Episode, label: impl Into<String>) -> Result<ConfirmStatus> {
        self.cost.push_episode(episode)?;
        let t = self.cost.episodes();
        self.cache
            .push_column(CostOnly(&self.cost).fit_column(t - 1, self.settings.min_len)?)?;
        self.dp.extend(&self.cache)?;
        self.labels.push(label.into());
        let test = if t >= 2 * self.settings.min_len {
            Some(self.test()?)
        } else {
            None
        };
        let alarms = match &test {
            Some(test) => self.track(test)?,
            None => Vec::new(),
        };
        self.alarms.extend(alarms.iter().cloned());
        self.last = test.clone();
        Ok(ConfirmStatus {
            test,
            confirmed: self.confirmed.clone(),
            candidates: self.candidates.clone(),
            alarms,
        })
    }

    /// The calibrated test of the history so far (module docs, step 1).
    fn test(&self) -> Result<ChangeTest> {
        let cal = &self.settings.calibration;
        let t = self.cache.episodes();
        let first = 2 * self.settings.min_len;
        let (statistic, statistic_k) = max_gain_per_regime(&self.dp, t);
        let b_total = cal.permutations;
        // The path S_first..S_T of the observed order, then of each permutation.
        let observed = gain_path(&self.dp, first, t);
        let nulls: Vec<Result<Vec<f64>>> = crate::base::parallel::map(b_total, cal.threads, |b| {
            let block = self.settings.block;
            let mut blocks: Vec<usize> = (0..t.div_ceil(block)).collect();
            let mut r = rng::stream(cal.seed, ((t as u64) << 32) | b as u64);
            for i in (1..blocks.len()).rev() {
                blocks.swap(i, rng::index(&mut r, i + 1));
            }
            let order: Vec<usize> = blocks
                .iter()
                .flat_map(|&k| k * block..((k + 1) * block).min(t))
                .collect();
            let cost = self.cost.resampled(&order)?;
            let cache = CostCache::from_cost(&CostOnly(&cost), self.settings.min_len)?;
            let dp = DpTable::build(&cache, self.settings.max_regimes)?;
            Ok(gain_path(&dp, first, t))
        });
        let mut pool = vec![observed];
        for n in nulls {
            pool.push(n?);
        }
        let (p_value, pointwise) = max_t(&pool);
        let significant = p_value <= cal.alarm_level;
        // β_α of the last look: the ⌊α(B+1)⌋-th largest S_T of the permutations.
        let mut last: Vec<f64> = pool[1..]
            .iter()
            .map(|p| *p.last().expect("a path"))
            .collect();
        last.sort_by(f64::total_cmp);
        let m = ((cal.alarm_level * (b_total + 1) as f64).floor() as usize).clamp(1, b_total);
        let beta = last[b_total - m].max(0.0);
        let change_points = if significant {
            OpTable::build(&self.cache, beta)?
                .result(&self.cache)?
                .segmentation
                .map(|s| s.change_points)
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        Ok(ChangeTest {
            episodes: t,
            statistic,
            statistic_k,
            p_value,
            pointwise_p_value: pointwise,
            permutations: b_total,
            alarm_level: cal.alarm_level,
            threshold: beta,
            significant,
            change_points,
        })
    }

    /// The confirmation rule (module docs, steps 2 and 3): updates the standing and candidate
    /// changes with the calibrated change points of `test` and returns the alarms raised.
    fn track(&mut self, test: &ChangeTest) -> Result<Vec<Alarm>> {
        let s = &self.settings;
        let episode = test.episodes - 1;
        let cps = &test.change_points;
        let mut used = vec![false; cps.len()];
        let nearest = |pos: usize, used: &[bool]| {
            cps.iter()
                .enumerate()
                .filter(|&(j, &c)| !used[j] && c.abs_diff(pos) <= s.tolerance)
                .min_by_key(|&(_, &c)| (c.abs_diff(pos), c))
                .map(|(j, _)| j)
        };
        let mut alarms = Vec::new();
        let mut withdrawn = Vec::new();
        for (i, c) in self.confirmed.iter_mut().enumerate() {
            match nearest(c.position, &used) {
                Some(j) => {
                    used[j] = true;
                    c.position = cps[j];
                    c.label = self.labels[cps[j]].clone();
                    c.missing = 0;
                }
                None => {
                    c.missing += 1;
                    if c.missing >= s.settle {
                        withdrawn.push(i);
                    }
                }
            }
        }
        for &i in withdrawn.iter().rev() {
            let c = self.confirmed.remove(i);
            let reason = if test.significant {
                format!(
                    "withdrawn: for {} episodes the calibrated segmentation has had no change \
                     within ±{} episodes of it",
                    s.settle, s.tolerance
                )
            } else {
                format!(
                    "withdrawn: for {} episodes the history has not differed significantly from \
                     one regime (now p = {:.3} > α = {})",
                    s.settle, test.p_value, test.alarm_level
                )
            };
            alarms.push((
                c.position,
                c.label,
                c.confirmed_at,
                ChangeKind::Withdrawn,
                reason,
            ));
        }
        let mut candidates = Vec::new();
        for (j, &cp) in cps.iter().enumerate() {
            if used[j] {
                continue;
            }
            let previous = self
                .candidates
                .iter()
                .filter(|c| c.position.abs_diff(cp) <= s.tolerance)
                .min_by_key(|c| (c.position.abs_diff(cp), c.position));
            let (streak, first) = match previous {
                Some(p) => (p.streak + 1, p.first_significant),
                None => (1, episode),
            };
            candidates.push(Candidate {
                position: cp,
                label: self.labels[cp].clone(),
                streak,
                first_significant: first,
            });
        }
        self.candidates = Vec::new();
        for c in candidates {
            if c.streak >= s.settle {
                let reason = format!(
                    "significant at α = {} (p = {:.3}, {} permutations) with a change within ±{} \
                     episodes of it for {} consecutive episodes",
                    test.alarm_level, test.p_value, test.permutations, s.tolerance, c.streak
                );
                self.confirmed.push(ConfirmedChange {
                    position: c.position,
                    label: c.label.clone(),
                    confirmed_at: episode,
                    missing: 0,
                });
                alarms.push((
                    c.position,
                    c.label,
                    c.first_significant,
                    ChangeKind::Appeared,
                    reason,
                ));
            } else {
                self.candidates.push(c);
            }
        }
        self.confirmed.sort_by_key(|c| c.position);
        let standing: Vec<usize> = self.confirmed.iter().map(|c| c.position).collect();
        // Intervals of the changes confirmed now, among the calibrated segmentation's changes.
        let intervals = if alarms.iter().any(|a| a.3 == ChangeKind::Appeared) {
            let t = self.cost.episodes();
            let positions: Vec<usize> = (0..t).collect();
            let cost = &self.cost;
            Some(change_intervals(
                &positions,
                |order: Vec<usize>| cost.resampled(&order),
                cps,
                self.settings.min_len,
                &self.settings.intervals,
            )?)
        } else {
            None
        };
        Ok(alarms
            .into_iter()
            .map(|(position, label, first, kind, reason)| {
                let interval = match (&intervals, kind) {
                    (Some(ci), ChangeKind::Appeared) => cps
                        .iter()
                        .position(|&c| c == position)
                        .and_then(|j| ci.intervals.get(j).copied()),
                    _ => None,
                };
                Alarm {
                    event: "regime_shift".into(),
                    confirmed: true,
                    kind,
                    episode,
                    label: self.labels[episode].clone(),
                    change_point: position,
                    change_label: label,
                    first_significant: first,
                    interval_labels: interval
                        .map(|[lo, hi]| [self.labels[lo].clone(), self.labels[hi].clone()]),
                    interval,
                    evidence: test.clone(),
                    reason,
                    change_points: standing.clone(),
                }
            })
            .collect())
    }

    /// Every alarm so far, in order.
    pub fn alarms(&self) -> &[Alarm] {
        &self.alarms
    }

    /// The confirmed changes standing, in order of position.
    pub fn confirmed(&self) -> &[ConfirmedChange] {
        &self.confirmed
    }

    /// The test of the last push.
    pub fn last_test(&self) -> Option<&ChangeTest> {
        self.last.as_ref()
    }

    /// The settings.
    pub fn settings(&self) -> &ConfirmSettings {
        &self.settings
    }

    /// Episodes pushed.
    pub fn episodes(&self) -> usize {
        self.labels.len()
    }

    /// The cost model (its episodes, for intervals of the confirmed changes).
    pub fn cost(&self) -> &D {
        &self.cost
    }

    /// The confirmer's state as JSON (for snapshots).
    pub fn to_json(&self) -> Result<serde_json::Value> {
        serde_json::to_value(self).map_err(|e| Error::Serialize {
            what: "the confirmer".into(),
            detail: e.to_string(),
        })
    }

    /// A confirmer from [`Confirmer::to_json`] output; `name` names the source in errors.
    pub fn from_json(name: &std::path::Path, value: serde_json::Value) -> Result<Self> {
        let mut c: Self = serde_json::from_value(value).map_err(|e| Error::Snapshot {
            what: format!("{}, field `confirmer`", name.display()),
            detail: e.to_string(),
        })?;
        c.settings.validate().map_err(|e| Error::Snapshot {
            what: format!("{}, field `confirmer.settings`", name.display()),
            detail: e.to_string(),
        })?;
        if c.cost.episodes() != c.labels.len() {
            return Err(Error::Snapshot {
                what: format!("{}, field `confirmer`", name.display()),
                detail: "inconsistent snapshot: the cost model and the labels cover different \
                         numbers of episodes"
                    .into(),
            });
        }
        c.cache = CostCache::from_cost(&CostOnly(&c.cost), c.settings.min_len)?;
        c.dp = DpTable::build(&c.cache, c.settings.max_regimes)?;
        Ok(c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cost::l2::L2Cost;

    fn normals(n: usize, seed: u64, mean: f64) -> Vec<f64> {
        let mut r = rng::seeded(seed);
        (0..n)
            .map(|_| mean + rng::standard_normal(&mut r))
            .collect()
    }

    fn settings(threads: usize) -> ConfirmSettings {
        ConfirmSettings {
            max_regimes: 4,
            min_len: 2,
            calibration: CalibrationSettings {
                permutations: 99,
                threads,
                ..CalibrationSettings::default()
            },
            ..ConfirmSettings::default()
        }
    }

    fn run(values: &[f64], threads: usize) -> Confirmer<L2Cost> {
        let mut c = Confirmer::new(L2Cost::new(1).unwrap(), settings(threads)).unwrap();
        for (i, &x) in values.iter().enumerate() {
            c.push(vec![x], format!("t{i}")).unwrap();
        }
        c
    }

    #[test]
    fn a_clear_shift_is_confirmed_once_near_its_position_and_soon() {
        let mut x = normals(20, 7, 0.0);
        x.extend(normals(20, 8, 3.0));
        let c = run(&x, 1);
        let appeared: Vec<&Alarm> = c
            .alarms()
            .iter()
            .filter(|a| a.kind == ChangeKind::Appeared)
            .collect();
        assert_eq!(appeared.len(), 1, "{:#?}", c.alarms());
        let a = appeared[0];
        assert!(a.change_point.abs_diff(20) <= 2, "{a:?}");
        assert!(a.episode < 20 + 8, "confirmed late: {a:?}");
        assert!(a.evidence.significant && a.evidence.p_value <= 0.05);
        assert!(a.evidence.pointwise_p_value <= a.evidence.p_value);
        assert!(c.alarms().iter().all(|a| a.kind != ChangeKind::Withdrawn));
        assert_eq!(c.confirmed().len(), 1);
        // the same alarms whatever the thread count
        assert_eq!(run(&x, 2).alarms(), c.alarms());
    }

    #[test]
    fn change_free_signals_rarely_raise_an_alarm() {
        // 30 change-free signals of 30 values; measured: see docs/detection.md. A per-history
        // false-alarm rate of 0.05 gives ≥ 5 of 30 with probability 6%; ≥ 7 would be 0.3%.
        let alarms = (0..30)
            .filter(|&s| !run(&normals(30, 4000 + s, 0.0), 1).alarms().is_empty())
            .count();
        assert!(
            alarms <= 6,
            "{alarms} of 30 change-free signals raised an alarm"
        );
    }

    #[test]
    fn snapshot_and_restore_keep_the_calibration_state() {
        let mut x = normals(15, 17, 0.0);
        x.extend(normals(15, 18, 3.0));
        let whole = run(&x, 1);
        let half = run(&x[..16], 1);
        let text = half.to_json().unwrap();
        let mut restored =
            Confirmer::<L2Cost>::from_json(std::path::Path::new("snap"), text).unwrap();
        for (i, &v) in x.iter().enumerate().skip(16) {
            restored.push(vec![v], format!("t{i}")).unwrap();
        }
        assert_eq!(restored.alarms(), whole.alarms());
        assert_eq!(restored.confirmed(), whole.confirmed());
        assert_eq!(restored.last_test(), whole.last_test());
    }

    #[test]
    fn the_max_t_over_looks_ranks_the_observed_path_among_the_permutations() {
        // observed path extreme at one look only, the permutations never: p = 1/(B+1)
        let pool = vec![
            vec![0.0, 9.0, 0.0],
            vec![1.0, 1.0, 1.0],
            vec![1.0, 2.0, 1.0],
            vec![1.0, 1.0, 1.0],
        ];
        let (p, last) = max_t(&pool);
        assert_eq!(p, 0.25);
        assert_eq!(last, 1.0); // 0.0 at the last look: every value is ≥ it
                               // an observed path that is never extreme has family-wise p = 1
        let pool = vec![vec![0.0, 0.0], vec![1.0, 1.0], vec![2.0, 2.0]];
        assert_eq!(max_t(&pool).0, 1.0);
    }
}
