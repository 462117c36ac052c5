//! `examples/python/feed.py`, the Python producer (iceoryx2 0.10 bindings from PyPI), against
//! the Rust monitor: it writes the same wire format as `regimewatch feed` (the counting sink
//! sees every episode with the same digest), its episodes are decided exactly as `replay`
//! decides the same reservoir, and it refuses a stream declaring other dimensions.
//!
//! When `python3` cannot import `iceoryx2` (0.10) and `numpy`, each test prints `SKIPPED …`
//! with the reason on stderr and passes: `.ci/run` installs them (`pip install
//! iceoryx2==0.10.0 numpy`) or says why it could not; the tests install nothing themselves.

mod common;

use common::{summary, text, Scratch};

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use regimewatch::transport::node::cleanup_dead_nodes;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_regimewatch");
/// Bound on waits that include NS-Σ-GIRL decisions (only keeps a hung test from hanging).
const LONG: Duration = Duration::from_secs(300);

fn unique(what: &str) -> String {
    common::unique("rwtest", &format!("py-{what}"))
}

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn nimrod() -> PathBuf {
    root().join("fixtures/resopsus/ResOpsUS_1092.csv")
}

/// `Err(reason)` when the Python side cannot run here.
fn python() -> Result<(), String> {
    let probe = Command::new("python3")
        .args([
            "-c",
            "import importlib.metadata as m, iceoryx2, numpy; print(m.version('iceoryx2'))",
        ])
        .output()
        .map_err(|e| format!("python3 cannot be run ({e})"))?;
    if !probe.status.success() {
        let err = text(&probe.stderr);
        let last = err.lines().last().unwrap_or("").to_string();
        return Err(format!(
            "python3 cannot import iceoryx2 and numpy ({last}); pip install iceoryx2==0.10.0 numpy"
        ));
    }
    let version = text(&probe.stdout).trim().to_string();
    if !version.starts_with("0.10.") {
        return Err(format!(
            "python3 has iceoryx2 {version}, the crate uses 0.10; pip install iceoryx2==0.10.0"
        ));
    }
    Ok(())
}

macro_rules! require_python {
    ($test:expr) => {
        if let Err(why) = python() {
            regimewatch::testkit::skip_notice(format_args!("SKIPPED {}: {why}", $test));
            return;
        }
    };
}

/// A running `monitor --json --until-end`, its JSON lines read on a thread.
struct Monitor {
    child: Child,
    lines: mpsc::Receiver<Value>,
    seen: Vec<Value>,
}

impl Monitor {
    /// A new monitor, once it says it waits for the stream.
    fn start(service: &str, extra: &[&str]) -> Self {
        let mut m = Self::spawn(service, extra);
        m.wait_for("waiting", |v| v["event"] == "waiting");
        m
    }

    /// A monitor (which may open the stream at once: no `waiting` record).
    fn spawn(service: &str, extra: &[&str]) -> Self {
        let mut child = Command::new(BIN)
            .args(["monitor", "--json", "--until-end", "--service", service])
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

    fn wait_for(&mut self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        let deadline = Instant::now() + LONG;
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
                    panic!("timed out waiting for {what}; records: {:#?}", self.seen);
                }
            }
        }
    }

    /// Waits for the monitor to exit; its records (all of them) and stderr.
    fn finish(mut self) -> (Vec<Value>, String) {
        let status = wait(&mut self.child, "monitor");
        while let Ok(v) = self.lines.recv_timeout(Duration::from_secs(5)) {
            self.seen.push(v);
        }
        let mut err = String::new();
        if let Some(mut e) = self.child.stderr.take() {
            use std::io::Read;
            let _ = e.read_to_string(&mut err);
        }
        assert!(status.success(), "monitor failed: {err}");
        (std::mem::take(&mut self.seen), err)
    }
}

impl Drop for Monitor {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn wait(child: &mut Child, what: &str) -> std::process::ExitStatus {
    let deadline = Instant::now() + LONG;
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        if Instant::now() > deadline {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{what} did not exit within {LONG:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Runs `examples/python/feed.py` to the end; its output.
fn feed_py(data: &Path, service: &str, extra: &[&str]) -> Output {
    let mut child = Command::new("python3")
        .arg(root().join("examples/python/feed.py"))
        .arg("--data")
        .arg(data)
        .args(["--service", service, "--regimewatch", BIN])
        .args(extra)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait(&mut child, "feed.py");
    child.wait_with_output().unwrap()
}

/// The JSON summary feed.py prints last.
fn feed_summary(out: &Output) -> Value {
    let stdout = text(&out.stdout);
    let last = stdout
        .lines()
        .last()
        .unwrap_or_else(|| panic!("feed.py printed nothing; stderr: {}", text(&out.stderr)));
    serde_json::from_str(last).unwrap_or_else(|e| panic!("feed.py summary {last:?}: {e}"))
}

fn export(args: &[&str], out: &Path) {
    let o = Command::new(BIN)
        .arg("export")
        .args(args)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    assert!(o.status.success(), "export: {}", text(&o.stderr));
}

/// The counting sink's list of (index, first_seq, steps, digest, label) of every episode.
fn seen(records: &[Value], stream: &str) -> Vec<Value> {
    summary(records, stream)["sink"]["seen"]
        .as_array()
        .unwrap()
        .clone()
}

/// The same bytes as `regimewatch feed`: per step (from a CSV exported on the fly) and per
/// episode (from an exported folder), every water year arrives with the digest, label and
/// sequence numbers the Rust producer gives it; the end of stream is acknowledged.
#[test]
fn the_python_producer_writes_what_feed_writes() {
    require_python!("the_python_producer_writes_what_feed_writes");
    let scratch = Scratch::new("rwtest", &format!("py-{}", "wire"));
    let reference = {
        let s = unique("rust");
        let m = Monitor::start(&s, &["--sink", "count"]);
        let o = Command::new(BIN)
            .args(["feed", "--resops"])
            .arg(nimrod())
            .args(["--service", &s])
            .output()
            .unwrap();
        assert!(o.status.success(), "feed: {}", text(&o.stderr));
        seen(&m.finish().0, &s)
    };
    assert_eq!(reference.len(), 75);
    let folder = scratch.0.join("nimrod");
    export(&["--resops", nimrod().to_str().unwrap()], &folder);
    for (data, extra) in [
        (nimrod(), &[][..]),
        (folder.clone(), &["--per-episode"][..]),
    ] {
        let s = unique("py");
        let m = Monitor::start(&s, &["--sink", "count"]);
        let out = feed_py(&data, &s, extra);
        assert!(out.status.success(), "feed.py: {}", text(&out.stderr));
        let f = feed_summary(&out);
        assert_eq!(f["end"], "finished");
        assert_eq!(f["acknowledged"], true);
        assert_eq!(f["next_seq"], 27393);
        assert_eq!(f["stats"]["dropped"], 0);
        let samples = if extra.is_empty() { 27394 } else { 76 };
        assert_eq!(f["stats"]["samples"], samples, "{extra:?}");
        let (records, _) = m.finish();
        assert_eq!(
            seen(&records, &s),
            reference,
            "{extra:?}: the same episodes, byte for byte"
        );
        let open = records
            .iter()
            .find(|v| v["event"] == "stream_open")
            .unwrap();
        assert_eq!(
            open["feature_names"],
            serde_json::json!(["supply_shortfall", "flood", "drought"])
        );
    }
    cleanup_dead_nodes().unwrap();
}

/// A real reservoir published from Python: every water year decided with its label, and the
/// same confirmed alarms and final segmentation as `replay --resops` of the same file.
#[test]
fn a_reservoir_published_from_python_confirms_what_replay_confirms() {
    require_python!("a_reservoir_published_from_python_confirms_what_replay_confirms");
    let s = unique("resops");
    let m = Monitor::start(&s, &[]);
    let out = feed_py(&nimrod(), &s, &["--ack-timeout", "300"]);
    assert!(out.status.success(), "feed.py: {}", text(&out.stderr));
    assert_eq!(feed_summary(&out)["acknowledged"], true);
    let (records, _) = m.finish();
    let episodes: Vec<&Value> = records.iter().filter(|v| v["event"] == "episode").collect();
    assert_eq!(episodes.len(), 75, "every kept water year is decided");
    let labels: Vec<String> = episodes
        .iter()
        .map(|v| v["label"].as_str().unwrap().to_string())
        .collect();
    let years: Vec<String> = (1945..=2019).map(|y| y.to_string()).collect();
    assert_eq!(labels, years);
    let sink = &summary(&records, &s)["sink"];
    let replay = Command::new(BIN)
        .args(["replay", "--resops"])
        .arg(nimrod())
        .args(["--json", "--no-figures", "--bootstrap", "0"])
        .output()
        .unwrap();
    assert!(replay.status.success(), "replay: {}", text(&replay.stderr));
    let replay: Value = serde_json::from_slice(&replay.stdout).unwrap();
    assert_eq!(&replay["alarms"], &sink["confirmed_alarms"]);
    assert_eq!(sink["confirmed_change_points"], serde_json::json!([9]));
    for (key, value) in sink["segmentation"].as_object().unwrap() {
        assert_eq!(
            &replay[key], value,
            "replay's {key} differs from the monitor's"
        );
    }
    cleanup_dead_nodes().unwrap();
}

/// A stream that exists with other dimensions is refused, naming both declarations; a folder
/// that is not an export names the missing files.
#[test]
fn the_python_producer_refuses_other_dimensions_and_bad_folders() {
    require_python!("the_python_producer_refuses_other_dimensions_and_bad_folders");
    let scratch = Scratch::new("rwtest", &format!("py-{}", "bad"));
    let folder = scratch.0.join("nimrod");
    export(&["--resops", nimrod().to_str().unwrap()], &folder);
    // the same data declared with ds = 4: what a stream of other dimensions looks like
    let meta_path = folder.join("stream.json");
    let mut meta: Value = serde_json::from_slice(&std::fs::read(&meta_path).unwrap()).unwrap();
    let s = unique("dims");
    // a Rust producer holds the stream open (waiting for a monitor that never comes)
    let mut holder = Command::new(BIN)
        .args(["feed", "--resops"])
        .arg(nimrod())
        .args(["--service", &s, "--wait-timeout", "60"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    meta["attributes"]["regimewatch.state_dim"] = "4".into();
    std::fs::write(&meta_path, meta.to_string()).unwrap();
    let out = feed_py(&folder, &s, &["--subscribers", "0"]);
    let _ = holder.kill();
    let _ = holder.wait();
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(
        err.contains(&format!("dimension mismatch on stream '{s}'"))
            && err.contains("declares ds=5")
            && err.contains("has ds=4"),
        "{err}"
    );
    let empty = scratch.0.join("empty");
    std::fs::create_dir_all(&empty).unwrap();
    let out = feed_py(&empty, &unique("empty"), &["--subscribers", "0"]);
    assert_eq!(out.status.code(), Some(1));
    let err = text(&out.stderr);
    assert!(
        err.contains("missing states.npy") && err.contains("regimewatch export"),
        "{err}"
    );
    cleanup_dead_nodes().unwrap();
}

/// Unattended: the monitor is SIGKILLed mid-record and restarted from its state dir; feed.py
/// (default `--on-loss wait`) learns from `NAME/position` where the new monitor stands and
/// resumes there by itself: every water year once, in order, and no step received twice (the
/// steps between that position and the loss are sent again, so none is even reported as a
/// duplicate). The Python twin of `monitor_e2e`'s
/// `an_unattended_feed_resumes_by_itself_where_the_restarted_monitor_stands`.
#[test]
fn an_unattended_python_producer_resumes_where_the_restarted_monitor_stands() {
    require_python!("an_unattended_python_producer_resumes_where_the_restarted_monitor_stands");
    let dir = Scratch::new("rwtest", &format!("py-{}", "py-unattended"));
    let state = dir.0.join("state");
    let state_s = state.to_str().unwrap();
    let s = unique("unattended");
    let mut m1 = Monitor::start(&s, &["--sink", "count", "--state-dir", state_s]);
    let mut child = Command::new("python3")
        .arg(root().join("examples/python/feed.py"))
        .arg("--data")
        .arg(nimrod())
        .args(["--service", &s, "--regimewatch", BIN, "--rate", "15000"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let killed_after = 19;
    m1.wait_for("20 water years decided", |v| {
        v["event"] == "episode" && v["episode"] == killed_after
    });
    drop(m1); // SIGKILL
              // the operator restarts the monitor; nobody touches the feed
    let mut m2 = Monitor::spawn(&s, &["--sink", "count", "--state-dir", state_s]);
    let open = m2.wait_for("resumed stream", |v| v["event"] == "stream_open");
    let resume = open["resume_seq"].as_u64().unwrap();
    let processed = open["episodes_processed"].as_u64().unwrap();
    assert!(processed > killed_after, "killed mid-record: {open}");
    wait(&mut child, "feed.py");
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "feed.py: {}", text(&out.stderr));
    let sum = feed_summary(&out);
    assert_eq!(sum["end"], "finished", "{sum}");
    assert_eq!(sum["next_seq"], 27393, "{sum}");
    assert_eq!(sum["resumes"], 1, "{sum}");
    assert_eq!(sum["acknowledged"], true, "{sum}");
    let resumed_there = format!("stands at seq {resume}: resumed there");
    assert!(
        sum["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n.as_str().unwrap().contains(&resumed_there)),
        "feed.py resumed elsewhere than the monitor's resume_seq {resume}: {sum}"
    );
    let (records, _) = m2.finish();
    let c = &summary(&records, &s)["counters"];
    assert_eq!(c["duplicate_steps"], 0, "{c}");
    assert_eq!(c["gaps"], 0, "{c}");
    assert_eq!(c["incomplete_episodes"], 0, "{c}");
    let duplicates = records.iter().filter(|v| v["event"] == "duplicates");
    assert_eq!(duplicates.count(), 0, "{records:#?}");
    let seen = seen(&records, &s);
    let labels: Vec<String> = seen
        .iter()
        .map(|v| v["label"].as_str().unwrap().to_string())
        .collect();
    let years: Vec<String> = (1945..=2019).map(|y| y.to_string()).collect();
    assert_eq!(labels, years, "every kept water year once, in order");
    // the monitor resumed at the first step of the first water year it had not processed
    let first_unprocessed = seen
        .get(processed as usize)
        .map_or(27393, |v| v["first_seq"].as_u64().unwrap());
    assert_eq!(resume, first_unprocessed, "{open}");
    assert!(
        resume
            >= seen[killed_after as usize + 1]["first_seq"]
                .as_u64()
                .unwrap(),
        "resumed at {resume}"
    );
    cleanup_dead_nodes().unwrap();
}

/// Unattended and slow (a water year per 0.1 s, per episode): the monitor is SIGKILLed and
/// restarted between two samples, so the subscriber count feed.py watches is the same before
/// and after (the samples in between went to the dead monitor's queue). feed.py must notice the
/// new run by its position and resume where it stands: every water year once, in order. The
/// Python twin of `monitor_e2e`'s `a_slow_unattended_feed_resumes_…`.
#[test]
fn a_slow_python_producer_notices_a_monitor_restarted_between_two_samples() {
    require_python!("a_slow_python_producer_notices_a_monitor_restarted_between_two_samples");
    let dir = Scratch::new("rwtest", &format!("py-{}", "py-slow"));
    let state = dir.0.join("state");
    let state_s = state.to_str().unwrap();
    let s = unique("slow");
    let mut m1 = Monitor::start(&s, &["--sink", "count", "--state-dir", state_s]);
    let mut child = Command::new("python3")
        .arg(root().join("examples/python/feed.py"))
        .arg("--data")
        .arg(nimrod())
        .args(["--service", &s, "--regimewatch", BIN])
        .args(["--per-episode", "--rate", "10", "--reconnect-timeout", "20"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    m1.wait_for("10 water years decided", |v| {
        v["event"] == "episode" && v["episode"] == 9
    });
    drop(m1); // SIGKILL
    let mut m2 = Monitor::spawn(&s, &["--sink", "count", "--state-dir", state_s]);
    let open = m2.wait_for("resumed stream", |v| v["event"] == "stream_open");
    let resume = open["resume_seq"].as_u64().unwrap();
    wait(&mut child, "feed.py");
    let out = child.wait_with_output().unwrap();
    assert!(out.status.success(), "feed.py: {}", text(&out.stderr));
    let sum = feed_summary(&out);
    assert_eq!(sum["end"], "finished", "{sum}");
    assert_eq!(sum["resumes"], 1, "{sum}");
    assert_eq!(sum["acknowledged"], true, "{sum}");
    let (records, _) = m2.finish();
    let c = &summary(&records, &s)["counters"];
    assert_eq!(c["gaps"], 0, "{c}");
    assert_eq!(c["incomplete_episodes"], 0, "{c}");
    let seen = seen(&records, &s);
    let labels: Vec<String> = seen
        .iter()
        .map(|v| v["label"].as_str().unwrap().to_string())
        .collect();
    let years: Vec<String> = (1945..=2019).map(|y| y.to_string()).collect();
    assert_eq!(
        labels, years,
        "every kept water year once, in order (resumed at {resume})"
    );
    cleanup_dead_nodes().unwrap();
}
