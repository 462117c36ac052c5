//! `regimewatch segment`: NS-Σ-GIRL change points and per-regime weights over a history.
//!
//! Two cost sources: a precomputed matrix (`--costs FILE.npy`), or an interval cost on
//! demonstrations (`--data PATH`, any loader; a Lake Como daily table — recognised by its header
//! `year,month,day,level,release,inflow,demand`, or forced with `--como` — goes through the
//! paper's pipeline, one episode per year): the Σ-GIRL cost (`--cost paper`, default) or the
//! behaviour cost (`--cost behaviour`).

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
use regimewatch::search::{
    calibrated_segment, run_segment, Calibration, CalibrationSettings, PenaltyMode, SegmentResult,
    SegmentSettings,
};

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
    #[arg(long, value_name = "FILE.npy", conflicts_with = "data")]
    costs: Option<PathBuf>,
    #[command(flatten)]
    data: DataArgs,
    #[command(flatten)]
    irl: IrlArgs,
    /// The interval cost of `--data`.
    #[arg(long, value_enum, default_value_t = CostArg::Paper)]
    cost: CostArg,
    /// `--data` is a Lake Como daily table (detected from its header when not given).
    #[arg(long)]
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
    /// Penalty β per regime of the penalized search: `auto` (knee of the k-curve), a number, or
    /// `calibrated` (with `--data`: permutations of whole episodes set β so that change-free
    /// data report a change with probability ≤ --alarm-level).
    #[arg(long, default_value = "auto")]
    penalty: String,
    /// With `--penalty calibrated`: the largest acceptable false-alarm probability α.
    #[arg(long, default_value_t = 0.05)]
    alarm_level: f64,
    /// With `--penalty calibrated`: the number of permutations.
    #[arg(long, default_value_t = 199)]
    permutations: usize,
    /// With `--penalty calibrated`: the seed of the permutations.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// Runs `regimewatch segment`.
pub fn run(args: SegmentArgs) -> anyhow::Result<()> {
    let calibrated = args.penalty == "calibrated";
    let settings = SegmentSettings {
        max_regimes: args.max_regimes,
        min_len: args.min_len,
        penalty: if calibrated {
            PenaltyMode::Auto // replaced by the calibrated β
        } else {
            args.penalty.parse::<PenaltyMode>()?
        },
    };
    let calibration = CalibrationSettings {
        alarm_level: args.alarm_level,
        permutations: args.permutations,
        seed: args.seed,
        threads: 0,
    };
    // Checked before any data loads (errors name the flag through `cli::flag_of`).
    settings.validate()?;
    if calibrated {
        calibration.validate()?;
    }
    anyhow::ensure!(
        calibrated || args.cost != CostArg::Both,
        "--cost both compares two calibrated tests: add --penalty calibrated"
    );
    let calibration = calibrated.then_some(calibration);
    match (&args.costs, &args.data.data) {
        (Some(path), _) => {
            anyhow::ensure!(
                calibration.is_none(),
                "--penalty calibrated permutes episodes, which a precomputed cost matrix does \
                 not have: pass --data, or a number or `auto`"
            );
            let cost = MatrixCost::from_npy(path)?;
            print_result(&run_segment(&cost, &settings)?, None, &[], args.json)
                .with_context(|| format!("segmenting {}", path.display()))
        }
        (None, Some(path)) => {
            let data = if args.como || super::args::is_como_table(path) {
                args.data.load_como(path, args.feature_scaling.into())?
            } else {
                args.data.load()?
            };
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
                    segment_data(
                        data.episodes,
                        |eps| SigmaGirlCost::with_episodes(cost_settings.clone(), eps),
                        &settings,
                        calibration.as_ref(),
                        &labels,
                        args.json,
                    )
                    .with_context(what)
                }
                CostArg::Behaviour => segment_data(
                    data.episodes,
                    BehaviourCost::with_episodes,
                    &settings,
                    calibration.as_ref(),
                    &labels,
                    args.json,
                )
                .with_context(what),
                CostArg::Both => {
                    let c = calibration
                        .as_ref()
                        .context("--cost both compares two calibrated tests")?;
                    let cost_settings = sigma_girl()?;
                    let (rb, cb) = calibrated_segment(
                        &data.episodes,
                        BehaviourCost::with_episodes,
                        &settings,
                        c,
                    )
                    .with_context(what)?;
                    let (ri, ci) = calibrated_segment(
                        &data.episodes,
                        |eps| SigmaGirlCost::with_episodes(cost_settings.clone(), eps),
                        &settings,
                        c,
                    )
                    .with_context(what)?;
                    let verdict = report::segment::behaviour_and_intention(&cb, &ci);
                    if args.json {
                        let with = |mut v: serde_json::Value, cal: &Calibration| {
                            v["calibration"] = serde_json::json!(cal);
                            v
                        };
                        let v = serde_json::json!({
                            "behaviour": with(report::segment::to_json(&rb), &cb),
                            "intention": with(report::segment::to_json(&ri), &ci),
                            "verdict": verdict,
                        });
                        println!("{}", serde_json::to_string_pretty(&v)?);
                    } else {
                        println!("Behaviour (--cost behaviour):");
                        print!(
                            "{}",
                            report::segment::to_table_calibrated(&rb, &labels, &cb)
                        );
                        println!("\nIntention (--cost paper, Σ-GIRL):");
                        print!(
                            "{}",
                            report::segment::to_table_calibrated(&ri, &labels, &ci)
                        );
                        println!("\nVerdict: {verdict}");
                    }
                    Ok(())
                }
            }
        }
        (None, None) => anyhow::bail!(
            "nothing to segment: pass --data PATH (demonstrations) or --costs FILE.npy"
        ),
    }
}

/// Search the cost `make_cost` builds from the episodes (calibrated or not), then print.
fn segment_data<C>(
    episodes: Vec<Episode>,
    make_cost: impl Fn(Vec<Episode>) -> regimewatch::Result<C> + Sync,
    settings: &SegmentSettings,
    calibration: Option<&CalibrationSettings>,
    labels: &[String],
    json: bool,
) -> anyhow::Result<()>
where
    C: IntervalCost,
    C::Solution: RegimeSolution,
{
    match calibration {
        None => {
            let n = episodes.len();
            let cost = make_cost(episodes)
                .with_context(|| format!("building the interval cost on {n} episodes"))?;
            print_result(&run_segment(&cost, settings)?, None, labels, json)
        }
        Some(c) => {
            let (result, calibration) = calibrated_segment(&episodes, make_cost, settings, c)?;
            print_result(&result, Some(&calibration), labels, json)
        }
    }
}

/// The shared tail of every cost source: print the result (and the calibration).
fn print_result<S: RegimeSolution>(
    result: &SegmentResult<S>,
    calibration: Option<&Calibration>,
    labels: &[String],
    json: bool,
) -> anyhow::Result<()> {
    if json {
        let mut v = report::segment::to_json(result);
        if let Some(c) = calibration {
            v["calibration"] = serde_json::to_value(c)?;
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        match calibration {
            None => print!("{}", report::segment::to_table(result, labels)),
            Some(c) => print!(
                "{}",
                report::segment::to_table_calibrated(result, labels, c)
            ),
        }
    }
    Ok(())
}
