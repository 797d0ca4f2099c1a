//! # armctl
//!
//! Simulation of robot manipulators with nonlinear (LuGre) joint friction,
//! and the tracking controllers designed for them, starting with the
//! controller of "Fuzzy Adaptive Finite-Time Prescribed Control for Robotic
//! Manipulator". `docs/MODEL.md` in the repository states every equation as
//! implemented, with the paper's equation numbers.
//!
//! Layering: each module uses only modules listed below it (`error` and
//! the crate-root types [`Vector2`], [`Matrix2`] are used throughout; no
//! module, tests included, imports one above it):
//!
//! - [`scenario`]: assembles a [`sim::Simulation`] from a TOML file (the
//!   only module that knows about files and their fields); uses `sim`,
//!   `control`, `estimation`, `friction`, `plant`, `performance`;
//! - [`metrics`]: the numbers computed from a trace; uses `sim` (the
//!   trace) and `performance` (the bound every controller is scored
//!   against);
//! - [`sim`]: the sampled-data loop, its sensor, actuator, reference and
//!   trace; uses `control`, `friction`, `integrate`, `plant`, `elementary`;
//! - [`control`]: discrete-time controllers with an explicit period, which
//!   see time, measurements and the reference only; uses `estimation`,
//!   `performance`, `plant`, `shaping`;
//! - [`estimation`]: observers from sampled positions; uses `plant`,
//!   `shaping`;
//! - [`plant`], [`friction`], [`integrate`], [`performance`]: the
//!   continuous-time arms (the two-link closed form, serial chains from
//!   URDF), joint friction, the ODE solver, and the
//!   prescribed performance functions sigma(t); `plant` uses `elementary`,
//!   `friction` uses `elementary` and `shaping`, the other two nothing;
//! - [`shaping`], [`elementary`], [`error`]: nonlinear primitives (fal,
//!   sig^r, saturation), the elementary functions of the hot paths, and the
//!   error type; they use nothing in the crate.
//!
//! ```
//! use armctl::scenario::Scenario;
//! let text = "duration = 0.1\n[controller]\nkind = \"pd\"\n";
//! let scenario = Scenario::from_toml_str(text, "inline.toml").unwrap();
//! let run = scenario.simulate().unwrap();
//! assert!(run.completed());
//! assert_eq!(run.trace.len(), 101); // one row per 1 ms sample, t = 0 included
//! ```

#![warn(missing_docs)]

pub mod control;
pub mod elementary;
pub mod error;
pub mod estimation;
pub mod friction;
pub mod integrate;
mod joints;
pub mod metrics;
pub mod performance;
pub mod plant;
pub mod scenario;
pub mod shaping;
pub mod sim;

pub use error::{Error, Result};

/// Two-vector of joint quantities (rad, rad/s, N m, ...).
pub type Vector2 = nalgebra::Vector2<f64>;
/// 2x2 matrix of joint-space quantities.
pub type Matrix2 = nalgebra::Matrix2<f64>;
