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
use regimewatch::data::Dataset;
use regimewatch::report;
use regimewatch::search::{run_segment, PenaltyMode, SegmentSettings};

/// The interval cost of `--data`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CostArg {
    /// The authors' NS-Σ-GIRL cost n·f(ω*) (paper eq. 14): did the intention change?
    Paper,
    /// −log-likelihood of the actions under one linear-Gaussian policy per regime: did the
    /// behaviour change?
    Behaviour,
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
    /// Penalty β per regime of the penalized search, or `auto` (knee of the k-curve).
    #[arg(long, default_value = "auto")]
    penalty: String,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// Runs `regimewatch segment`.
pub fn run(args: SegmentArgs) -> anyhow::Result<()> {
    let settings = SegmentSettings {
        max_regimes: args.max_regimes,
        min_len: args.min_len,
        penalty: args.penalty.parse::<PenaltyMode>()?,
    };
    // Checked before any data loads (errors name the flag through `cli::flag_of`).
    settings.validate()?;
    match (&args.costs, &args.data.data) {
        (Some(path), _) => {
            let cost = MatrixCost::from_npy(path)?;
            segment_and_print(&cost, &settings, &[], args.json)
                .with_context(|| format!("segmenting {}", path.display()))
        }
        (None, Some(path)) => {
            let data = if args.como || super::args::is_como_table(path) {
                args.data.load_como(path, args.feature_scaling.into())?
            } else {
                args.data.load()?
            };
            let what = || format!("segmenting {}", path.display());
            match args.cost {
                CostArg::Paper => {
                    let cost = sigma_girl_cost(&args.irl, data.clone())?;
                    segment_and_print(&cost, &settings, &data.labels, args.json).with_context(what)
                }
                CostArg::Behaviour => {
                    let cost =
                        BehaviourCost::with_episodes(data.episodes.clone()).with_context(what)?;
                    segment_and_print(&cost, &settings, &data.labels, args.json).with_context(what)
                }
            }
        }
        (None, None) => anyhow::bail!(
            "nothing to segment: pass --data PATH (demonstrations) or --costs FILE.npy"
        ),
    }
}

/// The Σ-GIRL interval cost on a dataset, configured by the IRL flags.
fn sigma_girl_cost(irl: &IrlArgs, data: Dataset) -> anyhow::Result<SigmaGirlCost> {
    let settings = SigmaGirlCostSettings::with_irl(data.gamma, irl.settings()?, 0);
    settings.validate()?;
    let n = data.episodes.len();
    SigmaGirlCost::with_episodes(settings, data.episodes)
        .with_context(|| format!("building the Σ-GIRL interval cost on {n} episodes"))
}

/// The shared tail of every cost source: search, then print.
fn segment_and_print<C: IntervalCost>(
    cost: &C,
    settings: &SegmentSettings,
    labels: &[String],
    json: bool,
) -> anyhow::Result<()>
where
    C::Solution: RegimeSolution,
{
    let result = run_segment(cost, settings)?;
    if json {
        println!(
            "{}",
            serde_json::to_string_pretty(&report::segment::to_json(&result))?
        );
    } else {
        print!("{}", report::segment::to_table(&result, labels));
    }
    Ok(())
}
