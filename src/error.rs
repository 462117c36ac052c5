//! The crate's error type.
//!
//! Every error that reaches a user names *where* (file, row, column or field) and *what was
//! expected*. Library functions return [`Result`]; nothing on a user path panics.

use std::path::{Path, PathBuf};

/// Everything that can go wrong in regimewatch.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Malformed input data: `path` names the file (or stream), `location` the row/column/field
    /// (may be empty when the whole file is at fault), `detail` what was found and expected.
    #[error("{}{}: {detail}", path.display(), if location.is_empty() { String::new() } else { format!(", {location}") })]
    Input {
        path: PathBuf,
        location: String,
        detail: String,
    },
    /// An I/O failure, with what was being done. The OS message is part of the text (and
    /// deliberately not a `source`, so `{:#}` error chains do not print it twice).
    #[error("{context}: {error}")]
    Io {
        context: String,
        error: std::io::Error,
    },
    /// A setting outside the values it accepts. `name` is the library's name of the setting
    /// (a field of a settings type, e.g. `max_regimes`); front ends map it to their own
    /// spelling (the CLI to its flag).
    #[error("setting {name} = {value}: expected {expected}")]
    Setting {
        name: String,
        value: String,
        expected: String,
    },
    /// Inputs that do not fit together (dimensions that differ, no data, an interval outside the
    /// history, a discrete-action stream given to a continuous-action cost, …).
    #[error("invalid argument: {0}")]
    Invalid(String),
    /// An engine refused to go on because an earlier push failed; restore a snapshot.
    #[error("the engine stopped after an earlier failure ({reason}); restore a snapshot")]
    EngineStopped { reason: String },
    /// A saved state (snapshot, state file) that cannot be used: `what` names it, `detail` says
    /// why (does not parse, another version, made with other settings).
    #[error("{what}: {detail}")]
    Snapshot { what: String, detail: String },
    /// A result could not be serialized (JSON).
    #[error("cannot serialize {what}: {detail}")]
    Serialize { what: String, detail: String },
    /// The math has no answer for these inputs (e.g. a singular covariance under a setting that
    /// cannot regularise it). The message says why and what to change.
    #[error("degenerate problem: {0}")]
    Degenerate(String),
    /// A transport (iceoryx2) failure.
    #[error("transport: {0}")]
    Transport(String),
}

impl Error {
    /// Malformed input at a location of a file.
    pub fn input(
        path: impl AsRef<Path>,
        location: impl Into<String>,
        detail: impl Into<String>,
    ) -> Self {
        Error::Input {
            path: path.as_ref().to_path_buf(),
            location: location.into(),
            detail: detail.into(),
        }
    }

    /// A setting outside its accepted values.
    pub fn setting(
        name: impl Into<String>,
        value: impl std::fmt::Display,
        expected: impl Into<String>,
    ) -> Self {
        Error::Setting {
            name: name.into(),
            value: value.to_string(),
            expected: expected.into(),
        }
    }

    /// An I/O error with context.
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        Error::Io {
            context: context.into(),
            error: source,
        }
    }
}

/// The crate's result type.
pub type Result<T, E = Error> = std::result::Result<T, E>;
