//! The sampled-data loop: a continuous-time plant, a discrete controller
//! with zero-order hold, a sensor and an actuator, joined only here.
//!
//! A run is a [`Simulation`]: built from its parts (or by
//! [`crate::scenario::Scenario::assemble`]), then [`Simulation::run`].

pub mod reference;
pub mod sensor;
pub(crate) mod trace;

pub use reference::QuinticMove;
pub use reference::{Reference, SampledReference, SineSum, SineTerm};
pub use sensor::Actuator;
pub use sensor::{ActuatorConfig, Sensor, SensorConfig};
pub use trace::{append_csv_rows, column_names, csv_header, Trace, TraceRow};

use crate::control::{ControlOutput, Controller, Measurement, ReferenceSample};
use crate::error::{Error, Result};
use crate::friction::{Friction, FrictionDerivatives, FrictionModel};
use crate::integrate::{
    lu_in_place, lu_solve_slice, DormandPrince, HeldInputHooks, HeldInputSystem, IntegrationMethod,
    Integrator, JacobianHooks, OdeSystem, Rosenbrock, SolverStats, StepHooks,
};
use crate::plant::{Plant, SerialChain, TwoLinkArm, STACK_JOINTS};
use crate::{joint_zeros, JointDim, JointMatrix, JointStorage, JointVector, U2};
use nalgebra::{DefaultAllocator, Dim, OVector, VectorView, U1};

/// A joint vector's view on a slice.
type JointView<'a, D> = VectorView<'a, f64, D>;
use trace::Layout;

/// Plant state of an arm of n joints: `[q1..qn, v1..vn, z1..zn,
/// friction_work, input_work]`: positions (rad), velocities (rad/s),
/// bristle deflections (rad), and the work done by friction and by the
/// actuator since t = 0 (J), integrated alongside so that the energy
/// balance can be checked. For the two-link arm, 8 values on the stack.
pub type PlantState<D = U2> = OVector<f64, <D as JointDim>::State>;

/// The arm with joint friction under a held torque: the ODE the integrator
/// sees between two control samples.
#[derive(Debug, Clone)]
pub struct ArmWithFriction<P: Plant = TwoLinkArm>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// Rigid-body dynamics.
    pub arm: P,
    /// Friction per joint.
    pub friction: OVector<FrictionModel, P::Dof>,
    /// The held actuator torque (N m).
    pub tau: JointVector<P::Dof>,
}

impl<P: Plant> ArmWithFriction<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// Unforced arm with one friction model per joint (`friction` must have
    /// one entry per joint).
    pub fn new(arm: P, friction: &[FrictionModel]) -> Result<Self> {
        let n = arm.dof();
        if friction.len() != n.value() {
            return Err(Error::invalid(
                "friction",
                format!("{} models", friction.len()),
                format!("must have one per joint: {}", n.value()),
            ));
        }
        Ok(Self {
            friction: OVector::from_iterator_generic(n, U1, friction.iter().copied()),
            tau: joint_zeros(n),
            arm,
        })
    }

    /// Number of joints.
    #[inline]
    pub fn joints(&self) -> usize {
        self.arm.dof().value()
    }

    /// Positions of a state (rad).
    #[inline]
    pub fn positions(&self, y: &PlantState<P::Dof>) -> JointVector<P::Dof> {
        y.generic_view((0, 0), (self.arm.dof(), U1)).into_owned()
    }

    /// Velocities of a state (rad/s).
    #[inline]
    pub fn velocities(&self, y: &PlantState<P::Dof>) -> JointVector<P::Dof> {
        y.generic_view((self.joints(), 0), (self.arm.dof(), U1))
            .into_owned()
    }

    /// Friction torque per joint at a state (N m).
    #[inline]
    pub fn friction_torque(&self, y: &PlantState<P::Dof>) -> JointVector<P::Dof> {
        let n = self.joints();
        let mut f = joint_zeros(self.arm.dof());
        for i in 0..n {
            f[i] = self.friction[i].torque(y[n + i], y[2 * n + i]);
        }
        f
    }

    /// Mechanical energy (kinetic + potential) at a state (J).
    pub fn mechanical_energy(&self, y: &PlantState<P::Dof>) -> f64 {
        self.arm
            .mechanical_energy(&self.positions(y), &self.velocities(y))
    }

    /// The initial state: positions `q0` (rad) and velocities `v0` (rad/s),
    /// one per joint, bristles undeflected, no work done.
    pub fn initial_state(&self, q0: &[f64], v0: &[f64]) -> Result<PlantState<P::Dof>> {
        let n = self.joints();
        for (key, values) in [("q0", q0), ("v0", v0)] {
            if values.len() != n {
                return Err(Error::invalid(
                    key,
                    format!("{values:?}"),
                    format!("must have one value per joint: {n}"),
                ));
            }
        }
        let mut y = PlantState::<P::Dof>::zeros_generic(self.arm.dof().state(), U1);
        for i in 0..n {
            y[i] = q0[i];
            y[n + i] = v0[i];
        }
        Ok(y)
    }

    /// An estimate of how stiff the arm is at state `y` (1/s): the largest
    /// over joints of (M(q)^-1)_ii dF_i/dv and sqrt((M(q)^-1)_ii dF_i/dz),
    /// the friction's derivatives taken at rest (v = 0, z = 0), where its
    /// damping is largest (LuGre: kappa (mu1 + mu2) and kappa mu0). The
    /// first is the decay rate of a joint whose bristles damp it, the
    /// second the frequency of its bristle spring. `[sim] method = "auto"`
    /// compares it, times the control period, with
    /// [`crate::integrate::AUTO_STIFFNESS_THRESHOLD`].
    pub fn stiffness(&self, y: &PlantState<P::Dof>) -> f64 {
        let n = self.joints();
        let config = self.arm.configuration(&self.positions(y));
        let mut worst = 0.0f64;
        for i in 0..n {
            let mut e = joint_zeros(self.arm.dof());
            e[i] = 1.0;
            let compliance = self.arm.mass_solve_at(&config, &e)[i];
            let d = self.friction[i].derivatives(0.0, 0.0);
            worst = worst
                .max(compliance * d.torque_v)
                .max((compliance * d.torque_z).max(0.0).sqrt());
        }
        worst
    }

    /// f(y) with the arm's configuration at q given. The friction torques
    /// and the net torque are kept on the stack (up to
    /// [`crate::plant::STACK_JOINTS`] joints) and the velocities read in y,
    /// so the new state vector is the one allocation; the sums are those
    /// of nalgebra's vectors (its dot products, on views).
    #[inline]
    fn rhs_at(&self, config: &P::Configuration, y: &PlantState<P::Dof>) -> PlantState<P::Dof> {
        let mut dy = PlantState::<P::Dof>::zeros_generic(self.arm.dof().state(), U1);
        self.rhs_at_into(config, y, &mut dy);
        dy
    }

    /// [`Self::rhs_at`] into `dy` (every entry written).
    #[inline]
    fn rhs_at_into(
        &self,
        config: &P::Configuration,
        y: &PlantState<P::Dof>,
        dy: &mut PlantState<P::Dof>,
    ) {
        let n = self.joints();
        let dof = self.arm.dof();
        let mut on_stack = [0.0; STACK_JOINTS];
        let mut on_heap = Vec::new();
        let f: &mut [f64] = if n <= STACK_JOINTS {
            &mut on_stack[..n]
        } else {
            on_heap.resize(n, 0.0);
            &mut on_heap
        };
        let ys = y.as_slice();
        let v = &ys[n..2 * n];
        for i in 0..n {
            let (fi, dz) = self.friction[i].torque_and_rate(v[i], ys[2 * n + i]);
            f[i] = fi;
            dy[2 * n + i] = dz;
        }
        let v_view = y.generic_view((n, 0), (dof, U1));
        dy[3 * n] = JointView::<P::Dof>::from_slice_generic(f, dof, U1).dot(&v_view);
        dy[3 * n + 1] = self.tau.dot(&v_view);
        // The net torque tau - f, in f's place.
        for (fi, ti) in f.iter_mut().zip(self.tau.iter()) {
            *fi = ti - *fi;
        }
        let dys = dy.as_mut_slice();
        self.arm
            .forward_dynamics_into(config, v, f, &mut dys[n..2 * n]);
        dys[..n].copy_from_slice(v);
    }
}

impl<P: Plant> OdeSystem<<P::Dof as JointDim>::State> for ArmWithFriction<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    #[inline]
    fn rhs(&self, _t: f64, y: &PlantState<P::Dof>) -> PlantState<P::Dof> {
        self.rhs_at(&self.arm.configuration(&self.positions(y)), y)
    }
}

impl<P: Plant> StepHooks<<P::Dof as JointDim>::State> for ArmWithFriction<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// The configuration (trigonometry) at the step's start: the stages
    /// carry it to their own q by rotation (`Configured::configuration_near`).
    type StepCache = P::Configuration;

    #[inline]
    fn step_cache(&self, _t: f64, y: &PlantState<P::Dof>) -> P::Configuration {
        self.arm.configuration(&self.positions(y))
    }

    #[inline]
    fn rhs_in_step(
        &self,
        cache: &P::Configuration,
        _t: f64,
        y: &PlantState<P::Dof>,
    ) -> PlantState<P::Dof> {
        let mut dy = PlantState::<P::Dof>::zeros_generic(self.arm.dof().state(), U1);
        self.rhs_in_step_into(cache, _t, y, &mut dy);
        dy
    }

    // Out of line, as it was before session 9's smaller solve changed the
    // inlining: inlined into Dormand-Prince's stages it cost the two-link
    // runs 1.6 % more instructions (docs/PERFORMANCE.md, session 9).
    #[inline(never)]
    fn rhs_in_step_into(
        &self,
        cache: &P::Configuration,
        _t: f64,
        y: &PlantState<P::Dof>,
        out: &mut PlantState<P::Dof>,
    ) {
        let q = &y.as_slice()[..self.joints()];
        if self.arm.is_configuration_at_slice(cache, q) {
            return self.rhs_at_into(cache, y, out);
        }
        let config = self.arm.configuration_near_slice(cache, q);
        self.rhs_at_into(&config, y, out)
    }
}

/// The arm's structured Jacobian at a point (see the [`JacobianHooks`]
/// implementation): M(q) and each joint's friction derivatives.
#[derive(Debug, Clone)]
pub(crate) struct ArmJacobian<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    mass: JointMatrix<D>,
    friction: OVector<FrictionDerivatives, D>,
}

/// s I - J of the arm, reduced to joint space and factored.
#[derive(Debug, Clone)]
pub(crate) struct ArmFactor<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    /// 1 / s.
    inv_shift: f64,
    /// LU of A = s M + diag(d), d = dF/dv + dF/dz dg/dv / (s - dg/dz).
    lu: JointMatrix<D>,
    perm: OVector<usize, D>,
    /// Per joint, what the solve multiplies by.
    weights: OVector<JointWeights, D>,
}

/// One joint's factors in the arm's solve ([`ArmFactor`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct JointWeights {
    /// d / s.
    v: f64,
    /// dF/dz / (s - dg/dz).
    z: f64,
    /// 1 / (s - dg/dz).
    z_scale: f64,
    /// dg/dv.
    rate_v: f64,
}

/// J = df/dy without the derivatives of gravity and of the Coriolis and
/// centripetal terms (slow next to the friction's): with F(v, z) and
/// g(v, z) = dz/dt per joint, dq'/dv = I, dv'/dv = -M^-1 diag(dF/dv),
/// dv'/dz = -M^-1 diag(dF/dz), dz'/dv = diag(dg/dv), dz'/dz = diag(dg/dz),
/// and zero rows for the two work integrals (nothing depends on them).
/// (s I - J) x = b then reduces to one n x n system for the velocities,
/// A x_v = M b_v - diag(dF/dz / (s - dg/dz)) b_z with
/// A = s M + diag(d), d = dF/dv + dF/dz dg/dv / (s - dg/dz), solved as
/// x_v = b_v / s - A^-1 (diag(d / s) b_v + diag(dF/dz / (s - dg/dz)) b_z)
/// (A b_v / s = M b_v + diag(d / s) b_v: no product with M), and
/// x_z = (b_z + dg/dv x_v) / (s - dg/dz), x_q = (b_q + x_v) / s,
/// x_w = b_w / s. A is not always positive definite (the Stribeck
/// curve's negative slope makes dF/dv < 0), so it is solved by LU.
impl<P: Plant> JacobianHooks<<P::Dof as JointDim>::State> for ArmWithFriction<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    type Jacobian = ArmJacobian<P::Dof>;
    type Factor = ArmFactor<P::Dof>;

    fn jacobian(
        &self,
        cache: &P::Configuration,
        _t: f64,
        y: &PlantState<P::Dof>,
        _slope: &PlantState<P::Dof>,
    ) -> ArmJacobian<P::Dof> {
        let n = self.joints();
        ArmJacobian {
            // The step's cache is the configuration at y: a chain's holds M.
            mass: self.arm.mass_matrix_at(cache, &self.positions(y)),
            friction: OVector::from_fn_generic(self.arm.dof(), U1, |i, _| {
                self.friction[i].derivatives(y[n + i], y[2 * n + i])
            }),
        }
    }

    fn factor(&self, jac: &ArmJacobian<P::Dof>, shift: f64) -> Option<ArmFactor<P::Dof>> {
        let n = self.joints();
        let inv_shift = 1.0 / shift;
        let mut lu = &jac.mass * shift;
        let mut weights = OVector::<JointWeights, P::Dof>::from_element_generic(
            self.arm.dof(),
            U1,
            JointWeights::default(),
        );
        for i in 0..n {
            let d = jac.friction[i];
            let z_scale = 1.0 / (shift - d.rate_z);
            let damping = d.torque_v + d.torque_z * d.rate_v * z_scale;
            lu[(i, i)] += damping;
            weights[i] = JointWeights {
                v: damping * inv_shift,
                z: d.torque_z * z_scale,
                z_scale,
                rate_v: d.rate_v,
            };
        }
        let mut perm = OVector::<usize, P::Dof>::from_element_generic(self.arm.dof(), U1, 0);
        lu_in_place(&mut lu, &mut perm).then_some(ArmFactor {
            inv_shift,
            lu,
            perm,
            weights,
        })
    }

    fn solve(
        &self,
        jac: &ArmJacobian<P::Dof>,
        f: &ArmFactor<P::Dof>,
        b: &PlantState<P::Dof>,
    ) -> PlantState<P::Dof> {
        let mut x = b.clone();
        self.solve_into(jac, f, b, &mut x);
        x
    }

    fn solve_into(
        &self,
        _jac: &ArmJacobian<P::Dof>,
        f: &ArmFactor<P::Dof>,
        b: &PlantState<P::Dof>,
        x: &mut PlantState<P::Dof>,
    ) {
        let n = self.joints();
        let (bs, xs) = (b.as_slice(), x.as_mut_slice());
        assert!(
            bs.len() == 3 * n + 2 && xs.len() == 3 * n + 2,
            "a state of {n} joints"
        );
        let w = f.weights.as_slice();
        let (b_q, b_rest) = bs.split_at(n);
        let (b_v, b_rest) = b_rest.split_at(n);
        let (b_z, b_w) = b_rest.split_at(n);
        let (x_q, x_rest) = xs.split_at_mut(n);
        let (x_v, x_rest) = x_rest.split_at_mut(n);
        let (x_z, x_w) = x_rest.split_at_mut(n);
        // A^-1 (diag(d / s) b_v + diag(dF/dz / (s - dg/dz)) b_z), in x_v.
        for (((xi, bv), bz), wi) in x_v.iter_mut().zip(b_v).zip(b_z).zip(w) {
            *xi = wi.v * bv + wi.z * bz;
        }
        lu_solve_slice(f.lu.as_slice(), f.perm.as_slice(), x_v);
        for i in 0..n {
            let xv = b_v[i] * f.inv_shift - x_v[i];
            x_v[i] = xv;
            x_q[i] = (b_q[i] + xv) * f.inv_shift;
            x_z[i] = (b_z[i] + w[i].rate_v * xv) * w[i].z_scale;
        }
        for (xi, bi) in x_w.iter_mut().zip(b_w) {
            *xi = bi * f.inv_shift;
        }
    }
}

impl<P: Plant> HeldInputHooks<<P::Dof as JointDim>::State> for ArmWithFriction<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    type Input = JointVector<P::Dof>;

    #[inline]
    fn input(&self) -> JointVector<P::Dof> {
        self.tau.clone()
    }

    /// The right-hand side is affine in the torque, so only the
    /// accelerations, by M(q)^-1 (tau - previous), and the input power
    /// tau . v change: a fifth of the cost of [`OdeSystem::rhs`] on the
    /// two-link arm.
    #[inline]
    fn slope_after_input_change(
        &self,
        config: &P::Configuration,
        y: &PlantState<P::Dof>,
        slope: &PlantState<P::Dof>,
        previous: &JointVector<P::Dof>,
    ) -> PlantState<P::Dof> {
        let n = self.joints();
        let da = self.arm.mass_solve_at(config, &(&self.tau - previous));
        let mut dy = slope.clone();
        for i in 0..n {
            dy[n + i] += da[i];
        }
        dy[3 * n + 1] = self.tau.dot(&self.velocities(y));
        dy
    }
}

impl<P: Plant> HeldInputSystem<<P::Dof as JointDim>::State> for ArmWithFriction<P> where
    DefaultAllocator: JointStorage<P::Dof>
{
}

/// Settings of the loop itself.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimSettings {
    /// Simulated time (s).
    pub duration: f64,
    /// Control period (s).
    pub control_period: f64,
    /// Integrator relative tolerance.
    pub rtol: f64,
    /// Integrator absolute tolerance.
    pub atol: f64,
    /// A joint speed above this (rad/s) counts as divergence.
    pub max_speed: f64,
    /// Log one row every this many control periods (the last sample is
    /// always logged); 1 logs every sample.
    pub log_every: usize,
    /// Whether logged rows carry the mechanical energy (a second evaluation
    /// of the arm's trigonometry per row). A sweep, which keeps only
    /// metrics and none of them uses it, turns it off: the rows carry NaN.
    pub mechanical_energy: bool,
    /// The integration method (`Auto`: see [`IntegrationMethod::resolve`]).
    pub method: IntegrationMethod,
}

impl Default for SimSettings {
    /// 20 s, 1 ms, rtol = 1e-6, atol = 1e-8, divergence above 1e3 rad/s,
    /// the method chosen automatically.
    fn default() -> Self {
        Self {
            duration: 20.0,
            control_period: 1e-3,
            rtol: 1e-6,
            atol: 1e-8,
            max_speed: 1e3,
            log_every: 1,
            mechanical_energy: true,
            method: IntegrationMethod::Auto,
        }
    }
}

impl SimSettings {
    /// Number of control periods in the run.
    pub fn samples(&self) -> usize {
        (self.duration / self.control_period).round() as usize
    }

    /// The control instants of the run.
    pub fn clock(&self) -> SampleClock {
        let rate = 1.0 / self.control_period;
        SampleClock {
            period: self.control_period,
            rate: rate.round(),
            exact_rate: (rate - rate.round()).abs() < 1e-9 * rate,
        }
    }
}

/// The control instants t_k of a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SampleClock {
    period: f64,
    rate: f64,
    exact_rate: bool,
}

impl SampleClock {
    /// t_k (s): k Ts, or k / f_s when 1/Ts is a whole number of hertz, since
    /// k / f_s is exact where k * Ts picks up rounding (3.0000000000000004).
    #[inline]
    pub fn time(&self, k: usize) -> f64 {
        if self.exact_rate {
            k as f64 / self.rate
        } else {
            k as f64 * self.period
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub enum RunStatus {
    /// The full duration was simulated.
    Completed,
    /// The run stopped early; the trace holds the data up to `t`.
    Diverged {
        /// Time of the last good sample (s).
        t: f64,
        /// What happened.
        reason: String,
    },
}

/// The result of a simulation: the trace and how it ended.
#[derive(Debug, Clone)]
pub struct SimResult {
    /// One row per control sample.
    pub trace: Trace,
    /// Completed or diverged.
    pub status: RunStatus,
    /// Integrator work.
    pub solver: SolverStats,
}

impl SimResult {
    /// Whether the whole duration was simulated.
    pub fn completed(&self) -> bool {
        self.status == RunStatus::Completed
    }
}

/// A sampled-data run: the plant and its initial state, the controller
/// (run every control period, its torque held in between), the sensor, the
/// actuator, the reference and the loop's settings. Build one with
/// [`Self::new`] and the `with_*` methods, or from a scenario file with
/// [`crate::scenario::Scenario::assemble`]; then [`Self::run`]. Generic
/// over the arm: the two-link arm in closed form (the default) or a
/// [`crate::plant::SerialChain`] read from URDF.
///
/// ```
/// use armctl::control::ZeroTorque;
/// use armctl::friction::FrictionModel;
/// use armctl::plant::TwoLinkArm;
/// use armctl::sim::{ArmWithFriction, SimSettings, Simulation};
///
/// let plant = ArmWithFriction::new(TwoLinkArm::paper(), &[FrictionModel::None; 2]).unwrap();
/// let x0 = plant.initial_state(&[0.5, 0.5], &[0.0, 0.0]).unwrap();
/// let mut sim = Simulation::new(plant, x0, Box::new(ZeroTorque::new(1e-3).unwrap()))
///     .with_settings(SimSettings { duration: 0.1, ..SimSettings::default() });
/// let run = sim.run().unwrap();
/// assert!(run.completed());
/// assert_eq!(run.trace.len(), 101); // one row per 1 ms sample, t = 0 included
/// ```
pub struct Simulation<P: Plant = TwoLinkArm>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    plant: ArmWithFriction<P>,
    initial_state: PlantState<P::Dof>,
    controller: Box<dyn Controller<P::Dof>>,
    sensor: Sensor<P::Dof>,
    actuator: ActuatorConfig,
    reference: Reference,
    settings: SimSettings,
    sampled_reference: Option<SampledReference>,
}

impl<P: Plant> std::fmt::Debug for Simulation<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Simulation")
            .field("plant", &self.plant)
            .field("initial_state", &self.initial_state)
            .field("controller", &self.controller.name())
            .field("sensor", &self.sensor)
            .field("actuator", &self.actuator)
            .field("reference", &self.reference)
            .field("settings", &self.settings)
            .finish_non_exhaustive()
    }
}

impl<P: Plant> Simulation<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// The plant from `initial_state` under `controller`, with an exact
    /// position sensor, no torque limit, the default settings (20 s at 1 ms;
    /// the controller's period must be the settings' control period) and
    /// the paper's reference (Eq. 43) on two joints, else holding the
    /// initial positions.
    pub fn new(
        plant: ArmWithFriction<P>,
        initial_state: PlantState<P::Dof>,
        controller: Box<dyn Controller<P::Dof>>,
    ) -> Self {
        let reference = if plant.joints() == 2 {
            Reference::Paper
        } else {
            Reference::Hold(plant.positions(&initial_state).as_slice().to_vec())
        };
        Self {
            plant,
            initial_state,
            controller,
            sensor: Sensor::new(SensorConfig::default(), 0).expect("the default sensor is valid"),
            actuator: ActuatorConfig::default(),
            reference,
            settings: SimSettings::default(),
            sampled_reference: None,
        }
    }

    /// With this sensor.
    pub fn with_sensor(mut self, sensor: Sensor<P::Dof>) -> Self {
        self.sensor = sensor;
        self
    }

    /// With this actuator.
    pub fn with_actuator(mut self, actuator: ActuatorConfig) -> Self {
        self.actuator = actuator;
        self
    }

    /// With this reference.
    pub fn with_reference(mut self, reference: Reference) -> Self {
        self.reference = reference;
        self
    }

    /// With these loop settings.
    pub fn with_settings(mut self, settings: SimSettings) -> Self {
        self.settings = settings;
        self
    }

    /// Looking the reference up in `sampled` (made by
    /// [`Self::sampled_reference`] of a run with the same arm, reference,
    /// duration and control period, such as a sweep's base run) instead of
    /// evaluating it at every sample: the same values bit for bit. Ignored
    /// when this run's reference, duration or control period differ.
    pub fn with_sampled_reference(mut self, sampled: &SampledReference) -> Self {
        self.sampled_reference = Some(sampled.clone());
        self
    }

    /// This run's reference sampled at its control instants, to share with
    /// other runs through [`Self::with_sampled_reference`].
    pub fn sampled_reference(&self) -> SampledReference {
        SampledReference::new(&self.reference, &self.settings, self.plant.arm.dof())
    }

    /// The plant.
    pub fn plant(&self) -> &ArmWithFriction<P> {
        &self.plant
    }

    /// The initial state.
    pub fn initial_state(&self) -> &PlantState<P::Dof> {
        &self.initial_state
    }

    /// The controller (in the state it is in: after a run, where the run
    /// left it).
    pub fn controller(&self) -> &dyn Controller<P::Dof> {
        self.controller.as_ref()
    }

    /// The reference.
    pub fn reference(&self) -> &Reference {
        &self.reference
    }

    /// The loop settings.
    pub fn settings(&self) -> &SimSettings {
        &self.settings
    }

    /// Runs the loop from the initial state, keeping every logged row. The
    /// controller and the sensor go on from the state they are in (a fresh
    /// simulation's: as constructed).
    pub fn run(&mut self) -> Result<SimResult> {
        self.run_with_progress(&mut |_| {})
    }

    /// [`Self::run`], calling `progress` with the simulated time now and
    /// then (for a progress bar).
    pub fn run_with_progress(&mut self, progress: &mut dyn FnMut(f64)) -> Result<SimResult> {
        let every = self.settings.log_every.max(1);
        let mut trace =
            Trace::with_capacity(self.plant.joints(), self.settings.samples() / every + 2);
        let (status, solver) = self.run_loop(progress, &mut |row| trace.push(row))?;
        Ok(SimResult {
            trace,
            status,
            solver,
        })
    }

    /// [`Self::run`] handing each logged row to `sink` instead of keeping a
    /// trace (a sweep needs only the metrics of a run, which
    /// [`crate::metrics::MetricsAccumulator`] computes from the rows as they
    /// come). Returns how the run ended and the integrator's work.
    pub fn run_into(
        &mut self,
        sink: &mut dyn FnMut(&TraceRow),
    ) -> Result<(RunStatus, SolverStats)> {
        self.run_loop(&mut |_| {}, sink)
    }

    /// The method the run uses: the settings' one, `Auto` resolved from
    /// the plant's stiffness at the initial state
    /// ([`ArmWithFriction::stiffness`]) and the control period.
    pub fn integration_method(&self) -> IntegrationMethod {
        let s = &self.settings;
        s.method
            .resolve(self.plant.stiffness(&self.initial_state), s.control_period)
    }

    /// The loop with the settings' integrator ([`Self::integration_method`])
    /// at the settings' tolerances, its step capped at the control period.
    fn run_loop(
        &mut self,
        progress: &mut dyn FnMut(f64),
        sink: &mut dyn FnMut(&TraceRow),
    ) -> Result<(RunStatus, SolverStats)> {
        self.check_period()?;
        let s = &self.settings;
        match self.integration_method() {
            IntegrationMethod::Rosenbrock => {
                let mut solver = Rosenbrock::new(s.rtol, s.atol)?.with_max_step(s.control_period);
                self.run_with_integrator(&mut solver, progress, sink)
            }
            _ => {
                let mut solver =
                    DormandPrince::new(s.rtol, s.atol)?.with_max_step(s.control_period);
                self.run_with_integrator(&mut solver, progress, sink)
            }
        }
    }

    fn check_period(&self) -> Result<()> {
        let ts = self.settings.control_period;
        let period = self.controller.period();
        if (period - ts).abs() > 1e-12 * ts {
            return Err(Error::invalid(
                "sim.control_period",
                ts,
                format!(
                    "must equal the controller's period {}",
                    crate::input::number(period)
                ),
            ));
        }
        Ok(())
    }

    /// The sampled-data loop, written against [`Integrator`]: at each
    /// control instant t_k, measure, update the controller, hold its
    /// (saturated) torque and integrate to t_{k+1} with
    /// [`Integrator::integrate_interval`].
    fn run_with_integrator<I: Integrator<<P::Dof as JointDim>::State>>(
        &mut self,
        solver: &mut I,
        progress: &mut dyn FnMut(f64),
        sink: &mut dyn FnMut(&TraceRow),
    ) -> Result<(RunStatus, SolverStats)> {
        let joints = self.plant.joints();
        self.reference
            .validate(joints)
            .map_err(|e| e.within("reference"))?;
        let actuator = self
            .actuator
            .actuator(self.plant.arm.dof())
            .map_err(|e| e.within("actuator"))?;
        let Self {
            plant,
            initial_state,
            controller,
            sensor,
            reference,
            settings,
            sampled_reference,
            ..
        } = self;
        let dof = plant.arm.dof();
        let table = sampled_reference
            .as_ref()
            .and_then(|s| s.table_for(reference, settings, joints));
        let n = settings.samples();
        let mut system = plant.clone();
        let mut y = initial_state.clone();
        let every = settings.log_every.max(1);
        let mut status = RunStatus::Completed;
        let mut last_logged = 0.0;
        // Where the last interval ended (its slope under the torque then
        // held), from which the next interval's first slope follows.
        let mut last = None;
        let clock = settings.clock();
        let sample_time = |k: usize| clock.time(k);
        let layout = Layout::new(joints);
        let mut row = vec![0.0; layout.width()];
        // The controller's output, kept across samples so that its update
        // allocates nothing.
        let mut out = ControlOutput::zeros(dof);
        // The row of one sample, its signals given (the rest is the
        // controller's and the plant's state after that sample's update).
        macro_rules! log_row {
            ($t:expr, $y:expr, $r:expr, $m:expr) => {{
                let energy = if settings.mechanical_energy {
                    system.mechanical_energy($y)
                } else {
                    f64::NAN
                };
                let sigma = controller.performance_bound().unwrap_or(f64::NAN);
                fill_row(
                    &mut row,
                    layout,
                    RowSignals {
                        t: $t,
                        y: $y.as_slice(),
                        reference: $r,
                        measurement: $m,
                        output: &out,
                        tau: &system.tau,
                        friction: &system.friction_torque($y),
                        sigma,
                        energy,
                    },
                );
                sink(&TraceRow::from_values(joints, &row));
                last_logged = $t;
            }};
        }
        // The last sample, if `log_every` left it out: its time, reference,
        // measurement and state, so that a run stopped before the next
        // logged sample still ends its data with its last finite sample
        // ("the last sample always", docs/SCENARIOS.md).
        let mut unlogged = None;
        let mut y_unlogged = y.clone();
        for k in 0..=n {
            let t = sample_time(k);
            if let Some(reason) = divergence(y.as_slice(), joints, settings.max_speed) {
                if let Some((t_u, r_u, m_u)) = unlogged.take() {
                    log_row!(t_u, &y_unlogged, &r_u, &m_u);
                }
                status = RunStatus::Diverged { t, reason };
                break;
            }
            let q = system.positions(&y);
            let v = system.velocities(&y);
            let r = match table {
                Some(table) => table.sample_at(k, t, dof),
                None => reference.sample_for(t, dof),
            };
            let m = sensor.measure(&q, &v);
            controller.update_into(t, &m, &r, &mut out);
            // A blown-up controller signal stops the run after this
            // sample's row is logged, so the data show the value that
            // stopped it (its torque is never integrated).
            let blown_up = controller_divergence(&out, settings.max_speed)
                .or_else(|| controller.torque_held().then(held_torque_divergence));
            let tau = actuator.apply(&out.tau);
            system.tau = tau;
            let logged = k % every == 0 || k == n || blown_up.is_some();
            if logged {
                log_row!(t, &y, &r, &m);
            }
            if let Some(reason) = blown_up {
                status = RunStatus::Diverged { t, reason };
                break;
            }
            if k == n {
                break;
            }
            if k % 1000 == 0 {
                progress(t);
            }
            let t_next = sample_time(k + 1);
            if logged {
                unlogged = None;
            } else {
                y_unlogged.clone_from(&y);
                unlogged = Some((t, r, m));
            }
            if let Err(e) = solver.integrate_interval(&system, t, t_next, &mut y, &mut last) {
                if let Some((t_u, r_u, m_u)) = unlogged.take() {
                    log_row!(t_u, &y_unlogged, &r_u, &m_u);
                }
                status = RunStatus::Diverged {
                    t,
                    reason: e.to_string(),
                };
                break;
            }
        }
        progress(last_logged);
        Ok((status, solver.stats()))
    }
}

/// A run on either kind of arm, as a scenario assembles it
/// ([`crate::scenario::Scenario::assemble`]): the two-link arm in closed
/// form or a chain read from URDF. Each variant is a [`Simulation`] with
/// its own static types; this enum only picks one.
#[derive(Debug)]
pub enum ArmSimulation {
    /// The paper's two-link arm.
    TwoLink(Simulation<TwoLinkArm>),
    /// A serial chain (URDF).
    Chain(Simulation<SerialChain>),
}

macro_rules! each_arm {
    ($self:expr, $sim:ident => $body:expr) => {
        match $self {
            ArmSimulation::TwoLink($sim) => $body,
            ArmSimulation::Chain($sim) => $body,
        }
    };
}

/// `each_arm!` for a method that consumes the simulation and returns it
/// changed: the same arm back.
macro_rules! map_arm {
    ($self:expr, $sim:ident => $body:expr) => {
        match $self {
            ArmSimulation::TwoLink($sim) => ArmSimulation::TwoLink($body),
            ArmSimulation::Chain($sim) => ArmSimulation::Chain($body),
        }
    };
}

impl ArmSimulation {
    /// [`Simulation::run`].
    pub fn run(&mut self) -> Result<SimResult> {
        each_arm!(self, s => s.run())
    }

    /// [`Simulation::run_with_progress`].
    pub fn run_with_progress(&mut self, progress: &mut dyn FnMut(f64)) -> Result<SimResult> {
        each_arm!(self, s => s.run_with_progress(progress))
    }

    /// [`Simulation::run_into`].
    pub fn run_into(
        &mut self,
        sink: &mut dyn FnMut(&TraceRow),
    ) -> Result<(RunStatus, SolverStats)> {
        each_arm!(self, s => s.run_into(sink))
    }

    /// [`Simulation::sampled_reference`].
    pub fn sampled_reference(&self) -> SampledReference {
        each_arm!(self, s => s.sampled_reference())
    }

    /// [`Simulation::with_sampled_reference`].
    pub fn with_sampled_reference(self, sampled: &SampledReference) -> Self {
        map_arm!(self, s => s.with_sampled_reference(sampled))
    }

    /// [`Simulation::with_settings`].
    pub fn with_settings(self, settings: SimSettings) -> Self {
        map_arm!(self, s => s.with_settings(settings))
    }

    /// The reference.
    pub fn reference(&self) -> &Reference {
        each_arm!(self, s => s.reference())
    }

    /// The loop settings.
    pub fn settings(&self) -> &SimSettings {
        each_arm!(self, s => s.settings())
    }

    /// The number of joints.
    pub fn joints(&self) -> usize {
        each_arm!(self, s => s.plant().joints())
    }

    /// The controller's name.
    pub fn controller_name(&self) -> &'static str {
        each_arm!(self, s => s.controller().name())
    }

    /// [`Simulation::integration_method`].
    pub fn integration_method(&self) -> IntegrationMethod {
        each_arm!(self, s => s.integration_method())
    }
}

/// What a trace row is made of at one sample.
struct RowSignals<'a, D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    t: f64,
    y: &'a [f64],
    reference: &'a ReferenceSample<D>,
    measurement: &'a Measurement<D>,
    output: &'a ControlOutput<D>,
    tau: &'a JointVector<D>,
    friction: &'a JointVector<D>,
    sigma: f64,
    energy: f64,
}

/// Writes a row's numbers in the trace's column order (see [`Trace`]).
fn fill_row<D: JointDim>(row: &mut [f64], layout: Layout, s: RowSignals<'_, D>)
where
    DefaultAllocator: JointStorage<D>,
{
    use trace::signal;
    let n = s.tau.len();
    // The layout from the joint count of the type (a constant for the
    // two-link arm), so that every offset below is a constant and the row's
    // bounds are checked once, not at each of its 29 numbers.
    debug_assert_eq!(layout, Layout::new(n));
    let layout = Layout::new(n);
    let row = &mut row[..layout.width()];
    let optional = |v: &Option<JointVector<D>>, i: usize| v.as_ref().map_or(f64::NAN, |v| v[i]);
    row[0] = s.t;
    for i in 0..n {
        let at = |k: usize| layout.signal(k) + i;
        row[at(signal::Q)] = s.y[i];
        row[at(signal::V)] = s.y[n + i];
        row[at(signal::QD)] = s.reference.q[i];
        row[at(signal::VD)] = s.reference.v[i];
        row[at(signal::E)] = s.reference.q[i] - s.y[i];
        row[at(signal::Q_MEAS)] = s.measurement.q[i];
        row[at(signal::V_MEAS)] = optional(&s.measurement.v, i);
        row[at(signal::V_EST)] = optional(&s.output.velocity_estimate, i);
        row[at(signal::TAU)] = s.tau[i];
        row[at(signal::FRICTION)] = s.friction[i];
        row[at(signal::FRICTION_EST)] = optional(&s.output.friction_estimate, i);
        row[layout.bristle() + i] = s.y[2 * n + i];
    }
    row[layout.sigma()] = s.sigma;
    row[layout.energy()] = s.energy;
    row[layout.energy() + 1] = s.y[3 * n];
    row[layout.energy() + 2] = s.y[3 * n + 1];
}

/// A torque the controller commands, or a friction torque it estimates,
/// beyond this (N m) counts as divergence: the controller's own signals
/// have blown up even if the plant (behind a torque limit, or not yet)
/// has not. 1e6 N m is far beyond any arm this crate simulates (the
/// two-link arm's largest torque in a run that stays bounded is about
/// 2e4 N m, the printed law at 10 us) and far below what a blown-up
/// estimate reaches (1e20).
pub const MAX_CONTROLLER_TORQUE: f64 = 1e6;

/// Why a run stops when its controller held its last finite torque in
/// place of its law's ([`Controller::torque_held`]): the law broke down,
/// and the held torque is not the controller's.
fn held_torque_divergence() -> String {
    "the controller's law gave a non-finite torque (it held its last finite torque)".into()
}

/// Why the controller's output counts as diverged, if it does: a
/// non-finite value, a velocity estimate faster than `max_speed` (the
/// plant's own bound), or a commanded torque or friction estimate beyond
/// [`MAX_CONTROLLER_TORQUE`].
pub fn controller_divergence<D: JointDim>(out: &ControlOutput<D>, max_speed: f64) -> Option<String>
where
    DefaultAllocator: JointStorage<D>,
{
    // The common case first: every value within its bound (abs(x) <= bound
    // is exactly "neither NaN nor beyond"), checked without a branch per
    // value; only a value out of bounds takes the search for its message.
    let within =
        |v: &JointVector<D>, bound: f64| v.iter().fold(true, |ok, x| ok & (x.abs() <= bound));
    if within(&out.tau, MAX_CONTROLLER_TORQUE)
        && out
            .friction_estimate
            .as_ref()
            .is_none_or(|f| within(f, MAX_CONTROLLER_TORQUE))
        && out
            .velocity_estimate
            .as_ref()
            .is_none_or(|v| within(v, max_speed))
    {
        return None;
    }
    controller_divergence_reason(out, max_speed)
}

/// [`controller_divergence`]'s search for the first value out of bounds
/// and its message.
fn controller_divergence_reason<D: JointDim>(
    out: &ControlOutput<D>,
    max_speed: f64,
) -> Option<String>
where
    DefaultAllocator: JointStorage<D>,
{
    let check = |what: &str, v: &JointVector<D>, bound: f64, unit: &str| {
        v.iter().enumerate().find_map(|(i, x)| {
            (x.is_nan() || x.abs() > bound).then(|| {
                format!(
                    "the controller's {what} of joint {} is {x:.3e} {unit}, beyond {bound:e} {unit}",
                    i + 1
                )
            })
        })
    };
    check("commanded torque", &out.tau, MAX_CONTROLLER_TORQUE, "N m")
        .or_else(|| {
            out.friction_estimate
                .as_ref()
                .and_then(|f| check("friction estimate", f, MAX_CONTROLLER_TORQUE, "N m"))
        })
        .or_else(|| {
            out.velocity_estimate
                .as_ref()
                .and_then(|v| check("velocity estimate", v, max_speed, "rad/s"))
        })
}

fn divergence(y: &[f64], joints: usize, max_speed: f64) -> Option<String> {
    // Without a branch per entry (`all` stops at the first one that is not
    // finite, and so tests each): the same answer.
    if !y.iter().fold(true, |ok, x| ok & x.is_finite()) {
        return Some("non-finite plant state".into());
    }
    let speed = y[joints..2 * joints]
        .iter()
        .fold(0.0f64, |m, v| m.max(v.abs()));
    if speed > max_speed {
        return Some(format!(
            "joint speed {speed:.3e} rad/s exceeds sim.max_speed = {}",
            crate::input::number(max_speed)
        ));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{ControlOutput, Measurement, ReferenceSample};
    use crate::friction::LuGreParameters;
    use crate::Vector2;
    use proptest::prelude::*;

    /// A value for the divergence checks: ordinary, near or beyond a
    /// bound, or not finite.
    fn check_value() -> impl Strategy<Value = f64> {
        prop_oneof![
            -2e3f64..2e3,
            Just(1e3),
            Just(-1e3),
            Just(MAX_CONTROLLER_TORQUE),
            Just(-MAX_CONTROLLER_TORQUE),
            Just(1.0000001e6),
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            -1e7f64..1e7,
        ]
    }

    proptest! {
        #[test]
        fn the_controller_check_without_branches_gives_the_search_s_answer(
            tau in proptest::array::uniform2(check_value()),
            v in proptest::option::of(proptest::array::uniform2(check_value())),
            f in proptest::option::of(proptest::array::uniform2(check_value())),
            max_speed in prop_oneof![Just(1e3), 1.0f64..2e3, Just(f64::INFINITY)],
        ) {
            let out = ControlOutput::<U2> {
                tau: Vector2::from(tau),
                velocity_estimate: v.map(Vector2::from),
                friction_estimate: f.map(Vector2::from),
            };
            prop_assert_eq!(
                controller_divergence(&out, max_speed),
                controller_divergence_reason(&out, max_speed)
            );
        }

        #[test]
        fn the_plant_check_without_branches_gives_the_short_circuit_s_answer(
            y in proptest::collection::vec(check_value(), 8),
            max_speed in prop_oneof![Just(1e3), 1.0f64..2e3],
        ) {
            // As it was written before session 10.
            let by_all = |y: &[f64]| -> Option<String> {
                if !y.iter().all(|x| x.is_finite()) {
                    return Some("non-finite plant state".into());
                }
                let speed = y[2..4].iter().fold(0.0f64, |m, v| m.max(v.abs()));
                (speed > max_speed).then(|| {
                    format!(
                        "joint speed {speed:.3e} rad/s exceeds sim.max_speed = {}",
                        crate::input::number(max_speed)
                    )
                })
            };
            prop_assert_eq!(divergence(&y, 2, max_speed), by_all(&y));
        }
    }

    #[test]
    fn a_controller_signal_that_blows_up_is_divergence() {
        let ok = ControlOutput::<U2> {
            tau: Vector2::new(150.0, -2e4),
            velocity_estimate: Some(Vector2::new(10.0, -999.0)),
            friction_estimate: Some(Vector2::new(1.0, -1.0)),
        };
        assert_eq!(controller_divergence(&ok, 1e3), None);
        let mut friction = ok.clone();
        friction.friction_estimate = Some(Vector2::new(1.0, 1.3e20));
        let why = controller_divergence(&friction, 1e3).unwrap();
        assert!(why.contains("friction estimate of joint 2"), "{why}");
        let mut tau = ok.clone();
        tau.tau = Vector2::new(-1.5e6, 0.0);
        assert!(controller_divergence(&tau, 1e3)
            .unwrap()
            .contains("commanded torque of joint 1"));
        let mut nan = ok.clone();
        nan.velocity_estimate = Some(Vector2::new(f64::NAN, 0.0));
        assert!(controller_divergence(&nan, 1e3)
            .unwrap()
            .contains("velocity estimate"));
        let mut fast = ok;
        fast.velocity_estimate = Some(Vector2::new(0.0, 1001.0));
        assert!(controller_divergence(&fast, 1e3).is_some());
        assert!(controller_divergence(&fast, 2e3).is_none());
    }

    /// (s I - J) x = b solved densely (nalgebra's LU) with J written out
    /// from the arm's structured Jacobian (docs/MODEL.md 3b): dq'/dv = I,
    /// dv'/dv = -M^-1 diag(dF/dv), dv'/dz = -M^-1 diag(dF/dz),
    /// dz'/dv = diag(dg/dv), dz'/dz = diag(dg/dz), zero rows for the work
    /// integrals.
    fn dense_shifted_solve<P: Plant>(
        system: &ArmWithFriction<P>,
        jac: &ArmJacobian<P::Dof>,
        shift: f64,
        b: &PlantState<P::Dof>,
    ) -> nalgebra::DVector<f64>
    where
        DefaultAllocator: JointStorage<P::Dof>,
    {
        let n = system.joints();
        let dim = 3 * n + 2;
        let m = nalgebra::DMatrix::from_fn(n, n, |i, j| jac.mass[(i, j)]);
        let m_inv = m.try_inverse().expect("M is invertible");
        let mut j = nalgebra::DMatrix::<f64>::zeros(dim, dim);
        for i in 0..n {
            let d = jac.friction[i];
            j[(i, n + i)] = 1.0;
            j[(2 * n + i, n + i)] = d.rate_v;
            j[(2 * n + i, 2 * n + i)] = d.rate_z;
            for k in 0..n {
                let dk = jac.friction[k];
                j[(n + i, n + k)] = -m_inv[(i, k)] * dk.torque_v;
                j[(n + i, 2 * n + k)] = -m_inv[(i, k)] * dk.torque_z;
            }
        }
        let a = nalgebra::DMatrix::<f64>::identity(dim, dim) * shift - j;
        a.lu()
            .solve(&nalgebra::DVector::from_column_slice(b.as_slice()))
            .expect("s I - J is invertible")
    }

    #[test]
    fn the_arms_structured_solve_is_the_dense_solve_of_s_i_minus_j() {
        // The two-link arm and the Panda, at rest and sliding on the
        // Stribeck curve's falling branch (v = vs, z in its steady state:
        // dF/dv < 0 there, A = s M + diag(d) is not positive definite for
        // small s), for the shifts of steps of 1e-2, 1e-4 and 1e-6 s.
        let lugre = LuGreParameters::default();
        let model = FrictionModel::LuGre(lugre);
        let v_s = lugre.vs;
        let z_s = lugre.stribeck(v_s) / lugre.mu0;
        let panda = SerialChain::from_urdf_file(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../robots/panda/panda.urdf"),
            Some("panda_hand"),
        )
        .unwrap();
        fn run<P: Plant>(system: &ArmWithFriction<P>, q: &[f64], v_s: f64, z_s: f64)
        where
            DefaultAllocator: JointStorage<P::Dof>,
        {
            let n = system.joints();
            let mut saw_negative_damping = false;
            for sliding in [false, true] {
                let v: Vec<f64> = (0..n)
                    .map(|i| if sliding && i % 2 == 0 { v_s } else { 0.0 })
                    .collect();
                let mut y = system.initial_state(q, &v).unwrap();
                for i in 0..n {
                    if sliding && i % 2 == 0 {
                        y[2 * n + i] = z_s;
                    }
                }
                let cache = system.step_cache(0.0, &y);
                let f0 = system.rhs_in_step(&cache, 0.0, &y);
                let jac = system.jacobian(&cache, 0.0, &y, &f0);
                saw_negative_damping |= jac.friction.iter().any(|d| d.torque_v < 0.0);
                let b =
                    PlantState::<P::Dof>::from_fn_generic(system.arm.dof().state(), U1, |i, _| {
                        ((i as f64 + 1.0) * 0.7).sin() * if i < n { 1.0 } else { 10.0 }
                    });
                // s = 1 / (h gamma), gamma = 0.4359, for h = 1e-2, 1e-4, 1e-6 s.
                for shift in [2.3e2, 2.3e4, 2.3e6] {
                    let factor = system.factor(&jac, shift).expect("a factor");
                    let x = system.solve(&jac, &factor, &b);
                    let want = dense_shifted_solve(system, &jac, shift, &b);
                    for i in 0..3 * n + 2 {
                        assert!(
                            (x[i] - want[i]).abs() <= 1e-10 * want.amax(),
                            "n = {n}, sliding {sliding}, s = {shift}, component {i}: {} vs {}",
                            x[i],
                            want[i]
                        );
                    }
                }
            }
            assert!(
                saw_negative_damping,
                "n = {n}: the falling branch is covered"
            );
        }
        let two = ArmWithFriction::new(TwoLinkArm::paper(), &[model, model]).unwrap();
        run(&two, &[0.3, -0.8], v_s, z_s);
        let panda = ArmWithFriction::new(panda, &[model; 7]).unwrap();
        run(&panda, &[0.0, -0.5, 0.0, -2.0, 0.0, 1.5, 0.7], v_s, z_s);
    }

    proptest! {
        #[test]
        fn the_slope_after_a_torque_change_is_the_slope_under_the_new_torque(
            q1 in -3.0f64..3.0, q2 in -3.0f64..3.0, v1 in -2.0f64..2.0, v2 in -0.01f64..0.01,
            z1 in -2e-3f64..2e-3, z2 in -2e-3f64..2e-3,
            a1 in -150.0f64..150.0, a2 in -75.0f64..75.0, b1 in -150.0f64..150.0, b2 in -75.0f64..75.0,
        ) {
            let lugre = FrictionModel::LuGre(LuGreParameters::default());
            let mut system = ArmWithFriction::new(TwoLinkArm::paper(), &[lugre, lugre]).unwrap();
            let mut y = system.initial_state(&[q1, q2], &[v1, v2]).unwrap();
            y[4] = z1;
            y[5] = z2;
            y[6] = 3.0;
            y[7] = -1.0;
            system.tau = Vector2::new(a1, a2);
            let before = system.rhs(0.0, &y);
            system.tau = Vector2::new(b1, b2);
            let config = system.step_cache(0.0, &y);
            let derived = system.slope_after_input_change(&config, &y, &before, &Vector2::new(a1, a2));
            let direct = system.rhs(0.0, &y);
            for i in 0..8 {
                // The velocities, deflection rates and friction power are
                // carried over unchanged; the accelerations and input power
                // agree to rounding.
                prop_assert!((derived[i] - direct[i]).abs() <= 1e-12 * (1.0 + direct[i].abs()),
                    "component {}: {} vs {}", i, derived[i], direct[i]);
            }
            prop_assert_eq!(derived[4], direct[4]);
            prop_assert_eq!(derived[6], direct[6]);
        }
    }

    /// A torque that changes every sample, whatever is measured.
    #[derive(Clone)]
    struct Wobble(f64);

    impl Controller for Wobble {
        fn update(&mut self, t: f64, _m: &Measurement, _r: &ReferenceSample) -> ControlOutput {
            ControlOutput::torque(Vector2::new(30.0 * (7.0 * t).sin(), 8.0 * (3.0 * t).cos()))
        }
        fn period(&self) -> f64 {
            self.0
        }
        fn reset(&mut self) {}
        fn name(&self) -> &'static str {
            "wobble"
        }
        fn clone_box(&self) -> Box<dyn Controller> {
            Box::new(self.clone())
        }
    }

    /// 2 s of the arm with LuGre friction under [`Wobble`], from q = (0.2, 0.2).
    fn wobble_run() -> Simulation {
        let lugre = FrictionModel::LuGre(LuGreParameters::default());
        let plant = ArmWithFriction::new(TwoLinkArm::paper(), &[lugre, lugre]).unwrap();
        let x0 = plant.initial_state(&[0.2, 0.2], &[0.0, 0.0]).unwrap();
        Simulation::new(plant, x0, Box::new(Wobble(1e-3)))
            .with_sensor(Sensor::new(SensorConfig::default(), 1).unwrap())
            .with_reference(Reference::Hold(vec![0.0, 0.0]))
            .with_settings(SimSettings {
                duration: 2.0,
                ..Default::default()
            })
    }

    #[test]
    fn the_loop_with_derived_slopes_follows_the_loop_that_evaluates_them() {
        // The same 2 s of open loop under a torque that changes every
        // sample, once through the loop (first slopes derived from the
        // last ones) and once by evaluating every first slope: the same
        // steps, states equal to rounding.
        let mut sim = wobble_run();
        let run = sim.run().unwrap();
        assert!(run.completed());
        let settings = *sim.settings();
        let mut solver = DormandPrince::new(settings.rtol, settings.atol)
            .unwrap()
            .with_max_step(1e-3);
        let mut system = sim.plant().clone();
        let mut y = *sim.initial_state();
        let mut wobble = Wobble(1e-3);
        let (m, r) = (
            Measurement {
                q: Vector2::zeros(),
                v: None,
            },
            ReferenceSample::default(),
        );
        let (mut worst_q, mut worst_v) = (0.0f64, 0.0f64);
        for (k, row) in run.trace.rows().enumerate().take(2000) {
            let t = k as f64 / 1000.0;
            let dq = (row.q(0) - y[0]).abs().max((row.q(1) - y[1]).abs());
            let dv = (row.v(0) - y[2]).abs().max((row.v(1) - y[3]).abs());
            if k <= 200 {
                // Smooth motion: the same steps, rounding-level differences.
                assert!(dq < 1e-14 && dv < 1e-13, "t = {t}: {dq:e} {dv:e}");
            }
            worst_q = worst_q.max(dq);
            worst_v = worst_v.max(dv);
            system.tau = wobble.update(t, &m, &r).tau;
            // No previous interval: the first slope is evaluated.
            solver
                .integrate_interval(&system, t, (k + 1) as f64 / 1000.0, &mut y, &mut None)
                .unwrap();
        }
        // Later, with swings to 12 rad/s and stick-slip, rounding flips the
        // odd accept/reject decision and the runs part by what the
        // tolerances allow (a 1e-15 relative change of the torque does the
        // same): rtol 1e-6 of the velocities.
        assert!(worst_q < 1e-7 && worst_v < 1e-4, "{worst_q:e} {worst_v:e}");
        let (a, b) = (run.solver, solver.stats());
        assert!(
            a.accepted.abs_diff(b.accepted) * 100 < b.accepted,
            "{a:?} {b:?}"
        );
        // One slope a call evaluated there, derived here (all but the first).
        let per_step = |s: SolverStats| s.rhs_calls - 6 * (s.accepted + s.rejected);
        assert_eq!(per_step(a) + 1999, per_step(b));
    }

    #[test]
    fn the_loop_runs_on_any_integrator() {
        // Another method is another type implementing `Integrator`: here
        // Dormand-Prince seen only through `integrate` (the trait's default
        // `integrate_interval`, every first slope evaluated and every stage
        // on the plain right-hand side), run by the unchanged loop.
        struct PlainDormandPrince(DormandPrince);
        impl Integrator<nalgebra::U8> for PlainDormandPrince {
            fn integrate<S: OdeSystem<nalgebra::U8>>(
                &mut self,
                system: &S,
                t0: f64,
                t1: f64,
                y: &mut PlantState,
            ) -> Result<()> {
                self.0.integrate(system, t0, t1, y)
            }
            fn reset(&mut self) {
                Integrator::<nalgebra::U8>::reset(&mut self.0);
            }
            fn stats(&self) -> SolverStats {
                Integrator::<nalgebra::U8>::stats(&self.0)
            }
        }
        let mut sim = wobble_run();
        let fast = sim.run().unwrap();
        let mut rows = Vec::new();
        let mut sim = wobble_run();
        let mut solver =
            PlainDormandPrince(DormandPrince::new(1e-6, 1e-8).unwrap().with_max_step(1e-3));
        let (status, stats) = sim
            .run_with_integrator(&mut solver, &mut |_| {}, &mut |row| {
                rows.push(row.values().to_vec())
            })
            .unwrap();
        assert_eq!(status, RunStatus::Completed);
        assert_eq!(rows.len(), fast.trace.len());
        let worst = rows
            .iter()
            .zip(fast.trace.rows())
            .map(|(a, b)| (a[1] - b.q(0)).abs().max((a[2] - b.q(1)).abs()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-7, "{worst:e}");
        // Every first slope evaluated: one more call per interval.
        let per_step = |s: SolverStats| s.rhs_calls - 6 * (s.accepted + s.rejected);
        assert_eq!(per_step(fast.solver) + 1999, per_step(stats));
    }
}
