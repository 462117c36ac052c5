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
use regimewatch::cost::matrix::MatrixCost;
use regimewatch::cost::registry::CostKind;
use regimewatch::cost::RegimeSolution;
use regimewatch::fit::uncertainty::BootstrapSettings;
use regimewatch::report;
use regimewatch::report::segment::ResultIntervals;
use regimewatch::resops::Warning;
use regimewatch::search::{
    run_segment, Calibration, CalibrationSettings, ChangeIntervalSettings, PenaltyMode,
    SegmentResult, SegmentSettings,
};
use regimewatch::studies::segment::{segment_both, segment_data, SegmentDataSettings};

/// The `--cost` value that is not one registered cost: both questions at once.
const BOTH: (&str, &str) = (
    "both",
    "The behaviour and the paper cost, each under its own calibrated penalty (--penalty \
     calibrated required): did the behaviour change, did the intention change?",
);

/// The interval cost of `--data`: a registered cost over episodes, or both.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CostArg {
    One(CostKind),
    Both,
}

fn cost_arg() -> impl clap::builder::TypedValueParser<Value = CostArg> {
    use clap::builder::TypedValueParser as _;
    super::args::episode_cost(&[BOTH]).map(|name| match name.as_str() {
        "both" => CostArg::Both,
        n => CostArg::One(n.parse().expect("clap accepts only the listed names")),
    })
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
    /// The interval cost of `--data` (a name of the cost registry, or `both`).
    #[arg(long, value_name = "COST", value_parser = cost_arg(),
          default_value = SegmentDataSettings::default().cost.name())]
    cost: CostArg,
    /// `--data` is a Lake Como daily table (detected from its header when not given).
    #[arg(long, conflicts_with = "resops")]
    como: bool,
    /// Lake Como table: reward feature scaling.
    #[arg(long, value_enum, default_value_t = ScalingArg::Raw)]
    feature_scaling: ScalingArg,
    /// Largest number of regimes K: segmentations for k = 1..K.
    #[arg(long, default_value_t = SegmentSettings::default().max_regimes)]
    max_regimes: usize,
    /// Minimum regime length in episodes.
    #[arg(long, default_value_t = SegmentSettings::default().min_len)]
    min_len: usize,
    /// Penalty β per regime of the penalized search: `calibrated` (permutations of whole
    /// episodes set β so that change-free data report a change with probability ≤
    /// --alarm-level; the default with `--cost behaviour` and `both`), `knee` (alias `auto`:
    /// the knee of the k-curve; the default with `--cost paper` and `--costs`, where
    /// calibration costs B + 1 batch runs or is impossible), or a number.
    #[arg(long)]
    penalty: Option<String>,
    /// With `--penalty calibrated`: the largest acceptable false-alarm probability α.
    #[arg(long, default_value_t = CalibrationSettings::default().alarm_level)]
    alarm_level: f64,
    /// With `--penalty calibrated`: the number of permutations.
    #[arg(long, default_value_t = CalibrationSettings::default().permutations)]
    permutations: usize,
    /// The seed of the permutations (`--penalty calibrated`) and of the change-point bootstrap.
    #[arg(long, default_value_t = CalibrationSettings::default().seed)]
    seed: u64,
    /// Confidence level of the change-point intervals.
    #[arg(long, default_value_t = ChangeIntervalSettings::default().confidence)]
    confidence: f64,
    /// Bootstrap replicates (within each regime) for the change-point intervals (0: no
    /// intervals).
    #[arg(long, value_name = "B", default_value_t = ChangeIntervalSettings::default().replicates)]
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
        None if args.costs.is_none() && args.cost != CostArg::One(CostKind::Paper) => {
            "calibrated".into()
        }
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
            let labels = &data.labels;
            let seg_settings = SegmentDataSettings {
                cost: match args.cost {
                    CostArg::One(kind) => kind,
                    CostArg::Both => CostKind::Behaviour,
                },
                search: settings.clone(),
                calibration: calibration.clone(),
                intervals: intervals.cloned(),
                bootstrap: bootstrap.clone(),
                irl: args.irl.settings()?,
                regime_weights: true,
            };
            seg_settings.validate()?;
            match args.cost {
                CostArg::One(_) => {
                    let seg = segment_data(&data, &seg_settings).with_context(what)?;
                    if args.json {
                        let v = report::segment::behaviour_json(&seg, labels, warnings);
                        println!("{}", serde_json::to_string_pretty(&v)?);
                    } else {
                        print!(
                            "{}",
                            report::segment::behaviour_text(&seg, labels, &data.feature_names)
                        );
                    }
                    Ok(())
                }
                CostArg::Both => {
                    let (b, i) = segment_both(&data, &seg_settings).with_context(what)?;
                    let (cb, ci) = match (&b.calibration, &i.calibration) {
                        (Some(cb), Some(ci)) => (cb, ci),
                        _ => anyhow::bail!("--cost both compares two calibrated tests"),
                    };
                    let verdict = report::segment::behaviour_and_intention(cb, ci);
                    if args.json {
                        let with = |mut v: serde_json::Value, cal: &Calibration| {
                            v["calibration"] = serde_json::json!(cal);
                            v
                        };
                        let v = serde_json::json!({
                            "behaviour": with(report::segment::to_json_with_intervals(&b.result, &b.intervals), cb),
                            "intention": with(report::segment::to_json_with_intervals(&i.result, &i.intervals), ci),
                            "verdict": verdict,
                            "labels": labels,
                            "warnings": warnings,
                        });
                        println!("{}", serde_json::to_string_pretty(&v)?);
                    } else {
                        println!("Behaviour (--cost behaviour):");
                        print!(
                            "{}",
                            report::segment::to_table_with_intervals(
                                &b.result,
                                labels,
                                Some(cb),
                                &b.intervals
                            )
                        );
                        println!("\nIntention (--cost paper, Σ-GIRL):");
                        print!(
                            "{}",
                            report::segment::to_table_with_intervals(
                                &i.result,
                                labels,
                                Some(ci),
                                &i.intervals
                            )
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
