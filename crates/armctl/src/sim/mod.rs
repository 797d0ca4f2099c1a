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
use crate::integrate::{DormandPrince, Integrator, OdeSystem, SolverStats};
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

impl<P: Plant> OdeSystem<8> for ArmWithFriction<P> {
    #[inline]
    fn rhs(&self, _t: f64, y: &PlantState) -> PlantState {
        let q = Vector2::new(y[0], y[1]);
        let v = Vector2::new(y[2], y[3]);
        let (f0, dz0) = self.friction[0].torque_and_rate(v[0], y[4]);
        let (f1, dz1) = self.friction[1].torque_and_rate(v[1], y[5]);
        let f = Vector2::new(f0, f1);
        let a = self.arm.forward_dynamics(&q, &v, &(self.tau - f));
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
        if let Err(e) = solver.integrate(&system, t, sample_time(k + 1), &mut y) {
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
