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
pub mod input;
pub mod integrate;
pub mod joints;
pub mod metrics;
pub mod optimize;
pub mod performance;
pub mod plant;
pub mod scenario;
pub mod shaping;
pub mod sim;

pub use error::{Error, Result};

/// Two-vector of joint quantities (rad, rad/s, N m, ...): the joint
/// vector of the two-link arm ([`JointVector<U2>`]).
pub type Vector2 = nalgebra::Vector2<f64>;
/// 2x2 matrix of joint-space quantities ([`JointMatrix<U2>`]).
pub type Matrix2 = nalgebra::Matrix2<f64>;

pub use nalgebra::{Dyn, U2};

/// A vector of one value per joint (rad, rad/s, N m, ...): on the stack
/// for the two-link arm (`D = U2`), on the heap for a chain read at run
/// time (`D = Dyn`).
pub type JointVector<D> = nalgebra::OVector<f64, D>;
/// An n x n matrix of joint-space quantities (kg m^2, N m s, ...).
pub type JointMatrix<D> = nalgebra::OMatrix<f64, D, D>;

/// The number of joints of an arm as a type: [`U2`](type@crate::U2) for the two-link arm
/// in closed form (everything on the stack, the loops unrolled) and
/// [`Dyn`] for a chain whose joint count is known at run time. Every
/// controller, observer and loop is written once, generic over it.
pub trait JointDim: nalgebra::Dim + Copy + Send + Sync + std::fmt::Debug + 'static {
    /// The dimension of the plant's state for this many joints: positions,
    /// velocities and bristle deflections (3 n) and the two work
    /// integrals (see [`sim::PlantState`]).
    type State: nalgebra::Dim + Copy + Send + Sync + std::fmt::Debug + 'static;
    /// The state's dimension value.
    fn state(self) -> Self::State;
}

impl JointDim for U2 {
    type State = nalgebra::U8;
    #[inline]
    fn state(self) -> nalgebra::U8 {
        nalgebra::U8
    }
}

impl JointDim for Dyn {
    type State = Dyn;
    #[inline]
    fn state(self) -> Dyn {
        Dyn(3 * self.0 + 2)
    }
}

/// Storage for the vectors and matrices of `D` joints: a bound written
/// once (`where DefaultAllocator: JointStorage<D>`) that brings nalgebra's
/// allocators for joint vectors, joint matrices and plant states.
pub trait JointStorage<D: JointDim>:
    nalgebra::allocator::Allocator<D>
    + nalgebra::allocator::Allocator<D, D>
    + nalgebra::allocator::Allocator<D::State>
{
}

impl<D: JointDim, A> JointStorage<D> for A where
    A: nalgebra::allocator::Allocator<D>
        + nalgebra::allocator::Allocator<D, D>
        + nalgebra::allocator::Allocator<D::State>
{
}

/// A joint vector of `n` zeros.
#[inline]
pub fn joint_zeros<D: JointDim>(n: D) -> JointVector<D>
where
    nalgebra::DefaultAllocator: JointStorage<D>,
{
    JointVector::<D>::zeros_generic(n, nalgebra::U1)
}
