//! Zero torque and PD with gravity compensation.

use super::{BackwardDifference, ControlOutput, Controller, Measurement, ReferenceSample};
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
}

impl Default for PdGains {
    /// kp = (400, 200), kd = (40, 20): about 6-8 rad/s closed-loop natural
    /// frequency for the paper's arm near q = 0, well damped.
    fn default() -> Self {
        Self {
            kp: [400.0, 200.0],
            kd: [40.0, 20.0],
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
    velocity: BackwardDifference,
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
            gains,
            model,
            period,
            velocity: BackwardDifference::new(period),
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
        let v = self.velocity.velocity(m);
        let e = r.q - m.q;
        let de = r.v - v;
        let kp = Vector2::from(self.gains.kp);
        let kd = Vector2::from(self.gains.kd);
        let tau = kp.component_mul(&e) + kd.component_mul(&de) + self.model.gravity(&m.q);
        ControlOutput {
            velocity_estimate: Some(v),
            ..ControlOutput::torque(tau)
        }
    }
    fn reset(&mut self) {
        self.velocity.reset();
    }
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}
