//! Frames on the `data` key: a kind byte, then
//! - [`SAMPLE`]: the [`SampleHeader`] fields little-endian in declaration order (80 bytes), then
//!   the sample's `n_steps × width` values as little-endian f64 — the same bytes on any host;
//! - [`TIP`] and [`REWOUND`]: a JSON object ([`super::Tip`], [`super::Rewound`]).
//!
//! Decoding checks everything it relies on and says what is wrong; it never panics on a
//! frame from the network.

use serde::de::DeserializeOwned;
use serde::Serialize;

use crate::error::{Error, Result};
use crate::transport::payload::{SampleHeader, HEADER_SIZE, LABEL_BYTES};

/// A sample: header and values.
pub const SAMPLE: u8 = 0;
/// Bridge out's heartbeat ([`super::Tip`]).
pub const TIP: u8 = 1;
/// The answer to a resume request ([`super::Rewound`]).
pub const REWOUND: u8 = 2;

/// A decoded frame.
#[derive(Debug, PartialEq)]
pub enum Frame {
    Sample(SampleHeader, Vec<f64>),
    Tip(super::Tip),
    Rewound(super::Rewound),
}

/// Encodes a sample frame.
pub fn encode_sample(h: &SampleHeader, values: &[f64]) -> Vec<u8> {
    let mut out = Vec::with_capacity(1 + HEADER_SIZE + 8 * values.len());
    out.push(SAMPLE);
    for v in [h.stream_id, h.seq, h.episode, h.source_ts_ns] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for v in [h.step, h.n_steps, h.flags, h.width] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.extend_from_slice(&h.label);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Encodes a control frame of kind `kind` ([`TIP`], [`REWOUND`]).
pub fn encode_control<T: Serialize>(kind: u8, message: &T) -> Vec<u8> {
    let mut out = vec![kind];
    // serializing these plain structs cannot fail
    out.extend(serde_json::to_vec(message).unwrap_or_default());
    out
}

/// Decodes one frame.
pub fn decode(bytes: &[u8]) -> Result<Frame> {
    let bad = |why: String| Error::Transport(format!("a bridge frame is malformed: {why}"));
    let Some((&kind, rest)) = bytes.split_first() else {
        return Err(bad("it is empty".into()));
    };
    fn json<T: DeserializeOwned>(rest: &[u8], what: &str) -> Result<T> {
        serde_json::from_slice(rest).map_err(|e| {
            Error::Transport(format!(
                "a bridge frame is malformed: its {what} message is not what this version sends ({e})"
            ))
        })
    }
    match kind {
        SAMPLE => {
            if rest.len() < HEADER_SIZE {
                return Err(bad(format!(
                    "a sample frame of {} bytes is shorter than its {HEADER_SIZE}-byte header",
                    bytes.len()
                )));
            }
            let (head, body) = rest.split_at(HEADER_SIZE);
            let u64_at = |i: usize| u64::from_le_bytes(head[8 * i..8 * i + 8].try_into().unwrap());
            let u32_at =
                |i: usize| u32::from_le_bytes(head[32 + 4 * i..36 + 4 * i].try_into().unwrap());
            let mut label = [0u8; LABEL_BYTES];
            label.copy_from_slice(&head[48..48 + LABEL_BYTES]);
            let h = SampleHeader {
                stream_id: u64_at(0),
                seq: u64_at(1),
                episode: u64_at(2),
                source_ts_ns: u64_at(3),
                step: u32_at(0),
                n_steps: u32_at(1),
                flags: u32_at(2),
                width: u32_at(3),
                label,
            };
            // a header from the network may claim anything: no arithmetic on it may overflow
            let Some(expected) = u64::from(h.n_steps)
                .checked_mul(u64::from(h.width))
                .and_then(|n| n.checked_mul(8))
            else {
                return Err(bad(format!(
                    "seq {}: {} steps of width {} are more values than can be addressed",
                    h.seq, h.n_steps, h.width
                )));
            };
            if h.seq.checked_add(u64::from(h.n_steps)).is_none() {
                return Err(bad(format!(
                    "seq {} + {} steps is beyond the last sequence number",
                    h.seq, h.n_steps
                )));
            }
            if body.len() as u64 != expected {
                return Err(bad(format!(
                    "seq {}: {} value bytes for {} steps of width {} (expected {expected})",
                    h.seq,
                    body.len(),
                    h.n_steps,
                    h.width
                )));
            }
            let values = body
                .chunks_exact(8)
                .map(|c| f64::from_le_bytes(c.try_into().unwrap()))
                .collect();
            Ok(Frame::Sample(h, values))
        }
        TIP => Ok(Frame::Tip(json(rest, "tip")?)),
        REWOUND => Ok(Frame::Rewound(json(rest, "rewound")?)),
        k => Err(bad(format!(
            "unknown kind {k} (a newer regimewatch on the other side?)"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::data::ActionSpace;
    use crate::transport::decl::StreamDecl;
    use crate::transport::payload::{encode_label, END_OF_EPISODE};

    #[test]
    fn samples_and_controls_round_trip() {
        let h = SampleHeader {
            stream_id: 0x0123_4567_89ab_cdef,
            seq: 1_000_000_007,
            episode: 42,
            source_ts_ns: 1_700_000_000_123_456_789,
            step: 3,
            n_steps: 2,
            flags: END_OF_EPISODE,
            width: 3,
            label: encode_label("1957").unwrap(),
        };
        let values = [1.5, -0.0, f64::MIN_POSITIVE, 1e300, -2.25, 7.0];
        let bytes = encode_sample(&h, &values);
        assert_eq!(bytes.len(), 1 + 80 + 48);
        assert_eq!(decode(&bytes).unwrap(), Frame::Sample(h, values.to_vec()));
        let tip = super::super::Tip {
            bridge: 9,
            decl: StreamDecl {
                state_dim: 3,
                actions: ActionSpace::Continuous { dim: 1 },
                n_features: 3,
                gamma: 0.9999,
            },
            feature_names: vec!["flood".into()],
            sent_seq: Some(17),
            end_seq: None,
        };
        assert_eq!(decode(&encode_control(TIP, &tip)).unwrap(), Frame::Tip(tip));
    }

    #[test]
    fn malformed_frames_are_errors_that_say_why() {
        let h = SampleHeader {
            n_steps: 2,
            width: 3,
            ..Default::default()
        };
        let mut bytes = encode_sample(&h, &[0.0; 6]);
        bytes.pop();
        let e = decode(&bytes).unwrap_err().to_string();
        assert!(e.contains("47 value bytes for 2 steps of width 3"), "{e}");
        assert!(decode(&[]).unwrap_err().to_string().contains("empty"));
        assert!(decode(&[SAMPLE, 1, 2])
            .unwrap_err()
            .to_string()
            .contains("header"));
        assert!(decode(&[9])
            .unwrap_err()
            .to_string()
            .contains("unknown kind 9"));
        assert!(decode(b"\x01{").unwrap_err().to_string().contains("tip"));
    }

    #[test]
    fn headers_whose_sizes_or_seqs_overflow_are_errors_not_panics() {
        // n_steps × width × 8 overflows u64
        let h = SampleHeader {
            n_steps: u32::MAX,
            width: u32::MAX,
            ..Default::default()
        };
        let e = decode(&encode_sample(&h, &[])).unwrap_err().to_string();
        assert!(e.contains("malformed"), "{e}");
        assert!(e.contains("more values than can be addressed"), "{e}");
        // seq + n_steps overflows u64
        let h = SampleHeader {
            seq: u64::MAX,
            n_steps: 1,
            width: 1,
            ..Default::default()
        };
        let e = decode(&encode_sample(&h, &[0.0])).unwrap_err().to_string();
        assert!(e.contains("malformed"), "{e}");
        assert!(e.contains("beyond the last sequence number"), "{e}");
        // the last seq itself is fine for the end-of-stream marker (no steps)
        let h = SampleHeader {
            seq: u64::MAX,
            ..Default::default()
        };
        assert!(decode(&encode_sample(&h, &[])).is_ok());
    }
}
