//! The wire format of a stream: what lies in shared memory for one step and for one episode.
//!
//! Every sample on a stream is an iceoryx2 slice payload `[f64]` with a fixed `#[repr(C)]`
//! user header, [`SampleHeader`]. The payload holds `n_steps` consecutive steps of one episode,
//! row-major, each row `width = ds + da + q` values laid out as
//!
//! ```text
//! | state s_t (ds) | action a_t (da; a discrete index is one value) | features φ(s_t, a_t) (q) |
//! ```
//!
//! Two shapes use this one layout:
//! - a **step sample** (`n_steps = 1`): one step, the end-of-episode flag set on the last step;
//! - an **episode sample** (`step = 0`, `n_steps = len`, end-of-episode set): a slice of all the
//!   steps of an episode in one message.
//!
//! Step `i` of a sample has the sequence number `seq + i` and the step index `step + i`, so a
//! sequence number names one step of the stream whatever the shape. A sample with
//! `n_steps = 0` and [`END_OF_STREAM`] tells that the producer has published everything; its
//! `seq` is the sequence number the next step would have had.
//!
//! The producer writes each value once, directly into loaned shared memory; the consumer reads
//! it in place (see [`crate::transport::publisher`] and [`crate::transport::reassembly`]).

use iceoryx2::prelude::ZeroCopySend;

use crate::error::{Error, Result};

/// Flag: this sample's last step is the last step of its episode.
pub const END_OF_EPISODE: u32 = 1;
/// Flag: the producer has published everything (`n_steps = 0`).
pub const END_OF_STREAM: u32 = 2;
/// Bytes available for an episode label (UTF-8, zero padded).
pub const LABEL_BYTES: usize = 32;

/// The fixed part of every sample on a stream (the iceoryx2 user header).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, ZeroCopySend)]
#[type_name("regimewatch::SampleHeader/1")]
pub struct SampleHeader {
    /// [`stream_id`] of the service name: a sample on the wrong service is caught.
    pub stream_id: u64,
    /// Sequence number of the first step of this sample (0-based over the whole stream).
    pub seq: u64,
    /// Index of the episode these steps belong to, in the producer's history.
    pub episode: u64,
    /// When the producer wrote this sample: ns since the Unix epoch ([`now_ns`]).
    pub source_ts_ns: u64,
    /// Step index of the first step within its episode.
    pub step: u32,
    /// Number of steps in the payload.
    pub n_steps: u32,
    /// [`END_OF_EPISODE`], [`END_OF_STREAM`].
    pub flags: u32,
    /// Values per step (ds + da + q), checked against the stream's declaration.
    pub width: u32,
    /// The episode's label (e.g. its year), UTF-8, zero padded.
    pub label: [u8; LABEL_BYTES],
}

impl SampleHeader {
    /// True when the last step of this sample ends its episode.
    pub fn ends_episode(&self) -> bool {
        self.flags & END_OF_EPISODE != 0
    }

    /// True for the end-of-stream marker.
    pub fn ends_stream(&self) -> bool {
        self.flags & END_OF_STREAM != 0
    }

    /// The label as text (invalid UTF-8 is replaced, never trusted).
    pub fn label(&self) -> String {
        let end = self
            .label
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(LABEL_BYTES);
        String::from_utf8_lossy(&self.label[..end]).into_owned()
    }
}

/// The iceoryx2 type name of [`SampleHeader`] (what `#[type_name]` declares): a producer in
/// another language declares its header under this name, with [`HEADER_SIZE`] bytes aligned to
/// [`HEADER_ALIGN`].
pub fn header_type_name() -> &'static str {
    // SAFETY: `type_name` is unsafe to implement (the implementer vouches for the layout), not
    // to call: it only returns the declared name.
    unsafe { <SampleHeader as ZeroCopySend>::type_name() }
}

/// Size of [`SampleHeader`] in bytes (4 × u64, 4 × u32, the label).
pub const HEADER_SIZE: usize = std::mem::size_of::<SampleHeader>();
/// Alignment of [`SampleHeader`].
pub const HEADER_ALIGN: usize = std::mem::align_of::<SampleHeader>();

/// Encodes an episode label into the fixed header field; a label that does not fit is an error
/// (never silently truncated).
pub fn encode_label(label: &str) -> Result<[u8; LABEL_BYTES]> {
    let bytes = label.as_bytes();
    if bytes.len() > LABEL_BYTES || bytes.contains(&0) {
        return Err(Error::Invalid(format!(
            "episode label {label:?} is {} bytes; the stream header holds labels of at most {LABEL_BYTES} bytes without NUL",
            bytes.len()
        )));
    }
    let mut out = [0u8; LABEL_BYTES];
    out[..bytes.len()].copy_from_slice(bytes);
    Ok(out)
}

/// The stream id of a service name: 64-bit FNV-1a of its bytes.
pub fn stream_id(service: &str) -> u64 {
    fnv1a(0xcbf2_9ce4_8422_2325, service.as_bytes())
}

/// FNV-1a over bytes, continuing from `hash`.
pub(crate) fn fnv1a(mut hash: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        hash ^= u64::from(b);
        hash = hash.wrapping_mul(0x0000_0100_0000_01b3);
    }
    hash
}

/// Wall-clock time in ns since the Unix epoch: the clock every process on the machine shares,
/// used for source timestamps and cross-process latency.
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_nanos() as u64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_round_trip_and_overlong_labels_are_rejected() {
        let mut h = SampleHeader {
            label: encode_label("1957").unwrap(),
            ..Default::default()
        };
        assert_eq!(h.label(), "1957");
        h.label = encode_label(&"x".repeat(LABEL_BYTES)).unwrap();
        assert_eq!(h.label().len(), LABEL_BYTES);
        let err = encode_label(&"x".repeat(LABEL_BYTES + 1)).unwrap_err();
        assert!(err.to_string().contains("at most 32 bytes"), "{err}");
    }

    #[test]
    fn the_header_layout_is_what_other_languages_declare() {
        // examples/python/feed.py declares exactly this (a ctypes.Structure of 80 bytes)
        assert_eq!(header_type_name(), "regimewatch::SampleHeader/1");
        assert_eq!((HEADER_SIZE, HEADER_ALIGN), (80, 8));
        // and computes the stream id with the same FNV-1a (value computed in Python)
        assert_eq!(stream_id("como"), 0x0bcd_1191_195f_cbc3);
    }

    #[test]
    fn stream_ids_differ_between_services() {
        assert_ne!(stream_id("a/b"), stream_id("a/c"));
        assert_eq!(stream_id("como"), stream_id("como"));
    }
}
