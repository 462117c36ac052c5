//! `feed` and `monitor` as processes (the built binary) over iceoryx2: every episode arrives
//! intact, crashes and restarts lose nothing and process nothing twice, faults are reported.
//!
//! Each scenario (intact delivery per step and per episode, SIGKILL and restart, a producer dying
//! mid-episode, a sequence gap, mismatched dimensions and SIGTERM, many streams) is written once,
//! as a function of the [`Sink`] the monitor runs, and run on both: `--sink count` on small
//! synthetic `.npy` datasets (the counting sink lists every episode it saw with its digest), and
//! `--sink ns-girl` (the product: the summary's labels show every episode once, and the final
//! segmentation must equal the batch search on the same episodes, `run_segment` on the Σ-GIRL
//! cost) on simulated 12-year Lake Como tables, or on the synthetic datasets where the scenario
//! is about the transport alone (intact delivery, dimensions). `for_both_sinks!` makes one
//! `#[test]` per scenario and sink (`SCENARIO::count`, `SCENARIO::ns_girl`). The 65-year history
//! is also compared with `regimewatch replay` of the table (segmentation and every event).
//!
//! Every test uses its own service names (pid + counter), bounds every wait, kills what it
//! started, and removes dead processes' shared memory at the end.

mod common;

use common::{summary, text, Scratch};

use std::io::{BufRead, BufReader};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use regimewatch::como::{build_dataset, DailyTable, PipelineSettings};
use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
use regimewatch::data::npy::{write_f64, write_i64};
use regimewatch::data::{load, Actions, Dataset, Episode, LoadOptions};
use regimewatch::report::segment::to_json;
use regimewatch::search::{run_segment, SegmentSettings};
use regimewatch::transport::node::cleanup_dead_nodes;
use regimewatch::transport::sink::episode_digest;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_regimewatch");
const TIMEOUT: Duration = Duration::from_secs(30);
/// Bound on waits that include NS-Σ-GIRL decisions (a 65-year history on a loaded 2-core
/// machine takes seconds; the bound only keeps a hung test from hanging forever).
const LONG: Duration = Duration::from_secs(300);

/// A deterministic dataset: `n` episodes of lengths 20, 21, 22, …, state dim `ds`, one
/// continuous action, 2 features, values from a seeded LCG.
fn dataset(seed: u64, n: usize, ds: usize) -> Dataset {
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = move || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let episodes = (0..n)
        .map(|i| {
            let len = 20 + i;
            let states = (0..len * ds).map(|_| next()).collect();
            let actions = (0..len).map(|_| next()).collect();
            let features = (0..len * 2).map(|_| next()).collect();
            Episode::new(
                "test",
                ds,
                states,
                Actions::Continuous {
                    dim: 1,
                    values: actions,
                },
                2,
                features,
            )
            .unwrap()
        })
        .collect();
    let labels = (0..n).map(|i| format!("{}", 1990 + i)).collect();
    Dataset::new("test", episodes, vec![], vec![], labels, 0.95).unwrap()
}

/// Writes `d` as an `.npy` folder (states, actions, reward_features, episodes with ids
/// 1990, 1991, …) and returns the folder and the dataset as the loader reads it back.
fn write_dataset(dir: &Path, name: &str, d: &Dataset) -> (PathBuf, Dataset) {
    let p = dir.join(name);
    std::fs::create_dir_all(&p).unwrap();
    let n = d.n_steps();
    let (ds, q) = (d.state_dim(), d.n_features());
    let cat =
        |f: &dyn Fn(&Episode) -> Vec<f64>| d.episodes.iter().flat_map(f).collect::<Vec<f64>>();
    write_f64(
        &p.join("states.npy"),
        &[n, ds],
        &cat(&|e| e.states().to_vec()),
    )
    .unwrap();
    write_f64(
        &p.join("actions.npy"),
        &[n],
        &cat(&|e| e.continuous_action_values()),
    )
    .unwrap();
    write_f64(
        &p.join("reward_features.npy"),
        &[n, q],
        &cat(&|e| e.all_features().to_vec()),
    )
    .unwrap();
    let ids: Vec<i64> = d
        .episodes
        .iter()
        .enumerate()
        .flat_map(|(i, e)| std::iter::repeat_n(1990 + i as i64, e.len()))
        .collect();
    write_i64(&p.join("episodes.npy"), &[n], &ids).unwrap();
    let loaded = load(&p, &LoadOptions::with_gamma(0.99)).unwrap();
    assert_eq!(loaded.len(), d.len());
    (p, loaded)
}

trait ContinuousValues {
    fn continuous_action_values(&self) -> Vec<f64>;
}

impl ContinuousValues for Episode {
    fn continuous_action_values(&self) -> Vec<f64> {
        (0..self.len())
            .flat_map(|t| self.continuous_action(t).to_vec())
            .collect()
    }
}

/// A running monitor whose JSON lines are read on a thread.
struct Monitor {
    child: Child,
    lines: mpsc::Receiver<Value>,
    seen: Vec<Value>,
    timeout: Duration,
}

impl Monitor {
    /// A monitor with the counting sink (transport checks).
    fn start_count(services: &[&str], extra: &[&str]) -> Self {
        let mut args = vec!["--sink", "count"];
        args.extend_from_slice(extra);
        Self::start(services, &args)
    }

    /// A monitor with the default sink (the NS-Σ-GIRL engine).
    fn start(services: &[&str], extra: &[&str]) -> Self {
        let mut cmd = Command::new(BIN);
        cmd.args(["monitor", "--json"]);
        for s in services {
            cmd.args(["--service", s]);
        }
        let mut child = cmd
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let out = child.stdout.take().unwrap();
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let v: Value = serde_json::from_str(&line)
                    .unwrap_or_else(|e| panic!("monitor printed a non-JSON line {line:?}: {e}"));
                if tx.send(v).is_err() {
                    break;
                }
            }
        });
        Monitor {
            child,
            lines,
            seen: Vec::new(),
            timeout: TIMEOUT,
        }
    }

    /// A monitor with the NS-Σ-GIRL sink and the longer bound on waits.
    fn start_ns(services: &[&str], extra: &[&str]) -> Self {
        let mut m = Self::start(services, extra);
        m.timeout = LONG;
        m
    }

    /// Waits (bounded) for a record satisfying `pred`; returns it.
    fn wait_for(&mut self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        if let Some(v) = self.seen.iter().find(|v| pred(v)) {
            return v.clone();
        }
        let deadline = Instant::now() + self.timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok(v) => {
                    self.seen.push(v.clone());
                    if pred(&v) {
                        return v;
                    }
                }
                Err(_) => {
                    let _ = self.child.kill();
                    panic!(
                        "timed out waiting for {what}; records so far: {:#?}",
                        self.seen
                    );
                }
            }
        }
    }

    /// Waits (bounded) for the monitor to exit; returns its status and the records it printed.
    fn finish(mut self) -> (std::process::ExitStatus, Vec<Value>, String) {
        let status = wait_child_for(&mut self.child, "monitor", self.timeout);
        while let Ok(v) = self.lines.recv_timeout(Duration::from_secs(5)) {
            self.seen.push(v);
        }
        let mut err = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        (status, std::mem::take(&mut self.seen), err)
    }

    fn kill9(mut self) {
        self.child.kill().unwrap();
        let _ = self.child.wait();
    }

    fn term(&self) {
        let ok = Command::new("kill")
            .args(["-TERM", &self.child.id().to_string()])
            .status()
            .unwrap();
        assert!(ok.success());
    }
}

impl Drop for Monitor {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn wait_child(child: &mut Child, what: &str) -> std::process::ExitStatus {
    wait_child_for(child, what, TIMEOUT)
}

fn wait_child_for(child: &mut Child, what: &str, timeout: Duration) -> std::process::ExitStatus {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                use std::io::Read;
                let _ = e.read_to_string(&mut err);
            }
            panic!("{what} did not exit within {timeout:?}; its stderr: {err}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn spawn_feed(data: &Path, service: &str, extra: &[&str]) -> Child {
    Command::new(BIN)
        .args([
            "feed",
            "--data",
            data.to_str().unwrap(),
            "--service",
            service,
        ])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

fn feed(data: &Path, service: &str, extra: &[&str]) -> Output {
    let mut child = spawn_feed(data, service, extra);
    wait_child(&mut child, "feed");
    child.wait_with_output().unwrap()
}

/// (index, first_seq, steps, digest) of every episode the counting sink saw.
fn seen(summary: &Value) -> Vec<(u64, u64, u64, u64)> {
    summary["sink"]["seen"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            (
                s["index"].as_u64().unwrap(),
                s["first_seq"].as_u64().unwrap(),
                s["steps"].as_u64().unwrap(),
                s["digest"].as_u64().unwrap(),
            )
        })
        .collect()
}

/// What `seen` must be for episodes `range` of `d`.
fn expected(d: &Dataset, range: std::ops::Range<usize>) -> Vec<(u64, u64, u64, u64)> {
    let mut seq = 0u64;
    let mut out = Vec::new();
    for (i, e) in d.episodes.iter().enumerate() {
        if range.contains(&i) {
            out.push((i as u64, seq, e.len() as u64, episode_digest(e)));
        }
        seq += e.len() as u64;
    }
    out
}

fn count(records: &[Value], event: &str) -> usize {
    records.iter().filter(|v| v["event"] == event).count()
}

fn cleanup() {
    cleanup_dead_nodes().unwrap();
}

// ---------------------------------------------------------------------------------------------
// The fault scenarios, once each, on both sinks.

/// The sink a scenario's monitor runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Sink {
    /// `--sink count` on synthetic `.npy` datasets.
    Count,
    /// `--sink ns-girl` (the default) on simulated 12-year Lake Como tables.
    NsGirl,
}

/// A stream's data: the file or folder `feed` reads, and its episodes as the monitor sees them.
struct Data {
    path: PathBuf,
    d: Dataset,
}

impl Data {
    /// The first seq (step) of episode `k`.
    fn seq(&self, k: usize) -> u64 {
        self.d.episodes[..k].iter().map(|e| e.len() as u64).sum()
    }
}

impl Sink {
    /// The scenario's constant for this sink.
    fn pick<T>(self, count: T, ns: T) -> T {
        match self {
            Sink::Count => count,
            Sink::NsGirl => ns,
        }
    }

    /// The data of seed `seed`: `episodes` synthetic episodes of state dim `state_dim` (count),
    /// or a simulated 12-year Como history (NS-Σ-GIRL, where the shape arguments do not apply).
    fn data(self, dir: &Path, seed: u64, episodes: usize, state_dim: usize) -> Data {
        match self {
            Sink::Count => {
                let name = format!("d{seed}-{episodes}-{state_dim}");
                let (path, d) = write_dataset(dir, &name, &dataset(seed, episodes, state_dim));
                Data { path, d }
            }
            Sink::NsGirl => {
                let path = simulate_como(dir, seed, 12);
                let d = como_dataset(&path);
                Data { path, d }
            }
        }
    }

    /// A monitor on `services` running this sink (with its bound on waits).
    fn monitor(self, services: &[&str], extra: &[&str]) -> Monitor {
        match self {
            Sink::Count => Monitor::start_count(services, extra),
            Sink::NsGirl => Monitor::start_ns(services, extra),
        }
    }

    /// Bound on a feed that waits for this sink's decisions.
    fn timeout(self) -> Duration {
        self.pick(TIMEOUT, LONG)
    }

    /// Starts a feed that waits for this sink's acknowledgements (NS-Σ-GIRL: `--ack-timeout
    /// 300`, the decisions take seconds).
    fn spawn_feed(self, data: &Path, service: &str, extra: &[&str]) -> Child {
        let mut args = self.pick(vec![], vec!["--ack-timeout", "300"]);
        args.extend_from_slice(extra);
        spawn_feed(data, service, &args)
    }

    /// Runs such a feed to its end (bounded).
    fn feed(self, data: &Path, service: &str, extra: &[&str]) -> Output {
        match self {
            Sink::Count => feed(data, service, extra),
            Sink::NsGirl => feed_ns(data, service, extra),
        }
    }

    /// The stream's summary shows episodes `range` of `data`, each exactly once: the counting
    /// sink's list of (index, first seq, steps, digest), or the NS-Σ-GIRL labels and the batch
    /// segmentation of those episodes.
    fn assert_result(self, records: &[Value], stream: &str, data: &Data, range: Range<usize>) {
        match self {
            Sink::Count => assert_eq!(
                seen(summary(records, stream)),
                expected(&data.d, range),
                "stream {stream}"
            ),
            Sink::NsGirl => assert_ns_result(records, stream, &data.d, range),
        }
    }
}

/// One `#[test]` per scenario and sink: `SCENARIO::count` and `SCENARIO::ns_girl`.
macro_rules! for_both_sinks {
    ($($scenario:ident),* $(,)?) => {
        $(
            mod $scenario {
                #[test]
                fn count() {
                    super::$scenario(super::Sink::Count);
                }

                #[test]
                fn ns_girl() {
                    super::$scenario(super::Sink::NsGirl);
                }
            }
        )*
    };
}

for_both_sinks!(
    every_episode_arrives_intact_per_step_and_per_episode,
    a_sigkilled_monitor_resumes_from_its_snapshot_without_losing_or_repeating_an_episode,
    an_unattended_feed_resumes_by_itself_where_the_restarted_monitor_stands,
    a_producer_dying_mid_episode_is_reported_and_the_episode_resent_whole,
    a_sequence_gap_is_reported_and_processing_resumes_at_the_next_whole_episode,
    one_monitor_watches_eight_streams_at_once,
    mismatched_dimensions_are_refused_with_a_clear_error_on_both_sides,
);

/// A feed whose dimensions differ from the stream's is refused by the feed (the live service) and
/// by a restarted monitor (its snapshot); SIGTERM ends the monitor with its summary. Both sinks
/// run on the same synthetic datasets: the dimensions are the transport's business.
fn mismatched_dimensions_are_refused_with_a_clear_error_on_both_sides(sink: Sink) {
    let dir = Scratch::new("rwtest", "dims");
    let state = dir.0.join("state");
    let state_s = state.to_str().unwrap();
    let a = dataset(5, 3, 2);
    let b = dataset(5, 3, 3);
    let (data_a, a) = write_dataset(&dir.0, "a", &a);
    let a = Data {
        path: data_a.clone(),
        d: a,
    };
    let (data_b, _) = write_dataset(&dir.0, "b", &b);
    let s = common::unique("rwtest", "dims");

    // producer side: the stream exists (held by the monitor) with ds = 2; a ds = 3 feed is refused
    let mut m = sink.monitor(&[&s], &["--state-dir", state_s]);
    m.wait_for("waiting", |v| v["event"] == "waiting");
    assert!(feed(&data_a, &s, &[]).status.success());
    m.wait_for("all of a", |v| v["event"] == "stream_end");
    let out = feed(&data_b, &s, &["--subscribers", "0"]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains("dimension mismatch")
            && err.contains("declares ds=2")
            && err.contains("has ds=3"),
        "{err}"
    );
    // SIGTERM ends the monitor cleanly with its summary; its state is that of a
    m.term();
    let (status, records, err) = m.finish();
    assert!(status.success(), "{err}");
    sink.assert_result(&records, &s, &a, 0..3);

    // monitor side: the snapshot says ds = 2, the service now declares ds = 3
    let snap: Vec<_> = std::fs::read_dir(&state)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(snap.len(), 1);
    let before = std::fs::read(&snap[0]).unwrap();
    let mut f = spawn_feed(&data_b, &s, &["--wait-timeout", "3"]);
    let m2 = sink.monitor(&[&s], &["--state-dir", state_s, "--until-end"]);
    let (status, records, err) = m2.finish();
    assert!(!status.success());
    assert!(
        err.contains("dimension mismatch") && err.contains("snapshot"),
        "{err}"
    );
    assert_eq!(count(&records, "stream_refused"), 1);
    assert_eq!(
        std::fs::read(&snap[0]).unwrap(),
        before,
        "the snapshot must not change"
    );
    let _ = f.kill();
    let _ = f.wait();
    cleanup();
}

/// Published per step and per episode, every episode reaches the sink whole, once, in order,
/// with its label. Both sinks run on the same synthetic dataset (the Como product run is
/// `como_the_monitor_decides_a_65_year_history_exactly_as_the_batch_search`).
fn every_episode_arrives_intact_per_step_and_per_episode(sink: Sink) {
    let dir = Scratch::new("rwtest", "intact");
    let d = dataset(1, 6, 3);
    let (data, d) = write_dataset(&dir.0, "d", &d);
    let data = Data { path: data, d };
    for per_episode in [false, true] {
        let s = common::unique("rwtest", "intact");
        let mut m = sink.monitor(&[&s], &["--until-end"]);
        m.wait_for("the monitor waiting", |v| v["event"] == "waiting");
        let args: &[&str] = if per_episode { &["--per-episode"] } else { &[] };
        let out = feed(&data.path, &s, args);
        assert!(out.status.success(), "feed failed: {}", text(&out.stderr));
        assert!(
            text(&out.stdout).contains("finished"),
            "{}",
            text(&out.stdout)
        );
        let (status, records, err) = m.finish();
        assert!(status.success(), "monitor failed: {err}");
        eprintln!("per_episode = {per_episode}"); // shown with a failure below
        sink.assert_result(&records, &s, &data, 0..6);
        let sum = summary(&records, &s);
        assert_eq!(sum["counters"]["gaps"], 0);
        assert_eq!(sum["counters"]["duplicate_steps"], 0);
        assert_eq!(count(&records, "episode"), 6);
        let open = records
            .iter()
            .find(|v| v["event"] == "stream_open")
            .unwrap();
        assert_eq!(open["decl"]["state_dim"], 3);
        let labels: Vec<_> = records
            .iter()
            .filter(|v| v["event"] == "episode")
            .map(|v| v["label"].clone())
            .collect();
        assert_eq!(labels[5], "1995");
    }
    cleanup();
}

/// SIGKILL mid-history, restart from the state dir, replay from seq 0: nothing lost, nothing
/// processed twice (with NS-Σ-GIRL: the final segmentation is the batch one).
fn a_sigkilled_monitor_resumes_from_its_snapshot_without_losing_or_repeating_an_episode(
    sink: Sink,
) {
    let dir = Scratch::new("rwtest", "restart");
    let state = dir.0.join("state");
    let state_s = state.to_str().unwrap();
    let data = sink.data(&dir.0, sink.pick(2, 11), 10, 2);
    let n = data.d.len();
    let s = common::unique("rwtest", "restart");
    // killed once this episode is decided (count: 20 + 21 + 22 steps; Como: 5 years)
    let killed_after = sink.pick(2, 4);

    let mut m1 = sink.monitor(&[&s], &["--state-dir", state_s]);
    m1.wait_for("waiting", |v| v["event"] == "waiting");
    // count: 300 steps/s; Como: 365 steps a year at 2000 steps/s, a year every 0.18 s
    let mut f1 = spawn_feed(
        &data.path,
        &s,
        &["--rate", sink.pick("300", "2000"), "--on-loss", "stop"],
    );
    m1.wait_for(&format!("{} episodes decided", killed_after + 1), |v| {
        v["event"] == "episode" && v["episode"] == killed_after
    });
    m1.kill9();

    let mut m2 = sink.monitor(&[&s], &["--state-dir", state_s, "--until-end"]);
    // the first producer notices that its subscriber is gone and stops (or had finished)
    let f1_status = wait_child(&mut f1, "first feed");
    let f1_out = f1.wait_with_output().unwrap();
    assert!(
        !f1_status.success() && text(&f1_out.stderr).contains("disappeared")
            || text(&f1_out.stdout).contains("finished"),
        "first feed: {} / {}",
        text(&f1_out.stdout),
        text(&f1_out.stderr)
    );
    // replay from the start: what was processed is ignored, the rest is processed once
    let mut f2 = sink.spawn_feed(&data.path, &s, &["--from-seq", "0"]);
    let open = m2.wait_for("resumed stream", |v| v["event"] == "stream_open");
    let resume = open["resume_seq"].as_u64().unwrap();
    let processed = open["episodes_processed"].as_u64().unwrap();
    assert!(resume >= data.seq(killed_after + 1), "resumed at {resume}");
    assert!(
        processed > killed_after as u64,
        "killed mid-history: {open}"
    );
    if sink == Sink::NsGirl {
        assert!(processed < n as u64, "killed mid-history: {open}");
    }
    assert_eq!(resume, data.seq(processed as usize), "{open}");
    let f2_status = wait_child_for(&mut f2, "second feed", sink.timeout());
    let f2_out = f2.wait_with_output().unwrap();
    assert!(f2_status.success(), "second feed: {}", text(&f2_out.stderr));
    assert!(
        text(&f2_out.stdout).contains("acknowledged"),
        "{}",
        text(&f2_out.stdout)
    );
    let (status, records, err) = m2.finish();
    assert!(status.success(), "monitor 2: {err}");
    sink.assert_result(&records, &s, &data, 0..n);
    let sum = summary(&records, &s);
    assert!(sum["counters"]["duplicate_steps"].as_u64().unwrap() >= resume);
    assert!(count(&records, "duplicates") >= 1);
    assert_eq!(sum["counters"]["gaps"], 0);
    cleanup();
}

/// Unattended: the monitor is SIGKILLed mid-history and restarted from its state dir. The feed
/// (default `--on-loss wait`) keeps the stream open, learns from `NAME/position` where the new
/// monitor stands and resumes there by itself: nothing lost, and the new monitor receives no
/// step twice (the steps after the snapshot are resent; the killed monitor's copies died with
/// it).
fn an_unattended_feed_resumes_by_itself_where_the_restarted_monitor_stands(sink: Sink) {
    let dir = Scratch::new("rwtest", "unattended");
    let state = dir.0.join("state");
    let state_s = state.to_str().unwrap();
    let data = sink.data(&dir.0, sink.pick(5, 14), 10, 2);
    let n = data.d.len();
    let s = common::unique("rwtest", "unattended");
    let killed_after = sink.pick(2, 4);
    let mut m1 = sink.monitor(&[&s], &["--state-dir", state_s]);
    m1.wait_for("waiting", |v| v["event"] == "waiting");
    let mut f = sink.spawn_feed(&data.path, &s, &["--rate", sink.pick("300", "2000")]);
    m1.wait_for(&format!("{} episodes decided", killed_after + 1), |v| {
        v["event"] == "episode" && v["episode"] == killed_after
    });
    m1.kill9();
    // the operator restarts the monitor; nobody touches the feed
    let mut m2 = sink.monitor(&[&s], &["--state-dir", state_s, "--until-end"]);
    let open = m2.wait_for("resumed stream", |v| v["event"] == "stream_open");
    let resume = open["resume_seq"].as_u64().unwrap();
    assert!(resume >= data.seq(killed_after + 1), "resumed at {resume}");
    let status = wait_child_for(&mut f, "the unattended feed", sink.timeout());
    let out = f.wait_with_output().unwrap();
    assert!(status.success(), "feed: {}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("acknowledged") && stdout.contains("resumed 1 time"),
        "{stdout} / {}",
        text(&out.stderr)
    );
    assert!(
        text(&out.stderr).contains(&format!("stands at seq {resume}: resumed there")),
        "{}",
        text(&out.stderr)
    );
    let (status, records, err) = m2.finish();
    assert!(status.success(), "monitor 2: {err}");
    sink.assert_result(&records, &s, &data, 0..n);
    let sum = summary(&records, &s);
    assert_eq!(sum["counters"]["duplicate_steps"], 0, "{sum}");
    assert_eq!(sum["counters"]["gaps"], 0, "{sum}");
    assert_eq!(sum["counters"]["incomplete_episodes"], 0, "{sum}");
    assert_eq!(count(&records, "duplicates"), 0);
    cleanup();
}

/// Unattended and slow (one episode a second, as a daily feed is slower still): the monitor is
/// SIGKILLed and restarted between two samples, so the count of subscribers is as it was, and
/// the new run's position is already there when the feed notices the loss at its next send.
/// The feed must notice the loss at that send (not 16 samples later), recognise the new run as
/// the consumer to resume with (not wait for yet another), and resume where it stands.
#[test]
fn a_slow_unattended_feed_resumes_with_a_monitor_restarted_between_two_samples() {
    let dir = Scratch::new("rwtest", "slow-unattended");
    let state = dir.0.join("state");
    let state_s = state.to_str().unwrap();
    let data = Sink::Count.data(&dir.0, 21, 5, 2);
    let n = data.d.len();
    let s = common::unique("rwtest", "slow-unattended");
    let mut m1 = Sink::Count.monitor(&[&s], &["--state-dir", state_s]);
    m1.wait_for("waiting", |v| v["event"] == "waiting");
    let mut f = spawn_feed(
        &data.path,
        &s,
        &["--per-episode", "--rate", "1", "--reconnect-timeout", "20"],
    );
    m1.wait_for("episode 1 decided", |v| {
        v["event"] == "episode" && v["episode"] == 1
    });
    m1.kill9();
    let mut m2 = Sink::Count.monitor(&[&s], &["--state-dir", state_s, "--until-end"]);
    let open = m2.wait_for("resumed stream", |v| v["event"] == "stream_open");
    let resume = open["resume_seq"].as_u64().unwrap();
    assert_eq!(resume, data.seq(2), "resumed at {resume}");
    let status = wait_child_for(&mut f, "the slow unattended feed", TIMEOUT);
    let out = f.wait_with_output().unwrap();
    assert!(status.success(), "feed: {}", text(&out.stderr));
    // The feed notices the loss after sending episode 2 to the new monitor, and resumes where
    // that one stands: before episode 2 (resent, the monitor drops the copy) or after it.
    let err = text(&out.stderr);
    let at: u64 = err
        .split("stands at seq ")
        .nth(1)
        .and_then(|t| t.split(':').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("no resume note: {err}"));
    assert!(
        at == data.seq(2) || at == data.seq(3),
        "resumed at {at}: {err}"
    );
    let (status, records, err) = m2.finish();
    assert!(status.success(), "monitor 2: {err}");
    Sink::Count.assert_result(&records, &s, &data, 0..n);
    let sum = summary(&records, &s);
    assert_eq!(sum["counters"]["gaps"], 0, "{sum}");
    if at == data.seq(3) {
        assert_eq!(count(&records, "duplicates"), 0);
    }
    cleanup();
}

/// The producer crashes inside an episode: the cut episode is reported and dropped, and a feed
/// restarted at its first step delivers it whole (the engine never sees the partial one).
fn a_producer_dying_mid_episode_is_reported_and_the_episode_resent_whole(sink: Sink) {
    let dir = Scratch::new("rwtest", "crash");
    let data = sink.data(&dir.0, sink.pick(3, 12), 5, 2);
    let n = data.d.len();
    let s = common::unique("rwtest", "crash");
    let mut m = sink.monitor(&[&s], &["--until-end"]);
    m.wait_for("waiting", |v| v["event"] == "waiting");
    // count: episodes are 20, 21, 22 … steps, step 50 is inside episode 2 (seq 41..63);
    // Como: year 3 is seq 1095..1460
    let (k, crash) = sink.pick((2, 50), (3, 1200));
    assert_eq!(data.seq(k), sink.pick(41, 1095));
    assert!(data.seq(k) < crash && crash < data.seq(k + 1));
    let out = feed(&data.path, &s, &["--crash-after-steps", &crash.to_string()]);
    assert!(!out.status.success(), "the crash hook did not crash");
    let inc = m.wait_for("the cut episode reported", |v| {
        v["event"] == "incomplete_episode"
    });
    assert_eq!(
        (inc["episode"].as_u64(), inc["label"].as_str()),
        (Some(k as u64), Some(sink.pick("1992", "1949")))
    );
    assert_eq!(inc["label"], data.d.labels[k]);
    assert_eq!(inc["steps_received"], crash - data.seq(k));
    assert!(
        inc["reason"].as_str().unwrap().contains("producer is gone"),
        "{inc}"
    );
    let out = sink.feed(&data.path, &s, &["--from-seq", &data.seq(k).to_string()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (status, records, err) = m.finish();
    assert!(status.success(), "{err}");
    assert_eq!(count(&records, "sink_error"), 0);
    sink.assert_result(&records, &s, &data, 0..n);
    let sum = summary(&records, &s);
    assert_eq!(sum["counters"]["gaps"], 0);
    assert_eq!(sum["counters"]["incomplete_episodes"], 1);
    cleanup();
}

/// The feed starts inside an episode: the gap is reported, the cut episode skipped, and the
/// sink sees whole episodes only, from the next one on.
fn a_sequence_gap_is_reported_and_processing_resumes_at_the_next_whole_episode(sink: Sink) {
    let dir = Scratch::new("rwtest", "gap");
    let data = sink.data(&dir.0, sink.pick(4, 13), 5, 2);
    let n = data.d.len();
    let s = common::unique("rwtest", "gap");
    let mut m = sink.monitor(&[&s], &["--until-end"]);
    m.wait_for("waiting", |v| v["event"] == "waiting");
    // count: seq 50 is step 9 of episode 2 (seq 41..63); Como: seq 400 is in year 1 (1947)
    let (k, from) = sink.pick((2, 50u64), (1, 400));
    assert!(data.seq(k) < from && from < data.seq(k + 1));
    let out = sink.feed(&data.path, &s, &["--from-seq", &from.to_string()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let step = format!("is step {} of episode {k}", from - data.seq(k));
    assert!(text(&out.stderr).contains(&step), "{}", text(&out.stderr));
    if sink == Sink::Count {
        assert!(
            text(&out.stderr).contains("is step 9 of episode 2"),
            "{}",
            text(&out.stderr)
        );
    }
    let (status, records, err) = m.finish();
    assert!(status.success(), "{err}");
    let gap = records
        .iter()
        .find(|v| v["event"] == "gap")
        .expect("a gap record");
    assert_eq!(
        (
            gap["expected_seq"].as_u64(),
            gap["got_seq"].as_u64(),
            gap["missing_steps"].as_u64()
        ),
        (Some(0), Some(from), Some(from))
    );
    let inc = records
        .iter()
        .find(|v| v["event"] == "incomplete_episode")
        .expect("the cut episode");
    assert_eq!(inc["episode"], k);
    assert_eq!(inc["label"], sink.pick("1992", "1947"));
    // count: episodes 3 and 4; Como: years 1948..1957, decided exactly as the batch search on them
    sink.assert_result(&records, &s, &data, k + 1..n);
    cleanup();
}

/// One monitor, eight streams fed at once, each with its own result.
fn one_monitor_watches_eight_streams_at_once(sink: Sink) {
    let dir = Scratch::new("rwtest", "multi");
    let sets: Vec<(String, Data)> = (0..8u64)
        .map(|i| {
            let seed = sink.pick(100 + i, 1 + i);
            let data = sink.data(&dir.0, seed, 4, 1 + (i as usize % 3));
            (common::unique("rwtest", "multi"), data)
        })
        .collect();
    // distinct seeds give distinct histories
    let digests: std::collections::BTreeSet<u64> = sets
        .iter()
        .map(|(_, data)| episode_digest(&data.d.episodes[0]))
        .collect();
    assert_eq!(digests.len(), 8);
    let names: Vec<&str> = sets.iter().map(|(s, _)| s.as_str()).collect();
    let mut m = sink.monitor(&names, &["--until-end"]);
    for n in &names {
        m.wait_for("waiting", |v| v["event"] == "waiting" && v["stream"] == *n);
    }
    let mut feeds: Vec<Child> = sets
        .iter()
        .map(|(s, data)| sink.spawn_feed(&data.path, s, &[]))
        .collect();
    for f in &mut feeds {
        assert!(wait_child_for(f, "feed", sink.timeout()).success());
    }
    let (status, records, err) = m.finish();
    assert!(status.success(), "{err}");
    for (s, data) in &sets {
        sink.assert_result(&records, s, data, 0..data.d.len());
    }
    cleanup();
}

// ---------------------------------------------------------------------------------------------
// The product: Lake Como tables fed to the NS-Σ-GIRL sink.

/// Starts `regimewatch simulate como` for a history of `years` years from `seed` and returns
/// the process and the daily table it writes. Short histories get two regimes (the second from
/// the middle), 65 years the paper's five. The policy-gradient training is cut short: these
/// tests need realistic tables, not recovered weights.
fn spawn_simulate(dir: &Path, seed: u64, years: usize) -> (Child, PathBuf) {
    let out = dir.join(format!("como-{seed}-{years}"));
    let mut cmd = Command::new(BIN);
    cmd.args(["simulate", "como", "--seed", &seed.to_string()])
        .args(["--years", &years.to_string()])
        .args(["--max-iterations", "30", "--chains", "2", "--out"])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    if years < 65 {
        let mid = 1946 + years / 2;
        cmd.args(["--regime", "1946:0.2,0.7,0.1"])
            .args(["--regime", &format!("{mid}:0.7,0.1,0.2")]);
    }
    (cmd.spawn().unwrap(), out.join("daily.csv"))
}

fn simulate_como(dir: &Path, seed: u64, years: usize) -> PathBuf {
    let (mut child, table) = spawn_simulate(dir, seed, years);
    let status = wait_child_for(&mut child, "simulate como", LONG);
    let out = child.wait_with_output().unwrap();
    assert!(status.success(), "simulate: {}", text(&out.stderr));
    table
}

/// The 65-year Como history: the committed fixture when the checkout has it, else a simulated
/// 1946–2010 table.
fn como_history(dir: &Path) -> PathBuf {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/como/daily.csv");
    if fixture.exists() {
        fixture
    } else {
        eprintln!(
            "fixtures/como/daily.csv is not in this checkout: simulating a 65-year table instead"
        );
        simulate_como(dir, 1946, 65)
    }
}

/// The table as `feed` publishes it: the paper's pipeline, one episode per year.
fn como_dataset(table: &Path) -> Dataset {
    let t = DailyTable::read_csv(table).unwrap();
    build_dataset(
        &t,
        &table.display().to_string(),
        PipelineSettings::default(),
    )
    .unwrap()
    .dataset
}

/// The batch answer on these episodes: `run_segment` on the Σ-GIRL cost with the monitor's
/// defaults (K = 10, min_len 2, automatic β, Ledoit–Wolf), as the `segment --json` object.
fn batch(episodes: &[Episode], gamma: f64) -> Value {
    let cost =
        SigmaGirlCost::with_episodes(SigmaGirlCostSettings::new(gamma), episodes.to_vec()).unwrap();
    to_json(&run_segment(&cost, &SegmentSettings::default()).unwrap())
}

/// The stream's NS-Σ-GIRL summary has exactly these labels (each episode once, in order) and
/// the batch segmentation of these episodes.
fn assert_ns_result(records: &[Value], stream: &str, d: &Dataset, range: std::ops::Range<usize>) {
    let sink = &summary(records, stream)["sink"];
    assert_eq!(sink["sink"], "ns-girl");
    let labels: Vec<&str> = d.labels[range.clone()].iter().map(|s| s.as_str()).collect();
    assert_eq!(
        sink["labels"],
        serde_json::json!(labels),
        "episodes lost or processed twice on {stream}"
    );
    assert_eq!(
        sink["segmentation"],
        batch(&d.episodes[range], d.gamma),
        "{stream}: the monitor's final segmentation differs from the batch search"
    );
}

fn feed_ns(data: &Path, service: &str, extra: &[&str]) -> Output {
    let mut args = vec!["--ack-timeout", "300"];
    args.extend_from_slice(extra);
    let mut child = spawn_feed(data, service, &args);
    wait_child_for(&mut child, "feed", LONG);
    child.wait_with_output().unwrap()
}

#[test]
fn como_the_monitor_decides_a_65_year_history_exactly_as_the_batch_search() {
    let dir = Scratch::new("rwtest", "como65");
    let table = como_history(&dir.0);
    let d = como_dataset(&table);
    assert_eq!(d.len(), 65);
    let s = common::unique("rwtest", "como65");
    let mut m = Monitor::start_ns(&[&s], &["--until-end"]);
    m.wait_for("waiting", |v| v["event"] == "waiting");
    let out = feed_ns(&table, &s, &[]);
    assert!(out.status.success(), "feed: {}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("acknowledged"),
        "{}",
        text(&out.stdout)
    );
    let (status, records, err) = m.finish();
    assert!(status.success(), "monitor: {err}");
    let open = records
        .iter()
        .find(|v| v["event"] == "stream_open")
        .unwrap();
    assert_eq!(open["sink"], "ns-girl");
    assert_eq!(open["decl"]["gamma"], 0.9999);
    assert_ns_result(&records, &s, &d, 0..65);

    // every status line says where the new year stands
    let episodes: Vec<&Value> = records.iter().filter(|v| v["event"] == "episode").collect();
    assert_eq!(episodes.len(), 65);
    assert_eq!(episodes[0]["status"]["regimes"], Value::Null);
    let mut shown = 0;
    for e in &episodes[1..] {
        let st = &e["status"];
        assert!(st["regimes"].as_u64().unwrap() >= 1, "{e}");
        // the weights, or why the regime's years do not identify them
        if st["not_identified"].is_array() {
            assert_eq!(st["weights"], Value::Null, "{e}");
            continue;
        }
        shown += 1;
        let w: Vec<f64> = serde_json::from_value(st["weights"].clone()).unwrap();
        assert_eq!(w.len(), 3);
        assert!(
            (w.iter().sum::<f64>() - 1.0).abs() < 1e-6,
            "ω on the simplex: {w:?}"
        );
    }
    // as in the replay: 12 of the 64 readings show weights
    assert_eq!(shown, 12, "readings with weights");
    // by default only confirmed alarms are regime_shift events; each carries its evidence
    let shifts: Vec<&Value> = records
        .iter()
        .filter(|v| v["event"] == "regime_shift")
        .collect();
    let sink = &summary(&records, &s)["sink"];
    let alarms = sink["confirmed_alarms"].as_array().unwrap();
    assert_eq!(alarms.len(), shifts.len());
    assert!(
        !shifts.is_empty(),
        "the fixture history confirms at least one change"
    );
    for (a, m) in alarms.iter().zip(&shifts) {
        assert_eq!(m["confirmed"], Value::Bool(true), "{m}");
        for key in [
            "kind",
            "change_point",
            "change_label",
            "evidence",
            "change_points",
        ] {
            assert_eq!(a[key], m[key], "summary alarm {a} vs event {m}");
        }
        assert_eq!(
            m["label"],
            d.labels[m["episode"].as_u64().unwrap() as usize]
        );
    }
    assert!(episodes[1..]
        .iter()
        .all(|e| e["status"]["provisional"] == Value::Bool(true)));
    // the summary's answer: the confirmed regimes with weights and 90% intervals
    let regimes = sink["confirmed_regimes"].as_array().unwrap();
    let standing = sink["confirmed_change_points"].as_array().unwrap();
    assert_eq!(regimes.len(), standing.len() + 1);
    for g in regimes {
        let ci: Vec<[f64; 2]> = serde_json::from_value(g["weights_ci"].clone()).unwrap();
        assert_eq!(ci.len(), 3, "{g}");
        assert!(
            ci.iter()
                .all(|&[lo, hi]| 0.0 <= lo && lo <= hi && hi <= 1.0),
            "{g}"
        );
    }

    // `regimewatch replay` of the same table: the same segmentation and the same confirmed
    // alarms (without the weight intervals, which only replay computes)
    let out = Command::new(BIN)
        .args([
            "replay",
            "--json",
            "--no-figures",
            "--bootstrap",
            "0",
            "--data",
        ])
        .arg(&table)
        .output()
        .unwrap();
    assert!(out.status.success(), "replay: {}", text(&out.stderr));
    let replay: Value = serde_json::from_slice(&out.stdout).unwrap();
    for (key, value) in sink["segmentation"].as_object().unwrap() {
        assert_eq!(
            &replay[key], value,
            "replay's {key} differs from the monitor's"
        );
    }
    assert_eq!(&replay["alarms"], &sink["confirmed_alarms"]);
    cleanup();
}

/// A real reservoir streamed to the monitor (`feed --resops`, one episode per water year):
/// every water year decided, and the same confirmed alarms and segmentation as `replay
/// --resops` of the same file.
#[test]
fn a_resops_reservoir_fed_to_the_monitor_confirms_what_replay_confirms() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/resopsus/ResOpsUS_1092.csv");
    let s = common::unique("rwtest", "resops");
    let mut m = Monitor::start_ns(&[&s], &["--until-end"]);
    m.wait_for("waiting", |v| v["event"] == "waiting");
    let mut feed = Command::new(BIN)
        .args(["feed", "--resops"])
        .arg(&file)
        .args(["--service", &s, "--ack-timeout", "300"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(wait_child_for(&mut feed, "feed --resops", LONG).success());
    let (status, records, err) = m.finish();
    assert!(status.success(), "monitor: {err}");
    let episodes: Vec<&Value> = records.iter().filter(|v| v["event"] == "episode").collect();
    assert_eq!(episodes.len(), 75, "every kept water year is decided");
    assert_eq!(episodes[9]["label"], "1954");
    let sink = &summary(&records, &s)["sink"];
    let out = Command::new(BIN)
        .args(["replay", "--resops"])
        .arg(&file)
        .args(["--json", "--no-figures", "--bootstrap", "0"])
        .output()
        .unwrap();
    assert!(out.status.success(), "replay: {}", text(&out.stderr));
    let replay: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(&replay["alarms"], &sink["confirmed_alarms"]);
    assert_eq!(sink["confirmed_change_points"], serde_json::json!([9]));
    // After the alarm, the confirmed regimes' weights with their intervals, computed in the
    // background (`regime_weights`), about the episode that raised the alarm.
    let weights: Vec<&Value> = records
        .iter()
        .filter(|v| v["event"] == "regime_weights")
        .collect();
    assert_eq!(weights.len(), 1, "one alarm, one weights record");
    let w = weights[0];
    assert_eq!(w["change_labels"], serde_json::json!(["1954"]));
    assert_eq!(w["label"], replay["alarms"][0]["label"]);
    let regimes = w["regimes"].as_array().unwrap();
    assert_eq!(regimes.len(), 2);
    assert_eq!(regimes[1]["start_label"], "1954");
    assert!(
        regimes.iter().any(|r| r["weights"].is_array()),
        "some regime shows its weights: {regimes:?}"
    );
    for r in regimes {
        if r["not_identified"].is_array() {
            // said, not shown
            assert_eq!(r["weights"], Value::Null);
            assert!(r.get("weights_ci").is_none());
            continue;
        }
        let (est, ci) = (
            r["weights"].as_array().unwrap(),
            r["weights_ci"].as_array().unwrap(),
        );
        assert_eq!((est.len(), ci.len()), (3, 3));
        let total: f64 = est.iter().map(|x| x.as_f64().unwrap()).sum();
        assert!(
            (total - 1.0).abs() < 1e-9,
            "weights on the simplex: {est:?}"
        );
        for (x, c) in est.iter().zip(ci) {
            let (x, lo, hi) = (
                x.as_f64().unwrap(),
                c[0].as_f64().unwrap(),
                c[1].as_f64().unwrap(),
            );
            assert!(lo <= x + 1e-12 && x <= hi + 1e-12, "{lo} ≤ {x} ≤ {hi}");
        }
    }
    for (key, value) in sink["segmentation"].as_object().unwrap() {
        assert_eq!(
            &replay[key], value,
            "replay's {key} differs from the monitor's"
        );
    }
    cleanup();
}

#[test]
fn como_feed_names_the_file_and_the_option_that_does_not_apply() {
    let dir = Scratch::new("rwtest", "como-args");
    let table = dir.0.join("daily.csv");
    std::fs::write(
        &table,
        "year,month,day,level,release,inflow,demand\n1946,1,1,0.4,131.2,97.5,oops\n",
    )
    .unwrap();
    let s = common::unique("rwtest", "como-args");
    let out = feed(&table, &s, &["--subscribers", "0"]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains("daily.csv") && err.contains("demand"),
        "a malformed table names the file and the column: {err}"
    );
    let out = feed(&table, &s, &["--subscribers", "0", "--episode-len", "30"]);
    let err = text(&out.stderr);
    assert!(
        !out.status.success()
            && err.contains("--episode-len does not apply to a Lake Como daily table"),
        "{err}"
    );
}
