//! `feed` and `monitor` as processes (the built binary) over iceoryx2: every episode arrives
//! intact, crashes and restarts lose nothing and process nothing twice, faults are reported.
//!
//! Every test uses its own service names (pid + counter), bounds every wait, kills what it
//! started, and removes dead processes' shared memory at the end.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use regimewatch::data::npy::{write_f64, write_i64};
use regimewatch::data::{load, Actions, Dataset, Episode, LoadOptions};
use regimewatch::transport::node::cleanup_dead_nodes;
use regimewatch::transport::sink::episode_digest;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_regimewatch");
const TIMEOUT: Duration = Duration::from_secs(30);
static COUNTER: AtomicUsize = AtomicUsize::new(0);

fn unique(what: &str) -> String {
    format!(
        "rwtest/{what}/{}-{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// A scratch directory removed on drop.
struct Scratch(PathBuf);

impl Scratch {
    fn new(what: &str) -> Self {
        let p = std::env::temp_dir().join(unique(what).replace('/', "_"));
        std::fs::create_dir_all(&p).unwrap();
        Scratch(p)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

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
        }
    }

    /// Waits (bounded) for a record satisfying `pred`; returns it.
    fn wait_for(&mut self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        if let Some(v) = self.seen.iter().find(|v| pred(v)) {
            return v.clone();
        }
        let deadline = Instant::now() + TIMEOUT;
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
        let status = wait_child(&mut self.child, "monitor");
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
    let deadline = Instant::now() + TIMEOUT;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not exit within {TIMEOUT:?}");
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

fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

fn summary<'a>(records: &'a [Value], stream: &str) -> &'a Value {
    records
        .iter()
        .find(|v| v["event"] == "summary" && v["stream"] == stream)
        .unwrap_or_else(|| panic!("no summary of {stream} in {records:#?}"))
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

#[test]
fn every_episode_arrives_intact_per_step_and_per_episode() {
    let dir = Scratch::new("intact");
    let d = dataset(1, 6, 3);
    let (data, d) = write_dataset(&dir.0, "d", &d);
    for per_episode in [false, true] {
        let s = unique("intact");
        let mut m = Monitor::start_count(&[&s], &["--until-end"]);
        m.wait_for("the monitor waiting", |v| v["event"] == "waiting");
        let args: &[&str] = if per_episode { &["--per-episode"] } else { &[] };
        let out = feed(&data, &s, args);
        assert!(out.status.success(), "feed failed: {}", text(&out.stderr));
        assert!(
            text(&out.stdout).contains("finished"),
            "{}",
            text(&out.stdout)
        );
        let (status, records, err) = m.finish();
        assert!(status.success(), "monitor failed: {err}");
        let sum = summary(&records, &s);
        assert_eq!(seen(sum), expected(&d, 0..6), "per_episode = {per_episode}");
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

#[test]
fn a_sigkilled_monitor_resumes_from_its_snapshot_without_losing_or_repeating_an_episode() {
    let dir = Scratch::new("restart");
    let state = dir.0.join("state");
    let state_s = state.to_str().unwrap();
    let d = dataset(2, 10, 2);
    let (data, d) = write_dataset(&dir.0, "d", &d);
    let s = unique("restart");

    let mut m1 = Monitor::start_count(&[&s], &["--state-dir", state_s]);
    m1.wait_for("waiting", |v| v["event"] == "waiting");
    let mut f1 = spawn_feed(&data, &s, &["--rate", "300"]);
    m1.wait_for("3 episodes", |v| {
        v["event"] == "episode" && v["episode"] == 2
    });
    m1.kill9();

    let mut m2 = Monitor::start_count(&[&s], &["--state-dir", state_s, "--until-end"]);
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
    let mut f2 = spawn_feed(&data, &s, &["--from-seq", "0"]);
    let open = m2.wait_for("resumed stream", |v| v["event"] == "stream_open");
    let resume = open["resume_seq"].as_u64().unwrap();
    assert!(resume >= 3 * 20, "resumed at {resume}");
    let f2_status = wait_child(&mut f2, "second feed");
    let f2_out = f2.wait_with_output().unwrap();
    assert!(f2_status.success(), "second feed: {}", text(&f2_out.stderr));
    assert!(
        text(&f2_out.stdout).contains("acknowledged"),
        "{}",
        text(&f2_out.stdout)
    );
    let (status, records, err) = m2.finish();
    assert!(status.success(), "monitor 2: {err}");
    let sum = summary(&records, &s);
    assert_eq!(seen(sum), expected(&d, 0..10));
    assert!(sum["counters"]["duplicate_steps"].as_u64().unwrap() >= resume);
    assert_eq!(sum["counters"]["gaps"], 0);
    cleanup();
}

#[test]
fn a_producer_dying_mid_episode_is_reported_and_the_episode_resent_whole() {
    let dir = Scratch::new("crash");
    let d = dataset(3, 5, 2);
    let (data, d) = write_dataset(&dir.0, "d", &d);
    let s = unique("crash");
    let mut m = Monitor::start_count(&[&s], &["--until-end"]);
    m.wait_for("waiting", |v| v["event"] == "waiting");
    // episodes are 20, 21, 22 … steps: step 50 is inside episode 2 (seq 41..63)
    let out = feed(&data, &s, &["--crash-after-steps", "50"]);
    assert!(!out.status.success(), "the crash hook did not crash");
    let inc = m.wait_for("the cut episode reported", |v| {
        v["event"] == "incomplete_episode"
    });
    assert_eq!(inc["episode"], 2);
    assert_eq!(inc["steps_received"], 50 - 41);
    assert!(
        inc["reason"].as_str().unwrap().contains("producer is gone"),
        "{inc}"
    );
    let out = feed(&data, &s, &["--from-seq", "41"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let (status, records, err) = m.finish();
    assert!(status.success(), "{err}");
    let sum = summary(&records, &s);
    assert_eq!(seen(sum), expected(&d, 0..5));
    assert_eq!(sum["counters"]["gaps"], 0);
    assert_eq!(sum["counters"]["incomplete_episodes"], 1);
    cleanup();
}

#[test]
fn a_sequence_gap_is_reported_and_processing_resumes_at_the_next_whole_episode() {
    let dir = Scratch::new("gap");
    let d = dataset(4, 5, 2);
    let (data, d) = write_dataset(&dir.0, "d", &d);
    let s = unique("gap");
    let mut m = Monitor::start_count(&[&s], &["--until-end"]);
    m.wait_for("waiting", |v| v["event"] == "waiting");
    let out = feed(&data, &s, &["--from-seq", "50"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("is step 9 of episode 2"),
        "{}",
        text(&out.stderr)
    );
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
        (Some(0), Some(50), Some(50))
    );
    let inc = records
        .iter()
        .find(|v| v["event"] == "incomplete_episode")
        .expect("the cut episode");
    assert_eq!(inc["episode"], 2);
    assert_eq!(seen(summary(&records, &s)), expected(&d, 3..5));
    cleanup();
}

#[test]
fn mismatched_dimensions_are_refused_with_a_clear_error_on_both_sides() {
    let dir = Scratch::new("dims");
    let state = dir.0.join("state");
    let state_s = state.to_str().unwrap();
    let a = dataset(5, 3, 2);
    let b = dataset(5, 3, 3);
    let (data_a, a) = write_dataset(&dir.0, "a", &a);
    let (data_b, _) = write_dataset(&dir.0, "b", &b);
    let s = unique("dims");

    // producer side: the stream exists (held by the monitor) with ds = 2; a ds = 3 feed is refused
    let mut m = Monitor::start_count(&[&s], &["--state-dir", state_s]);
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
    assert_eq!(seen(summary(&records, &s)), expected(&a, 0..3));

    // monitor side: the snapshot says ds = 2, the service now declares ds = 3
    let snap: Vec<_> = std::fs::read_dir(&state)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(snap.len(), 1);
    let before = std::fs::read(&snap[0]).unwrap();
    let mut f = spawn_feed(&data_b, &s, &["--wait-timeout", "3"]);
    let m2 = Monitor::start_count(&[&s], &["--state-dir", state_s, "--until-end"]);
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

#[test]
fn one_monitor_watches_eight_streams_at_once() {
    let dir = Scratch::new("multi");
    let sets: Vec<(String, PathBuf, Dataset)> = (0..8)
        .map(|i| {
            let (p, d) = write_dataset(
                &dir.0,
                &format!("d{i}"),
                &dataset(100 + i, 4, 1 + (i as usize % 3)),
            );
            (unique("multi"), p, d)
        })
        .collect();
    let names: Vec<&str> = sets.iter().map(|(s, _, _)| s.as_str()).collect();
    let mut m = Monitor::start_count(&names, &["--until-end"]);
    for n in &names {
        m.wait_for("waiting", |v| v["event"] == "waiting" && v["stream"] == *n);
    }
    let mut feeds: Vec<Child> = sets.iter().map(|(s, p, _)| spawn_feed(p, s, &[])).collect();
    for f in &mut feeds {
        assert!(wait_child(f, "feed").success());
    }
    let (status, records, err) = m.finish();
    assert!(status.success(), "{err}");
    for (s, _, d) in &sets {
        assert_eq!(seen(summary(&records, s)), expected(d, 0..4), "stream {s}");
    }
    cleanup();
}
