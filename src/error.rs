//! The crate's error type.
//!
//! Every error that reaches a user names *where* (file, row, column or field) and *what was
//! expected*. Library functions return [`Result`]; nothing on a user path panics.

use std::path::{Path, PathBuf};

/// Everything that can go wrong in regimewatch.
#[derive(Debug, thiserror::Error)]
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
    /// Arguments or settings that do not fit together.
    #[error("invalid argument: {0}")]
    Invalid(String),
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
