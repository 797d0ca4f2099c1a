//! Sensor and actuator models.

use crate::control::Measurement;
use crate::error::{require_nonnegative, Error, Result};
use crate::Vector2;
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
    /// Validates (noise >= 0, delay <= 1000 samples).
    pub fn validate(&self) -> Result<()> {
        require_nonnegative("position_noise", self.position_noise)?;
        require_nonnegative("velocity_noise", self.velocity_noise)?;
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
pub struct Sensor {
    config: SensorConfig,
    seed: u64,
    rng: ChaCha8Rng,
    queue: VecDeque<Measurement>,
}

impl Sensor {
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
    pub fn measure(&mut self, q: &Vector2, v: &Vector2) -> Measurement {
        let mut qm = *q;
        if self.config.position_noise > 0.0 {
            for i in 0..2 {
                qm[i] += self.config.position_noise * self.gaussian();
            }
        }
        for i in 0..2 {
            qm[i] = self.quantise(qm[i]);
        }
        let vm = if self.config.velocity {
            let mut vm = *v;
            if self.config.velocity_noise > 0.0 {
                for i in 0..2 {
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
                self.queue.push_back(fresh);
            }
        }
        self.queue.push_back(fresh);
        self.queue.pop_front().unwrap_or(fresh)
    }
}

/// Actuator model: symmetric torque saturation per joint.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActuatorConfig {
    /// `|tau_i| <= torque_limit[i]` (N m); `inf` for none.
    #[serde(deserialize_with = "crate::joints::exact")]
    pub torque_limit: [f64; 2],
}

impl Default for ActuatorConfig {
    /// No limit (the paper states none).
    fn default() -> Self {
        Self {
            torque_limit: [f64::INFINITY; 2],
        }
    }
}

impl ActuatorConfig {
    /// Validates (limits > 0, `inf` allowed).
    pub fn validate(&self) -> Result<()> {
        for (i, l) in self.torque_limit.iter().enumerate() {
            if l.is_nan() || *l <= 0.0 {
                return Err(Error::invalid(
                    format!("torque_limit[{i}]"),
                    l,
                    "must be > 0 (N m), or inf for no limit",
                ));
            }
        }
        Ok(())
    }

    /// The torque the actuator delivers for a command.
    #[inline]
    pub fn apply(&self, tau: &Vector2) -> Vector2 {
        let mut out = *tau;
        for i in 0..2 {
            out[i] = if out[i].is_nan() {
                0.0
            } else {
                out[i].clamp(-self.torque_limit[i], self.torque_limit[i])
            };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
            torque_limit: [10.0, 5.0],
        };
        assert_eq!(a.apply(&Vector2::new(20.0, -7.0)), Vector2::new(10.0, -5.0));
        assert!(ActuatorConfig {
            torque_limit: [0.0, 1.0]
        }
        .validate()
        .is_err());
        assert!(ActuatorConfig {
            torque_limit: [f64::NAN, 1.0]
        }
        .validate()
        .is_err());
        assert!(ActuatorConfig::default().validate().is_ok());
    }
}
