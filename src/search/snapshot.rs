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

/// Serde helpers for `f64` values that may be ±inf or NaN: finite values as JSON numbers,
/// others as `"inf"`, `"-inf"`, `"NaN"`. Use as `#[serde(with = "nonfinite::vec")]` etc.
pub mod nonfinite {
    use serde::de::{self, Visitor};
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// One float, lossless through JSON.
    #[derive(Clone, Copy, Debug, PartialEq)]
    pub struct Float(pub f64);

    impl Serialize for Float {
        fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
            let x = self.0;
            if x.is_finite() {
                s.serialize_f64(x)
            } else if x.is_nan() {
                s.serialize_str("NaN")
            } else if x > 0.0 {
                s.serialize_str("inf")
            } else {
                s.serialize_str("-inf")
            }
        }
    }

    struct FloatVisitor;

    impl Visitor<'_> for FloatVisitor {
        type Value = Float;
        fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
            f.write_str("a number or one of \"inf\", \"-inf\", \"NaN\"")
        }
        fn visit_f64<E: de::Error>(self, v: f64) -> Result<Float, E> {
            Ok(Float(v))
        }
        fn visit_i64<E: de::Error>(self, v: i64) -> Result<Float, E> {
            Ok(Float(v as f64))
        }
        fn visit_u64<E: de::Error>(self, v: u64) -> Result<Float, E> {
            Ok(Float(v as f64))
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<Float, E> {
            match v {
                "inf" => Ok(Float(f64::INFINITY)),
                "-inf" => Ok(Float(f64::NEG_INFINITY)),
                "NaN" => Ok(Float(f64::NAN)),
                _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
            }
        }
    }

    impl<'de> Deserialize<'de> for Float {
        fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Float, D::Error> {
            d.deserialize_any(FloatVisitor)
        }
    }

    /// `f64`.
    pub mod scalar {
        use super::*;
        pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
            Float(*x).serialize(s)
        }
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
            Float::deserialize(d).map(|f| f.0)
        }
    }

    /// `Vec<f64>`.
    pub mod vec {
        use super::*;
        pub fn serialize<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
            s.collect_seq(v.iter().map(|&x| Float(x)))
        }
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
            Vec::<Float>::deserialize(d).map(|v| v.into_iter().map(|f| f.0).collect())
        }
    }

    /// `Vec<Vec<f64>>`.
    pub mod vec2 {
        use super::*;
        pub fn serialize<S: Serializer>(v: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
            s.collect_seq(
                v.iter()
                    .map(|row| row.iter().map(|&x| Float(x)).collect::<Vec<_>>()),
            )
        }
        pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
            Vec::<Vec<Float>>::deserialize(d).map(|v| {
                v.into_iter()
                    .map(|r| r.into_iter().map(|f| f.0).collect())
                    .collect()
            })
        }
    }
}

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
