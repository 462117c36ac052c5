//! `regimewatch feed`: publish a dataset on an iceoryx2 stream.
//!
//! `--data` goes through the data loaders (an `.npy` folder or a CSV), except a Lake Como daily
//! table — recognised by its header `year,month,day,level,release,inflow,demand`, or forced with
//! `--como` — which goes through the paper's pipeline ([`regimewatch::como::build_dataset`]: one
//! episode per calendar year, labelled by the year, γ = 0.9999 unless `--gamma` is given).

use std::time::Duration;

use anyhow::Context;

use super::args::DataArgs;
use regimewatch::data::Dataset;
use regimewatch::transport::feeder::{feed, FeedEnd, FeedOutcome, FeedSettings};
use regimewatch::transport::{FlowControl, Shutdown};

/// What a feed does when its consumer disappears (`--on-loss`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum OnLoss {
    /// Keep the stream open and resume where a new consumer stands.
    Wait,
    /// Exit with an error naming the seq to resume from.
    Stop,
}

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
    #[arg(long, value_parser = super::args::choice::<FlowControl>(), default_value_t = FlowControl::Block)]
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
    /// When the monitor (or bridge) disappears mid-stream: `wait` keeps the stream open, waits
    /// for it to come back and resumes where it stands (learned from `NAME/position`), losing
    /// nothing (the monitor receives no step twice); `stop` exits with an error naming the seq
    /// to resume from.
    #[arg(long, value_enum, default_value_t = OnLoss::Wait)]
    on_loss: OnLoss,
    /// With `--on-loss wait`: give up after this many seconds without a consumer (default: wait
    /// as long as it takes).
    #[arg(long)]
    reconnect_timeout: Option<f64>,
    /// Print the final summary as one JSON object.
    #[arg(long)]
    json: bool,
    /// Test hook: abort (like a crash) after publishing this many steps. Only in builds with
    /// feature `testkit` (as `cargo test` builds the binary for the crash tests).
    #[cfg(feature = "testkit")]
    #[arg(long, hide = true)]
    crash_after_steps: Option<u64>,
}

/// Runs `regimewatch feed`.
pub fn run(args: FeedArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::on_signals()?;
    for (flag, v) in [
        ("--wait-timeout", Some(args.wait_timeout)),
        ("--reconnect-timeout", args.reconnect_timeout),
    ] {
        if let Some(v) = v.filter(|v| !(*v >= 0.0 && v.is_finite())) {
            anyhow::bail!("{flag} {v}: expected a non-negative number of seconds");
        }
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
        resume_on_loss: args.on_loss == OnLoss::Wait,
        reconnect_timeout: args.reconnect_timeout.map(Duration::from_secs_f64),
    };
    // Checked before the data loads (errors name the flag through `cli::flag_of`).
    settings.validate()?;
    let dataset = load(&args.data, args.como)?;
    #[cfg(feature = "testkit")]
    let outcome = match args.crash_after_steps {
        Some(steps) => regimewatch::testkit::feed_then_abort(&dataset, &settings, &shutdown, steps),
        None => feed(&dataset, &settings, &shutdown),
    };
    #[cfg(not(feature = "testkit"))]
    let outcome = feed(&dataset, &settings, &shutdown);
    let outcome = outcome.with_context(|| format!("feeding on '{}'", args.service))?;
    print_outcome(&outcome, args.json);
    if outcome.end == FeedEnd::SubscriberLost {
        anyhow::bail!(
            "a subscriber of '{}' disappeared (its process ended or died) after seq {}, and none came back: stopped so that nothing goes unseen; restart the monitor, then `feed --from-seq` the seq it prints (or leave `--on-loss wait` to resume by itself)",
            outcome.service,
            outcome.next_seq.saturating_sub(1)
        );
    }
    Ok(())
}

/// The dataset to publish: a Lake Como table through the pipeline, anything else through the
/// loaders (`export` writes the same dataset, so that other producers publish what `feed` would).
pub(super) fn load(data: &DataArgs, como: bool) -> anyhow::Result<Dataset> {
    match &data.data {
        Some(path) if como || super::args::is_como_table(path) => {
            data.load_como(path, Default::default())
        }
        _ => data.load(),
    }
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
        FeedEnd::Finished => {
            let acked = match o.acknowledged {
                Some(true) => ", acknowledged by the monitor",
                _ => "",
            };
            match o.resumes {
                0 => format!("finished{acked}"),
                n => format!("finished{acked}; resumed {n} time(s) after losing the consumer"),
            }
        }
        FeedEnd::Interrupted => format!("interrupted: resume with --from-seq {}", o.next_seq),
        FeedEnd::SubscriberLost => "stopped: a subscriber disappeared".to_string(),
    };
    println!(
        "feed '{}': {} samples ({} steps) in {:.3} s, {:.0} samples/s; dropped {}; next seq {} of {}; {end}",
        o.service, o.stats.samples, o.stats.steps, o.elapsed_s, o.rate_per_s, o.stats.dropped, o.next_seq, o.total_steps
    );
}
