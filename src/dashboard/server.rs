//! The HTTP server of the dashboard (axum on a one-thread tokio runtime of its own, so it never
//! shares a thread with ingest or the engine).
//!
//! | route | what |
//! |---|---|
//! | `GET /` | the fleet overview (one card per stream) |
//! | `GET /stream/NAME` | one stream: regime timeline, weights over time, loss vs k, alarm log |
//! | `GET /assets/…` | the page's script and style sheet, embedded in the binary |
//! | `GET /api/streams` | every stream's card (JSON) |
//! | `GET /api/streams/NAME` | one stream's whole state (JSON) |
//! | `GET /api/events` | server-sent events: one `change` per record, `resync` after a lag |
//!
//! Rules, checked in this order on every request: at most `requests_per_s` per client address
//! (burst `burst`; beyond: 429 with `Retry-After`); with a token, `Authorization: Bearer TOKEN`
//! (else 401); only `GET`/`HEAD` (else 405). At most `max_subscribers` event feeds at once
//! (beyond: 503). Binding anything but a loopback address needs a token.

use std::net::{IpAddr, SocketAddr};
use std::num::NonZeroU32;
use std::sync::Arc;
use std::thread::{self, JoinHandle};
use std::time::Duration;

use axum::body::Body;
use axum::extract::{ConnectInfo, Path, State};
use axum::http::{header, HeaderValue, Method, Request, StatusCode};
use axum::middleware::{self, Next};
use axum::response::sse::{Event, KeepAlive, Sse};
use axum::response::{Html, IntoResponse, Response};
use axum::routing::get;
use axum::{Json, Router};
use governor::{DefaultKeyedRateLimiter, Quota, RateLimiter};
use serde_json::json;
use tokio::sync::{broadcast, oneshot, OwnedSemaphorePermit, Semaphore};

use super::hub::Hub;
use crate::error::{Error, Result};

const INDEX_HTML: &str = include_str!("assets/index.html");
const STREAM_HTML: &str = include_str!("assets/stream.html");
const APP_JS: &str = include_str!("assets/app.js");
const STYLE_CSS: &str = include_str!("assets/style.css");

/// How the dashboard serves.
#[derive(Clone, Debug)]
pub struct ServerSettings {
    /// Where to listen (port 0: any free port, see [`Server::addr`]).
    pub addr: SocketAddr,
    /// With a token every request needs `Authorization: Bearer TOKEN`; required for any
    /// address that is not loopback.
    pub token: Option<String>,
    /// Requests per second and burst allowed per client address.
    pub requests_per_s: u32,
    pub burst: u32,
    /// Event feeds (`/api/events`) open at once.
    pub max_subscribers: usize,
}

impl ServerSettings {
    /// Loopback-only by default: 50 requests/s (burst 100) per client, 32 event feeds.
    pub fn new(addr: SocketAddr) -> Self {
        ServerSettings {
            addr,
            token: None,
            requests_per_s: 50,
            burst: 100,
            max_subscribers: 32,
        }
    }

    /// A non-loopback address needs a token; a token is at least 16 characters with no
    /// whitespace; limits are positive.
    pub fn validate(&self) -> Result<()> {
        if !self.addr.ip().is_loopback() && self.token.is_none() {
            return Err(Error::setting(
                "http",
                self.addr,
                "a loopback address (127.0.0.1:PORT or [::1]:PORT), or a token (--token or \
                 --token-file) to serve any other address",
            ));
        }
        if let Some(t) = &self.token {
            if t.chars().count() < 16 || t.chars().any(char::is_whitespace) {
                return Err(Error::setting(
                    "token",
                    "(hidden)",
                    "at least 16 characters without whitespace",
                ));
            }
        }
        if self.requests_per_s == 0 || self.burst == 0 || self.max_subscribers == 0 {
            return Err(Error::setting(
                "http limits",
                format!(
                    "{}/s, burst {}, {} subscribers",
                    self.requests_per_s, self.burst, self.max_subscribers
                ),
                "positive numbers",
            ));
        }
        Ok(())
    }
}

#[derive(Clone)]
struct AppState {
    hub: Hub,
    token: Option<Arc<str>>,
    limiter: Arc<DefaultKeyedRateLimiter<IpAddr>>,
    subscribers: Arc<Semaphore>,
}

/// A running dashboard server; stops when dropped (or with [`Server::stop`]).
pub struct Server {
    addr: SocketAddr,
    stop: Option<oneshot::Sender<()>>,
    thread: Option<JoinHandle<()>>,
}

impl Server {
    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// Stops serving and waits for the server thread (open event feeds are cut).
    pub fn stop(mut self) {
        self.shutdown();
    }

    fn shutdown(&mut self) {
        if let Some(tx) = self.stop.take() {
            let _ = tx.send(());
        }
        if let Some(h) = self.thread.take() {
            let _ = h.join();
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        self.shutdown();
    }
}

/// Starts serving `hub` on its own thread. The address is bound before this returns, so a
/// taken port is an error here.
pub fn serve(hub: Hub, settings: &ServerSettings) -> Result<Server> {
    settings.validate()?;
    let listener = std::net::TcpListener::bind(settings.addr)
        .map_err(|e| Error::io(format!("cannot listen on {}", settings.addr), e))?;
    let addr = listener
        .local_addr()
        .map_err(|e| Error::io("cannot read the listening address", e))?;
    listener
        .set_nonblocking(true)
        .map_err(|e| Error::io("cannot make the listener non-blocking", e))?;
    let quota =
        Quota::per_second(NonZeroU32::new(settings.requests_per_s).unwrap_or(NonZeroU32::MIN))
            .allow_burst(NonZeroU32::new(settings.burst).unwrap_or(NonZeroU32::MIN));
    let state = AppState {
        hub,
        token: settings.token.as_deref().map(Arc::from),
        limiter: Arc::new(RateLimiter::keyed(quota)),
        subscribers: Arc::new(Semaphore::new(settings.max_subscribers)),
    };
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_io()
        .enable_time()
        .build()
        .map_err(|e| Error::io("cannot start the dashboard's runtime", e))?;
    let (stop_tx, stop_rx) = oneshot::channel::<()>();
    let thread = thread::Builder::new()
        .name("regimewatch-dashboard".into())
        .spawn(move || {
            runtime.block_on(async move {
                let listener = match tokio::net::TcpListener::from_std(listener) {
                    Ok(l) => l,
                    Err(e) => {
                        eprintln!("dashboard: cannot use the listener: {e}");
                        return;
                    }
                };
                let app = router(state);
                let server = axum::serve(
                    listener,
                    app.into_make_service_with_connect_info::<SocketAddr>(),
                );
                // Stopping cuts the open event feeds rather than waiting for browsers.
                tokio::select! {
                    r = server => if let Err(e) = r { eprintln!("dashboard: server stopped: {e}") },
                    _ = stop_rx => {}
                }
            });
            runtime.shutdown_timeout(Duration::from_millis(200));
        })
        .map_err(|e| Error::io("cannot start the dashboard thread", e))?;
    Ok(Server {
        addr,
        stop: Some(stop_tx),
        thread: Some(thread),
    })
}

fn router(state: AppState) -> Router {
    Router::new()
        .route("/", get(|| async { page(INDEX_HTML) }))
        .route("/stream/{*name}", get(|| async { page(STREAM_HTML) }))
        .route(
            "/assets/app.js",
            get(|| async { asset(APP_JS, "text/javascript; charset=utf-8") }),
        )
        .route(
            "/assets/style.css",
            get(|| async { asset(STYLE_CSS, "text/css; charset=utf-8") }),
        )
        .route("/api/streams", get(streams))
        .route("/api/streams/{*name}", get(stream))
        .route("/api/events", get(events))
        .fallback(|| async {
            (
                StatusCode::NOT_FOUND,
                Json(json!({ "error": "no such page" })),
            )
        })
        .layer(middleware::from_fn_with_state(state.clone(), guard))
        .with_state(state)
}

fn page(html: &'static str) -> Response {
    let mut r = Html(html).into_response();
    security_headers(&mut r);
    r
}

fn asset(text: &'static str, content_type: &'static str) -> Response {
    let mut r = ([(header::CONTENT_TYPE, content_type)], text).into_response();
    security_headers(&mut r);
    r
}

fn security_headers(r: &mut Response) {
    let h = r.headers_mut();
    // Nothing from outside: scripts, styles, images and connections from this server only.
    h.insert(
        header::CONTENT_SECURITY_POLICY,
        HeaderValue::from_static(
            "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'",
        ),
    );
    h.insert(
        header::X_CONTENT_TYPE_OPTIONS,
        HeaderValue::from_static("nosniff"),
    );
    h.insert(
        header::REFERRER_POLICY,
        HeaderValue::from_static("no-referrer"),
    );
}

fn api<T: serde::Serialize>(value: T) -> Response {
    let mut r = Json(value).into_response();
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    r
}

fn error(status: StatusCode, message: &str) -> Response {
    let mut r = (status, Json(json!({ "error": message }))).into_response();
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    r
}

/// Equal in time whatever the first difference (the token is not guessed byte by byte).
fn same(a: &[u8], b: &[u8]) -> bool {
    a.len() == b.len() && a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

async fn guard(
    State(state): State<AppState>,
    ConnectInfo(peer): ConnectInfo<SocketAddr>,
    request: Request<Body>,
    next: Next,
) -> Response {
    if let Err(not_until) = state.limiter.check_key(&peer.ip()) {
        let wait = not_until.wait_time_from(governor::clock::Clock::now(
            &governor::clock::DefaultClock::default(),
        ));
        let mut r = error(
            StatusCode::TOO_MANY_REQUESTS,
            "too many requests from this address",
        );
        let secs = wait.as_secs_f64().ceil().max(1.0) as u64;
        if let Ok(v) = HeaderValue::from_str(&secs.to_string()) {
            r.headers_mut().insert(header::RETRY_AFTER, v);
        }
        return r;
    }
    if let Some(token) = &state.token {
        let given = request
            .headers()
            .get(header::AUTHORIZATION)
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "));
        if !given.is_some_and(|g| same(g.as_bytes(), token.as_bytes())) {
            let mut r = error(
                StatusCode::UNAUTHORIZED,
                "this dashboard needs `Authorization: Bearer TOKEN`",
            );
            r.headers_mut()
                .insert(header::WWW_AUTHENTICATE, HeaderValue::from_static("Bearer"));
            return r;
        }
    }
    if request.method() != Method::GET && request.method() != Method::HEAD {
        let mut r = error(StatusCode::METHOD_NOT_ALLOWED, "the dashboard is read-only");
        r.headers_mut()
            .insert(header::ALLOW, HeaderValue::from_static("GET, HEAD"));
        return r;
    }
    next.run(request).await
}

async fn streams(State(state): State<AppState>) -> Response {
    api(json!({ "streams": state.hub.cards() }))
}

async fn stream(State(state): State<AppState>, Path(name): Path<String>) -> Response {
    match state.hub.stream_json(&name) {
        Some(v) => api(v),
        None => error(StatusCode::NOT_FOUND, &format!("no stream named '{name}'")),
    }
}

/// What the event feed's stream holds between events.
struct Feed {
    rx: broadcast::Receiver<Arc<str>>,
    _permit: OwnedSemaphorePermit,
}

async fn events(State(state): State<AppState>) -> Response {
    let Ok(permit) = Arc::clone(&state.subscribers).try_acquire_owned() else {
        return error(
            StatusCode::SERVICE_UNAVAILABLE,
            "too many open event feeds; try again later",
        );
    };
    let feed = Feed {
        rx: state.hub.subscribe(),
        _permit: permit,
    };
    let stream = futures_util::stream::unfold(feed, |mut feed| async move {
        let event = match feed.rx.recv().await {
            Ok(text) => Event::default().event("change").data(&*text),
            Err(broadcast::error::RecvError::Lagged(n)) => Event::default()
                .event("resync")
                .data(json!({ "missed": n }).to_string()),
            Err(broadcast::error::RecvError::Closed) => return None,
        };
        Some((Ok::<_, std::convert::Infallible>(event), feed))
    });
    let mut r = Sse::new(stream)
        .keep_alive(KeepAlive::new().interval(Duration::from_secs(15)))
        .into_response();
    r.headers_mut()
        .insert(header::CACHE_CONTROL, HeaderValue::from_static("no-store"));
    r
}
