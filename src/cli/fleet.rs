//! `regimewatch fleet`: every ResOpsUS reservoir of a folder segmented, then MI-Σ-GIRL across
//! reservoirs, compared with their GRanD main use (argument parsing and wiring only; the work
//! is [`regimewatch::studies::fleet`], the renderings [`regimewatch::report::fleet`] and
//! `report::figures`).

use std::io::IsTerminal as _;
use std::path::PathBuf;

use anyhow::Context;

use super::args::IrlArgs;
use regimewatch::cluster::{ClusterSettings, EmSettings};
use regimewatch::cost::registry::CostKind;
use regimewatch::report;
use regimewatch::resops::ResopsSettings;
use regimewatch::search::{PenaltyMode, SegmentSettings};
use regimewatch::studies::fleet::{self, FleetSettings};
use regimewatch::studies::segment::SegmentDataSettings;

/// Arguments of `regimewatch fleet`. The segmentation flags and their defaults are those of
/// `segment --resops` (behaviour cost, calibrated penalty), so each reservoir's result is the
/// one `segment` gives.
#[derive(Debug, clap::Args)]
pub struct FleetArgs {
    /// A folder of ResOpsUS daily files (every `*.csv` except `reservoirs.csv`).
    #[arg(long, value_name = "DIR")]
    resops: PathBuf,
    /// The GRanD table (columns `id`, `cap_mcm`, `main_use`, `dam_name`) [default:
    /// `reservoirs.csv` in DIR, if there is one].
    #[arg(long, value_name = "FILE")]
    grand: Option<PathBuf>,
    /// Every loader warning is an error (that reservoir fails; the others go on).
    #[arg(long)]
    strict: bool,
    /// ResOpsUS: keep missing inflows and releases missing instead of reconstructing them by
    /// mass balance (storage change, the other flow and evaporation; docs/reservoirs.md).
    #[arg(long)]
    no_reconstruction: bool,
    /// Where `fleet.json`, `timeline.svg` and `fleet_weights.svg` are written (created).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// Number of intentions k [default: the number of distinct GRanD main uses].
    #[arg(long = "clusters", short = 'k')]
    clusters: Option<usize>,
    /// Largest number of regimes K per reservoir.
    #[arg(long, default_value_t = SegmentSettings::default().max_regimes)]
    max_regimes: usize,
    /// Minimum regime length in water years.
    #[arg(long, default_value_t = SegmentSettings::default().min_len)]
    min_len: usize,
    /// The largest acceptable false-alarm probability α of the calibrated penalty.
    #[arg(long, default_value_t = regimewatch::search::CalibrationSettings::default().alarm_level)]
    alarm_level: f64,
    /// Permutations of the calibrated penalty.
    #[arg(long, default_value_t = regimewatch::search::CalibrationSettings::default().permutations)]
    permutations: usize,
    /// Seed of the permutations and of the bootstraps.
    #[arg(long, default_value_t = regimewatch::search::CalibrationSettings::default().seed)]
    seed: u64,
    /// Confidence level of the change-point and weight intervals.
    #[arg(long, default_value_t = regimewatch::search::ChangeIntervalSettings::default().confidence)]
    confidence: f64,
    /// Bootstrap replicates of the change-point and weight intervals (0: none).
    #[arg(long, value_name = "B", default_value_t = regimewatch::search::ChangeIntervalSettings::default().replicates)]
    bootstrap: usize,
    /// EM restarts of the clustering.
    #[arg(long, default_value_t = regimewatch::cluster::em::EmSettings::default().restarts)]
    restarts: usize,
    /// Seed of the clustering's EM restarts.
    #[arg(long, default_value_t = regimewatch::cluster::em::EmSettings::default().seed)]
    cluster_seed: u64,
    /// Shuffles of the main uses for the p-value of the adjusted Rand index.
    #[arg(long, default_value_t = 9999)]
    agreement_permutations: usize,
    /// Worker threads over reservoirs (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Each reservoir's IRL pipeline (the flags of `fit`; the method must be Σ-GIRL).
    #[command(flatten)]
    irl: IrlArgs,
    /// Print the JSON object (also written to OUT/fleet.json) instead of the table.
    #[arg(long)]
    json: bool,
}

/// Runs `regimewatch fleet`.
pub fn run(a: FleetArgs) -> anyhow::Result<()> {
    let irl = a.irl.settings()?;
    regimewatch::cluster::Expert::check_settings(&irl)?;
    let (calibration, intervals, bootstrap) = super::segment::resampling_settings(
        a.alarm_level,
        a.permutations,
        a.confidence,
        a.bootstrap,
        a.seed,
    );
    let segment = SegmentDataSettings {
        // the fleet's design: behaviour change points, then Σ-GIRL's ω of each regime
        cost: CostKind::Behaviour,
        regime_weights: true,
        search: SegmentSettings {
            max_regimes: a.max_regimes,
            min_len: a.min_len,
            penalty: PenaltyMode::Auto, // replaced by the calibrated β
        },
        calibration: Some(calibration),
        intervals,
        bootstrap,
        irl,
    };
    let settings = FleetSettings {
        resops: ResopsSettings {
            grand: a.grand.clone(),
            strict: a.strict,
            reconstruct_inflow: !a.no_reconstruction,
            reconstruct_outflow: !a.no_reconstruction,
            ..Default::default()
        },
        segment,
        clusters: a.clusters,
        cluster: ClusterSettings {
            em: EmSettings {
                restarts: a.restarts,
                seed: a.cluster_seed,
                ..EmSettings::default()
            },
            ..ClusterSettings::default()
        },
        agreement_permutations: a.agreement_permutations,
        agreement_seed: a.seed,
        threads: a.threads,
    };
    if let Some(k) = a.clusters {
        anyhow::ensure!(k >= 1, "--clusters {k}: expected k ≥ 1");
    }
    let bar = if a.json || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(0)
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:30}] {pos}/{len} reservoirs, {elapsed}",
        )
        .expect("valid template"),
    );
    bar.set_message("segmenting");
    let result = fleet::run(&a.resops, &settings, &|name, total| {
        bar.set_length(total as u64);
        bar.inc(1);
        bar.set_message(name.to_string());
    })
    .with_context(|| format!("fleet report on {}", a.resops.display()));
    bar.finish_and_clear();
    let fleet = result?;
    // Every warning is in fleet.json (per reservoir); stderr gets one line per reservoir.
    for r in &fleet.reservoirs {
        if !r.warnings.is_empty() {
            let mut kinds: Vec<(&str, usize)> = Vec::new();
            for w in &r.warnings {
                match kinds.iter_mut().find(|(k, _)| *k == w.kind.name()) {
                    Some((_, n)) => *n += 1,
                    None => kinds.push((w.kind.name(), 1)),
                }
            }
            eprintln!(
                "warning: {}: {} warnings ({}); each one, with its water year, in {}",
                r.name,
                r.warnings.len(),
                kinds
                    .iter()
                    .map(|(k, n)| format!("{k} {n}"))
                    .collect::<Vec<_>>()
                    .join(", "),
                a.out.join("fleet.json").display()
            );
        }
        if let Err(why) = &r.outcome {
            eprintln!(
                "error: {}: {why} (left out of the fleet; the others go on)",
                r.name
            );
        }
    }
    let figures = report::figures::write_fleet(&fleet, &a.out)?;
    let mut v = report::fleet::json(&fleet);
    v["figures"] = serde_json::json!(figures
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>());
    let path = a.out.join("fleet.json");
    std::fs::write(&path, serde_json::to_string_pretty(&v)?)
        .with_context(|| format!("writing {}", path.display()))?;
    if a.json {
        println!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        print!("{}", report::fleet::text(&fleet));
        println!(
            "\nWritten: {}, {}",
            path.display(),
            figures
                .iter()
                .map(|p| p.display().to_string())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    anyhow::ensure!(
        fleet.clustering.is_some(),
        "no reservoir of {} ran (each one's error is above)",
        a.resops.display()
    );
    Ok(())
}
