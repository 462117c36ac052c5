//! `regimewatch segment`: NS-Σ-GIRL change points and per-regime weights over a history.
//!
//! Two cost sources: a precomputed matrix (`--costs FILE.npy`), or an interval cost on
//! demonstrations (`--data PATH`, any loader; a Lake Como daily table — recognised by its header
//! `year,month,day,level,release,inflow,demand`, or forced with `--como` — goes through the
//! paper's pipeline, one episode per year; `--resops FILE` a ResOpsUS reservoir, one episode per
//! water year, docs/reservoirs.md): the behaviour cost (`--cost behaviour`, default), the
//! Σ-GIRL cost (`--cost paper`) or both. With `--data`/`--resops` the JSON carries the episode
//! `labels` and the loader's `warnings` (empty except for ResOpsUS).
//!
//! With `--data`, each change point gets an interval of plausible positions
//! (`search::change_interval`, `--bootstrap B` replicates at `--confidence`, `--bootstrap 0`
//! turns them off): for every segmentation under the behaviour cost (cheap: prefix sums), for
//! the selected segmentation only under the Σ-GIRL cost (each replicate refits ~2·n Σ-GIRL
//! intervals; docs/detection.md gives the times). A precomputed matrix has no episodes to
//! resample, so `--costs` gives none.

use std::path::PathBuf;

use anyhow::Context;

use super::args::{DataArgs, IrlArgs};
use super::replay::ScalingArg;
use regimewatch::cost::behaviour::{BehaviourCost, BehaviourSolution};
use regimewatch::cost::matrix::MatrixCost;
use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
use regimewatch::cost::{IntervalCost, RegimeSolution};
use regimewatch::data::Episode;
use regimewatch::report;
use regimewatch::report::segment::ResultIntervals;
use regimewatch::resops::Warning;
use regimewatch::search::{
    calibrated_segment, change_intervals, run_segment, Calibration, CalibrationSettings,
    ChangeIntervalSettings, ChangeIntervals, PenaltyMode, SegmentResult, SegmentSettings,
};
use regimewatch::uncertainty::{bootstrap_regimes, BootstrapSettings, WeightIntervals};

/// The interval cost of `--data`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CostArg {
    /// The authors' NS-Σ-GIRL cost n·f(ω*) (paper eq. 14): did the intention change?
    Paper,
    /// −log-likelihood of the actions under one linear-Gaussian policy per regime: did the
    /// behaviour change?
    Behaviour,
    /// Both, each under its own calibrated penalty (`--penalty calibrated` required): did the
    /// behaviour change, did the intention change?
    Both,
}

/// Arguments of `regimewatch segment`.
#[derive(Debug, clap::Args)]
pub struct SegmentArgs {
    /// Precomputed interval costs: a (T, T) `.npy` matrix, entry [u][v] = C(u, v), u ≤ v.
    #[arg(long, value_name = "FILE.npy", conflicts_with_all = ["data", "resops"])]
    costs: Option<PathBuf>,
    #[command(flatten)]
    data: DataArgs,
    #[command(flatten)]
    irl: IrlArgs,
    /// The interval cost of `--data`.
    #[arg(long, value_enum, default_value_t = CostArg::Behaviour)]
    cost: CostArg,
    /// `--data` is a Lake Como daily table (detected from its header when not given).
    #[arg(long, conflicts_with = "resops")]
    como: bool,
    /// Lake Como table: reward feature scaling.
    #[arg(long, value_enum, default_value_t = ScalingArg::Raw)]
    feature_scaling: ScalingArg,
    /// Largest number of regimes K: segmentations for k = 1..K.
    #[arg(long, default_value_t = 10)]
    max_regimes: usize,
    /// Minimum regime length in episodes.
    #[arg(long, default_value_t = 2)]
    min_len: usize,
    /// Penalty β per regime of the penalized search: `calibrated` (permutations of whole
    /// episodes set β so that change-free data report a change with probability ≤
    /// --alarm-level; the default with `--cost behaviour` and `both`), `knee` (alias `auto`:
    /// the knee of the k-curve; the default with `--cost paper` and `--costs`, where
    /// calibration costs B + 1 batch runs or is impossible), or a number.
    #[arg(long)]
    penalty: Option<String>,
    /// With `--penalty calibrated`: the largest acceptable false-alarm probability α.
    #[arg(long, default_value_t = 0.05)]
    alarm_level: f64,
    /// With `--penalty calibrated`: the number of permutations.
    #[arg(long, default_value_t = 199)]
    permutations: usize,
    /// The seed of the permutations (`--penalty calibrated`) and of the change-point bootstrap.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Confidence level of the change-point intervals.
    #[arg(long, default_value_t = 0.9)]
    confidence: f64,
    /// Bootstrap replicates (within each regime) for the change-point intervals (0: no
    /// intervals).
    #[arg(long, value_name = "B", default_value_t = 200)]
    bootstrap: usize,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// Runs `regimewatch segment`.
pub fn run(args: SegmentArgs) -> anyhow::Result<()> {
    let penalty = match &args.penalty {
        Some(p) => p.clone(),
        None if args.costs.is_none() && args.cost != CostArg::Paper => "calibrated".into(),
        None => {
            eprintln!(
                "note: the knee rule chooses k (--penalty knee); it is not a test of whether the \
                 changes are real{}",
                if args.costs.is_some() {
                    " (a precomputed cost matrix has no episodes to permute)"
                } else {
                    ": --penalty calibrated tests them (B + 1 batch runs of the Σ-GIRL cost)"
                }
            );
            "knee".into()
        }
    };
    let calibrated = penalty == "calibrated";
    let settings = SegmentSettings {
        max_regimes: args.max_regimes,
        min_len: args.min_len,
        penalty: if calibrated {
            PenaltyMode::Auto // replaced by the calibrated β
        } else {
            penalty.parse::<PenaltyMode>()?
        },
    };
    let calibration = CalibrationSettings {
        alarm_level: args.alarm_level,
        permutations: args.permutations,
        seed: args.seed,
        threads: 0,
    };
    let intervals = (args.bootstrap > 0).then_some(ChangeIntervalSettings {
        confidence: args.confidence,
        replicates: args.bootstrap,
        seed: args.seed,
        threads: 0,
    });
    // Checked before any data loads (errors name the flag through `cli::flag_of`).
    settings.validate()?;
    if calibrated {
        calibration.validate()?;
    }
    if let Some(i) = &intervals {
        i.validate()?;
    }
    let intervals = intervals.as_ref();
    anyhow::ensure!(
        calibrated || args.cost != CostArg::Both,
        "--cost both compares two calibrated tests: add --penalty calibrated"
    );
    let calibration = calibrated.then_some(calibration);
    match (&args.costs, args.data.source()) {
        (Some(path), _) => {
            anyhow::ensure!(
                calibration.is_none(),
                "--penalty calibrated permutes episodes, which a precomputed cost matrix does \
                 not have: pass --data, or a number or `auto`"
            );
            let cost = MatrixCost::from_npy(path)?;
            let none = ResultIntervals::none(
                "a precomputed cost matrix (--costs) has no episodes to resample; pass --data",
            );
            print_result(
                &run_segment(&cost, &settings)?,
                None,
                &none,
                &[],
                None,
                args.json,
            )
            .with_context(|| format!("segmenting {}", path.display()))
        }
        (None, Some(path)) => {
            let (data, warnings) = if args.data.resops.is_some() {
                let r = args.data.load_resops(path)?;
                (r.dataset, r.warnings)
            } else if args.como || super::args::is_como_table(path) {
                (
                    args.data.load_como(path, args.feature_scaling.into())?,
                    Vec::new(),
                )
            } else {
                (args.data.load()?, Vec::new())
            };
            let warnings = warnings.as_slice();
            let what = || format!("segmenting {}", path.display());
            let labels = data.labels.clone();
            // The Σ-GIRL cost of the IRL flags. Under calibration the permutations already run
            // on every core, so each cost table computes its columns on one thread.
            let threads = usize::from(calibration.is_some());
            let sigma_girl = || -> anyhow::Result<SigmaGirlCostSettings> {
                let s = SigmaGirlCostSettings::with_irl(data.gamma, args.irl.settings()?, threads);
                s.validate()?;
                Ok(s)
            };
            match args.cost {
                CostArg::Paper => {
                    let cost_settings = sigma_girl()?;
                    let make = |eps| SigmaGirlCost::with_episodes(cost_settings.clone(), eps);
                    segment_data(
                        &data.episodes,
                        make,
                        &settings,
                        calibration.as_ref(),
                        |r| result_intervals(&data.episodes, make, r, (intervals, Scope::Selected)),
                        (&labels, Some(warnings)),
                        args.json,
                    )
                    .with_context(what)
                }
                CostArg::Behaviour => {
                    let (result, cal) = search_data(
                        &data.episodes,
                        BehaviourCost::with_episodes,
                        &settings,
                        calibration.as_ref(),
                    )
                    .with_context(what)?;
                    let ci = behaviour_intervals(&data.episodes, &result, intervals)
                        .with_context(what)?;
                    let bootstrap = (args.bootstrap > 0).then_some(BootstrapSettings {
                        replicates: args.bootstrap,
                        confidence: args.confidence,
                        seed: args.seed,
                        threads: 0,
                    });
                    let weights =
                        regime_weights(&data, &args.irl.settings()?, bootstrap.as_ref(), &result)
                            .with_context(what)?;
                    print_behaviour(
                        &result,
                        cal.as_ref(),
                        &ci,
                        &weights,
                        (&data, warnings),
                        args.json,
                    )
                }
                CostArg::Both => {
                    let c = calibration
                        .as_ref()
                        .context("--cost both compares two calibrated tests")?;
                    let cost_settings = sigma_girl()?;
                    let intention_cost =
                        |eps| SigmaGirlCost::with_episodes(cost_settings.clone(), eps);
                    let (rb, cb) = calibrated_segment(
                        &data.episodes,
                        BehaviourCost::with_episodes,
                        &settings,
                        c,
                    )
                    .with_context(what)?;
                    let ib =
                        behaviour_intervals(&data.episodes, &rb, intervals).with_context(what)?;
                    let (ri, ci) = calibrated_segment(&data.episodes, intention_cost, &settings, c)
                        .with_context(what)?;
                    let ii = result_intervals(
                        &data.episodes,
                        intention_cost,
                        &ri,
                        (intervals, Scope::Selected),
                    )
                    .with_context(what)?;
                    let verdict = report::segment::behaviour_and_intention(&cb, &ci);
                    if args.json {
                        let with = |mut v: serde_json::Value, cal: &Calibration| {
                            v["calibration"] = serde_json::json!(cal);
                            v
                        };
                        let v = serde_json::json!({
                            "behaviour": with(report::segment::to_json_with_intervals(&rb, &ib), &cb),
                            "intention": with(report::segment::to_json_with_intervals(&ri, &ii), &ci),
                            "verdict": verdict,
                            "labels": labels,
                            "warnings": warnings,
                        });
                        println!("{}", serde_json::to_string_pretty(&v)?);
                    } else {
                        println!("Behaviour (--cost behaviour):");
                        print!(
                            "{}",
                            report::segment::to_table_with_intervals(&rb, &labels, Some(&cb), &ib)
                        );
                        println!("\nIntention (--cost paper, Σ-GIRL):");
                        print!(
                            "{}",
                            report::segment::to_table_with_intervals(&ri, &labels, Some(&ci), &ii)
                        );
                        println!("\nVerdict: {verdict}");
                    }
                    Ok(())
                }
            }
        }
        (None, None) => anyhow::bail!(
            "nothing to segment: pass --data PATH (demonstrations), --resops FILE or --costs \
             FILE.npy"
        ),
    }
}

/// Which segmentations get change-point intervals.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Scope {
    /// Every feasible k and the selected segmentation (cheap costs).
    EveryK,
    /// The selected segmentation only (and the k whose change points are the same): the
    /// Σ-GIRL cost refits ~2·n intervals per replicate.
    Selected,
}

/// The change-point intervals of `result` (settings `None`: `--bootstrap 0`). Segmentations
/// with the same change points share one computation.
fn result_intervals<E: Clone + Sync, C: IntervalCost>(
    episodes: &[E],
    make_cost: impl Fn(Vec<E>) -> regimewatch::Result<C> + Sync,
    result: &SegmentResult<C::Solution>,
    (settings, scope): (Option<&ChangeIntervalSettings>, Scope),
) -> anyhow::Result<ResultIntervals> {
    let Some(settings) = settings else {
        return Ok(ResultIntervals::none("turned off (--bootstrap 0)"));
    };
    let mut done: Vec<(Vec<usize>, ChangeIntervals)> = Vec::new();
    let mut of = |cps: &[usize]| -> anyhow::Result<ChangeIntervals> {
        if let Some((_, ci)) = done.iter().find(|(c, _)| c == cps) {
            return Ok(ci.clone());
        }
        let ci = change_intervals(episodes, &make_cost, cps, result.min_len, settings)
            .with_context(|| format!("change-point intervals of {cps:?}"))?;
        done.push((cps.to_vec(), ci.clone()));
        Ok(ci)
    };
    let selected = result
        .selected()
        .map(|s| of(&s.change_points))
        .transpose()?;
    let selected_cps = result.selected().map(|s| s.change_points.as_slice());
    let mut by_k = Vec::with_capacity(result.segmentations.len());
    for k in &result.segmentations {
        by_k.push(match &k.segmentation {
            Some(s)
                if scope == Scope::EveryK || Some(s.change_points.as_slice()) == selected_cps =>
            {
                Some(of(&s.change_points)?)
            }
            _ => None,
        });
    }
    Ok(ResultIntervals {
        by_k,
        selected,
        computed_for: match scope {
            Scope::EveryK => "every segmentation".into(),
            Scope::Selected => "the selected segmentation only (Σ-GIRL cost)".into(),
        },
        missing: None,
    })
}

/// The change-point intervals of a behaviour-cost result, for every segmentation: the
/// replicates resample the episodes' least-squares statistics (the same costs as resampling
/// the episodes, without a pass over their steps per replicate).
fn behaviour_intervals(
    episodes: &[Episode],
    result: &SegmentResult<BehaviourSolution>,
    settings: Option<&ChangeIntervalSettings>,
) -> anyhow::Result<ResultIntervals> {
    let stats = episodes
        .iter()
        .enumerate()
        .map(|(t, e)| BehaviourCost::episode_stats(e, t))
        .collect::<regimewatch::Result<Vec<_>>>()?;
    result_intervals(
        &stats,
        BehaviourCost::with_episode_stats,
        result,
        (settings, Scope::EveryK),
    )
}

/// Search the cost `make_cost` builds from the episodes (calibrated or not), add the
/// change-point intervals `intervals` computes, then print.
fn segment_data<C>(
    episodes: &[Episode],
    make_cost: impl Fn(Vec<Episode>) -> regimewatch::Result<C> + Sync,
    settings: &SegmentSettings,
    calibration: Option<&CalibrationSettings>,
    intervals: impl FnOnce(&SegmentResult<C::Solution>) -> anyhow::Result<ResultIntervals>,
    (labels, warnings): (&[String], Option<&[Warning]>),
    json: bool,
) -> anyhow::Result<()>
where
    C: IntervalCost,
    C::Solution: RegimeSolution,
{
    let (result, calibration) = search_data(episodes, &make_cost, settings, calibration)?;
    let intervals = intervals(&result)?;
    print_result(
        &result,
        calibration.as_ref(),
        &intervals,
        labels,
        warnings,
        json,
    )
}

/// The search of the cost `make_cost` builds from the episodes: calibrated when
/// `calibration` is given, else with the penalty of `settings`.
fn search_data<C>(
    episodes: &[Episode],
    make_cost: impl Fn(Vec<Episode>) -> regimewatch::Result<C> + Sync,
    settings: &SegmentSettings,
    calibration: Option<&CalibrationSettings>,
) -> anyhow::Result<(SegmentResult<C::Solution>, Option<Calibration>)>
where
    C: IntervalCost,
{
    Ok(match calibration {
        None => {
            let n = episodes.len();
            let cost = make_cost(episodes.to_vec())
                .with_context(|| format!("building the interval cost on {n} episodes"))?;
            (run_segment(&cost, settings)?, None)
        }
        Some(c) => {
            let (result, calibration) = calibrated_segment(episodes, &make_cost, settings, c)?;
            (result, Some(calibration))
        }
    })
}

/// What each regime of a behaviour segmentation balances: Σ-GIRL on the regime's episodes
/// (the `fit` pipeline of the IRL flags), with episode-bootstrap intervals.
struct RegimeWeights {
    regimes: Vec<RegimeWeight>,
}

/// One selected regime: (start, end), the fit's ω or why there is none, the intervals.
type RegimeWeight = (
    (usize, usize),
    Result<Vec<f64>, String>,
    Option<WeightIntervals>,
);

fn regime_weights(
    data: &regimewatch::data::Dataset,
    irl: &regimewatch::fit::IrlSettings,
    bootstrap: Option<&BootstrapSettings>,
    result: &SegmentResult<BehaviourSolution>,
) -> anyhow::Result<RegimeWeights> {
    let Some(s) = result.selected() else {
        return Ok(RegimeWeights {
            regimes: Vec::new(),
        });
    };
    let spans: Vec<(usize, usize)> = s.regimes.iter().map(|r| (r.start, r.end)).collect();
    let fits: Vec<Result<Vec<f64>, String>> = spans
        .iter()
        .map(|&(a, b)| {
            regimewatch::fit::fit_episodes(
                &data.episodes[a..=b],
                data.gamma,
                &data.state_names,
                data.feature_names.clone(),
                irl,
            )
            .map(|f| f.solution.weights)
            .map_err(|e| e.to_string())
        })
        .collect();
    let intervals = match bootstrap {
        Some(b) if fits.iter().all(Result::is_ok) => {
            bootstrap_regimes(&data.episodes, data.gamma, &spans, irl, b)?
                .into_iter()
                .map(Some)
                .collect()
        }
        _ => vec![None; spans.len()],
    };
    Ok(RegimeWeights {
        regimes: spans
            .into_iter()
            .zip(fits)
            .zip(intervals)
            .map(|((s, f), u)| (s, f, u))
            .collect(),
    })
}

fn print_behaviour(
    result: &SegmentResult<BehaviourSolution>,
    calibration: Option<&Calibration>,
    intervals: &ResultIntervals,
    weights: &RegimeWeights,
    (data, warnings): (&regimewatch::data::Dataset, &[Warning]),
    json: bool,
) -> anyhow::Result<()> {
    if json {
        let mut v = result_json(result, calibration, intervals, &data.labels, Some(warnings))?;
        if let Some(regimes) = v["penalized"]["regimes"].as_array_mut() {
            for (g, (_, w, u)) in regimes.iter_mut().zip(&weights.regimes) {
                match w {
                    Ok(w) => g["weights"] = serde_json::json!(w),
                    Err(why) => g["weights_note"] = serde_json::json!(why),
                }
                g["weights_method"] = serde_json::json!("sigma-girl on the regime's episodes");
                if let Some(u) = u {
                    g["weights_ci"] = serde_json::json!(u.intervals);
                    g["uncertainty"] = serde_json::json!(u);
                }
            }
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    print!(
        "{}",
        report::segment::to_table_with_intervals(result, &data.labels, calibration, intervals)
    );
    if !weights.regimes.is_empty() {
        println!("\nWhat each selected regime balances (Σ-GIRL on its episodes):");
        for ((a, b), w, u) in &weights.regimes {
            let span = report::watch::span_text(&data.labels, *a, *b, "ep");
            match w {
                Ok(w) => println!(
                    "  {span:<24} {}",
                    report::weights::named_with_intervals(
                        &data.feature_names,
                        Some(w),
                        u.as_ref().map(|u| u.intervals.as_slice())
                    )
                ),
                Err(why) => println!("  {span:<24} no weights: {why}"),
            }
        }
        if let Some(Some(u)) = weights.regimes.first().map(|r| &r.2) {
            println!(
                "  [intervals: {:.0}% episode-bootstrap percentile intervals, {} replicates per \
                 regime]",
                100.0 * u.confidence,
                u.replicates
            );
        }
    }
    Ok(())
}

/// Adds the episodes' labels and the loader's warnings (`None`: a cost matrix, which has
/// neither) to a JSON result.
fn with_provenance(
    v: &mut serde_json::Value,
    labels: &[String],
    warnings: Option<&[Warning]>,
) -> anyhow::Result<()> {
    if let Some(w) = warnings {
        v["labels"] = serde_json::json!(labels);
        v["warnings"] = serde_json::to_value(w)?;
    }
    Ok(())
}

/// The shared tail of every cost source: print the result (with its change-point intervals
/// and the calibration).
/// The `segment --json` object of a result: segmentations with their change-point intervals,
/// labels and warnings, and the calibration when there is one.
fn result_json<S: RegimeSolution>(
    result: &SegmentResult<S>,
    calibration: Option<&Calibration>,
    intervals: &ResultIntervals,
    labels: &[String],
    warnings: Option<&[Warning]>,
) -> anyhow::Result<serde_json::Value> {
    let mut v = report::segment::to_json_with_intervals(result, intervals);
    with_provenance(&mut v, labels, warnings)?;
    if let Some(c) = calibration {
        v["calibration"] = serde_json::to_value(c)?;
    }
    Ok(v)
}

fn print_result<S: RegimeSolution>(
    result: &SegmentResult<S>,
    calibration: Option<&Calibration>,
    intervals: &ResultIntervals,
    labels: &[String],
    warnings: Option<&[Warning]>,
    json: bool,
) -> anyhow::Result<()> {
    if json {
        let v = result_json(result, calibration, intervals, labels, warnings)?;
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!(
            "{}",
            report::segment::to_table_with_intervals(result, labels, calibration, intervals)
        );
    }
    Ok(())
}
