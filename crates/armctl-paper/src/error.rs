//! The paper application's one error type.

/// Everything that can stop the reproduction.
///
/// Its own enum rather than [`armctl_report::Error`]: the reproduction meets
/// errors of both crates it uses, and that one's variants (a sweep's shard,
/// a plot) are the reporting crate's, not this crate's.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The library refused a scenario (an embedded file, a run's changes).
    #[error(transparent)]
    Core(#[from] armctl::Error),
    /// Writing a run's files, a figure or a comparison failed.
    #[error(transparent)]
    Report(#[from] armctl_report::Error),
    /// Writing a trace as CSV failed.
    #[error("{path}: {source}")]
    Io {
        /// The run's directory.
        path: String,
        /// The underlying error.
        source: std::io::Error,
    },
}

/// Result with the paper application's [`Error`].
pub type Result<T> = std::result::Result<T, Error>;
