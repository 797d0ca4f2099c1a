//! Zero torque and PD with gravity compensation.

use super::baselines::{VelocityChoice, VelocityEstimator};
use super::{ControlOutput, Controller, HoldLast, Measurement, ReferenceSample};
use crate::error::{require_nonnegative, require_positive, Result};
use crate::plant::{Plant, TwoLinkArm};
use crate::Vector2;
use serde::{Deserialize, Serialize};

/// Zero torque (open loop).
#[derive(Debug, Clone, Copy)]
pub struct ZeroTorque {
    period: f64,
}

impl ZeroTorque {
    /// At a sampling period (s).
    pub fn new(period: f64) -> Result<Self> {
        require_positive("control_period", period)?;
        Ok(Self { period })
    }
}

impl Controller for ZeroTorque {
    fn name(&self) -> &'static str {
        "none"
    }
    fn period(&self) -> f64 {
        self.period
    }
    fn update(&mut self, _t: f64, _m: &Measurement, _r: &ReferenceSample) -> ControlOutput {
        ControlOutput::torque(Vector2::zeros())
    }
    fn reset(&mut self) {}
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(*self)
    }
}

/// PD gains per joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PdGains {
    /// Proportional gains (N m/rad).
    pub kp: [f64; 2],
    /// Derivative gains (N m s/rad).
    pub kd: [f64; 2],
    /// Velocity source.
    pub velocity: VelocityChoice,
}

impl Default for PdGains {
    /// The fair tuning of docs/METRICS.md: m_i omega_n^2 and m_i 2 zeta omega_n
    /// with omega_n^2 = 1000, 2 zeta omega_n = 70 and m_i = 1 / (M(0)^-1)_ii
    /// ([`super::baselines::JOINT_INERTIA`]).
    fn default() -> Self {
        let (m1, m2) = super::baselines::JOINT_INERTIA;
        Self {
            kp: [m1 * 1000.0, m2 * 1000.0],
            kd: [m1 * 70.0, m2 * 70.0],
            velocity: VelocityChoice::Auto,
        }
    }
}

/// PD with gravity compensation on a nominal model:
/// tau = Kp (q_d - q) + Kd (v_d - v) + G0(q).
#[derive(Debug, Clone)]
pub struct PdController {
    gains: PdGains,
    model: TwoLinkArm,
    period: f64,
    velocity: VelocityEstimator,
    hold: HoldLast,
}

impl PdController {
    /// Validates the gains (>= 0) and the period (> 0).
    pub fn new(gains: PdGains, model: TwoLinkArm, period: f64) -> Result<Self> {
        require_positive("control_period", period)?;
        for i in 0..2 {
            require_nonnegative(&format!("controller.kp[{i}]"), gains.kp[i])?;
            require_nonnegative(&format!("controller.kd[{i}]"), gains.kd[i])?;
        }
        Ok(Self {
            hold: HoldLast::default(),
            gains,
            model,
            period,
            velocity: VelocityEstimator::new(gains.velocity, period)?,
        })
    }
}

impl Controller for PdController {
    fn name(&self) -> &'static str {
        "pd"
    }
    fn period(&self) -> f64 {
        self.period
    }
    fn update(&mut self, _t: f64, m: &Measurement, r: &ReferenceSample) -> ControlOutput {
        if !HoldLast::usable(m) {
            return ControlOutput::torque(self.hold.last());
        }
        let v = self.velocity.velocity(m);
        let e = r.q - m.q;
        let de = r.v - v;
        let kp = Vector2::from(self.gains.kp);
        let kd = Vector2::from(self.gains.kd);
        let tau = kp.component_mul(&e) + kd.component_mul(&de) + self.model.gravity(&m.q);
        ControlOutput {
            velocity_estimate: Some(v),
            ..ControlOutput::torque(self.hold.pass(tau))
        }
    }
    fn reset(&mut self) {
        self.hold.reset();
        self.velocity.reset();
    }
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}
