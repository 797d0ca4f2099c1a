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
use crate::Vector2;

/// The observer's state.
#[derive(Debug, Clone, PartialEq)]
pub struct MomentumObserver {
    gain: f64,
    period: f64,
    integral: Vector2,
    p0: Vector2,
    estimate: Vector2,
    /// C^T v - G at the previous sample (None before the first).
    last_drift: Option<Vector2>,
}

impl MomentumObserver {
    /// With bandwidth `gain` (1/s, gain x period < 1 for the discrete filter).
    pub fn new(gain: f64, period: f64) -> Result<Self> {
        require_positive("momentum_gain", gain)?;
        require_positive("control_period", period)?;
        if gain * period >= 1.0 {
            return Err(crate::Error::invalid(
                "momentum_gain",
                gain,
                format!("must be below 1 / control_period = {}", 1.0 / period),
            ));
        }
        Ok(Self {
            gain,
            period,
            integral: Vector2::zeros(),
            p0: Vector2::zeros(),
            estimate: Vector2::zeros(),
            last_drift: None,
        })
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        self.integral = Vector2::zeros();
        self.p0 = Vector2::zeros();
        self.estimate = Vector2::zeros();
        self.last_drift = None;
    }

    /// Takes q and v now and the torque applied since the last sample;
    /// returns the friction estimate now (N m).
    pub fn update<P: Plant>(
        &mut self,
        model: &P,
        q: &Vector2,
        v: &Vector2,
        tau_prev: &Vector2,
    ) -> Vector2 {
        let (p, drift) = model.momentum_terms(q, v);
        self.update_with_terms(p, drift, tau_prev)
    }

    /// [`Self::update`] with `model.momentum_terms(q, v)` already computed.
    pub fn update_with_terms(&mut self, p: Vector2, drift: Vector2, tau_prev: &Vector2) -> Vector2 {
        match self.last_drift {
            None => self.p0 = p,
            Some(last_drift) => {
                // Rectangle rule: the drift at the start of the period.
                let drive = tau_prev + last_drift;
                self.integral += (drive - self.estimate) * self.period;
            }
        }
        self.last_drift = Some(drift);
        self.estimate = (self.p0 - p + self.integral) * self.gain;
        self.estimate
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::friction::{Friction, FrictionModel, LuGreParameters};
    use crate::integrate::{DormandPrince, Integrator};
    use crate::plant::TwoLinkArm;
    use crate::sim::ArmWithFriction;

    #[test]
    fn recovers_the_friction_of_the_simulated_arm() {
        // Open-loop arm with LuGre under a sinusoidal torque; the observer
        // sees exact q and v and must track F within its filter lag.
        let arm = TwoLinkArm::paper();
        let lugre = FrictionModel::LuGre(LuGreParameters::default());
        let mut sys = ArmWithFriction::new(arm, [lugre; 2]);
        let mut y = ArmWithFriction::<TwoLinkArm>::initial_state([0.1, 0.2], [0.0, 0.0]);
        let mut solver = DormandPrince::new(1e-9, 1e-11).unwrap();
        let ts = 1e-3;
        let mut obs = MomentumObserver::new(100.0, ts).unwrap();
        let (mut err2, mut f2) = (0.0, 0.0);
        let mut tau = Vector2::zeros();
        for k in 0..5000 {
            let t = k as f64 * ts;
            let q = Vector2::new(y[0], y[1]);
            let v = Vector2::new(y[2], y[3]);
            let est = obs.update(&arm, &q, &v, &tau);
            let f = Vector2::new(lugre.torque(y[2], y[4]), lugre.torque(y[3], y[5]));
            if t > 1.0 {
                err2 += (est - f).norm_squared();
                f2 += f.norm_squared();
            }

            tau = arm.gravity(&q) + Vector2::new(8.0 * (2.0 * t).sin(), 3.0 * (3.0 * t).cos());
            sys.tau = tau;
            solver.integrate(&sys, t, t + ts, &mut y).unwrap();
        }
        // LuGre's damping term gives short spikes at velocity reversals
        // (about 10 N m here) that a 100 1/s filter smooths; in RMS the
        // estimate is close (measured 0.21).
        let ratio = (err2 / f2).sqrt();
        assert!(ratio < 0.25, "RMS error ratio {ratio}");
    }
}
