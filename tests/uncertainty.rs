//! Bootstrap intervals of ω cover the truth on simulations where it is known.

use regimewatch::fit::uncertainty::{bootstrap_episodes, BootstrapSettings};
use regimewatch::fit::IrlSettings;
use regimewatch::testkit::lqg::Lqg;

/// Per-feature coverage of 90% intervals over `histories` LQG histories of `n` episodes each,
/// drawn from seeds `first_seed..`; also the mean interval width.
fn coverage(w: &[f64], n: usize, histories: u64, first_seed: u64) -> (f64, f64) {
    let lqg = Lqg::planar();
    let k = lqg.optimal_gain(w).unwrap();
    let settings = BootstrapSettings {
        replicates: 100,
        confidence: 0.9,
        seed: 7,
        threads: 1,
    };
    let (mut covered, mut total, mut width) = (0usize, 0usize, 0.0);
    for seed in first_seed..first_seed + histories {
        let data = lqg.simulate(&k, n, seed);
        let ci = bootstrap_episodes(
            &data.episodes,
            data.gamma,
            &IrlSettings::default(),
            &settings,
        )
        .unwrap();
        assert_eq!(ci.intervals.len(), w.len());
        for (&[lo, hi], &x) in ci.intervals.iter().zip(w) {
            assert!(lo <= hi && lo >= 0.0 && hi <= 1.0, "[{lo}, {hi}]");
            covered += usize::from(lo <= x && x <= hi);
            total += 1;
            width += hi - lo;
        }
    }
    (covered as f64 / total as f64, width / total as f64)
}

#[test]
fn ninety_percent_intervals_cover_an_identifiable_intention_about_ninety_percent_of_the_time() {
    // 24 histories × 3 features = 72 intervals; at a true rate of 0.9 the count falls below
    // 0.75 with probability < 0.1%.
    let (cov, width) = coverage(&[0.5, 0.2, 0.3], 100, 24, 5000);
    eprintln!("coverage {cov:.3}, mean width {width:.3}");
    assert!(cov >= 0.75, "coverage {cov}");
    assert!(width > 0.0 && width < 0.8, "mean width {width}");
}

#[test]
fn intervals_shrink_with_more_episodes_and_repeat_for_a_seed() {
    let lqg = Lqg::planar();
    let w = [0.5, 0.2, 0.3];
    let k = lqg.optimal_gain(&w).unwrap();
    let settings = BootstrapSettings {
        replicates: 60,
        threads: 2,
        ..BootstrapSettings::default()
    };
    let widths: Vec<f64> = [40, 400]
        .iter()
        .map(|&n| {
            let d = lqg.simulate(&k, n, 11);
            let ci = bootstrap_episodes(&d.episodes, d.gamma, &IrlSettings::default(), &settings)
                .unwrap();
            ci.intervals.iter().map(|[lo, hi]| hi - lo).sum::<f64>()
        })
        .collect();
    assert!(widths[1] < 0.6 * widths[0], "{widths:?}");
    // the same seed gives the same intervals, whatever the thread count
    let d = lqg.simulate(&k, 60, 3);
    let a = bootstrap_episodes(&d.episodes, d.gamma, &IrlSettings::default(), &settings).unwrap();
    let one = BootstrapSettings {
        threads: 1,
        ..settings.clone()
    };
    let b = bootstrap_episodes(&d.episodes, d.gamma, &IrlSettings::default(), &one).unwrap();
    assert_eq!(a, b);
    let bad = BootstrapSettings {
        confidence: 1.0,
        ..settings
    };
    assert!(matches!(
        bootstrap_episodes(&d.episodes, d.gamma, &IrlSettings::default(), &bad),
        Err(regimewatch::Error::Setting { name, .. }) if name == "confidence"
    ));
}
