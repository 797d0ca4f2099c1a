//! Numbers computed from a trace.

use crate::sim::Trace;
use serde::Serialize;

/// Basic tracking metrics of a run, per joint.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct BasicMetrics {
    /// RMS of e = q_d - q over the whole run (rad).
    pub rms_error: [f64; 2],
    /// max |e| over the whole run (rad).
    pub max_abs_error: [f64; 2],
    /// max |e| after the transient window (rad).
    pub max_abs_error_after_transient: [f64; 2],
    /// The transient window used (s).
    pub transient_window: f64,
    /// max |tau| (N m).
    pub peak_torque: [f64; 2],
    /// RMS of the true friction torque (N m).
    pub rms_friction: [f64; 2],
    /// max |e_i| / sigma over samples where sigma is defined (NaN if none).
    pub max_error_over_bound: f64,
}

/// Root mean square of a slice (NaN when empty).
pub fn rms(x: impl Iterator<Item = f64>) -> f64 {
    let (mut s, mut n) = (0.0, 0usize);
    for v in x {
        s += v * v;
        n += 1;
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

/// Maximum absolute value (0 when empty; NaN if any value is NaN).
pub fn max_abs(x: impl Iterator<Item = f64>) -> f64 {
    let mut m = 0.0f64;
    for v in x {
        if v.is_nan() {
            return f64::NAN;
        }
        m = m.max(v.abs());
    }
    m
}

impl BasicMetrics {
    /// Computes the metrics; `transient_window` (s) is excluded from
    /// `max_abs_error_after_transient`.
    pub fn of(trace: &Trace, transient_window: f64) -> Self {
        let rows = trace.rows();
        let joint = |i: usize| {
            (
                rms(rows.iter().map(|r| r.error(i))),
                max_abs(rows.iter().map(|r| r.error(i))),
                max_abs(
                    rows.iter()
                        .filter(|r| r.t >= transient_window)
                        .map(|r| r.error(i)),
                ),
                max_abs(rows.iter().map(|r| r.tau[i])),
                rms(rows.iter().map(|r| r.friction[i])),
            )
        };
        let (a, b) = (joint(0), joint(1));
        let mut ratio = f64::NAN;
        for r in rows.iter().filter(|r| r.sigma.is_finite() && r.sigma > 0.0) {
            let x = r.error(0).abs().max(r.error(1).abs()) / r.sigma;
            ratio = if ratio.is_nan() { x } else { ratio.max(x) };
        }
        Self {
            rms_error: [a.0, b.0],
            max_abs_error: [a.1, b.1],
            max_abs_error_after_transient: [a.2, b.2],
            transient_window,
            peak_torque: [a.3, b.3],
            rms_friction: [a.4, b.4],
            max_error_over_bound: ratio,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rms_and_max_of_known_signals() {
        // RMS of a sine over whole periods is A / sqrt(2).
        let n = 10_000;
        let x = (0..n).map(|k| 3.0 * (2.0 * std::f64::consts::PI * k as f64 / n as f64).sin());
        assert!((rms(x) - 3.0 / 2f64.sqrt()).abs() < 1e-9);
        assert_eq!(max_abs([1.0, -4.0, 2.0].into_iter()), 4.0);
        assert!(rms(std::iter::empty()).is_nan());
    }
}
