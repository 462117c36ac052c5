//! `regimewatch bench latency`: producer and monitor as two processes over iceoryx2, latencies
//! recorded with hdrhistogram.
//!
//! This process runs the monitor (ingest thread + solver thread) and re-executes the current
//! binary as the producer (`bench producer`, hidden). Every sample is stamped when it is sent;
//! ingest records (a) publish → ingest per sample, the solver records (b) the end-of-episode
//! sample's stamp → the sink's decision done, per episode, and (c) the time inside the sink
//! alone (the math, without queueing).
//!
//! Two workloads: the transport's (`--sink count`, the default: a synthetic history of
//! `--samples` steps, nothing learnt from it) and the product's (`--sink ns-girl --como FILE`:
//! a Lake Como daily table through the pipeline, decided by the NS-Σ-GIRL engine).

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::Arc;
use std::time::Duration;

use anyhow::Context;
use serde::Serialize;

use super::monitor::{EngineArgs, SinkKind};
use regimewatch::como::{build_dataset, DailyTable, PipelineSettings};
use regimewatch::data::{Actions, Dataset, Episode};
use regimewatch::transport::feeder::{feed, FeedOutcome, FeedSettings};
use regimewatch::transport::latency::Percentiles;
use regimewatch::transport::monitor::{self, MonitorSettings};
use regimewatch::transport::record::Output;
use regimewatch::transport::{CountingSinkFactory, FlowControl, Shutdown, SinkFactory};

/// Arguments of `regimewatch bench`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    command: BenchCommand,
}

#[derive(Debug, clap::Subcommand)]
enum BenchCommand {
    /// Publish → ingest and end-of-episode → decision latency between two processes.
    Latency(Box<LatencyArgs>),
    /// Confirmed alarms and weight intervals on seeded histories with a known truth
    /// (docs/detection.md).
    Detection(DetectionArgs),
    /// Page times of the dashboard with 8 streams and 10 event feeds (docs/dashboard.md).
    Dashboard(super::bench_dashboard::DashboardArgs),
    /// The producer side of `bench latency` (started by it).
    #[command(hide = true)]
    Producer(ProducerArgs),
}

/// The workload, shared by both sides.
#[derive(Clone, Debug, clap::Args)]
struct Workload {
    /// Steps to publish.
    #[arg(long, default_value_t = 1_000_000)]
    samples: u64,
    /// Samples per second; 0: as fast as possible.
    #[arg(long, default_value_t = 100_000.0)]
    rate: f64,
    /// Steps per episode.
    #[arg(long, default_value_t = 100)]
    episode_len: usize,
    /// One sample per episode instead of one per step.
    #[arg(long)]
    per_episode: bool,
    /// Flow control of the producer.
    #[arg(long, value_parser = super::args::choice::<FlowControl>(), default_value_t = FlowControl::Block)]
    flow: FlowControl,
    /// Publish this Lake Como daily table (one episode per year) instead of the synthetic
    /// history (`--samples` and `--episode-len` are then ignored).
    #[arg(long, value_name = "FILE.csv")]
    como: Option<PathBuf>,
    /// Pin the producer to this CPU (0-based).
    #[arg(long, value_name = "CPU")]
    producer_cpu: Option<usize>,
}

#[derive(Debug, clap::Args)]
struct LatencyArgs {
    #[command(flatten)]
    work: Workload,
    /// What decides each episode: `count` (transport only) or `ns-girl` (needs --como).
    #[arg(long, value_enum, default_value_t = SinkKind::Count)]
    sink: SinkKind,
    #[command(flatten)]
    engine: EngineArgs,
    /// Serve the dashboard during the run with this many event-feed clients and a page client
    /// attached (0: no dashboard), to measure what they cost the decisions.
    #[arg(long, value_name = "N", default_value_t = 0)]
    dashboard_clients: usize,
    /// The monitor's ingest busy-polls (`monitor --spin`).
    #[arg(long)]
    spin: bool,
    /// Pin the monitor's ingest thread to this CPU (`monitor --ingest-cpu`).
    #[arg(long, value_name = "CPU")]
    ingest_cpu: Option<usize>,
    /// The path measured: `shm` (producer → monitor over iceoryx2) or `zenoh` (producer →
    /// `bridge out` → zenoh over TCP on loopback → `bridge in` → monitor, three processes
    /// besides the monitor).
    #[arg(long, value_enum, default_value_t = Via::Shm)]
    via: Via,
    /// With `--via zenoh`: the loopback TCP port the bridges meet on (0: a free one).
    #[arg(long, default_value_t = 0)]
    port: u16,
    /// One JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct DetectionArgs {
    /// Histories per scenario.
    #[arg(long, default_value_t = regimewatch::studies::detection::DetectionSettings::default().histories)]
    histories: usize,
    /// Seed of history 0 (history h uses seed + h).
    #[arg(long, default_value_t = regimewatch::studies::detection::DetectionSettings::default().seed)]
    seed: u64,
    /// Scenarios to run (default: the four that need no data; `resops-change-free` needs
    /// --resops-dir).
    #[arg(long = "scenario", value_enum)]
    scenarios: Vec<ScenarioArg>,
    /// resops-change-free: a folder of ResOpsUS files (every `ResOpsUS_<id>.csv`), or one
    /// file; history h simulates the (h mod n)-th in id order.
    #[arg(long, value_name = "DIR")]
    resops_dir: Option<PathBuf>,
    #[command(flatten)]
    confirm: super::args::ConfirmArgs,
    /// The interval cost the confirmer tests (a name of the cost registry).
    #[arg(long, value_name = "COST", value_parser = super::args::episode_cost_kind(),
          default_value_t = regimewatch::studies::detection::DetectionSettings::default().cost)]
    cost: regimewatch::cost::registry::CostKind,
    /// Bootstrap replicates of the weight intervals of each true regime (0: no coverage).
    #[arg(long, value_name = "B", default_value_t = regimewatch::fit::BootstrapSettings::default().replicates)]
    bootstrap: usize,
    /// A change point within ± this many episodes of a true change counts as found.
    #[arg(long, default_value_t = regimewatch::studies::detection::DetectionSettings::default().margin)]
    margin: usize,
    /// Write the SVG figure here.
    #[arg(long, value_name = "FILE.svg")]
    svg: Option<PathBuf>,
    /// One JSON object instead of the table.
    #[arg(long)]
    json: bool,
}

/// The path `bench latency` measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "lowercase")]
enum Via {
    /// Producer → monitor over iceoryx2 shared memory.
    Shm,
    /// Producer → bridge out → zenoh (TCP loopback) → bridge in → monitor.
    Zenoh,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum ScenarioArg {
    LqChangeFree,
    LqStrongChange,
    ComoChangeFree,
    ComoFiveRegimes,
    ResopsChangeFree,
}

impl From<ScenarioArg> for regimewatch::studies::detection::Scenario {
    fn from(s: ScenarioArg) -> Self {
        use regimewatch::studies::detection::Scenario as S;
        match s {
            ScenarioArg::LqChangeFree => S::LqChangeFree,
            ScenarioArg::LqStrongChange => S::LqStrongChange,
            ScenarioArg::ComoChangeFree => S::ComoChangeFree,
            ScenarioArg::ComoFiveRegimes => S::ComoFiveRegimes,
            ScenarioArg::ResopsChangeFree => S::ResopsChangeFree,
        }
    }
}

fn detection(a: DetectionArgs) -> anyhow::Result<()> {
    use regimewatch::studies::detection::{self, DetectionSettings, Scenario};
    let defaults = regimewatch::search::ConfirmSettings::default();
    let settings = DetectionSettings {
        scenarios: if a.scenarios.is_empty() {
            Scenario::ALL.to_vec()
        } else {
            a.scenarios.iter().map(|&s| s.into()).collect()
        },
        histories: a.histories,
        seed: a.seed,
        confirm: a
            .confirm
            .settings(1, defaults.max_regimes, defaults.min_len)?,
        cost: a.cost,
        bootstrap: if a.bootstrap == 0 {
            None
        } else {
            Some(regimewatch::fit::uncertainty::BootstrapSettings {
                replicates: a.bootstrap,
                ..Default::default()
            })
        },
        margin: a.margin,
        resops: match &a.resops_dir {
            None => Vec::new(),
            Some(p) if p.is_file() => vec![p.clone()],
            Some(dir) => {
                let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
                    .with_context(|| format!("reading the folder {}", dir.display()))?
                    .filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| regimewatch::resops::id_from_file_name(p).is_some())
                    .collect();
                files.sort_by_key(|p| regimewatch::resops::id_from_file_name(p));
                if files.is_empty() {
                    anyhow::bail!(
                        "{}: no ResOpsUS_<id>.csv file (expected the daily files of                          resops-change-free)",
                        dir.display()
                    );
                }
                files
            }
        },
    };
    let total = (settings.histories * settings.scenarios.len()) as u64;
    let bar = if a.json || !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(total)
    };
    let results = detection::run(&settings, |_, _| bar.inc(1))?;
    bar.finish_and_clear();
    if let Some(path) = &a.svg {
        let svg = regimewatch::report::figures::detection_svg(
            &results,
            settings.confirm.calibration.alarm_level,
        )?;
        std::fs::write(path, svg).with_context(|| format!("writing {}", path.display()))?;
    }
    if a.json {
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "settings": settings,
                "scenarios": results,
            }))?
        );
    } else {
        print!("{}", detection::table(&results, &settings));
        if let Some(path) = &a.svg {
            println!("figure: {}", path.display());
        }
    }
    Ok(())
}

#[derive(Debug, clap::Args)]
struct ProducerArgs {
    #[command(flatten)]
    work: Workload,
    #[arg(long)]
    service: String,
}

/// Runs `regimewatch bench`.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.command {
        BenchCommand::Latency(a) => latency(*a),
        BenchCommand::Detection(a) => detection(a),
        BenchCommand::Dashboard(a) => super::bench_dashboard::run(a),
        BenchCommand::Producer(a) => producer(a),
    }
}

/// A deterministic history of `samples` steps: ds = 4, one continuous action, q = 3, episodes of
/// `len` steps (the values only need to be finite and distinct; nothing is learnt from them).
fn synthetic(samples: u64, len: usize) -> anyhow::Result<Dataset> {
    anyhow::ensure!(
        samples > 0 && len > 0,
        "--samples and --episode-len must be positive"
    );
    let mut episodes = Vec::new();
    let mut done = 0u64;
    while done < samples {
        let n = len.min((samples - done) as usize);
        let v = |k: u64, j: u64| ((done + k) * 7 + j * 13) as f64 * 1e-3;
        let states = (0..n as u64)
            .flat_map(|k| (0..4).map(move |j| v(k, j)))
            .collect();
        let actions = (0..n as u64).map(|k| v(k, 5)).collect();
        let features = (0..n as u64)
            .flat_map(|k| (0..3).map(move |j| v(k, 7 + j)))
            .collect();
        episodes.push(Episode::new(
            "bench",
            4,
            states,
            Actions::Continuous {
                dim: 1,
                values: actions,
            },
            3,
            features,
        )?);
        done += n as u64;
    }
    Ok(Dataset::new(
        "bench",
        episodes,
        vec![],
        vec![],
        vec![],
        0.99,
    )?)
}

/// A Lake Como table through the paper's pipeline (γ = 0.9999, raw features).
fn como(path: &Path) -> anyhow::Result<Dataset> {
    let table = DailyTable::read_csv(path)?;
    let what = path.display().to_string();
    Ok(build_dataset(&table, &what, PipelineSettings::default())?.dataset)
}

fn producer(a: ProducerArgs) -> anyhow::Result<()> {
    let shutdown = Shutdown::on_signals()?;
    if let Some(cpu) = a.work.producer_cpu {
        regimewatch::transport::cpu::pin_current_thread(cpu)?;
    }
    let dataset = match &a.work.como {
        Some(path) => como(path)?,
        None => synthetic(a.work.samples, a.work.episode_len)?,
    };
    let settings = FeedSettings {
        service: a.service,
        per_episode: a.work.per_episode,
        rate: (a.work.rate > 0.0).then_some(a.work.rate),
        from_seq: 0,
        flow: a.work.flow,
        subscribers: 1,
        wait_timeout: Duration::from_secs(30),
        ack_timeout: Duration::from_secs(10),
        resume_on_loss: false,
        reconnect_timeout: None,
    };
    let outcome = feed(&dataset, &settings, &shutdown)?;
    println!("{}", serde_json::to_string(&outcome)?);
    Ok(())
}

#[derive(Serialize)]
struct LatencyReport {
    publish_to_ingest_ns: Percentiles,
    episode_decision_ns: Percentiles,
    /// Time inside the sink per episode (the math alone).
    sink_ns: Percentiles,
    samples: u64,
    lost: u64,
    throughput_per_s: f64,
    episodes: u64,
    rate_requested_per_s: f64,
    producer_rate_per_s: f64,
    per_episode: bool,
    flow: FlowControl,
    sink: String,
    /// The Lake Como table published, if any.
    como: Option<String>,
    /// With `--dashboard-clients`: what the browser-like load saw.
    dashboard: Option<super::bench_dashboard::LoadReport>,
    /// `shm` or `zenoh`.
    via: Via,
    /// With `--via zenoh`: the counters of `bridge out` and `bridge in`.
    bridges: Option<serde_json::Value>,
}

fn latency(a: LatencyArgs) -> anyhow::Result<()> {
    let w = &a.work;
    anyhow::ensure!(
        w.rate >= 0.0 && w.rate.is_finite(),
        "--rate {}: expected ≥ 0 samples/s",
        w.rate
    );
    let factory: Arc<dyn SinkFactory> = match a.sink {
        SinkKind::Count => Arc::new(CountingSinkFactory),
        SinkKind::NsGirl => {
            anyhow::ensure!(
                w.como.is_some(),
                "--sink ns-girl needs --como FILE (a Lake Como daily table, e.g. from \
                 `regimewatch simulate como --out DIR`): the synthetic history has nothing to learn"
            );
            Arc::new(a.engine.factory()?)
        }
    };
    if let Some(path) = &w.como {
        // fail here, with the file named, rather than in the producer
        como(path)?;
    }
    let shutdown = Shutdown::on_signals()?;
    let service = format!(
        "regimewatch/bench/{}-{}",
        std::process::id(),
        regimewatch::transport::payload::now_ns()
    );
    let exe = std::env::current_exe().context("cannot find the current executable")?;
    // With --via zenoh the monitor reads what bridge in republishes under another name.
    let bridges = if a.via == Via::Zenoh {
        Some(Bridges::start(&exe, &service, a.port)?)
    } else {
        None
    };
    let watched = match &bridges {
        Some(b) => b.local.clone(),
        None => service.clone(),
    };
    let mut cmd = Command::new(&exe);
    cmd.args(["bench", "producer", "--service", &service])
        .args(["--samples", &w.samples.to_string()])
        .args(["--rate", &w.rate.to_string()])
        .args(["--episode-len", &w.episode_len.to_string()])
        .args([
            "--flow",
            if w.flow == FlowControl::Block {
                "block"
            } else {
                "drop"
            },
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    if w.per_episode {
        cmd.arg("--per-episode");
    }
    if let Some(path) = &w.como {
        cmd.arg("--como").arg(path);
    }
    if let Some(cpu) = w.producer_cpu {
        cmd.args(["--producer-cpu", &cpu.to_string()]);
    }
    let child = cmd.spawn().context("cannot start the producer process")?;
    // the producer runs on its own; if it fails, stop the monitor instead of waiting forever
    let watchdog = {
        let shutdown = shutdown.clone();
        std::thread::spawn(move || {
            let out = child.wait_with_output();
            if !out.as_ref().is_ok_and(|o| o.status.success()) {
                shutdown.request();
            }
            out
        })
    };
    let settings = MonitorSettings {
        services: vec![watched.clone()],
        state_dir: None,
        until_end: true,
        publish_events: true,
        measure: true,
        spin: a.spin,
        ingest_cpu: a.ingest_cpu,
    };
    // The dashboard and its load, attached for the whole run when asked.
    let mut output = Output::discard();
    let dashboard = if a.dashboard_clients > 0 {
        let (hub, sender) = regimewatch::dashboard::Hub::start();
        let server = regimewatch::dashboard::serve(
            hub,
            &super::bench_dashboard::bench_server(a.dashboard_clients),
        )?;
        output = output.with_tap(move |v| sender.send(v.clone()));
        let paths = vec![
            "/".to_string(),
            "/api/streams".to_string(),
            format!("/stream/{watched}"),
            format!("/api/streams/{watched}"),
        ];
        let load = super::bench_dashboard::Load::attach(
            server.addr(),
            a.dashboard_clients,
            paths,
            Duration::from_millis(5),
        );
        Some((server, load))
    } else {
        None
    };
    let outcome = monitor::run(&settings, factory, output, shutdown.clone())?;
    let dashboard = dashboard.map(|(server, load)| {
        let report = load.finish();
        server.stop();
        report
    });
    let out = watchdog
        .join()
        .map_err(|_| anyhow::anyhow!("the producer watchdog panicked"))?
        .context("waiting for the producer")?;
    anyhow::ensure!(out.status.success(), "the producer failed ({})", out.status);
    let bridges = bridges.map(Bridges::finish).transpose()?;
    let produced: FeedOutcome =
        serde_json::from_slice(&out.stdout).context("reading the producer's summary")?;
    let m = outcome
        .measurements
        .context("the monitor measured nothing")?;
    let s = &outcome.streams[0];
    let received = s.counters.steps - s.counters.duplicate_steps;
    let span_s = (m.last_ingest_ns.saturating_sub(m.first_ingest_ns)) as f64 / 1e9;
    let samples = produced.total_steps;
    let report = LatencyReport {
        publish_to_ingest_ns: Percentiles::of(&m.publish_to_ingest_ns),
        episode_decision_ns: Percentiles::of(&m.episode_decision_ns),
        sink_ns: Percentiles::of(&m.sink_ns),
        samples,
        lost: samples.saturating_sub(received),
        throughput_per_s: if span_s > 0.0 {
            received as f64 / span_s
        } else {
            0.0
        },
        episodes: s.counters.episodes,
        rate_requested_per_s: w.rate,
        producer_rate_per_s: produced.rate_per_s,
        per_episode: w.per_episode,
        flow: w.flow,
        sink: factory_name(a.sink).into(),
        como: w.como.as_ref().map(|p| p.display().to_string()),
        dashboard,
        via: a.via,
        bridges,
    };
    if a.json {
        println!("{}", serde_json::to_string(&report)?);
    } else {
        let rate = if w.rate > 0.0 {
            format!("{} samples/s", w.rate)
        } else {
            "as fast as possible".into()
        };
        let history = match &report.como {
            Some(path) => format!("{path}: {samples} steps, {} episodes", report.episodes),
            None => format!("{samples} steps in episodes of {}", w.episode_len),
        };
        let sink = match a.sink {
            SinkKind::Count => "sink count (transport only, not the IRL engine)".to_string(),
            SinkKind::NsGirl => format!("sink ns-girl ({})", a.engine.describe()),
        };
        let via = match &report.bridges {
            Some(_) => ", via bridge out → zenoh (TCP loopback) → bridge in",
            None => ", via iceoryx2 shared memory",
        };
        println!(
            "bench latency: {history} ({}), {rate}, flow {:?}, {sink}{via}",
            if w.per_episode {
                "one sample per episode"
            } else {
                "one sample per step"
            },
            w.flow
        );
        println!(
            "  publish → ingest:         {}",
            report.publish_to_ingest_ns.human_us()
        );
        println!(
            "  end of episode → decision: {}",
            report.episode_decision_ns.human_us()
        );
        println!("  inside the sink:           {}", report.sink_ns.human_us());
        if let Some(d) = &report.dashboard {
            println!(
                "  dashboard: {} event feeds ({} changes received), pages {}; {} failed requests",
                d.feed_clients,
                d.changes_received,
                super::bench_dashboard::ms(&d.all_pages_ns),
                d.failed_requests
            );
        }
        println!(
            "  throughput {:.0} steps/s at ingest (producer {:.0} samples/s); {} episodes; lost {}",
            report.throughput_per_s, report.producer_rate_per_s, report.episodes, report.lost
        );
    }
    if let Some(f) = &s.failure {
        anyhow::bail!("the stream failed: {f}");
    }
    if w.flow == FlowControl::Block && report.lost > 0 {
        anyhow::bail!("{} samples lost in blocking mode", report.lost);
    }
    Ok(())
}

/// `bridge out` and `bridge in` as child processes on loopback, for `bench latency --via zenoh`.
struct Bridges {
    /// `out` and `in`, each until it has been waited for; the ones still here are killed when
    /// the benchmark fails before they end.
    children: Vec<BridgeChild>,
    /// The local service bridge in publishes into (what the monitor watches).
    local: String,
}

struct BridgeChild {
    name: &'static str,
    child: std::process::Child,
    /// What the bridge says on stderr, read as it comes (a pipe nobody reads would stop the
    /// bridge once full); joined when the bridge has ended.
    stderr: Option<std::thread::JoinHandle<String>>,
}

impl Drop for Bridges {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.child.kill();
            let _ = c.child.wait();
        }
    }
}

impl Bridges {
    fn start(exe: &Path, service: &str, port: u16) -> anyhow::Result<Self> {
        let port = match port {
            0 => std::net::TcpListener::bind("127.0.0.1:0")?
                .local_addr()?
                .port(),
            p => p,
        };
        let endpoint = format!("tcp/127.0.0.1:{port}");
        let local = format!("{service}-in");
        let spawn = |name: &'static str, args: &[&str]| -> anyhow::Result<BridgeChild> {
            let mut child = Command::new(exe)
                .args(args)
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .context("cannot start a bridge process")?;
            let stderr = child.stderr.take().map(|mut e| {
                std::thread::spawn(move || {
                    let mut bytes = Vec::new();
                    let _ = std::io::Read::read_to_end(&mut e, &mut bytes);
                    String::from_utf8_lossy(&bytes).into_owned()
                })
            });
            Ok(BridgeChild {
                name,
                child,
                stderr,
            })
        };
        let mut bridges = Bridges {
            children: Vec::new(),
            local,
        };
        let inbound = spawn(
            "in",
            &[
                "bridge",
                "in",
                "--service",
                service,
                "--local-service",
                &bridges.local,
                "--listen",
                &endpoint,
                "--until-end",
                "--json",
            ],
        )?;
        bridges.children.push(inbound);
        let out = spawn(
            "out",
            &[
                "bridge",
                "out",
                "--service",
                service,
                "--connect",
                &endpoint,
                "--until-end",
                "--json",
            ],
        )?;
        bridges.children.insert(0, out);
        Ok(bridges)
    }

    /// Waits for both to end (they do once the monitor has the end of the stream) and returns
    /// their counters. A bridge leaves `children` only once it has ended, so that on an error
    /// the ones not waited for are killed (by `drop`).
    fn finish(mut self) -> anyhow::Result<serde_json::Value> {
        let mut stats = serde_json::Map::new();
        while let Some(c) = self.children.first_mut() {
            let name = c.name;
            let mut stdout = Vec::new();
            if let Some(mut o) = c.child.stdout.take() {
                std::io::Read::read_to_end(&mut o, &mut stdout)
                    .with_context(|| format!("reading bridge {name}'s output"))?;
            }
            let status = c
                .child
                .wait()
                .with_context(|| format!("waiting for bridge {name}"))?;
            let c = self.children.remove(0);
            let stderr = c.stderr.and_then(|t| t.join().ok()).unwrap_or_default();
            anyhow::ensure!(
                status.success(),
                "bridge {name} failed ({status}){}",
                match stderr.trim() {
                    "" => String::new(),
                    said => format!("; it said:\n{said}"),
                }
            );
            let v: serde_json::Value = serde_json::from_slice(&stdout)
                .with_context(|| format!("reading bridge {name}'s counters"))?;
            stats.insert(name.into(), v);
        }
        Ok(serde_json::Value::Object(stats))
    }
}

fn factory_name(kind: SinkKind) -> &'static str {
    match kind {
        SinkKind::Count => "count",
        SinkKind::NsGirl => regimewatch::sinks::ns_girl::SINK_NAME,
    }
}
