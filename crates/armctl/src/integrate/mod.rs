//! ODE integration for the continuous-time plant.
//!
//! [`DormandPrince`] is an adaptive embedded Runge-Kutta 5(4) method
//! (Dormand & Prince 1980; coefficients and step-size control as in Hairer,
//! Norsett & Wanner, *Solving ODEs I*, II.4-5) that stops exactly at the end
//! of each call, so the sampled-data loop can integrate from one control
//! sample to the next with the torque held, while the step size is carried
//! over from sample to sample. Written here rather than taken from a crate
//! because the crates at hand either cannot stop and resume cheaply or pull
//! a second nalgebra (see `docs/MODEL.md`).
//!
//! [`Rosenbrock`] is a linearly implicit Rosenbrock-W method of order 3
//! with an embedded method of order 2 (ROS34PW2, Rang & Angermann 2005) for
//! stiff systems, such as a light distal link against LuGre's bristle
//! damping; it solves with the system's structured Jacobian (for the arm:
//! the friction's analytic derivatives and the mass matrix) and, being a
//! W-method, keeps its order with that approximation.
//!
//! The sampled-data loop sees a method only through [`Integrator`]: it
//! calls [`Integrator::integrate_interval`] once per control period on a
//! [`HeldInputSystem`], so another method is another type implementing
//! the trait; [`IntegrationMethod`] names the methods a scenario can pick. Dormand-Prince's implementation
//! keeps what the loop's speed rests on: the step size carried from
//! interval to interval, exact stops at the control instants, and each
//! interval's first slope derived from the last interval's end slope (the
//! arm's right-hand side is affine in the held torque).

mod rosenbrock;

pub use rosenbrock::Rosenbrock;
pub(crate) use rosenbrock::{lu_in_place, lu_solve_slice};

use crate::error::{Error, Result};
use nalgebra::allocator::Allocator;
use nalgebra::{DefaultAllocator, Dim, OVector, U1};
use serde::{Deserialize, Serialize};

/// Which integration method a run uses (`[sim] method`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IntegrationMethod {
    /// Dormand-Prince unless the plant is stiff at the control period:
    /// see [`crate::sim::ArmWithFriction::stiffness`] and
    /// [`AUTO_STIFFNESS_THRESHOLD`].
    #[default]
    Auto,
    /// [`DormandPrince`], explicit 5(4).
    DormandPrince,
    /// [`Rosenbrock`], linearly implicit ROS34PW2, 3(2).
    Rosenbrock,
}

impl IntegrationMethod {
    /// The name as a scenario spells it.
    pub fn name(self) -> &'static str {
        match self {
            IntegrationMethod::Auto => "auto",
            IntegrationMethod::DormandPrince => "dormand-prince",
            IntegrationMethod::Rosenbrock => "rosenbrock",
        }
    }

    /// The method `Auto` picks for a plant whose stiffness estimate is
    /// `stiffness` (1/s) at control period `control_period` (s): Rosenbrock
    /// when their product exceeds [`AUTO_STIFFNESS_THRESHOLD`], else
    /// Dormand-Prince. Other methods are returned as they are.
    pub fn resolve(self, stiffness: f64, control_period: f64) -> IntegrationMethod {
        match self {
            IntegrationMethod::Auto if stiffness * control_period > AUTO_STIFFNESS_THRESHOLD => {
                IntegrationMethod::Rosenbrock
            }
            IntegrationMethod::Auto => IntegrationMethod::DormandPrince,
            other => other,
        }
    }
}

/// `method = "auto"` picks [`Rosenbrock`] when the plant's stiffness
/// estimate lambda (1/s) times the control period exceeds this. Dormand-
/// Prince's stability region reaches about 3.3 on the negative real axis,
/// so at lambda Ts = 10 it needs at least three steps (18 right-hand
/// sides) a sample for stability alone, where Rosenbrock, stable for any
/// step, needs one of four right-hand sides and a factorisation. The
/// two-link arm with the paper's LuGre is near lambda Ts = 0.4 at 1 ms.
pub const AUTO_STIFFNESS_THRESHOLD: f64 = 10.0;

/// A first-order system y' = f(t, y) of fixed dimension `N`.
pub trait OdeSystem<D: Dim>
where
    DefaultAllocator: Allocator<D>,
{
    /// The right-hand side f(t, y).
    fn rhs(&self, t: f64, y: &OVector<f64, D>) -> OVector<f64, D>;
}

/// A system driven by an input that a sampled-data loop holds constant
/// over each control interval (zero-order hold), such as the arm under a
/// held joint torque ([`crate::sim::ArmWithFriction`]):
/// [`Integrator::integrate_interval`] takes one control interval of it.
///
/// Sealed. What makes such a system quick to integrate is crate-private:
/// the work its right-hand side shares between the stages of one step (the
/// arm's trigonometry, carried from the step's start), and its right-hand
/// side being affine in the input, so that an interval's first slope
/// follows from the previous interval's end slope and the change of input.
// The supertrait is crate-private on purpose: it seals the trait and keeps
// the hooks out of the public API.
#[allow(private_bounds)]
pub trait HeldInputSystem<D: Dim>: HeldInputHooks<D>
where
    DefaultAllocator: Allocator<D>,
{
}

/// The crate-private side of [`HeldInputSystem`]: the input, and the slope
/// after it changed.
pub(crate) trait HeldInputHooks<D: Dim>: JacobianHooks<D>
where
    DefaultAllocator: Allocator<D>,
{
    /// The held input (for the arm: the joint torque, N m).
    type Input: Clone + std::fmt::Debug;

    /// The input held now.
    fn input(&self) -> Self::Input;

    /// f(t, y) under the input held now, from `slope` = f(t, y) under the
    /// input `previous` (the slope at the end of the last interval) and
    /// the step cache at y: equal to [`OdeSystem::rhs`] up to rounding, for
    /// a fraction of its cost.
    fn slope_after_input_change(
        &self,
        cache: &Self::StepCache,
        y: &OVector<f64, D>,
        slope: &OVector<f64, D>,
        previous: &Self::Input,
    ) -> OVector<f64, D>;
}

/// What a system computes once at the start of an integration step and
/// reuses at the step's stages (crate-private; for the arm: the
/// trigonometry of the configuration).
pub(crate) trait StepHooks<D: Dim>: OdeSystem<D>
where
    DefaultAllocator: Allocator<D>,
{
    /// The per-step cache; `()` for systems without one.
    type StepCache: Clone;

    /// The step cache at the step's starting point (t, y).
    fn step_cache(&self, t: f64, y: &OVector<f64, D>) -> Self::StepCache;

    /// f(t, y) at a stage of a step whose cache is `cache`: equal to
    /// [`OdeSystem::rhs`] up to rounding.
    fn rhs_in_step(&self, cache: &Self::StepCache, t: f64, y: &OVector<f64, D>) -> OVector<f64, D>;

    /// [`Self::rhs_in_step`] into `out` (of y's length): the same bits; by
    /// default through a new vector, the arm's writes into `out`.
    #[inline]
    fn rhs_in_step_into(
        &self,
        cache: &Self::StepCache,
        t: f64,
        y: &OVector<f64, D>,
        out: &mut OVector<f64, D>,
    ) {
        *out = self.rhs_in_step(cache, t, y);
    }
}

/// What a linearly implicit method needs of a system (crate-private): an
/// approximation J of df/dy, cheap to form and to solve with thanks to its
/// structure (for the arm: see `ArmWithFriction`'s implementation and
/// `docs/MODEL.md`), and solutions of (s I - J) x = b for a shift s > 0.
/// A W-method ([`Rosenbrock`]) keeps its order whatever J is; how close J
/// is to df/dy decides its stability on stiff problems.
pub(crate) trait JacobianHooks<D: Dim>: StepHooks<D>
where
    DefaultAllocator: Allocator<D>,
{
    /// J at a point.
    type Jacobian;
    /// s I - J factored for one shift s.
    type Factor;

    /// J at (t, y), where `cache` is the step cache and `slope` = f(t, y).
    fn jacobian(
        &self,
        cache: &Self::StepCache,
        t: f64,
        y: &OVector<f64, D>,
        slope: &OVector<f64, D>,
    ) -> Self::Jacobian;

    /// Right-hand sides that [`Self::jacobian`] evaluates (finite
    /// differences: the dimension; analytic: 0).
    fn jacobian_rhs_calls(&self, dim: usize) -> u64 {
        let _ = dim;
        0
    }

    /// s I - J factored, or `None` if it is singular.
    fn factor(&self, jacobian: &Self::Jacobian, shift: f64) -> Option<Self::Factor>;

    /// x with (s I - J) x = b, for the J and s of `factor`.
    fn solve(
        &self,
        jacobian: &Self::Jacobian,
        factor: &Self::Factor,
        b: &OVector<f64, D>,
    ) -> OVector<f64, D>;

    /// [`Self::solve`] into `x` (of b's length): the same bits; by default
    /// through a new vector, the arm's in place.
    #[inline]
    fn solve_into(
        &self,
        jacobian: &Self::Jacobian,
        factor: &Self::Factor,
        b: &OVector<f64, D>,
        x: &mut OVector<f64, D>,
    ) {
        *x = self.solve(jacobian, factor, b);
    }
}

/// Any [`OdeSystem`] seen through [`StepHooks`]: no cache, every stage
/// evaluated with [`OdeSystem::rhs`].
struct Plain<'a, S>(&'a S);

impl<D: Dim, S: OdeSystem<D>> OdeSystem<D> for Plain<'_, S>
where
    DefaultAllocator: Allocator<D>,
{
    #[inline]
    fn rhs(&self, t: f64, y: &OVector<f64, D>) -> OVector<f64, D> {
        self.0.rhs(t, y)
    }
}

impl<D: Dim, S: OdeSystem<D>> StepHooks<D> for Plain<'_, S>
where
    DefaultAllocator: Allocator<D>,
{
    type StepCache = ();

    #[inline]
    fn step_cache(&self, _t: f64, _y: &OVector<f64, D>) {}

    #[inline]
    fn rhs_in_step(&self, _cache: &(), t: f64, y: &OVector<f64, D>) -> OVector<f64, D> {
        self.0.rhs(t, y)
    }
}

/// Any [`OdeSystem`] seen through [`JacobianHooks`]: J by forward
/// differences (one evaluation of f per component), dense, solved by LU.
impl<D: Dim, S: OdeSystem<D>> JacobianHooks<D> for Plain<'_, S>
where
    DefaultAllocator: Allocator<D>,
{
    type Jacobian = nalgebra::DMatrix<f64>;
    type Factor = nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>;

    fn jacobian(
        &self,
        _cache: &(),
        t: f64,
        y: &OVector<f64, D>,
        slope: &OVector<f64, D>,
    ) -> nalgebra::DMatrix<f64> {
        let n = y.len();
        let mut j = nalgebra::DMatrix::zeros(n, n);
        let mut yp = y.clone();
        for c in 0..n {
            let delta = f64::EPSILON.sqrt() * y[c].abs().max(1e-5);
            yp[c] = y[c] + delta;
            let delta = yp[c] - y[c];
            let fp = self.0.rhs(t, &yp);
            for r in 0..n {
                j[(r, c)] = (fp[r] - slope[r]) / delta;
            }
            yp[c] = y[c];
        }
        j
    }

    fn jacobian_rhs_calls(&self, dim: usize) -> u64 {
        dim as u64
    }

    fn factor(&self, jacobian: &nalgebra::DMatrix<f64>, shift: f64) -> Option<Self::Factor> {
        let n = jacobian.nrows();
        let m = nalgebra::DMatrix::identity(n, n) * shift - jacobian;
        let lu = m.lu();
        lu.is_invertible().then_some(lu)
    }

    fn solve(
        &self,
        _jacobian: &nalgebra::DMatrix<f64>,
        factor: &Self::Factor,
        b: &OVector<f64, D>,
    ) -> OVector<f64, D> {
        let mut out = b.clone();
        out.copy_from_slice(&dense_solve(factor, b.as_slice()));
        out
    }
}

/// x with LU x = b (NaN if singular); outside the generic code, whose
/// allocator bounds would steer the solver's type inference.
fn dense_solve(lu: &nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>, b: &[f64]) -> Vec<f64> {
    let rhs = nalgebra::DVector::<f64>::from_column_slice(b);
    match lu.solve(&rhs) {
        Some(x) => x.as_slice().to_vec(),
        None => vec![f64::NAN; b.len()],
    }
}

/// Where the last control interval of a [`HeldInputSystem`] ended: the
/// slope there under the input then held (opaque; see
/// [`Integrator::integrate_interval`]).
pub struct IntervalEnd<D: Dim, S: HeldInputSystem<D>>
where
    DefaultAllocator: Allocator<D>,
{
    slope: OVector<f64, D>,
    input: S::Input,
}

impl<D: Dim, S: HeldInputSystem<D>> std::fmt::Debug for IntervalEnd<D, S>
where
    DefaultAllocator: Allocator<D>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IntervalEnd")
            .field("slope", &self.slope)
            .field("input", &self.input)
            .finish()
    }
}

/// Counters of solver work: deterministic, so they can be snapshotted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SolverStats {
    /// Accepted steps.
    pub accepted: u64,
    /// Rejected steps.
    pub rejected: u64,
    /// Right-hand-side evaluations.
    pub rhs_calls: u64,
    /// Jacobian evaluations (0 for explicit methods).
    pub jacobians: u64,
    /// Factorisations of the stage matrix (0 for explicit methods).
    pub factorizations: u64,
}

/// Something that advances an [`OdeSystem`] from `t0` to exactly `t1`: the
/// sampled-data loop ([`crate::sim::Simulation`]) is written against this
/// trait, so another method is another type implementing it.
pub trait Integrator<D: Dim>
where
    DefaultAllocator: Allocator<D>,
{
    /// Advances `y` from `t0` to `t1` (> t0), evaluating the slope at `t0`.
    fn integrate<S: OdeSystem<D>>(
        &mut self,
        system: &S,
        t0: f64,
        t1: f64,
        y: &mut OVector<f64, D>,
    ) -> Result<()>;

    /// One control interval of a sampled-data loop: advances `y` from `t0`
    /// to exactly `t1` (> t0) under the input `system` holds now.
    ///
    /// `last` is where the previous interval ended: if it is `Some`, `y`
    /// must be the state it ended with (the input may have changed since),
    /// and a method may derive its first slope from it instead of
    /// evaluating f. `None` (the first interval, or after `y` was changed
    /// from outside) makes it evaluate. Afterwards `last` holds this
    /// interval's end (`None` after an error). By default this is
    /// [`Self::integrate`], which always evaluates.
    fn integrate_interval<S: HeldInputSystem<D>>(
        &mut self,
        system: &S,
        t0: f64,
        t1: f64,
        y: &mut OVector<f64, D>,
        last: &mut Option<IntervalEnd<D, S>>,
    ) -> Result<()> {
        *last = None;
        self.integrate(system, t0, t1, y)
    }

    /// Forgets the step size (the next call starts afresh).
    fn reset(&mut self);
    /// Work done so far.
    fn stats(&self) -> SolverStats;
}

// Dormand-Prince 5(4) tableau.
const C2: f64 = 1.0 / 5.0;
const C3: f64 = 3.0 / 10.0;
const C4: f64 = 4.0 / 5.0;
const C5: f64 = 8.0 / 9.0;
const A21: f64 = 1.0 / 5.0;
const A31: f64 = 3.0 / 40.0;
const A32: f64 = 9.0 / 40.0;
const A41: f64 = 44.0 / 45.0;
const A42: f64 = -56.0 / 15.0;
const A43: f64 = 32.0 / 9.0;
const A51: f64 = 19372.0 / 6561.0;
const A52: f64 = -25360.0 / 2187.0;
const A53: f64 = 64448.0 / 6561.0;
const A54: f64 = -212.0 / 729.0;
const A61: f64 = 9017.0 / 3168.0;
const A62: f64 = -355.0 / 33.0;
const A63: f64 = 46732.0 / 5247.0;
const A64: f64 = 49.0 / 176.0;
const A65: f64 = -5103.0 / 18656.0;
const B1: f64 = 35.0 / 384.0;
const B3: f64 = 500.0 / 1113.0;
const B4: f64 = 125.0 / 192.0;
const B5: f64 = -2187.0 / 6784.0;
const B6: f64 = 11.0 / 84.0;
// Error coefficients: b (5th order) minus b* (4th order).
const E1: f64 = 71.0 / 57600.0;
const E3: f64 = -71.0 / 16695.0;
const E4: f64 = 71.0 / 1920.0;
const E5: f64 = -17253.0 / 339200.0;
const E6: f64 = 22.0 / 525.0;
const E7: f64 = -1.0 / 40.0;

/// One Dormand-Prince step from (t, y) with slope `k1 = f(t, y)` and the
/// system's step cache at (t, y).
/// Returns the 5th-order solution, the error estimate (5th minus 4th order)
/// and f(t + h, y_new) (first-same-as-last): [`dopri_step_into`] into
/// vectors of its own.
#[inline]
fn dopri_step<D: Dim, S: StepHooks<D>>(
    system: &S,
    cache: &S::StepCache,
    t: f64,
    y: &OVector<f64, D>,
    k1: &OVector<f64, D>,
    h: f64,
) -> (OVector<f64, D>, OVector<f64, D>, OVector<f64, D>)
where
    DefaultAllocator: Allocator<D>,
{
    let mut stages = DopriStages::like(y);
    dopri_step_into(system, cache, t, y, k1, h, &mut stages);
    let DopriStages { y_new, err, k7, .. } = stages;
    (y_new, err, k7)
}

/// The vectors of one Dormand-Prince step (the slopes k2..k7, a stage's
/// state, the new state and the error estimate), allocated once per
/// [`Integrator::integrate_interval`] and written in place at every step.
/// For the two-link arm they are on the stack either way; what this saves
/// there is the copies of nalgebra's temporaries and of the returned
/// slopes (docs/PERFORMANCE.md, session 10); for a chain (heap vectors)
/// it is about 20 allocations a step.
struct DopriStages<D: Dim>
where
    DefaultAllocator: Allocator<D>,
{
    k2: OVector<f64, D>,
    k3: OVector<f64, D>,
    k4: OVector<f64, D>,
    k5: OVector<f64, D>,
    k6: OVector<f64, D>,
    k7: OVector<f64, D>,
    stage: OVector<f64, D>,
    y_new: OVector<f64, D>,
    err: OVector<f64, D>,
}

impl<D: Dim> DopriStages<D>
where
    DefaultAllocator: Allocator<D>,
{
    /// Zeros of y's shape.
    fn like(y: &OVector<f64, D>) -> Self {
        let zeros = || OVector::<f64, D>::zeros_generic(y.shape_generic().0, U1);
        Self {
            k2: zeros(),
            k3: zeros(),
            k4: zeros(),
            k5: zeros(),
            k6: zeros(),
            k7: zeros(),
            stage: zeros(),
            y_new: zeros(),
            err: zeros(),
        }
    }
}

/// out_i = y_i + (k_0i a_0 + k_1i a_1 + ... + k_(M-1)i a_(M-1)) h, the sum
/// from the left, or that sum times h alone without `y`: the operations,
/// in the same order, of nalgebra's `y + (k0 * a0 + &k1 * a1 + ...) * h`
/// element by element, so the same bits.
#[inline(always)]
fn combine<const M: usize>(
    out: &mut [f64],
    y: Option<&[f64]>,
    ks: [&[f64]; M],
    a: [f64; M],
    h: f64,
) {
    for (i, o) in out.iter_mut().enumerate() {
        let mut sum = ks[0][i] * a[0];
        for (k, a) in ks.iter().zip(a).skip(1) {
            sum += k[i] * a;
        }
        *o = match y {
            Some(y) => y[i] + sum * h,
            None => sum * h,
        };
    }
}

/// [`dopri_step`] into `w`: the 5th-order solution in `w.y_new`, the error
/// estimate in `w.err` and f(t + h, y_new) in `w.k7`. Each stage's state
/// is formed in `w.stage` and its slope written by
/// [`StepHooks::rhs_in_step_into`].
#[inline]
fn dopri_step_into<D: Dim, S: StepHooks<D>>(
    system: &S,
    cache: &S::StepCache,
    t: f64,
    y: &OVector<f64, D>,
    k1: &OVector<f64, D>,
    h: f64,
    w: &mut DopriStages<D>,
) where
    DefaultAllocator: Allocator<D>,
{
    let (ys, k1s) = (y.as_slice(), k1.as_slice());
    // y + k1 (h a21): h a21 first, as nalgebra's `y + k1 * (h * A21)`.
    let h21 = h * A21;
    for ((out, yi), ki) in w.stage.as_mut_slice().iter_mut().zip(ys).zip(k1s) {
        *out = yi + ki * h21;
    }
    system.rhs_in_step_into(cache, t + C2 * h, &w.stage, &mut w.k2);
    combine(
        w.stage.as_mut_slice(),
        Some(ys),
        [k1s, w.k2.as_slice()],
        [A31, A32],
        h,
    );
    system.rhs_in_step_into(cache, t + C3 * h, &w.stage, &mut w.k3);
    combine(
        w.stage.as_mut_slice(),
        Some(ys),
        [k1s, w.k2.as_slice(), w.k3.as_slice()],
        [A41, A42, A43],
        h,
    );
    system.rhs_in_step_into(cache, t + C4 * h, &w.stage, &mut w.k4);
    combine(
        w.stage.as_mut_slice(),
        Some(ys),
        [k1s, w.k2.as_slice(), w.k3.as_slice(), w.k4.as_slice()],
        [A51, A52, A53, A54],
        h,
    );
    system.rhs_in_step_into(cache, t + C5 * h, &w.stage, &mut w.k5);
    combine(
        w.stage.as_mut_slice(),
        Some(ys),
        [
            k1s,
            w.k2.as_slice(),
            w.k3.as_slice(),
            w.k4.as_slice(),
            w.k5.as_slice(),
        ],
        [A61, A62, A63, A64, A65],
        h,
    );
    system.rhs_in_step_into(cache, t + h, &w.stage, &mut w.k6);
    combine(
        w.y_new.as_mut_slice(),
        Some(ys),
        [
            k1s,
            w.k3.as_slice(),
            w.k4.as_slice(),
            w.k5.as_slice(),
            w.k6.as_slice(),
        ],
        [B1, B3, B4, B5, B6],
        h,
    );
    system.rhs_in_step_into(cache, t + h, &w.y_new, &mut w.k7);
    combine(
        w.err.as_mut_slice(),
        None,
        [
            k1s,
            w.k3.as_slice(),
            w.k4.as_slice(),
            w.k5.as_slice(),
            w.k6.as_slice(),
            w.k7.as_slice(),
        ],
        [E1, E3, E4, E5, E6, E7],
        h,
    );
}

/// Adaptive Dormand-Prince 5(4) with exact stops.
#[derive(Debug, Clone)]
pub struct DormandPrince {
    rtol: f64,
    atol: f64,
    max_step: f64,
    max_steps_per_call: u64,
    h: Option<f64>,
    stats: SolverStats,
}

impl DormandPrince {
    /// A solver with relative and absolute tolerances (both > 0).
    pub fn new(rtol: f64, atol: f64) -> Result<Self> {
        if !(rtol.is_finite() && rtol > 0.0 && rtol < 1.0) {
            return Err(Error::invalid("rtol", rtol, "must be in (0, 1)"));
        }
        if !(atol.is_finite() && atol > 0.0) {
            return Err(Error::invalid("atol", atol, "must be a finite number > 0"));
        }
        if rtol < 1e-14 {
            return Err(Error::invalid(
                "rtol",
                rtol,
                "must be >= 1e-14 (below double precision)",
            ));
        }
        Ok(Self {
            rtol,
            atol,
            max_step: f64::INFINITY,
            max_steps_per_call: 1_000_000,
            h: None,
            stats: SolverStats::default(),
        })
    }

    /// Caps the step size (s).
    pub fn with_max_step(mut self, max_step: f64) -> Self {
        self.max_step = max_step;
        self
    }

    /// Work done so far.
    pub fn stats(&self) -> SolverStats {
        self.stats
    }

    /// The step size that the next call will try first, if known.
    pub fn current_step(&self) -> Option<f64> {
        self.h
    }

    /// Advances `y` from `t0` to `t1` (> t0), stopping exactly at `t1`, with
    /// the slope at the start given by `first_slope(cache, y)` (the step
    /// cache at (t0, y)); returns the slope f(t1, y(t1)) of the last stage
    /// (first-same-as-last). `evaluated` says whether `first_slope`
    /// evaluates f (counted in [`SolverStats::rhs_calls`]) or derives the
    /// slope (not counted).
    fn advance<D: Dim, S: StepHooks<D>>(
        &mut self,
        system: &S,
        t0: f64,
        t1: f64,
        y: &mut OVector<f64, D>,
        first_slope: impl FnOnce(&S::StepCache, &OVector<f64, D>) -> OVector<f64, D>,
        evaluated: bool,
    ) -> Result<OVector<f64, D>>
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
        // Computed once per starting point, kept through rejected attempts.
        let mut cache = system.step_cache(t, y);
        // The input may have changed at t0 (zero-order hold), so the FSAL
        // slope of the previous call is not reused as it is.
        let mut k1 = first_slope(&cache, y);
        if evaluated {
            self.stats.rhs_calls += 1;
        }
        if !k1.iter().all(|x| x.is_finite()) {
            return Err(Error::Integration {
                t,
                reason: "non-finite right-hand side".into(),
            });
        }
        let mut h = match self.h {
            Some(h) => h,
            None => self.initial_step(system, t, y, &k1),
        }
        .min(self.max_step);
        let mut steps = 0u64;
        let mut last_rejected = false;
        let mut w = DopriStages::like(y);
        loop {
            let remaining = t1 - t;
            // Stop exactly at t1; stretch the last step by up to 1 % rather
            // than leave a sliver.
            let clamped = h >= remaining * 0.99;
            let h_try = if clamped { remaining } else { h };
            dopri_step_into(system, &cache, t, y, &k1, h_try, &mut w);
            self.stats.rhs_calls += 6;
            steps += 1;
            let en = self.error_norm(y, &w.y_new, &w.err);
            let finite = en.is_finite() && w.y_new.iter().all(|x| x.is_finite());
            if finite && en <= 1.0 {
                self.stats.accepted += 1;
                let fac_max = if last_rejected { 1.0 } else { 10.0 };
                let proposal = next_step(h_try, en, fac_max, self.max_step);
                h = if clamped { proposal.max(h) } else { proposal };
                last_rejected = false;
                y.copy_from(&w.y_new);
                k1.copy_from(&w.k7);
                if clamped {
                    self.h = Some(h);
                    return Ok(k1);
                }
                t += h_try;
                cache = system.step_cache(t, y);
            } else {
                self.stats.rejected += 1;
                let fac = if finite {
                    (0.9 * en.powf(-0.2)).clamp(0.2, 1.0)
                } else {
                    0.1
                };
                h = h_try * fac;
                last_rejected = true;
            }
            if let Err(e) = check_progress(t, h, steps, self.max_steps_per_call) {
                self.h = None;
                return Err(e);
            }
        }
    }

    #[inline]
    fn error_norm<D: Dim>(
        &self,
        y0: &OVector<f64, D>,
        y1: &OVector<f64, D>,
        err: &OVector<f64, D>,
    ) -> f64
    where
        DefaultAllocator: Allocator<D>,
    {
        error_norm(self.rtol, self.atol, y0, y1, err)
    }

    /// Initial step size (Hairer, Norsett & Wanner, II.4, "Starting step size").
    fn initial_step<D: Dim, S: StepHooks<D>>(
        &mut self,
        system: &S,
        t0: f64,
        y0: &OVector<f64, D>,
        f0: &OVector<f64, D>,
    ) -> f64
    where
        DefaultAllocator: Allocator<D>,
    {
        let (h, calls) = initial_step(system, t0, y0, f0, self.rtol, self.atol, 1.0 / 5.0);
        self.stats.rhs_calls += calls;
        h
    }
}

/// The error norm of an embedded method: the root mean square of
/// err_i / (atol + rtol max(|y0_i|, |y1_i|)); a step is accepted at <= 1.
#[inline]
fn error_norm<D: Dim>(
    rtol: f64,
    atol: f64,
    y0: &OVector<f64, D>,
    y1: &OVector<f64, D>,
    err: &OVector<f64, D>,
) -> f64
where
    DefaultAllocator: Allocator<D>,
{
    let mut sum = 0.0;
    for i in 0..y0.len() {
        let sc = atol + rtol * y0[i].abs().max(y1[i].abs());
        let r = err[i] / sc;
        sum += r * r;
    }
    (sum / y0.len() as f64).sqrt()
}

/// Initial step size (Hairer, Norsett & Wanner, II.4, "Starting step
/// size") for a method whose local error estimate is of order
/// h^(1/exponent); returns the step and the right-hand sides it evaluated.
fn initial_step<D: Dim, S: StepHooks<D>>(
    system: &S,
    t0: f64,
    y0: &OVector<f64, D>,
    f0: &OVector<f64, D>,
    rtol: f64,
    atol: f64,
    exponent: f64,
) -> (f64, u64)
where
    DefaultAllocator: Allocator<D>,
{
    let scaled = |v: &OVector<f64, D>| {
        let mut s = 0.0;
        for i in 0..y0.len() {
            let r = v[i] / (atol + rtol * y0[i].abs());
            s += r * r;
        }
        (s / y0.len() as f64).sqrt()
    };
    let d0 = scaled(y0);
    let d1 = scaled(f0);
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    let f1 = system.rhs(t0 + h0, &(y0 + f0 * h0));
    let d2 = scaled(&(f1 - f0)) / h0;
    let h1 = if d1.max(d2) <= 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / d1.max(d2)).powf(exponent)
    };
    ((100.0 * h0).min(h1), 1)
}

/// Why an adaptive method cannot go on at time `t` with the step `h` after
/// `steps` attempts in this call (at most `max_steps`), if it cannot: the
/// step has collapsed below rounding, or the call has taken too many steps.
pub(crate) fn check_progress(t: f64, h: f64, steps: u64, max_steps: u64) -> Result<()> {
    if h < 1e-14 * t.abs().max(1.0) {
        return Err(Error::Integration {
            t,
            reason: format!("step size collapsed to {h:e} s"),
        });
    }
    if steps > max_steps {
        return Err(Error::Integration {
            t,
            reason: format!("more than {max_steps} steps between two samples"),
        });
    }
    Ok(())
}

/// The step after an accepted step `h` with error norm `en` (< 1):
/// h 0.9 en^(-1/5), the factor clamped to [0.2, fac_max], capped at
/// `max_step`.
#[inline]
fn next_step(h: f64, en: f64, fac_max: f64, max_step: f64) -> f64 {
    if h * fac_max >= 1.001 * max_step && en <= (0.9 * h / (1.001 * max_step)).powi(5) {
        // The factor would be at least 1.001 max_step / h, so the result is
        // the cap whatever its exact value: the `powf` (a long-latency call
        // on the loop's critical path) is skipped. This is the common case
        // at one step per control period; the same result bit for bit.
        return max_step;
    }
    next_step_formula(h, en, fac_max, max_step)
}

#[inline]
fn next_step_formula(h: f64, en: f64, fac_max: f64, max_step: f64) -> f64 {
    let fac = if en == 0.0 {
        fac_max
    } else {
        (0.9 * en.powf(-0.2)).clamp(0.2, fac_max)
    };
    (h * fac).min(max_step)
}

impl<D: Dim> Integrator<D> for DormandPrince
where
    DefaultAllocator: Allocator<D>,
{
    fn integrate<S: OdeSystem<D>>(
        &mut self,
        system: &S,
        t0: f64,
        t1: f64,
        y: &mut OVector<f64, D>,
    ) -> Result<()> {
        let plain = Plain(system);
        self.advance(
            &plain,
            t0,
            t1,
            y,
            |cache, y| plain.rhs_in_step(cache, t0, y),
            true,
        )
        .map(|_| ())
    }

    /// Carries the step size over from the last interval and, given `last`,
    /// derives the first slope from its end slope by the input change (not
    /// counted in [`SolverStats::rhs_calls`]): one evaluation of f fewer per
    /// interval.
    fn integrate_interval<S: HeldInputSystem<D>>(
        &mut self,
        system: &S,
        t0: f64,
        t1: f64,
        y: &mut OVector<f64, D>,
        last: &mut Option<IntervalEnd<D, S>>,
    ) -> Result<()> {
        let evaluated = last.is_none();
        let step = self.advance(
            system,
            t0,
            t1,
            y,
            |cache, y| match last {
                Some(end) => system.slope_after_input_change(cache, y, &end.slope, &end.input),
                None => system.rhs_in_step(cache, t0, y),
            },
            evaluated,
        );
        match step {
            Ok(slope) => {
                *last = Some(IntervalEnd {
                    slope,
                    input: system.input(),
                });
                Ok(())
            }
            Err(e) => {
                *last = None;
                Err(e)
            }
        }
    }

    fn reset(&mut self) {
        self.h = None;
        self.stats = SolverStats::default();
    }

    fn stats(&self) -> SolverStats {
        self.stats
    }
}

/// Integrates with a fixed step `h` (no error control); used to measure the
/// method's order.
pub fn integrate_fixed<D: Dim, S: OdeSystem<D>>(
    system: &S,
    t0: f64,
    t1: f64,
    steps: usize,
    y: &mut OVector<f64, D>,
) -> OVector<f64, D>
where
    DefaultAllocator: Allocator<D>,
{
    let system = &Plain(system);
    let h = (t1 - t0) / steps as f64;
    let mut t = t0;
    let mut k1 = system.rhs(t, y);
    let mut last_err = OVector::<f64, D>::zeros_generic(y.shape_generic().0, U1);
    for _ in 0..steps {
        let (y_new, err, k7) = dopri_step(system, &(), t, y, &k1, h);
        *y = y_new;
        k1 = k7;
        last_err = err;
        t += h;
    }
    last_err
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{SVector, Vector2};

    /// y' = y cos t, y(0) = 1: y = exp(sin t).
    struct ExpSin;
    impl OdeSystem<nalgebra::U1> for ExpSin {
        fn rhs(&self, t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
            SVector::<f64, 1>::new(y[0] * t.cos())
        }
    }

    /// Harmonic oscillator x'' = -w^2 x.
    struct Oscillator(f64);
    impl OdeSystem<nalgebra::U2> for Oscillator {
        fn rhs(&self, _t: f64, y: &Vector2<f64>) -> Vector2<f64> {
            Vector2::new(y[1], -self.0 * self.0 * y[0])
        }
    }

    /// The step as it was written before session 10: nalgebra's vector
    /// expressions and a new vector per slope.
    fn dopri_step_by_expressions<D: Dim, S: StepHooks<D>>(
        system: &S,
        cache: &S::StepCache,
        t: f64,
        y: &OVector<f64, D>,
        k1: &OVector<f64, D>,
        h: f64,
    ) -> (OVector<f64, D>, OVector<f64, D>, OVector<f64, D>)
    where
        DefaultAllocator: Allocator<D>,
    {
        let f = |t: f64, y: &OVector<f64, D>| system.rhs_in_step(cache, t, y);
        let k2 = f(t + C2 * h, &(y + k1 * (h * A21)));
        let k3 = f(t + C3 * h, &(y + (k1 * A31 + &k2 * A32) * h));
        let k4 = f(t + C4 * h, &(y + (k1 * A41 + &k2 * A42 + &k3 * A43) * h));
        let k5 = f(
            t + C5 * h,
            &(y + (k1 * A51 + &k2 * A52 + &k3 * A53 + &k4 * A54) * h),
        );
        let k6 = f(
            t + h,
            &(y + (k1 * A61 + &k2 * A62 + &k3 * A63 + &k4 * A64 + &k5 * A65) * h),
        );
        let y_new = y + (k1 * B1 + &k3 * B3 + &k4 * B4 + &k5 * B5 + &k6 * B6) * h;
        let k7 = f(t + h, &y_new);
        let err = (k1 * E1 + &k3 * E3 + &k4 * E4 + &k5 * E5 + &k6 * E6 + &k7 * E7) * h;
        (y_new, err, k7)
    }

    fn assert_same_bits<D: Dim>(a: &OVector<f64, D>, b: &OVector<f64, D>, what: &str)
    where
        DefaultAllocator: Allocator<D>,
    {
        assert_eq!(a.len(), b.len(), "{what}");
        for (i, (x, y)) in a.iter().zip(b.iter()).enumerate() {
            assert_eq!(x.to_bits(), y.to_bits(), "{what}[{i}]: {x:e} vs {y:e}");
        }
    }

    /// A system of dynamic dimension (heap vectors, as a chain's).
    struct DynPendulums;
    impl OdeSystem<nalgebra::Dyn> for DynPendulums {
        fn rhs(&self, t: f64, y: &nalgebra::DVector<f64>) -> nalgebra::DVector<f64> {
            let n = y.len() / 2;
            nalgebra::DVector::from_fn(y.len(), |i, _| {
                if i < n {
                    y[n + i]
                } else {
                    -(y[i - n]).sin() - 0.3 * y[i] * y[i].abs() + (3.0 * t).cos()
                }
            })
        }
    }

    proptest::proptest! {
        #[test]
        fn the_step_in_place_is_the_step_by_expressions_bit_for_bit_on_the_arm(
            q in proptest::array::uniform2(-3.0f64..3.0),
            v in proptest::array::uniform2(-2.0f64..2.0),
            z in proptest::array::uniform2(-2e-3f64..2e-3),
            tau in proptest::array::uniform2(-50.0f64..50.0),
            slow in proptest::bool::ANY,
            h in 1e-6f64..2e-3,
            t in 0.0f64..20.0,
        ) {
            use crate::friction::{FrictionModel, LuGreParameters};
            use crate::sim::ArmWithFriction;
            let lugre = FrictionModel::LuGre(LuGreParameters::default());
            let mut arm = ArmWithFriction::new(crate::plant::TwoLinkArm::paper(), &[lugre; 2]).unwrap();
            arm.tau = Vector2::new(tau[0], tau[1]);
            // Slow joints: inside the Stribeck region, where exp is evaluated.
            let scale = if slow { 1e-2 } else { 1.0 };
            let mut y = arm
                .initial_state(&q, &[v[0] * scale, v[1] * scale])
                .unwrap();
            y[4] = z[0];
            y[5] = z[1];
            y[6] = 0.25;
            y[7] = -1.5;
            let cache = arm.step_cache(t, &y);
            let k1 = arm.rhs_in_step(&cache, t, &y);
            let (a_y, a_err, a_k7) = dopri_step(&arm, &cache, t, &y, &k1, h);
            let (b_y, b_err, b_k7) = dopri_step_by_expressions(&arm, &cache, t, &y, &k1, h);
            assert_same_bits(&a_y, &b_y, "y_new");
            assert_same_bits(&a_err, &b_err, "err");
            assert_same_bits(&a_k7, &b_k7, "k7");
        }

        #[test]
        fn the_step_in_place_is_the_step_by_expressions_bit_for_bit_on_heap_vectors(
            y in proptest::collection::vec(-2.0f64..2.0, 14),
            h in 1e-6f64..1e-1,
            t in 0.0f64..5.0,
        ) {
            let y = nalgebra::DVector::from_vec(y);
            let system = Plain(&DynPendulums);
            let k1 = system.rhs(t, &y);
            let (a_y, a_err, a_k7) = dopri_step(&system, &(), t, &y, &k1, h);
            let (b_y, b_err, b_k7) = dopri_step_by_expressions(&system, &(), t, &y, &k1, h);
            assert_same_bits(&a_y, &b_y, "y_new");
            assert_same_bits(&a_err, &b_err, "err");
            assert_same_bits(&a_k7, &b_k7, "k7");
        }

        #[test]
        fn skipping_the_power_gives_the_formulas_step_bit_for_bit(
            h in 1e-7f64..2e-3,
            en in 0.0f64..1.0,
            tiny in 0.0f64..1e-6,
            max_step in 1e-4f64..2e-3,
            rejected in proptest::bool::ANY,
        ) {
            let fac_max = if rejected { 1.0 } else { 10.0 };
            for (h, en) in [(h, en), (h, tiny), (max_step, en), (max_step, tiny), (h, 0.0)] {
                let a = next_step(h, en, fac_max, max_step);
                let b = next_step_formula(h, en, fac_max, max_step);
                proptest::prop_assert_eq!(a.to_bits(), b.to_bits(), "h {} en {}", h, en);
            }
            let inf = next_step(h, en, fac_max, f64::INFINITY);
            proptest::prop_assert_eq!(inf, next_step_formula(h, en, fac_max, f64::INFINITY));
        }
    }

    #[test]
    fn fixed_step_converges_with_order_five() {
        let exact = 3.0f64.sin().exp();
        let mut errs = Vec::new();
        for steps in [20, 40, 80] {
            let mut y = SVector::<f64, 1>::new(1.0);
            integrate_fixed(&ExpSin, 0.0, 3.0, steps, &mut y);
            errs.push((y[0] - exact).abs());
        }
        for w in errs.windows(2) {
            let order = (w[0] / w[1]).log2();
            assert!(
                (4.6..5.6).contains(&order),
                "observed order {order}, errors {errs:?}"
            );
        }
    }

    #[test]
    fn embedded_error_estimate_has_order_five_locally() {
        // The local error estimate of one step scales like h^5 (4th-order method's local error).
        let y0 = SVector::<f64, 1>::new(1.0);
        let k1 = ExpSin.rhs(0.3, &y0);
        let (_, e1, _) = dopri_step(&Plain(&ExpSin), &(), 0.3, &y0, &k1, 0.1);
        let (_, e2, _) = dopri_step(&Plain(&ExpSin), &(), 0.3, &y0, &k1, 0.05);
        let order = (e1[0].abs() / e2[0].abs()).log2();
        assert!((4.5..5.6).contains(&order), "{order}");
    }

    #[test]
    fn adaptive_solution_meets_tolerance_and_stops_exactly() {
        let mut solver = DormandPrince::new(1e-10, 1e-12).unwrap();
        let mut y = Vector2::new(1.0, 0.0);
        let w = 3.0;
        let mut t = 0.0;
        for k in 1..=1000 {
            let t1 = k as f64 * 1e-2;
            solver.integrate(&Oscillator(w), t, t1, &mut y).unwrap();
            t = t1;
            assert!((y[0] - (w * t).cos()).abs() < 1e-8, "t = {t}: {}", y[0]);
        }
    }

    #[test]
    fn tighter_tolerance_gives_smaller_error() {
        let mut prev = f64::INFINITY;
        for tol in [1e-4, 1e-6, 1e-8, 1e-10] {
            let mut solver = DormandPrince::new(tol, tol * 1e-2).unwrap();
            let mut y = SVector::<f64, 1>::new(1.0);
            solver.integrate(&ExpSin, 0.0, 10.0, &mut y).unwrap();
            let err = (y[0] - 10.0f64.sin().exp()).abs();
            assert!(err < prev && err < 100.0 * tol, "tol {tol}: err {err}");
            prev = err;
        }
    }

    #[test]
    fn step_size_is_kept_across_calls() {
        // Short calls must not force tiny steps: 1000 calls over 10 s of a
        // slow oscillator need about one step each, not many.
        let mut solver = DormandPrince::new(1e-6, 1e-9).unwrap();
        let mut y = Vector2::new(1.0, 0.0);
        for k in 0..1000 {
            solver
                .integrate(
                    &Oscillator(1.0),
                    k as f64 * 1e-2,
                    (k + 1) as f64 * 1e-2,
                    &mut y,
                )
                .unwrap();
        }
        let s = solver.stats();
        assert!(s.accepted <= 1100, "{s:?}");
        // One slope per call (the torque may change), six per step, one for the
        // initial step-size guess.
        assert_eq!(s.rhs_calls, 1000 + 6 * (s.accepted + s.rejected) + 1);
    }

    #[test]
    fn non_finite_system_is_an_error_not_a_hang() {
        struct Blowup;
        impl OdeSystem<nalgebra::U1> for Blowup {
            fn rhs(&self, _t: f64, y: &SVector<f64, 1>) -> SVector<f64, 1> {
                SVector::<f64, 1>::new(y[0] * y[0])
            }
        }
        let mut solver = DormandPrince::new(1e-8, 1e-10).unwrap();
        let mut y = SVector::<f64, 1>::new(1.0);
        // y = 1/(1 - t) blows up at t = 1.
        let err = solver.integrate(&Blowup, 0.0, 2.0, &mut y).unwrap_err();
        assert!(matches!(err, Error::Integration { .. }), "{err}");
    }

    #[test]
    fn rejects_bad_tolerances() {
        assert!(DormandPrince::new(0.0, 1e-9).is_err());
        assert!(DormandPrince::new(1e-6, -1.0).is_err());
        assert!(DormandPrince::new(f64::NAN, 1e-9).is_err());
    }
}
