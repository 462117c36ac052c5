//! `regimewatch bridge out|in`: carry a stream between hosts over zenoh
//! ([`regimewatch::transport::bridge`]; docs/monitor.md, "Across hosts").

use std::path::PathBuf;

use anyhow::Context;

use regimewatch::transport::bridge::inbound::{self, InSettings};
use regimewatch::transport::bridge::out::{self, OutSettings};
use regimewatch::transport::bridge::ZenohSettings;
use regimewatch::transport::Shutdown;

/// Arguments of `regimewatch bridge`.
#[derive(Debug, clap::Args)]
pub struct BridgeArgs {
    #[command(subcommand)]
    direction: Direction,
}

#[derive(Debug, clap::Subcommand)]
enum Direction {
    /// On the producer's host: republish a local stream over zenoh.
    Out(OutArgs),
    /// On the monitor's host: republish a stream from zenoh into the local iceoryx2 service.
    In(InArgs),
}

/// Where the zenoh session meets its peer.
#[derive(Debug, clap::Args)]
struct ZenohArgs {
    /// The stream (iceoryx2 service name); the same on both sides.
    #[arg(long)]
    service: String,
    /// zenoh endpoint to connect to, e.g. `tcp/10.0.0.5:7447` (repeatable).
    #[arg(long)]
    connect: Vec<String>,
    /// zenoh endpoint to listen on, e.g. `tcp/0.0.0.0:7447` (repeatable).
    #[arg(long)]
    listen: Vec<String>,
    /// A zenoh configuration file (JSON5); --connect/--listen are added to it.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Stop once the monitor has the end of the stream (default: run until Ctrl-C).
    #[arg(long)]
    until_end: bool,
    /// Print the final counters as one JSON object.
    #[arg(long)]
    json: bool,
}

impl ZenohArgs {
    fn settings(&self) -> ZenohSettings {
        ZenohSettings {
            connect: self.connect.clone(),
            listen: self.listen.clone(),
            config: self.config.clone(),
        }
    }
}

#[derive(Debug, clap::Args)]
struct OutArgs {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Megabytes of samples kept until the monitor has decided them (for resends after a
    /// reconnect); when full, the producer waits.
    #[arg(long, default_value_t = 256)]
    buffer_mb: usize,
}

#[derive(Debug, clap::Args)]
struct InArgs {
    #[command(flatten)]
    zenoh: ZenohArgs,
    /// Publish into this local service instead of `--service` (e.g. to run both bridges on
    /// one host).
    #[arg(long)]
    local_service: Option<String>,
    /// Monitors to wait for before forwarding.
    #[arg(long, default_value_t = 1)]
    subscribers: usize,
}

/// Runs `regimewatch bridge`.
pub fn run(args: BridgeArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::on_signals()?;
    let mut log = |line: String| eprintln!("bridge: {line}");
    match args.direction {
        Direction::Out(a) => {
            let settings = OutSettings {
                service: a.zenoh.service.clone(),
                zenoh: a.zenoh.settings(),
                buffer_bytes: a.buffer_mb.saturating_mul(1 << 20),
                until_end: a.zenoh.until_end,
            };
            let stats = out::run(&settings, &shutdown, &mut log)
                .with_context(|| format!("bridge out of '{}'", a.zenoh.service))?;
            if a.zenoh.json {
                println!("{}", serde_json::to_string(&stats)?);
            } else {
                println!(
                    "bridge out '{}': {} samples ({} steps) read, {} frames sent ({} resent), {} resumes, {} steps unrecoverable, buffer full {} times (peak {} KB), {} frames held at the end{}",
                    a.zenoh.service,
                    stats.samples_in,
                    stats.steps_in,
                    stats.frames_sent,
                    stats.frames_resent,
                    stats.rewinds,
                    stats.unrecoverable_steps,
                    stats.buffer_full,
                    stats.buffer_peak_bytes >> 10,
                    stats.buffered_frames,
                    if stats.end_acknowledged { "; end acknowledged by the monitor" } else { "" }
                );
            }
        }
        Direction::In(a) => {
            let settings = InSettings {
                service: a.zenoh.service.clone(),
                local_service: a.local_service.clone(),
                zenoh: a.zenoh.settings(),
                subscribers: a.subscribers,
                until_end: a.zenoh.until_end,
            };
            let stats = inbound::run(&settings, &shutdown, &mut log)
                .with_context(|| format!("bridge in of '{}'", a.zenoh.service))?;
            if a.zenoh.json {
                println!("{}", serde_json::to_string(&stats)?);
            } else {
                println!(
                    "bridge in '{}': {} frames received, {} samples ({} steps) forwarded, {} duplicates and {} in-flight frames dropped, {} resume requests, {} steps lost, {} monitor run(s)",
                    a.zenoh.service,
                    stats.frames_received,
                    stats.samples_forwarded,
                    stats.steps_forwarded,
                    stats.duplicates_dropped,
                    stats.in_flight_dropped,
                    stats.rewinds_requested,
                    stats.lost_steps,
                    stats.monitors
                );
            }
        }
    }
    Ok(())
}
