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

/// `|e|^gamma` with the exponents the paper uses computed without `powf`:
/// 1/2 by `sqrt`, thirds and fifths (the observer's 2/3, the law's r = 0.6,
/// fal's gamma = 0.2) by [`RationalPower`].
#[inline]
fn abs_pow(a: f64, gamma: f64) -> f64 {
    Power::new(gamma).eval(a)
}

/// `|a|^gamma` for a fixed exponent, with the fast form (see `abs_pow`)
/// chosen once: for hot loops.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Power {
    gamma: f64,
    table: Option<&'static RationalPower>,
}

impl PartialEq for Power {
    fn eq(&self, other: &Self) -> bool {
        self.gamma == other.gamma
    }
}

impl Power {
    /// |a|^gamma.
    pub(crate) fn new(gamma: f64) -> Self {
        Self {
            gamma,
            table: RationalPower::of(gamma),
        }
    }

    /// The exponent gamma.
    #[inline]
    pub(crate) fn exponent(&self) -> f64 {
        self.gamma
    }

    /// a^gamma for a >= 0 (the forms listed at [`abs_pow`]).
    #[inline]
    pub(crate) fn eval(&self, a: f64) -> f64 {
        let gamma = self.gamma;
        // The table first: it is the hot case (the law's r, fal's gamma),
        // and the exponents 0, 1/2 and 1 have none, so the order changes
        // no result.
        if let Some(table) = self.table {
            table.eval(a)
        } else if gamma == 0.0 {
            1.0
        } else if gamma == 0.5 {
            a.sqrt()
        } else if gamma == 1.0 {
            a
        } else {
            a.powf(gamma)
        }
    }

    /// `sig^gamma(x) = |x|^gamma sign(x)`.
    #[inline]
    pub(crate) fn sig(&self, x: f64) -> f64 {
        self.eval(x.abs()) * sign(x)
    }

    /// `(sig^gamma(x), gamma |x|^(gamma-1))` with one power: [`sig`] and
    /// [`sig_derivative`] (regularised below `eps`) together.
    #[inline]
    pub(crate) fn sig_with_derivative(&self, x: f64, eps: f64) -> (f64, f64) {
        let r = self.gamma;
        let a = x.abs();
        let p = self.eval(a);
        let d = if a > eps {
            r * p / a
        } else {
            r * eps.powf(r - 1.0)
        };
        (p * sign(x), d)
    }
}

/// Intervals of the mantissa in [`RationalPower`]'s table.
const POWER_INTERVALS: usize = 128;

/// The largest denominator n of a [`RationalPower`]: its table has n rows.
const MAX_DENOMINATOR: usize = 5;

/// x^(a/n) for x >= 0 and a fixed exponent a/n with n = 3 or 5 and
/// 0 < a < n: the thirds and fifths the observer and the control law use.
///
/// With x = 2^e m, m in [1, 2), and m in the mantissa interval i of
/// centre c_i (128 intervals): x^p = 2^q * [2^(r/n) c_i^p] * (1 + u)^p,
/// where a e = n q + r, u = (m - c_i)/c_i (|u| <= 1/256), the bracket comes
/// from a table and (1 + u)^p from its binomial series to u^6 (the first
/// neglected term is below 1e-19). `m - c_i` is exact, so the error is the
/// table's rounding and the series' few roundings: within 3 ulp of the exact
/// power (tested). The point is latency: these powers sit on the
/// controller's chain from the measurement to the torque, where `powf` and
/// `cbrt` cost about 26 ns each on the project's machine and this about half
/// (docs/PERFORMANCE.md).
#[derive(Debug)]
pub(crate) struct RationalPower {
    numerator: i64,
    denominator: i64,
    coefficients: [f64; 6],
    /// 2^(r/n) c_i^p for r in 0..n (row r), i in 0..128; the rows past n
    /// are unused (a fixed size, so that the index needs no bounds check).
    table: [[f64; POWER_INTERVALS]; MAX_DENOMINATOR],
}

/// The interval centres c_i = 1 + (i + 1/2) / 128 (exact in binary).
const CENTRES: [f64; POWER_INTERVALS] = centres_and_inverses().0;

/// 1 / c_i, rounded once as at run time (compile-time floating point is
/// IEEE arithmetic, round to nearest, so these are the bits a run-time
/// division gives: tested).
const INVERSE_CENTRES: [f64; POWER_INTERVALS] = centres_and_inverses().1;

const fn centres_and_inverses() -> ([f64; POWER_INTERVALS], [f64; POWER_INTERVALS]) {
    let mut c = [0.0; POWER_INTERVALS];
    let mut inv = [0.0; POWER_INTERVALS];
    let mut i = 0;
    while i < POWER_INTERVALS {
        c[i] = 1.0 + (i as f64 + 0.5) / POWER_INTERVALS as f64;
        inv[i] = 1.0 / c[i];
        i += 1;
    }
    (c, inv)
}

impl RationalPower {
    fn build(numerator: i64, denominator: i64) -> Self {
        assert!(0 < numerator && numerator < denominator);
        assert!(denominator == 3 || denominator == 5);
        let p = numerator as f64 / denominator as f64;
        let mut coefficients = [0.0; 6];
        let mut binomial = 1.0;
        for (k, c) in coefficients.iter_mut().enumerate() {
            binomial *= (p - k as f64) / (k + 1) as f64;
            *c = binomial;
        }
        let mut table = [[0.0; POWER_INTERVALS]; MAX_DENOMINATOR];
        for (r, row) in table.iter_mut().enumerate().take(denominator as usize) {
            for (t, ci) in row.iter_mut().zip(CENTRES) {
                // 2^(r/n) c_i^(a/n) as the n-th root of 2^r c_i^a, so that
                // p's own rounding (0.6 is not 3/5) does not enter.
                let base = 2f64.powi(r as i32) * ci.powi(numerator as i32);
                *t = base.powf(1.0 / denominator as f64);
            }
        }
        Self {
            numerator,
            denominator,
            coefficients,
            table,
        }
    }

    /// The table for gamma if it is one of 1/3, 2/3, 1/5, 2/5, 3/5, 4/5
    /// (as the nearest doubles).
    pub(crate) fn of(gamma: f64) -> Option<&'static RationalPower> {
        use std::sync::OnceLock;
        static TABLES: [OnceLock<RationalPower>; 6] = [const { OnceLock::new() }; 6];
        const EXPONENTS: [(i64, i64); 6] = [(1, 3), (2, 3), (1, 5), (2, 5), (3, 5), (4, 5)];
        let k = EXPONENTS
            .iter()
            .position(|&(a, n)| gamma == a as f64 / n as f64)?;
        let (a, n) = EXPONENTS[k];
        Some(TABLES[k].get_or_init(|| Self::build(a, n)))
    }

    /// x^p for x >= 0 (NaN for NaN; `powf`'s answer for zero, subnormal
    /// and infinite x).
    #[inline]
    pub(crate) fn eval(&self, x: f64) -> f64 {
        let bits = x.to_bits();
        // x in [MIN_POSITIVE, inf) as one unsigned comparison of the bits:
        // below it (zero, subnormals) the difference wraps above the span,
        // and the sign bit, infinities and NaNs lie above it.
        const LOW: u64 = f64::MIN_POSITIVE.to_bits();
        const SPAN: u64 = f64::INFINITY.to_bits() - LOW;
        if bits.wrapping_sub(LOW) >= SPAN {
            return x.powf(self.numerator as f64 / self.denominator as f64);
        }
        let i = ((bits >> 45) & (POWER_INTERVALS as u64 - 1)) as usize;
        let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
        let u = (m - CENTRES[i]) * INVERSE_CENTRES[i];
        let (q, r) = self.split_exponent((bits >> 52) as u32);
        let [k1, k2, k3, k4, k5, k6] = self.coefficients;
        // Estrin's scheme: short dependency chains.
        let u2 = u * u;
        let u4 = u2 * u2;
        let low = u * k1 + u2 * (k2 + u * k3);
        let high = u4 * ((k4 + u * k5) + u2 * k6);
        let series = 1.0 + (low + high);
        let scale = f64::from_bits(((q + 1023) as u64) << 52);
        self.table[r][i] * series * scale
    }

    /// (q, r) with a e = n q + r and 0 <= r < n (`div_euclid` and
    /// `rem_euclid` of a e by n), for the biased exponent `biased` = e + 1023
    /// of a normal x (1..=2046). Done on a e + 1024 n, which is > 0 for every
    /// normal x (a e >= -1022 a > -1024 n as a < n), so that an unsigned
    /// division by the constant n (a multiply and a shift, without the sign
    /// corrections of a signed one) gives it.
    #[inline]
    fn split_exponent(&self, biased: u32) -> (i64, usize) {
        let a = self.numerator as u32;
        let shifted = match self.denominator {
            3 => a * biased + 1024 * 3 - 1023 * a,
            _ => a * biased + 1024 * 5 - 1023 * a,
        };
        let (q, r) = match self.denominator {
            3 => (shifted / 3, shifted % 3),
            _ => (shifted / 5, shifted % 5),
        };
        (q as i64 - 1024, r as usize)
    }
}

/// [`fal`] with its constants computed once: the same function, for hot loops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Fal {
    power: Power,
    delta: f64,
    slope: f64,
}

impl Fal {
    /// fal(., gamma, delta).
    pub(crate) fn new(gamma: f64, delta: f64) -> Self {
        Self {
            power: Power::new(gamma),
            delta,
            slope: 1.0 / delta.powf(1.0 - gamma),
        }
    }

    /// fal(e, gamma, delta) (Eq. 16).
    #[inline(always)]
    pub(crate) fn eval(&self, e: f64) -> f64 {
        let a = e.abs();
        if a <= self.delta {
            e * self.slope
        } else {
            self.power.eval(a) * sign(e)
        }
    }
}

/// `|x|^p sign(x)` with the fast paths of [`Fal`] (Levant's terms).
#[inline]
pub(crate) fn sig_fast(x: f64, p: f64) -> f64 {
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

    fn ulps(a: f64, b: f64) -> u64 {
        a.to_bits().abs_diff(b.to_bits())
    }

    #[test]
    fn rational_powers_are_exact_to_a_few_ulp_over_the_whole_range() {
        // x^(a/n) = y iff y^n = x^a; checked in every binade on a grid of
        // mantissas (64 per binade plus the interval edges), against the
        // root computed by the library from the exact rational power.
        for (a, n) in [(1, 3), (2, 3), (1, 5), (2, 5), (3, 5), (4, 5)] {
            let power = RationalPower::of(a as f64 / n as f64).unwrap();
            let mut worst = 0;
            for e in -1022..1024 {
                for k in 0..=POWER_INTERVALS * 2 {
                    let x = (1.0 + k as f64 / (2 * POWER_INTERVALS) as f64) * 2f64.powi(e);
                    if !x.is_finite() {
                        continue;
                    }
                    let y = power.eval(x);
                    // Reference: y0 = x^(a/n) by `powf` with the rational
                    // exponent split as 2^(e a/n) m^(a/n) so that its own
                    // rounding of a/n stays small.
                    let m = x / 2f64.powi(e);
                    let ae = a * e;
                    let (q, r) = (ae.div_euclid(n), ae.rem_euclid(n));
                    let want = (2f64.powi(r) * m.powi(a)).powf(1.0 / n as f64) * 2f64.powi(q);
                    worst = worst.max(ulps(y, want));
                }
            }
            assert!(worst <= 3, "{a}/{n}: {worst} ulp");
        }
        let p = RationalPower::of(0.6).unwrap();
        assert_eq!(p.eval(0.0), 0.0);
        assert!(p.eval(f64::NAN).is_nan());
        assert_eq!(p.eval(f64::INFINITY), f64::INFINITY);
        assert_eq!(p.eval(1e-310), 1e-310f64.powf(0.6));
        assert!(RationalPower::of(0.61).is_none());
    }

    /// [`RationalPower::eval`] as first written (the centres from a
    /// `OnceLock` filled at run time, the exponent split by `div_euclid`),
    /// to check the present form against bit for bit.
    fn eval_as_first_written(p: &RationalPower, x: f64) -> f64 {
        if !(f64::MIN_POSITIVE..f64::INFINITY).contains(&x) {
            return x.powf(p.numerator as f64 / p.denominator as f64);
        }
        let (c, inv) = run_time_centres();
        let bits = x.to_bits();
        let e = (bits >> 52) as i64 - 1023;
        let i = ((bits >> 45) & (POWER_INTERVALS as u64 - 1)) as usize;
        let m = f64::from_bits((bits & 0x000f_ffff_ffff_ffff) | 0x3ff0_0000_0000_0000);
        let u = (m - c[i]) * inv[i];
        let ae = p.numerator * e;
        let (q, r) = (ae.div_euclid(p.denominator), ae.rem_euclid(p.denominator));
        let [k1, k2, k3, k4, k5, k6] = p.coefficients;
        let u2 = u * u;
        let u4 = u2 * u2;
        let low = u * k1 + u2 * (k2 + u * k3);
        let high = u4 * ((k4 + u * k5) + u2 * k6);
        let series = 1.0 + (low + high);
        let scale = f64::from_bits(((q + 1023) as u64) << 52);
        p.table[r as usize][i] * series * scale
    }

    /// The centres and their inverses as first computed, at run time.
    fn run_time_centres() -> ([f64; POWER_INTERVALS], [f64; POWER_INTERVALS]) {
        let mut c = [0.0; POWER_INTERVALS];
        let mut inv = [0.0; POWER_INTERVALS];
        for i in 0..POWER_INTERVALS {
            c[i] = 1.0 + (i as f64 + 0.5) / std::hint::black_box(POWER_INTERVALS) as f64;
            inv[i] = 1.0 / std::hint::black_box(c[i]);
        }
        (c, inv)
    }

    #[test]
    fn compile_time_centres_are_the_run_time_ones_bit_for_bit() {
        let (c, inv) = run_time_centres();
        for i in 0..POWER_INTERVALS {
            assert_eq!(CENTRES[i].to_bits(), c[i].to_bits(), "c_{i}");
            assert_eq!(INVERSE_CENTRES[i].to_bits(), inv[i].to_bits(), "1/c_{i}");
        }
    }

    #[test]
    fn rational_powers_are_the_first_form_bit_for_bit_in_every_binade() {
        // Every binade (all exponent splits, both denominators), at the
        // interval centres, edges and between, and the special inputs.
        for (a, n) in [(1, 3), (2, 3), (1, 5), (2, 5), (3, 5), (4, 5)] {
            let power = RationalPower::of(a as f64 / n as f64).unwrap();
            let mut xs = vec![
                0.0,
                -0.0,
                1e-310,
                f64::MIN_POSITIVE,
                f64::MIN_POSITIVE.next_down(),
                f64::MAX,
                f64::INFINITY,
                f64::NAN,
            ];
            for e in -1022..1024 {
                for k in 0..POWER_INTERVALS * 3 {
                    let m = 1.0 + (k as f64 + 0.37) / (3 * POWER_INTERVALS) as f64;
                    xs.push(m * 2f64.powi(e));
                }
                xs.push(2f64.powi(e));
                xs.push(2f64.powi(e).next_down());
            }
            for x in xs {
                let (y, z) = (power.eval(x), eval_as_first_written(power, x));
                assert_eq!(y.to_bits(), z.to_bits(), "{a}/{n}: x = {x:e}");
            }
        }
    }

    proptest! {
        #[test]
        fn rational_powers_are_the_first_form_bit_for_bit(x in 0.0f64..1e6, s in -300i32..300) {
            let x = x * 2f64.powi(s);
            for g in [1.0 / 3.0, 2.0 / 3.0, 0.2, 0.4, 0.6, 0.8] {
                let p = RationalPower::of(g).unwrap();
                prop_assert_eq!(p.eval(x).to_bits(), eval_as_first_written(p, x).to_bits());
            }
        }

        #[test]
        fn a_fixed_power_is_the_power(x in -1e3f64..1e3, eps in 1e-4f64..1e-2) {
            for g in [0.0, 0.2, 1.0 / 3.0, 0.5, 0.6, 2.0 / 3.0, 0.75, 1.0] {
                let p = Power::new(g);
                prop_assert_eq!(p.sig(x), sig_fast(x, g));
                let (sg, d) = p.sig_with_derivative(x, eps);
                prop_assert_eq!(sg, sig_fast(x, g));
                if x.abs() > eps {
                    prop_assert_eq!(d, g * p.eval(x.abs()) / x.abs());
                }
            }
        }

        #[test]
        fn rational_powers_agree_with_the_library_near_one(x in 1e-3f64..1e3) {
            // Near 1, powf's rounding of the exponent (0.6 is not 3/5) is
            // below an ulp, so the two agree closely.
            for g in [1.0 / 3.0, 2.0 / 3.0, 0.2, 0.4, 0.6, 0.8] {
                let (a, b) = (RationalPower::of(g).unwrap().eval(x), x.powf(g));
                prop_assert!(ulps(a, b) <= 4, "{}^{}: {} vs {}", x, g, a, b);
            }
            prop_assert!(ulps(RationalPower::of(1.0 / 3.0).unwrap().eval(x), x.cbrt()) <= 3);
        }

        #[test]
        fn fast_forms_equal_the_reference_ones(e in -10.0f64..10.0, delta in 1e-3f64..2.0, r in 0.05f64..0.95) {
            for gamma in [0.0, 1.0 / 3.0, 0.5, 2.0 / 3.0, 1.0, 0.2, 0.4, 0.6, 0.8] {
                let a = Fal::new(gamma, delta).eval(e);
                let b = fal(e, gamma, delta);
                prop_assert!((a - b).abs() <= 1e-12 * (1.0 + b.abs()), "gamma {}: {} vs {}", gamma, a, b);
                prop_assert!((sig_fast(e, gamma) - sig(e, gamma)).abs() <= 1e-12 * (1.0 + e.abs()));
            }
            let (s, d) = Power::new(r).sig_with_derivative(e, 1e-3);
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
