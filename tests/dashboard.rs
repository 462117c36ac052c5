//! The dashboard's HTTP API: every endpoint, the token rules, the rate limit, the bound on
//! event feeds, a subscriber that never reads (the hub goes on), and `replay --http` as a
//! process (its API serves the replay's own answer). Plain HTTP/1.1 over a `TcpStream`, so
//! the test sees exactly what a browser or `curl` gets.

use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use regimewatch::dashboard::{serve, Hub, ServerSettings};
use serde_json::{json, Value};

const BIN: &str = env!("CARGO_BIN_EXE_regimewatch");

struct Reply {
    status: u16,
    headers: Vec<(String, String)>,
    body: String,
}

impl Reply {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    fn json(&self) -> Value {
        serde_json::from_str(&self.body).unwrap_or_else(|e| panic!("{e}: {}", self.body))
    }
}

fn request(addr: SocketAddr, method: &str, path: &str, extra: &[&str]) -> Reply {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
    let mut req = format!("{method} {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n");
    for h in extra {
        req.push_str(h);
        req.push_str("\r\n");
    }
    req.push_str("\r\n");
    s.write_all(req.as_bytes()).unwrap();
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).unwrap();
    let text = String::from_utf8_lossy(&raw).to_string();
    let (head, body) = text.split_once("\r\n\r\n").unwrap_or((&text, ""));
    let mut lines = head.lines();
    let status = lines
        .next()
        .and_then(|l| l.split(' ').nth(1))
        .and_then(|c| c.parse().ok())
        .unwrap_or(0);
    let headers = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_string(), v.trim().to_string()))
        .collect::<Vec<_>>();
    let chunked = headers
        .iter()
        .any(|(k, v)| k.eq_ignore_ascii_case("transfer-encoding") && v.contains("chunked"));
    let body = if chunked {
        dechunk(body)
    } else {
        body.to_string()
    };
    Reply {
        status,
        headers,
        body,
    }
}

fn dechunk(mut body: &str) -> String {
    let mut out = String::new();
    while let Some((size, rest)) = body.split_once("\r\n") {
        let n = usize::from_str_radix(size.trim(), 16).unwrap_or(0);
        if n == 0 || rest.len() < n {
            break;
        }
        out.push_str(&rest[..n]);
        body = rest[n..].trim_start_matches("\r\n");
    }
    out
}

fn get(addr: SocketAddr, path: &str) -> Reply {
    request(addr, "GET", path, &[])
}

/// An event feed: the open connection, read line by line.
struct Feed(BufReader<TcpStream>);

impl Feed {
    fn open(addr: SocketAddr) -> (u16, Feed) {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(30))).unwrap();
        write!(s, "GET /api/events HTTP/1.1\r\nHost: {addr}\r\n\r\n").unwrap();
        let mut r = BufReader::new(s);
        let mut status = String::new();
        r.read_line(&mut status).unwrap();
        let code = status.split(' ').nth(1).unwrap_or("0").parse().unwrap();
        loop {
            let mut l = String::new();
            if r.read_line(&mut l).unwrap() == 0 || l == "\r\n" {
                break;
            }
        }
        (code, Feed(r))
    }

    /// The next event's name and data.
    fn next(&mut self) -> (String, String) {
        let (mut event, mut data) = (String::new(), String::new());
        loop {
            let mut l = String::new();
            assert!(self.0.read_line(&mut l).unwrap() > 0, "the feed closed");
            let l = l.trim_end();
            if let Some(e) = l.strip_prefix("event:") {
                event = e.trim().to_string();
            } else if let Some(d) = l.strip_prefix("data:") {
                data.push_str(d.trim());
            } else if l.is_empty() && !event.is_empty() {
                return (event, data);
            }
        }
    }
}

fn episode(stream: &str, i: u64) -> Value {
    json!({
        "event": "episode", "stream": stream, "episode": i, "label": format!("{}", 1990 + i),
        "status": {"episodes": i + 1, "regimes": 1, "since": 0, "since_label": "1990",
                   "weights": [0.5, 0.5], "cost": 1.0, "change_points": [], "change_labels": [],
                   "penalty": 0.5, "loss": [1.0]},
    })
}

/// Applies records and waits until the applier thread has taken them all.
fn feed_hub(hub: &Hub, sender: &regimewatch::dashboard::HubSender, records: &[Value]) {
    let before = hub.applied();
    for r in records {
        sender.send(r.clone());
    }
    let t = Instant::now();
    while hub.applied() < before + records.len() as u64 {
        assert!(
            t.elapsed() < Duration::from_secs(30),
            "the hub stopped applying"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn local() -> ServerSettings {
    ServerSettings::new("127.0.0.1:0".parse().unwrap())
}

#[test]
fn every_endpoint_serves_what_the_records_said() {
    let (hub, sender) = Hub::start();
    let server = serve(hub.clone(), &local()).unwrap();
    let addr = server.addr();
    let (code, mut feed) = Feed::open(addr);
    assert_eq!(code, 200);
    feed_hub(
        &hub,
        &sender,
        &[
            json!({"event": "stream_open", "stream": "dam/one", "feature_names": ["a", "b"]}),
            episode("dam/one", 0),
            episode("dam/one", 1),
        ],
    );
    // the feed sends one change per record, with the stream's card
    let mut last = Value::Null;
    for _ in 0..3 {
        let (event, data) = feed.next();
        assert_eq!(event, "change");
        last = serde_json::from_str(&data).unwrap();
    }
    assert_eq!(last["stream"], "dam/one");
    assert_eq!(last["card"]["last_label"], "1991");

    let page = get(addr, "/");
    assert_eq!(page.status, 200);
    assert!(page.body.contains("<script src=\"/assets/app.js\""));
    let csp = page.header("content-security-policy").unwrap();
    assert!(csp.contains("default-src 'self'"), "{csp}");
    assert!(
        !page.body.contains("http://") && !page.body.contains("https://"),
        "no outside URL"
    );
    let stream_page = get(addr, "/stream/dam/one");
    assert_eq!(stream_page.status, 200);
    assert!(stream_page.body.contains("Alarm log"));
    for asset in ["/assets/app.js", "/assets/style.css"] {
        let a = get(addr, asset);
        assert_eq!(a.status, 200, "{asset}");
        // the SVG namespace is a name, not an address anything is fetched from
        let body = a.body.replace("'http://www.w3.org/2000/svg'", "");
        assert!(
            !body.contains("http://") && !body.contains("https://"),
            "{asset}: no outside URL"
        );
    }
    let list = get(addr, "/api/streams");
    assert_eq!(list.status, 200);
    assert_eq!(list.header("cache-control"), Some("no-store"));
    let cards = list.json()["streams"].as_array().unwrap().clone();
    assert_eq!(cards.len(), 1);
    assert_eq!(cards[0]["episodes"], 2);
    assert_eq!(cards[0]["feature_names"], json!(["a", "b"]));
    let one = get(addr, "/api/streams/dam/one");
    assert_eq!(one.status, 200);
    let v = one.json();
    assert_eq!(v["timeline"].as_array().unwrap().len(), 2);
    assert_eq!(v["status"]["loss"], json!([1.0]));
    // the same stream, its '/' encoded
    assert_eq!(
        get(addr, "/api/streams/dam%2Fone").json()["name"],
        "dam/one"
    );
    let missing = get(addr, "/api/streams/none");
    assert_eq!(missing.status, 404);
    assert!(missing.json()["error"].as_str().unwrap().contains("none"));
    assert_eq!(get(addr, "/nowhere").status, 404);
    // read-only
    for method in ["POST", "PUT", "DELETE"] {
        let r = request(addr, method, "/api/streams", &["Content-Length: 0"]);
        assert_eq!(r.status, 405, "{method}");
    }
    server.stop();
}

#[test]
fn a_token_guards_every_request() {
    let (hub, _sender) = Hub::start();
    let token = "s3cret-token-0123456789";
    let mut settings = local();
    settings.token = Some(token.into());
    let server = serve(hub, &settings).unwrap();
    let addr = server.addr();
    let bearer = format!("Authorization: Bearer {token}");
    for path in [
        "/",
        "/api/streams",
        "/api/events",
        "/assets/app.js",
        "/stream/x",
    ] {
        let none = request(addr, "GET", path, &[]);
        assert_eq!(none.status, 401, "{path} without a token");
        assert_eq!(none.header("www-authenticate"), Some("Bearer"));
        let wrong = request(
            addr,
            "GET",
            path,
            &["Authorization: Bearer s3cret-token-0123456788"],
        );
        assert_eq!(wrong.status, 401, "{path} with a wrong token");
        let basic = request(addr, "GET", path, &["Authorization: Basic czNjcmV0"]);
        assert_eq!(basic.status, 401, "{path} with another scheme");
    }
    assert_eq!(request(addr, "GET", "/", &[&bearer]).status, 200);
    assert_eq!(request(addr, "GET", "/api/streams", &[&bearer]).status, 200);
    // the token does not open writes
    assert_eq!(
        request(
            addr,
            "POST",
            "/api/streams",
            &[&bearer, "Content-Length: 0"]
        )
        .status,
        405
    );
    server.stop();

    // Any address but loopback needs a token; a token must be long enough.
    let open = ServerSettings::new("0.0.0.0:0".parse().unwrap());
    let err = open.validate().unwrap_err().to_string();
    assert!(err.contains("token"), "{err}");
    let mut short = local();
    short.token = Some("short".into());
    assert!(short
        .validate()
        .unwrap_err()
        .to_string()
        .contains("16 characters"));
    let mut remote = ServerSettings::new("0.0.0.0:0".parse().unwrap());
    remote.token = Some(token.into());
    assert!(remote.validate().is_ok());
}

#[test]
fn a_client_beyond_its_rate_gets_429_and_feeds_are_bounded() {
    let (hub, _sender) = Hub::start();
    let mut settings = local();
    settings.requests_per_s = 1;
    settings.burst = 3;
    settings.max_subscribers = 1;
    let server = serve(hub, &settings).unwrap();
    let addr = server.addr();
    let (code, _feed) = Feed::open(addr); // 1st request
    assert_eq!(code, 200);
    let (code, _) = Feed::open(addr); // 2nd: a second feed is beyond the bound
    assert_eq!(code, 503);
    assert_eq!(get(addr, "/api/streams").status, 200); // 3rd: the burst's last
    let limited = get(addr, "/api/streams");
    assert_eq!(limited.status, 429);
    let retry: u64 = limited.header("retry-after").unwrap().parse().unwrap();
    assert!(retry >= 1);
    server.stop();
}

#[test]
fn a_subscriber_that_never_reads_does_not_hold_the_hub_back() {
    let (hub, sender) = Hub::start();
    let server = serve(hub.clone(), &local()).unwrap();
    let addr = server.addr();
    let (code, mut stalled) = Feed::open(addr);
    assert_eq!(code, 200);
    // Far more changes than a subscriber may lag by, each bulky (a 4 KB label), so that the
    // socket's buffers fill too: the hub applies them all regardless.
    let n = regimewatch::dashboard::hub::CHANGES as u64 * 16;
    let pad = "x".repeat(4096);
    let records: Vec<Value> = (0..n)
        .map(|i| {
            let mut r = episode("busy", i);
            r["label"] = json!(format!("{i}{pad}"));
            r
        })
        .collect();
    feed_hub(&hub, &sender, &records);
    assert_eq!(hub.dropped(), 0);
    assert_eq!(hub.stream_json("busy").unwrap()["episodes"], n);
    // The stalled reader finally reads: what is buffered in the socket, then a resync.
    let mut saw_resync = false;
    for _ in 0..n {
        let (event, _) = stalled.next();
        if event == "resync" {
            saw_resync = true;
            break;
        }
    }
    assert!(
        saw_resync,
        "a subscriber that fell behind is told to re-read"
    );
    server.stop();
}

/// `replay --http 127.0.0.1:0`: the address on stderr, the API serving the replay's answer,
/// then SIGTERM ends it cleanly.
#[test]
fn replay_serves_its_answer_until_stopped() {
    let mut child = Command::new(BIN)
        .args([
            "replay",
            "--http",
            "127.0.0.1:0",
            "--no-figures",
            "--bootstrap",
            "0",
        ])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut err = BufReader::new(child.stderr.take().unwrap());
    let mut addr = None;
    let mut done = false;
    let t = Instant::now();
    while !done {
        assert!(
            t.elapsed() < Duration::from_secs(600),
            "replay never finished"
        );
        let mut line = String::new();
        assert!(err.read_line(&mut line).unwrap() > 0, "replay exited early");
        if let Some(rest) = line.strip_prefix("dashboard: http://") {
            addr = rest
                .split('/')
                .next()
                .map(|a| a.parse::<SocketAddr>().unwrap());
        }
        done = line.contains("the replay is done");
    }
    let addr = addr.expect("the dashboard's address on stderr");
    let v = get(addr, "/api/streams/lake-como").json();
    assert_eq!(v["episodes"], 65);
    assert_eq!(v["last_label"], "2010");
    assert_eq!(v["source"], "replay");
    assert_eq!(v["feature_names"], json!(["deficit", "flood", "drought"]));
    assert_eq!(v["timeline"].as_array().unwrap().len(), 65);
    assert_eq!(v["phase"], "ended");
    // the same answer as `replay --json`
    let out = Command::new(BIN)
        .args(["replay", "--json", "--no-figures", "--bootstrap", "0"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let replay: Value = serde_json::from_slice(&out.stdout).unwrap();
    let alarms: Vec<Value> = v["alarms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let mut a = a.clone();
            for k in ["event", "stream", "message", "schema"] {
                a.as_object_mut().unwrap().remove(k);
            }
            a
        })
        .collect();
    let expected: Vec<Value> = replay["alarms"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| {
            let mut a = a.clone();
            a.as_object_mut().unwrap().remove("event");
            a
        })
        .collect();
    assert!(!expected.is_empty(), "the fixture raises alarms");
    assert_eq!(alarms, expected, "the page shows the replay's alarms");
    assert_eq!(v["summary"]["confirmed"], replay["confirmed"]);
    let last = &v["timeline"][64];
    assert_eq!(
        last["since_label"],
        replay["statuses"][64]["regime"]["since_label"]
    );
    // SIGTERM: a clean exit
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let status = child.wait().unwrap();
    assert!(status.success(), "{status:?}");
}

#[test]
fn serving_another_address_without_a_token_is_refused_before_anything_runs() {
    let out = Command::new(BIN)
        .args(["replay", "--http", "0.0.0.0:0", "--no-figures"])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("token") && err.contains("0.0.0.0"), "{err}");
    let out = Command::new(BIN)
        .args([
            "replay",
            "--http",
            "127.0.0.1:0",
            "--token-file",
            "/nonexistent/token",
        ])
        .output()
        .unwrap();
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/token"), "{err}");
}
