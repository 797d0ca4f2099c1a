//! Generalised-momentum observer of the joint friction (De Luca & Mattone,
//! 2003): it needs the velocity but no acceleration.
//!
//! With p = M(q) v and the Christoffel form of C (Mdot = C + C^T),
//! p' = tau + C^T v - G - F. The observer
//!
//! ```text
//! F_obs = K ( p(0) - p(t) + integral_0^t (tau + C^T v - G - F_obs) dt )
//! ```
//!
//! gives F_obs' = K (F - F_obs): a first-order filter of the true friction
//! with bandwidth K (1/s). Discretised with the rectangle rule on the
//! held torque of the previous period.

use crate::error::{require_positive, Result};
use crate::plant::Plant;
use crate::{joint_zeros, JointDim, JointStorage, JointVector, U2};
use nalgebra::DefaultAllocator;

/// The observer's state.
#[derive(Debug, Clone, PartialEq)]
pub struct MomentumObserver<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    gain: f64,
    period: f64,
    integral: JointVector<D>,
    p0: JointVector<D>,
    estimate: JointVector<D>,
    /// C^T v - G at the previous sample (valid once `started`).
    last_drift: JointVector<D>,
    /// Whether a sample has been taken since construction or reset.
    started: bool,
}

impl<D: JointDim> MomentumObserver<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// For `joints` joints, with bandwidth `gain` (1/s, gain x period < 1
    /// for the discrete filter).
    pub fn new(joints: D, gain: f64, period: f64) -> Result<Self> {
        require_positive("momentum_gain", gain)?;
        require_positive("control_period", period)?;
        if gain * period >= 1.0 {
            return Err(crate::Error::invalid(
                "momentum_gain",
                gain,
                format!(
                    "must be below 1 / control_period = {}",
                    crate::input::number(1.0 / period)
                ),
            ));
        }
        Ok(Self {
            gain,
            period,
            integral: joint_zeros(joints),
            p0: joint_zeros(joints),
            estimate: joint_zeros(joints),
            last_drift: joint_zeros(joints),
            started: false,
        })
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        self.integral.fill(0.0);
        self.p0.fill(0.0);
        self.estimate.fill(0.0);
        self.last_drift.fill(0.0);
        self.started = false;
    }

    /// Takes q and v now and the torque applied since the last sample;
    /// returns the friction estimate now (N m).
    pub fn update<P: Plant<Dof = D>>(
        &mut self,
        model: &P,
        q: &JointVector<D>,
        v: &JointVector<D>,
        tau_prev: &JointVector<D>,
    ) -> JointVector<D> {
        let (p, drift) = model.momentum_terms(q, v);
        self.update_with_terms(p, drift, tau_prev)
    }

    /// [`Self::update`] with `model.momentum_terms(q, v)` already computed.
    pub fn update_with_terms(
        &mut self,
        p: JointVector<D>,
        drift: JointVector<D>,
        tau_prev: &JointVector<D>,
    ) -> JointVector<D> {
        self.update_with_terms_in_place(&p, &drift, tau_prev);
        self.estimate.clone()
    }

    /// [`Self::update_with_terms`] without allocation after the first call
    /// (the controllers' real-time path): the estimate is left in
    /// [`Self::estimate`].
    #[inline]
    pub(crate) fn update_with_terms_in_place(
        &mut self,
        p: &JointVector<D>,
        drift: &JointVector<D>,
        tau_prev: &JointVector<D>,
    ) {
        if self.started {
            // Rectangle rule: the drift at the start of the period,
            // integral += ((tau_prev + drift_prev) - estimate) T.
            for i in 0..p.len() {
                let drive = tau_prev[i] + self.last_drift[i];
                self.integral[i] += (drive - self.estimate[i]) * self.period;
            }
        } else {
            self.p0.copy_from(p);
            self.started = true;
        }
        self.last_drift.copy_from(drift);
        // estimate = ((p0 - p) + integral) K.
        for i in 0..p.len() {
            self.estimate[i] = (self.p0[i] - p[i] + self.integral[i]) * self.gain;
        }
    }

    /// The friction estimate of the last update (N m).
    #[inline]
    pub(crate) fn estimate(&self) -> &JointVector<D> {
        &self.estimate
    }
}
