//! Prescribed performance: the performance functions sigma(t) (Eq. 23) and
//! the error variables built on them (Eq. 24-26).
//!
//! Below both `control` (the FAFTPC holds its error inside sigma(t)) and
//! `metrics` (every controller is scored against the paper's sigma(t)), so
//! that neither depends on the other.

use crate::error::{require_positive, Error, Result};
use serde::{Deserialize, Serialize};

/// The performance function sigma(t) and its parameters, by `kind`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum PerformanceParameters {
    /// Finite-time (FTPF), Eq. 23 as read in NOTES:
    /// sigma = sigma0 exp(-omega t / (1 - t/tf)) + sigma_inf for t < tf, sigma_inf after.
    FiniteTime {
        /// sigma0 (rad): Eq. 23's initial term.
        sigma0: f64,
        /// sigma_inf (rad): the final bound.
        sigma_inf: f64,
        /// omega (1/s): rate.
        omega: f64,
        /// tf (s): the finite time. Not given in the paper: 2 s.
        tf: f64,
    },
    /// Classic exponential (Bechlioulis & Rovithakis):
    /// sigma = (sigma0 - sigma_inf) exp(-omega t) + sigma_inf.
    Exponential {
        /// sigma0 = sigma(0) (rad).
        sigma0: f64,
        /// sigma_inf (rad): the final bound.
        sigma_inf: f64,
        /// omega (1/s): rate.
        omega: f64,
    },
}

impl Default for PerformanceParameters {
    /// Finite-time with sigma0 = 2/3, sigma_inf = 0.05, omega = 0.08
    /// (Section 4); tf = 2 s.
    fn default() -> Self {
        Self::FiniteTime {
            sigma0: 2.0 / 3.0,
            sigma_inf: 0.05,
            omega: 0.08,
            tf: 2.0,
        }
    }
}

impl PerformanceParameters {
    /// sigma0 (rad).
    pub fn sigma0(&self) -> f64 {
        match *self {
            Self::FiniteTime { sigma0, .. } | Self::Exponential { sigma0, .. } => sigma0,
        }
    }

    /// sigma_inf (rad).
    pub fn sigma_inf(&self) -> f64 {
        match *self {
            Self::FiniteTime { sigma_inf, .. } | Self::Exponential { sigma_inf, .. } => sigma_inf,
        }
    }

    /// omega (1/s).
    pub fn omega(&self) -> f64 {
        match *self {
            Self::FiniteTime { omega, .. } | Self::Exponential { omega, .. } => omega,
        }
    }
}

/// sigma and its first two time derivatives at one instant.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// sigma(t) (rad).
    pub value: f64,
    /// d sigma/dt (rad/s).
    pub rate: f64,
    /// d^2 sigma/dt^2 (rad/s^2).
    pub accel: f64,
}

/// A validated performance function.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PerformanceFunction {
    p: PerformanceParameters,
}

impl PerformanceFunction {
    /// Validates: sigma0, sigma_inf, tf > 0; omega >= 0.
    pub fn new(p: PerformanceParameters) -> Result<Self> {
        let (sigma0, sigma_inf, omega) = (p.sigma0(), p.sigma_inf(), p.omega());
        require_positive("sigma0", sigma0)?;
        require_positive("sigma_inf", sigma_inf)?;
        if let PerformanceParameters::FiniteTime { tf, .. } = p {
            require_positive("tf", tf)?;
        }
        if !(omega.is_finite() && omega >= 0.0) {
            return Err(Error::invalid(
                "omega",
                omega,
                "must be a finite number >= 0",
            ));
        }
        if matches!(p, PerformanceParameters::Exponential { .. }) && sigma0 < sigma_inf {
            return Err(Error::invalid(
                "sigma0",
                sigma0,
                format!(
                    "the exponential function needs sigma0 >= sigma_inf = {}",
                    crate::input::number(sigma_inf)
                ),
            ));
        }
        Ok(Self { p })
    }

    /// The parameters.
    pub fn parameters(&self) -> &PerformanceParameters {
        &self.p
    }

    /// sigma(t) and its derivatives.
    ///
    /// FTPF: with u = t / (1 - t/tf) = t tf / (tf - t), u' = tf^2 / (tf - t)^2,
    /// u'' = 2 tf^2 / (tf - t)^3 and E = sigma0 exp(-omega u):
    /// sigma = E + sigma_inf, sigma' = -omega u' E, sigma'' = (omega^2 u'^2 - omega u'') E.
    /// E and all its derivatives vanish as t -> tf, so sigma is smooth there.
    pub fn at(&self, t: f64) -> Bound {
        self.at_with(t, true)
    }

    /// [`Self::at`] with sigma'' computed only when `accel` is true (it is
    /// 0 otherwise): for the printed law, whose error variable needs no
    /// drift (a division and four products fewer a sample). sigma and
    /// sigma' are [`Self::at`]'s, the same operations.
    #[inline]
    pub fn at_with(&self, t: f64, accel: bool) -> Bound {
        match self.p {
            PerformanceParameters::FiniteTime {
                sigma0,
                sigma_inf,
                omega,
                tf,
            } => {
                if t >= tf {
                    return Bound {
                        value: sigma_inf,
                        rate: 0.0,
                        accel: 0.0,
                    };
                }
                let t = t.max(0.0);
                let d = tf - t;
                let u = t * tf / d;
                let du = tf * tf / (d * d);
                let e = sigma0 * (-omega * u).exp();
                if e == 0.0 {
                    return Bound {
                        value: sigma_inf,
                        rate: 0.0,
                        accel: 0.0,
                    };
                }
                let accel = if accel {
                    let ddu = 2.0 * tf * tf / (d * d * d);
                    (omega * omega * du * du - omega * ddu) * e
                } else {
                    0.0
                };
                Bound {
                    value: e + sigma_inf,
                    rate: -omega * du * e,
                    accel,
                }
            }
            PerformanceParameters::Exponential {
                sigma0,
                sigma_inf,
                omega,
            } => {
                let e = (sigma0 - sigma_inf) * (-omega * t.max(0.0)).exp();
                Bound {
                    value: e + sigma_inf,
                    rate: -omega * e,
                    accel: omega * omega * e,
                }
            }
        }
    }
}

/// How the tracking error enters the sliding surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ErrorMode {
    /// X = e.
    None,
    /// X = E = e / sigma (the paper's Eq. 27 on Eq. 24).
    #[default]
    Scaled,
    /// X = eps = atanh(e / sigma) (Eq. 25-26; standard prescribed performance).
    Barrier,
}

/// The error variable X, its rate, and what the exact law needs:
/// with X = g(e, t), X'' = g_e e'' + h(e, e', t).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorVariable {
    /// X.
    pub x: f64,
    /// dX/dt.
    pub rate: f64,
    /// dX/de.
    pub gain: f64,
    /// h: the part of X'' not proportional to e''.
    pub drift: f64,
}

/// |e/sigma| is clamped below 1 by this margin in barrier mode, where the
/// transform is undefined once the bound is breached.
pub const BARRIER_MARGIN: f64 = 1e-9;

impl ErrorMode {
    /// The error variable for error `e`, rate `de` and bound `b`.
    pub fn transform(self, e: f64, de: f64, b: &Bound) -> ErrorVariable {
        self.transform_with(e, de, b, true)
    }

    /// [`Self::transform`] with the drift h computed only when `drift` is
    /// true (it is 0 otherwise): the printed law uses X, X' and g_e only,
    /// and h costs three divisions a joint. X, X' and g_e are
    /// [`Self::transform`]'s, the same operations.
    #[inline]
    pub fn transform_with(self, e: f64, de: f64, b: &Bound, drift: bool) -> ErrorVariable {
        match self {
            ErrorMode::None => ErrorVariable {
                x: e,
                rate: de,
                gain: 1.0,
                drift: 0.0,
            },
            ErrorMode::Scaled => scaled(e, de, b, drift),
            ErrorMode::Barrier => {
                let s = scaled(e, de, b, drift);
                let rho = s.x.clamp(-1.0 + BARRIER_MARGIN, 1.0 - BARRIER_MARGIN);
                let c = 1.0 - rho * rho;
                ErrorVariable {
                    x: rho.atanh(),
                    rate: s.rate / c,
                    gain: s.gain / c,
                    drift: if drift {
                        s.drift / c + 2.0 * rho * s.rate * s.rate / (c * c)
                    } else {
                        0.0
                    },
                }
            }
        }
    }
}

/// rho = e / sigma: rho' = e'/sigma - e sigma'/sigma^2,
/// rho'' = e''/sigma - 2 e' sigma'/sigma^2 - e sigma''/sigma^2 + 2 e sigma'^2/sigma^3
/// (the drift, the terms without e'', only when `drift`; 0 otherwise).
#[inline]
fn scaled(e: f64, de: f64, b: &Bound, drift: bool) -> ErrorVariable {
    let s = b.value;
    let s2 = s * s;
    ErrorVariable {
        x: e / s,
        rate: de / s - e * b.rate / s2,
        gain: 1.0 / s,
        drift: if drift {
            -2.0 * de * b.rate / s2 - e * b.accel / s2 + 2.0 * e * b.rate * b.rate / (s2 * s)
        } else {
            0.0
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn ftpf_decreases_smoothly_and_reaches_sigma_inf_at_tf() {
        let f = PerformanceFunction::new(PerformanceParameters::default()).unwrap();
        assert!((f.at(0.0).value - (2.0 / 3.0 + 0.05)).abs() < 1e-15);
        let mut prev = f.at(0.0).value;
        let h = 1e-6;
        for k in 1..2000 {
            let t = k as f64 * 1e-3;
            let b = f.at(t);
            assert!(b.value <= prev + 1e-15, "not decreasing at {t}");
            prev = b.value;
            if t < 1.99 {
                let num = (f.at(t + h).value - f.at(t - h).value) / (2.0 * h);
                assert!(
                    (num - b.rate).abs() < 1e-5 * (1.0 + b.rate.abs()),
                    "rate at {t}: {num} vs {}",
                    b.rate
                );
                let num2 = (f.at(t + h).rate - f.at(t - h).rate) / (2.0 * h);
                assert!(
                    (num2 - b.accel).abs() < 1e-4 * (1.0 + b.accel.abs()),
                    "accel at {t}"
                );
            }
        }
        for t in [2.0, 2.5, 10.0] {
            assert_eq!(f.at(t).value, 0.05);
        }
        // Continuous (and flat) at tf.
        let before = f.at(2.0 - 1e-4);
        assert!((before.value - 0.05).abs() < 1e-12 && before.rate.abs() < 1e-9);
    }

    #[test]
    fn exponential_function() {
        let f = PerformanceFunction::new(PerformanceParameters::Exponential {
            sigma0: 2.0 / 3.0,
            sigma_inf: 0.05,
            omega: 2.0,
        })
        .unwrap();
        assert!((f.at(0.0).value - 2.0 / 3.0).abs() < 1e-15);
        assert!((f.at(1.0).value - ((2.0 / 3.0 - 0.05) * (-2.0f64).exp() + 0.05)).abs() < 1e-15);
    }

    proptest! {
        #[test]
        fn the_parts_without_drift_are_the_full_transform_bit_for_bit(
            e in -0.8f64..0.8, de in -5.0f64..5.0, t in -0.5f64..2.5,
        ) {
            let bits = |x: f64| x.to_bits();
            for p in [
                PerformanceParameters::default(),
                PerformanceParameters::Exponential { sigma0: 2.0 / 3.0, sigma_inf: 0.05, omega: 2.0 },
            ] {
                let f = PerformanceFunction::new(p).unwrap();
                let (full, part) = (f.at(t), f.at_with(t, false));
                prop_assert_eq!(bits(full.value), bits(part.value));
                prop_assert_eq!(bits(full.rate), bits(part.rate));
                prop_assert_eq!(bits(full.accel), bits(f.at_with(t, true).accel));
                for mode in [ErrorMode::None, ErrorMode::Scaled, ErrorMode::Barrier] {
                    let a = mode.transform(e, de, &full);
                    let b = mode.transform_with(e, de, &part, false);
                    prop_assert_eq!(bits(a.x), bits(b.x));
                    prop_assert_eq!(bits(a.rate), bits(b.rate));
                    prop_assert_eq!(bits(a.gain), bits(b.gain));
                    let c = mode.transform_with(e, de, &full, true);
                    prop_assert_eq!(bits(a.drift), bits(c.drift));
                }
            }
        }

        #[test]
        fn error_variables_have_consistent_derivatives(e0 in -0.5f64..0.5, de in -2.0f64..2.0, dde in -5.0f64..5.0,
                                                      t in 0.01f64..1.8) {
            // Along e(t) = e0 + de (t - t0) + dde (t - t0)^2 / 2, X'' = g_e e'' + h.
            let f = PerformanceFunction::new(PerformanceParameters::default()).unwrap();
            for mode in [ErrorMode::None, ErrorMode::Scaled, ErrorMode::Barrier] {
                // The barrier transform is defined inside the funnel only.
                if mode == ErrorMode::Barrier && e0.abs() >= 0.9 * f.at(t).value {
                    continue;
                }
                let x = |tt: f64| {
                    let dt = tt - t;
                    let b = f.at(tt);
                    mode.transform(e0 + de * dt + 0.5 * dde * dt * dt, de + dde * dt, &b)
                };
                let h = 1e-5;
                let c = x(t);
                let num_rate = (x(t + h).x - x(t - h).x) / (2.0 * h);
                prop_assert!((num_rate - c.rate).abs() < 1e-5 * (1.0 + c.rate.abs()));
                let num_acc = (x(t + h).rate - x(t - h).rate) / (2.0 * h);
                let model = c.gain * dde + c.drift;
                prop_assert!((num_acc - model).abs() < 1e-4 * (1.0 + model.abs()), "{:?}: {} vs {}", mode, num_acc, model);
            }
        }
    }
}
