//! `regimewatch feed`: publish a dataset on an iceoryx2 stream.
//!
//! `--data` goes through the data loaders (an `.npy` folder or a CSV), except a Lake Como daily
//! table — recognised by its header `year,month,day,level,release,inflow,demand`, or forced with
//! `--como` — which goes through the paper's pipeline ([`crate::como::build_dataset`]: one
//! episode per calendar year, labelled by the year, γ = 0.9999 unless `--gamma` is given).

use std::path::Path;
use std::time::Duration;

use anyhow::Context;

use super::args::DataArgs;
use crate::como::pipeline::DEFAULT_GAMMA;
use crate::como::table::COLUMNS;
use crate::como::{build_dataset, DailyTable, PipelineSettings};
use crate::data::Dataset;
use crate::transport::feeder::{feed, FeedEnd, FeedOutcome, FeedSettings};
use crate::transport::{FlowControl, Shutdown};

/// Arguments of `regimewatch feed`.
#[derive(Debug, clap::Args)]
pub struct FeedArgs {
    #[command(flatten)]
    data: DataArgs,
    /// `--data` is a Lake Como daily table (detected from its header when not given): one
    /// episode per year, labelled by the year.
    #[arg(long)]
    como: bool,
    /// The stream (iceoryx2 service name), e.g. `como`.
    #[arg(long)]
    service: String,
    /// One sample per episode instead of one per step.
    #[arg(long)]
    per_episode: bool,
    /// Samples per second (steps, or episodes with --per-episode); default: as fast as possible.
    #[arg(long)]
    rate: Option<f64>,
    /// First sequence number to publish (resume after a crash: the monitor prints where).
    #[arg(long, default_value_t = 0)]
    from_seq: u64,
    /// When a subscriber is full: block (nothing dropped) or drop (counted and reported).
    #[arg(long, value_enum, default_value_t = FlowControl::Block)]
    flow: FlowControl,
    /// Wait for this many subscribers before publishing (0: publish at once).
    #[arg(long, default_value_t = 1)]
    subscribers: usize,
    /// Seconds to wait for them.
    #[arg(long, default_value_t = 60.0)]
    wait_timeout: f64,
    /// Seconds to wait, after the last sample, for a monitor to acknowledge the end of stream.
    #[arg(long, default_value_t = 5.0)]
    ack_timeout: f64,
    /// Print the final summary as one JSON object.
    #[arg(long)]
    json: bool,
    /// Test hook: abort (like a crash) after publishing this many steps.
    #[arg(long, hide = true)]
    crash_after_steps: Option<u64>,
}

/// Runs `regimewatch feed`.
pub fn run(args: FeedArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::on_signals()?;
    let dataset = load(&args)?;
    if !(args.wait_timeout >= 0.0 && args.wait_timeout.is_finite()) {
        anyhow::bail!(
            "--wait-timeout {}: expected a non-negative number of seconds",
            args.wait_timeout
        );
    }
    let settings = FeedSettings {
        service: args.service.clone(),
        per_episode: args.per_episode,
        rate: args.rate,
        from_seq: args.from_seq,
        flow: args.flow,
        subscribers: args.subscribers,
        wait_timeout: Duration::from_secs_f64(args.wait_timeout),
        ack_timeout: Duration::from_secs_f64(args.ack_timeout.max(0.0)),
        crash_after_steps: args.crash_after_steps,
    };
    let outcome = feed(&dataset, &settings, &shutdown)
        .with_context(|| format!("feeding on '{}'", args.service))?;
    print_outcome(&outcome, args.json);
    if outcome.end == FeedEnd::SubscriberLost {
        anyhow::bail!(
            "a subscriber of '{}' disappeared (its process ended or died) after seq {}: stopped so that nothing goes unseen; restart the monitor, then `feed --from-seq` the seq it prints",
            outcome.service,
            outcome.next_seq.saturating_sub(1)
        );
    }
    Ok(())
}

/// The dataset to publish: a Lake Como table through the pipeline, anything else through the
/// loaders.
fn load(args: &FeedArgs) -> anyhow::Result<Dataset> {
    match &args.data.data {
        Some(path) if args.como || is_como_table(path) => load_como(&args.data, path),
        _ => args.data.load(),
    }
}

/// True when `path` is a file whose first line names every column of the Como daily table.
fn is_como_table(path: &Path) -> bool {
    use std::io::BufRead as _;
    let Ok(file) = std::fs::File::open(path) else {
        return false;
    };
    let mut first = String::new();
    if std::io::BufReader::new(file).read_line(&mut first).is_err() {
        return false;
    }
    let names: Vec<&str> = first.trim().split(',').map(str::trim).collect();
    COLUMNS.iter().all(|c| names.contains(c))
}

fn load_como(d: &DataArgs, path: &Path) -> anyhow::Result<Dataset> {
    let foreign = [
        ("--episode-len", d.episode_len.is_some()),
        ("--truncate", d.truncate),
        ("--discrete", d.discrete),
        ("--continuous", d.continuous),
        ("--episode-col", d.episode_col.is_some()),
        ("--state-cols", d.state_cols.is_some()),
        ("--action-cols", d.action_cols.is_some()),
        ("--feature-cols", d.feature_cols.is_some()),
        ("--feature-names", d.feature_names.is_some()),
    ];
    if let Some((flag, _)) = foreign.iter().find(|(_, given)| *given) {
        anyhow::bail!(
            "{flag} does not apply to a Lake Como daily table ({}): its episodes are the calendar \
             years and its columns are fixed",
            path.display()
        );
    }
    let table = DailyTable::read_csv(path)?;
    let settings = PipelineSettings {
        gamma: d.gamma.unwrap_or(DEFAULT_GAMMA),
        ..PipelineSettings::default()
    };
    let what = path.display().to_string();
    Ok(build_dataset(&table, &what, settings)
        .with_context(|| format!("building the Lake Como episodes of {what}"))?
        .dataset)
}

fn print_outcome(o: &FeedOutcome, json: bool) {
    if json {
        println!("{}", serde_json::to_string(o).unwrap_or_default());
        return;
    }
    for n in &o.notes {
        eprintln!("note: {n}");
    }
    let end = match o.end {
        FeedEnd::Finished => match o.acknowledged {
            Some(true) => "finished, acknowledged by the monitor".to_string(),
            _ => "finished".to_string(),
        },
        FeedEnd::Interrupted => format!("interrupted: resume with --from-seq {}", o.next_seq),
        FeedEnd::SubscriberLost => "stopped: a subscriber disappeared".to_string(),
    };
    println!(
        "feed '{}': {} samples ({} steps) in {:.3} s, {:.0} samples/s; dropped {}; next seq {} of {}; {end}",
        o.service, o.stats.samples, o.stats.steps, o.elapsed_s, o.rate_per_s, o.stats.dropped, o.next_seq, o.total_steps
    );
}
