//! The reporting crate's one error type.

use thiserror::Error;

/// Everything that can go wrong while running a batch or writing its files.
#[derive(Debug, Error)]
pub enum Error {
    /// The library refused the input or the run (bad input, integration failure).
    #[error(transparent)]
    Core(#[from] armctl::Error),
    /// An input this crate reads itself (a shard of a sweep) is not valid.
    #[error("{file}: {message}")]
    Input {
        /// The file or command concerned.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// Reading or writing a file failed.
    #[error("{path}: {source}")]
    Io {
        /// The file concerned.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
    /// Plotting failed.
    #[error("plot {path}: {message}")]
    Plot {
        /// The file concerned.
        path: String,
        /// What failed.
        message: String,
    },
}

impl Error {
    /// Shorthand for a bad-input error ([`armctl::Error::InvalidParameter`]).
    pub fn invalid(
        field: impl Into<String>,
        value: impl armctl::input::Shown,
        allowed: impl Into<String>,
    ) -> Self {
        Error::Core(armctl::Error::invalid(field, value, allowed))
    }

    /// Whether the error is the user's input (exit code 2 in the CLI).
    pub fn is_bad_input(&self) -> bool {
        match self {
            Error::Core(e) => e.is_bad_input(),
            Error::Input { .. } => true,
            _ => false,
        }
    }
}

/// Result with the reporting crate's [`Error`](enum@Error).
pub type Result<T> = std::result::Result<T, Error>;
