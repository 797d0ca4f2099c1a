//! Nonlinear shaping functions shared by observers and controllers.
//!
//! They live below both `estimation` and `control` so that neither depends
//! on the other.

/// Sign with `sign(0) = 0` (the convention of sliding-mode texts; `f64::signum`
/// returns 1 for +0).
#[inline]
pub fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Han's `fal(e, gamma, delta)` (paper Eq. 16):
///
/// ```text
/// fal(e, gamma, delta) = e / delta^(1 - gamma)   if |e| <= delta
///                        |e|^gamma sign(e)       if |e| >  delta
/// ```
///
/// Odd, continuous at `|e| = delta`, linear with slope `delta^(gamma - 1)`
/// inside the zone. `gamma = 0` gives a saturation of slope `1/delta`;
/// `gamma = 1` the identity.
#[inline]
pub fn fal(e: f64, gamma: f64, delta: f64) -> f64 {
    let abs = e.abs();
    if abs <= delta {
        e / delta.powf(1.0 - gamma)
    } else {
        abs.powf(gamma) * sign(e)
    }
}

/// `sig^r(x) = |x|^r sign(x)` (paper, after Eq. 27).
#[inline]
pub fn sig(x: f64, r: f64) -> f64 {
    x.abs().powf(r) * sign(x)
}

/// Regularised derivative of `sig^r`: `r |x|^(r-1)`, which is singular at
/// `x = 0` for `r < 1` (it appears in Eq. 30). Below `|x| = eps` it is frozen
/// at its value at `eps`, `r eps^(r-1)`: bounded, continuous, and exact
/// outside the zone. This is the derivative of the function that equals
/// `sig^r` outside `[-eps, eps]` and is linear with that slope inside (up to
/// a constant offset), the same regularisation `fal` applies to `sig^r`.
#[inline]
pub fn sig_derivative(x: f64, r: f64, eps: f64) -> f64 {
    r * x.abs().max(eps).powf(r - 1.0)
}

/// `|e|^gamma` with the exponents the paper uses computed without `powf`.
#[inline]
fn abs_pow(a: f64, gamma: f64) -> f64 {
    if gamma == 0.0 {
        1.0
    } else if gamma == 0.5 {
        a.sqrt()
    } else if gamma == 1.0 {
        a
    } else if (gamma - 2.0 / 3.0).abs() < 1e-15 {
        let c = a.cbrt();
        c * c
    } else if (gamma - 1.0 / 3.0).abs() < 1e-15 {
        a.cbrt()
    } else {
        a.powf(gamma)
    }
}

/// [`fal`] with its constants computed once: the same function, for hot loops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Fal {
    gamma: f64,
    delta: f64,
    slope: f64,
}

impl Fal {
    /// fal(., gamma, delta).
    pub fn new(gamma: f64, delta: f64) -> Self {
        Self {
            gamma,
            delta,
            slope: 1.0 / delta.powf(1.0 - gamma),
        }
    }

    /// fal(e, gamma, delta) (Eq. 16).
    #[inline]
    pub fn eval(&self, e: f64) -> f64 {
        let a = e.abs();
        if a <= self.delta {
            e * self.slope
        } else {
            abs_pow(a, self.gamma) * sign(e)
        }
    }
}

/// `(sig^r(x), r |x|^(r-1))` with one power: the derivative regularised as
/// in [`sig_derivative`] below `eps`.
#[inline]
pub fn sig_with_derivative(x: f64, r: f64, eps: f64) -> (f64, f64) {
    let a = x.abs();
    let p = abs_pow(a, r);
    let d = if a > eps {
        r * p / a
    } else {
        r * eps.powf(r - 1.0)
    };
    (p * sign(x), d)
}

/// `|x|^p sign(x)` with the fast paths of [`Fal`] (Levant's terms).
#[inline]
pub fn sig_fast(x: f64, p: f64) -> f64 {
    abs_pow(x.abs(), p) * sign(x)
}

/// Symmetric saturation to `[-limit, limit]`.
#[inline]
pub fn saturate(x: f64, limit: f64) -> f64 {
    x.clamp(-limit, limit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn fal_matches_formula_on_both_branches() {
        // Inside: e / delta^(1-gamma).
        assert!((fal(0.1, 0.5, 0.25) - 0.1 / 0.25f64.powf(0.5)).abs() < 1e-15);
        // Outside: |e|^gamma sign(e).
        assert!((fal(-2.0, 0.5, 0.25) + 2.0f64.sqrt()).abs() < 1e-15);
        // gamma = 0 is a saturation of slope 1/delta.
        assert_eq!(fal(5.0, 0.0, 0.5), 1.0);
        assert!((fal(0.25, 0.0, 0.5) - 0.5).abs() < 1e-15);
    }

    #[test]
    fn sig_derivative_is_exact_outside_and_bounded_inside() {
        let r = 0.6;
        let h = 1e-6;
        let x = 0.3;
        let numeric = (sig(x + h, r) - sig(x - h, r)) / (2.0 * h);
        assert!((sig_derivative(x, r, 1e-3) - numeric).abs() < 1e-6);
        assert_eq!(sig_derivative(0.0, r, 1e-3), sig_derivative(1e-4, r, 1e-3));
        assert!(sig_derivative(0.0, r, 1e-3).is_finite());
    }

    proptest! {
        #[test]
        fn fast_forms_equal_the_reference_ones(e in -10.0f64..10.0, delta in 1e-3f64..2.0, r in 0.05f64..0.95) {
            for gamma in [0.0, 1.0 / 3.0, 0.5, 2.0 / 3.0, 1.0, 0.2] {
                let a = Fal::new(gamma, delta).eval(e);
                let b = fal(e, gamma, delta);
                prop_assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "gamma {}: {} vs {}", gamma, a, b);
                prop_assert!((sig_fast(e, gamma) - sig(e, gamma)).abs() <= 1e-12 * (1.0 + e.abs()));
            }
            let (s, d) = sig_with_derivative(e, r, 1e-3);
            prop_assert!((s - sig(e, r)).abs() <= 1e-12 * (1.0 + s.abs()));
            prop_assert!((d - sig_derivative(e, r, 1e-3)).abs() <= 1e-9 * (1.0 + d.abs()));
        }

        #[test]
        fn fal_is_odd(e in -10.0f64..10.0, gamma in 0.0f64..1.0, delta in 1e-3f64..2.0) {
            prop_assert!((fal(e, gamma, delta) + fal(-e, gamma, delta)).abs() < 1e-12);
        }

        #[test]
        fn fal_is_continuous_at_the_zone_edge(gamma in 0.0f64..1.0, delta in 1e-3f64..2.0) {
            let inside = fal(delta, gamma, delta);
            let outside = fal(delta * (1.0 + 1e-12), gamma, delta);
            prop_assert!((inside - outside).abs() < 1e-9);
            prop_assert!((inside - delta.powf(gamma)).abs() < 1e-12);
        }

        #[test]
        fn fal_is_monotone(a in -5.0f64..5.0, b in -5.0f64..5.0, gamma in 0.05f64..1.0, delta in 1e-2f64..2.0) {
            let (lo, hi) = if a < b { (a, b) } else { (b, a) };
            prop_assert!(fal(lo, gamma, delta) <= fal(hi, gamma, delta) + 1e-15);
        }

        #[test]
        fn sig_is_odd_and_keeps_sign(x in -10.0f64..10.0, r in 0.05f64..1.0) {
            prop_assert!((sig(x, r) + sig(-x, r)).abs() < 1e-12);
            prop_assert!(sig(x, r) * x >= 0.0);
        }
    }
}
