//! The search against brute force, incremental against batch, snapshots, PELT, the automatic
//! penalty, events, and the Lake Como reference segmentations.

use std::path::Path;

use proptest::prelude::*;
use regimewatch::cost::l2::L2Cost;
use regimewatch::cost::matrix::MatrixCost;
use regimewatch::cost::{IncrementalCost, IntervalCost};
use regimewatch::search::events::ChangeKind;
use regimewatch::search::penalized::OpTable;
use regimewatch::search::{
    pelt, run_segment, CostCache, Engine, EngineSettings, PenaltyMode, Pruning, SegmentSettings,
    Watch,
};

const INF: f64 = f64::INFINITY;

// ---------- brute force ----------

/// Every segmentation of 0..t into regimes of ≥ m episodes with finite costs:
/// (change points, Σ C left to right, Σ (C + β) left to right).
fn all_segmentations(rows: &[Vec<f64>], m: usize, beta: f64) -> Vec<(Vec<usize>, f64, f64)> {
    let t = rows.len();
    let mut out = Vec::new();
    for mask in 0u32..(1 << (t.saturating_sub(1))) {
        let cps: Vec<usize> = (1..t).filter(|&c| mask & (1 << (c - 1)) != 0).collect();
        let mut starts = vec![0];
        starts.extend(&cps);
        let (mut total, mut penalized, mut ok) = (0.0, 0.0, true);
        for (i, &s) in starts.iter().enumerate() {
            let end = starts.get(i + 1).map_or(t, |&x| x) - 1;
            let c = rows[s][end];
            if end + 1 - s < m || !c.is_finite() {
                ok = false;
                break;
            }
            total += c;
            penalized = penalized + c + beta;
        }
        if ok {
            out.push((cps, total, penalized));
        }
    }
    out
}

/// The tie rule: the lexicographically smallest reversed change-point vector.
fn earlier(a: &[usize], b: &[usize]) -> bool {
    a.iter().rev().lt(b.iter().rev())
}

fn brute_best(cands: impl Iterator<Item = (Vec<usize>, f64)>) -> Option<(Vec<usize>, f64)> {
    let mut best: Option<(Vec<usize>, f64)> = None;
    for (cps, value) in cands {
        let better = match &best {
            None => true,
            Some((bc, bv)) => value < *bv || (value == *bv && earlier(&cps, bc)),
        };
        if better {
            best = Some((cps, value));
        }
    }
    best
}

fn matrix_strategy() -> impl Strategy<Value = (Vec<Vec<f64>>, usize)> {
    (1usize..=9, 1usize..=3).prop_flat_map(|(t, m)| {
        (prop::collection::vec(0u8..8, t * t), Just(t), Just(m)).prop_map(|(cells, t, m)| {
            let rows = (0..t)
                .map(|u| {
                    (0..t)
                        .map(|v| match cells[u * t + v] {
                            7 => INF,
                            x => x as f64,
                        })
                        .collect()
                })
                .collect();
            (rows, m)
        })
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(300))]

    #[test]
    fn dp_equals_brute_force_for_every_k((rows, m) in matrix_strategy()) {
        let t = rows.len();
        let cost = MatrixCost::from_rows(&rows).unwrap();
        let settings = SegmentSettings { max_regimes: t, min_len: m, penalty: PenaltyMode::Fixed(1.0) };
        let result = run_segment(&cost, &settings).unwrap();
        let all = all_segmentations(&rows, m, 0.0);
        for ks in &result.segmentations {
            let brute = brute_best(
                all.iter().filter(|s| s.0.len() + 1 == ks.k).map(|s| (s.0.clone(), s.1)),
            );
            match (&ks.segmentation, brute) {
                (None, None) => {}
                (Some(s), Some((cps, total))) => {
                    prop_assert_eq!(&s.change_points, &cps, "k = {}", ks.k);
                    prop_assert_eq!(s.total_cost, total);
                    prop_assert_eq!(s.regimes.len(), ks.k);
                }
                (got, want) => prop_assert!(false, "k = {}: got {:?}, brute force {:?}", ks.k, got, want),
            }
        }
    }

    #[test]
    fn penalized_equals_brute_force((rows, m) in matrix_strategy(), half_beta in -4i32..12) {
        let beta = half_beta as f64 / 2.0;
        let cost = MatrixCost::from_rows(&rows).unwrap();
        let brute = brute_best(all_segmentations(&rows, m, beta).into_iter().map(|s| (s.0, s.2)));
        let cache = CostCache::from_cost(&cost, m).unwrap();
        let over_cache = OpTable::build(&cache, beta).unwrap().result(&cache).unwrap();
        let direct = pelt(&cost, beta, m, Pruning::None).unwrap();
        for r in [&over_cache, &direct] {
            match (&r.segmentation, &brute) {
                (None, None) => {}
                (Some(s), Some((cps, objective))) => {
                    prop_assert_eq!(&s.change_points, cps);
                    prop_assert_eq!(r.objective, Some(*objective));
                }
                (got, want) => prop_assert!(false, "got {:?}, brute force {:?}", got, want),
            }
        }
    }

    #[test]
    fn pelt_pruned_equals_unpruned_on_l2(
        levels in prop::collection::vec(-3i32..4, 1..6),
        noise in prop::collection::vec(-1.0f64..1.0, 60),
        beta in 0.1f64..20.0,
        m in 1usize..4,
    ) {
        let signal: Vec<f64> = noise
            .iter()
            .enumerate()
            .map(|(i, e)| levels[i * levels.len() / noise.len()] as f64 * 2.0 + e)
            .collect();
        let cost = L2Cost::from_scalars(&signal).unwrap();
        let plain = pelt(&cost, beta, m, Pruning::None).unwrap();
        let pruned = pelt(&cost, beta, m, Pruning::Pelt { constant: 0.0 }).unwrap();
        prop_assert_eq!(&plain.segmentation, &pruned.segmentation);
        prop_assert_eq!(plain.objective, pruned.objective);
        prop_assert!(pruned.diagnostics.intervals_evaluated <= plain.diagnostics.intervals_evaluated);
        let cache = CostCache::from_cost(&cost, m).unwrap();
        let over_cache = OpTable::build(&cache, beta).unwrap().result(&cache).unwrap();
        prop_assert_eq!(&over_cache.segmentation, &plain.segmentation);
    }

    #[test]
    fn incremental_equals_batch_at_every_prefix_on_l2(
        rows in prop::collection::vec(prop::collection::vec(-5.0f64..5.0, 2), 1..28),
        m in 1usize..4,
        fixed in any::<bool>(),
    ) {
        let penalty = if fixed { PenaltyMode::Fixed(3.0) } else { PenaltyMode::Auto };
        let segment = SegmentSettings { max_regimes: 5, min_len: m, penalty };
        let settings = EngineSettings { segment: segment.clone(), watch: Watch::Penalized };
        let mut engine = Engine::new(L2Cost::new(2).unwrap(), settings).unwrap();
        for (i, row) in rows.iter().enumerate() {
            let outcome = engine.push(row.clone(), format!("e{i}")).unwrap();
            let batch = run_segment(&L2Cost::from_rows(&rows[..=i]).unwrap(), &segment).unwrap();
            prop_assert_eq!(
                serde_json::to_string(&outcome.result).unwrap(),
                serde_json::to_string(&batch).unwrap(),
                "prefix {}", i + 1
            );
        }
    }

    #[test]
    fn incremental_equals_batch_at_every_prefix_on_matrices((rows, m) in matrix_strategy()) {
        let t = rows.len();
        let segment = SegmentSettings { max_regimes: 4, min_len: m, penalty: PenaltyMode::Auto };
        let settings = EngineSettings { segment: segment.clone(), watch: Watch::Penalized };
        let mut engine = Engine::new(MatrixCost::empty(), settings).unwrap();
        for v in 0..t {
            let column: Vec<f64> = (0..=v).map(|u| rows[u][v]).collect();
            let outcome = engine.push(column, v.to_string()).unwrap();
            let prefix: Vec<Vec<f64>> = rows[..=v].iter().map(|r| r[..=v].to_vec()).collect();
            let batch = run_segment(&MatrixCost::from_rows(&prefix).unwrap(), &segment).unwrap();
            prop_assert_eq!(
                serde_json::to_string(&outcome.result).unwrap(),
                serde_json::to_string(&batch).unwrap()
            );
        }
    }
}

// ---------- deterministic data ----------

/// A piecewise-constant scalar signal with deterministic pseudo-noise (splitmix64).
fn signal(levels: &[(usize, f64)], seed: u64) -> Vec<f64> {
    let mut state = seed;
    let mut next = || {
        state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = state;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    levels
        .iter()
        .flat_map(|&(n, level)| std::iter::repeat_n(level, n))
        .map(|x| x + next())
        .collect()
}

#[test]
fn pelt_prunes_more_than_half_the_candidates_on_a_long_signal() {
    let xs = signal(&[(100, 0.0), (80, 4.0), (120, -3.0), (100, 1.0)], 7);
    let cost = L2Cost::from_scalars(&xs).unwrap();
    let plain = pelt(&cost, 10.0, 2, Pruning::None).unwrap();
    let pruned = pelt(&cost, 10.0, 2, Pruning::Pelt { constant: 0.0 }).unwrap();
    assert_eq!(plain.segmentation, pruned.segmentation);
    let cps = &pruned.segmentation.as_ref().unwrap().change_points;
    assert_eq!(cps, &vec![100, 180, 300], "{cps:?}");
    assert_eq!(plain.diagnostics.pruned_fraction, 0.0);
    assert!(
        pruned.diagnostics.pruned_fraction > 0.5,
        "pruned fraction {}",
        pruned.diagnostics.pruned_fraction
    );
}

#[test]
fn auto_penalty_interval_selects_the_knee_and_nothing_outside_it() {
    for seed in 0..20u64 {
        let xs = signal(
            &[
                (15, 0.0),
                (10, 3.0 + seed as f64 * 0.1),
                (20, -2.0),
                (5, 1.0),
            ],
            seed,
        );
        let cost = L2Cost::from_scalars(&xs).unwrap();
        let settings = SegmentSettings {
            max_regimes: 6,
            min_len: 2,
            penalty: PenaltyMode::Auto,
        };
        let result = run_segment(&cost, &settings).unwrap();
        let choice = result.penalty.clone().unwrap();
        let knee = choice.knee_k.unwrap();
        let Some(interval) = choice.interval else {
            assert_ne!(result.selected_k, Some(knee));
            continue;
        };
        assert_eq!(result.selected_k, Some(knee), "seed {seed}");
        let k_at = |beta: f64| {
            pelt(&cost, beta, 2, Pruning::None)
                .unwrap()
                .segmentation
                .map(|s| s.k)
        };
        let (lo, hi) = (interval.lower.unwrap(), interval.upper.unwrap());
        let width = hi - lo;
        for frac in [0.01, 0.3, 0.7, 0.99] {
            assert_eq!(k_at(lo + frac * width), Some(knee), "seed {seed}, β inside");
        }
        assert!(
            k_at(lo - 1e-6 * width).unwrap() > knee,
            "seed {seed}, β below"
        );
        assert!(
            k_at(hi + 1e-6 * width).unwrap() < knee,
            "seed {seed}, β above"
        );
    }
}

fn l2_engine(watch: Watch, penalty: PenaltyMode) -> Engine<L2Cost> {
    let segment = SegmentSettings {
        max_regimes: 5,
        min_len: 2,
        penalty,
    };
    Engine::new(L2Cost::new(1).unwrap(), EngineSettings { segment, watch }).unwrap()
}

#[test]
fn snapshot_then_restore_midway_changes_nothing() {
    let xs = signal(&[(20, 0.0), (15, 2.5), (25, -1.0)], 3);
    for penalty in [PenaltyMode::Auto, PenaltyMode::Fixed(4.0)] {
        let mut straight = l2_engine(Watch::Penalized, penalty);
        let mut resumed = l2_engine(Watch::Penalized, penalty);
        for (i, &x) in xs.iter().enumerate() {
            let a = straight.push(vec![x], format!("{}", 1950 + i)).unwrap();
            if i == 30 {
                let text = resumed.snapshot().unwrap();
                resumed = Engine::restore(Path::new("snapshot.json"), &text).unwrap();
                assert_eq!(resumed.snapshot().unwrap(), text, "snapshot round trip");
            }
            let b = resumed.push(vec![x], format!("{}", 1950 + i)).unwrap();
            assert_eq!(
                serde_json::to_string(&a).unwrap(),
                serde_json::to_string(&b).unwrap(),
                "push {i}"
            );
        }
        assert_eq!(straight.snapshot().unwrap(), resumed.snapshot().unwrap());
        assert!(!straight.events().is_empty());
    }
}

#[test]
fn a_snapshot_of_another_version_is_refused() {
    let mut engine = l2_engine(Watch::Penalized, PenaltyMode::Auto);
    engine.push(vec![1.0], "a").unwrap();
    let text = engine
        .snapshot()
        .unwrap()
        .replace("\"version\":1", "\"version\":2");
    let err = Engine::<L2Cost>::restore(Path::new("old.json"), &text).unwrap_err();
    assert!(
        err.to_string().contains("old.json, field `version`"),
        "{err}"
    );
}

#[test]
fn a_new_regime_raises_one_event_with_labels_weights_and_gain() {
    let xs = signal(&[(12, 0.0), (8, 5.0)], 11);
    let mut engine = l2_engine(Watch::Regimes(2), PenaltyMode::Fixed(5.0));
    let mut penalized = l2_engine(Watch::Penalized, PenaltyMode::Fixed(5.0));
    for (i, &x) in xs.iter().enumerate() {
        engine.push(vec![x], format!("{}", 2000 + i)).unwrap();
        penalized.push(vec![x], format!("{}", 2000 + i)).unwrap();
    }
    // Penalized: the change point appears once, at episode 12 (label 2012), after which the
    // watched answer stays put.
    let events = penalized.events();
    let last = events.last().unwrap();
    assert_eq!(last.new_change_points, vec![12]);
    assert_eq!(last.new_change_labels, vec!["2012".to_string()]);
    let first_with_12 = events
        .iter()
        .position(|e| e.new_change_points == vec![12])
        .unwrap();
    assert_eq!(first_with_12, events.len() - 1);
    assert!(last.changes.iter().any(|c| c.new == Some(12)));
    assert!(last.cost_gain.unwrap() > 0.0);
    assert_eq!(last.regimes.len(), 2);
    let w = last.regimes[1].weights.as_ref().unwrap();
    assert!((w[0] - 5.0).abs() < 0.5, "second regime mean {w:?}");
    // Fixed k = 2: the change point moves until it settles at 12; every event is a move.
    let fixed = engine.events();
    assert_eq!(fixed.last().unwrap().new_change_points, vec![12]);
    assert!(fixed
        .iter()
        .skip(1)
        .all(|e| e.changes.iter().all(|c| c.kind == ChangeKind::Moved)));
    let json = serde_json::to_value(last).unwrap();
    assert_eq!(json["event"], "regime_shift");
    assert_eq!(json["label"], format!("{}", 2000 + last.episode));
    assert!(
        last.episode >= 13,
        "a regime needs min_len episodes before it can appear"
    );
}

#[test]
fn engine_errors_leave_a_clear_message() {
    let mut engine = l2_engine(Watch::Penalized, PenaltyMode::Auto);
    assert!(engine.push(vec![1.0, 2.0], "x").is_err());
    // A rejected episode does not reach the engine: it keeps working.
    engine.push(vec![1.0], "y").unwrap();
    assert_eq!(engine.episodes(), 1);
    let bad = Engine::new(
        L2Cost::from_scalars(&[1.0]).unwrap(),
        EngineSettings::default(),
    );
    assert!(bad.is_err());
}

// ---------- Lake Como reference ----------

#[test]
fn como_costs_reproduce_every_published_segmentation() {
    let Some(root) = regimewatch::testkit::reference_or_skip("como") else {
        return;
    };
    let dir = root.join("como");
    let (costs, published) = (
        dir.join("interval_costs.npy"),
        dir.join("published_segmentations.json"),
    );
    if !costs.exists() || !published.exists() {
        regimewatch::testkit::skip_notice(format_args!(
            "skipping: {} not found (set REGIMEWATCH_REFERENCE)",
            costs.display()
        ));
        return;
    }
    let cost = MatrixCost::from_npy(&costs).unwrap();
    assert_eq!(cost.episodes(), 65);
    assert_eq!(cost.fit(64, 64).unwrap().cost, INF);
    let reference: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&published).unwrap()).unwrap();
    // The authors allow one-year regimes (their k = 10 has the regime 2002 alone): min_len 1.
    let settings = SegmentSettings {
        max_regimes: 10,
        min_len: 1,
        penalty: PenaltyMode::Auto,
    };
    let result = run_segment(&cost, &settings).unwrap();
    let segs = reference["segmentations"].as_array().unwrap();
    assert_eq!(segs.len(), 10);
    for published in segs {
        let k = published["num_regimes"].as_u64().unwrap() as usize;
        let ours = result.segmentations[k - 1].segmentation.as_ref().unwrap();
        let years: Vec<u64> = published["start_years"]
            .as_array()
            .unwrap()
            .iter()
            .map(|y| y.as_u64().unwrap())
            .collect();
        let our_years: Vec<u64> = std::iter::once(0)
            .chain(ours.change_points.iter().copied())
            .map(|i| 1946 + i as u64)
            .collect();
        assert_eq!(our_years, years, "k = {k}");
        let loss = published["irl_total_loss"].as_f64().unwrap();
        assert!(
            (ours.total_cost - loss).abs() <= 1e-12 * loss,
            "k = {k}: {} vs {loss}",
            ours.total_cost
        );
    }
    // The knee rule picks 4 regimes (the paper: 4–5 by elbow analysis).
    assert_eq!(result.selected_k, Some(4));
    // Replaying the years one by one through the engine gives the same final answer.
    let mut engine = Engine::new(
        MatrixCost::empty(),
        EngineSettings {
            segment: settings.clone(),
            watch: Watch::Penalized,
        },
    )
    .unwrap();
    for v in 0..65 {
        let column: Vec<f64> = (0..=v).map(|u| cost.fit(u, v).unwrap().cost).collect();
        engine.push(column, (1946 + v).to_string()).unwrap();
    }
    assert_eq!(
        serde_json::to_string(&engine.result().unwrap()).unwrap(),
        serde_json::to_string(&result).unwrap()
    );
}

#[test]
fn matrix_cost_pushes_reject_bad_columns() {
    let mut m = MatrixCost::empty();
    m.push_episode(vec![1.0]).unwrap();
    assert!(m.push_episode(vec![1.0]).is_err());
    let err = m.push_episode(vec![1.0, f64::NAN]).unwrap_err();
    assert!(err.to_string().contains("entry [1][1]"), "{err}");
}
