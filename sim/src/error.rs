//! The simulator's error type: every bad input (scenario file, truth files,
//! logs, sockets) becomes one of these values, never a panic.

use std::path::PathBuf;

/// Anything that can go wrong in the simulator library.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario file is not valid TOML or has an unknown / mistyped field.
    #[error("scenario {file}: {message}")]
    ScenarioParse { file: PathBuf, message: String },
    /// A field parsed but its value is unusable.
    #[error("scenario {file}: field `{field}`: {reason}")]
    ScenarioInvalid {
        file: PathBuf,
        field: String,
        reason: String,
    },
    /// A sensor value does not fit the DBC signal that must carry it.
    #[error("{what} at t = {t_run_s:.6} s does not fit the DBC signal: {reason}")]
    OutOfRange {
        what: &'static str,
        t_run_s: f64,
        reason: String,
    },
    /// The built-in DBC lacks a message or signal the simulator needs.
    #[error("dbc: {0}")]
    Dbc(String),
    /// Truth files are missing, malformed or inconsistent with each other.
    #[error("truth {path}: {reason}")]
    Truth { path: PathBuf, reason: String },
    /// A gateway state file is missing, corrupt or out of range.
    #[error("{0}")]
    State(String),
    /// A candump log line could not be read.
    #[error("log {path} line {line}: {reason}")]
    Log {
        path: PathBuf,
        line: usize,
        reason: String,
    },
    // The I/O error is part of the message, not a `source`: a caller
    // printing the chain (`{:#}`) would show it twice.
    #[error("{context}: {error}")]
    Io {
        context: String,
        error: std::io::Error,
    },
}

impl SimError {
    /// An I/O error with a sentence saying what was being done.
    pub fn io(context: impl Into<String>, source: std::io::Error) -> Self {
        SimError::Io {
            context: context.into(),
            error: source,
        }
    }
}
