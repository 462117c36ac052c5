//! Change-point intervals (within-regime bootstrap, `search::change_interval`) on histories whose
//! change is known: coverage of the true position, widths that follow the strength of the
//! change, and the behaviour cost on a linear-quadratic operator whose intention changes.
//!
//! The intervals are computed as a user gets them: around the change point the search found
//! (the optimal split into k = 2 regimes), not around the truth. Measured figures are printed
//! (`cargo test --release --test change_interval -- --nocapture`) and quoted in
//! docs/detection.md, "Change-point intervals".

use regimewatch::base::rng;
use regimewatch::cost::behaviour::BehaviourCost;
use regimewatch::cost::l2::L2Cost;
use regimewatch::cost::IntervalCost;
use regimewatch::data::Episode;
use regimewatch::search::{
    change_intervals, run_segment, ChangeIntervalSettings, ChangeIntervals, PenaltyMode,
    SegmentSettings,
};
use regimewatch::testkit::Lqg;

/// `n` values of N(0, 1), those from `at` on shifted by `shift`.
fn signal(n: usize, at: usize, shift: f64, seed: u64) -> Vec<f64> {
    let mut r = rng::seeded(seed);
    (0..n)
        .map(|i| rng::standard_normal(&mut r) + if i >= at { shift } else { 0.0 })
        .collect()
}

fn l2(values: Vec<f64>) -> regimewatch::Result<L2Cost> {
    L2Cost::from_scalars(&values)
}

/// The change point of the optimal split into two regimes of ≥ `min_len` episodes.
fn found_change<C: IntervalCost>(cost: &C, min_len: usize) -> usize {
    let settings = SegmentSettings {
        max_regimes: 2,
        min_len,
        penalty: PenaltyMode::Fixed(0.0),
    };
    let r = run_segment(cost, &settings).unwrap();
    r.segmentations[1]
        .segmentation
        .as_ref()
        .unwrap()
        .change_points[0]
}

/// The interval of the found change on a scalar signal (L2 cost, regimes of ≥ 2).
fn interval_of(xs: &[f64], settings: &ChangeIntervalSettings) -> (usize, ChangeIntervals) {
    let c = found_change(&l2(xs.to_vec()).unwrap(), 2);
    (c, change_intervals(xs, l2, &[c], 2, settings).unwrap())
}

fn width(ci: &ChangeIntervals) -> usize {
    let [lo, hi] = ci.intervals[0];
    hi - lo
}

#[test]
fn a_three_sigma_shift_is_located_within_three_episodes() {
    let xs = signal(60, 30, 3.0, 7);
    let (c, ci) = interval_of(&xs, &ChangeIntervalSettings::default());
    let [lo, hi] = ci.intervals[0];
    eprintln!("3σ shift at 30 of 60: found {c}, 90% interval [{lo}, {hi}]");
    assert!(lo <= 30 && 30 <= hi, "[{lo}, {hi}]");
    assert!(lo >= 27 && hi <= 33, "[{lo}, {hi}] wider than ±3");
    assert_eq!(ci.method, "within-regime bootstrap");
}

#[test]
fn the_ninety_percent_interval_covers_a_one_and_a_half_sigma_change_about_as_often() {
    const HISTORIES: u64 = 100;
    let settings = ChangeIntervalSettings::default();
    let (mut covered, mut widths, mut found_exact) = (0, 0usize, 0);
    for h in 0..HISTORIES {
        let xs = signal(60, 30, 1.5, 30_000 + h);
        let (c, ci) = interval_of(&xs, &settings);
        covered += usize::from(ci.covers(0, 30));
        widths += width(&ci);
        found_exact += usize::from(c == 30);
    }
    let coverage = covered as f64 / HISTORIES as f64;
    eprintln!(
        "1.5σ shift at 30 of 60, {HISTORIES} histories: 90% intervals cover the truth in \
         {covered}/{HISTORIES} ({coverage:.2}); mean width {:.2} episodes; found exactly in \
         {found_exact}",
        widths as f64 / HISTORIES as f64
    );
    // With a true rate of 0.9, fewer than 82 of 100 has probability ≈ 1%.
    assert!(
        (0.82..=1.0).contains(&coverage),
        "coverage {coverage} outside [0.82, 1]"
    );
}

#[test]
fn a_weak_change_gets_a_wider_interval_than_a_strong_one() {
    let settings = ChangeIntervalSettings {
        replicates: 100,
        ..Default::default()
    };
    let mean_width = |shift: f64| {
        let total: usize = (0..20)
            .map(|h| width(&interval_of(&signal(60, 30, shift, 40_000 + h), &settings).1))
            .sum();
        total as f64 / 20.0
    };
    let (weak, strong) = (mean_width(0.75), mean_width(3.0));
    eprintln!("mean 90% width over 20 histories: 0.75σ shift {weak:.2}, 3σ shift {strong:.2}");
    assert!(weak > 2.0 * strong + 1.0, "weak {weak}, strong {strong}");
}

#[test]
fn two_changes_are_located_each_within_its_neighbours_and_thread_count_changes_nothing() {
    // Means 0, 3, 0 with changes at 20 and 45.
    let xs: Vec<f64> = signal(65, 20, 3.0, 5)
        .into_iter()
        .enumerate()
        .map(|(i, x)| if i >= 45 { x - 3.0 } else { x })
        .collect();
    let with = |threads| {
        let s = ChangeIntervalSettings {
            threads,
            ..Default::default()
        };
        change_intervals(&xs, l2, &[20, 45], 2, &s).unwrap()
    };
    let ci = with(1);
    assert_eq!(ci, with(0));
    assert_eq!(ci, with(3));
    assert!(ci.covers(0, 20) && ci.covers(1, 45), "{:?}", ci.intervals);
    for [lo, hi] in &ci.intervals {
        assert!(hi - lo <= 6, "{:?}", ci.intervals);
    }
}

/// A linear-quadratic operator whose intention changes strongly after 20 of 40 episodes
/// (the design of tests/detection.rs): the behaviour cost locates the change narrowly.
#[test]
fn the_behaviour_cost_locates_a_strong_change_of_intention() {
    let lqg = Lqg::planar();
    let (mut covered, mut widths) = (0, Vec::new());
    const HISTORIES: u64 = 10;
    for h in 0..HISTORIES {
        let mut eps: Vec<Episode> = Vec::new();
        for (j, w) in [[0.8, 0.1, 0.1], [0.1, 0.1, 0.8]].iter().enumerate() {
            let k = lqg.optimal_gain(w).unwrap();
            eps.extend(lqg.simulate(&k, 20, (50_000 + h) * 10 + j as u64).episodes);
        }
        let c = found_change(&BehaviourCost::with_episodes(eps.clone()).unwrap(), 2);
        let ci = change_intervals(
            &eps,
            BehaviourCost::with_episodes,
            &[c],
            2,
            &ChangeIntervalSettings::default(),
        )
        .unwrap();
        covered += usize::from(ci.covers(0, 20));
        widths.push(width(&ci));
    }
    eprintln!(
        "behaviour cost, strong LQ change at 20 of 40: covered {covered}/{HISTORIES}, widths \
         {widths:?}"
    );
    assert!(covered >= 9, "covered {covered} of {HISTORIES}");
    assert!(widths.iter().all(|&w| w <= 4), "{widths:?}");
}
