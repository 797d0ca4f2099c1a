//! Discrete-time controllers.
//!
//! A controller runs every `period` seconds and sees only the time, the
//! measurements the scenario's sensor provides and the reference: never the
//! plant's true state. Its output torque is held by the simulator until the
//! next sample (zero-order hold).

pub mod baselines;
pub mod faftpc;
pub mod fuzzy;
mod zero;

pub use baselines::{
    Afsmc, AfsmcGains, ComputedTorque, CtcGains, PdController, PdGains, PidController, PidGains,
    SlidingMode, SmcGains, VelocityChoice,
};
pub use faftpc::{Faftpc, FaftpcParameters};
pub use zero::ZeroTorque;

use crate::Vector2;

/// What the sensor delivers at a sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Measurement {
    /// Measured joint positions (rad).
    pub q: Vector2,
    /// Measured joint velocities (rad/s), if the sensor provides them.
    pub v: Option<Vector2>,
}

/// The reference at a sample, with analytic derivatives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ReferenceSample {
    /// Desired position q_d (rad).
    pub q: Vector2,
    /// Desired velocity (rad/s).
    pub v: Vector2,
    /// Desired acceleration a_d (rad/s^2).
    pub a: Vector2,
    /// Desired jerk (rad/s^3).
    pub jerk: Vector2,
}

/// A controller's output at one sample: the torque and what it knows.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Commanded joint torque (N m), before actuator saturation.
    pub tau: Vector2,
    /// The velocity the controller used, if it estimates one (rad/s).
    pub velocity_estimate: Option<Vector2>,
    /// The controller's estimate of the friction torque (N m).
    pub friction_estimate: Option<Vector2>,
}

impl ControlOutput {
    /// An output carrying a torque only.
    pub fn torque(tau: Vector2) -> Self {
        Self {
            tau,
            velocity_estimate: None,
            friction_estimate: None,
        }
    }
}

/// A discrete-time joint-torque controller.
pub trait Controller: Send {
    /// Short name of the controller kind.
    fn name(&self) -> &'static str;
    /// Sampling period (s).
    fn period(&self) -> f64;
    /// One update at time `t` (s). Must not allocate.
    fn update(
        &mut self,
        t: f64,
        measurement: &Measurement,
        reference: &ReferenceSample,
    ) -> ControlOutput;
    /// The prescribed performance bound sigma(t) (rad, paper Eq. 23) in force
    /// at the last update, for a controller that holds the tracking error
    /// inside one (the FAFTPC); None for the others, and before the first
    /// update. The trace logs it as `sigma`.
    fn performance_bound(&self) -> Option<f64> {
        None
    }
    /// Returns to the state right after construction.
    fn reset(&mut self);
    /// A copy of the controller with its current state.
    fn clone_box(&self) -> Box<dyn Controller>;
}

impl Clone for Box<dyn Controller> {
    fn clone(&self) -> Self {
        self.clone_box()
    }
}

/// Holds the last finite torque: what every controller returns when a
/// measurement is not finite (no state is changed), and what replaces a
/// non-finite torque. Starts at zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HoldLast {
    last: Vector2,
}

impl HoldLast {
    /// Whether the measurement can be used.
    #[inline]
    pub fn usable(m: &Measurement) -> bool {
        m.q.iter().all(|x| x.is_finite())
            && m.v.map(|v| v.iter().all(|x| x.is_finite())).unwrap_or(true)
    }

    /// The last finite torque.
    #[inline]
    pub fn last(&self) -> Vector2 {
        self.last
    }

    /// Passes a finite torque (and remembers it), else the last one.
    #[inline]
    pub fn pass(&mut self, tau: Vector2) -> Vector2 {
        if tau.iter().all(|x| x.is_finite()) {
            self.last = tau;
        }
        self.last
    }

    /// Back to zero.
    pub fn reset(&mut self) {
        self.last = Vector2::zeros();
    }
}
