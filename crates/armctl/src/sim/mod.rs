//! The sampled-data loop: a continuous-time plant, a discrete controller
//! with zero-order hold, a sensor and an actuator, joined only here.
//!
//! A run is a [`Simulation`]: built from its parts (or by
//! [`crate::scenario::Scenario::assemble`]), then [`Simulation::run`].

pub mod reference;
pub mod sensor;
mod trace;

pub use reference::{Reference, SampledReference, SineSum, SineTerm};
pub use sensor::{ActuatorConfig, Sensor, SensorConfig};
pub use trace::{Trace, TraceRow};

use crate::control::Controller;
use crate::error::{Error, Result};
use crate::friction::{Friction, FrictionModel};
use crate::integrate::{
    DormandPrince, HeldInputHooks, HeldInputSystem, Integrator, OdeSystem, SolverStats, StepHooks,
};
use crate::plant::{Plant, TwoLinkArm};
use crate::Vector2;
use nalgebra::SVector;

/// Plant state: `[q1, q2, v1, v2, z1, z2, friction_work, input_work]`:
/// positions (rad), velocities (rad/s), bristle deflections (rad), and the
/// work done by friction and by the actuator since t = 0 (J), integrated
/// alongside so that the energy balance can be checked.
pub type PlantState = SVector<f64, 8>;

/// The arm with joint friction under a held torque: the ODE the integrator
/// sees between two control samples.
#[derive(Debug, Clone)]
pub struct ArmWithFriction<P: Plant = TwoLinkArm> {
    /// Rigid-body dynamics.
    pub arm: P,
    /// Friction per joint.
    pub friction: [FrictionModel; 2],
    /// The held actuator torque (N m).
    pub tau: Vector2,
}

impl<P: Plant> ArmWithFriction<P> {
    /// Unforced arm.
    pub fn new(arm: P, friction: [FrictionModel; 2]) -> Self {
        Self {
            arm,
            friction,
            tau: Vector2::zeros(),
        }
    }

    /// Friction torque per joint at a state (N m).
    #[inline]
    pub fn friction_torque(&self, y: &PlantState) -> Vector2 {
        Vector2::new(
            self.friction[0].torque(y[2], y[4]),
            self.friction[1].torque(y[3], y[5]),
        )
    }

    /// Mechanical energy (kinetic + potential) at a state (J).
    pub fn mechanical_energy(&self, y: &PlantState) -> f64 {
        let q = Vector2::new(y[0], y[1]);
        let v = Vector2::new(y[2], y[3]);
        self.arm.mechanical_energy(&q, &v)
    }

    /// The initial state at rest-free conditions: bristles undeflected.
    pub fn initial_state(q0: [f64; 2], v0: [f64; 2]) -> PlantState {
        let mut y = PlantState::zeros();
        y[0] = q0[0];
        y[1] = q0[1];
        y[2] = v0[0];
        y[3] = v0[1];
        y
    }

    /// f(y) with the arm's configuration at q given.
    #[inline]
    fn rhs_at(&self, config: &P::Configuration, y: &PlantState) -> PlantState {
        let v = Vector2::new(y[2], y[3]);
        let (f0, dz0) = self.friction[0].torque_and_rate(v[0], y[4]);
        let (f1, dz1) = self.friction[1].torque_and_rate(v[1], y[5]);
        let f = Vector2::new(f0, f1);
        let a = self.arm.forward_dynamics_at(config, &v, &(self.tau - f));
        let mut dy = PlantState::zeros();
        dy[0] = v[0];
        dy[1] = v[1];
        dy[2] = a[0];
        dy[3] = a[1];
        dy[4] = dz0;
        dy[5] = dz1;
        dy[6] = f.dot(&v);
        dy[7] = self.tau.dot(&v);
        dy
    }
}

impl<P: Plant> OdeSystem<8> for ArmWithFriction<P> {
    #[inline]
    fn rhs(&self, _t: f64, y: &PlantState) -> PlantState {
        self.rhs_at(&self.arm.configuration(&Vector2::new(y[0], y[1])), y)
    }
}

impl<P: Plant> StepHooks<8> for ArmWithFriction<P> {
    /// The configuration (trigonometry) at the step's start: the stages
    /// carry it to their own q by rotation (`Configured::configuration_near`).
    type StepCache = P::Configuration;

    #[inline]
    fn step_cache(&self, _t: f64, y: &PlantState) -> P::Configuration {
        self.arm.configuration(&Vector2::new(y[0], y[1]))
    }

    #[inline]
    fn rhs_in_step(&self, cache: &P::Configuration, _t: f64, y: &PlantState) -> PlantState {
        let config = self
            .arm
            .configuration_near(cache, &Vector2::new(y[0], y[1]));
        self.rhs_at(&config, y)
    }
}

impl<P: Plant> HeldInputHooks<8> for ArmWithFriction<P> {
    type Input = Vector2;

    #[inline]
    fn input(&self) -> Vector2 {
        self.tau
    }

    /// The right-hand side is affine in the torque, so only the
    /// accelerations, by M(q)^-1 (tau - previous), and the input power
    /// tau . v change: a fifth of the cost of [`OdeSystem::rhs`].
    #[inline]
    fn slope_after_input_change(
        &self,
        config: &P::Configuration,
        y: &PlantState,
        slope: &PlantState,
        previous: &Vector2,
    ) -> PlantState {
        let m = self.arm.mass_matrix_at(config);
        let d = self.tau - previous;
        let inv_det = 1.0 / (m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)]);
        let mut dy = *slope;
        dy[2] += (m[(1, 1)] * d[0] - m[(0, 1)] * d[1]) * inv_det;
        dy[3] += (m[(0, 0)] * d[1] - m[(1, 0)] * d[0]) * inv_det;
        dy[7] = self.tau[0] * y[2] + self.tau[1] * y[3];
        dy
    }
}

impl<P: Plant> HeldInputSystem<8> for ArmWithFriction<P> {}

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
}

impl Default for SimSettings {
    /// 20 s, 1 ms, rtol = 1e-6, atol = 1e-8, divergence above 1e3 rad/s.
    fn default() -> Self {
        Self {
            duration: 20.0,
            control_period: 1e-3,
            rtol: 1e-6,
            atol: 1e-8,
            max_speed: 1e3,
            log_every: 1,
            mechanical_energy: true,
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
/// [`crate::scenario::Scenario::assemble`]; then [`Self::run`].
///
/// ```
/// use armctl::control::ZeroTorque;
/// use armctl::friction::FrictionModel;
/// use armctl::plant::TwoLinkArm;
/// use armctl::sim::{ArmWithFriction, SimSettings, Simulation};
///
/// let plant = ArmWithFriction::new(TwoLinkArm::paper(), [FrictionModel::None; 2]);
/// let x0 = ArmWithFriction::<TwoLinkArm>::initial_state([0.5, 0.5], [0.0, 0.0]);
/// let mut sim = Simulation::new(plant, x0, Box::new(ZeroTorque::new(1e-3).unwrap()))
///     .with_settings(SimSettings { duration: 0.1, ..SimSettings::default() });
/// let run = sim.run().unwrap();
/// assert!(run.completed());
/// assert_eq!(run.trace.len(), 101); // one row per 1 ms sample, t = 0 included
/// ```
pub struct Simulation {
    plant: ArmWithFriction,
    initial_state: PlantState,
    controller: Box<dyn Controller>,
    sensor: Sensor,
    actuator: ActuatorConfig,
    reference: Reference,
    settings: SimSettings,
    sampled_reference: Option<SampledReference>,
}

impl std::fmt::Debug for Simulation {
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

impl Simulation {
    /// The plant from `initial_state` under `controller`, with an exact
    /// position sensor, no torque limit, the paper's reference (Eq. 43) and
    /// the default settings (20 s at 1 ms; the controller's period must be
    /// the settings' control period).
    pub fn new(
        plant: ArmWithFriction,
        initial_state: PlantState,
        controller: Box<dyn Controller>,
    ) -> Self {
        Self {
            plant,
            initial_state,
            controller,
            sensor: Sensor::new(SensorConfig::default(), 0).expect("the default sensor is valid"),
            actuator: ActuatorConfig::default(),
            reference: Reference::Paper,
            settings: SimSettings::default(),
            sampled_reference: None,
        }
    }

    /// With this sensor.
    pub fn with_sensor(mut self, sensor: Sensor) -> Self {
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
    /// [`Self::sampled_reference`] of a run with the same reference,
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
        SampledReference::new(&self.reference, &self.settings)
    }

    /// The plant.
    pub fn plant(&self) -> &ArmWithFriction {
        &self.plant
    }

    /// The initial state.
    pub fn initial_state(&self) -> &PlantState {
        &self.initial_state
    }

    /// The controller (in the state it is in: after a run, where the run
    /// left it).
    pub fn controller(&self) -> &dyn Controller {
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
        let mut trace = Trace::with_capacity(self.settings.samples() / every + 2);
        let (status, solver) = self.run_loop(progress, &mut |row| trace.push(*row))?;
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

    /// The loop with the settings' integrator: Dormand-Prince 5(4) at the
    /// settings' tolerances, its step capped at the control period.
    fn run_loop(
        &mut self,
        progress: &mut dyn FnMut(f64),
        sink: &mut dyn FnMut(&TraceRow),
    ) -> Result<(RunStatus, SolverStats)> {
        self.check_period()?;
        let s = &self.settings;
        let mut solver = DormandPrince::new(s.rtol, s.atol)?.with_max_step(s.control_period);
        self.run_with_integrator(&mut solver, progress, sink)
    }

    fn check_period(&self) -> Result<()> {
        let ts = self.settings.control_period;
        let period = self.controller.period();
        if (period - ts).abs() > 1e-12 * ts {
            return Err(Error::invalid(
                "sim.control_period",
                ts,
                format!("must equal the controller's period {period}"),
            ));
        }
        Ok(())
    }

    /// The sampled-data loop, written against [`Integrator`]: at each
    /// control instant t_k, measure, update the controller, hold its
    /// (saturated) torque and integrate to t_{k+1} with
    /// [`Integrator::integrate_interval`].
    fn run_with_integrator<I: Integrator<8>>(
        &mut self,
        solver: &mut I,
        progress: &mut dyn FnMut(f64),
        sink: &mut dyn FnMut(&TraceRow),
    ) -> Result<(RunStatus, SolverStats)> {
        let Self {
            plant,
            initial_state,
            controller,
            sensor,
            actuator,
            reference,
            settings,
            sampled_reference,
        } = self;
        let table = sampled_reference
            .as_ref()
            .and_then(|s| s.table_for(reference, settings));
        let n = settings.samples();
        let mut system = plant.clone();
        let mut y = *initial_state;
        let every = settings.log_every.max(1);
        let mut status = RunStatus::Completed;
        let mut last_logged = 0.0;
        // Where the last interval ended (its slope under the torque then
        // held), from which the next interval's first slope follows.
        let mut last = None;
        let clock = settings.clock();
        let sample_time = |k: usize| clock.time(k);
        for k in 0..=n {
            let t = sample_time(k);
            let q = Vector2::new(y[0], y[1]);
            let v = Vector2::new(y[2], y[3]);
            if let Some(reason) = divergence(&y, settings.max_speed) {
                status = RunStatus::Diverged { t, reason };
                break;
            }
            let r = match table {
                Some(table) => table.sample_at(k, t),
                None => reference.sample(t),
            };
            let m = sensor.measure(&q, &v);
            let out = controller.update(t, &m, &r);
            let tau = actuator.apply(&out.tau);
            system.tau = tau;
            if k % every == 0 || k == n {
                let mut row = TraceRow::new(t, &y, &r, &m, &out, &tau, &system);
                if settings.mechanical_energy {
                    row.energy = system.mechanical_energy(&y);
                }
                row.sigma = controller.performance_bound().unwrap_or(f64::NAN);
                sink(&row);
                last_logged = t;
            }
            if k == n {
                break;
            }
            if k % 1000 == 0 {
                progress(t);
            }
            let t_next = sample_time(k + 1);
            if let Err(e) = solver.integrate_interval(&system, t, t_next, &mut y, &mut last) {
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

fn divergence(y: &PlantState, max_speed: f64) -> Option<String> {
    if !y.iter().all(|x| x.is_finite()) {
        return Some("non-finite plant state".into());
    }
    let speed = y[2].abs().max(y[3].abs());
    if speed > max_speed {
        return Some(format!(
            "joint speed {speed:.3e} rad/s exceeds sim.max_speed = {max_speed}"
        ));
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::{ControlOutput, Measurement, ReferenceSample};
    use crate::friction::LuGreParameters;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn the_slope_after_a_torque_change_is_the_slope_under_the_new_torque(
            q1 in -3.0f64..3.0, q2 in -3.0f64..3.0, v1 in -2.0f64..2.0, v2 in -0.01f64..0.01,
            z1 in -2e-3f64..2e-3, z2 in -2e-3f64..2e-3,
            a1 in -150.0f64..150.0, a2 in -75.0f64..75.0, b1 in -150.0f64..150.0, b2 in -75.0f64..75.0,
        ) {
            let lugre = FrictionModel::LuGre(LuGreParameters::default());
            let mut system = ArmWithFriction::new(TwoLinkArm::paper(), [lugre, lugre]);
            let mut y = ArmWithFriction::<TwoLinkArm>::initial_state([q1, q2], [v1, v2]);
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
        let plant = ArmWithFriction::new(TwoLinkArm::paper(), [lugre, lugre]);
        let x0 = ArmWithFriction::<TwoLinkArm>::initial_state([0.2, 0.2], [0.0, 0.0]);
        Simulation::new(plant, x0, Box::new(Wobble(1e-3)))
            .with_sensor(Sensor::new(SensorConfig::default(), 1).unwrap())
            .with_reference(Reference::Hold([0.0, 0.0]))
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
        for (k, row) in run.trace.rows().iter().enumerate().take(2000) {
            let t = k as f64 / 1000.0;
            let dq = (row.q[0] - y[0]).abs().max((row.q[1] - y[1]).abs());
            let dv = (row.v[0] - y[2]).abs().max((row.v[1] - y[3]).abs());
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
        impl Integrator<8> for PlainDormandPrince {
            fn integrate<S: OdeSystem<8>>(
                &mut self,
                system: &S,
                t0: f64,
                t1: f64,
                y: &mut PlantState,
            ) -> Result<()> {
                self.0.integrate(system, t0, t1, y)
            }
            fn reset(&mut self) {
                Integrator::<8>::reset(&mut self.0);
            }
            fn stats(&self) -> SolverStats {
                Integrator::<8>::stats(&self.0)
            }
        }
        let mut sim = wobble_run();
        let fast = sim.run().unwrap();
        let mut rows = Vec::new();
        let mut sim = wobble_run();
        let mut solver =
            PlainDormandPrince(DormandPrince::new(1e-6, 1e-8).unwrap().with_max_step(1e-3));
        let (status, stats) = sim
            .run_with_integrator(&mut solver, &mut |_| {}, &mut |row| rows.push(*row))
            .unwrap();
        assert_eq!(status, RunStatus::Completed);
        assert_eq!(rows.len(), fast.trace.len());
        let worst = rows
            .iter()
            .zip(fast.trace.rows())
            .map(|(a, b)| (a.q[0] - b.q[0]).abs().max((a.q[1] - b.q[1]).abs()))
            .fold(0.0, f64::max);
        assert!(worst < 1e-7, "{worst:e}");
        // Every first slope evaluated: one more call per interval.
        let per_step = |s: SolverStats| s.rhs_calls - 6 * (s.accepted + s.rejected);
        assert_eq!(per_step(fast.solver) + 1999, per_step(stats));
    }
}
