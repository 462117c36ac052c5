//! `regimewatch monitor`: watch one or more streams and decide after every episode.

use std::path::PathBuf;
use std::sync::Arc;

use super::args::IrlArgs;
use regimewatch::search::{EngineSettings, SegmentSettings, Watch};
use regimewatch::sinks::ns_girl::NsSinkFactory;
use regimewatch::transport::monitor::{self, MonitorSettings};
use regimewatch::transport::record::{Format, Output};
use regimewatch::transport::{CountingSinkFactory, Shutdown, SinkFactory};
use regimewatch::watch::watcher::WatcherSettings;

/// Which sink decides each episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SinkKind {
    /// The incremental NS-Σ-GIRL engine: change points, per-regime weights, regime shifts.
    #[value(name = "ns-girl")]
    NsGirl,
    /// Count episodes and check their order and contents (transport checks; not the IRL engine).
    Count,
}

/// The NS-Σ-GIRL engine's settings on the command line (shared with `bench latency`).
#[derive(Clone, Debug, clap::Args)]
pub struct EngineArgs {
    /// Largest number of regimes K: segmentations for k = 1..K.
    #[arg(long, default_value_t = SegmentSettings::default().max_regimes)]
    pub max_regimes: usize,
    /// Minimum regime length in episodes.
    #[arg(long, default_value_t = SegmentSettings::default().min_len)]
    pub min_len: usize,
    /// `calibrated` (default): `regime_shift` events only for changes confirmed by the
    /// calibrated test after every episode (the status shows the provisional knee answer);
    /// `knee` (or `auto`): every change of the knee answer is an (unconfirmed) event; or a
    /// fixed penalty β per regime.
    #[arg(long, default_value = "calibrated")]
    pub penalty: String,
    #[command(flatten)]
    pub costs: super::args::WatchCostArgs,
    #[command(flatten)]
    pub confirm: super::args::ConfirmArgs,
    /// With `--penalty calibrated`: the seed of the permutations.
    #[arg(long, default_value_t = regimewatch::search::CalibrationSettings::default().seed)]
    pub seed: u64,
    /// Each interval's IRL pipeline (the same flags as `fit` and `segment`).
    #[command(flatten)]
    pub irl: IrlArgs,
    /// Which segmentation raises regime_shift events: `penalized` or `k=N` (exactly N regimes).
    #[arg(long, default_value = "penalized")]
    pub watch: String,
}

impl EngineArgs {
    /// The sink settings these arguments describe.
    pub fn settings(&self) -> anyhow::Result<WatcherSettings> {
        let watch = match self.watch.as_str() {
            "penalized" => Watch::Penalized,
            w => match w.strip_prefix("k=").map(str::parse::<usize>) {
                Some(Ok(k)) => Watch::Regimes(k),
                _ => anyhow::bail!("--watch {w}: expected `penalized` or `k=N` (e.g. k=4)"),
            },
        };
        let settings = WatcherSettings {
            engine: EngineSettings {
                segment: SegmentSettings {
                    max_regimes: self.max_regimes,
                    min_len: self.min_len,
                    penalty: super::args::watched_penalty(&self.penalty)?.0,
                },
                watch,
            },
            irl: self.irl.settings()?,
            threads: 0,
            cost: self.costs.cost,
            confirm_cost: self.costs.confirm_cost,
        };
        // Checked before any stream opens (errors name the flag through `cli::flag_of`).
        settings.validate()?;
        Ok(settings)
    }

    /// One line naming the settings, for reports.
    pub fn describe(&self) -> String {
        format!(
            "K = {}, min_len {}, penalty {}, covariance {}, watch {}",
            self.max_regimes,
            self.min_len,
            self.penalty,
            self.irl.covariance.name(),
            self.watch
        )
    }

    /// The sink these arguments describe.
    pub fn factory(&self) -> anyhow::Result<NsSinkFactory> {
        let confirm = if super::args::watched_penalty(&self.penalty)?.1 {
            Some(
                self.confirm
                    .settings(self.seed, self.max_regimes, self.min_len)?,
            )
        } else {
            None
        };
        Ok(NsSinkFactory::new(self.settings()?, confirm)?)
    }
}

/// Arguments of `regimewatch monitor`.
#[derive(Debug, clap::Args)]
pub struct MonitorArgs {
    /// A stream to watch (iceoryx2 service name); repeat for several.
    #[arg(long = "service", required = true)]
    services: Vec<String>,
    /// JSON lines instead of human text.
    #[arg(long)]
    json: bool,
    /// Snapshot every stream here after each episode, and resume from it at start.
    #[arg(long)]
    state_dir: Option<PathBuf>,
    /// Exit once every stream's producer has finished and everything is decided.
    #[arg(long)]
    until_end: bool,
    /// What decides each episode.
    #[arg(long, value_enum, default_value_t = SinkKind::NsGirl)]
    sink: SinkKind,
    #[command(flatten)]
    engine: EngineArgs,
    /// Do not republish records on NAME/events.
    #[arg(long)]
    no_events: bool,
    #[command(flatten)]
    http: super::args::HttpArgs,
    /// Busy-poll the streams: ingest never sleeps between polls (it only yields the core to
    /// other runnable threads), so a sample after a pause is not delayed by a sleep, at the
    /// cost of most of a core even when idle (docs/monitor.md).
    #[arg(long)]
    spin: bool,
    /// Pin the ingest thread to this CPU (0-based): with `--spin`, a core kept for it.
    #[arg(long, value_name = "CPU")]
    ingest_cpu: Option<usize>,
}

/// Runs `regimewatch monitor`.
pub fn run(args: MonitorArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::on_signals()?;
    let factory: Arc<dyn SinkFactory> = match args.sink {
        SinkKind::NsGirl => Arc::new(args.engine.factory()?),
        SinkKind::Count => Arc::new(CountingSinkFactory),
    };
    let settings = MonitorSettings {
        services: args.services,
        state_dir: args.state_dir,
        until_end: args.until_end,
        publish_events: !args.no_events,
        measure: false,
        spin: args.spin,
        ingest_cpu: args.ingest_cpu,
    };
    let format = if args.json {
        Format::Json
    } else {
        Format::Human
    };
    let mut output = Output::new(format, Box::new(std::io::stdout()));
    // The dashboard sees every record the monitor prints (and never makes it wait).
    let dashboard = args.http.start()?;
    if let Some((_, sender)) = &dashboard {
        let sender = sender.clone();
        output = output.with_tap(move |v| sender.send(v.clone()));
    }
    let outcome = monitor::run(&settings, factory, output, shutdown.clone())?;
    if let Some((server, _)) = dashboard {
        // With --until-end the page stays up until Ctrl-C, showing the final state.
        if settings.until_end && !shutdown.requested() {
            eprintln!("dashboard: every stream ended; serving the final state until Ctrl-C");
            shutdown.wait();
        }
        server.stop();
    }
    let failed: Vec<String> = outcome
        .streams
        .iter()
        .filter_map(|s| s.failure.as_ref().map(|f| format!("'{}': {f}", s.service)))
        .collect();
    if !failed.is_empty() {
        anyhow::bail!("{}", failed.join("; "));
    }
    Ok(())
}
