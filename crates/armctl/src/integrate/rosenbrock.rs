//! A Rosenbrock-W method for stiff systems: ROS34PW2 (Rang & Angermann,
//! "New Rosenbrock W-methods of order 3 for partial differential algebraic
//! equations of index 1", BIT 45 (2005) 761-787): four stages, order 3
//! with an embedded method of order 2 for the error estimate, stiffly
//! accurate and L-stable, and of order 3 *as a W-method*, i.e. with any
//! matrix in place of the Jacobian. That is what lets the arm hand it a
//! cheap structured Jacobian (the friction's derivatives and the mass
//! matrix, without the derivatives of gravity and Coriolis terms).
//!
//! A step from (t, y) with step size h solves, for i = 1..4,
//!
//! (I / (h gamma) - J) u_i = f(y + sum_{j<i} a_ij u_j) + sum_{j<i} (c_ij / h) u_j,
//!
//! and y1 = y + sum m_i u_i, with the error estimate sum (m_i - mhat_i) u_i:
//! the transformed form of Hairer & Wanner, *Solving ODEs II*, IV.7
//! (7.25), in the variables u_i = h sum_{j<=i} gamma_ij k_j, which spares
//! the products J u. The coefficients a, c, m, mhat follow from the
//! published alpha_ij, gamma_ij, b_i, bhat_i (below, as printed in the
//! paper) by a = alpha Gamma^-1, c = diag(1/gamma) - Gamma^-1, m = b Gamma^-1,
//! mhat = bhat Gamma^-1, computed once in [`Tableau::ros34pw2`].

// The coefficients below as printed (17 digits), whatever a double keeps.
#![allow(clippy::excessive_precision)]

use super::{
    check_progress, error_norm, initial_step, HeldInputSystem, Integrator, IntervalEnd,
    JacobianHooks, OdeSystem, Plain, SolverStats,
};
use crate::error::{Error, Result};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OMatrix, OVector};

/// gamma (the diagonal of Gamma).
const GAMMA: f64 = 4.358_665_215_084_590_0e-1;
/// alpha_ij (strictly lower triangular).
const ALPHA: [[f64; 4]; 4] = [
    [0.0, 0.0, 0.0, 0.0],
    [8.717_330_430_169_180_1e-1, 0.0, 0.0, 0.0],
    [
        8.445_706_001_536_942_3e-1,
        -1.129_906_423_648_418_5e-1,
        0.0,
        0.0,
    ],
    [0.0, 0.0, 1.0, 0.0],
];
/// gamma_ij (lower triangular, gamma on the diagonal).
const GAMMA_IJ: [[f64; 4]; 4] = [
    [GAMMA, 0.0, 0.0, 0.0],
    [-8.717_330_430_169_180_1e-1, GAMMA, 0.0, 0.0],
    [
        -9.033_805_701_304_408_2e-1,
        5.418_067_238_809_532_6e-2,
        GAMMA,
        0.0,
    ],
    [
        2.421_238_070_609_534_6e-1,
        -1.223_250_583_904_514_7,
        5.452_602_553_351_021_4e-1,
        GAMMA,
    ],
];
/// b_i (order 3).
const B: [f64; 4] = [
    2.421_238_070_609_534_6e-1,
    -1.223_250_583_904_514_7,
    1.545_260_255_335_102_0,
    4.358_665_215_084_590_0e-1,
];
/// bhat_i (the embedded method, order 2).
const B_HAT: [f64; 4] = [
    3.781_090_314_581_936_9e-1,
    -9.604_229_221_242_317_8e-2,
    0.5,
    2.179_332_607_542_295_0e-1,
];

/// The method in the transformed variables (see the module's notes).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Tableau {
    /// a_ij = (alpha Gamma^-1)_ij, j < i.
    a: [[f64; 4]; 4],
    /// c_ij = -(Gamma^-1)_ij, j < i.
    c: [[f64; 4]; 4],
    /// m_i = (b Gamma^-1)_i.
    m: [f64; 4],
    /// m_i - mhat_i: the error estimate's weights.
    e: [f64; 4],
    /// alpha_i = sum_j alpha_ij: the stages' times, in steps.
    alpha: [f64; 4],
}

impl Tableau {
    /// ROS34PW2's published coefficients, transformed.
    // Index loops read as the formulas they are.
    #[allow(clippy::needless_range_loop)]
    pub(crate) fn ros34pw2() -> Self {
        // Gamma^-1 by forward substitution (Gamma is lower triangular).
        let mut inv = [[0.0; 4]; 4];
        for j in 0..4 {
            inv[j][j] = 1.0 / GAMMA_IJ[j][j];
            for i in j + 1..4 {
                let s: f64 = (j..i).map(|k| GAMMA_IJ[i][k] * inv[k][j]).sum();
                inv[i][j] = -s / GAMMA_IJ[i][i];
            }
        }
        let mut t = Tableau {
            a: [[0.0; 4]; 4],
            c: [[0.0; 4]; 4],
            m: [0.0; 4],
            e: [0.0; 4],
            alpha: [0.0; 4],
        };
        for i in 0..4 {
            for j in 0..i {
                t.a[i][j] = (0..4).map(|k| ALPHA[i][k] * inv[k][j]).sum();
                t.c[i][j] = -inv[i][j];
            }
            t.alpha[i] = ALPHA[i].iter().sum();
        }
        for j in 0..4 {
            t.m[j] = (0..4).map(|i| B[i] * inv[i][j]).sum();
            let m_hat: f64 = (0..4).map(|i| B_HAT[i] * inv[i][j]).sum();
            t.e[j] = t.m[j] - m_hat;
        }
        t
    }
}

/// The vectors of a ROS34PW2 step ([`ros_step`]), kept from step to step
/// so that a step allocates nothing: the stage's point and slope, a sum,
/// the four increments u_i, and the step's results.
#[derive(Debug, Clone)]
pub(crate) struct RosWork<D: Dim>
where
    DefaultAllocator: Allocator<D>,
{
    y_stage: OVector<f64, D>,
    f_stage: OVector<f64, D>,
    sum: OVector<f64, D>,
    u1: OVector<f64, D>,
    u2: OVector<f64, D>,
    u3: OVector<f64, D>,
    u4: OVector<f64, D>,
    /// The new state.
    pub(crate) y_new: OVector<f64, D>,
    /// The error estimate (order-3 minus order-2 solution).
    pub(crate) err: OVector<f64, D>,
}

impl<D: Dim> RosWork<D>
where
    DefaultAllocator: Allocator<D>,
{
    /// Vectors of y's shape.
    pub(crate) fn like(y: &OVector<f64, D>) -> Self {
        Self {
            y_stage: y.clone(),
            f_stage: y.clone(),
            sum: y.clone(),
            u1: y.clone(),
            u2: y.clone(),
            u3: y.clone(),
            u4: y.clone(),
            y_new: y.clone(),
            err: y.clone(),
        }
    }
}

/// x = start + sum_j w_j u_j, summed left to right (x.axpy(w, u, 1) is
/// x + w u, the same bits as the written-out sum).
#[inline]
fn combine_into<D: Dim>(
    x: &mut OVector<f64, D>,
    start: &OVector<f64, D>,
    terms: &[(f64, &OVector<f64, D>)],
) where
    DefaultAllocator: Allocator<D>,
{
    x.copy_from(start);
    for (w, u) in terms {
        x.axpy(*w, u, 1.0);
    }
}

/// f + (sum_j c_j u_j) / h, into f, the sum formed in `sum`.
#[inline]
fn add_scaled<D: Dim>(
    f: &mut OVector<f64, D>,
    sum: &mut OVector<f64, D>,
    h: f64,
    terms: &[(f64, &OVector<f64, D>)],
) where
    DefaultAllocator: Allocator<D>,
{
    let (first, rest) = terms.split_first().expect("a term");
    // first.1 * first.0, element by element.
    sum.copy_from(first.1);
    *sum *= first.0;
    for (w, u) in rest {
        sum.axpy(*w, u, 1.0);
    }
    *sum /= h;
    *f += &*sum;
}

/// One ROS34PW2 step from (t, y) with slope `f0` = f(t, y), the system's
/// step cache, its Jacobian and the factor of I / (h gamma) - J: the new
/// state and the error estimate (order-3 minus order-2 solution) in
/// `work.y_new` and `work.err`.
#[allow(clippy::too_many_arguments)]
pub(crate) fn ros_step<D: Dim, S: JacobianHooks<D>>(
    tab: &Tableau,
    system: &S,
    cache: &S::StepCache,
    jacobian: &S::Jacobian,
    factor: &S::Factor,
    t: f64,
    y: &OVector<f64, D>,
    f0: &OVector<f64, D>,
    h: f64,
    work: &mut RosWork<D>,
) where
    DefaultAllocator: Allocator<D>,
{
    let (a, c) = (&tab.a, &tab.c);
    let RosWork {
        y_stage,
        f_stage,
        sum,
        u1,
        u2,
        u3,
        u4,
        y_new,
        err,
    } = work;
    let solve =
        |b: &OVector<f64, D>, x: &mut OVector<f64, D>| system.solve_into(jacobian, factor, b, x);
    let f = |i: usize, y: &OVector<f64, D>, out: &mut OVector<f64, D>| {
        system.rhs_in_step_into(cache, t + tab.alpha[i] * h, y, out)
    };
    solve(f0, u1);
    combine_into(y_stage, y, &[(a[1][0], u1)]);
    f(1, y_stage, f_stage);
    f_stage.axpy(c[1][0] / h, u1, 1.0);
    solve(f_stage, u2);
    combine_into(y_stage, y, &[(a[2][0], u1), (a[2][1], u2)]);
    f(2, y_stage, f_stage);
    add_scaled(f_stage, sum, h, &[(c[2][0], u1), (c[2][1], u2)]);
    solve(f_stage, u3);
    combine_into(y_stage, y, &[(a[3][0], u1), (a[3][1], u2), (a[3][2], u3)]);
    f(3, y_stage, f_stage);
    add_scaled(
        f_stage,
        sum,
        h,
        &[(c[3][0], u1), (c[3][1], u2), (c[3][2], u3)],
    );
    solve(f_stage, u4);
    let (m, e) = (&tab.m, &tab.e);
    combine_into(y_new, y, &[(m[0], u1), (m[1], u2), (m[2], u3), (m[3], u4)]);
    // u1 * e[0], element by element, then the rest.
    err.copy_from(u1);
    *err *= e[0];
    for (w, u) in [(e[1], &*u2), (e[2], &*u3), (e[3], &*u4)] {
        err.axpy(w, u, 1.0);
    }
}

/// Adaptive ROS34PW2 with exact stops: a linearly implicit method for
/// stiff systems (see the module's notes and `docs/MODEL.md`).
///
/// Like [`super::DormandPrince`] it stops exactly at the end of each call
/// and carries its step size over to the next. A step costs one
/// Jacobian (the system's structured one in
/// [`Integrator::integrate_interval`], forward differences in
/// [`Integrator::integrate`]), one factorisation per attempt and four
/// right-hand sides (the first at the step's start, reused by a retry).
#[derive(Debug, Clone)]
pub struct Rosenbrock {
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps_per_call: u64,
    h: Option<f64>,
    stats: SolverStats,
    tableau: Tableau,
}

impl Rosenbrock {
    /// A solver with relative and absolute tolerances: rtol in [1e-14, 1),
    /// atol > 0, as for [`super::DormandPrince::new`].
    pub fn new(rtol: f64, atol: f64) -> Result<Self> {
        // The same checks and messages as Dormand-Prince's.
        super::DormandPrince::new(rtol, atol)?;
        Ok(Self {
            rtol,
            atol,
            max_step: f64::INFINITY,
            max_steps_per_call: 1_000_000,
            h: None,
            stats: SolverStats::default(),
            tableau: Tableau::ros34pw2(),
        })
    }

    /// Caps the step size (s).
    pub fn with_max_step(mut self, max_step: f64) -> Self {
        self.max_step = max_step;
        self
    }

    /// The step size that the next call will try first, if known.
    pub fn current_step(&self) -> Option<f64> {
        self.h
    }

    /// Advances `y` from `t0` to exactly `t1`.
    fn advance<D: Dim, S: JacobianHooks<D>>(
        &mut self,
        system: &S,
        t0: f64,
        t1: f64,
        y: &mut OVector<f64, D>,
    ) -> Result<()>
    where
        DefaultAllocator: Allocator<D>,
    {
        if t1.is_nan() || t0.is_nan() || t1 <= t0 {
            return Err(Error::Integration {
                t: t0,
                reason: format!("end time {t1} is not after start time {t0}"),
            });
        }
        let mut t = t0;
        let mut h = self.h.unwrap_or(f64::NAN);
        let mut steps = 0u64;
        let mut work = RosWork::like(y);
        loop {
            // A new starting point: its cache, slope and Jacobian, kept
            // through rejected attempts.
            let cache = system.step_cache(t, y);
            let f0 = system.rhs_in_step(&cache, t, y);
            self.stats.rhs_calls += 1;
            if !f0.iter().all(|x| x.is_finite()) {
                self.h = None;
                return Err(Error::Integration {
                    t,
                    reason: "non-finite right-hand side".into(),
                });
            }
            if h.is_nan() {
                let (h0, calls) = initial_step(system, t, y, &f0, self.rtol, self.atol, 1.0 / 3.0);
                self.stats.rhs_calls += calls;
                h = h0;
            }
            h = h.min(self.max_step);
            let jacobian = system.jacobian(&cache, t, y, &f0);
            self.stats.jacobians += 1;
            self.stats.rhs_calls += system.jacobian_rhs_calls(y.len());
            let mut last_rejected = false;
            loop {
                let remaining = t1 - t;
                // Stop exactly at t1; stretch the last step by up to 1 %.
                let clamped = h >= remaining * 0.99;
                let h_try = if clamped { remaining } else { h };
                steps += 1;
                let attempt = system
                    .factor(&jacobian, 1.0 / (h_try * GAMMA))
                    .map(|factor| {
                        self.stats.factorizations += 1;
                        self.stats.rhs_calls += 3;
                        ros_step(
                            &self.tableau,
                            system,
                            &cache,
                            &jacobian,
                            &factor,
                            t,
                            y,
                            &f0,
                            h_try,
                            &mut work,
                        );
                        error_norm(self.rtol, self.atol, y, &work.y_new, &work.err)
                    });
                let accepted = match attempt {
                    Some(en)
                        if en.is_finite()
                            && en <= 1.0
                            && work.y_new.iter().all(|x| x.is_finite()) =>
                    {
                        self.stats.accepted += 1;
                        let fac_max = if last_rejected { 1.0 } else { 5.0 };
                        let proposal = (h_try * step_factor(en, fac_max)).min(self.max_step);
                        h = if clamped { proposal.max(h) } else { proposal };
                        y.copy_from(&work.y_new);
                        true
                    }
                    other => {
                        self.stats.rejected += 1;
                        let fac = match other {
                            Some(en) if en.is_finite() => step_factor(en, 1.0),
                            _ => 0.1,
                        };
                        h = h_try * fac;
                        last_rejected = true;
                        false
                    }
                };
                if accepted && clamped {
                    self.h = Some(h);
                    return Ok(());
                }
                if let Err(e) = check_progress(t, h, steps, self.max_steps_per_call) {
                    self.h = None;
                    return Err(e);
                }
                if accepted {
                    t += h_try;
                    break;
                }
            }
        }
    }
}

/// 0.9 en^(-1/3) clamped to [0.2, fac_max]: the error estimate is of
/// order h^3 (the embedded method's order 2, plus one).
#[inline]
fn step_factor(en: f64, fac_max: f64) -> f64 {
    if en == 0.0 {
        fac_max
    } else {
        (0.9 / libm::cbrt(en)).clamp(0.2, fac_max)
    }
}

impl<D: Dim> Integrator<D> for Rosenbrock
where
    DefaultAllocator: Allocator<D>,
{
    /// With a Jacobian by forward differences (dense, one right-hand side
    /// per component, counted in [`SolverStats::rhs_calls`]).
    fn integrate<S: OdeSystem<D>>(
        &mut self,
        system: &S,
        t0: f64,
        t1: f64,
        y: &mut OVector<f64, D>,
    ) -> Result<()> {
        self.advance(&Plain(system), t0, t1, y)
    }

    /// With the system's structured Jacobian. Every interval's first slope
    /// is evaluated (the method has no slope at the end of a step to
    /// derive it from), so `last` is left `None`.
    fn integrate_interval<S: HeldInputSystem<D>>(
        &mut self,
        system: &S,
        t0: f64,
        t1: f64,
        y: &mut OVector<f64, D>,
        last: &mut Option<IntervalEnd<D, S>>,
    ) -> Result<()> {
        *last = None;
        self.advance(system, t0, t1, y)
    }

    fn reset(&mut self) {
        self.h = None;
        self.stats = SolverStats::default();
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}

/// LU factorisation with partial pivoting of a square matrix in place (the
/// unit lower factor below the diagonal, the upper factor on and above
/// it), recording the row swaps in `perm`; false if a pivot is zero or
/// not finite. For the small joint-space systems of the arm's Jacobian,
/// on the stack for a fixed joint count. Works on the column-major
/// storage directly (no bounds checks per entry); each entry's update is
/// the same arithmetic as the textbook row loop.
pub(crate) fn lu_in_place<D: Dim>(m: &mut OMatrix<f64, D, D>, perm: &mut OVector<usize, D>) -> bool
where
    DefaultAllocator: Allocator<D, D> + Allocator<D>,
{
    let n = m.nrows();
    let a = m.as_mut_slice();
    let perm = perm.as_mut_slice();
    macro_rules! fixed {
        ($($k:literal)*) => {
            match n {
                $($k => return lu_in_place_fixed::<$k>(a, perm),)*
                _ => {}
            }
        };
    }
    fixed!(1 2 3 4 5 6 7 8);
    for k in 0..n {
        let column_k = &a[k * n..(k + 1) * n];
        let mut p = k;
        for i in k + 1..n {
            if column_k[i].abs() > column_k[p].abs() {
                p = i;
            }
        }
        perm[k] = p;
        if p != k {
            for column in a.chunks_exact_mut(n) {
                column.swap(p, k);
            }
        }
        let pivot = a[k + k * n];
        if pivot == 0.0 || !pivot.is_finite() {
            return false;
        }
        let (left, right) = a.split_at_mut((k + 1) * n);
        let below_k = &mut left[k * n + k + 1..];
        for l in below_k.iter_mut() {
            *l /= pivot;
        }
        for column_j in right.chunks_exact_mut(n) {
            let akj = column_j[k];
            for (aij, lik) in column_j[k + 1..].iter_mut().zip(below_k.iter()) {
                *aij -= lik * akj;
            }
        }
    }
    true
}

/// [`lu_in_place`] for n = N known when compiling (the joint counts of up
/// to [`crate::plant::STACK_JOINTS`] joints): the same arithmetic in the
/// same order, on fixed-size columns (no bounds checks, loops unrolled).
// Index loops over fixed-size arrays, as the formulas read; unrolled.
#[allow(clippy::needless_range_loop)]
fn lu_in_place_fixed<const N: usize>(a: &mut [f64], perm: &mut [usize]) -> bool {
    let (columns, _) = a.as_chunks_mut::<N>();
    let columns: &mut [[f64; N]; N] = columns.try_into().expect("an N x N matrix");
    let perm: &mut [usize; N] = perm.try_into().expect("N row swaps");
    for k in 0..N {
        let mut p = k;
        for i in k + 1..N {
            if columns[k][i].abs() > columns[k][p].abs() {
                p = i;
            }
        }
        perm[k] = p;
        if p != k {
            for column in columns.iter_mut() {
                column.swap(p, k);
            }
        }
        let pivot = columns[k][k];
        if pivot == 0.0 || !pivot.is_finite() {
            return false;
        }
        for i in k + 1..N {
            columns[k][i] /= pivot;
        }
        let column_k = columns[k];
        for column_j in columns[k + 1..].iter_mut() {
            let akj = column_j[k];
            for i in k + 1..N {
                column_j[i] -= column_k[i] * akj;
            }
        }
    }
    true
}

/// [`lu_solve_slice`] for n = N known when compiling: the same sums in the
/// same order, on fixed-size columns.
// Index loops over fixed-size arrays, as the formulas read; unrolled.
#[allow(clippy::needless_range_loop)]
fn lu_solve_fixed<const N: usize>(lu: &[f64], perm: &[usize], x: &mut [f64]) {
    let (columns, _) = lu.as_chunks::<N>();
    let columns: &[[f64; N]; N] = columns.try_into().expect("an N x N factor");
    let x: &mut [f64; N] = x.try_into().expect("N entries");
    for (k, &p) in perm.iter().enumerate() {
        x.swap(k, p);
    }
    for j in 0..N {
        let xj = x[j];
        for i in j + 1..N {
            x[i] -= columns[j][i] * xj;
        }
    }
    for j in (0..N).rev() {
        let xj = x[j] / columns[j][j];
        x[j] = xj;
        for i in 0..j {
            x[i] -= columns[j][i] * xj;
        }
    }
}

/// Solves with a factor of [`lu_in_place`], in place, on the storage: `lu` the n x n factor column after column,
/// `perm` its row swaps, `x` (n entries) the right-hand side, overwritten
/// with the solution. Both triangular sweeps go column by column (x_i -=
/// l_ij x_j for i below j, then x_j /= u_jj and x_i -= u_ij x_j for i
/// above j), along the storage's contiguous columns.
pub(crate) fn lu_solve_slice(lu: &[f64], perm: &[usize], x: &mut [f64]) {
    let n = x.len();
    assert!(lu.len() == n * n && perm.len() == n, "an {n} x {n} factor");
    macro_rules! fixed {
        ($($k:literal)*) => {
            match n {
                $($k => return lu_solve_fixed::<$k>(lu, perm, x),)*
                _ => {}
            }
        };
    }
    fixed!(1 2 3 4 5 6 7 8);
    for (k, &p) in perm.iter().enumerate() {
        x.swap(k, p);
    }
    for (j, column) in lu.chunks_exact(n).enumerate() {
        let (head, tail) = x.split_at_mut(j + 1);
        let xj = head[j];
        for (xi, lij) in tail.iter_mut().zip(&column[j + 1..]) {
            *xi -= lij * xj;
        }
    }
    for (j, column) in lu.chunks_exact(n).enumerate().rev() {
        let (head, tail) = x.split_at_mut(j);
        let xj = tail[0] / column[j];
        tail[0] = xj;
        for (xi, uij) in head.iter_mut().zip(column) {
            *xi -= uij * xj;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::super::{DormandPrince, StepHooks};
    use super::*;
    use nalgebra::{SVector, Vector2};

    /// Fixed steps through the hooks of `system` (no error control).
    fn fixed<D: Dim, S: JacobianHooks<D>>(
        system: &S,
        t0: f64,
        t1: f64,
        steps: usize,
        y: &mut OVector<f64, D>,
    ) where
        DefaultAllocator: Allocator<D>,
    {
        let tab = Tableau::ros34pw2();
        let h = (t1 - t0) / steps as f64;
        for k in 0..steps {
            let t = t0 + k as f64 * h;
            let cache = system.step_cache(t, y);
            let f0 = system.rhs_in_step(&cache, t, y);
            let jac = system.jacobian(&cache, t, y, &f0);
            let factor = system.factor(&jac, 1.0 / (h * GAMMA)).unwrap();
            let mut work = RosWork::like(y);
            ros_step(&tab, system, &cache, &jac, &factor, t, y, &f0, h, &mut work);
            *y = work.y_new;
        }
    }

    /// Prothero-Robinson, y' = lambda (y - phi(t)) + phi'(t) with
    /// phi = sin t: y = sin t for y(0) = 0, whatever lambda. Written
    /// autonomously, (t, y), with J = [[0, 0], [jt, lambda scale]]: `scale`
    /// = 1 and the exact jt is the Jacobian, anything else an approximate
    /// one for the W-method.
    struct ProtheroRobinson {
        lambda: f64,
        scale: f64,
        exact_time_column: bool,
    }

    impl OdeSystem<nalgebra::U2> for ProtheroRobinson {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            let (s, c) = y[0].sin_cos();
            Vector2::new(1.0, self.lambda * (y[1] - s) + c)
        }
    }

    impl StepHooks<nalgebra::U2> for ProtheroRobinson {
        type StepCache = ();
        fn step_cache(&self, _t: f64, _y: &Vector2<f64>) {}
        fn rhs_in_step(&self, _c: &(), t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            self.rhs(t, y)
        }
    }

    impl JacobianHooks<nalgebra::U2> for ProtheroRobinson {
        type Jacobian = nalgebra::Matrix2<f64>;
        type Factor = nalgebra::Matrix2<f64>;
        fn jacobian(
            &self,
            _c: &(),
            _t: f64,
            y: &Vector2<f64>,
            _f: &Vector2<f64>,
        ) -> Self::Jacobian {
            let (s, c) = y[0].sin_cos();
            let jt = if self.exact_time_column {
                -self.lambda * c - s
            } else {
                0.0
            };
            nalgebra::Matrix2::new(0.0, 0.0, jt, self.lambda * self.scale)
        }
        fn factor(&self, j: &Self::Jacobian, shift: f64) -> Option<Self::Factor> {
            (nalgebra::Matrix2::identity() * shift - j).try_inverse()
        }
        fn solve(&self, _j: &Self::Jacobian, f: &Self::Factor, b: &Vector2<f64>) -> Vector2<f64> {
            f * b
        }
    }

    fn observed_orders(system: &ProtheroRobinson, t1: f64, steps: &[usize]) -> Vec<f64> {
        let errs: Vec<f64> = steps
            .iter()
            .map(|&n| {
                let mut y = Vector2::new(0.0, 0.0);
                fixed(system, 0.0, t1, n, &mut y);
                (y[1] - t1.sin()).abs()
            })
            .collect();
        errs.windows(2)
            .zip(steps.windows(2))
            .map(|(e, n)| (e[0] / e[1]).ln() / (n[1] as f64 / n[0] as f64).ln())
            .collect()
    }

    #[test]
    fn the_transformed_tableau_is_the_published_method() {
        // Order conditions of the published coefficients (Hairer & Wanner
        // IV.7, Table 7.1, beta_ij = alpha_ij + gamma_ij): order 3.
        let beta = |i: usize| (0..i).map(|j| ALPHA[i][j] + GAMMA_IJ[i][j]).sum::<f64>();
        let alpha = |i: usize| ALPHA[i].iter().sum::<f64>();
        for (w, order) in [(B, 3), (B_HAT, 2)] {
            let sum: f64 = w.iter().sum();
            assert!((sum - 1.0).abs() < 1e-14);
            let o2: f64 = (0..4).map(|i| w[i] * beta(i)).sum();
            assert!((o2 - (0.5 - GAMMA)).abs() < 1e-14, "{o2}");
            if order == 3 {
                let o3a: f64 = (0..4).map(|i| w[i] * alpha(i) * alpha(i)).sum();
                assert!((o3a - 1.0 / 3.0).abs() < 1e-14, "{o3a}");
                let o3b: f64 = (0..4)
                    .map(|i| {
                        w[i] * (0..i)
                            .map(|j| (ALPHA[i][j] + GAMMA_IJ[i][j]) * beta(j))
                            .sum::<f64>()
                    })
                    .sum();
                let want = 1.0 / 6.0 - GAMMA + GAMMA * GAMMA;
                assert!((o3b - want).abs() < 1e-14, "{o3b} vs {want}");
            }
        }
        // Stiffly accurate (b_i = alpha_4i + gamma_4i): the solution is the
        // last stage's argument plus u_4, so m = (a_41, a_42, a_43, 1) in the
        // transformed variables; the stages' times are 0, 2 gamma, .., 1.
        let t = Tableau::ros34pw2();
        for j in 0..3 {
            assert!((t.m[j] - t.a[3][j]).abs() < 1e-13, "{:?} {:?}", t.m, t.a[3]);
        }
        assert!((t.m[3] - 1.0).abs() < 1e-14, "{:?}", t.m);
        assert!((t.alpha[1] - 2.0 * GAMMA).abs() < 1e-15);
        assert_eq!(t.alpha[3], 1.0);
    }

    #[test]
    fn converges_with_order_three_with_the_exact_or_an_approximate_jacobian() {
        // Non-stiff (lambda = -1): order 3 with the exact Jacobian, with one
        // off by 50 % and with the time column left out: the W property.
        for (scale, exact_time_column) in [(1.0, true), (0.5, true), (1.0, false), (0.0, false)] {
            let system = ProtheroRobinson {
                lambda: -1.0,
                scale,
                exact_time_column,
            };
            for order in observed_orders(&system, 2.0, &[20, 40, 80, 160]) {
                assert!(
                    (2.8..3.4).contains(&order),
                    "scale {scale}, time column {exact_time_column}: order {order}"
                );
            }
        }
    }

    #[test]
    fn stays_accurate_far_beyond_the_explicit_stability_limit() {
        // lambda = -1e6: explicit methods need h < 3.3e-6; here h = 0.1
        // (lambda h = -1e5) is stable and the error is small (stiff
        // Prothero-Robinson: the error comes from phi's derivatives over
        // lambda, no blow-up), and shrinks with h.
        let system = ProtheroRobinson {
            lambda: -1e6,
            scale: 1.0,
            exact_time_column: true,
        };
        let mut last = f64::INFINITY;
        for n in [20, 40, 80] {
            let mut y = Vector2::new(0.0, 0.0);
            fixed(&system, 0.0, 2.0, n, &mut y);
            let err = (y[1] - 2.0f64.sin()).abs();
            assert!(err < 1e-5 && err < last, "{n} steps: {err:e}");
            last = err;
        }
    }

    /// y' = A y with eigenvalues -1 and -1e5 (a stiff, non-normal linear
    /// system): y(t) = V exp(D t) V^-1 y0.
    struct StiffLinear;
    const A: [[f64; 2]; 2] = [[-1.0, 1e3], [0.0, -1e5]];
    impl OdeSystem<nalgebra::U2> for StiffLinear {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            Vector2::new(A[0][0] * y[0] + A[0][1] * y[1], A[1][1] * y[1])
        }
    }
    fn stiff_linear_exact(t: f64, y0: Vector2<f64>) -> Vector2<f64> {
        // Upper triangular: y2 = y2(0) e^(-1e5 t), y1 from variation of constants.
        let (l1, l2, b) = (A[0][0], A[1][1], A[0][1]);
        let y2 = y0[1] * (l2 * t).exp();
        let y1 = y0[0] * (l1 * t).exp() + b * y0[1] * ((l2 * t).exp() - (l1 * t).exp()) / (l2 - l1);
        Vector2::new(y1, y2)
    }

    #[test]
    fn a_stiff_linear_system_takes_steps_far_beyond_the_explicit_limit() {
        // Dormand-Prince needs h < 3.3e-5 here (about 30,000 steps for 1 s);
        // Rosenbrock's steps are set by the slow mode alone.
        let y0 = Vector2::new(1.0, 1.0);
        let mut y = y0;
        let mut solver = Rosenbrock::new(1e-6, 1e-9).unwrap();
        for k in 0..10 {
            let (t0, t1) = (k as f64 * 0.1, (k + 1) as f64 * 0.1);
            solver.integrate(&StiffLinear, t0, t1, &mut y).unwrap();
            let exact = stiff_linear_exact(t1, y0);
            assert!((y - exact).abs().max() < 1e-6, "t = {t1}: {y} vs {exact}");
        }
        let s = Integrator::<nalgebra::U2>::stats(&solver);
        assert!(s.accepted + s.rejected < 500, "{s:?}");
        let mut explicit = DormandPrince::new(1e-6, 1e-9).unwrap();
        let mut y = y0;
        explicit.integrate(&StiffLinear, 0.0, 1.0, &mut y).unwrap();
        assert!(explicit.stats().accepted > 20_000, "{:?}", explicit.stats());
        // A slope and a Jacobian by forward differences (two right-hand
        // sides) at every starting point, three more a step, one for the
        // initial step size.
        assert_eq!(s.jacobians, s.accepted);
        assert_eq!(
            s.rhs_calls,
            3 * s.jacobians + 3 * (s.accepted + s.rejected) + 1
        );
    }

    /// Harmonic oscillator x'' = -w^2 x.
    struct Oscillator(f64);
    impl OdeSystem<nalgebra::U2> for Oscillator {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            Vector2::new(y[1], -self.0 * self.0 * y[0])
        }
    }

    #[test]
    fn stops_exactly_and_carries_the_step_size() {
        let mut solver = Rosenbrock::new(1e-8, 1e-10).unwrap();
        let w = 3.0;
        let mut y = Vector2::new(1.0, 0.0);
        // Irregular stops, as a loop with a period that is not a power of two.
        let mut t = 0.0;
        for k in 1..=700 {
            let t1 = k as f64 * 0.0123;
            solver.integrate(&Oscillator(w), t, t1, &mut y).unwrap();
            t = t1;
            assert!((y[0] - (w * t).cos()).abs() < 1e-6, "t = {t}: {}", y[0]);
        }
        // The last stop is the end time exactly, and one call later the
        // state is the exact solution there: checked through a fresh solver
        // integrating in one call to the same end.
        let mut once = Rosenbrock::new(1e-8, 1e-10).unwrap();
        let mut z = Vector2::new(1.0, 0.0);
        once.integrate(&Oscillator(w), 0.0, t, &mut z).unwrap();
        assert!((z - y).abs().max() < 1e-6);
        assert!(solver.current_step().unwrap() > 1e-3);
    }

    #[test]
    fn a_bad_interval_is_an_error() {
        let mut solver = Rosenbrock::new(1e-6, 1e-9).unwrap();
        let mut y = SVector::<f64, 2>::new(1.0, 0.0);
        assert!(solver
            .integrate(&Oscillator(1.0), 1.0, 1.0, &mut y)
            .is_err());
        assert!(Rosenbrock::new(0.0, 1e-9).is_err());
    }

    #[test]
    fn the_lu_on_the_storage_is_the_textbook_loops_bit_for_bit() {
        // The textbook loops, index by index (the elimination with row
        // swaps, then the two triangular sweeps column by column), on
        // systems that pivot: the same bits, for the fixed-size code
        // (n <= 8: 2, 7, 8) and the general loops (n = 11).
        for n in [2usize, 7, 8, 11] {
            let m0 = nalgebra::DMatrix::from_fn(n, n, |i, j| {
                ((i * n + j) as f64 * 0.37).sin() + if i == (j + 1) % n { 2.0 } else { 0.0 }
            });
            let b0 = nalgebra::DVector::from_fn(n, |i, _| (i as f64 * 1.3).cos());
            let (mut want, mut want_perm) = (m0.clone(), vec![0usize; n]);
            for k in 0..n {
                let mut p = k;
                for i in k + 1..n {
                    if want[(i, k)].abs() > want[(p, k)].abs() {
                        p = i;
                    }
                }
                want_perm[k] = p;
                want.swap_rows(p, k);
                for i in k + 1..n {
                    let l = want[(i, k)] / want[(k, k)];
                    want[(i, k)] = l;
                    for j in k + 1..n {
                        let u = want[(k, j)];
                        want[(i, j)] -= l * u;
                    }
                }
            }
            let mut want_x = b0.clone();
            for (k, &p) in want_perm.iter().enumerate() {
                want_x.swap_rows(k, p);
            }
            for j in 0..n {
                for i in j + 1..n {
                    want_x[i] -= want[(i, j)] * want_x[j];
                }
            }
            for j in (0..n).rev() {
                want_x[j] /= want[(j, j)];
                for i in 0..j {
                    want_x[i] -= want[(i, j)] * want_x[j];
                }
            }
            let mut lu = m0.clone();
            let mut perm = nalgebra::DVector::<usize>::zeros(n);
            assert!(lu_in_place(&mut lu, &mut perm));
            assert!(
                want_perm.iter().enumerate().any(|(k, &p)| p != k),
                "n = {n}: {want_perm:?}"
            );
            assert_eq!(perm.as_slice(), &want_perm[..], "n = {n}");
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(lu.as_slice()), bits(want.as_slice()), "n = {n}");
            let mut x = b0.clone();
            lu_solve_slice(lu.as_slice(), perm.as_slice(), x.as_mut_slice());
            assert_eq!(bits(x.as_slice()), bits(want_x.as_slice()), "n = {n}");
            assert!((&m0 * &x - &b0).amax() < 1e-12, "n = {n}");
        }
    }

    #[test]
    fn the_lu_solves_what_it_factored() {
        let m0 = nalgebra::Matrix3::new(1e-3, 2.0, 3.0, 4.0, -5.0, 6.0, 7.0, 8.0, 10.0);
        let b0 = nalgebra::Vector3::new(1.0, -2.0, 0.5);
        let mut lu = m0;
        let mut perm = nalgebra::OVector::<usize, nalgebra::U3>::zeros();
        assert!(lu_in_place(&mut lu, &mut perm));
        let mut x = b0;
        lu_solve_slice(lu.as_slice(), perm.as_slice(), x.as_mut_slice());
        assert!((m0 * x - b0).abs().max() < 1e-12, "{x}");
        let mut singular = nalgebra::Matrix3::new(1.0, 2.0, 3.0, 2.0, 4.0, 6.0, 0.0, 0.0, 1.0);
        assert!(!lu_in_place(&mut singular, &mut perm));
    }
}
