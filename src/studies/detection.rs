//! The detection benchmark (`regimewatch bench detection`): how well confirmed alarms and weight
//! intervals work on histories whose truth is known.
//!
//! Four scenarios, each over N seeded histories:
//!
//! | scenario | history | true changes |
//! |---|---|---|
//! | `lq-change-free` | planar linear-quadratic operator (6 policy parameters, 3 weights; each regime's policy exactly optimal for its ω), 40 episodes of 20 steps, ω = (0.8, 0.1, 0.1) | none |
//! | `lq-strong-change` | the same, ω = (0.8, 0.1, 0.1) for episodes 0–19, then (0.1, 0.1, 0.8) | 20 |
//! | `como-change-free` | simulated Lake Como, 65 years (1946–2010) under the fixture's 1960–1988 operator, ω = (0.47, 0.33, 0.20) | none |
//! | `como-five-regimes` | simulated Lake Como under the paper's five-regime schedule (the fixture's operators, 1946/1950/1960/1989/2003) | 4, 14, 43, 57 |
//! | `resops-change-free` | a real reservoir's own inflows, in order, under one linear-Gaussian policy fitted to its whole record, with spill and empty-pool bounds ([`crate::resops::simulate`]); history h uses dam h mod the number of dams given | none |
//!
//! `resops-change-free` needs the reservoir files ([`DetectionSettings::resops`]); it has no
//! true ω (the dam's intention is unknown), so it reports no weight-interval coverage.
//!
//! Every history is streamed through the online [`Confirmer`] (the default of `replay` and the
//! monitor: the behaviour cost, α = 0.05, 199 permutations, settle 3, tolerance 2). Reported per
//! scenario: confirmed alarms per history and those not within ±`margin` episodes of a true
//! change (false alarms), the share of histories with any false alarm, the true changes with a
//! confirmed alarm within ±`margin` and the delay from the change to that alarm (episodes), the
//! change-point F1 within ±`margin` of the confirmed change points standing at the end, and the
//! coverage and width of the 90% episode-bootstrap weight intervals of every *true* regime
//! (intervals on the true regimes measure the intervals themselves, not the segmentation).
//!
//! Seeds: history h of a scenario uses seed `seed + h` (default 80 000). The seeds 50 000+
//! served development (the max-T combination of looks and B = 99 were chosen after runs on
//! them) and 60 000+ the block-length comparison; 80 000+ informed nothing and are the ones
//! reported. The unit and integration tests use other seeds. Every share in the table carries
//! its 95% Wilson score interval: with 10 or 40 histories a rate is known only roughly.

use serde::{Deserialize, Serialize};

use crate::como::operator::Operator;
use crate::como::schedule::{Regime, Schedule};
use crate::como::simulate::{simulate_history, SimulationSettings, Truth};
use crate::como::{build_dataset, PipelineSettings};
use crate::cost::registry::{CostKind, EpisodeCostSettings};
use crate::data::Episode;
use crate::error::{Error, Result};
use crate::fit::uncertainty::{bootstrap_regimes, BootstrapSettings};
use crate::fit::IrlSettings;
use crate::search::events::ChangeKind;
use crate::search::metrics::precision_recall;
use crate::search::{ConfirmSettings, Confirmer};
use crate::simulators::lqg::Lqg;

/// The ground truth of the shipped Como fixture (its operators are the benchmark's).
pub const FIXTURE_TRUTH_JSON: &str = include_str!("../../fixtures/como/truth.json");

/// A benchmark scenario (module docs).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Scenario {
    LqChangeFree,
    LqStrongChange,
    ComoChangeFree,
    ComoFiveRegimes,
    ResopsChangeFree,
}

impl Scenario {
    /// The scenarios that need no data, in report order (the default).
    pub const ALL: [Scenario; 4] = [
        Scenario::LqChangeFree,
        Scenario::LqStrongChange,
        Scenario::ComoChangeFree,
        Scenario::ComoFiveRegimes,
    ];

    /// The scenario's name (kebab case).
    pub fn name(self) -> &'static str {
        match self {
            Scenario::LqChangeFree => "lq-change-free",
            Scenario::LqStrongChange => "lq-strong-change",
            Scenario::ComoChangeFree => "como-change-free",
            Scenario::ComoFiveRegimes => "como-five-regimes",
            Scenario::ResopsChangeFree => "resops-change-free",
        }
    }
}

/// Settings of the benchmark.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DetectionSettings {
    pub scenarios: Vec<Scenario>,
    /// Histories per scenario.
    pub histories: usize,
    /// Seed of history 0 (history h uses `seed + h`).
    pub seed: u64,
    /// The confirmation rule (K and the minimum length included).
    pub confirm: ConfirmSettings,
    /// The interval cost the confirmer tests, by its registry name (default: the behaviour
    /// cost, the monitor's); left out of the JSON when it is the default.
    #[serde(
        default = "CostKind::behaviour",
        skip_serializing_if = "CostKind::is_behaviour"
    )]
    pub cost: CostKind,
    /// Weight intervals of the true regimes; `None`: no coverage figures.
    pub bootstrap: Option<BootstrapSettings>,
    /// A change point within ± `margin` episodes of a true change counts as found.
    pub margin: usize,
    /// The ResOpsUS files of `resops-change-free` (history h simulates file h mod their
    /// number).
    pub resops: Vec<std::path::PathBuf>,
}

impl Default for DetectionSettings {
    fn default() -> Self {
        DetectionSettings {
            scenarios: Scenario::ALL.to_vec(),
            histories: 10,
            seed: 80_000,
            confirm: ConfirmSettings::default(),
            cost: CostKind::Behaviour,
            bootstrap: Some(BootstrapSettings::default()),
            margin: 2,
            resops: Vec::new(),
        }
    }
}

/// One scenario's figures (the shares' 95% Wilson intervals: [`wilson`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct ScenarioResult {
    pub scenario: Scenario,
    pub histories: usize,
    /// Episodes per history and the true change points.
    pub episodes: usize,
    pub true_change_points: Vec<usize>,
    /// Confirmed (appeared) alarms over all histories, and those not within ±margin of a true
    /// change.
    pub alarms: usize,
    pub false_alarms: usize,
    /// Histories with at least one false alarm.
    pub histories_with_false_alarm: usize,
    /// Confirmed alarms withdrawn later.
    pub withdrawals: usize,
    /// True changes (over all histories) with a confirmed alarm within ±margin, and the
    /// delays (episode of that alarm − true change point).
    pub changes: usize,
    pub changes_found: usize,
    pub delays: Vec<usize>,
    /// Mean change-point F1 within ±margin of the confirmed change points standing at the end
    /// (`None` for change-free scenarios, where F1 is undefined).
    pub mean_f1: Option<f64>,
    /// Weight intervals of the true regimes: intervals (one per weight) containing the true
    /// weight, intervals, and their mean width.
    pub intervals_covering: usize,
    pub intervals: usize,
    pub mean_interval_width: f64,
    /// 95% Wilson intervals of the share of histories with a false alarm and of the share of
    /// true changes found.
    pub false_alarm_share_ci: (f64, f64),
    pub found_share_ci: (f64, f64),
    /// Per history: the change points of its confirmed (appeared) alarms, in order.
    pub alarm_positions: Vec<Vec<usize>>,
    /// Wall-clock seconds for the scenario.
    pub seconds: f64,
}

/// One simulated history: episodes, labels, discount, true change points and true regimes
/// `(start, end, ω)`.
struct History {
    episodes: Vec<Episode>,
    labels: Vec<String>,
    gamma: f64,
    change_points: Vec<usize>,
    regimes: Vec<(usize, usize, Vec<f64>)>,
}

fn lq_history(weights: &[[f64; 3]], per: usize, seed: u64) -> Result<History> {
    let lqg = Lqg::planar();
    let mut episodes = Vec::new();
    let mut gamma = 0.0;
    let mut regimes = Vec::new();
    for (j, w) in weights.iter().enumerate() {
        let k = lqg.optimal_gain(w)?;
        let d = lqg.simulate(&k, per, seed.wrapping_mul(10).wrapping_add(j as u64));
        gamma = d.gamma;
        regimes.push((j * per, (j + 1) * per - 1, w.to_vec()));
        episodes.extend(d.episodes);
    }
    Ok(History {
        labels: (0..episodes.len()).map(|i| i.to_string()).collect(),
        episodes,
        gamma,
        change_points: (1..weights.len()).map(|j| j * per).collect(),
        regimes,
    })
}

fn como_history(truth: &Truth, five: bool, seed: u64) -> Result<History> {
    let (schedule, operators) = if five {
        let ops = truth
            .regimes
            .iter()
            .map(|r| Operator {
                theta: r.theta,
                sigma: r.sigma,
            })
            .collect::<Vec<_>>();
        (truth.schedule.clone(), ops)
    } else {
        let r = &truth.regimes[2];
        (
            Schedule {
                regimes: vec![Regime {
                    start_year: truth.start_year,
                    weights: r.weights,
                }],
            },
            vec![Operator {
                theta: r.theta,
                sigma: r.sigma,
            }],
        )
    };
    let settings = SimulationSettings {
        seed,
        ..truth.settings.clone()
    };
    let (table, _) = simulate_history(&truth.world, &schedule, &operators, &settings)?;
    let data = build_dataset(&table, "simulated history", PipelineSettings::default())?;
    let first = truth.start_year;
    let last = first + truth.years as i32 - 1;
    let starts: Vec<usize> = schedule
        .regimes
        .iter()
        .map(|r| (r.start_year - first) as usize)
        .collect();
    let regimes = schedule
        .regimes
        .iter()
        .enumerate()
        .map(|(j, r)| {
            let end = schedule
                .regimes
                .get(j + 1)
                .map_or(last, |n| n.start_year - 1);
            (
                (r.start_year - first) as usize,
                (end - first) as usize,
                r.weights.to_vec(),
            )
        })
        .collect();
    Ok(History {
        labels: data.years.iter().map(i32::to_string).collect(),
        gamma: data.dataset.gamma,
        episodes: data.dataset.episodes,
        change_points: starts[1..].to_vec(),
        regimes,
    })
}

/// A change-free history of reservoir `h mod n` ([`crate::resops::simulate`]), its model fitted
/// once and kept in `models`.
fn resops_history(
    files: &[std::path::PathBuf],
    models: &mut Vec<Option<crate::resops::simulate::ReservoirModel>>,
    h: usize,
    seed: u64,
) -> Result<History> {
    use crate::resops::simulate::{kept_years, ReservoirModel};
    if files.is_empty() {
        return Err(Error::setting(
            "resops",
            "none",
            "the ResOpsUS files of the resops-change-free scenario (--resops-dir)",
        ));
    }
    models.resize_with(files.len(), || None);
    let k = h % files.len();
    if models[k].is_none() {
        let settings = crate::resops::ResopsSettings::default();
        let years = kept_years(&files[k], &settings)?;
        let file = files[k].display().to_string();
        models[k] = Some(ReservoirModel::fit(&file, years, settings.gamma)?);
    }
    let model = models[k].as_ref().expect("fitted above");
    let (_, data) = model.simulate(seed)?;
    Ok(History {
        labels: data.labels.clone(),
        gamma: data.gamma,
        episodes: data.episodes,
        change_points: Vec::new(),
        regimes: Vec::new(),
    })
}

/// Runs the benchmark; `progress(scenario, history)` after every history.
pub fn run(
    settings: &DetectionSettings,
    mut progress: impl FnMut(Scenario, usize),
) -> Result<Vec<ScenarioResult>> {
    settings.confirm.validate()?;
    if let Some(b) = &settings.bootstrap {
        b.validate()?;
    }
    if settings.histories == 0 {
        return Err(Error::setting("histories", 0, "at least one history"));
    }
    let truth: Truth = serde_json::from_str(FIXTURE_TRUTH_JSON).map_err(|e| {
        Error::input(
            "fixtures/como/truth.json (embedded)",
            format!("line {}", e.line()),
            e.to_string(),
        )
    })?;
    let irl = IrlSettings::default();
    let mut models = Vec::new();
    let mut out = Vec::new();
    for &scenario in &settings.scenarios {
        let started = std::time::Instant::now();
        let mut r = ScenarioResult {
            scenario,
            histories: settings.histories,
            episodes: 0,
            true_change_points: Vec::new(),
            alarms: 0,
            false_alarms: 0,
            histories_with_false_alarm: 0,
            withdrawals: 0,
            changes: 0,
            changes_found: 0,
            delays: Vec::new(),
            mean_f1: None,
            intervals_covering: 0,
            intervals: 0,
            mean_interval_width: 0.0,
            false_alarm_share_ci: (0.0, 1.0),
            found_share_ci: (0.0, 1.0),
            alarm_positions: Vec::new(),
            seconds: 0.0,
        };
        let mut f1_sum = 0.0;
        let mut width_sum = 0.0;
        for h in 0..settings.histories {
            let seed = settings.seed + h as u64;
            let hist = match scenario {
                Scenario::LqChangeFree => lq_history(&[[0.8, 0.1, 0.1]], 40, seed)?,
                Scenario::LqStrongChange => {
                    lq_history(&[[0.8, 0.1, 0.1], [0.1, 0.1, 0.8]], 20, seed)?
                }
                Scenario::ComoChangeFree => como_history(&truth, false, seed)?,
                Scenario::ComoFiveRegimes => como_history(&truth, true, seed)?,
                Scenario::ResopsChangeFree => {
                    resops_history(&settings.resops, &mut models, h, seed)?
                }
            };
            r.episodes = hist.episodes.len();
            r.true_change_points = hist.change_points.clone();
            let cost = EpisodeCostSettings::new(settings.cost, hist.gamma, irl.clone(), 0);
            let mut c = Confirmer::new(cost.empty()?, settings.confirm.clone())?;
            for (e, l) in hist.episodes.iter().zip(&hist.labels) {
                c.push(e.clone(), l.clone())?;
            }
            r.alarm_positions.push(
                c.alarms()
                    .iter()
                    .filter(|a| a.kind == ChangeKind::Appeared)
                    .map(|a| a.change_point)
                    .collect(),
            );
            let mut false_here = 0;
            let mut found = vec![None::<usize>; hist.change_points.len()];
            for a in c.alarms() {
                if a.kind == ChangeKind::Withdrawn {
                    r.withdrawals += 1;
                    continue;
                }
                r.alarms += 1;
                let hit = hist
                    .change_points
                    .iter()
                    .position(|&t| t.abs_diff(a.change_point) <= settings.margin);
                match hit {
                    Some(j) => {
                        if found[j].is_none() {
                            found[j] = Some(a.episode.saturating_sub(hist.change_points[j]));
                        }
                    }
                    None => false_here += 1,
                }
            }
            r.false_alarms += false_here;
            r.histories_with_false_alarm += usize::from(false_here > 0);
            r.changes += hist.change_points.len();
            r.changes_found += found.iter().filter(|f| f.is_some()).count();
            r.delays.extend(found.iter().flatten());
            if !hist.change_points.is_empty() {
                let predicted: Vec<usize> = c.confirmed().iter().map(|x| x.position).collect();
                let pr = precision_recall(&hist.change_points, &predicted, settings.margin);
                let f1 = if pr.precision + pr.recall > 0.0 {
                    2.0 * pr.precision * pr.recall / (pr.precision + pr.recall)
                } else {
                    0.0
                };
                f1_sum += f1;
            }
            if let (Some(b), false) = (&settings.bootstrap, hist.regimes.is_empty()) {
                let spans: Vec<(usize, usize)> =
                    hist.regimes.iter().map(|&(a, z, _)| (a, z)).collect();
                let b = BootstrapSettings {
                    seed: b.seed.wrapping_add(seed),
                    ..b.clone()
                };
                for (u, (_, _, w)) in
                    bootstrap_regimes(&hist.episodes, hist.gamma, &spans, &irl, &b)?
                        .iter()
                        .zip(&hist.regimes)
                {
                    for (&[lo, hi], &x) in u.intervals.iter().zip(w) {
                        r.intervals += 1;
                        r.intervals_covering += usize::from(lo <= x && x <= hi);
                        width_sum += hi - lo;
                    }
                }
            }
            progress(scenario, h);
        }
        if r.changes > 0 {
            r.mean_f1 = Some(f1_sum / settings.histories as f64);
        }
        if r.intervals > 0 {
            r.mean_interval_width = width_sum / r.intervals as f64;
        }
        r.false_alarm_share_ci = wilson(r.histories_with_false_alarm, r.histories);
        r.found_share_ci = wilson(r.changes_found, r.changes);
        r.seconds = started.elapsed().as_secs_f64();
        out.push(r);
    }
    Ok(out)
}

/// The 95% Wilson score interval of a binomial share k/n (z = 1.96); `(0, 1)` for n = 0.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (z, n, p) = (1.96f64, n as f64, k as f64 / n as f64);
    let centre = (p + z * z / (2.0 * n)) / (1.0 + z * z / n);
    let half = z / (1.0 + z * z / n) * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt();
    ((centre - half).max(0.0), (centre + half).min(1.0))
}

/// `k/n [lo–hi]` with the 95% Wilson interval of the share.
fn share(k: usize, n: usize) -> String {
    let (lo, hi) = wilson(k, n);
    format!("{k}/{n} [{lo:.2}–{hi:.2}]")
}

/// The benchmark as a text table.
pub fn table(results: &[ScenarioResult], settings: &DetectionSettings) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "Detection benchmark: {} histories per scenario (seeds {}..{}), confirmed alarms at α = {} \
         ({} permutations, blocks of {}, settle {}, tolerance ±{}), matches within ±{} episodes",
        settings.histories,
        settings.seed,
        settings.seed + settings.histories as u64 - 1,
        settings.confirm.calibration.alarm_level,
        settings.confirm.calibration.permutations,
        settings.confirm.block,
        settings.confirm.settle,
        settings.confirm.tolerance,
        settings.margin
    );
    let _ = writeln!(
        s,
        "{:<18} {:>5} {:>8} {:>8} {:>20} {:>7} {:>20} {:>6} {:>5} {:>7} {:>7}",
        "scenario",
        "T",
        "alarms/h",
        "false/h",
        "h w/ FA",
        "withdr.",
        "found",
        "delay",
        "F1",
        "cover",
        "width"
    );
    for r in results {
        let h = r.histories as f64;
        let delay = if r.delays.is_empty() {
            "—".to_string()
        } else {
            format!(
                "{:.1}",
                r.delays.iter().sum::<usize>() as f64 / r.delays.len() as f64
            )
        };
        let _ = writeln!(
            s,
            "{:<18} {:>5} {:>8.2} {:>8.2} {:>20} {:>7} {:>20} {:>6} {:>5} {:>7} {:>7}",
            r.scenario.name(),
            r.episodes,
            r.alarms as f64 / h,
            r.false_alarms as f64 / h,
            share(r.histories_with_false_alarm, r.histories),
            r.withdrawals,
            if r.changes == 0 {
                "—".to_string()
            } else {
                share(r.changes_found, r.changes)
            },
            delay,
            r.mean_f1.map_or("—".into(), |f| format!("{f:.2}")),
            if r.intervals == 0 {
                "—".to_string()
            } else {
                format!("{:.3}", r.intervals_covering as f64 / r.intervals as f64)
            },
            if r.intervals == 0 {
                "—".to_string()
            } else {
                format!("{:.3}", r.mean_interval_width)
            },
        );
    }
    let _ = writeln!(
        s,
        "(false/h: confirmed alarms not within the margin of a true change, per history; h w/ FA: \
         histories with any; found: true changes with a confirmed alarm; [lo–hi]: 95% Wilson \
         intervals of those shares; delay: mean episodes from the change to that alarm; \
         cover/width: 90% weight intervals of the true regimes)"
    );
    for r in results {
        let _ = writeln!(s, "{}: {:.1} s", r.scenario.name(), r.seconds);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_real_hydrology_scenario_simulates_each_dam_in_turn_and_needs_its_files() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/resopsus");
        let settings = DetectionSettings {
            scenarios: vec![Scenario::ResopsChangeFree],
            histories: 3,
            bootstrap: None,
            resops: ["ResOpsUS_1753.csv", "ResOpsUS_1092.csv"]
                .iter()
                .map(|f| dir.join(f))
                .collect(),
            ..DetectionSettings::default()
        };
        let mut seen = Vec::new();
        let r = run(&settings, |_, h| seen.push(h)).unwrap();
        assert_eq!(seen, [0, 1, 2]);
        let r = &r[0];
        assert!(r.true_change_points.is_empty());
        assert_eq!(r.changes, 0);
        // The last history simulates 1753 again (h = 2): its 75 kept water years.
        assert_eq!(r.episodes, 75);
        assert!(r.histories_with_false_alarm <= 3 && r.false_alarms <= r.alarms);
        assert_eq!(r.intervals, 0, "no true ω, no coverage");
        let none = DetectionSettings {
            resops: Vec::new(),
            ..settings
        };
        let err = run(&none, |_, _| {}).unwrap_err();
        assert!(matches!(err, Error::Setting { .. }), "{err}");
    }

    #[test]
    fn wilson_intervals_match_the_textbook_values() {
        let (lo, hi) = wilson(0, 10);
        assert_eq!(lo, 0.0);
        assert!((hi - 0.2775).abs() < 1e-3, "{hi}");
        let (lo, hi) = wilson(2, 40);
        assert!(
            (lo - 0.0138).abs() < 1e-3 && (hi - 0.1650).abs() < 1e-3,
            "{lo} {hi}"
        );
        let (lo, hi) = wilson(10, 10);
        assert!((lo - 0.7225).abs() < 1e-3 && hi == 1.0, "{lo} {hi}");
    }
}
