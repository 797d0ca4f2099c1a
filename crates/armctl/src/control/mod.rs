//! Discrete-time controllers.
//!
//! A controller runs every `period` seconds and sees only the time, the
//! measurements the scenario's sensor provides and the reference: never the
//! plant's true state. Its output torque is held by the simulator until the
//! next sample (zero-order hold).

pub mod baselines;
pub mod braking;
pub mod faftpc;
pub mod fuzzy;
mod zero;

pub use baselines::{
    Afsmc, AfsmcGains, ComputedTorque, CtcGains, PdController, PdGains, PidController, PidGains,
    SlidingMode, SmcGains, VelocityChoice,
};
pub use faftpc::{Faftpc, FaftpcParameters};
pub use zero::ZeroTorque;

use crate::{joint_zeros, JointDim, JointStorage, JointVector, U2};
use nalgebra::DefaultAllocator;

/// What the sensor delivers at a sample.
#[derive(Debug, Clone, PartialEq)]
pub struct Measurement<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    /// Measured joint positions (rad).
    pub q: JointVector<D>,
    /// Measured joint velocities (rad/s), if the sensor provides them.
    pub v: Option<JointVector<D>>,
}

/// The reference at a sample, with analytic derivatives.
#[derive(Debug, Clone, PartialEq)]
pub struct ReferenceSample<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    /// Desired position q_d (rad).
    pub q: JointVector<D>,
    /// Desired velocity (rad/s).
    pub v: JointVector<D>,
    /// Desired acceleration a_d (rad/s^2).
    pub a: JointVector<D>,
    /// Desired jerk (rad/s^3).
    pub jerk: JointVector<D>,
}

impl<D: JointDim> ReferenceSample<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// Zero position, velocity, acceleration and jerk for `joints` joints.
    pub fn zeros(joints: D) -> Self {
        Self {
            q: joint_zeros(joints),
            v: joint_zeros(joints),
            a: joint_zeros(joints),
            jerk: joint_zeros(joints),
        }
    }
}

impl Default for ReferenceSample<U2> {
    fn default() -> Self {
        Self::zeros(U2)
    }
}

/// A controller's output at one sample: the torque and what it knows.
#[derive(Debug, Clone, PartialEq)]
pub struct ControlOutput<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    /// Commanded joint torque (N m), before actuator saturation.
    pub tau: JointVector<D>,
    /// The velocity the controller used, if it estimates one (rad/s).
    pub velocity_estimate: Option<JointVector<D>>,
    /// The controller's estimate of the friction torque (N m).
    pub friction_estimate: Option<JointVector<D>>,
}

impl<D: JointDim> ControlOutput<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// An output carrying a torque only.
    pub fn torque(tau: JointVector<D>) -> Self {
        Self {
            tau,
            velocity_estimate: None,
            friction_estimate: None,
        }
    }
}

/// A discrete-time joint-torque controller for an arm of `D` joints.
pub trait Controller<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    /// Short name of the controller kind.
    fn name(&self) -> &'static str;
    /// Sampling period (s).
    fn period(&self) -> f64;
    /// One update at time `t` (s), its output returned by value: on the
    /// two-link arm the crate's controllers allocate nothing here; on a
    /// chain (`Dyn`) the output's vectors are new each call. A real-time
    /// loop on any arm calls [`Self::update_into`] instead.
    fn update(
        &mut self,
        t: f64,
        measurement: &Measurement<D>,
        reference: &ReferenceSample<D>,
    ) -> ControlOutput<D>;
    /// [`Self::update`] into an output kept by the caller, reusing its
    /// vectors: the real-time way, and the simulation loop's. Every
    /// controller of this crate allocates nothing here after the first
    /// update (which sizes the output's estimates), on any arm
    /// (docs/MODEL.md, "Controllers", real-time contract). The default, for a
    /// controller written elsewhere, moves its `update` into `out`.
    fn update_into(
        &mut self,
        t: f64,
        measurement: &Measurement<D>,
        reference: &ReferenceSample<D>,
        out: &mut ControlOutput<D>,
    ) {
        *out = self.update(t, measurement, reference);
    }
    /// The prescribed performance bound sigma(t) (rad, paper Eq. 23) in force
    /// at the last update, for a controller that holds the tracking error
    /// inside one (the FAFTPC); None for the others, and before the first
    /// update. The trace logs it as `sigma`.
    fn performance_bound(&self) -> Option<f64> {
        None
    }
    /// Whether the last update returned the last finite torque in place of
    /// its law's: the law's torque was not finite, or the measurement was
    /// not (docs/MODEL.md, "Controllers"). A real-time loop may go on with
    /// the held torque; the simulation stops the run there as the
    /// controller's divergence (docs/MODEL.md, "Divergence"), so that a law
    /// that breaks down is not logged as a run at the held torque. False
    /// for a controller that never holds (the default).
    fn torque_held(&self) -> bool {
        false
    }
    /// Returns to the state right after construction.
    fn reset(&mut self);
    /// A copy of the controller with its current state.
    fn clone_box(&self) -> Box<dyn Controller<D>>;
}

impl<D: JointDim> Clone for Box<dyn Controller<D>>
where
    DefaultAllocator: JointStorage<D>,
{
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// `dst = src`, reusing `dst`'s storage where it has the length.
#[inline]
pub(crate) fn assign<D: JointDim>(dst: &mut JointVector<D>, src: &JointVector<D>)
where
    DefaultAllocator: JointStorage<D>,
{
    if dst.len() == src.len() {
        dst.copy_from(src);
    } else {
        *dst = src.clone();
    }
}

/// `slot = Some(value)`, reusing the vector already in `slot`.
#[inline]
pub(crate) fn assign_some<D: JointDim>(slot: &mut Option<JointVector<D>>, value: &JointVector<D>)
where
    DefaultAllocator: JointStorage<D>,
{
    match slot {
        Some(x) => assign(x, value),
        None => *slot = Some(value.clone()),
    }
}

impl<D: JointDim> ControlOutput<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// A zero torque for `joints` joints, no estimates: the output an
    /// update fills in.
    #[inline]
    pub fn zeros(joints: D) -> Self {
        Self::torque(joint_zeros(joints))
    }

    /// Sets this output to carry `tau` only (the estimates dropped).
    #[inline]
    pub(crate) fn set_torque_only(&mut self, tau: &JointVector<D>) {
        assign(&mut self.tau, tau);
        self.velocity_estimate = None;
        self.friction_estimate = None;
    }
}

/// Holds the last finite torque: what every controller returns when a
/// measurement is not finite (no state is changed), and what replaces a
/// non-finite torque. Starts at zero.
#[derive(Debug, Clone, PartialEq)]
pub struct HoldLast<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    last: JointVector<D>,
    /// Whether the last torque passed was not finite (so it was held).
    held: bool,
}

impl<D: JointDim> HoldLast<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// Zero torque on `joints` joints.
    pub fn new(joints: D) -> Self {
        Self {
            last: joint_zeros(joints),
            held: false,
        }
    }

    /// Whether the measurement can be used.
    #[inline]
    pub fn usable(m: &Measurement<D>) -> bool {
        m.q.iter().all(|x| x.is_finite())
            && m.v
                .as_ref()
                .map(|v| v.iter().all(|x| x.is_finite()))
                .unwrap_or(true)
    }

    /// The last finite torque.
    #[inline]
    pub fn last(&self) -> JointVector<D> {
        self.last.clone()
    }

    /// Whether the last torque given to [`Self::pass`] (or held for a
    /// non-finite measurement, [`Self::hold`]) was replaced by the last
    /// finite one.
    #[inline]
    pub fn held(&self) -> bool {
        self.held
    }

    /// Returns the last finite torque for an update whose measurement
    /// cannot be used (and remembers that it was held).
    #[inline]
    pub fn hold(&mut self) -> &JointVector<D> {
        self.held = true;
        &self.last
    }

    /// Passes a finite torque (and remembers it), else the last one.
    #[inline]
    pub fn pass(&mut self, tau: JointVector<D>) -> JointVector<D> {
        self.held = !tau.iter().all(|x| x.is_finite());
        if !self.held {
            self.last = tau;
        }
        self.last.clone()
    }

    /// [`Self::pass`] into `out`: remembers `tau` if it is finite, and
    /// writes the last finite torque into `out`.
    #[inline]
    pub(crate) fn pass_into(&mut self, tau: &JointVector<D>, out: &mut JointVector<D>) {
        self.held = !tau.iter().all(|x| x.is_finite());
        if !self.held {
            self.last.copy_from(tau);
        }
        assign(out, &self.last);
    }

    /// Back to zero, nothing held.
    pub fn reset(&mut self) {
        self.last.fill(0.0);
        self.held = false;
    }
}
