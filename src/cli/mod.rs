//! Command-line interface: argument parsing and wiring only. The work is done by the library
//! modules; every command renders its results through [`regimewatch::report`].

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod args;
mod bench;
mod bench_dashboard;
mod bridge;
mod cluster;
mod export;
mod feed;
mod fit;
mod fleet;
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
    /// Write the dataset `feed` would publish as an `.npy` folder with its stream declaration
    /// (for producers in other languages, e.g. examples/python/feed.py).
    Export(export::ExportArgs),
    /// ResOpsUS fleet report: every reservoir segmented, then clustered by intention.
    Fleet(fleet::FleetArgs),
    /// Carry a stream between hosts over zenoh (`bridge out` beside the producer, `bridge in`
    /// beside the monitor).
    Bridge(bridge::BridgeArgs),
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
        Command::Export(a) => export::run(a),
        Command::Bridge(a) => bridge::run(a),
        Command::Fleet(a) => fleet::run(a),
        Command::Monitor(a) => monitor::run(a),
        Command::Bench(a) => bench::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", render_error(&e));
            ExitCode::FAILURE
        }
    }
}

/// The flag through which the CLI sets the library setting `name` (the `name` of
/// [`regimewatch::Error::Setting`]); `None` for settings no flag sets. The one place where the
/// library's names meet the CLI's spelling.
pub fn flag_of(setting: &str) -> Option<&'static str> {
    Some(match setting {
        // segment, monitor (search and engine settings)
        "max_regimes" => "--max-regimes",
        "min_len" => "--min-len",
        "penalty" => "--penalty",
        "watch" => "--watch",
        // data loading
        "gamma" => "--gamma",
        "episode_len" => "--episode-len",
        "csv.states" => "--state-cols",
        "csv.actions" => "--action-cols",
        "csv.features" => "--feature-cols",
        // behavioural cloning
        "sigma" => "--sigma",
        "ridge" => "--ridge",
        "l2" => "--l2",
        "class_weights" => "--class-weights",
        "hidden" => "--hidden",
        "activation" => "--activation",
        "mlp.l2" => "--mlp-l2",
        "mlp.max_iter" => "--mlp-max-iter",
        "holdout" => "--holdout",
        // the IRL pipeline
        "policy" => "--policy",
        "method" => "--method",
        "filter_tol" => "--filter-tol",
        // weight intervals (bootstrap) and the calibrated penalty
        "replicates" => "--bootstrap",
        "confidence" => "--confidence",
        "alarm_level" => "--alarm-level",
        "permutations" => "--permutations",
        // cluster (EM)
        "restarts" => "--restarts",
        "lambda" => "--lambda",
        "em.tol" => "--tol",
        "em.max_iter" => "--max-iter",
        "clusters" => "--clusters",
        // simulate
        "years" => "--years",
        "chains" => "--chains",
        "years_per_chain" => "--years-per-chain",
        "regime" => "--regime",
        // feed, monitor
        "rate" => "--rate",
        "service" => "--service",
        // MonitorSettings::services (each `--service` adds one)
        "services" => "--service",
        // bridge: OutSettings::buffer_bytes (only 0 is refused, the same in bytes and MB),
        // ZenohSettings::connect / listen
        "buffer_bytes" => "--buffer-mb",
        "connect" => "--connect",
        "listen" => "--listen",
        _ => return None,
    })
}

/// An error chain as `{:#}` prints it (causes joined by `: `), except that a bad setting a
/// flag sets reads `--flag VALUE: expected …`.
pub fn render_error(e: &anyhow::Error) -> String {
    e.chain()
        .map(|cause| match cause.downcast_ref::<regimewatch::Error>() {
            Some(regimewatch::Error::Setting {
                name,
                value,
                expected,
            }) => match flag_of(name) {
                Some(flag) => format!("{flag} {value}: expected {expected}"),
                None => cause.to_string(),
            },
            _ => cause.to_string(),
        })
        .collect::<Vec<_>>()
        .join(": ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context as _;

    #[test]
    fn a_bad_setting_prints_as_its_flag() {
        let e = Err::<(), _>(regimewatch::Error::setting("max_regimes", 0, "≥ 1"))
            .context("segmenting costs.npy")
            .unwrap_err();
        assert_eq!(
            render_error(&e),
            "segmenting costs.npy: --max-regimes 0: expected ≥ 1"
        );
        // A setting no flag sets keeps the library's text; other errors print as `{:#}`.
        let e = anyhow::Error::from(regimewatch::Error::setting("max_starts", 0, "≥ 1"));
        assert_eq!(render_error(&e), format!("{e:#}"));
        assert!(render_error(&e).contains("setting max_starts = 0"));
        let e = anyhow::Error::from(regimewatch::Error::Invalid("x".into())).context("y");
        assert_eq!(render_error(&e), format!("{e:#}"));
    }

    #[test]
    fn the_command_line_is_well_formed() {
        // clap's own consistency checks: no flag defined twice in a command (the flattened
        // argument groups share names), valid defaults, …
        use clap::CommandFactory as _;
        Cli::command().debug_assert();
    }

    #[test]
    fn every_flag_of_the_table_is_a_flag_of_some_command() {
        use clap::CommandFactory as _;
        // the flags of every command, nested ones (`bridge out`, `bench latency`) included
        fn collect(c: &clap::Command, flags: &mut std::collections::HashSet<String>) {
            flags.extend(
                c.get_arguments()
                    .filter_map(|a| a.get_long())
                    .map(|l| format!("--{l}")),
            );
            for sub in c.get_subcommands() {
                collect(sub, flags);
            }
        }
        let mut flags = std::collections::HashSet::new();
        for c in Cli::command().get_subcommands() {
            collect(c, &mut flags);
        }
        let names = [
            "max_regimes",
            "min_len",
            "penalty",
            "watch",
            "gamma",
            "episode_len",
            "csv.states",
            "csv.actions",
            "csv.features",
            "sigma",
            "ridge",
            "l2",
            "class_weights",
            "policy",
            "method",
            "filter_tol",
            "replicates",
            "confidence",
            "alarm_level",
            "permutations",
            "restarts",
            "lambda",
            "em.tol",
            "em.max_iter",
            "clusters",
            "years",
            "chains",
            "years_per_chain",
            "regime",
            "rate",
            "service",
            "services",
            "buffer_bytes",
            "connect",
            "listen",
        ];
        for name in names {
            let flag = flag_of(name).unwrap_or_else(|| panic!("{name} has no flag"));
            assert!(
                flags.contains(flag),
                "{name} → {flag}, which no command has"
            );
        }
        assert_eq!(flag_of("no_such_setting"), None);
    }
}
