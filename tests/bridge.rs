//! A stream across two "hosts": each side runs in its own mount namespace with a private
//! `/dev/shm` and a private `/tmp/iceoryx2`, so the two share no iceoryx2 state and meet only
//! over TCP on loopback:
//!
//! ```text
//! host A: feed ─iceoryx2─▶ bridge out ══zenoh tcp/127.0.0.1:PORT══▶ bridge in ─iceoryx2─▶ monitor :host B
//! ```
//!
//! The monitor's final segmentation must equal the batch search on the same table, with every
//! year processed once, even though each bridge, and then the monitor, is SIGKILLed and
//! restarted mid-stream (the monitor from its state dir; the feed is never touched).
//!
//! Mount namespaces need root (CAP_SYS_ADMIN): elsewhere the test prints `SKIPPED` and
//! asserts nothing.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

use regimewatch::como::{build_dataset, DailyTable, PipelineSettings};
use regimewatch::cost::sigma_girl::{SigmaGirlCost, SigmaGirlCostSettings};
use regimewatch::report::segment::to_json;
use regimewatch::search::{run_segment, SegmentSettings};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_regimewatch");
const LONG: Duration = Duration::from_secs(300);

/// A "host": a process holding a private mount namespace, which others enter with nsenter.
struct Host {
    holder: Child,
    name: &'static str,
}

impl Host {
    /// `None` (with the reason) where mount namespaces cannot be made.
    fn new(name: &'static str) -> Result<Host, String> {
        let script = "mkdir -p /tmp/iceoryx2 && mount -t tmpfs rw-shm /dev/shm && \
                      mount -t tmpfs rw-iox2 /tmp/iceoryx2 && echo ready && exec sleep 100000";
        let mut holder = Command::new("unshare")
            .args(["--mount", "--propagation", "private", "sh", "-c", script])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| format!("cannot run unshare: {e}"))?;
        let mut line = String::new();
        let _ = BufReader::new(holder.stdout.take().unwrap()).read_line(&mut line);
        if line.trim() != "ready" {
            let _ = holder.kill();
            let _ = holder.wait();
            let mut err = String::new();
            if let Some(mut e) = holder.stderr.take() {
                let _ = e.read_to_string(&mut err);
            }
            return Err(format!(
                "cannot make a mount namespace with a private /dev/shm ({})",
                err.trim()
            ));
        }
        Ok(Host { holder, name })
    }

    /// `regimewatch ARGS` inside this host.
    fn spawn(&self, args: &[&str]) -> Child {
        Command::new("nsenter")
            .args(["-t", &self.holder.id().to_string(), "-m", "--", BIN])
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {args:?} on host {}: {e}", self.name))
    }
}

impl Drop for Host {
    fn drop(&mut self) {
        let _ = self.holder.kill();
        let _ = self.holder.wait();
    }
}

/// Kills a child (SIGKILL: no clean-up of its own) and returns its stderr.
fn kill9(mut child: Child) -> String {
    let _ = child.kill();
    let _ = child.wait();
    let mut err = String::new();
    if let Some(mut e) = child.stderr.take() {
        let _ = e.read_to_string(&mut err);
    }
    err
}

fn wait_output(mut child: Child, what: &str, timeout: Duration) -> (bool, String, String) {
    let deadline = Instant::now() + timeout;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let out = child.wait_with_output().unwrap();
            return (
                status.success(),
                String::from_utf8_lossy(&out.stdout).into_owned(),
                String::from_utf8_lossy(&out.stderr).into_owned(),
            );
        }
        if Instant::now() > deadline {
            let err = kill9(child);
            panic!("{what} did not exit within {timeout:?}; its stderr: {err}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The monitor's JSON lines, read on a thread.
struct Lines {
    rx: mpsc::Receiver<Value>,
    seen: Vec<Value>,
}

impl Lines {
    fn of(child: &mut Child) -> Lines {
        let out = child.stdout.take().unwrap();
        let (tx, rx) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(out).lines().map_while(Result::ok) {
                let Ok(v) = serde_json::from_str::<Value>(&line) else {
                    break;
                };
                if tx.send(v).is_err() {
                    break;
                }
            }
        });
        Lines {
            rx,
            seen: Vec::new(),
        }
    }

    fn wait_for(&mut self, what: &str, pred: impl Fn(&Value) -> bool) -> Value {
        if let Some(v) = self.seen.iter().find(|v| pred(v)) {
            return v.clone();
        }
        let deadline = Instant::now() + LONG;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.rx.recv_timeout(left) {
                Ok(v) => {
                    self.seen.push(v.clone());
                    if pred(&v) {
                        return v;
                    }
                }
                Err(_) => panic!(
                    "no {what} within {LONG:?}; records so far: {:#?}",
                    self.seen
                ),
            }
        }
    }

    fn rest(mut self) -> Vec<Value> {
        while let Ok(v) = self.rx.recv_timeout(Duration::from_secs(10)) {
            self.seen.push(v);
        }
        self.seen
    }
}

/// A free TCP port on loopback (free when asked; zenoh binds it right after).
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// A simulated 12-year Lake Como table with a change of intention half way.
fn como_table(dir: &Path) -> PathBuf {
    let out = dir.join("como");
    let status = Command::new(BIN)
        .args(["simulate", "como", "--seed", "21", "--years", "12"])
        .args(["--max-iterations", "30", "--chains", "2"])
        .args([
            "--regime",
            "1946:0.2,0.7,0.1",
            "--regime",
            "1952:0.7,0.1,0.2",
        ])
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success());
    out.join("daily.csv")
}

/// The batch answer on the table as `feed` publishes it: the search `segment` runs on the
/// Σ-GIRL cost with the monitor's defaults, as the `segment --json` object.
fn batch(table: &Path) -> (Vec<String>, Value) {
    let t = DailyTable::read_csv(table).unwrap();
    let d = build_dataset(&t, "como", PipelineSettings::default())
        .unwrap()
        .dataset;
    let cost =
        SigmaGirlCost::with_episodes(SigmaGirlCostSettings::new(d.gamma), d.episodes.clone())
            .unwrap();
    let seg = to_json(&run_segment(&cost, &SegmentSettings::default()).unwrap());
    (d.labels.clone(), seg)
}

#[test]
fn a_stream_crosses_two_hosts_and_survives_killing_either_bridge_and_the_monitor() {
    let (a, b) = match (Host::new("A"), Host::new("B")) {
        (Ok(a), Ok(b)) => (a, b),
        (Err(e), _) | (_, Err(e)) => {
            regimewatch::testkit::skip_notice(format_args!(
                "SKIPPED: the two-host bridge test needs mount namespaces: {e}"
            ));
            return;
        }
    };
    let dir = std::env::temp_dir().join(format!("rwtest-bridge-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let table = como_table(&dir);
    let table_s = table.to_str().unwrap();
    let (labels, expected) = batch(&table);
    let state = dir.join("state");
    let state_s = state.to_str().unwrap();
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let s = "como-remote";
    let bridge_in = || {
        b.spawn(&[
            "bridge",
            "in",
            "--service",
            s,
            "--listen",
            &endpoint,
            "--until-end",
            "--json",
        ])
    };
    let bridge_out = || {
        a.spawn(&[
            "bridge",
            "out",
            "--service",
            s,
            "--connect",
            &endpoint,
            "--until-end",
            "--json",
        ])
    };
    let start_monitor = || {
        b.spawn(&[
            "monitor",
            "--json",
            "--service",
            s,
            "--state-dir",
            state_s,
            "--until-end",
        ])
    };

    // host B: the monitor and bridge in
    let mut monitor = start_monitor();
    let mut records = Lines::of(&mut monitor);
    records.wait_for("the monitor waiting", |v| v["event"] == "waiting");
    // host A: bridge out, started before bridge in listens (it must keep trying), and an
    // unattended feed, one step (one day) per sample
    let mut bout = bridge_out();
    std::thread::sleep(Duration::from_secs(1));
    let mut bin = bridge_in();
    let feed = a.spawn(&[
        "feed",
        "--data",
        table_s,
        "--service",
        s,
        "--rate",
        "1500",
        "--ack-timeout",
        "300",
    ]);

    // kill bridge out while episode 3 is under way, bridge in during episode 7
    records.wait_for("episode 2 decided", |v| {
        v["event"] == "episode" && v["episode"] == 2
    });
    let err = kill9(bout);
    eprintln!("bridge out (killed) said:\n{err}");
    bout = bridge_out();
    records.wait_for("episode 6 decided", |v| {
        v["event"] == "episode" && v["episode"] == 6
    });
    let err = kill9(bin);
    eprintln!("bridge in (killed) said:\n{err}");
    bin = bridge_in();
    // and the monitor during episode 10: restarted from its state dir, nobody touches host A
    records.wait_for("episode 9 decided", |v| {
        v["event"] == "episode" && v["episode"] == 9
    });
    let err = kill9(monitor);
    eprintln!("the monitor (killed) said:\n{err}");
    let mut monitor = start_monitor();
    let mut records = Lines::of(&mut monitor);
    let open = records.wait_for("the stream reopened", |v| v["event"] == "stream_open");
    assert!(open["episodes_processed"].as_u64().unwrap() >= 10, "{open}");

    let (ok, out, err) = wait_output(feed, "the feed", LONG);
    assert!(ok, "feed: {out} / {err}");
    assert!(out.contains("acknowledged"), "feed: {out} / {err}");
    assert!(out.contains("resumed 1 time"), "feed: {out} / {err}");
    let (ok, out_b, err_b) = wait_output(bout, "bridge out", LONG);
    assert!(ok, "bridge out: {err_b}");
    let (ok, in_b, err_i) = wait_output(bin, "bridge in", LONG);
    assert!(ok, "bridge in: {err_i}");
    let (ok, _, err_m) = wait_output(monitor, "the monitor", LONG);
    assert!(ok, "monitor: {err_m}");
    let records = records.rest();
    eprintln!("bridge out: {out_b}{err_b}\nbridge in: {in_b}{err_i}");

    let sum = records
        .iter()
        .find(|v| v["event"] == "summary")
        .unwrap_or_else(|| panic!("no summary in {records:#?}"));
    let sink = &sum["sink"];
    assert_eq!(
        sink["labels"],
        serde_json::json!(labels),
        "years lost or processed twice"
    );
    assert_eq!(
        sink["segmentation"], expected,
        "the monitor's segmentation differs from the batch search"
    );
    let c = &sum["counters"];
    assert_eq!(c["duplicate_steps"], 0, "{c}");
    assert_eq!(c["gaps"], 0, "{c}");
    assert_eq!(c["missing_steps"], 0, "{c}");
    // a year cut when bridge in died may be dropped by the monitor and then arrive whole
    assert!(c["incomplete_episodes"].as_u64().unwrap() <= 1, "{c}");
    let out_stats: Value = serde_json::from_str(out_b.trim()).unwrap();
    assert_eq!(out_stats["unrecoverable_steps"], 0, "{out_stats}");
    assert_eq!(out_stats["end_acknowledged"], true, "{out_stats}");
    let in_stats: Value = serde_json::from_str(in_b.trim()).unwrap();
    assert_eq!(in_stats["lost_steps"], 0, "{in_stats}");
    let _ = std::fs::remove_dir_all(&dir);
}
