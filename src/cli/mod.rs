//! Command-line interface: argument parsing and wiring only. The work is done by the library
//! modules; every command renders its results through [`regimewatch::report`].

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod args;
mod bench;
mod cluster;
mod feed;
mod fit;
mod monitor;
mod replay;
mod segment;
mod simulate;

/// regimewatch: infer why an operator acts as they do, and notice when that changes.
#[derive(Debug, Parser)]
#[command(name = "regimewatch", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Σ-GIRL (or GIRL) on one dataset: the reward weights ω its operator optimizes.
    Fit(fit::FitArgs),
    /// NS-Σ-GIRL: change points and per-regime weights over a history of episodes.
    Segment(segment::SegmentArgs),
    /// Replay a Lake Como history year by year through the incremental engine (the main job).
    Replay(replay::ReplayArgs),
    /// Generate synthetic histories (the Lake Como simulator).
    Simulate(simulate::SimulateArgs),
    /// MI-Σ-GIRL: cluster experts by intention.
    Cluster(cluster::ClusterArgs),
    /// Publish a dataset over iceoryx2 shared memory, step by step or episode by episode.
    Feed(feed::FeedArgs),
    /// Subscribe to one or more streams and watch for regime shifts.
    Monitor(monitor::MonitorArgs),
    /// Measured benchmarks printed as hdrhistogram percentiles.
    Bench(bench::BenchArgs),
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Fit(a) => fit::run(a),
        Command::Segment(a) => segment::run(a),
        Command::Replay(a) => replay::run(a),
        Command::Simulate(a) => simulate::run(a),
        Command::Cluster(a) => cluster::run(a),
        Command::Feed(a) => feed::run(a),
        Command::Monitor(a) => monitor::run(a),
        Command::Bench(a) => bench::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
