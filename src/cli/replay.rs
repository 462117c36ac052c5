//! `regimewatch replay`: a Lake Como history streamed year by year through the incremental
//! NS-Σ-GIRL engine (the main job); or, with `--resops FILE`, a ResOpsUS reservoir water year
//! by water year (docs/reservoirs.md). Without `--data` it replays the fixture embedded in the
//! binary.

use std::io::IsTerminal as _;
use std::path::PathBuf;

use anyhow::Context;

use super::args::{BootstrapArgs, ConfirmArgs, IrlArgs};
use regimewatch::como::features::FEATURE_NAMES;
use regimewatch::como::{DailyTable, FeatureScaling, PipelineSettings};
use regimewatch::report;
use regimewatch::search::{EngineSettings, SegmentSettings, Watch};
use regimewatch::watch::replay::{self, ReplaySettings};
use regimewatch::watch::watcher::WatcherSettings;

/// Feature scaling, as the command line names it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ScalingArg {
    /// The features as defined by the paper's eqs. 16–18.
    Raw,
    /// Each feature min-max scaled to [−1, 0] over the data (the authors' notebook).
    Minmax,
}

impl From<ScalingArg> for FeatureScaling {
    fn from(s: ScalingArg) -> Self {
        match s {
            ScalingArg::Raw => FeatureScaling::Raw,
            ScalingArg::Minmax => FeatureScaling::MinMax,
        }
    }
}

/// Arguments of `regimewatch replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// A daily table (year,month,day,level,release,inflow,demand) to replay instead of the
    /// embedded 1946–2010 fixture.
    #[arg(long, value_name = "FILE.csv")]
    data: Option<PathBuf>,
    /// A ResOpsUS reservoir file to replay instead, one water year at a time (labelled by the
    /// year it ends in; warnings to stderr and into the JSON; docs/reservoirs.md). Without a
    /// file: the real reservoir embedded in the binary (Nimrod Lake, ResOpsUS 1092).
    #[arg(long, value_name = "FILE", conflicts_with = "data", num_args = 0..=1)]
    resops: Option<Option<PathBuf>>,
    /// With `--resops`: the GRanD table (columns `id`, `cap_mcm`) for the capacity checks
    /// [default: `reservoirs.csv` beside the file, if there is one].
    #[arg(long, value_name = "FILE", requires = "resops")]
    grand: Option<PathBuf>,
    /// With `--resops`: every warning is an error.
    #[arg(long, requires = "resops")]
    strict: bool,
    /// ResOpsUS: keep missing inflows and releases missing instead of reconstructing them by
    /// mass balance (storage change, the other flow and evaporation; docs/reservoirs.md).
    #[arg(long)]
    no_reconstruction: bool,
    /// Largest number of regimes K: segmentations for k = 1..K.
    #[arg(long, default_value_t = SegmentSettings::default().max_regimes)]
    max_regimes: usize,
    /// Minimum regime length in years.
    #[arg(long, default_value_t = SegmentSettings::default().min_len)]
    min_len: usize,
    /// `calibrated` (default): alarms only for changes confirmed by the calibrated test after
    /// every year (the status line shows the provisional knee answer); `knee` (or `auto`):
    /// today's knee of the loss curve, every change of it an (unconfirmed) event; or a fixed
    /// penalty β per regime.
    #[arg(long, default_value = "calibrated")]
    penalty: String,
    #[command(flatten)]
    costs: super::args::WatchCostArgs,
    #[command(flatten)]
    confirm: ConfirmArgs,
    /// Discount factor γ.
    #[arg(long, default_value_t = regimewatch::como::pipeline::DEFAULT_GAMMA)]
    gamma: f64,
    /// Each interval's IRL pipeline (the same flags as `fit`, `segment` and `monitor`).
    #[command(flatten)]
    irl: IrlArgs,
    /// Reward feature scaling.
    #[arg(long, value_enum, default_value_t = ScalingArg::Raw)]
    feature_scaling: ScalingArg,
    #[command(flatten)]
    bootstrap: BootstrapArgs,
    /// Directory for the figures (SVG).
    #[arg(long, value_name = "DIR", default_value = "out")]
    out: PathBuf,
    /// Do not write figures.
    #[arg(long)]
    no_figures: bool,
    /// Print one JSON object (the `segment --json` object plus `start_year` and `events`)
    /// instead of the running text.
    #[arg(long)]
    json: bool,
    #[command(flatten)]
    http: super::args::HttpArgs,
    /// Years per second to play the history at (0: as fast as it computes). With `--http`
    /// the dashboard then keeps serving the final state until Ctrl-C.
    #[arg(long, value_name = "YEARS_PER_S", default_value_t = 0.0)]
    speed: f64,
}

/// Runs `regimewatch replay`.
pub fn run(args: ReplayArgs) -> anyhow::Result<()> {
    let (penalty, calibrated) = super::args::watched_penalty(&args.penalty)?;
    let settings = ReplaySettings {
        pipeline: PipelineSettings {
            gamma: args.gamma,
            feature_scaling: args.feature_scaling.into(),
        },
        watcher: WatcherSettings {
            engine: EngineSettings {
                segment: SegmentSettings {
                    max_regimes: args.max_regimes,
                    min_len: args.min_len,
                    penalty,
                },
                watch: Watch::Penalized,
            },
            irl: args.irl.settings()?,
            threads: 0,
            cost: args.costs.cost,
            confirm_cost: args.costs.confirm_cost,
        },
        bootstrap: args.bootstrap.settings()?,
        confirm: if calibrated {
            Some(
                args.confirm
                    .settings(args.bootstrap.seed, args.max_regimes, args.min_len)?,
            )
        } else {
            None
        },
    };
    settings.validate()?;
    // A Lake Como daily table (the file or the embedded fixture), or a ResOpsUS reservoir.
    enum Source {
        Como(DailyTable),
        Resops(Box<regimewatch::resops::Reservoir>),
    }
    let (source, what) = match (&args.resops, &args.data) {
        (Some(Some(path)), _) => (
            Source::Resops(Box::new(super::args::load_resops(
                path,
                args.grand.clone(),
                args.strict,
                Some(args.gamma),
                !args.no_reconstruction,
            )?)),
            path.display().to_string(),
        ),
        (Some(None), _) => (
            Source::Resops(Box::new(super::args::load_resops_fixture(
                args.grand.clone(),
                args.strict,
                Some(args.gamma),
                !args.no_reconstruction,
            )?)),
            format!("embedded {}", super::args::RESOPS_FIXTURE_NAME),
        ),
        (None, Some(path)) => (
            Source::Como(DailyTable::read_csv(path)?),
            path.display().to_string(),
        ),
        (None, None) => (
            Source::Como(regimewatch::como::fixture_table()?),
            regimewatch::como::fixture::FIXTURE_NAME.to_string(),
        ),
    };
    let (year_numbers, names, unit): (Vec<i32>, Vec<String>, &str) = match &source {
        Source::Como(table) => (
            table.years(),
            FEATURE_NAMES.iter().map(|s| s.to_string()).collect(),
            "years",
        ),
        Source::Resops(r) => (
            r.summary.kept.clone(),
            r.dataset.feature_names.clone(),
            "water years",
        ),
    };
    let years = year_numbers.len();
    let bar = if args.json || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(years as u64)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:30}] {pos}/{len} years, {elapsed}")
            .expect("valid template"),
    );
    bar.set_message("replaying");
    if !args.json {
        println!(
            "Replaying {what}: {years} {unit}, one at a time (regimes of ≥ {} years, K = {}, \
             weights: {})",
            args.min_len,
            args.max_regimes,
            names.join(" · ")
        );
    }
    let year_labels: Vec<String> = year_numbers.iter().map(i32::to_string).collect();
    anyhow::ensure!(
        args.speed >= 0.0 && args.speed.is_finite(),
        "--speed {}: expected years per second ≥ 0 (0: as fast as it computes)",
        args.speed
    );
    let pace = (args.speed > 0.0).then(|| std::time::Duration::from_secs_f64(1.0 / args.speed));
    // The dashboard: the replay's records in the monitor's shape, then the final result.
    let shutdown = if args.http.http.is_some() {
        regimewatch::transport::Shutdown::on_signals()?
    } else {
        regimewatch::transport::Shutdown::new()
    };
    let dashboard = args.http.start()?;
    let stream = stream_name(&source_path(&args), &what);
    let hub = dashboard.as_ref().map(|(_, sender)| sender.clone());
    if let Some(h) = &hub {
        h.send(regimewatch::dashboard::records::opened(
            &stream, "replay", unit, &names,
        ));
    }
    let on_year = |update: &regimewatch::watch::watcher::Update,
                   confirm: Option<&regimewatch::search::ConfirmStatus>| {
        if let Some(h) = &hub {
            let unit = report::replay::UNIT;
            for r in regimewatch::dashboard::records::of_push(
                &stream,
                update,
                confirm,
                &year_labels,
                unit,
            ) {
                h.send(r);
            }
        }
        if let Some(p) = pace {
            if !shutdown.requested() {
                std::thread::sleep(p);
            }
        }
        if !args.json {
            bar.suspend(|| match confirm {
                Some(c) => {
                    println!(
                        "{}",
                        report::replay::status_line_confirmed(
                            &update.status,
                            c,
                            &names,
                            args.min_len
                        )
                    );
                    for a in &c.alarms {
                        print!("{}", report::watch::alarm_lines(a, report::replay::UNIT));
                    }
                }
                None => {
                    println!(
                        "{}",
                        report::replay::status_line(&update.status, &names, args.min_len)
                    );
                    if let Some(e) = &update.event {
                        print!(
                            "{}",
                            report::watch::shift_lines(
                                e,
                                &year_labels,
                                &names,
                                report::replay::UNIT
                            )
                        );
                    }
                }
            });
        }
        bar.inc(1);
    };
    let result = match &source {
        Source::Como(table) => replay::replay_with(table, &what, &settings, on_year),
        Source::Resops(r) => {
            replay::replay_years(&r.dataset, &r.summary.kept, &what, &settings, on_year)
        }
    }
    .with_context(|| format!("replaying {what}"))?;
    bar.finish_and_clear();
    if let Some(h) = &hub {
        let mut v = report::replay::to_json(&result);
        if let Source::Resops(r) = &source {
            v["labels"] = serde_json::json!(r.dataset.labels);
        }
        h.send(regimewatch::dashboard::records::result(&stream, v));
    }
    let figures = if args.no_figures {
        Vec::new()
    } else {
        report::figures::write_all(&result, &args.out)
            .with_context(|| format!("writing figures to {}", args.out.display()))?
    };
    if args.json {
        let mut v = report::replay::to_json(&result);
        if let Source::Resops(r) = &source {
            v["labels"] = serde_json::json!(r.dataset.labels);
            v["warnings"] = serde_json::to_value(&r.warnings)?;
        }
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", report::replay::summary(&result));
        for f in &figures {
            println!("figure: {}", f.display());
        }
    }
    if let Some((server, _)) = dashboard {
        if !shutdown.requested() {
            eprintln!(
                "dashboard: the replay is done; serving it at http://{}/ until Ctrl-C",
                server.addr()
            );
            shutdown.wait();
        }
        server.stop();
    }
    Ok(())
}

/// The file replayed, if any.
fn source_path(args: &ReplayArgs) -> Option<PathBuf> {
    match (&args.resops, &args.data) {
        (Some(Some(p)), _) => Some(p.clone()),
        (None, Some(p)) => Some(p.clone()),
        _ => None,
    }
}

/// The dashboard's name of the replayed stream: the file's stem, or the embedded fixture's.
fn stream_name(path: &Option<PathBuf>, what: &str) -> String {
    let path = path
        .clone()
        .unwrap_or_else(|| PathBuf::from(what.rsplit(' ').next().unwrap_or(what)));
    let stem = path.file_stem().map(|s| s.to_string_lossy().to_string());
    match stem.as_deref() {
        Some("daily") => "lake-como".to_string(),
        Some(s) if !s.is_empty() => s.to_string(),
        _ => "replay".to_string(),
    }
}
