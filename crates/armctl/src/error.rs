//! The library's one error type.

use thiserror::Error;

/// Everything that can go wrong in the library.
#[derive(Debug, Error)]
pub enum Error {
    /// A parameter set violates a documented condition.
    #[error("invalid parameter `{field}` = {value}: {allowed}")]
    InvalidParameter {
        /// The parameter's name (dotted path where it comes from a scenario).
        field: String,
        /// The offending value, as written.
        value: String,
        /// What is allowed.
        allowed: String,
    },
    /// A scenario file could not be read or understood.
    #[error("{file}: {message}")]
    Scenario {
        /// The file (or a label for an in-memory text).
        file: String,
        /// What is wrong, naming the field, the value and what is allowed.
        message: String,
    },
    /// The integrator could not continue (step size collapsed, non-finite state).
    #[error("integration failed at t = {t} s: {reason}")]
    Integration {
        /// Time at which integration stopped (s).
        t: f64,
        /// Why.
        reason: String,
    },
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`].
    pub fn invalid(
        field: impl Into<String>,
        value: impl ToString,
        allowed: impl Into<String>,
    ) -> Self {
        Error::InvalidParameter {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }

    /// Whether the error is the user's input (exit code 2 in the CLI).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            Error::InvalidParameter { .. } | Error::Scenario { .. }
        )
    }
}

/// Result with the library's [`Error`](enum@Error).
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that `value` is finite and `> 0`.
pub(crate) fn require_positive(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field, value, "must be a finite number > 0"))
    }
}

/// Checks that `value` is finite and `>= 0`.
pub(crate) fn require_nonnegative(field: &str, value: f64) -> Result<()> {
    if value.is_finite() && value >= 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(field, value, "must be a finite number >= 0"))
    }
}

/// Checks that `value` is finite.
pub(crate) fn require_finite(field: &str, value: f64) -> Result<()> {
    if value.is_finite() {
        Ok(())
    } else {
        Err(Error::invalid(field, value, "must be a finite number"))
    }
}
