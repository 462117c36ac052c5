//! The contract every registered interval cost keeps (`regimewatch::cost::registry::COSTS`),
//! checked by one suite over all of them (as skchange tests all its costs): values are finite
//! or +∞ (never NaN or −∞) for every interval a search may ask, `cost_value` is `fit`'s cost,
//! a column is its intervals' fits, a model grown one episode at a time equals the model built
//! at once, a resampled model equals the model built on the reordered episodes, a snapshot
//! round trip changes no bit, and the worker-thread count changes no value.
//!
//! A cost added to the registry without a history here fails `every_registered_cost_keeps_the_contract`.

use regimewatch::cost::l2::L2Cost;
use regimewatch::cost::matrix::MatrixCost;
use regimewatch::cost::registry::{CostKind, EpisodeCostSettings, COSTS};
use regimewatch::cost::{IncrementalCost, IntervalCost, IntervalFit, RegimeSolution, Resample};
use regimewatch::data::Episode;
use regimewatch::fit::IrlSettings;
use regimewatch::testkit::lqg::Lqg;
use serde::de::DeserializeOwned;
use serde::Serialize;

/// 6 LQG episodes optimal for ω = (0.8, 0.2), then 6 for ω = (0.2, 0.8).
fn episodes() -> (Vec<Episode>, f64) {
    let lqg = Lqg::scalar();
    let mut out = Vec::new();
    let mut gamma = 0.0;
    for (i, w) in [[0.8, 0.2], [0.2, 0.8]].iter().enumerate() {
        let k = lqg.optimal_gain(w).unwrap();
        let d = lqg.simulate(&k, 6, 40 + i as u64);
        gamma = d.gamma;
        out.extend(d.episodes);
    }
    (out, gamma)
}

/// A 2-d signal with a mean shift, one row per episode.
fn signal() -> Vec<Vec<f64>> {
    (0..12)
        .map(|i| {
            let x = ((i * 7919) % 13) as f64 / 13.0;
            vec![x + if i >= 6 { 2.0 } else { 0.0 }, 0.5 * x - 1.0]
        })
        .collect()
}

/// The bits of a fit: cost and solution JSON.
fn bits<S: Serialize>(f: &IntervalFit<S>) -> (u64, String) {
    (
        f.cost.to_bits(),
        serde_json::to_string(&f.solution).unwrap(),
    )
}

fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-12 * a.abs().max(b.abs()).max(1.0)
}

/// Every interval `(u, v)` of a history of `t` episodes with at least `min_len` episodes.
fn intervals(t: usize, min_len: usize) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for v in 0..t {
        for u in 0..=v {
            if v + 1 - u >= min_len {
                out.push((u, v));
            }
        }
    }
    out
}

/// The contract of a cost that grows by episodes: `make(episodes)` builds it at once, `empty`
/// is the model before any push.
fn incremental_contract<C>(
    name: &str,
    empty: C,
    make: impl Fn(Vec<C::Episode>) -> C,
    history: Vec<C::Episode>,
    min_len: usize,
) where
    C: IncrementalCost + Clone,
    C::Episode: Clone,
    C::Solution: RegimeSolution + Serialize + DeserializeOwned,
{
    let whole = make(history.clone());
    let t = whole.episodes();
    assert_eq!(t, history.len(), "{name}: episodes()");
    // finiteness, cost_value, columns
    let mut finite = 0;
    for (u, v) in intervals(t, min_len) {
        let f = whole.fit(u, v).unwrap();
        assert!(
            f.cost.is_finite() || f.cost == f64::INFINITY,
            "{name}: C({u}, {v}) = {}",
            f.cost
        );
        finite += usize::from(f.cost.is_finite());
        let value = whole.cost_value(u, v).unwrap();
        assert!(
            close(value, f.cost),
            "{name}: cost_value({u}, {v}) = {value}, fit {}",
            f.cost
        );
    }
    assert!(
        finite > 0,
        "{name}: no interval of ≥ {min_len} episodes has a finite cost"
    );
    for v in 0..t {
        let col = whole.fit_column(v, min_len).unwrap();
        let expected: Vec<_> = (0..col.len())
            .map(|u| bits(&whole.fit(u, v).unwrap()))
            .collect();
        assert_eq!(
            col.len(),
            (v + 2).saturating_sub(min_len),
            "{name}: column {v} length"
        );
        assert_eq!(
            col.iter().map(bits).collect::<Vec<_>>(),
            expected,
            "{name}: column {v}"
        );
    }
    // incremental = batch, column by column
    let mut grown = empty;
    for (i, e) in history.iter().enumerate() {
        grown.push_episode(e.clone()).unwrap();
        let col = grown.new_column(min_len).unwrap();
        let batch = make(history[..=i].to_vec()).fit_column(i, min_len).unwrap();
        assert_eq!(
            col.iter().map(bits).collect::<Vec<_>>(),
            batch.iter().map(bits).collect::<Vec<_>>(),
            "{name}: the column after push {i}"
        );
    }
    // snapshot round trip: no bit changes, and the restored model keeps growing alike
    let text = serde_json::to_string(&grown).unwrap();
    let restored: C = serde_json::from_str(&text).unwrap();
    for (u, v) in intervals(t, min_len) {
        assert_eq!(
            bits(&restored.fit(u, v).unwrap()),
            bits(&whole.fit(u, v).unwrap()),
            "{name}: C({u}, {v}) after a snapshot round trip"
        );
    }
    assert_eq!(
        serde_json::to_string(&restored).unwrap(),
        text,
        "{name}: snapshot text"
    );
}

/// `resampled(order)` equals the model built on the episodes in that order.
fn resample_contract<C>(
    name: &str,
    make: impl Fn(Vec<C::Episode>) -> C,
    history: Vec<C::Episode>,
    min_len: usize,
) where
    C: IncrementalCost + Resample,
    C::Episode: Clone,
{
    let whole = make(history.clone());
    let order: Vec<usize> = vec![3, 3, 0, 11, 5, 7, 7, 1, 10, 2];
    let resampled = whole.resampled(&order).unwrap();
    let direct = make(order.iter().map(|&i| history[i].clone()).collect());
    assert_eq!(
        resampled.episodes(),
        order.len(),
        "{name}: resampled episodes()"
    );
    for (u, v) in intervals(order.len(), min_len) {
        let (a, b) = (
            resampled.fit(u, v).unwrap().cost,
            direct.fit(u, v).unwrap().cost,
        );
        assert!(
            close(a, b),
            "{name}: resampled C({u}, {v}) = {a}, built {b}"
        );
    }
    assert!(
        whole.resampled(&[0, 12]).is_err(),
        "{name}: an episode outside the history"
    );
}

#[test]
fn every_registered_cost_keeps_the_contract() {
    let (history, gamma) = episodes();
    for entry in COSTS {
        let name = entry.kind.name();
        match entry.kind {
            CostKind::Paper | CostKind::Behaviour => {
                // the Σ-GIRL cost needs 2 episodes under an estimated covariance
                let min_len = if entry.kind == CostKind::Paper { 2 } else { 1 };
                let settings = |threads| {
                    EpisodeCostSettings::new(entry.kind, gamma, IrlSettings::default(), threads)
                };
                let s1 = settings(1);
                incremental_contract(
                    name,
                    s1.empty().unwrap(),
                    |e| s1.build(e).unwrap(),
                    history.clone(),
                    min_len,
                );
                resample_contract(name, |e| s1.build(e).unwrap(), history.clone(), min_len);
                // the thread count changes no value
                let (one, two) = (
                    s1.build(history.clone()).unwrap(),
                    settings(2).build(history.clone()).unwrap(),
                );
                for v in 0..history.len() {
                    assert_eq!(
                        one.fit_column(v, min_len)
                            .unwrap()
                            .iter()
                            .map(bits)
                            .collect::<Vec<_>>(),
                        two.fit_column(v, min_len)
                            .unwrap()
                            .iter()
                            .map(bits)
                            .collect::<Vec<_>>(),
                        "{name}: column {v} on 1 and 2 threads"
                    );
                }
                assert_eq!(one.kind(), entry.kind);
            }
            CostKind::L2 => {
                let rows = signal();
                incremental_contract(
                    name,
                    L2Cost::new(2).unwrap(),
                    |r| L2Cost::from_rows(&r).unwrap(),
                    rows.clone(),
                    1,
                );
                resample_contract(name, |r| L2Cost::from_rows(&r).unwrap(), rows, 1);
            }
            CostKind::Matrix => {
                // the L2 cost of the signal as a matrix, pushed column by column
                let l2 = L2Cost::from_rows(&signal()).unwrap();
                let t = l2.episodes();
                let columns: Vec<Vec<f64>> = (0..t)
                    .map(|v| (0..=v).map(|u| l2.fit(u, v).unwrap().cost).collect())
                    .collect();
                let make = |cols: Vec<Vec<f64>>| {
                    let mut m = MatrixCost::from_rows(&[]).unwrap();
                    for c in cols {
                        m.push_episode(c).unwrap();
                    }
                    m
                };
                incremental_contract(name, make(Vec::new()), make, columns.clone(), 1);
                assert!(!entry.resamples, "a matrix has no episodes to resample");
                let m = make(columns);
                for (u, v) in intervals(t, 1) {
                    assert_eq!(m.fit(u, v).unwrap().cost, l2.fit(u, v).unwrap().cost);
                }
            }
        }
    }
}

#[test]
fn a_nan_or_minus_infinity_in_a_matrix_is_refused_naming_the_entry() {
    for bad in [f64::NAN, f64::NEG_INFINITY] {
        let mut m = MatrixCost::from_rows(&[]).unwrap();
        m.push_episode(vec![0.0]).unwrap();
        let err = m.push_episode(vec![1.0, bad]).unwrap_err().to_string();
        assert!(err.contains("entry [1][1]"), "{err}");
    }
}
