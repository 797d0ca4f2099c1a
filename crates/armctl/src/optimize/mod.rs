//! Derivative-free minimisation for tuning controllers: a CMA-ES
//! ([`CmaEs`]) on the unit box, and the map between a parameter's own range
//! and the box ([`Scale`], [`Bound`]). No file I/O and no threads: the
//! caller evaluates each generation's points however it likes (in parallel)
//! and hands back their costs in order, so that the result depends only on
//! the seed and the costs, not on the scheduling.
//!
//! Why a CMA-ES of our own: argmin 0.11 has none and its nalgebra backends
//! stop at 0.34; the `cmaes` crate pulls nalgebra 0.33 and rand 0.8 (a
//! second nalgebra in the build). This one is Hansen's (2016) tutorial
//! algorithm with positive recombination weights, about 200 lines on
//! nalgebra 0.35, drawing from one ChaCha8 stream per generation.

mod cmaes;

pub use cmaes::{best, minimize, CmaEs, CmaSettings, Evaluation, Generation};

/// The largest budget [`minimize`] takes: evaluations per run (and per
/// controller in `armctl tune`). Every evaluation is kept (its point, values
/// and cost's parts: 366 bytes of peak memory with 4 parameters in `armctl
/// tune`, and a 137-byte row of `tuning.csv`; docs/PERFORMANCE.md), so the budget sizes
/// memory and output; 100 000 is 500 times the documented tuning workload
/// (200), about 20 minutes of one core per controller and training case at
/// the 12 ms of a 20 s run of the paper's scenario (docs/PERFORMANCE.md),
/// and far past where the search stops improving (the sphere and Rosenbrock
/// tests converge in 1500 and 6000).
pub const MAX_BUDGET: usize = 100_000;

/// The largest population (points per generation) a [`CmaEs`] takes: a
/// generation's points are drawn and held at once. 10 000 is 1000 times the
/// default for 18 parameters (pid on a 6-joint arm) and above the largest
/// populations of restart strategies (IPOP-CMA-ES doubles from the default
/// up to about 2^9 times it).
pub const MAX_POPULATION: usize = 10_000;

/// The most parameters a [`CmaEs`] takes: it holds and eigendecomposes an
/// n x n covariance every generation (8 MB and about 10^9 operations at
/// n = 1000). The defaults tune at most 18 (pid on a 6-joint arm).
pub const MAX_DIMENSION: usize = 1_000;

use crate::error::{Error, Result};
use crate::input::number;

/// How a parameter maps to the unit interval.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// u = (x - low) / (high - low).
    Linear,
    /// u = (ln x - ln low) / (ln high - ln low); needs 0 < low.
    Log,
}

impl Scale {
    /// The name used in files: `linear` or `log`.
    pub fn name(self) -> &'static str {
        match self {
            Scale::Linear => "linear",
            Scale::Log => "log",
        }
    }
}

/// A parameter's bounds and scale.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bound {
    /// Smallest value.
    pub low: f64,
    /// Largest value.
    pub high: f64,
    /// Linear or logarithmic.
    pub scale: Scale,
}

impl Bound {
    /// Checked bounds: finite, low < high, and 0 < low for a log scale.
    /// `field` names the parameter in the error.
    pub fn new(field: &str, low: f64, high: f64, scale: Scale) -> Result<Self> {
        if !(low.is_finite() && high.is_finite() && low < high) {
            return Err(Error::invalid(
                field,
                format!("[{}, {}]", number(low), number(high)),
                "finite bounds with low < high",
            ));
        }
        if scale == Scale::Log && low <= 0.0 {
            return Err(Error::invalid(
                field,
                format!("[{}, {}] on a log scale", number(low), number(high)),
                "a log scale needs 0 < low",
            ));
        }
        Ok(Self { low, high, scale })
    }

    /// The parameter's value at `u` in [0, 1] (clamped), exactly `low` at 0
    /// and `high` at 1.
    pub fn from_unit(&self, u: f64) -> f64 {
        let u = u.clamp(0.0, 1.0);
        if u == 0.0 {
            return self.low;
        }
        if u == 1.0 {
            return self.high;
        }
        let x = match self.scale {
            Scale::Linear => self.low + (self.high - self.low) * u,
            Scale::Log => (self.low.ln() + (self.high.ln() - self.low.ln()) * u).exp(),
        };
        x.clamp(self.low, self.high)
    }

    /// Where `x` lies in the unit interval (clamped to [0, 1]).
    pub fn to_unit(&self, x: f64) -> f64 {
        let u = match self.scale {
            Scale::Linear => (x - self.low) / (self.high - self.low),
            Scale::Log => {
                (x.max(f64::MIN_POSITIVE).ln() - self.low.ln()) / (self.high.ln() - self.low.ln())
            }
        };
        if u.is_nan() {
            0.5
        } else {
            u.clamp(0.0, 1.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_map_both_ways() {
        let b = Bound::new("k", 1.0, 1000.0, Scale::Log).unwrap();
        assert_eq!(b.from_unit(0.0), 1.0);
        assert_eq!(b.from_unit(1.0), 1000.0);
        assert!((b.from_unit(0.5) - 1000f64.sqrt()).abs() < 1e-9);
        assert!((b.to_unit(10.0) - 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(b.to_unit(1e9), 1.0);
        let l = Bound::new("k", -1.0, 1.0, Scale::Linear).unwrap();
        assert_eq!(l.from_unit(0.75), 0.5);
        assert_eq!(l.to_unit(0.0), 0.5);
        assert!(Bound::new("k", 0.0, 1.0, Scale::Log).is_err());
        assert!(Bound::new("k", 2.0, 1.0, Scale::Linear).is_err());
        assert!(Bound::new("k", 0.0, f64::INFINITY, Scale::Linear).is_err());
    }
}
