//! The arms: the paper's two-link planar arm (Eq. 1, 40-42) in closed form,
//! and serial chains of any number of joints read from URDF ([`SerialChain`]).
//!
//! The two-link arm:
//!
//! ```text
//! M(q) a + C(q, v) v + G(q) + F = tau                                 (Eq. 1)
//! M = [a + 2c cos q2 + 2d sin q2,  b + c cos q2 + d sin q2;
//!      b + c cos q2 + d sin q2,    b]                                 (Eq. 40)
//! C = [(-2c s2 + 2d c2) v2,  (-c s2 + d c2) v2;
//!      ( c s2 - d c2) v1,     0]                                      (Eq. 41)
//! G = [c e2 c12 + d e2 s12 + (a - b + e1) e2 c1;
//!      c e2 c12 + d e2 s12]                                           (Eq. 42)
//! ```
//!
//! Units: rad, rad/s, kg m^2 (a, b, c, d), N m.

mod chain;
mod urdf;

pub(crate) use chain::STACK_JOINTS;
pub use chain::{BodyInertia, ChainJoint, JointKind, Pose, SerialChain, STANDARD_GRAVITY};
pub(crate) use urdf::written;

use crate::elementary::sin_cos;
use crate::error::{require_finite, require_positive, Error, Result};
use crate::{JointDim, JointMatrix, JointStorage, JointVector, Matrix2, Vector2, U2};
use nalgebra::{DefaultAllocator, Dim};
use serde::{Deserialize, Serialize};

/// The lumped parameters (a, b, c, d, e1, e2) of Eq. 40-42.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmParameters {
    /// kg m^2.
    pub a: f64,
    /// kg m^2.
    pub b: f64,
    /// kg m^2.
    pub c: f64,
    /// kg m^2.
    pub d: f64,
    /// kg m^2 (enters gravity only through `(a - b + e1) e2`).
    pub e1: f64,
    /// 1/s^2 (g / l1).
    pub e2: f64,
}

impl Default for ArmParameters {
    /// The paper's preset (Section 4, read as in NOTES): a = 6.7, b = 3.4,
    /// c = 3, d = 0, e1 = -7/12, e2 = 9.8.
    fn default() -> Self {
        Self::paper()
    }
}

impl ArmParameters {
    /// The `paper` preset: a = 6.7, b = 3.4, c = 3, d = 0, e1 = -7/12, e2 = 9.8.
    pub fn paper() -> Self {
        Self {
            a: 6.7,
            b: 3.4,
            c: 3.0,
            d: 0.0,
            e1: -7.0 / 12.0,
            e2: 9.8,
        }
    }
}

/// Physical link parameters: link 1 (mass `m1`, length `l1`, centre of mass
/// `lc1` from joint 1, inertia `i1` about its centre of mass) and the end
/// link treated as one body (mass `me`, centre of mass `lce` from joint 2 at
/// angle offset `de`, inertia `ie` about its centre of mass); gravity `g`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PhysicalParameters {
    /// kg.
    pub m1: f64,
    /// m.
    pub l1: f64,
    /// m.
    pub lc1: f64,
    /// kg m^2.
    pub i1: f64,
    /// kg.
    pub me: f64,
    /// m.
    pub lce: f64,
    /// kg m^2.
    pub ie: f64,
    /// rad.
    pub de: f64,
    /// m/s^2.
    pub g: f64,
}

impl Default for PhysicalParameters {
    /// The textbook arm behind the paper's numbers: m1 = 1, l1 = 1,
    /// lc1 = 1/2, I1 = 1/12, me = 3, lce = 1, Ie = 2/5, de = 0, g = 9.8.
    fn default() -> Self {
        Self {
            m1: 1.0,
            l1: 1.0,
            lc1: 0.5,
            i1: 1.0 / 12.0,
            me: 3.0,
            lce: 1.0,
            ie: 0.4,
            de: 0.0,
            g: 9.8,
        }
    }
}

impl PhysicalParameters {
    /// Validates and converts to the lumped parameters:
    /// a = I1 + m1 lc1^2 + Ie + me lce^2 + me l1^2, b = Ie + me lce^2,
    /// c = me l1 lce cos de, d = me l1 lce sin de,
    /// e1 = m1 l1 lc1 - I1 - m1 lc1^2, e2 = g / l1
    /// (so that (a - b + e1) e2 = (m1 lc1 + me l1) g, the physical joint-1
    /// gravity coefficient).
    pub fn to_lumped(&self) -> Result<ArmParameters> {
        require_positive("m1", self.m1)?;
        require_positive("l1", self.l1)?;
        require_positive("me", self.me)?;
        require_finite("lc1", self.lc1)?;
        require_finite("lce", self.lce)?;
        require_finite("de", self.de)?;
        require_finite("g", self.g)?;
        if !(self.i1.is_finite() && self.i1 >= 0.0) {
            return Err(Error::invalid(
                "i1",
                self.i1,
                "must be a finite number >= 0",
            ));
        }
        if !(self.ie.is_finite() && self.ie >= 0.0) {
            return Err(Error::invalid(
                "ie",
                self.ie,
                "must be a finite number >= 0",
            ));
        }
        let Self {
            m1,
            l1,
            lc1,
            i1,
            me,
            lce,
            ie,
            de,
            g,
        } = *self;
        Ok(ArmParameters {
            a: i1 + m1 * lc1 * lc1 + ie + me * lce * lce + me * l1 * l1,
            b: ie + me * lce * lce,
            c: me * l1 * lce * de.cos(),
            d: me * l1 * lce * de.sin(),
            e1: m1 * l1 * lc1 - i1 - m1 * lc1 * lc1,
            e2: g / l1,
        })
    }
}

impl PhysicalParameters {
    /// An error of the lumped parameters derived from these, restated for
    /// the physical parameter that decides it: `b <= 0` and a singular
    /// M(q) need a point-mass end link (`ie = 0`) on a link 1 or end link
    /// without inertia, so `ie` is named; a lumped value that overflowed
    /// names the largest physical value in its formula (`l1` for e2 = g / l1).
    fn physical_error(&self, e: Error) -> Error {
        let Error::InvalidParameter { field, allowed, .. } = e else {
            return e;
        };
        let (key, value, formula) = match field.as_str() {
            "b" => ("ie", self.ie, "b = ie + me lce^2"),
            "a" if allowed.contains("positive definite") => (
                "ie",
                self.ie,
                "det M >= (i1 + m1 lc1^2)(ie + me lce^2) + me l1^2 ie",
            ),
            "e2" => ("l1", self.l1, "e2 = g / l1"),
            lumped => {
                let (formula, fields): (&str, &[(&str, f64)]) = match lumped {
                    "a" => (
                        "a = i1 + m1 lc1^2 + ie + me lce^2 + me l1^2",
                        &[
                            ("i1", self.i1),
                            ("m1", self.m1),
                            ("lc1", self.lc1),
                            ("ie", self.ie),
                            ("me", self.me),
                            ("lce", self.lce),
                            ("l1", self.l1),
                        ],
                    ),
                    "c" | "d" => (
                        "c + i d = me l1 lce e^(i de)",
                        &[("me", self.me), ("l1", self.l1), ("lce", self.lce)],
                    ),
                    _ => (
                        "e1 = m1 l1 lc1 - i1 - m1 lc1^2",
                        &[
                            ("m1", self.m1),
                            ("l1", self.l1),
                            ("lc1", self.lc1),
                            ("i1", self.i1),
                        ],
                    ),
                };
                let (key, value) = fields.iter().copied().fold(fields[0], |best, f| {
                    if f.1.abs() > best.1.abs() {
                        f
                    } else {
                        best
                    }
                });
                (key, value, formula)
            }
        };
        Error::invalid(
            key,
            value,
            format!("{formula}, of the lumped parameters derived from [plant.physical]: {allowed}"),
        )
    }
}

/// The joint space of an arm: how many joints it has, as a type
/// ([`JointDim`]: [`U2`](type@crate::U2) for the two-link arm, [`Dyn`](crate::Dyn) for a chain read at
/// run time) and as a value.
pub trait JointSpace {
    /// The number of joints as a type.
    type Dof: JointDim;
    /// The number of joints as a value (for `Dyn`, it carries n).
    fn dof(&self) -> Self::Dof;
    /// n.
    fn joint_count(&self) -> usize {
        self.dof().value()
    }
}

/// Rigid-body dynamics of a manipulator of n joints, without friction:
/// M(q) a + C(q, v) v + G(q) = tau (Eq. 1 without F).
///
/// The right-hand side is hot: implementors are used through static
/// dispatch, the two-link arm with stack vectors. Implemented by the
/// crate's arms ([`TwoLinkArm`], [`SerialChain`]); sealed, since the
/// integrator's fast path (a configuration shared by the evaluations of
/// one integration step) is a crate-private supertrait.
// The supertraits are crate-private on purpose: they seal the trait and
// keep the fast paths (the integrator's, the controllers' model terms
// into buffers) out of the public API.
#[allow(private_bounds)]
pub trait Plant: Configured + ModelTerms + Clone + Send + Sync + std::fmt::Debug + 'static
where
    DefaultAllocator: JointStorage<Self::Dof>,
{
    /// Inertia matrix M(q) (kg m^2).
    fn mass_matrix(&self, q: &JointVector<Self::Dof>) -> JointMatrix<Self::Dof>;
    /// Coriolis/centripetal matrix C(q, v) in the arm's own form (for the
    /// two-link arm the paper's Eq. 41; for a chain the Christoffel form).
    fn coriolis(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
    ) -> JointMatrix<Self::Dof>;
    /// Coriolis/centripetal matrix from the Christoffel symbols, for which
    /// Mdot - 2C is skew-symmetric.
    fn coriolis_christoffel(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
    ) -> JointMatrix<Self::Dof>;
    /// Gravity torque G(q) = dU/dq (N m).
    fn gravity(&self, q: &JointVector<Self::Dof>) -> JointVector<Self::Dof>;
    /// Potential energy U(q) (J), zero at the arm's reference height.
    fn potential_energy(&self, q: &JointVector<Self::Dof>) -> f64;

    /// Kinetic energy v^T M v / 2 (J).
    fn kinetic_energy(&self, q: &JointVector<Self::Dof>, v: &JointVector<Self::Dof>) -> f64 {
        0.5 * v.dot(&(self.mass_matrix(q) * v))
    }

    /// Kinetic plus potential energy (J).
    fn mechanical_energy(&self, q: &JointVector<Self::Dof>, v: &JointVector<Self::Dof>) -> f64 {
        self.kinetic_energy(q, v) + self.potential_energy(q)
    }

    /// What a generalised-momentum observer needs at (q, v): the momentum
    /// M(q) v and the drift C(q, v)^T v - G(q) of p' = tau + C^T v - G - F
    /// (C in the Christoffel form).
    fn momentum_terms(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
    ) -> (JointVector<Self::Dof>, JointVector<Self::Dof>) {
        (
            self.mass_matrix(q) * v,
            self.coriolis_christoffel(q, v).transpose() * v - self.gravity(q),
        )
    }

    /// M(q), C(q, v) (the arm's form) and G(q) together, sharing what they
    /// have in common (for controllers that need all three every sample).
    #[allow(clippy::type_complexity)]
    fn terms(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
    ) -> (
        JointMatrix<Self::Dof>,
        JointMatrix<Self::Dof>,
        JointVector<Self::Dof>,
    ) {
        (self.mass_matrix(q), self.coriolis(q, v), self.gravity(q))
    }

    /// [`Self::terms`] and [`Self::momentum_terms`] at the same (q, v),
    /// sharing what they have in common (a controller with a momentum
    /// observer needs both every sample).
    #[allow(clippy::type_complexity)]
    fn terms_and_momentum(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
    ) -> (
        (
            JointMatrix<Self::Dof>,
            JointMatrix<Self::Dof>,
            JointVector<Self::Dof>,
        ),
        (JointVector<Self::Dof>, JointVector<Self::Dof>),
    ) {
        (self.terms(q, v), self.momentum_terms(q, v))
    }

    /// Inverse dynamics of the rigid body: M(q) a + C(q, v) v + G(q) (N m).
    fn inverse_dynamics(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
        a: &JointVector<Self::Dof>,
    ) -> JointVector<Self::Dof> {
        let (m, c, g) = self.terms(q, v);
        m * a + c * v + g
    }

    /// Forward dynamics: a = M^-1 (tau - C v - G), where `tau` is the net
    /// joint torque (actuator minus friction). NaN where M(q) is singular.
    fn forward_dynamics(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
        tau: &JointVector<Self::Dof>,
    ) -> JointVector<Self::Dof> {
        self.forward_dynamics_at(&self.configuration(q), v, tau)
    }
}

/// The plant's side of the integrator's fast path (crate-private): what
/// the dynamics need of a configuration q alone (for the two-link arm: the
/// sines and cosines), computed once so that it can be shared by several
/// evaluations and carried to nearby configurations.
pub(crate) trait Configured: JointSpace
where
    DefaultAllocator: JointStorage<Self::Dof>,
{
    /// The configuration: for the two-link arm, q with its sines and
    /// cosines; for a chain, q.
    type Configuration: Clone + std::fmt::Debug;

    /// The configuration at q, computed afresh.
    fn configuration(&self, q: &JointVector<Self::Dof>) -> Self::Configuration;

    /// The configuration at q from one computed at a nearby point `base`
    /// (the stages of one integration step stay close to where the step
    /// started); equal to [`Self::configuration`] up to rounding. By default
    /// it is computed afresh.
    fn configuration_near(
        &self,
        base: &Self::Configuration,
        q: &JointVector<Self::Dof>,
    ) -> Self::Configuration {
        let _ = base;
        self.configuration(q)
    }

    /// Whether `config` is the configuration at q exactly, so that it can
    /// be used as it is (a chain's, at the start of a step); by default
    /// false, and [`Self::configuration_near`] is used.
    #[inline]
    fn is_configuration_at(
        &self,
        config: &Self::Configuration,
        q: &JointVector<Self::Dof>,
    ) -> bool {
        let _ = (config, q);
        false
    }

    /// Forward dynamics at a configuration: a = M^-1 (tau - C v - G), where
    /// `tau` is the net joint torque (actuator minus friction).
    fn forward_dynamics_at(
        &self,
        config: &Self::Configuration,
        v: &JointVector<Self::Dof>,
        tau: &JointVector<Self::Dof>,
    ) -> JointVector<Self::Dof>;

    /// [`Self::is_configuration_at`] with q as a slice (n entries): the
    /// right-hand side's form, which reads q in the state without copying it.
    #[inline]
    fn is_configuration_at_slice(&self, config: &Self::Configuration, q: &[f64]) -> bool {
        self.is_configuration_at(config, &self.joint_vector(q))
    }

    /// [`Self::configuration_near`] with q as a slice (n entries).
    #[inline]
    fn configuration_near_slice(
        &self,
        base: &Self::Configuration,
        q: &[f64],
    ) -> Self::Configuration {
        self.configuration_near(base, &self.joint_vector(q))
    }

    /// [`Self::forward_dynamics_at`] on slices (n entries each), into `a`:
    /// the same bits. By default through the vectors (free on the stack for
    /// the two-link arm); a chain writes into `a` directly.
    #[inline]
    fn forward_dynamics_into(
        &self,
        config: &Self::Configuration,
        v: &[f64],
        tau: &[f64],
        a: &mut [f64],
    ) {
        let acc = self.forward_dynamics_at(config, &self.joint_vector(v), &self.joint_vector(tau));
        a.copy_from_slice(acc.as_slice());
    }

    /// A joint vector from a slice of n entries.
    #[inline]
    fn joint_vector(&self, x: &[f64]) -> JointVector<Self::Dof> {
        JointVector::<Self::Dof>::from_column_slice_generic(self.dof(), nalgebra::U1, x)
    }

    /// M(q)^-1 b at a configuration: how the accelerations move when the
    /// torque moves by b.
    fn mass_solve_at(
        &self,
        config: &Self::Configuration,
        b: &JointVector<Self::Dof>,
    ) -> JointVector<Self::Dof>;

    /// M(q), from `config` where it holds M at this q (a chain's does), by
    /// default computed afresh: the same matrix either way.
    fn mass_matrix_at(
        &self,
        config: &Self::Configuration,
        q: &JointVector<Self::Dof>,
    ) -> JointMatrix<Self::Dof>
    where
        Self: Plant,
    {
        let _ = config;
        self.mass_matrix(q)
    }
}

/// The model terms a controller or observer needs every sample, written
/// into buffers it keeps ([`TermsBuffer`] and its own vectors), so that an
/// update allocates nothing (crate-private: the real-time path of the
/// controllers; the public way is [`Plant`]'s methods of the same names).
/// Each gives the same values, bit for bit, as that [`Plant`] method: the
/// two-link arm writes the closed forms, a chain of up to eight joints runs
/// its algorithms on stack workspace (a longer chain computes the terms
/// with allocation and copies them).
pub(crate) trait ModelTerms: JointSpace
where
    DefaultAllocator: JointStorage<Self::Dof>,
{
    /// [`Plant::gravity`] into `g`.
    fn gravity_into(&self, q: &JointVector<Self::Dof>, g: &mut JointVector<Self::Dof>);

    /// [`Plant::inverse_dynamics`] into `tau`.
    fn inverse_dynamics_into(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
        a: &JointVector<Self::Dof>,
        tau: &mut JointVector<Self::Dof>,
    );

    /// [`Plant::mass_matrix`] into `m`.
    fn mass_matrix_into(&self, q: &JointVector<Self::Dof>, m: &mut JointMatrix<Self::Dof>);

    /// [`Plant::coriolis`] into `c`.
    fn coriolis_into(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
        c: &mut JointMatrix<Self::Dof>,
    );

    /// [`Plant::terms`] into `out.m`, `out.c`, `out.g` (the momentum terms
    /// are left as they are).
    fn terms_into(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
        out: &mut TermsBuffer<Self::Dof>,
    );

    /// [`Plant::terms_and_momentum`] into every field of `out`.
    fn terms_and_momentum_into(
        &self,
        q: &JointVector<Self::Dof>,
        v: &JointVector<Self::Dof>,
        out: &mut TermsBuffer<Self::Dof>,
    );
}

/// Where [`ModelTerms`] writes M(q), C(q, v), G(q) and the momentum
/// observer's M(q) v and C(q, v)^T v - G(q) (Christoffel form): sized for
/// the arm's joints at construction and kept by a controller.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct TermsBuffer<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    /// M(q) (kg m^2).
    pub(crate) m: JointMatrix<D>,
    /// C(q, v) in the arm's form (N m s).
    pub(crate) c: JointMatrix<D>,
    /// G(q) (N m).
    pub(crate) g: JointVector<D>,
    /// The momentum M(q) v (kg m^2/s).
    pub(crate) momentum: JointVector<D>,
    /// The drift C(q, v)^T v - G(q) of the momentum (N m).
    pub(crate) drift: JointVector<D>,
}

impl<D: JointDim> TermsBuffer<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// Zeros for `joints` joints.
    pub(crate) fn new(joints: D) -> Self {
        Self {
            m: JointMatrix::<D>::zeros_generic(joints, joints),
            c: JointMatrix::<D>::zeros_generic(joints, joints),
            g: crate::joint_zeros(joints),
            momentum: crate::joint_zeros(joints),
            drift: crate::joint_zeros(joints),
        }
    }
}

/// [`solve_spd`] into `x`, bit for bit: Cramer's rule for two joints, else
/// nalgebra's Cholesky factorisation in place on `scratch` (kept by the
/// caller, sized on the first call; after a matrix that is not positive
/// definite it is sized again), so that no allocation is made.
#[inline]
pub(crate) fn solve_spd_into<D: JointDim>(
    m: &JointMatrix<D>,
    b: &JointVector<D>,
    x: &mut JointVector<D>,
    scratch: &mut Option<JointMatrix<D>>,
) where
    DefaultAllocator: JointStorage<D>,
{
    if b.len() == 2 {
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        x[0] = (m[(1, 1)] * b[0] - m[(0, 1)] * b[1]) / det;
        x[1] = (m[(0, 0)] * b[1] - m[(1, 0)] * b[0]) / det;
        return;
    }
    let mut work = match scratch.take() {
        Some(w) if w.shape() == m.shape() => w,
        _ => m.clone(),
    };
    work.copy_from(m);
    match nalgebra::Cholesky::new(work) {
        Some(chol) => {
            x.copy_from(b);
            chol.solve_mut(x);
            *scratch = Some(chol.unpack_dirty());
        }
        None => x.fill(f64::NAN),
    }
}

/// Solves `m x = b` for a symmetric positive definite `m`: by Cramer's rule
/// for two joints ([`solve2`]'s arithmetic), by Cholesky otherwise; NaN
/// where `m` is not positive definite.
#[inline]
pub fn solve_spd<D: JointDim>(m: &JointMatrix<D>, b: &JointVector<D>) -> JointVector<D>
where
    DefaultAllocator: JointStorage<D>,
{
    if b.len() == 2 {
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        let mut x = b.clone();
        x[0] = (m[(1, 1)] * b[0] - m[(0, 1)] * b[1]) / det;
        x[1] = (m[(0, 0)] * b[1] - m[(1, 0)] * b[0]) / det;
        return x;
    }
    match m.clone().cholesky() {
        Some(chol) => chol.solve(b),
        None => b.map(|_| f64::NAN),
    }
}

/// Solves the 2x2 system `m x = b` by Cramer's rule (m is positive definite).
#[inline]
pub fn solve2(m: &Matrix2, b: &Vector2) -> Vector2 {
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    Vector2::new(
        (m[(1, 1)] * b[0] - m[(0, 1)] * b[1]) / det,
        (m[(0, 0)] * b[1] - m[(1, 0)] * b[0]) / det,
    )
}

/// The two-link arm of Eq. 40-42.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwoLinkArm {
    params: ArmParameters,
    products: ParameterProducts,
}

/// Products of the lumped parameters that M(q), G(q) and U(q) multiply by
/// the trigonometry, formed once at construction instead of at every
/// right-hand side: the same products of the same numbers, so the same
/// bits (tested against the formulas).
#[derive(Debug, Clone, Copy, PartialEq)]
struct ParameterProducts {
    /// 2 c and 2 d (kg m^2), of M11.
    two_c: f64,
    two_d: f64,
    /// c e2 and d e2, of G2 and U (e2 = g, m/s^2).
    c_e2: f64,
    d_e2: f64,
    /// (a - b + e1) e2, of G1 and U.
    first_e2: f64,
}

impl ParameterProducts {
    fn of(p: &ArmParameters) -> Self {
        let ArmParameters { a, b, c, d, e1, e2 } = *p;
        Self {
            two_c: 2.0 * c,
            two_d: 2.0 * d,
            c_e2: c * e2,
            d_e2: d * e2,
            first_e2: (a - b + e1) * e2,
        }
    }
}

impl TwoLinkArm {
    /// Builds the arm, rejecting parameter sets for which M(q) is not
    /// positive definite for every q. With R = sqrt(c^2 + d^2),
    /// det M = a b - b^2 - R^2 cos^2(q2 - atan2(d, c)), so M > 0 for all q
    /// iff b > 0 and a b - b^2 - R^2 > 0.
    pub fn new(params: ArmParameters) -> Result<Self> {
        let ArmParameters { a, b, c, d, e1, e2 } = params;
        for (name, value) in [
            ("a", a),
            ("b", b),
            ("c", c),
            ("d", d),
            ("e1", e1),
            ("e2", e2),
        ] {
            require_finite(name, value)?;
        }
        require_positive("b", b)?;
        let min_det = a * b - b * b - (c * c + d * d);
        if min_det <= 0.0 {
            return Err(Error::invalid(
                "a",
                a,
                format!(
                    "M(q) must be positive definite for every q: need a*b - b^2 - c^2 - d^2 > 0, got {min_det}"
                ),
            ));
        }
        Ok(Self {
            params,
            products: ParameterProducts::of(&params),
        })
    }

    /// The paper's preset.
    pub fn paper() -> Self {
        Self::new(ArmParameters::paper()).expect("the paper preset is valid")
    }

    /// From physical link parameters (see [`PhysicalParameters::to_lumped`]).
    /// An error names a physical parameter (`ie`, `l1`, ...), never a
    /// lumped one: those are not keys of the physical table.
    pub fn from_physical(p: &PhysicalParameters) -> Result<Self> {
        Self::new(p.to_lumped()?).map_err(|e| p.physical_error(e))
    }

    /// The lumped parameters.
    pub fn parameters(&self) -> &ArmParameters {
        &self.params
    }

    /// The smallest eigenvalue of M(q) over all q (kg m^2): a lower bound
    /// useful for stiffness and gain estimates.
    pub fn min_inertia_eigenvalue(&self) -> f64 {
        // Eigenvalues of M at the worst q2 (cos^2 = 1 in the coupling).
        let ArmParameters { a, b, c, d, .. } = self.params;
        let r = (c * c + d * d).sqrt();
        let m11 = a + 2.0 * r;
        let m12 = b + r;
        let tr = m11 + b;
        let det = m11 * b - m12 * m12;
        0.5 * (tr - (tr * tr - 4.0 * det).max(0.0).sqrt())
    }

    /// U(q) with dU/dq = G (Eq. 42), U(0) = 0, from the trigonometry.
    #[inline]
    fn potential_with(&self, angles: &Angles) -> f64 {
        let ParameterProducts {
            c_e2,
            d_e2,
            first_e2,
            ..
        } = self.products;
        let Angles { s1, s12, c12, .. } = *angles;
        // c e2 s12 - d e2 (c12 - 1) + (a - b + e1) e2 s1.
        c_e2 * s12 - d_e2 * (c12 - 1.0) + first_e2 * s1
    }

    /// M(q) (Eq. 40) from sin q2 and cos q2.
    #[inline]
    fn mass_from(&self, s2: f64, c2: f64) -> Matrix2 {
        let ArmParameters { a, b, c, d, .. } = self.params;
        let ParameterProducts { two_c, two_d, .. } = self.products;
        let m12 = b + c * c2 + d * s2;
        // a + 2 c c2 + 2 d s2.
        Matrix2::new(a + two_c * c2 + two_d * s2, m12, m12, b)
    }

    /// M, C (paper form), G and h = dM12/dq2 from the trigonometry.
    #[inline]
    fn terms_with(&self, angles: &Angles, v: &Vector2) -> (Matrix2, Matrix2, Vector2, f64) {
        let ArmParameters { c, d, .. } = self.params;
        let ParameterProducts {
            c_e2,
            d_e2,
            first_e2,
            ..
        } = self.products;
        let Angles {
            c1,
            s2,
            c2,
            s12,
            c12,
            ..
        } = *angles;
        let h = -c * s2 + d * c2;
        // c e2 c12 + d e2 s12, and G1 = G2 + (a - b + e1) e2 c1.
        let g2 = c_e2 * c12 + d_e2 * s12;
        (
            self.mass_from(s2, c2),
            Matrix2::new(2.0 * h * v[1], h * v[1], -h * v[0], 0.0),
            Vector2::new(g2 + first_e2 * c1, g2),
            h,
        )
    }

    /// h(q2) = -c sin q2 + d cos q2 = dM12/dq2, the coefficient of every
    /// velocity product.
    #[inline]
    fn h(&self, q: &Vector2) -> f64 {
        let (s2, c2) = sin_cos(q[1]);
        -self.params.c * s2 + self.params.d * c2
    }
}

impl JointSpace for TwoLinkArm {
    type Dof = U2;
    #[inline]
    fn dof(&self) -> U2 {
        U2
    }
}

impl Plant for TwoLinkArm {
    /// The trigonometry shared.
    #[inline]
    fn terms(&self, q: &Vector2, v: &Vector2) -> (Matrix2, Matrix2, Vector2) {
        let (m, c, g, _) = self.terms_with(&Angles::of(q), v);
        (m, c, g)
    }

    /// From one evaluation of the trigonometry.
    #[inline]
    fn terms_and_momentum(
        &self,
        q: &Vector2,
        v: &Vector2,
    ) -> ((Matrix2, Matrix2, Vector2), (Vector2, Vector2)) {
        let (m, c, g, h) = self.terms_with(&Angles::of(q), v);
        let christoffel = Matrix2::new(h * v[1], h * (v[0] + v[1]), -h * v[0], 0.0);
        ((m, c, g), (m * v, christoffel.transpose() * v - g))
    }

    #[inline]
    fn mass_matrix(&self, q: &Vector2) -> Matrix2 {
        let (s2, c2) = sin_cos(q[1]);
        self.mass_from(s2, c2)
    }

    #[inline]
    fn coriolis(&self, q: &Vector2, v: &Vector2) -> Matrix2 {
        let h = self.h(q);
        Matrix2::new(2.0 * h * v[1], h * v[1], -h * v[0], 0.0)
    }

    #[inline]
    fn coriolis_christoffel(&self, q: &Vector2, v: &Vector2) -> Matrix2 {
        let h = self.h(q);
        Matrix2::new(h * v[1], h * (v[0] + v[1]), -h * v[0], 0.0)
    }

    #[inline]
    fn gravity(&self, q: &Vector2) -> Vector2 {
        let ParameterProducts {
            c_e2,
            d_e2,
            first_e2,
            ..
        } = self.products;
        let Angles { c1, s12, c12, .. } = Angles::of(q);
        let g2 = c_e2 * c12 + d_e2 * s12;
        Vector2::new(g2 + first_e2 * c1, g2)
    }

    #[inline]
    fn potential_energy(&self, q: &Vector2) -> f64 {
        self.potential_with(&Angles::of(q))
    }

    #[inline]
    fn mechanical_energy(&self, q: &Vector2, v: &Vector2) -> f64 {
        // Same as the default, with the trigonometry computed once.
        let angles = Angles::of(q);
        let (m, _, _, _) = self.terms_with(&angles, v);
        0.5 * v.dot(&(m * v)) + self.potential_with(&angles)
    }

    #[inline]
    fn momentum_terms(&self, q: &Vector2, v: &Vector2) -> (Vector2, Vector2) {
        // Same as the default, with the trigonometry computed once.
        self.terms_and_momentum(q, v).1
    }
}

/// The closed forms of [`Plant`], written into the buffers.
impl ModelTerms for TwoLinkArm {
    #[inline]
    fn gravity_into(&self, q: &Vector2, g: &mut Vector2) {
        *g = self.gravity(q);
    }

    #[inline]
    fn inverse_dynamics_into(&self, q: &Vector2, v: &Vector2, a: &Vector2, tau: &mut Vector2) {
        *tau = self.inverse_dynamics(q, v, a);
    }

    #[inline]
    fn mass_matrix_into(&self, q: &Vector2, m: &mut Matrix2) {
        *m = self.mass_matrix(q);
    }

    #[inline]
    fn coriolis_into(&self, q: &Vector2, v: &Vector2, c: &mut Matrix2) {
        *c = self.coriolis(q, v);
    }

    #[inline]
    fn terms_into(&self, q: &Vector2, v: &Vector2, out: &mut TermsBuffer<U2>) {
        (out.m, out.c, out.g) = self.terms(q, v);
    }

    #[inline]
    fn terms_and_momentum_into(&self, q: &Vector2, v: &Vector2, out: &mut TermsBuffer<U2>) {
        ((out.m, out.c, out.g), (out.momentum, out.drift)) = self.terms_and_momentum(q, v);
    }
}

impl Configured for TwoLinkArm {
    type Configuration = ArmConfiguration;

    #[inline]
    fn configuration(&self, q: &Vector2) -> ArmConfiguration {
        ArmConfiguration {
            q: [q[0], q[1]],
            angles: Angles::of(q),
        }
    }

    #[inline]
    fn configuration_near(&self, base: &ArmConfiguration, q: &Vector2) -> ArmConfiguration {
        let d1 = q[0] - base.q[0];
        let d2 = q[1] - base.q[1];
        // Written so that NaN falls back too.
        if !(d1.abs() <= NEAR_ANGLE && d2.abs() <= NEAR_ANGLE) {
            return self.configuration(q);
        }
        let b = &base.angles;
        let (s1, c1) = rotate(b.s1, b.c1, d1);
        let (s2, c2) = rotate(b.s2, b.c2, d2);
        ArmConfiguration {
            q: [q[0], q[1]],
            angles: Angles::from_joints(s1, c1, s2, c2),
        }
    }

    #[inline]
    fn mass_solve_at(&self, config: &ArmConfiguration, d: &Vector2) -> Vector2 {
        let m = self.mass_from(config.angles.s2, config.angles.c2);
        let inv_det = 1.0 / (m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)]);
        Vector2::new(
            (m[(1, 1)] * d[0] - m[(0, 1)] * d[1]) * inv_det,
            (m[(0, 0)] * d[1] - m[(1, 0)] * d[0]) * inv_det,
        )
    }

    #[inline]
    fn forward_dynamics_at(
        &self,
        config: &ArmConfiguration,
        v: &Vector2,
        tau: &Vector2,
    ) -> Vector2 {
        // The shared trigonometry (the C matrix of `terms_with` goes unused:
        // h enters directly).
        let (m, _, g, h) = self.terms_with(&config.angles, v);
        let (m11, m12, b) = (m[(0, 0)], m[(0, 1)], m[(1, 1)]);
        let r1 = tau[0] - (2.0 * h * v[0] * v[1] + h * v[1] * v[1]) - g[0];
        let r2 = tau[1] + h * v[0] * v[0] - g[1];
        // 1/det is computed from the angles alone, in parallel with the
        // torques, so the division is off the friction's dependency chain.
        let inv_det = 1.0 / (m11 * b - m12 * m12);
        Vector2::new(
            (b * r1 - m12 * r2) * inv_det,
            (m11 * r2 - m12 * r1) * inv_det,
        )
    }
}

/// sin and cos of q1, q2 and q1 + q2, from two `sin_cos` calls and the
/// angle-addition formulas (within 2 ulp of direct evaluation; the
/// plant's right-hand side needs all six on every call).
#[derive(Debug, Clone, Copy)]
struct Angles {
    s1: f64,
    c1: f64,
    s2: f64,
    c2: f64,
    s12: f64,
    c12: f64,
}

thread_local! {
    /// The last q (its bits) [`Angles::of`] was asked for on this thread,
    /// with its angles. At every control sample of a run the same q is
    /// asked for three times (the logged mechanical energy, the
    /// controller's model terms of the measured q, the integrator's step
    /// start), so two of the three pairs of `sin_cos` are read here. The
    /// angles are a function of q's bits alone, so a hit returns what the
    /// computation would: the same bits.
    static LAST_ANGLES: std::cell::Cell<([u64; 2], Angles)> = const {
        std::cell::Cell::new(([0, 0], Angles::AT_ZERO))
    };
}

impl Angles {
    /// The angles of q = (+0, +0), which `of` computes exactly: sin 0 = 0,
    /// cos 0 = 1 and the angle-addition formulas give s12 = 0, c12 = 1.
    const AT_ZERO: Self = Self {
        s1: 0.0,
        c1: 1.0,
        s2: 0.0,
        c2: 1.0,
        s12: 0.0,
        c12: 1.0,
    };

    /// The angles of q: [`Self::compute`], or the same bits remembered
    /// from the last call on this thread with the same q ([`LAST_ANGLES`]).
    #[inline]
    fn of(q: &Vector2) -> Self {
        let key = [q[0].to_bits(), q[1].to_bits()];
        LAST_ANGLES.with(|last| {
            let (k, angles) = last.get();
            if k == key {
                return angles;
            }
            let angles = Self::compute(q);
            last.set((key, angles));
            angles
        })
    }

    /// sin and cos of q1 and q2 by `sin_cos`, then those of q1 + q2.
    #[inline]
    fn compute(q: &Vector2) -> Self {
        let (s1, c1) = sin_cos(q[0]);
        let (s2, c2) = sin_cos(q[1]);
        Self::from_joints(s1, c1, s2, c2)
    }

    #[inline]
    fn from_joints(s1: f64, c1: f64, s2: f64, c2: f64) -> Self {
        Self {
            s1,
            c1,
            s2,
            c2,
            s12: s1 * c2 + c1 * s2,
            c12: c1 * c2 - s1 * s2,
        }
    }
}

impl Default for Angles {
    /// The angles of q = 0.
    fn default() -> Self {
        Self::AT_ZERO
    }
}

/// The two-link arm's configuration: q with the sines and cosines of q1,
/// q2 and q1 + q2 (see [`Configured::Configuration`]).
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct ArmConfiguration {
    q: [f64; 2],
    angles: Angles,
}

/// How far (rad, per joint) [`Configured::configuration_near`] carries the
/// two-link arm's trigonometry by rotation instead of computing it afresh:
/// 1/128 rad, 7.8 rad/s over a 1 ms step (the paper's reference peaks at
/// 0.94 rad/s).
pub(crate) const NEAR_ANGLE: f64 = 1.0 / 128.0;

/// (sin(x + d), cos(x + d)) from (sin x, cos x) for |d| <= 1/128, by the
/// angle-addition formulas with sin d and cos d - 1 from their Taylor
/// series: the first neglected terms, d^7/7! and d^8/8!, are below 4e-19
/// and 4e-22, far under an ulp. The corrections are added last, to the
/// known values, so the result is within about an ulp (absolute) of the
/// direct evaluation.
#[inline]
fn rotate(s: f64, c: f64, d: f64) -> (f64, f64) {
    let d2 = d * d;
    let sin_d = d + d * d2 * (-1.0 / 6.0 + d2 * (1.0 / 120.0));
    let cos_d_m1 = d2 * (-0.5 + d2 * (1.0 / 24.0 - d2 * (1.0 / 720.0)));
    (
        s + (s * cos_d_m1 + c * sin_d),
        c + (c * cos_d_m1 - s * sin_d),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn angle_bits(a: &Angles) -> [u64; 6] {
        [a.s1, a.c1, a.s2, a.c2, a.s12, a.c12].map(f64::to_bits)
    }

    proptest! {
        #[test]
        fn the_parameter_products_give_the_formulas_bits(
            q in proptest::array::uniform2(-7.0f64..7.0),
            v in proptest::array::uniform2(-3.0f64..3.0),
            tau in proptest::array::uniform2(-100.0f64..100.0),
            scale in proptest::array::uniform2(0.5f64..2.0),
        ) {
            // The paper's arm, and one with other masses (e2 = g kept).
            let paper = ArmParameters::paper();
            let other = ArmParameters {
                a: paper.a * scale[0],
                b: paper.b * scale[0],
                c: paper.c * scale[1],
                d: paper.d * scale[1] + 0.01,
                e1: paper.e1 * scale[1],
                ..paper
            };
            for params in [paper, other] {
                let Ok(arm) = TwoLinkArm::new(params) else { continue };
                let ArmParameters { a, b, c, d, e1, e2 } = params;
                let (q, v, tau) = (Vector2::from(q), Vector2::from(v), Vector2::from(tau));
                let (s1, c1) = sin_cos(q[0]);
                let (s2, c2) = sin_cos(q[1]);
                let (s12, c12) = (s1 * c2 + c1 * s2, c1 * c2 - s1 * s2);
                // The formulas as written before session 10.
                let m12 = b + c * c2 + d * s2;
                let m11 = a + 2.0 * c * c2 + 2.0 * d * s2;
                let g2 = c * e2 * c12 + d * e2 * s12;
                let g1 = g2 + (a - b + e1) * e2 * c1;
                let u = c * e2 * s12 - d * e2 * (c12 - 1.0) + (a - b + e1) * e2 * s1;
                let h = -c * s2 + d * c2;
                let r1 = tau[0] - (2.0 * h * v[0] * v[1] + h * v[1] * v[1]) - g1;
                let r2 = tau[1] + h * v[0] * v[0] - g2;
                let inv_det = 1.0 / (m11 * b - m12 * m12);
                let acc = [(b * r1 - m12 * r2) * inv_det, (m11 * r2 - m12 * r1) * inv_det];
                let bits = |x: &[f64]| x.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                prop_assert_eq!(bits(arm.mass_matrix(&q).as_slice()), bits(&[m11, m12, m12, b]));
                prop_assert_eq!(bits(arm.gravity(&q).as_slice()), bits(&[g1, g2]));
                prop_assert_eq!(arm.potential_energy(&q).to_bits(), u.to_bits());
                let config = arm.configuration(&q);
                let a_new = arm.forward_dynamics_at(&config, &v, &tau);
                prop_assert_eq!(bits(a_new.as_slice()), bits(&acc));
            }
        }
    }

    #[test]
    fn remembered_angles_are_the_computed_ones_bit_for_bit() {
        // The memo's starting entry is q = (+0, +0): it must be what the
        // computation gives there, and -0 (other bits) must not hit it.
        assert_eq!(
            angle_bits(&Angles::AT_ZERO),
            angle_bits(&Angles::compute(&Vector2::zeros()))
        );
        let qs = [
            Vector2::new(0.0, 0.0),
            Vector2::new(-0.0, 0.0),
            Vector2::new(0.0, -0.0),
            Vector2::new(0.2, 0.2),
            Vector2::new(0.2, 0.2),
            Vector2::new(0.2, 0.2f64.next_up()),
            Vector2::new(-1.3, 2.9),
            Vector2::new(-1.3, 2.9),
            Vector2::new(0.2, 0.2),
            Vector2::new(40.0, -7.5),
            Vector2::new(f64::NAN, 0.1),
            Vector2::new(f64::NAN, 0.1),
        ];
        // Each q asked for twice in a row (a hit) and after another (a miss).
        for q in qs.iter().chain(qs.iter().rev()) {
            for _ in 0..2 {
                assert_eq!(
                    angle_bits(&Angles::of(q)),
                    angle_bits(&Angles::compute(q)),
                    "q = {q:?}"
                );
            }
        }
        // And what the arm's terms see.
        let arm = TwoLinkArm::paper();
        let q = Vector2::new(0.7, -0.4);
        let first = arm.gravity(&q);
        let again = arm.gravity(&q);
        let direct = {
            let (s1, c1) = sin_cos(q[0]);
            let (s2, c2) = sin_cos(q[1]);
            let a = Angles::from_joints(s1, c1, s2, c2);
            let ArmParameters {
                a: pa,
                b,
                c,
                d,
                e1,
                e2,
            } = arm.params;
            let g2 = c * e2 * a.c12 + d * e2 * a.s12;
            Vector2::new(g2 + (pa - b + e1) * e2 * a.c1, g2)
        };
        assert_eq!(first, direct);
        assert_eq!(again, direct);
    }

    fn dmdt(arm: &TwoLinkArm, q: &Vector2, v: &Vector2) -> Matrix2 {
        // Central difference of M along the motion.
        let h = 1e-6;
        (arm.mass_matrix(&(q + v * h)) - arm.mass_matrix(&(q - v * h))) / (2.0 * h)
    }

    #[test]
    fn paper_preset_and_physical_path_differ_only_in_e1() {
        let phys = PhysicalParameters::default().to_lumped().unwrap();
        let paper = ArmParameters::paper();
        assert!((phys.a - (6.7 + 1.0 / 30.0)).abs() < 1e-12); // 6.733, printed 6.7
        assert!((phys.b - paper.b).abs() < 1e-12);
        assert!((phys.c - paper.c).abs() < 1e-12);
        assert!((phys.d - paper.d).abs() < 1e-12);
        assert!((phys.e2 - paper.e2).abs() < 1e-12);
        assert!((phys.e1 - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn physical_gravity_is_the_gravity_of_the_links() {
        let p = PhysicalParameters {
            de: 0.3,
            ..PhysicalParameters::default()
        };
        let arm = TwoLinkArm::from_physical(&p).unwrap();
        let q = Vector2::new(0.4, -1.1);
        // Potential energy of the two centres of mass; the end link's centre
        // sits at angle q1 + q2 - de (the sign convention of Eq. 40's d term).
        let u = |q: &Vector2| {
            p.m1 * p.g * p.lc1 * q[0].sin()
                + p.me * p.g * (p.l1 * q[0].sin() + p.lce * (q[0] + q[1] - p.de).sin())
        };
        let h = 1e-6;
        let g1 = (u(&(q + Vector2::new(h, 0.0))) - u(&(q - Vector2::new(h, 0.0)))) / (2.0 * h);
        let g2 = (u(&(q + Vector2::new(0.0, h))) - u(&(q - Vector2::new(0.0, h)))) / (2.0 * h);
        let g = arm.gravity(&q);
        assert!((g[0] - g1).abs() < 1e-7, "{} vs {}", g[0], g1);
        assert!((g[1] - g2).abs() < 1e-7, "{} vs {}", g[1], g2);
    }

    #[test]
    fn physical_inertia_is_the_inertia_of_the_links() {
        // Kinetic energy of the two rigid bodies computed from the link
        // velocities, against v^T M v / 2.
        let p = PhysicalParameters {
            de: -0.2,
            ..PhysicalParameters::default()
        };
        let arm = TwoLinkArm::from_physical(&p).unwrap();
        let q = Vector2::new(0.7, 0.9);
        let v = Vector2::new(-1.3, 0.4);
        let w1 = v[0];
        let w2 = v[0] + v[1];
        let t1 = 0.5 * (p.i1 + p.m1 * p.lc1 * p.lc1) * w1 * w1;
        let th = q[0] + q[1] - p.de;
        let vx = -p.l1 * q[0].sin() * w1 - p.lce * th.sin() * w2;
        let vy = p.l1 * q[0].cos() * w1 + p.lce * th.cos() * w2;
        let t2 = 0.5 * p.me * (vx * vx + vy * vy) + 0.5 * p.ie * w2 * w2;
        assert!((arm.kinetic_energy(&q, &v) - (t1 + t2)).abs() < 1e-12);
    }

    #[test]
    fn rejects_parameters_with_singular_inertia() {
        let bad = ArmParameters {
            c: 4.0,
            ..ArmParameters::paper()
        };
        assert!(TwoLinkArm::new(bad).is_err());
        assert!(TwoLinkArm::new(ArmParameters {
            b: -1.0,
            ..ArmParameters::paper()
        })
        .is_err());
        assert!(TwoLinkArm::new(ArmParameters {
            a: f64::NAN,
            ..ArmParameters::paper()
        })
        .is_err());
    }

    #[test]
    fn min_eigenvalue_bounds_every_configuration() {
        let arm = TwoLinkArm::paper();
        let lam = arm.min_inertia_eigenvalue();
        let mut seen = f64::INFINITY;
        for k in 0..720 {
            let q = Vector2::new(0.0, k as f64 * std::f64::consts::PI / 360.0);
            let m = arm.mass_matrix(&q);
            seen = seen.min(m.symmetric_eigenvalues().min());
        }
        assert!(lam > 0.0 && (seen - lam).abs() < 1e-9, "{lam} vs {seen}");
    }

    #[test]
    fn rotation_by_zero_is_the_identity_and_far_moves_are_computed_afresh() {
        let arm = TwoLinkArm::new(ArmParameters {
            d: 0.5,
            ..ArmParameters::paper()
        })
        .unwrap();
        let q = Vector2::new(0.3, -1.2);
        let base = arm.configuration(&q);
        let same = arm.configuration_near(&base, &q);
        assert_eq!(format!("{same:?}"), format!("{base:?}"));
        for step in [NEAR_ANGLE * 1.01, 0.5, f64::NAN] {
            let far = q + Vector2::new(0.0, step);
            assert_eq!(
                format!("{:?}", arm.configuration_near(&base, &far)),
                format!("{:?}", arm.configuration(&far))
            );
        }
    }

    proptest! {
        #[test]
        fn a_carried_configuration_agrees_with_a_fresh_one_within_an_ulp(
            q1 in -10.0f64..10.0, q2 in -10.0f64..10.0,
            d1 in -NEAR_ANGLE..NEAR_ANGLE, d2 in -NEAR_ANGLE..NEAR_ANGLE,
        ) {
            let arm = TwoLinkArm::new(ArmParameters { d: 0.5, ..ArmParameters::paper() }).unwrap();
            let base = arm.configuration(&Vector2::new(q1, q2));
            let q = Vector2::new(q1 + d1, q2 + d2);
            let (near, fresh) = (arm.configuration_near(&base, &q), arm.configuration(&q));
            let (a, b) = (near.angles, fresh.angles);
            // Absolute error, as the terms use them: about an ulp of 1 for
            // the joints, two for q1 + q2 (formed from them the same way).
            for (x, y, tol) in [(a.s1, b.s1, 2.3e-16), (a.c1, b.c1, 2.3e-16), (a.s2, b.s2, 2.3e-16),
                                (a.c2, b.c2, 2.3e-16), (a.s12, b.s12, 4.5e-16), (a.c12, b.c12, 4.5e-16)] {
                prop_assert!((x - y).abs() <= tol, "{} vs {}: {:e}", x, y, (x - y).abs());
            }
            let v = Vector2::new(0.7, -0.4);
            let tau = Vector2::new(20.0, -5.0);
            let (fa, fb) = (arm.forward_dynamics_at(&near, &v, &tau), arm.forward_dynamics(&q, &v, &tau));
            prop_assert!((fa - fb).norm() <= 1e-13 * (1.0 + fb.norm()));
        }

        #[test]
        fn mass_matrix_is_symmetric_positive_definite(q1 in -10.0f64..10.0, q2 in -10.0f64..10.0) {
            let arm = TwoLinkArm::paper();
            let m = arm.mass_matrix(&Vector2::new(q1, q2));
            prop_assert_eq!(m[(0, 1)], m[(1, 0)]);
            prop_assert!(m[(0, 0)] > 0.0);
            prop_assert!(m.determinant() > 0.0);
        }

        #[test]
        fn paper_coriolis_gives_the_christoffel_product(q1 in -4.0f64..4.0, q2 in -4.0f64..4.0,
                                                        v1 in -5.0f64..5.0, v2 in -5.0f64..5.0) {
            let arm = TwoLinkArm::paper();
            let (q, v) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
            let a = arm.coriolis(&q, &v) * v;
            let b = arm.coriolis_christoffel(&q, &v) * v;
            prop_assert!((a - b).norm() < 1e-12 * (1.0 + a.norm()));
            // And it equals the Christoffel product computed from dM/dq directly:
            // c_k = sum_ij (dM_kj/dq_i - 0.5 dM_ij/dq_k) v_i v_j.
            let h = 1e-6;
            let dm = |i: usize| {
                let mut e = Vector2::zeros();
                e[i] = h;
                (arm.mass_matrix(&(q + e)) - arm.mass_matrix(&(q - e))) / (2.0 * h)
            };
            let d = [dm(0), dm(1)];
            for k in 0..2 {
                let mut ck = 0.0;
                for i in 0..2 {
                    for j in 0..2 {
                        ck += (d[i][(k, j)] - 0.5 * d[k][(i, j)]) * v[i] * v[j];
                    }
                }
                prop_assert!((ck - a[k]).abs() < 1e-6, "k={} {} vs {}", k, ck, a[k]);
            }
        }

        #[test]
        fn christoffel_form_makes_mdot_minus_2c_skew(q1 in -4.0f64..4.0, q2 in -4.0f64..4.0,
                                                     v1 in -5.0f64..5.0, v2 in -5.0f64..5.0) {
            let arm = TwoLinkArm::paper();
            let (q, v) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
            let n = dmdt(&arm, &q, &v) - 2.0 * arm.coriolis_christoffel(&q, &v);
            prop_assert!((n + n.transpose()).norm() < 1e-6);
        }

        #[test]
        fn gravity_is_the_gradient_of_potential_energy(q1 in -4.0f64..4.0, q2 in -4.0f64..4.0) {
            let arm = TwoLinkArm::new(ArmParameters { d: 0.7, ..ArmParameters::paper() }).unwrap();
            let q = Vector2::new(q1, q2);
            let h = 1e-6;
            for i in 0..2 {
                let mut e = Vector2::zeros();
                e[i] = h;
                let num = (arm.potential_energy(&(q + e)) - arm.potential_energy(&(q - e))) / (2.0 * h);
                prop_assert!((num - arm.gravity(&q)[i]).abs() < 1e-6);
            }
        }

        #[test]
        fn fused_terms_equal_the_separate_ones(q1 in -4.0f64..4.0, q2 in -4.0f64..4.0, v1 in -5.0f64..5.0, v2 in -5.0f64..5.0) {
            let arm = TwoLinkArm::new(ArmParameters { d: 0.5, ..ArmParameters::paper() }).unwrap();
            let (q, v) = (Vector2::new(q1, q2), Vector2::new(v1, v2));
            let (m, c, g) = arm.terms(&q, &v);
            prop_assert!((m - arm.mass_matrix(&q)).norm() < 1e-14);
            prop_assert!((c - arm.coriolis(&q, &v)).norm() < 1e-14);
            prop_assert!((g - arm.gravity(&q)).norm() < 1e-13);
        }

        #[test]
        fn fused_forward_dynamics_equals_the_generic_one(q1 in -4.0f64..4.0, q2 in -4.0f64..4.0,
                v1 in -5.0f64..5.0, v2 in -5.0f64..5.0, t1 in -50.0f64..50.0, t2 in -50.0f64..50.0) {
            let arm = TwoLinkArm::new(ArmParameters { d: 0.5, ..ArmParameters::paper() }).unwrap();
            let (q, v, tau) = (Vector2::new(q1, q2), Vector2::new(v1, v2), Vector2::new(t1, t2));
            let fused = arm.forward_dynamics(&q, &v, &tau);
            let rhs = tau - arm.coriolis(&q, &v) * v - arm.gravity(&q);
            let generic = arm.mass_matrix(&q).lu().solve(&rhs).unwrap();
            prop_assert!((fused - generic).norm() < 1e-9 * (1.0 + generic.norm()));
            // M a + C v + G = tau.
            let back = arm.mass_matrix(&q) * fused + arm.coriolis(&q, &v) * v + arm.gravity(&q);
            prop_assert!((back - tau).norm() < 1e-9 * (1.0 + tau.norm()));
        }
    }
}
