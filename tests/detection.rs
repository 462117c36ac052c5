//! Detection quality of the calibrated penalty on linear-quadratic operators whose intentions
//! are known: false alarms on change-free histories, and a strong change found where it is.
//!
//! Seeds: the histories here (10_000 + h) are not the seeds the designs were tuned on
//! (the unit tests of `cost::behaviour` use 100–204).

use regimewatch::cost::behaviour::BehaviourCost;
use regimewatch::data::Episode;
use regimewatch::search::{
    calibrated_segment, run_segment, CalibrationSettings, PenaltyMode, SegmentSettings,
};
use regimewatch::testkit::Lqg;

const EPISODES: usize = 40;
const HISTORIES: u64 = 20;

fn history(weights: &[[f64; 3]], seed: u64) -> Vec<Episode> {
    let lqg = Lqg::planar();
    let per = EPISODES / weights.len();
    let mut out = Vec::new();
    for (j, w) in weights.iter().enumerate() {
        let k = lqg.optimal_gain(w).unwrap();
        out.extend(lqg.simulate(&k, per, seed * 10 + j as u64).episodes);
    }
    out
}

fn settings(penalty: PenaltyMode) -> SegmentSettings {
    SegmentSettings {
        max_regimes: 5,
        min_len: 2,
        penalty,
    }
}

fn calibration() -> CalibrationSettings {
    CalibrationSettings {
        permutations: 99,
        ..CalibrationSettings::default()
    }
}

/// The behaviour cost under the calibrated penalty (α = 0.05, 99 permutations).
fn calibrated_behaviour(
    eps: &[Episode],
) -> (
    regimewatch::search::SegmentResult<regimewatch::cost::behaviour::BehaviourSolution>,
    regimewatch::search::Calibration,
) {
    calibrated_segment(
        eps,
        BehaviourCost::with_episodes,
        &settings(PenaltyMode::Auto),
        &calibration(),
    )
    .unwrap()
}

#[test]
fn the_calibrated_behaviour_penalty_rarely_alarms_on_change_free_histories() {
    let (mut calibrated, mut knee) = (0, 0);
    for h in 0..HISTORIES {
        let eps = history(&[[0.5, 0.2, 0.3]], 10_000 + h);
        let (r, c) = calibrated_behaviour(&eps);
        // the report follows the test: one regime exactly when no change is detected
        assert_eq!(r.selected_k == Some(1), !c.change_detected, "{c:?}");
        calibrated += usize::from(c.change_detected);
        let cost = BehaviourCost::with_episodes(eps).unwrap();
        let auto = run_segment(&cost, &settings(PenaltyMode::Auto)).unwrap();
        knee += usize::from(auto.selected_k != Some(1));
    }
    eprintln!(
        "change-free: calibrated alarms {calibrated}/{HISTORIES}, knee rule {knee}/{HISTORIES}"
    );
    // At a true rate of 0.05, more than 3 alarms in 20 histories has probability 1.6%.
    assert!(
        calibrated <= 3,
        "{calibrated} of {HISTORIES} histories alarmed"
    );
}

#[test]
fn a_strong_change_of_intention_is_detected_at_its_episode() {
    let (mut detected, mut placed) = (0, 0);
    for h in 0..HISTORIES {
        let eps = history(&[[0.8, 0.1, 0.1], [0.1, 0.1, 0.8]], 20_000 + h);
        let (r, c) = calibrated_behaviour(&eps);
        if c.change_detected {
            detected += 1;
            let cps = &r.selected().unwrap().change_points;
            placed += usize::from(cps.iter().any(|&c| c.abs_diff(EPISODES / 2) <= 2));
        }
    }
    eprintln!("strong change: detected {detected}/{HISTORIES}, within ±2 of the truth {placed}");
    assert!(detected >= 18, "detected in {detected} of {HISTORIES}");
    assert!(placed >= 18, "placed within ±2 in {placed} of {HISTORIES}");
}

/// The paper's Σ-GIRL cost under the calibrated penalty: calibrated as well (few false alarms
/// where the knee rule alarms on nearly every history), but with little power against the
/// same strong change (printed; docs/detection.md).
#[test]
fn the_calibrated_sigma_girl_penalty_rarely_alarms_and_its_power_is_measured() {
    use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
    let cost = SigmaGirlCostSettings::with_irl(Lqg::planar().gamma, Default::default(), 1);
    let make = |eps: Vec<Episode>| SigmaGirlCost::with_episodes(cost.clone(), eps);
    let cal = CalibrationSettings {
        permutations: 39,
        ..CalibrationSettings::default()
    };
    let histories = 6;
    let (mut alarms, mut knee, mut detected) = (0, 0, 0);
    for h in 0..histories {
        let eps = history(&[[0.5, 0.2, 0.3]], 30_000 + h);
        let (_, c) = calibrated_segment(&eps, make, &settings(PenaltyMode::Auto), &cal).unwrap();
        alarms += usize::from(c.change_detected);
        let auto = run_segment(&make(eps).unwrap(), &settings(PenaltyMode::Auto)).unwrap();
        knee += usize::from(auto.selected_k != Some(1));
        let eps = history(&[[0.8, 0.1, 0.1], [0.1, 0.1, 0.8]], 40_000 + h);
        let (_, c) = calibrated_segment(&eps, make, &settings(PenaltyMode::Auto), &cal).unwrap();
        detected += usize::from(c.change_detected);
    }
    eprintln!(
        "Σ-GIRL cost: change-free alarms {alarms}/{histories} (knee rule {knee}/{histories}); \
         strong change detected {detected}/{histories}"
    );
    // At a true rate of 0.05, more than 2 alarms in 6 histories has probability 0.2%.
    assert!(
        alarms <= 2,
        "{alarms} of {histories} change-free histories alarmed"
    );
}

/// The online confirmation (the default of replay and the monitor) on fixed seeds: no alarm on
/// a change-free history, one confirmed alarm at the right place, soon, on a strong change,
/// with an interval around it. (Rates over many seeds: `regimewatch bench detection`.)
#[test]
fn confirmed_alarms_on_a_fixed_change_free_and_a_fixed_strong_change_history() {
    use regimewatch::search::events::ChangeKind;
    use regimewatch::search::{ConfirmSettings, Confirmer};
    let run = |eps: Vec<Episode>| {
        let mut c = Confirmer::new(BehaviourCost::new(), ConfirmSettings::default()).unwrap();
        for (i, e) in eps.into_iter().enumerate() {
            c.push(e, i.to_string()).unwrap();
        }
        c
    };
    let free = run(history(&[[0.8, 0.1, 0.1]], 70_001));
    assert!(free.alarms().is_empty(), "{:#?}", free.alarms());
    let last = free.last_test().unwrap();
    assert!(!last.significant && last.p_value > 0.05, "{last:?}");

    let strong = run(history(&[[0.8, 0.1, 0.1], [0.1, 0.1, 0.8]], 70_002));
    let appeared: Vec<_> = strong
        .alarms()
        .iter()
        .filter(|a| a.kind == ChangeKind::Appeared)
        .collect();
    assert_eq!(appeared.len(), 1, "{:#?}", strong.alarms());
    let a = appeared[0];
    assert!(a.change_point.abs_diff(20) <= 2, "{a:?}");
    assert!(
        a.episode <= 20 + 5,
        "confirmed {} episodes after the change",
        a.episode - 20
    );
    let [lo, hi] = a.interval.unwrap();
    assert!(lo <= 20 && 20 <= hi && hi - lo <= 6, "[{lo}, {hi}]");
    assert_eq!(strong.confirmed().len(), 1);
}
