//! Streams across hosts: `bridge out` carries a local stream over zenoh, `bridge in`
//! republishes it into the iceoryx2 service of the monitor's host (docs/monitor.md, "Across
//! hosts").
//!
//! ```text
//!  producer host                                   monitor host
//!  feed ──iceoryx2──▶ bridge out ══zenoh/TCP══▶ bridge in ──iceoryx2──▶ monitor
//!       ◀─NAME/position─┘   ▲   ◀═══position════    └◀─NAME/position──┘
//! ```
//!
//! Two zenoh keys per stream `NAME` (under `regimewatch/NAME/`):
//! - `data`, bridge out → bridge in, in order (one zenoh publisher, reliable, blocking under
//!   congestion): samples as they came ([`wire`]), and two control frames: *tip* (every
//!   [`HEARTBEAT`]: the stream's declaration and how far bridge out has sent) and *rewound*
//!   (the answer to a resume request: from which seq the frames that follow start);
//! - `position`, bridge in → bridge out: the monitor's [`Position`]
//!   and bridge in's resume request (a new `epoch` and `from_seq`), every [`HEARTBEAT`] and
//!   whenever they change.
//!
//! **Nothing lost, nothing twice.** Bridge in forwards a sample only when it starts at the seq
//! it needs next; older ones are dropped and counted (duplicates), newer ones make it ask for a
//! resend from that seq (a *rewind*: bridge in opens a new epoch, drops what is still in flight
//! until bridge out answers *rewound* for that epoch). It asks the same when it starts, when its
//! monitor is a new run, and when bridge out's tip is ahead of it with nothing arriving. Bridge
//! out keeps every sample the monitor has not decided (its `decided_seq`, on disk when the
//! monitor has a state dir) in a buffer bounded by `--buffer-mb`; a full buffer stops it reading
//! its local stream, so the producer waits (back-pressure), counted, never a drop. When bridge
//! out restarts its buffer is gone: it learns from bridge in what the monitor needs and
//! publishes that as its own `NAME/position`, so the producer (which lost its subscriber) resends
//! from there.

pub mod inbound;
pub mod out;
pub mod wire;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};
use zenoh::Wait;

use super::decl::StreamDecl;
use super::position::Position;
use crate::error::{Error, Result};

/// Control frames and upstream messages are sent at least this often: the period at which a
/// position is republished, since what goes upstream is the monitor's position.
pub use super::position::HEARTBEAT;

/// Where a bridge meets its peer, and how.
#[derive(Clone, Debug, Default)]
pub struct ZenohSettings {
    /// zenoh endpoints to connect to (`tcp/HOST:PORT`).
    pub connect: Vec<String>,
    /// zenoh endpoints to listen on.
    pub listen: Vec<String>,
    /// A zenoh configuration file (JSON5); `connect`/`listen` are added to it.
    pub config: Option<PathBuf>,
}

impl ZenohSettings {
    /// The zenoh configuration: the file's, or a peer that only talks to the endpoints given
    /// (multicast scouting off, so that nothing else on the network joins in), retrying a lost
    /// connection every 0.2–1 s.
    pub fn config(&self) -> Result<zenoh::Config> {
        let bad = |what: &str, e: &dyn std::fmt::Display| {
            Error::setting("zenoh config", what, format!("a valid zenoh setting ({e})"))
        };
        let mut config = match &self.config {
            Some(path) => zenoh::Config::from_file(path).map_err(|e| {
                Error::Transport(format!(
                    "cannot read the zenoh config {}: {e}",
                    path.display()
                ))
            })?,
            None => {
                let mut c = zenoh::Config::default();
                for (key, value) in [
                    ("mode", r#""peer""#),
                    ("scouting/multicast/enabled", "false"),
                    ("scouting/gossip/enabled", "false"),
                    // no timeout and no exit on failure: zenoh then keeps trying the endpoints in
                    // the background (a timeout of 0 would try once and never again, so a bridge
                    // out started before its bridge in would never connect)
                    ("connect/timeout_ms", "-1"),
                    ("connect/exit_on_failure", "false"),
                    (
                        "connect/retry",
                        r#"{ period_init_ms: 200, period_max_ms: 1000, period_increase_factor: 2 }"#,
                    ),
                ] {
                    c.insert_json5(key, value).map_err(|e| bad(key, &e))?;
                }
                c
            }
        };
        for (key, endpoints) in [
            ("connect/endpoints", &self.connect),
            ("listen/endpoints", &self.listen),
        ] {
            if endpoints.is_empty() {
                continue;
            }
            for e in endpoints {
                e.parse::<zenoh::config::EndPoint>().map_err(|err| {
                    Error::setting(
                        key.split('/').next().unwrap_or(key),
                        e,
                        format!("a zenoh endpoint such as tcp/127.0.0.1:7447 ({err})"),
                    )
                })?;
            }
            let json = serde_json::to_string(endpoints).unwrap_or_default();
            config.insert_json5(key, &json).map_err(|e| bad(key, &e))?;
        }
        Ok(config)
    }

    /// Opens the zenoh session.
    pub fn open(&self) -> Result<zenoh::Session> {
        if self.connect.is_empty() && self.listen.is_empty() && self.config.is_none() {
            return Err(Error::setting(
                "connect",
                "none",
                "an endpoint to connect to (or one to listen on, or a zenoh config file)",
            ));
        }
        zenoh::open(self.config()?)
            .wait()
            .map_err(|e| Error::Transport(format!("cannot open the zenoh session: {e}")))
    }
}

/// The zenoh key prefix of stream `service`: `regimewatch/SERVICE`. A service name with
/// characters zenoh reserves (`*`, `$`, `#`, `?`, empty chunks) is refused.
pub fn key_prefix(service: &str) -> Result<String> {
    let key = format!("regimewatch/{service}");
    zenoh::key_expr::KeyExpr::try_from(key.clone())
        .ok()
        .filter(|k| !k.as_str().contains(['*', '$', '#', '?']))
        .map(|_| key)
        .ok_or_else(|| {
            Error::setting(
                "service",
                service,
                "a name that is also a zenoh key: no '*', '$', '#', '?', no empty '/'-chunks",
            )
        })
}

/// Puts `bytes` on zenoh through `publisher`.
fn put(
    publisher: &zenoh::pubsub::Publisher<'_>,
    bytes: impl Into<zenoh::bytes::ZBytes>,
) -> Result<()> {
    publisher
        .put(bytes)
        .wait()
        .map_err(|e| Error::Transport(format!("cannot put on zenoh: {e}")))
}

/// The `tip` control frame: what bridge out says every [`HEARTBEAT`].
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Tip {
    /// Bridge out's run.
    pub bridge: u64,
    /// The stream's declaration and feature names (bridge in creates its local service with
    /// them).
    pub decl: StreamDecl,
    pub feature_names: Vec<String>,
    /// The seq after the last frame sent (`None`: nothing sent yet).
    pub sent_seq: Option<u64>,
    /// The seq of the end-of-stream marker, once bridge out has it.
    pub end_seq: Option<u64>,
}

/// The `rewound` control frame: the frames that follow answer resume request `epoch` of
/// bridge in `bridge` and start at `from_seq`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct Rewound {
    pub bridge: u64,
    pub epoch: u64,
    pub from_seq: u64,
    /// Steps bridge in asked for that bridge out no longer holds (0 normally).
    pub unrecoverable_steps: u64,
}

/// What bridge in sends upstream on `position`.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct Upstream {
    /// Bridge in's run.
    pub bridge: u64,
    /// The resume request: a new epoch asks bridge out to resend from `from_seq` (epoch 0:
    /// bridge in has no monitor yet and asks for nothing).
    pub epoch: u64,
    pub from_seq: u64,
    /// The monitor's position, once bridge in has one.
    pub monitor: Option<MonitorPosition>,
}

/// A [`Position`] as it travels upstream.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
pub struct MonitorPosition {
    pub instance: u64,
    pub next_seq: u64,
    pub decided_seq: u64,
    pub flags: u32,
}

impl From<Position> for MonitorPosition {
    fn from(p: Position) -> Self {
        MonitorPosition {
            instance: p.instance,
            next_seq: p.next_seq,
            decided_seq: p.decided_seq,
            flags: p.flags,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn service_names_that_are_not_zenoh_keys_are_refused() {
        assert_eq!(key_prefix("como").unwrap(), "regimewatch/como");
        assert_eq!(key_prefix("dams/ok-1").unwrap(), "regimewatch/dams/ok-1");
        for bad in ["a*", "a/$b", "a//b", "a/", "x?y", "a#b"] {
            let e = key_prefix(bad).unwrap_err();
            assert!(e.to_string().contains("zenoh key"), "{bad}: {e}");
        }
    }

    #[test]
    fn endpoints_are_checked_and_a_peer_needs_one() {
        let s = ZenohSettings {
            connect: vec!["nonsense".into()],
            ..Default::default()
        };
        let e = s.config().unwrap_err().to_string();
        assert!(e.contains("zenoh endpoint"), "{e}");
        let s = ZenohSettings {
            listen: vec!["tcp/127.0.0.1:0".into()],
            ..Default::default()
        };
        assert!(s.config().is_ok());
        // named by the library's setting, which the CLI prints as its flag (`--connect none: …`)
        let e = ZenohSettings::default().open().err().unwrap().to_string();
        assert_eq!(
            e,
            "setting connect = none: expected an endpoint to connect to (or one to listen on, or a zenoh config file)"
        );
    }
}
