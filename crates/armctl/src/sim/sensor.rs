//! Sensor and actuator models.

use crate::control::Measurement;
use crate::error::{require_nonnegative, Error, Result};
use crate::joints::PerJoint;
use crate::{JointDim, JointStorage, JointVector, U2};
use nalgebra::DefaultAllocator;
use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

/// What the sensor measures and how badly.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SensorConfig {
    /// Whether joint velocity is measured (position always is).
    pub velocity: bool,
    /// Standard deviation of additive Gaussian position noise (rad).
    pub position_noise: f64,
    /// Standard deviation of additive Gaussian velocity noise (rad/s).
    pub velocity_noise: f64,
    /// Encoder counts per revolution (0 = no quantisation).
    pub counts_per_rev: u64,
    /// Measurement delay in whole control samples.
    pub delay_samples: u32,
}

impl Default for SensorConfig {
    /// Positions only, exact, no delay (the paper's setting).
    fn default() -> Self {
        Self {
            velocity: false,
            position_noise: 0.0,
            velocity_noise: 0.0,
            counts_per_rev: 0,
            delay_samples: 0,
        }
    }
}

impl SensorConfig {
    /// Validates (noise finite and >= 0, velocity noise only with a
    /// measured velocity, delay <= 1000 samples).
    pub fn validate(&self) -> Result<()> {
        require_nonnegative("position_noise", self.position_noise)?;
        require_nonnegative("velocity_noise", self.velocity_noise)?;
        // Noise on a velocity that is not measured would have no effect.
        if !self.velocity && self.velocity_noise != 0.0 {
            return Err(Error::invalid(
                "velocity_noise",
                self.velocity_noise,
                "must be 0 unless the velocity is measured (sensor.velocity = true; it is false)",
            ));
        }
        if self.delay_samples > 1000 {
            return Err(Error::invalid(
                "delay_samples",
                self.delay_samples,
                "must be <= 1000",
            ));
        }
        Ok(())
    }
}

/// A sampled sensor: noise, quantisation, delay; seeded, so runs repeat.
#[derive(Debug, Clone)]
pub struct Sensor<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    config: SensorConfig,
    seed: u64,
    rng: ChaCha8Rng,
    queue: VecDeque<Measurement<D>>,
}

impl<D: JointDim> Sensor<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// A sensor whose noise stream is determined by `seed`.
    pub fn new(config: SensorConfig, seed: u64) -> Result<Self> {
        config.validate()?;
        Ok(Self {
            config,
            seed,
            rng: ChaCha8Rng::seed_from_u64(seed),
            queue: VecDeque::with_capacity(config.delay_samples as usize + 1),
        })
    }

    /// Back to the state after construction (same noise stream).
    pub fn reset(&mut self) {
        self.rng = ChaCha8Rng::seed_from_u64(self.seed);
        self.queue.clear();
    }

    /// A standard normal sample (Box-Muller on two 53-bit uniforms).
    fn gaussian(&mut self) -> f64 {
        let u1 = ((self.rng.next_u64() >> 11) as f64 + 1.0) / (1u64 << 53) as f64; // (0, 1]
        let u2 = (self.rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64; // [0, 1)
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    fn quantise(&self, x: f64) -> f64 {
        if self.config.counts_per_rev == 0 {
            x
        } else {
            let step = 2.0 * std::f64::consts::PI / self.config.counts_per_rev as f64;
            (x / step).round() * step
        }
    }

    /// The measurement delivered now, given the true state now.
    pub fn measure(&mut self, q: &JointVector<D>, v: &JointVector<D>) -> Measurement<D> {
        let mut qm = q.clone();
        if self.config.position_noise > 0.0 {
            for i in 0..qm.len() {
                qm[i] += self.config.position_noise * self.gaussian();
            }
        }
        for i in 0..qm.len() {
            qm[i] = self.quantise(qm[i]);
        }
        let vm = if self.config.velocity {
            let mut vm = v.clone();
            if self.config.velocity_noise > 0.0 {
                for i in 0..vm.len() {
                    vm[i] += self.config.velocity_noise * self.gaussian();
                }
            }
            Some(vm)
        } else {
            None
        };
        let fresh = Measurement { q: qm, v: vm };
        let delay = self.config.delay_samples as usize;
        if delay == 0 {
            return fresh;
        }
        if self.queue.is_empty() {
            // Before the first delayed sample arrives, the first one is held.
            for _ in 0..delay {
                self.queue.push_back(fresh.clone());
            }
        }
        self.queue.push_back(fresh.clone());
        self.queue.pop_front().unwrap_or(fresh)
    }
}

/// Actuator model: symmetric torque saturation per joint.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// `|tau_i| <= torque_limit[i]` (N m), one number for every joint or
    /// one per joint; `inf` for none.
    pub torque_limit: PerJoint,
}

impl Default for ActuatorConfig {
    /// No limit (the paper states none).
    fn default() -> Self {
        Self {
            torque_limit: PerJoint::all(f64::INFINITY),
        }
    }
}

impl ActuatorConfig {
    /// Validates (limits > 0, `inf` allowed).
    pub fn validate(&self) -> Result<()> {
        self.torque_limit.require_torque_limits("torque_limit")
    }

    /// The actuator of an arm of `joints` joints (the limits must be one
    /// number or one per joint).
    pub fn actuator<D: JointDim>(&self, joints: D) -> Result<Actuator<D>>
    where
        DefaultAllocator: JointStorage<D>,
    {
        self.validate()?;
        Ok(Actuator {
            limit: self.torque_limit.resolve(joints, "torque_limit")?,
        })
    }
}

/// The actuator of an arm: its torque limit per joint (N m).
#[derive(Debug, Clone, PartialEq)]
pub struct Actuator<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    limit: JointVector<D>,
}

impl<D: JointDim> Actuator<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// The torque the actuator delivers for a command: clamped to the
    /// limit, NaN replaced by 0.
    #[inline]
    pub fn apply(&self, tau: &JointVector<D>) -> JointVector<D> {
        let mut out = tau.clone();
        for i in 0..out.len() {
            out[i] = if out[i].is_nan() {
                0.0
            } else {
                out[i].clamp(-self.limit[i], self.limit[i])
            };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vector2;

    #[test]
    fn noise_is_seeded_and_has_the_stated_spread() {
        let cfg = SensorConfig {
            position_noise: 0.01,
            ..Default::default()
        };
        let mut a = Sensor::new(cfg, 7).unwrap();
        let mut b = Sensor::new(cfg, 7).unwrap();
        let mut c = Sensor::new(cfg, 8).unwrap();
        let (mut sum, mut sq) = (0.0, 0.0);
        let n = 20_000;
        let mut differs = false;
        for _ in 0..n {
            let ma = a.measure(&Vector2::zeros(), &Vector2::zeros());
            let mb = b.measure(&Vector2::zeros(), &Vector2::zeros());
            let mc = c.measure(&Vector2::zeros(), &Vector2::zeros());
            assert_eq!(ma, mb);
            differs |= ma != mc;
            sum += ma.q[0];
            sq += ma.q[0] * ma.q[0];
        }
        assert!(differs);
        let mean = sum / n as f64;
        let std = (sq / n as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 4.0 * 0.01 / (n as f64).sqrt(), "{mean}");
        assert!((std - 0.01).abs() < 0.0003, "{std}");
    }

    #[test]
    fn quantisation_and_delay() {
        let cfg = SensorConfig {
            counts_per_rev: 4,
            delay_samples: 2,
            ..Default::default()
        };
        let mut s = Sensor::new(cfg, 0).unwrap();
        let step = std::f64::consts::FRAC_PI_2;
        let out: Vec<f64> = (0..5)
            .map(|k| {
                s.measure(&Vector2::new(k as f64 * 1.0, 0.0), &Vector2::zeros())
                    .q[0]
            })
            .collect();
        // Inputs 0,1,2,3,4 rad -> quantised 0, pi/2, pi/2, pi, 4.71..; delayed by 2 samples.
        assert_eq!(out[0], 0.0);
        assert_eq!(out[1], 0.0);
        assert_eq!(out[2], 0.0);
        assert_eq!(out[3], step);
        assert_eq!(out[4], step);
        assert!(s.measure(&Vector2::zeros(), &Vector2::zeros()).v.is_none());
    }

    #[test]
    fn actuator_saturates_and_rejects_bad_limits() {
        let a = ActuatorConfig {
            torque_limit: PerJoint::each([10.0, 5.0]),
        }
        .actuator(U2)
        .unwrap();
        assert_eq!(a.apply(&Vector2::new(20.0, -7.0)), Vector2::new(10.0, -5.0));
        let nan = a.apply(&Vector2::new(f64::NAN, -7.0));
        assert_eq!(nan, Vector2::new(0.0, -5.0));
        for bad in [[0.0, 1.0], [f64::NAN, 1.0], [-1.0, 1.0]] {
            let cfg = ActuatorConfig {
                torque_limit: PerJoint::each(bad),
            };
            assert!(cfg.validate().is_err() && cfg.actuator(U2).is_err());
        }
        // One number for every joint; a wrong length names the key.
        let all = ActuatorConfig {
            torque_limit: PerJoint::all(3.0),
        };
        let three = all.actuator(nalgebra::Dyn(3)).unwrap();
        let out = three.apply(&nalgebra::DVector::from_vec(vec![5.0, -5.0, 1.0]));
        assert_eq!(out.as_slice(), &[3.0, -3.0, 1.0]);
        let e = ActuatorConfig {
            torque_limit: PerJoint::each([1.0, 2.0]),
        }
        .actuator(nalgebra::Dyn(3))
        .unwrap_err()
        .to_string();
        assert!(
            e.contains("torque_limit") && e.contains("exactly 3 values"),
            "{e}"
        );
        assert!(ActuatorConfig::default().validate().is_ok());
    }
}
