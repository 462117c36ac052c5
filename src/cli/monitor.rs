//! `regimewatch monitor`: watch one or more streams and decide after every episode.

use std::path::PathBuf;
use std::sync::Arc;

use crate::transport::monitor::{self, MonitorSettings};
use crate::transport::record::{Format, Output};
use crate::transport::{CountingSinkFactory, Shutdown, SinkFactory};

/// Which sink decides each episode.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SinkKind {
    /// Count episodes and check their order and contents (transport checks; not the IRL engine).
    Count,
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
    #[arg(long, value_enum, default_value_t = SinkKind::Count)]
    sink: SinkKind,
    /// Do not republish records on NAME/events.
    #[arg(long)]
    no_events: bool,
}

/// Runs `regimewatch monitor`.
pub fn run(args: MonitorArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::on_signals()?;
    let factory: Arc<dyn SinkFactory> = match args.sink {
        SinkKind::Count => Arc::new(CountingSinkFactory),
    };
    let settings = MonitorSettings {
        services: args.services,
        state_dir: args.state_dir,
        until_end: args.until_end,
        publish_events: !args.no_events,
        measure: false,
    };
    let format = if args.json {
        Format::Json
    } else {
        Format::Human
    };
    let output = Output::new(format, Box::new(std::io::stdout()));
    let outcome = monitor::run(&settings, factory, output, shutdown)?;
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
