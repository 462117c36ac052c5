//! Versioned JSON snapshots, and lossless serde for floats that may be infinite.
//!
//! A snapshot is one JSON object
//! `{"format": "regimewatch-engine-snapshot", "version": 1, "engine": {...}}`. Restoring checks
//! `format` and `version` before reading anything else and fails with a clear error on a
//! mismatch. Finite floats are written as JSON numbers in their shortest round-trip form and
//! parsed back exactly (serde_json's `float_roundtrip` feature); non-finite ones, which JSON has
//! no number for, as the strings `"inf"`, `"-inf"` and `"NaN"` (see [`nonfinite`]).

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// The `format` field of an engine snapshot.
pub const SNAPSHOT_FORMAT: &str = "regimewatch-engine-snapshot";
/// The snapshot layout version this build writes and accepts.
pub const SNAPSHOT_VERSION: u32 = 1;

#[derive(Serialize)]
struct Outer<'a, E> {
    format: &'a str,
    version: u32,
    engine: &'a E,
}

#[derive(Deserialize)]
struct Header {
    format: Option<String>,
    version: Option<u32>,
}

#[derive(Deserialize)]
struct Body<E> {
    engine: E,
}

/// Writes `engine` as a versioned snapshot.
pub fn to_json<E: Serialize>(engine: &E) -> Result<String> {
    serde_json::to_string(&Outer {
        format: SNAPSHOT_FORMAT,
        version: SNAPSHOT_VERSION,
        engine,
    })
    .map_err(|e| Error::Serialize {
        what: "the engine snapshot".into(),
        detail: e.to_string(),
    })
}

/// A refused snapshot: `name` (a file name) and, when not empty, the field at fault.
pub(crate) fn refused(name: &std::path::Path, field: &str, detail: impl Into<String>) -> Error {
    Error::Snapshot {
        what: if field.is_empty() {
            name.display().to_string()
        } else {
            format!("{}, field `{field}`", name.display())
        },
        detail: detail.into(),
    }
}

/// Reads a versioned snapshot written by [`to_json`]; `name` (a file name) is used in errors.
/// A snapshot that does not parse, has another format or version, or whose engine does not
/// deserialize is an [`Error::Snapshot`].
pub fn from_json<E: DeserializeOwned>(name: &std::path::Path, text: &str) -> Result<E> {
    let header: Header = serde_json::from_str(text)
        .map_err(|e| refused(name, "", format!("not a JSON snapshot: {e}")))?;
    match header.format.as_deref() {
        Some(SNAPSHOT_FORMAT) => {}
        other => {
            return Err(refused(
                name,
                "format",
                format!("expected \"{SNAPSHOT_FORMAT}\", found {other:?}"),
            ))
        }
    }
    match header.version {
        Some(SNAPSHOT_VERSION) => {}
        other => {
            return Err(refused(
                name,
                "version",
                format!(
                    "snapshot version {other:?} cannot be restored by this build, which reads \
                     version {SNAPSHOT_VERSION}; replay the history instead"
                ),
            ))
        }
    }
    let body: Body<E> =
        serde_json::from_str(text).map_err(|e| refused(name, "engine", e.to_string()))?;
    Ok(body.engine)
}

/// The serde helpers for `f64` values that may be ±inf or NaN (moved to the base module; this
/// path is kept for one release).
pub use crate::base::nonfinite;

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Probe {
        #[serde(with = "nonfinite::vec")]
        xs: Vec<f64>,
    }

    #[test]
    fn floats_round_trip_bit_for_bit_including_infinities() {
        let xs = vec![
            0.1 + 0.2,
            1e-300,
            -2.5e17,
            f64::INFINITY,
            f64::NEG_INFINITY,
            std::f64::consts::PI,
            5e-324,
        ];
        let probe = Probe { xs };
        let text = to_json(&probe).unwrap();
        let back: Probe = from_json(std::path::Path::new("p"), &text).unwrap();
        let bits = |p: &Probe| p.xs.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&probe));
    }

    #[test]
    fn a_wrong_version_is_refused_with_a_clear_error() {
        let text = r#"{"format":"regimewatch-engine-snapshot","version":99,"engine":{"xs":[]}}"#;
        let err = from_json::<Probe>(std::path::Path::new("snap.json"), text).unwrap_err();
        let msg = err.to_string();
        assert!(
            msg.contains("snap.json, field `version`") && msg.contains("99"),
            "{msg}"
        );
        let text = r#"{"version":1,"engine":{"xs":[]}}"#;
        assert!(from_json::<Probe>(std::path::Path::new("s"), text).is_err());
    }
}
