//! `regimewatch bench dashboard`, and the browser-like load that `bench latency
//! --dashboard-clients N` attaches to a measured monitor.
//!
//! The load: N event-feed clients (`/api/events`, read as fast as they arrive) and one page
//! client that fetches the pages and the API in turn, as a browser does (a new connection per
//! request, so each time includes connecting), recording each request's time with
//! hdrhistogram, per path.
//!
//! `bench dashboard` plays the embedded Lake Como history — its records made once by the real
//! replay (watcher, confirmation, final intervals) — into one hub under `--streams` names at
//! `--interval-ms` per episode and stream, with the load attached, and reports the page times
//! against the target (p99 ≤ 50 ms with 8 streams and 10 feeds).

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hdrhistogram::Histogram;
use serde::Serialize;
use serde_json::Value;

use regimewatch::dashboard::{records, serve, Hub, ServerSettings};
use regimewatch::transport::latency::Percentiles;

/// What the load saw.
#[derive(Debug, Serialize)]
pub struct LoadReport {
    /// Event-feed clients attached for the whole run.
    pub feed_clients: usize,
    /// Changes received, summed over the feed clients.
    pub changes_received: u64,
    /// Requests that failed (connection refused, not 200; a 404 for a stream that has not
    /// reported yet is not counted, nor timed).
    pub failed_requests: u64,
    /// Per path: time to the full response, ns.
    pub page_ns: BTreeMap<String, Percentiles>,
    /// All paths together.
    pub all_pages_ns: Percentiles,
}

/// The browser-like load on a dashboard server.
pub struct Load {
    stop: Arc<AtomicBool>,
    changes: Arc<AtomicU64>,
    feeds: Vec<JoinHandle<()>>,
    pages: JoinHandle<(BTreeMap<String, Histogram<u64>>, u64)>,
    clients: usize,
}

fn histogram() -> Histogram<u64> {
    Histogram::new_with_bounds(1, 60_000_000_000, 3).expect("valid bounds")
}

/// What one GET gave.
enum Got {
    /// 200, whole body read, in ns.
    Ok(u64),
    /// 404: the stream asked for has not reported yet (the start of a run).
    NotYet,
    Failed,
}

/// One GET with a fresh connection.
fn timed_get(addr: SocketAddr, path: &str) -> Got {
    match get_once(addr, path) {
        Some((true, ns)) => Got::Ok(ns),
        Some((false, _)) if path.starts_with("/api/streams/") => Got::NotYet,
        _ => Got::Failed,
    }
}

/// `(status was 200, ns)` of a GET with a fresh connection, its whole body read.
fn get_once(addr: SocketAddr, path: &str) -> Option<(bool, u64)> {
    let t = Instant::now();
    let mut s = TcpStream::connect(addr).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(10))).ok()?;
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .ok()?;
    let mut body = Vec::new();
    s.read_to_end(&mut body).ok()?;
    if body.starts_with(b"HTTP/1.1 200") {
        Some((true, t.elapsed().as_nanos() as u64))
    } else {
        Some((false, 0)).filter(|_| body.starts_with(b"HTTP/1.1 404"))
    }
}

impl Load {
    /// Attaches `clients` event feeds and one page client fetching `paths` in turn, one every
    /// `page_every`.
    pub fn attach(
        addr: SocketAddr,
        clients: usize,
        paths: Vec<String>,
        page_every: Duration,
    ) -> Load {
        let stop = Arc::new(AtomicBool::new(false));
        let changes = Arc::new(AtomicU64::new(0));
        let feeds = (0..clients)
            .map(|_| {
                let (stop, changes) = (Arc::clone(&stop), Arc::clone(&changes));
                std::thread::spawn(move || {
                    let Ok(mut s) = TcpStream::connect(addr) else {
                        return;
                    };
                    let _ = s.set_read_timeout(Some(Duration::from_millis(200)));
                    if write!(s, "GET /api/events HTTP/1.1\r\nHost: {addr}\r\n\r\n").is_err() {
                        return;
                    }
                    let mut r = BufReader::new(s);
                    let mut line = String::new();
                    while !stop.load(Ordering::Relaxed) {
                        line.clear();
                        match r.read_line(&mut line) {
                            Ok(0) => return,
                            Ok(_) if line.starts_with("event: change") => {
                                changes.fetch_add(1, Ordering::Relaxed);
                            }
                            _ => {}
                        }
                    }
                })
            })
            .collect();
        let pages = {
            let stop = Arc::clone(&stop);
            std::thread::spawn(move || {
                let mut by_path: BTreeMap<String, Histogram<u64>> = BTreeMap::new();
                let mut failed = 0;
                let mut i = 0;
                while !stop.load(Ordering::Relaxed) {
                    let path = &paths[i % paths.len()];
                    i += 1;
                    match timed_get(addr, path) {
                        Got::Ok(ns) => {
                            let _ = by_path
                                .entry(path.clone())
                                .or_insert_with(histogram)
                                .record(ns);
                        }
                        Got::NotYet => {}
                        Got::Failed => failed += 1,
                    }
                    std::thread::sleep(page_every);
                }
                (by_path, failed)
            })
        };
        Load {
            stop,
            changes,
            feeds,
            pages,
            clients,
        }
    }

    /// Stops the clients and reports.
    pub fn finish(self) -> LoadReport {
        self.stop.store(true, Ordering::Relaxed);
        for f in self.feeds {
            let _ = f.join();
        }
        let (by_path, failed) = self.pages.join().unwrap_or_default();
        let mut all = histogram();
        for h in by_path.values() {
            let _ = all.add(h);
        }
        LoadReport {
            feed_clients: self.clients,
            changes_received: self.changes.load(Ordering::Relaxed),
            failed_requests: failed,
            page_ns: by_path
                .iter()
                .map(|(p, h)| (p.clone(), Percentiles::of(h)))
                .collect(),
            all_pages_ns: Percentiles::of(&all),
        }
    }
}

/// Server settings for a benchmark: loopback, and a rate limit no benchmark client reaches
/// (every client of a benchmark shares one address).
pub fn bench_server(clients: usize) -> ServerSettings {
    let mut s = ServerSettings::new(SocketAddr::from(([127, 0, 0, 1], 0)));
    s.requests_per_s = 100_000;
    s.burst = 100_000;
    s.max_subscribers = clients.max(1) + 2;
    s
}

/// Arguments of `regimewatch bench dashboard`.
#[derive(Debug, clap::Args)]
pub struct DashboardArgs {
    /// Streams shown at once (each plays the embedded Lake Como history).
    #[arg(long, default_value_t = 8)]
    streams: usize,
    /// Event-feed clients attached.
    #[arg(long, default_value_t = 10)]
    clients: usize,
    /// Milliseconds between a stream's episodes.
    #[arg(long, default_value_t = 100)]
    interval_ms: u64,
    /// Milliseconds between the page client's requests.
    #[arg(long, default_value_t = 5)]
    page_every_ms: u64,
    /// One JSON object instead of text.
    #[arg(long)]
    json: bool,
}

#[derive(Serialize)]
struct DashboardReport {
    streams: usize,
    episodes_per_stream: usize,
    interval_ms: u64,
    records_applied: u64,
    records_dropped: u64,
    load: LoadReport,
    target_p99_ms: f64,
    target_met: bool,
}

/// The embedded Lake Como history's records, as a replay makes them.
fn como_records() -> anyhow::Result<(Vec<Value>, Vec<Value>, Value)> {
    let table = regimewatch::como::fixture_table()?;
    let settings = regimewatch::watch::replay::ReplaySettings::default();
    let data = regimewatch::como::build_dataset(&table, "fixture", settings.pipeline)?;
    let labels: Vec<String> = data.years.iter().map(i32::to_string).collect();
    let mut per_episode = Vec::new();
    let unit = regimewatch::report::replay::UNIT;
    let result =
        regimewatch::watch::replay::replay_dataset(&data, "fixture", &settings, |u, c| {
            per_episode.push(Value::Array(records::of_push("S", u, c, &labels, unit)));
        })?;
    let open = records::opened(
        "S",
        "replay",
        "years",
        &regimewatch::como::features::FEATURE_NAMES.map(str::to_string),
    );
    let end = records::result("S", regimewatch::report::replay::to_json(&result));
    Ok((vec![open], per_episode, end))
}

fn renamed(v: &Value, name: &str) -> Value {
    let mut v = v.clone();
    v["stream"] = Value::String(name.to_string());
    v
}

/// Runs `regimewatch bench dashboard`.
pub fn run(a: DashboardArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.streams > 0, "--streams must be positive");
    eprintln!("bench dashboard: replaying the embedded Lake Como history once for its records…");
    let (open, episodes, end) = como_records()?;
    let (hub, sender) = Hub::start();
    let server = serve(hub.clone(), &bench_server(a.clients))?;
    let addr = server.addr();
    let names: Vec<String> = (0..a.streams).map(|i| format!("dam-{}", i + 1)).collect();
    for n in &names {
        for r in &open {
            sender.send(renamed(r, n));
        }
    }
    let mut paths = vec!["/".to_string(), "/api/streams".to_string()];
    for n in names.iter().take(2) {
        paths.push(format!("/stream/{n}"));
        paths.push(format!("/api/streams/{n}"));
    }
    let load = Load::attach(
        addr,
        a.clients,
        paths,
        Duration::from_millis(a.page_every_ms),
    );
    for batch in &episodes {
        for n in &names {
            for r in batch.as_array().into_iter().flatten() {
                sender.send(renamed(r, n));
            }
        }
        std::thread::sleep(Duration::from_millis(a.interval_ms));
    }
    for n in &names {
        sender.send(renamed(&end, n));
    }
    std::thread::sleep(Duration::from_millis(500));
    let load = load.finish();
    server.stop();
    let p99_ms = load.all_pages_ns.p99 as f64 / 1e6;
    let report = DashboardReport {
        streams: a.streams,
        episodes_per_stream: episodes.len(),
        interval_ms: a.interval_ms,
        records_applied: hub.applied(),
        records_dropped: hub.dropped(),
        target_p99_ms: 50.0,
        target_met: p99_ms <= 50.0 && load.failed_requests == 0,
        load,
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!(
        "bench dashboard: {} streams × {} episodes (one every {} ms each), {} event feeds; {} records applied, {} dropped",
        report.streams,
        report.episodes_per_stream,
        report.interval_ms,
        report.load.feed_clients,
        report.records_applied,
        report.records_dropped
    );
    for (path, p) in &report.load.page_ns {
        println!("  GET {path:<22} {}", ms(p));
    }
    println!("  all pages              {}", ms(&report.load.all_pages_ns));
    println!(
        "  changes received by the feeds: {}; failed requests: {}",
        report.load.changes_received, report.load.failed_requests
    );
    println!(
        "  target: page p99 ≤ 50 ms → {} (p99 {:.2} ms)",
        if report.target_met { "met" } else { "NOT met" },
        p99_ms
    );
    Ok(())
}

/// Percentiles in ms, for people.
pub fn ms(p: &Percentiles) -> String {
    let ms = |ns: u64| ns as f64 / 1e6;
    format!(
        "p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms ({} requests)",
        ms(p.p50),
        ms(p.p99),
        ms(p.max),
        p.count
    )
}
