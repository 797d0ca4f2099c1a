//! Zero torque (open loop).

use super::{ControlOutput, Controller, Measurement, ReferenceSample};
use crate::error::{require_positive, Result};
use crate::Vector2;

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
