//! Elementary functions on the hot paths, from the `libm` crate (a Rust
//! port of FreeBSD's msun / Sun's fdlibm, errors below 1 ulp).
//!
//! Why not `f64::sin_cos`: that calls the platform's C library, whose
//! results differ between C library versions and machines, and on the
//! project's machine glibc's `sincos` cost ~110 instructions a call (it saves
//! and restores the rounding mode) against ~60 here; the plant's right-hand
//! side needs two per call. Using one portable implementation also makes a
//! run's bytes independent of the machine's C library.

/// (sin x, cos x), both within 1 ulp.
#[inline]
pub fn sin_cos(x: f64) -> (f64, f64) {
    libm::sincos(x)
}

/// exp(-r^2), the Stribeck curve's shape. Beyond r^2 = 746 the result is
/// exactly 0 in double precision (exp underflows below -745.13), so the call
/// is skipped: with the paper's vs = 1e-3 rad/s that is every |v| above
/// 0.028 rad/s, nearly the whole run. Bit-identical to `(-r * r).exp()`.
#[inline]
pub fn gaussian(r: f64) -> f64 {
    let r2 = r * r;
    if r2 > 746.0 {
        0.0
    } else {
        (-r2).exp()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn ulps(a: f64, b: f64) -> u64 {
        if a == b {
            return 0;
        }
        let ia = a.to_bits() as i64;
        let ib = b.to_bits() as i64;
        if (ia < 0) != (ib < 0) {
            // Opposite signs: only acceptable for values next to zero.
            return (ia & i64::MAX) as u64 + (ib & i64::MAX) as u64;
        }
        ia.abs_diff(ib)
    }

    proptest! {
        #[test]
        fn agrees_with_the_platform_library_within_two_ulps(x in -1e4f64..1e4) {
            let (s, c) = sin_cos(x);
            prop_assert!(ulps(s, x.sin()) <= 2, "sin {x}: {s} vs {}", x.sin());
            prop_assert!(ulps(c, x.cos()) <= 2, "cos {x}: {c} vs {}", x.cos());
        }

        #[test]
        fn pythagoras_and_symmetry(x in -100.0f64..100.0) {
            let (s, c) = sin_cos(x);
            prop_assert!((s * s + c * c - 1.0).abs() < 4.0 * f64::EPSILON);
            let (sn, cn) = sin_cos(-x);
            prop_assert_eq!(sn, -s);
            prop_assert_eq!(cn, c);
        }
    }

    #[test]
    fn gaussian_is_the_exponential_bit_for_bit() {
        // Around the cut-off, far beyond it, near zero and non-finite input.
        let mut r = 0.0f64;
        while r < 40.0 {
            assert_eq!(gaussian(r).to_bits(), (-r * r).exp().to_bits(), "r = {r}");
            assert_eq!(gaussian(-r).to_bits(), (-r * r).exp().to_bits(), "r = -{r}");
            r += 1.0 / 1024.0 + r * 1e-4;
        }
        for r in [27.2, 27.29, 27.3, 27.31, 1e3, 1e150, f64::INFINITY] {
            assert_eq!(gaussian(r).to_bits(), (-r * r).exp().to_bits(), "r = {r}");
        }
        assert!(gaussian(f64::NAN).is_nan());
    }

    #[test]
    fn exact_values_and_non_finite_input() {
        assert_eq!(sin_cos(0.0), (0.0, 1.0));
        let (s, c) = sin_cos(std::f64::consts::FRAC_PI_2);
        assert!((s - 1.0).abs() <= f64::EPSILON && c.abs() < 1e-16);
        let (s, c) = sin_cos(std::f64::consts::PI);
        assert!(s.abs() < 2e-16 && (c + 1.0).abs() <= f64::EPSILON);
        // Tiny arguments: sin x = x, cos x = 1 exactly.
        assert_eq!(sin_cos(1e-10), (1e-10, 1.0));
        assert!(sin_cos(f64::NAN).0.is_nan() && sin_cos(f64::INFINITY).1.is_nan());
    }
}
