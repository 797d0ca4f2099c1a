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
    /// A robot description (URDF) could not be read or used.
    #[error("{file}: {message}")]
    Robot {
        /// The file.
        file: String,
        /// What is wrong, naming the joint or link.
        message: String,
    },
    /// A scenario's values failed validation. `message` states it as the
    /// scenario reports it; `cause` keeps the structured reason, so that a
    /// program can tell one rejection from another without reading text.
    #[error("{file}: {message}")]
    ScenarioValidation {
        /// The file (or a label for an in-memory text).
        file: String,
        /// What is wrong, naming the field, the value and what is allowed.
        message: String,
        /// The error the validation met.
        #[source]
        cause: Box<Error>,
    },
    /// The barrier error mode cannot start from an initial error outside the
    /// funnel: |q_d(0) - q(0)| >= sigma(0) on a joint.
    #[error("invalid parameter `plant.q0[{joint}]` = {}: {}", outside_funnel_value(*position, *initial_error), outside_funnel_allowed(*sigma0))]
    OutsideFunnel {
        /// The first joint outside (0-based).
        joint: usize,
        /// Its initial position q(0) (rad), as `plant.q0` gives it.
        position: f64,
        /// Its initial error q_d(0) - q(0) (rad).
        initial_error: f64,
        /// The funnel's initial half-width sigma(0) (rad).
        sigma0: f64,
    },
    /// The integrator could not continue (step size collapsed, non-finite state).
    #[error("integration failed at t = {} s: {reason}", crate::input::number(*t))]
    Integration {
        /// Time at which integration stopped (s).
        t: f64,
        /// Why.
        reason: String,
    },
}

impl Error {
    /// Shorthand for [`Error::InvalidParameter`]; the field is echoed as
    /// [`crate::input::echo`] shortens it (80 characters at most, then the
    /// length) and the value as [`crate::input::Shown`] writes it (a number
    /// in [`crate::input::number`]'s shortest round-trip form, 1e300 not
    /// 301 digits; text shortened), so no message grows with the input.
    pub fn invalid(
        field: impl Into<String>,
        value: impl crate::input::Shown,
        allowed: impl Into<String>,
    ) -> Self {
        Error::InvalidParameter {
            field: crate::input::echo(&field.into()),
            value: value.shown(),
            allowed: allowed.into(),
        }
    }

    /// The same error with its field named from an enclosing table:
    /// `within("controller")` turns field `k1` into `controller.k1`. The one
    /// way a field's full dotted key is formed: every validator names its
    /// fields relative to its own parameters, and whoever holds them in a
    /// larger structure (a scenario section) adds the prefix.
    pub fn within(self, prefix: &str) -> Self {
        match self {
            Error::InvalidParameter {
                field,
                value,
                allowed,
            } => Error::InvalidParameter {
                field: if field.starts_with('[') {
                    format!("{prefix}{field}")
                } else {
                    format!("{prefix}.{field}")
                },
                value,
                allowed,
            },
            other => other,
        }
    }

    /// Whether the error is the user's input (exit code 2 in the CLI).
    pub fn is_bad_input(&self) -> bool {
        matches!(
            self,
            Error::InvalidParameter { .. }
                | Error::Scenario { .. }
                | Error::ScenarioValidation { .. }
                | Error::OutsideFunnel { .. }
                | Error::Robot { .. }
        )
    }

    /// The field, value and allowed range of an error about one parameter's
    /// value, as [`Error::InvalidParameter`] names them; `None` for others.
    pub(crate) fn parameter_parts(&self) -> Option<(String, String, String)> {
        match self {
            Error::InvalidParameter {
                field,
                value,
                allowed,
            } => Some((field.clone(), value.clone(), allowed.clone())),
            Error::OutsideFunnel {
                joint,
                position,
                initial_error,
                sigma0,
            } => Some((
                format!("plant.q0[{joint}]"),
                outside_funnel_value(*position, *initial_error),
                outside_funnel_allowed(*sigma0),
            )),
            _ => None,
        }
    }

    /// This error as one of the file `file` when it is about a parameter's
    /// value ([`Error::InvalidParameter`], reported as
    /// [`Self::scenario_message`] says); any other error unchanged.
    pub(crate) fn in_file(self, file: &str) -> Self {
        match self {
            Error::InvalidParameter { .. } => Error::Scenario {
                file: file.to_string(),
                message: self.scenario_message(),
            },
            other => other,
        }
    }

    /// How a scenario file reports this error: "invalid value for `field`:
    /// value (allowed)" for a parameter's value, else the error's own text.
    pub(crate) fn scenario_message(&self) -> String {
        match self.parameter_parts() {
            Some((field, value, allowed)) => {
                format!("invalid value for `{field}`: {value} ({allowed})")
            }
            None => self.to_string(),
        }
    }
}

/// The value [`Error::OutsideFunnel`] reports for `plant.q0[i]`.
fn outside_funnel_value(position: f64, initial_error: f64) -> String {
    format!(
        "{} (initial error q_d(0) - q0 = {} rad)",
        crate::input::number(position),
        crate::input::fixed(initial_error, 4)
    )
}

/// What [`Error::OutsideFunnel`] says is allowed, and what to do instead.
fn outside_funnel_allowed(sigma0: f64) -> String {
    format!(
        "controller.error_mode = \"barrier\" needs |q_d(0) - q0| < sigma(0) = {} rad on every joint; use error_mode = \"scaled\" or a larger performance.sigma0",
        crate::input::fixed(sigma0, 4)
    )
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
