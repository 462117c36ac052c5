//! The dashboard in a real browser: headless Chromium driven over the DevTools protocol.
//!
//! - A replay server: the stream page names the stream, shows the last year, the three feature
//!   names and the alarm log with the confirmed change; the overview shows its card.
//! - A monitor server: the page, opened before any data, updates without a reload as the
//!   episodes of a real reservoir arrive through `feed` → iceoryx2 → `monitor`.
//!
//! Chromium is `$REGIMEWATCH_CHROMIUM`, or `chromium` / `chromium-browser` / `google-chrome` on
//! the PATH (`.ci/run` installs Debian's `chromium`). Without one the tests say so on stderr
//! and pass without running: they cannot run here, and claim nothing.

mod common;

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStderr, Command, Stdio};
use std::time::{Duration, Instant};

use serde_json::{json, Value};
use tungstenite::stream::MaybeTlsStream;
use tungstenite::{Message, WebSocket};

const BIN: &str = env!("CARGO_BIN_EXE_regimewatch");
/// Bound on waits that include NS-Σ-GIRL decisions on a loaded 2-core machine.
const LONG: Duration = Duration::from_secs(300);

fn chromium() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os("REGIMEWATCH_CHROMIUM") {
        return Some(PathBuf::from(p));
    }
    let path = std::env::var_os("PATH")?;
    for dir in std::env::split_paths(&path) {
        for name in ["chromium", "chromium-browser", "google-chrome"] {
            let p = dir.join(name);
            if p.is_file() {
                return Some(p);
            }
        }
    }
    None
}

macro_rules! need_chromium {
    () => {
        match chromium() {
            Some(p) => p,
            None => {
                regimewatch::testkit::skip_notice(format_args!(
                    "SKIPPED {}: no Chromium (install Debian's `chromium`, as .ci/run does, or set \
                     REGIMEWATCH_CHROMIUM)",
                    module_path!()
                ));
                return;
            }
        }
    };
}

/// A child process killed on drop.
struct Proc(Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Reads `stderr` until a line starts with `dashboard: http://`; returns the address. The rest
/// of stderr is drained on a thread (so the child never blocks on a full pipe) and the line
/// containing `until` (if any) is awaited first.
fn dashboard_addr(stderr: ChildStderr, until: Option<&str>) -> SocketAddr {
    let mut r = BufReader::new(stderr);
    let mut addr = None;
    let mut waiting = until.is_some();
    let t = Instant::now();
    while addr.is_none() || waiting {
        assert!(t.elapsed() < LONG, "no dashboard address on stderr");
        let mut line = String::new();
        assert!(
            r.read_line(&mut line).unwrap() > 0,
            "the process exited early"
        );
        if let Some(rest) = line.strip_prefix("dashboard: http://") {
            addr = rest.split('/').next().and_then(|a| a.parse().ok());
        }
        if until.is_some_and(|u| line.contains(u)) {
            waiting = false;
        }
    }
    std::thread::spawn(move || {
        let mut sink = String::new();
        let _ = r.read_to_string(&mut sink);
    });
    addr.unwrap()
}

/// GET over HTTP/1.1, reading exactly `Content-Length` bytes (Chromium's DevTools server keeps
/// the connection open).
fn http_get(addr: SocketAddr, path: &str) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    write!(
        s,
        "GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut r = BufReader::new(s);
    let mut length = 0;
    loop {
        let mut line = String::new();
        assert!(r.read_line(&mut line).unwrap() > 0, "GET {path}: no reply");
        if line == "\r\n" {
            break;
        }
        if let Some((k, v)) = line.split_once(':') {
            if k.eq_ignore_ascii_case("content-length") {
                length = v.trim().parse().unwrap();
            }
        }
    }
    let mut body = vec![0; length];
    r.read_exact(&mut body).unwrap();
    String::from_utf8(body).unwrap()
}

/// Headless Chromium with one page, spoken to over the DevTools protocol.
struct Browser {
    _proc: Proc,
    ws: WebSocket<MaybeTlsStream<TcpStream>>,
    next_id: u64,
    /// Console messages and exceptions of the page, for the failure messages.
    console: Vec<String>,
    dir: PathBuf,
}

impl Browser {
    fn start(exe: &Path) -> Browser {
        let dir = std::env::temp_dir().join(common::unique("rwtest", "chromium").replace('/', "_"));
        std::fs::create_dir_all(&dir).unwrap();
        let mut child = Command::new(exe)
            .args([
                "--headless",
                "--no-sandbox",
                "--disable-gpu",
                "--disable-quic",
                "--no-first-run",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "--remote-debugging-port=0",
                "--window-size=1280,1600",
            ])
            .arg(format!("--user-data-dir={}", dir.display()))
            .arg("about:blank")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let mut err = BufReader::new(child.stderr.take().unwrap());
        let proc = Proc(child);
        let mut port = None;
        let t = Instant::now();
        while port.is_none() {
            assert!(
                t.elapsed() < Duration::from_secs(60),
                "Chromium gave no DevTools address"
            );
            let mut line = String::new();
            assert!(
                err.read_line(&mut line).unwrap() > 0,
                "Chromium exited: {line}"
            );
            if let Some(rest) = line.trim().strip_prefix("DevTools listening on ws://") {
                port = rest
                    .split('/')
                    .next()
                    .and_then(|a| a.parse::<SocketAddr>().ok());
            }
        }
        std::thread::spawn(move || {
            let mut sink = String::new();
            let _ = err.read_to_string(&mut sink);
        });
        let devtools = port.unwrap();
        let targets: Value = serde_json::from_str(&http_get(devtools, "/json/list")).unwrap();
        let page = targets
            .as_array()
            .unwrap()
            .iter()
            .find(|t| t["type"] == "page")
            .expect("a page target");
        let url = page["webSocketDebuggerUrl"].as_str().unwrap();
        let (ws, _) = tungstenite::connect(url).unwrap();
        let mut b = Browser {
            _proc: proc,
            ws,
            next_id: 1,
            console: Vec::new(),
            dir,
        };
        b.call("Runtime.enable", json!({}));
        b.call("Page.enable", json!({}));
        b
    }

    fn call(&mut self, method: &str, params: Value) -> Value {
        let id = self.next_id;
        self.next_id += 1;
        let msg = json!({ "id": id, "method": method, "params": params }).to_string();
        self.ws.send(Message::text(msg)).unwrap();
        loop {
            let m = self.ws.read().unwrap();
            let Message::Text(text) = m else { continue };
            let v: Value = serde_json::from_str(text.as_str()).unwrap();
            if v["id"] == id {
                assert!(v.get("error").is_none(), "{method}: {v}");
                return v["result"].clone();
            }
            match v["method"].as_str() {
                Some("Runtime.consoleAPICalled") => self.console.push(format!(
                    "console.{}: {}",
                    v["params"]["type"].as_str().unwrap_or(""),
                    v["params"]["args"]
                )),
                Some("Runtime.exceptionThrown") => self
                    .console
                    .push(format!("exception: {}", v["params"]["exceptionDetails"])),
                _ => {}
            }
        }
    }

    fn navigate(&mut self, url: &str) {
        self.call("Page.navigate", json!({ "url": url }));
    }

    fn eval(&mut self, expression: &str) -> Value {
        let r = self.call(
            "Runtime.evaluate",
            json!({ "expression": expression, "returnByValue": true, "awaitPromise": true }),
        );
        r["result"]["value"].clone()
    }

    /// Polls `expression` until `ok` holds of its value.
    fn wait_for(&mut self, expression: &str, what: &str, ok: impl Fn(&Value) -> bool) -> Value {
        let t = Instant::now();
        loop {
            let v = self.eval(expression);
            if ok(&v) {
                return v;
            }
            assert!(
                t.elapsed() < LONG,
                "{what}: `{expression}` is {v}; page console: {:?}",
                self.console
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    }

    fn text(&mut self, selector: &str) -> String {
        let e = format!(
            "(() => {{ const e = document.querySelector({}); return e ? e.innerText : null; }})()",
            json!(selector)
        );
        self.eval(&e).as_str().unwrap_or("").to_string()
    }
}

impl Drop for Browser {
    fn drop(&mut self) {
        let _ = self.ws.close(None);
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

#[test]
fn the_replay_page_shows_the_stream_its_last_year_features_and_alarms() {
    let exe = need_chromium!();
    let mut replay = Command::new(BIN)
        .args([
            "replay",
            "--http",
            "127.0.0.1:0",
            "--no-figures",
            "--bootstrap",
            "0",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = replay.stderr.take().unwrap();
    let _replay = Proc(replay);
    let addr = dashboard_addr(stderr, Some("the replay is done"));
    let mut b = Browser::start(&exe);
    b.navigate(&format!("http://{addr}/stream/lake-como"));
    b.wait_for(
        "document.querySelector('#card .last-label')?.textContent",
        "the last year",
        |v| v == "2010",
    );
    assert_eq!(b.text("#stream-name"), "lake-como");
    let weights = b.text("#card .weights");
    for name in ["deficit", "flood", "drought"] {
        assert!(weights.contains(name), "{name} in the weights: {weights}");
        let legend = b.eval(&format!(
            "[...document.querySelectorAll('#weights .feature-name')].some(e => e.textContent === '{name}')"
        ));
        assert_eq!(legend, json!(true), "{name} in the weights figure");
    }
    let alarms = b.text("#alarms tbody");
    assert!(alarms.contains("confirmed change"), "{alarms}");
    assert!(
        alarms.contains("1964"),
        "the fixture's confirmed change: {alarms}"
    );
    let rows = b.eval("document.querySelectorAll('#alarms tbody tr').length");
    assert_eq!(rows, json!(2), "appeared and withdrawn: {alarms}");
    let timeline = b.eval("document.querySelectorAll('#timeline svg rect').length");
    assert!(timeline.as_u64().unwrap() >= 1, "regime bands drawn");
    let loss = b.eval("document.querySelectorAll('#loss svg circle').length");
    assert_eq!(loss, json!(10), "the loss for k = 1..10");
    // the overview's card
    b.navigate(&format!("http://{addr}/"));
    b.wait_for(
        "document.querySelector('article[data-stream=\"lake-como\"] .last-label')?.textContent",
        "the overview's card",
        |v| v == "2010",
    );
    let card = b.text("article[data-stream=\"lake-como\"]");
    assert!(card.contains("65 years"), "{card}");
    assert!(
        card.contains("interval"),
        "the final regime's interval: {card}"
    );
    assert!(
        b.console.iter().all(|m| !m.starts_with("exception")),
        "{:?}",
        b.console
    );
}

#[test]
fn the_page_updates_as_the_monitor_decides_episodes() {
    let exe = need_chromium!();
    let service = common::unique("rwtest", "browser");
    let mut monitor = Command::new(BIN)
        .args([
            "monitor",
            "--service",
            &service,
            "--json",
            "--http",
            "127.0.0.1:0",
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let stderr = monitor.stderr.take().unwrap();
    let monitor = Proc(monitor);
    let addr = dashboard_addr(stderr, None);
    let mut b = Browser::start(&exe);
    let path: String = service
        .split('/')
        .map(|s| s.replace('-', "%2D"))
        .collect::<Vec<_>>()
        .join("/");
    b.navigate(&format!("http://{addr}/stream/{path}"));
    b.wait_for(
        "document.getElementById('connection').textContent",
        "the event feed",
        |v| v == "live",
    );
    // A marker that a reload would erase.
    b.eval("window.__kept = 'no reload'");
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/resopsus/ResOpsUS_1092.csv");
    let feed = Command::new(BIN)
        .args(["feed", "--resops"])
        .arg(&file)
        .args(["--service", &service, "--ack-timeout", "300"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let _feed = Proc(feed);
    // The first water years appear, then all 75, without a reload.
    b.wait_for(
        "document.querySelector('#card .last-label')?.textContent",
        "a first water year",
        |v| v.as_str().is_some_and(|s| s.len() == 4),
    );
    let first = b.text("#card .episodes");
    b.wait_for(
        "document.querySelector('#card .episodes')?.textContent",
        "every water year",
        |v| v == "75 episodes",
    );
    assert_ne!(first, "75 episodes", "the page saw the stream grow");
    // the names the feed declared on the stream, not ω1 … ω3
    let weights = b.text("#card .weights");
    for name in regimewatch::resops::FEATURE_NAMES {
        assert!(weights.contains(name), "{name} in the weights: {weights}");
    }
    assert_eq!(b.eval("window.__kept"), json!("no reload"));
    // the confirmed regime's weights with their interval, without the stream's summary
    let caption = b.wait_for(
        "document.querySelector('#card .weights caption')?.textContent",
        "the confirmed regime's interval",
        |v| {
            v.as_str()
                .is_some_and(|s| s.contains("interval") && !s.contains("no interval"))
        },
    );
    assert!(
        caption
            .as_str()
            .unwrap()
            .contains("confirmed regime since 1954"),
        "{caption}"
    );
    let timeline = b.eval("document.querySelectorAll('#weights svg path').length");
    assert!(timeline.as_u64().unwrap() >= 1, "weights drawn");
    let pid = monitor.0.id().to_string();
    let _ = Command::new("kill").args(["-TERM", &pid]).status();
}
