//! The sampled-data loop: a continuous-time plant, a discrete controller
//! with zero-order hold, a sensor and an actuator, joined only here.

pub mod reference;
pub mod sensor;
mod trace;

pub use reference::{Reference, ReferenceTable, SineSum, SineTerm};
pub use sensor::{ActuatorConfig, Sensor, SensorConfig};
pub use trace::{Trace, TraceRow};

use crate::control::{Controller, ReferenceSample};
use crate::error::{Error, Result};
use crate::friction::{Friction, FrictionModel};
use crate::integrate::{DormandPrince, OdeSystem, SolverStats};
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
}

impl<P: Plant> ArmWithFriction<P> {
    /// f(y) after the held torque changed from `previous_tau` to `self.tau`,
    /// from `previous` = f(y) under `previous_tau` and the configuration at
    /// y's q: the right-hand side is affine in the torque, so only the
    /// accelerations, by M(q)^-1 (tau - previous_tau), and the input power
    /// tau . v change. Equal to [`OdeSystem::rhs`] up to rounding; a fifth of
    /// its cost.
    #[inline]
    pub fn rhs_after_torque_change(
        &self,
        config: &P::Configuration,
        y: &PlantState,
        previous: &PlantState,
        previous_tau: &Vector2,
    ) -> PlantState {
        let m = self.arm.mass_matrix_at(config);
        let d = self.tau - previous_tau;
        let inv_det = 1.0 / (m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)]);
        let mut dy = *previous;
        dy[2] += (m[(1, 1)] * d[0] - m[(0, 1)] * d[1]) * inv_det;
        dy[3] += (m[(0, 0)] * d[1] - m[(1, 0)] * d[0]) * inv_det;
        dy[7] = self.tau[0] * y[2] + self.tau[1] * y[3];
        dy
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
    /// The configuration (trigonometry) at the step's start: the stages
    /// carry it to their own q by rotation (`Plant::configuration_near`).
    type StepCache = P::Configuration;

    #[inline]
    fn rhs(&self, _t: f64, y: &PlantState) -> PlantState {
        self.rhs_at(&self.arm.configuration(&Vector2::new(y[0], y[1])), y)
    }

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

/// Runs the sampled-data loop. `progress` is called with the simulated time
/// now and then (for a progress bar).
#[allow(clippy::too_many_arguments)]
pub fn simulate(
    plant: &ArmWithFriction,
    x0: PlantState,
    controller: &mut dyn Controller,
    sensor: &mut Sensor,
    actuator: &ActuatorConfig,
    reference: &Reference,
    settings: &SimSettings,
    progress: &mut dyn FnMut(f64),
) -> Result<SimResult> {
    let every = settings.log_every.max(1);
    let mut trace = Trace::with_capacity(settings.samples() / every + 2);
    let (status, solver) = simulate_into(
        plant,
        x0,
        controller,
        sensor,
        actuator,
        reference,
        settings,
        progress,
        &mut |row| trace.push(*row),
    )?;
    Ok(SimResult {
        trace,
        status,
        solver,
    })
}

/// [`simulate`] handing each logged row to `sink` instead of keeping a
/// trace (a sweep needs only the metrics of a run, which
/// `metrics::MetricsAccumulator` computes from the rows as they come).
/// Returns how the run ended and the integrator's work.
#[allow(clippy::too_many_arguments)]
pub fn simulate_into(
    plant: &ArmWithFriction,
    x0: PlantState,
    controller: &mut dyn Controller,
    sensor: &mut Sensor,
    actuator: &ActuatorConfig,
    reference: &Reference,
    settings: &SimSettings,
    progress: &mut dyn FnMut(f64),
    sink: &mut dyn FnMut(&TraceRow),
) -> Result<(RunStatus, SolverStats)> {
    let ts = settings.control_period;
    if (controller.period() - ts).abs() > 1e-12 * ts {
        return Err(Error::invalid(
            "sim.control_period",
            ts,
            format!("must equal the controller's period {}", controller.period()),
        ));
    }
    let n = settings.samples();
    let mut solver = DormandPrince::new(settings.rtol, settings.atol)?.with_max_step(ts);
    let mut system = plant.clone();
    let mut y = x0;
    let every = settings.log_every.max(1);
    let mut status = RunStatus::Completed;
    let mut last_logged = 0.0;
    // f at the end of the last call (under the torque then held), from
    // which the next call's first slope follows by the torque change.
    let mut end_slope: Option<(PlantState, Vector2)> = None;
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
        let r: ReferenceSample = reference.sample_at(k, t);
        let m = sensor.measure(&q, &v);
        let out = controller.update(t, &m, &r);
        let tau = actuator.apply(&out.tau);
        system.tau = tau;
        if k % every == 0 || k == n {
            let row = if settings.mechanical_energy {
                TraceRow::new(t, &y, &r, &m, &out, &tau, &system)
            } else {
                TraceRow::without_energy(t, &y, &r, &m, &out, &tau, &system)
            };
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
        let step = match &end_slope {
            Some((slope, tau_then)) => solver.integrate_from(&system, t, t_next, &mut y, |c, y| {
                system.rhs_after_torque_change(c, y, slope, tau_then)
            }),
            None => solver.integrate_to_slope(&system, t, t_next, &mut y),
        };
        match step {
            Ok(slope) => end_slope = Some((slope, tau)),
            Err(e) => {
                status = RunStatus::Diverged {
                    t,
                    reason: e.to_string(),
                };
                break;
            }
        }
    }
    progress(last_logged);
    Ok((status, solver.stats()))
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
            let derived = system.rhs_after_torque_change(&config, &y, &before, &Vector2::new(a1, a2));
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

    #[test]
    fn the_loop_with_derived_slopes_follows_the_loop_that_evaluates_them() {
        // The same 2 s of open loop under a torque that changes every
        // sample, once through `simulate` (first slopes derived from the
        // last ones) and once by evaluating every first slope: the same
        // steps, states equal to rounding.
        use crate::control::{ControlOutput, Measurement};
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
        let lugre = FrictionModel::LuGre(LuGreParameters::default());
        let plant = ArmWithFriction::new(TwoLinkArm::paper(), [lugre, lugre]);
        let x0 = ArmWithFriction::<TwoLinkArm>::initial_state([0.2, 0.2], [0.0, 0.0]);
        let settings = SimSettings {
            duration: 2.0,
            ..Default::default()
        };
        let mut sensor = Sensor::new(SensorConfig::default(), 1).unwrap();
        let run = simulate(
            &plant,
            x0,
            &mut Wobble(1e-3),
            &mut sensor,
            &ActuatorConfig::default(),
            &Reference::Hold([0.0, 0.0]),
            &settings,
            &mut |_| {},
        )
        .unwrap();
        assert!(run.completed());
        let mut solver = DormandPrince::new(settings.rtol, settings.atol)
            .unwrap()
            .with_max_step(1e-3);
        let mut system = plant.clone();
        let mut y = x0;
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
            crate::integrate::Integrator::integrate(
                &mut solver,
                &system,
                t,
                (k + 1) as f64 / 1000.0,
                &mut y,
            )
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
}
