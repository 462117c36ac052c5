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
use regimewatch::cost::behaviour::BehaviourCost;
use regimewatch::cost::matrix::MatrixCost;
use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
use regimewatch::cost::{IntervalCost, RegimeSolution};
use regimewatch::data::Episode;
use regimewatch::report;
use regimewatch::report::segment::ResultIntervals;
use regimewatch::resops::Warning;
use regimewatch::search::{
    calibrated_segment, run_segment, Calibration, CalibrationSettings, ChangeIntervalSettings,
    PenaltyMode, SegmentResult, SegmentSettings,
};
use regimewatch::segment::{
    behaviour_intervals, result_intervals, search_data, segment_behaviour,
    BehaviourSegmentSettings, IntervalScope,
};
use regimewatch::uncertainty::BootstrapSettings;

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

/// The calibration, the change-point intervals and the whole-record weight bootstrap that
/// `segment` and `fleet` build from `--alarm-level`, `--permutations`, `--confidence`,
/// `--bootstrap` and `--seed` (the intervals and the bootstrap `None` for `--bootstrap 0`).
pub(crate) fn resampling_settings(
    alarm_level: f64,
    permutations: usize,
    confidence: f64,
    bootstrap: usize,
    seed: u64,
) -> (
    CalibrationSettings,
    Option<ChangeIntervalSettings>,
    Option<BootstrapSettings>,
) {
    let calibration = CalibrationSettings {
        alarm_level,
        permutations,
        seed,
        threads: 0,
    };
    let intervals = (bootstrap > 0).then_some(ChangeIntervalSettings {
        confidence,
        replicates: bootstrap,
        seed,
        threads: 0,
    });
    let bootstrap = (bootstrap > 0).then_some(BootstrapSettings {
        replicates: bootstrap,
        confidence,
        seed,
        threads: 0,
    });
    (calibration, intervals, bootstrap)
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
    let (calibration, intervals, bootstrap) = resampling_settings(
        args.alarm_level,
        args.permutations,
        args.confidence,
        args.bootstrap,
        args.seed,
    );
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
                        |r| {
                            Ok(result_intervals(
                                &data.episodes,
                                make,
                                r,
                                (intervals, IntervalScope::Selected),
                            )?)
                        },
                        (&labels, Some(warnings)),
                        args.json,
                    )
                    .with_context(what)
                }
                CostArg::Behaviour => {
                    let seg_settings = BehaviourSegmentSettings {
                        search: settings.clone(),
                        calibration: calibration.clone(),
                        intervals: intervals.cloned(),
                        bootstrap: bootstrap.clone(),
                        irl: args.irl.settings()?,
                    };
                    let seg = segment_behaviour(&data, &seg_settings).with_context(what)?;
                    if args.json {
                        let v = report::segment::behaviour_json(&seg, &data.labels, warnings);
                        println!("{}", serde_json::to_string_pretty(&v)?);
                    } else {
                        print!(
                            "{}",
                            report::segment::behaviour_text(
                                &seg,
                                &data.labels,
                                &data.feature_names
                            )
                        );
                    }
                    Ok(())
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
                        (intervals, IntervalScope::Selected),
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

/// The shared tail of every cost source: print the result (with its change-point intervals
/// and the calibration).
fn print_result<S: RegimeSolution>(
    result: &SegmentResult<S>,
    calibration: Option<&Calibration>,
    intervals: &ResultIntervals,
    labels: &[String],
    warnings: Option<&[Warning]>,
    json: bool,
) -> anyhow::Result<()> {
    if json {
        let v = report::segment::to_json_full(result, calibration, intervals, labels, warnings);
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!(
            "{}",
            report::segment::to_table_with_intervals(result, labels, calibration, intervals)
        );
    }
    Ok(())
}
