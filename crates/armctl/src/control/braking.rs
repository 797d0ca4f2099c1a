//! A sliding surface that brakes within the acceleration a torque limit
//! leaves: the proximate time-optimal servo (PTOS) of Workman (1987) and
//! Franklin, Powell & Workman (*Digital Control of Dynamic Systems*, 3rd ed.,
//! 1998) laid over the surface of Eq. 27. `docs/MODEL.md`, section 11b,
//! gives the derivation.
//!
//! On a surface s = X' + phi(X) the motion (s = 0) is X' = -phi(X), so it
//! needs the acceleration X'' = phi(X) phi'(X): for Eq. 27's
//! phi = alpha1 X + alpha2 sig^r(X) about alpha1^2 X, which grows with the
//! error. With the acceleration bounded by b (in units of X), the surface is
//! kept where phi phi' <= b and replaced, beyond the point x_l where
//! phi(x_l) phi'(x_l) = b, by the braking curve on which the motion
//! decelerates at exactly b:
//!
//! ```text
//! f(X) = phi(X)                                           |X| <= x_l
//! f(X) = sign(X) sqrt(phi(x_l)^2 + 2 b (|X| - x_l))        |X| >  x_l
//! f'(X) = b / |f(X)|                                      |X| >  x_l
//! ```
//!
//! f and f' are continuous at x_l (f' = b / phi(x_l) = phi'(x_l) there):
//! Workman's construction, with his linear inner surface replaced by the
//! paper's. The feedback acceleration is held in a box of accelerations
//! per joint inside which no joint's torque can reach its limit.

use crate::shaping::{sign, Power};
use crate::{JointDim, JointMatrix, JointStorage, JointVector};
use nalgebra::DefaultAllocator;
use serde::{Deserialize, Serialize};

/// How the sliding surface respects the torque limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Braking {
    /// Eq. 27's surface at every error (the paper's; the controller's torque
    /// limit acts only on the torque).
    None {},
    /// The PTOS surface with braking acceleration b = discount g_e A_i
    /// (g_e = dX/de, A_i the joint's share of the acceleration box), and
    /// the feedback acceleration held in the box. Without a torque limit it
    /// is Eq. 27's surface.
    ProximateTimeOptimal {
        /// Workman's acceleration discount factor, in (0, 1): the share of
        /// the available acceleration the braking curve uses; the rest is
        /// left to the reaching law (model error, the scaled error's drift h).
        discount: f64,
    },
}

/// The surface's shape phi(x) = alpha1 x + alpha2 sig^r(x) of Eq. 27 and
/// its (regularised) slope, for x >= 0, with the constants the join point's
/// search needs computed once.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SurfaceShape {
    alpha1: f64,
    alpha2: f64,
    sig_power: Power,
    sig_eps: f64,
    /// sig^r's slope frozen below eps, r eps^(r-1) (one `powf`, here
    /// rather than at every sample).
    frozen_sig_slope: f64,
    /// phi'(x) for x <= eps, alpha1 + alpha2 r eps^(r-1): the slope frozen
    /// below eps, the same bits as the law's beta there.
    frozen_slope: f64,
    /// phi(eps).
    phi_at_eps: f64,
    /// x -> x^(1/r): the start of the search below eps.
    inverse_power: Power,
}

impl SurfaceShape {
    /// The shape of Eq. 27's surface with gains alpha1 > 0, alpha2 >= 0, the
    /// power of sig^r and its regularisation eps > 0.
    pub(crate) fn new(alpha1: f64, alpha2: f64, sig_power: Power, sig_eps: f64) -> Self {
        let r = sig_power.exponent();
        let frozen_sig_slope = sig_power.sig_with_derivative(0.0, sig_eps).1;
        Self {
            alpha1,
            alpha2,
            sig_power,
            sig_eps,
            frozen_sig_slope,
            frozen_slope: alpha1 + alpha2 * frozen_sig_slope,
            phi_at_eps: alpha1 * sig_eps + alpha2 * sig_power.eval(sig_eps),
            inverse_power: Power::new(1.0 / r),
        }
    }

    /// (sig^r(x), its slope regularised below eps): the same values, bit
    /// for bit, as `Power::sig_with_derivative(x, eps)`, with the frozen
    /// slope computed once.
    #[inline]
    pub(crate) fn sig_with_derivative(&self, x: f64) -> (f64, f64) {
        let a = x.abs();
        let p = self.sig_power.eval(a);
        let d = if a > self.sig_eps {
            self.sig_power.exponent() * p / a
        } else {
            self.frozen_sig_slope
        };
        (p * sign(x), d)
    }

    /// (phi(x), phi'(x)) for x >= 0, phi' with sig^r's slope frozen below
    /// sig_eps (the law's beta, section 6 of docs/MODEL.md). The law
    /// computes them itself; the tests use this.
    #[cfg(test)]
    fn at(&self, x: f64) -> (f64, f64) {
        let (sg, dsg) = self.sig_power.sig_with_derivative(x, self.sig_eps);
        (
            self.alpha1 * x + self.alpha2 * sg,
            self.alpha1 + self.alpha2 * dsg,
        )
    }

    /// phi(x) for x >= 0.
    #[inline]
    fn phi(&self, x: f64) -> f64 {
        self.alpha1 * x + self.alpha2 * self.sig_power.eval(x)
    }
}

/// The point x_l > 0 where the surface's braking demand
/// g(x) = phi(x) phi'(x) reaches `b` (> 0), in (0, `above`] where
/// g(above) > b. It runs for every joint on the braking branch at every
/// sample, so it is solved by Newton's method, which a concave g makes
/// simple (a 47-step bisection was most of the repaired update's cost:
/// docs/PERFORMANCE.md, session 8).
///
/// g increases with x for r >= 1/2, which [`Braking`] needs (validated),
/// and is concave: above eps it is
/// `alpha1^2 x + alpha1 alpha2 (1 + r) x^r + alpha2^2 r x^(2r-1)`, a sum of
/// a linear and concave powers, and below
/// eps, where phi' is frozen at phi'(eps) = c, it is c phi(x), concave;
/// at eps its slope falls from c^2 to c^2 + phi phi''. On a concave
/// increasing function a Newton step from above the root lands below it,
/// and from below the iterates climb to it without passing it: no bracket
/// is needed once the first step stays in the region.
///
/// With alpha2 = 0 it is b / alpha1^2. Below eps the
/// equation is alpha1 x + alpha2 x^r = b / c, started from
/// (b / (c alpha2))^(1/r), which is above the root; otherwise g(x) = b,
/// started from b / alpha1^2 (above the root: phi >= alpha1 x and
/// phi' >= alpha1), with a step below eps replaced by a bisection of
/// (eps, x). Each stops when a step is below 1e-13 of x, where the
/// quadratic convergence has the root to a few ulp.
pub(crate) fn braking_point(shape: &SurfaceShape, b: f64, above: f64) -> f64 {
    let (a1, a2, eps) = (shape.alpha1, shape.alpha2, shape.sig_eps);
    let r = shape.sig_power.exponent();
    if a2 == 0.0 {
        // phi = alpha1 x: g = alpha1^2 x.
        return (b / (a1 * a1)).min(above);
    }
    if shape.phi_at_eps * shape.frozen_slope > b {
        let target = b / shape.frozen_slope;
        let mut x = shape.inverse_power.eval(target / a2).min(above).min(eps);
        for _ in 0..100 {
            let p = shape.sig_power.eval(x);
            let h = a1 * x + a2 * p - target;
            let dh = a1 + a2 * r * p / x;
            let mut next = x - h / dh;
            if next <= 0.0 || next.is_nan() {
                // Not reached in exact arithmetic (the first step from
                // above keeps x alpha2 r x^(r-1) / phi'(x) > 0); a guard.
                next = 0.5 * x;
            }
            if (next - x).abs() <= 1e-13 * x {
                return next;
            }
            x = next;
        }
        return x;
    }
    // Here the root is above eps.
    let lo = eps.min(above);
    let mut x = above.min(b / (a1 * a1));
    for _ in 0..100 {
        let p = shape.sig_power.eval(x);
        let phi = a1 * x + a2 * p;
        let slope = a1 + a2 * r * p / x;
        let curvature = (slope - a1) * (r - 1.0) / x;
        let g = phi * slope - b;
        let dg = slope * slope + phi * curvature;
        let mut next = x - g / dg;
        if next <= lo || next.is_nan() {
            next = 0.5 * (lo + x);
        }
        if (next - x).abs() <= 1e-13 * x {
            return next;
        }
        x = next;
    }
    x
}

/// The PTOS surface term f(X) and its slope f'(X) (see the module's
/// equations) with braking acceleration `b` (units of X per s^2, >= 0; inf
/// for none), from `phi` = phi(|X|) and `slope` = phi'(|X|) already
/// computed at X. Where phi phi' <= b they are returned as given.
pub(crate) fn braking_surface(
    shape: &SurfaceShape,
    x: f64,
    phi: f64,
    slope: f64,
    b: f64,
) -> (f64, f64) {
    if phi * slope <= b {
        return (phi * sign(x), slope);
    }
    if b <= 0.0 {
        // No acceleration at all: the surface asks for no motion.
        return (0.0, 0.0);
    }
    let a = x.abs();
    let xl = braking_point(shape, b, a);
    let phil = shape.phi(xl);
    let f = (phil * phil + 2.0 * b * (a - xl)).sqrt();
    (f * sign(x), b / f)
}

/// The box of feedback accelerations |w_j| <= A_j inside which every
/// joint's torque stays within its limit, whatever the signs:
///
/// ```text
/// m_i = max(limit_i - |tau_ff,i|, 0)        the torque margin of joint i
/// d_j = m_j / P_jj                          joint j's acceleration alone
/// rho = min(1, min_i m_i / sum_j |P_ij| d_j)
/// A_j = rho d_j
/// ```
///
/// so that |(P w)_i| <= sum_j |P_ij| A_j <= m_i for every i: the feedback
/// torque P w added to the feedforward tau_ff never passes a limit. One
/// joint: A = m / P. `margin` holds m (N m, >= 0, all finite), `p` the
/// inertia gain P (symmetric positive definite); any number of joints.
/// Written into `accel` (one value per joint, as `margin`), allocating
/// nothing.
pub(crate) fn acceleration_box_into<D: JointDim>(
    p: &JointMatrix<D>,
    margin: &JointVector<D>,
    accel: &mut JointVector<D>,
) where
    DefaultAllocator: JointStorage<D>,
{
    let n = margin.len();
    for j in 0..n {
        accel[j] = margin[j] / p[(j, j)];
    }
    let mut rho = 1.0f64;
    for i in 0..n {
        let load: f64 = (0..n).map(|j| p[(i, j)].abs() * accel[j]).sum();
        if load > 0.0 {
            rho = rho.min(margin[i] / load);
        }
    }
    for a in accel.iter_mut() {
        *a *= rho;
    }
}

/// The torque with a feedback acceleration `w` of which each joint keeps
/// its part inside the box `accel` (|w_c,j| <= A_j: within the limits by
/// construction) and the rest is scaled by the largest factor in [0, 1]
/// that keeps every joint within `limit`, as the `scale-feedback` mode does
/// with the whole feedback:
///
/// ```text
/// w_c = clamp(w, -A, A),  tau = tau_ff + P w_c + lambda P (w - w_c)
/// ```
///
/// Within the limits it is tau_ff + P w. A joint braking on its surface
/// (|w_j| <= A_j) keeps its whole acceleration however much another joint
/// asks for; scaling the whole feedback would cut its braking too. With
/// `scale` false the rest is not scaled (lambda = 1; the `clamp` mode then
/// clamps each joint's torque).
///
/// Written into caller buffers, allocating nothing: on return
/// `feedforward` holds tau_ff + P w_c, `rest` holds P (w - w_c), and the
/// result is lambda (1 with `scale` false), so that the torque is
/// `feedforward + lambda rest`. `kept` and `difference` are scratch (w_c
/// and w - w_c on return); every buffer has one value per joint.
#[allow(clippy::too_many_arguments)]
pub(crate) fn boxed_feedback_into<D: JointDim>(
    feedforward: &mut JointVector<D>,
    p: &JointMatrix<D>,
    w: &JointVector<D>,
    accel: &JointVector<D>,
    limit: &JointVector<D>,
    scale: bool,
    kept: &mut JointVector<D>,
    difference: &mut JointVector<D>,
    rest: &mut JointVector<D>,
) -> f64
where
    DefaultAllocator: JointStorage<D>,
{
    for j in 0..kept.len() {
        kept[j] = w[j].clamp(-accel[j], accel[j]);
        difference[j] = w[j] - kept[j];
    }
    // P w_c, added to the feedforward; then P (w - w_c).
    p.mul_to(kept, rest);
    for j in 0..rest.len() {
        feedforward[j] += rest[j];
    }
    p.mul_to(difference, rest);
    if !scale {
        return 1.0;
    }
    super::faftpc::feedback_scale(feedforward, rest, limit)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Matrix2, Vector2};

    fn shape() -> SurfaceShape {
        SurfaceShape::new(50.0, 5.0, Power::new(0.6), 1e-3)
    }

    /// The box of [`acceleration_box_into`] as a new vector.
    fn acceleration_box<D: JointDim>(p: &JointMatrix<D>, margin: &JointVector<D>) -> JointVector<D>
    where
        DefaultAllocator: JointStorage<D>,
    {
        let mut accel = margin.clone();
        acceleration_box_into(p, margin, &mut accel);
        accel
    }

    fn surface(x: f64, b: f64) -> (f64, f64) {
        let s = shape();
        let (p, dp) = s.at(x.abs());
        braking_surface(&s, x, p, dp, b)
    }

    #[test]
    fn near_zero_and_without_a_bound_it_is_the_papers_surface() {
        let s = shape();
        for x in [-0.3, -1e-2, -1e-4, 0.0, 1e-4, 1e-2, 0.3, 5.0] {
            let (p, dp) = s.at(f64::abs(x));
            assert_eq!(surface(x, f64::INFINITY), (p * sign(x), dp), "{x}");
        }
        // b = 500: x_l where phi phi' = 500 is about 0.146 (phi = 8.85, phi' = 56.5).
        let xl = braking_point(&s, 500.0, 10.0);
        let (p, dp) = s.at(xl);
        assert!((p * dp - 500.0).abs() < 1e-9, "{xl}");
        assert!(xl > 0.14 && xl < 0.15, "{xl}");
        for x in [0.0, 1e-3, 0.5 * xl, 0.999 * xl] {
            let (q, dq) = s.at(x);
            assert_eq!(surface(x, 500.0), (q, dq));
            assert_eq!(surface(-x, 500.0), (-q * sign(x), dq));
        }
    }

    /// The join point by plain bisection on phi phi' = b to 1e-15 relative
    /// width: an independent reference for [`braking_point`].
    fn join_by_bisection(shape: &SurfaceShape, b: f64, above: f64) -> f64 {
        let (mut lo, mut hi) = (0.0f64, above);
        for _ in 0..2000 {
            if hi - lo <= 1e-15 * hi {
                break;
            }
            let mid = 0.5 * (lo + hi);
            let (p, dp) = shape.at(mid);
            if p * dp > b {
                hi = mid;
            } else {
                lo = mid;
            }
        }
        0.5 * (lo + hi)
    }

    #[test]
    fn newtons_join_point_agrees_with_bisection_on_both_sides_of_eps() {
        for (r, eps, alpha2) in [
            (0.6, 1e-3, 5.0),
            (0.5, 1e-3, 5.0),
            (0.8, 1e-2, 40.0),
            (0.6, 1e-6, 0.0),
        ] {
            let s = SurfaceShape::new(50.0, alpha2, Power::new(r), eps);
            // From joins far below eps (the frozen slope) to far above it.
            for k in -40..=40 {
                let b = 10f64.powf(k as f64 * 0.25);
                let above = 1e6;
                let (pa, dpa) = s.at(above);
                if pa * dpa <= b {
                    continue;
                }
                let newton = braking_point(&s, b, above);
                let reference = join_by_bisection(&s, b, above);
                assert!(
                    (newton - reference).abs() <= 1e-12 * reference,
                    "r {r} eps {eps} b {b}: {newton} against {reference}"
                );
                let (p, dp) = s.at(newton);
                assert!((p * dp - b).abs() <= 1e-11 * b, "r {r} b {b}: {}", p * dp);
                // A bracket that ends just above the root gives the same point.
                let tight = braking_point(&s, b, reference * (1.0 + 1e-9));
                assert!((tight - reference).abs() <= 1e-12 * reference, "{tight}");
            }
        }
    }

    #[test]
    fn the_shapes_sig_is_powers_bit_for_bit() {
        for r in [0.5, 0.6, 0.75, 0.8] {
            let power = Power::new(r);
            let s = SurfaceShape::new(50.0, 5.0, power, 1e-3);
            for k in -300..=300 {
                let x = (k as f64 * 0.05).sinh() * 1e-4;
                let (a, b) = s.sig_with_derivative(x);
                let (c, d) = power.sig_with_derivative(x, 1e-3);
                assert_eq!(
                    (a.to_bits(), b.to_bits()),
                    (c.to_bits(), d.to_bits()),
                    "{r} {x}"
                );
            }
        }
    }

    #[test]
    fn the_surface_and_its_slope_are_continuous_at_the_join() {
        let s = shape();
        for b in [1.0, 30.0, 500.0, 1e4] {
            let xl = braking_point(&s, b, 1e3);
            let h = 1e-9 * xl.max(1e-6);
            let (f_in, d_in) = surface(xl - h, b);
            let (f_out, d_out) = surface(xl + h, b);
            assert!(
                (f_in - f_out).abs() < 1e-6 * f_in.abs(),
                "{b}: {f_in} {f_out}"
            );
            assert!((d_in - d_out).abs() < 1e-5 * d_in, "{b}: {d_in} {d_out}");
            // The slope is the derivative of f on the braking branch.
            let x = 3.0 * xl;
            let dx = 1e-6 * x;
            let numeric = (surface(x + dx, b).0 - surface(x - dx, b).0) / (2.0 * dx);
            let (f, d) = surface(x, b);
            assert!((numeric - d).abs() < 1e-6 * d, "{b}: {numeric} {d}");
            // On the braking branch the motion X' = -f decelerates at b.
            assert!((f * d - b).abs() < 1e-9 * b, "{b}");
        }
    }

    #[test]
    fn the_surface_is_odd_and_increasing() {
        let mut last = f64::NEG_INFINITY;
        for k in -400..=400 {
            let x = k as f64 * 0.01;
            let (f, d) = surface(x, 30.0);
            assert_eq!(f, -surface(-x, 30.0).0);
            assert!(f > last && d > 0.0, "{x}");
            last = f;
        }
    }

    /// x'' = u, |u| <= a_max, sampled at `period` with a zero-order hold;
    /// u = -(f'(x) x' + k s) held in [-a_max, a_max], s = x' + f(x): the
    /// exact sliding law of the controller on one joint. Returns the most
    /// negative x reached and the final (x, x').
    fn double_integrator(x0: f64, a_max: f64, discount: f64, braking: bool) -> (f64, f64, f64) {
        let s = shape();
        let period = 1e-3;
        let k = 33.0;
        let (mut x, mut v) = (x0, 0.0);
        let mut lowest = x0;
        for _ in 0..20_000 {
            let (p, dp) = s.at(x.abs());
            let (f, df) = if braking {
                braking_surface(&s, x, p, dp, discount * a_max)
            } else {
                (p * sign(x), dp)
            };
            let sv = v + f;
            let u = (-(df * v) - k * sv).clamp(-a_max, a_max);
            x += period * v + 0.5 * period * period * u;
            v += period * u;
            lowest = lowest.min(x);
        }
        (lowest, x, v)
    }

    #[test]
    fn on_a_bounded_double_integrator_it_brakes_without_overshoot() {
        for (x0, a_max) in [(1.0, 10.0), (1.4, 20.0), (10.0, 5.0), (0.2, 100.0)] {
            let (lowest, x, v) = double_integrator(x0, a_max, 0.5, true);
            // No overshoot beyond the sampling floor of the finite-time
            // term (measured 1.2e-4 rad at most here, against 0.64-9.1 rad
            // for Eq. 27's surface).
            assert!(lowest > -2e-4, "{x0}, {a_max}: {lowest}");
            assert!(x.abs() < 1e-6 && v.abs() < 1e-4, "{x0}, {a_max}: {x} {v}");
            // Eq. 27's surface under the same bound overshoots where its
            // braking demand alpha1^2 x0 is far beyond a_max (at 5 times,
            // x0 = 0.2, the overshoot is 1.5e-5 rad).
            if 2500.0 * x0 > 20.0 * a_max {
                let (lowest, _, _) = double_integrator(x0, a_max, 0.5, false);
                assert!(lowest < -0.05 * x0, "{x0}, {a_max}: {lowest}");
            }
        }
    }

    #[test]
    fn the_box_keeps_every_sign_pattern_within_the_margins() {
        let cases = [
            (
                Matrix2::new(9.94, 5.02, 5.02, 3.4),
                Vector2::new(94.0, 46.0),
            ),
            (Matrix2::new(2.0, 0.0, 0.0, 1.0), Vector2::new(10.0, 3.0)),
            (Matrix2::new(1.0, -0.9, -0.9, 1.0), Vector2::new(1.0, 0.0)),
        ];
        for (p, m) in cases {
            let a = acceleration_box(&p, &m);
            for (s1, s2) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
                let tau = p * Vector2::new(s1 * a[0], s2 * a[1]);
                for i in 0..2 {
                    assert!(tau[i].abs() <= m[i] * (1.0 + 1e-12), "{p} {m}: {tau}");
                }
            }
            // At least one margin is used up: the box is the largest of its shape.
            let used = (0..2)
                .map(|i| (0..2).map(|j| p[(i, j)].abs() * a[j]).sum::<f64>() / m[i].max(1e-300))
                .fold(0.0f64, f64::max);
            assert!(
                m.iter().any(|x| *x == 0.0) || (used - 1.0).abs() < 1e-12,
                "{used}"
            );
        }
        // Decoupled joints each get margin / inertia.
        let a = acceleration_box(&Matrix2::new(2.0, 0.0, 0.0, 1.0), &Vector2::new(10.0, 3.0));
        assert_eq!(a, Vector2::new(5.0, 3.0));
    }

    #[test]
    fn the_boxed_feedback_keeps_a_braking_joint_and_scales_the_rest() {
        let p = Matrix2::new(2.0, 0.5, 0.5, 1.0);
        let limit = Vector2::new(10.0, 10.0);
        let accel = acceleration_box(&p, &Vector2::new(8.0, 8.0));
        let run = |ff: Vector2, w: Vector2, scale: bool| {
            let mut base = ff;
            let (mut kept, mut difference, mut rest) =
                (Vector2::zeros(), Vector2::zeros(), Vector2::zeros());
            let lambda = boxed_feedback_into(
                &mut base,
                &p,
                &w,
                &accel,
                &limit,
                scale,
                &mut kept,
                &mut difference,
                &mut rest,
            );
            (base + rest * lambda, lambda, kept)
        };
        // Inside the box: the law's torque, lambda 1.
        let ff = Vector2::new(2.0, -2.0);
        let w = Vector2::new(0.5 * accel[0], -0.5 * accel[1]);
        let (tau, lambda, _) = run(ff, w, true);
        assert_eq!(lambda, 1.0);
        assert!((tau - (ff + p * w)).norm() < 1e-12, "{tau}");
        // Joint 2 asks for far more: joint 1 keeps its whole acceleration
        // (its part of the box), joint 2's excess is scaled to the limit.
        let w = Vector2::new(0.5 * accel[0], 100.0);
        let (tau, lambda, kept) = run(ff, w, true);
        assert_eq!(kept, Vector2::new(w[0], accel[1]));
        assert!(lambda > 0.0 && lambda < 1.0, "{lambda}");
        assert!(
            tau.iter()
                .zip(&limit)
                .all(|(t, l)| t.abs() <= l * (1.0 + 1e-12)),
            "{tau}"
        );
        assert!(
            tau.iter()
                .zip(&limit)
                .any(|(t, l)| (t.abs() - l).abs() < 1e-9),
            "the largest factor reaches a limit: {tau}"
        );
        // Unscaled, the torque is the law's whatever the limit.
        let (tau, lambda, _) = run(ff, w, false);
        assert_eq!(lambda, 1.0);
        assert!((tau - (ff + p * w)).norm() < 1e-9, "{tau}");
    }

    #[test]
    fn the_box_carries_to_n_joints() {
        let p =
            nalgebra::DMatrix::from_row_slice(3, 3, &[4.0, 1.0, 0.5, 1.0, 2.0, 0.3, 0.5, 0.3, 1.0]);
        let m = nalgebra::DVector::from_vec(vec![40.0, 20.0, 5.0]);
        let a = acceleration_box(&p, &m);
        for k in 0..8 {
            let w =
                nalgebra::DVector::from_fn(3, |j, _| if k & (1 << j) != 0 { a[j] } else { -a[j] });
            let tau = &p * w;
            for i in 0..3 {
                assert!(tau[i].abs() <= m[i] * (1.0 + 1e-12), "{tau}");
            }
        }
    }
}
