//! # armctl
//!
//! Simulation of robot manipulators with nonlinear (LuGre) joint friction,
//! and the tracking controllers designed for them, starting with the
//! controller of "Fuzzy Adaptive Finite-Time Prescribed Control for Robotic
//! Manipulator". `docs/MODEL.md` in the repository states every equation as
//! implemented, with the paper's equation numbers.
//!
//! Layering (dependencies point down only):
//!
//! - [`scenario`]: assembles everything from a TOML file (the only module
//!   that knows about files and their fields);
//! - [`sim`], [`metrics`], [`report`]: the sampled-data loop, its trace, the
//!   numbers and plots computed from a trace;
//! - [`control`], [`estimation`]: discrete-time controllers and observers
//!   with an explicit period, which see time, measurements and the
//!   reference only;
//! - [`plant`], [`friction`], [`integrate`]: the continuous-time arm and the
//!   ODE solver;
//! - [`shaping`]: nonlinear primitives (fal, sig^r, saturation) shared by
//!   observers and controllers.
//!
//! ```
//! use armctl::scenario::Scenario;
//! let text = "duration = 0.1\n[controller]\nkind = \"pd\"\n";
//! let scenario = Scenario::from_toml_str(text, "inline.toml").unwrap();
//! let run = scenario.simulate().unwrap();
//! assert!(run.completed());
//! assert_eq!(run.trace.len(), 101); // one row per 1 ms sample, t = 0 included
//! ```

pub mod control;
pub mod elementary;
pub mod error;
pub mod estimation;
pub mod friction;
pub mod integrate;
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
