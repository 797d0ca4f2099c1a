//! Zero torque, and the PD gains (the PD controller itself is a [`super::baselines::Baseline`]).

use super::baselines::VelocityChoice;
use super::{ControlOutput, Controller, Measurement, ReferenceSample};
use crate::error::{require_positive, Result};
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
