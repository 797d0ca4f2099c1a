//! Baseline controllers for comparisons, each with a stated, principled
//! tuning (docs/METRICS.md, "Baselines").
//!
//! Fair tuning: the linear part of the paper's surface and reaching law,
//! s = e' + alpha1 e, s' = -k2 s, gives e'' + (alpha1 + k2) e' + alpha1 k2 e = 0,
//! i.e. omega_n = sqrt(50 x 20) = 31.6 rad/s and 2 zeta omega_n = 70 1/s. The
//! model-based baselines (computed torque, sliding mode) get exactly that
//! linear error dynamics; the model-free PD/PID get it at the inertia of the
//! home configuration (diagonal of M(0)), which is as close as independent
//! joint gains can come; the textbook AFSMC keeps its published gains.

use super::{assign_some, ControlOutput, Controller, HoldLast, Measurement, ReferenceSample};
use crate::error::{require_nonnegative, require_positive, Result};
use crate::estimation::{Asmo, AsmoParameters};
use crate::joints::PerJoint;
use crate::plant::{JointSpace, Plant, TermsBuffer, TwoLinkArm};
use crate::shaping::saturate;
use crate::{joint_zeros, JointDim, JointStorage, JointVector};
use nalgebra::{DefaultAllocator, Dim, OVector, U1};
use serde::{Deserialize, Serialize};

/// How a baseline gets its velocity.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum VelocityChoice {
    /// The sensor's velocity if it measures one, else the backward difference.
    #[default]
    Auto,
    /// The common observer (the sgn-form ASMO of the repaired design).
    Observer,
    /// The sensor's velocity (the scenario must measure it).
    Measured,
    /// Backward difference of the measured position.
    Difference,
}

/// The observer every baseline shares when velocity is not measured: the
/// repaired design's sgn-form ASMO (gains 100 / 200).
pub fn common_observer() -> AsmoParameters {
    super::FaftpcParameters::repaired().observer
}

/// A velocity source as chosen.
#[derive(Debug, Clone)]
pub struct VelocityEstimator<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    choice: VelocityChoice,
    observer: Asmo<D>,
    /// The last measured position (valid if `has_last_q`).
    last_q: JointVector<D>,
    has_last_q: bool,
    period: f64,
    /// The observer's known input (zero) and acceleration estimate (unused).
    zeros: JointVector<D>,
    acceleration: JointVector<D>,
}

impl<D: JointDim> VelocityEstimator<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// For `joints` joints and a control period (s).
    pub fn new(joints: D, choice: VelocityChoice, period: f64) -> Result<Self> {
        Ok(Self {
            choice,
            observer: Asmo::new(joints, common_observer(), period)?,
            last_q: joint_zeros(joints),
            has_last_q: false,
            period,
            zeros: joint_zeros(joints),
            acceleration: joint_zeros(joints),
        })
    }

    /// The velocity used at this sample (rad/s).
    pub fn velocity(&mut self, m: &Measurement<D>) -> JointVector<D> {
        let mut v = joint_zeros(m.q.shape_generic().0);
        self.velocity_into(m, &mut v);
        v
    }

    /// [`Self::velocity`] into `v`: no allocation (the controllers'
    /// real-time path).
    #[inline]
    pub(crate) fn velocity_into(&mut self, m: &Measurement<D>, v: &mut JointVector<D>) {
        match (self.choice, &m.v) {
            (VelocityChoice::Auto | VelocityChoice::Measured, Some(measured)) => {
                v.copy_from(measured)
            }
            // The backward difference (q - q_prev) / T, zero at the first sample.
            (VelocityChoice::Difference | VelocityChoice::Auto, _) => {
                if self.has_last_q {
                    for i in 0..v.len() {
                        v[i] = (m.q[i] - self.last_q[i]) / self.period;
                    }
                } else {
                    v.fill(0.0);
                }
            }
            // The observer runs only when its estimate is used.
            (VelocityChoice::Observer | VelocityChoice::Measured, _) => self
                .observer
                .update_with_input_into(&m.q, &self.zeros, v, &mut self.acceleration),
        }
        self.last_q.copy_from(&m.q);
        self.has_last_q = true;
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        self.observer.reset();
        self.has_last_q = false;
    }
}

/// The inertia each joint sees at the home configuration q = 0 with the
/// other joints free, m_i = 1 / (M(0)^-1)_ii (kg m^2), of the controller's
/// model: the scale of the PD and PID fair gains (docs/METRICS.md). The
/// smallest sets the stability limit of independent joint gains. For two
/// joints, det M(0) / M_jj(0) (j the other joint), the closed form.
pub fn home_joint_inertias<P: Plant>(model: &P) -> JointVector<P::Dof>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    let n = model.dof();
    let m = model.mass_matrix(&joint_zeros(n));
    if n.value() == 2 {
        let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
        return JointVector::<P::Dof>::from_iterator_generic(
            n,
            U1,
            [det / m[(1, 1)], det / m[(0, 0)]],
        );
    }
    match m.clone().cholesky() {
        Some(chol) => {
            let inv = chol.inverse();
            JointVector::<P::Dof>::from_iterator_generic(
                n,
                U1,
                (0..n.value()).map(|i| 1.0 / inv[(i, i)]),
            )
        }
        // A singular M(0): the diagonal, an upper bound of each m_i.
        None => m.diagonal(),
    }
}

/// Saturates each joint's torque at its limit, in place.
fn clamp_in_place<D: JointDim>(tau: &mut JointVector<D>, limit: &JointVector<D>)
where
    DefaultAllocator: JointStorage<D>,
{
    for i in 0..tau.len() {
        tau[i] = saturate(tau[i], limit[i]);
    }
}

/// The torque limit per joint, each > 0 (or inf).
fn torque_limits<D: JointDim>(limit: &PerJoint, joints: D) -> Result<JointVector<D>>
where
    DefaultAllocator: JointStorage<D>,
{
    let resolved = limit.resolve(joints, "torque_limit")?;
    limit.require_torque_limits("torque_limit")?;
    Ok(resolved)
}

/// Per-joint gains >= 0, one per joint.
fn gains<D: JointDim>(values: &PerJoint, joints: D, key: &str) -> Result<JointVector<D>>
where
    DefaultAllocator: JointStorage<D>,
{
    let resolved = values.resolve(joints, key)?;
    for (i, x) in resolved.iter().enumerate() {
        require_nonnegative(&values.key_of(key, i), *x)?;
    }
    Ok(resolved)
}

/// What differs between the baseline controllers: the law and its state.
/// Everything else (the velocity source, the hold on non-finite input,
/// `reset`, the trait) is [`Baseline`]'s, written once.
pub trait BaselineLaw<D: JointDim>: Clone + std::fmt::Debug + 'static
where
    DefaultAllocator: JointStorage<D>,
{
    /// The controller kind's name.
    const NAME: &'static str;
    /// Where the velocity comes from.
    fn velocity_choice(&self) -> VelocityChoice;
    /// The torque (N m) for measured q, velocity v and reference r, within
    /// the law's own torque limit, written into `tau` (one entry per joint;
    /// the crate's laws allocate nothing here, their workspace sized at
    /// construction).
    fn torque<P: Plant<Dof = D>>(
        &mut self,
        model: &P,
        period: f64,
        q: &JointVector<D>,
        v: &JointVector<D>,
        r: &ReferenceSample<D>,
        tau: &mut JointVector<D>,
    );
}

/// A baseline controller: a [`BaselineLaw`] with its velocity source, on
/// the model `P` of the arm (the two-link arm or a chain).
#[derive(Debug, Clone)]
pub struct Baseline<L, P: Plant = TwoLinkArm>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    law: L,
    initial: L,
    model: P,
    period: f64,
    velocity: VelocityEstimator<P::Dof>,
    hold: HoldLast<P::Dof>,
    /// Workspace: the velocity and the law's torque of this sample.
    v: JointVector<P::Dof>,
    tau: JointVector<P::Dof>,
}

impl<L: BaselineLaw<P::Dof>, P: Plant> Baseline<L, P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    fn build(law: L, model: P, period: f64) -> Result<Self> {
        require_positive("control_period", period)?;
        let n = model.dof();
        Ok(Self {
            velocity: VelocityEstimator::new(n, law.velocity_choice(), period)?,
            initial: law.clone(),
            law,
            model,
            period,
            hold: HoldLast::new(n),
            v: joint_zeros(n),
            tau: joint_zeros(n),
        })
    }
}

impl<L: BaselineLaw<P::Dof>, P: Plant> Controller<P::Dof> for Baseline<L, P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    fn name(&self) -> &'static str {
        L::NAME
    }
    fn period(&self) -> f64 {
        self.period
    }
    fn update(
        &mut self,
        t: f64,
        m: &Measurement<P::Dof>,
        r: &ReferenceSample<P::Dof>,
    ) -> ControlOutput<P::Dof> {
        let mut out = ControlOutput::zeros(self.model.dof());
        self.update_into(t, m, r, &mut out);
        out
    }
    fn update_into(
        &mut self,
        _t: f64,
        m: &Measurement<P::Dof>,
        r: &ReferenceSample<P::Dof>,
        out: &mut ControlOutput<P::Dof>,
    ) {
        if !HoldLast::usable(m) {
            out.set_torque_only(self.hold.hold());
            return;
        }
        self.velocity.velocity_into(m, &mut self.v);
        self.law
            .torque(&self.model, self.period, &m.q, &self.v, r, &mut self.tau);
        self.hold.pass_into(&self.tau, &mut out.tau);
        assign_some(&mut out.velocity_estimate, &self.v);
        out.friction_estimate = None;
    }
    fn torque_held(&self) -> bool {
        self.hold.held()
    }
    fn reset(&mut self) {
        self.law.clone_from(&self.initial);
        self.velocity.reset();
        self.hold.reset();
    }
    fn clone_box(&self) -> Box<dyn Controller<P::Dof>> {
        Box::new(self.clone())
    }
}

/// PD gains per joint (a number for every joint or one per joint); a gain
/// not given takes the fair tuning for the controller's model (see
/// [`PdGains::resolved`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PdGains {
    /// Proportional gains (N m/rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kp: Option<PerJoint>,
    /// Derivative gains (N m s/rad).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kd: Option<PerJoint>,
    /// Velocity source.
    pub velocity: VelocityChoice,
}

/// `scale` times each joint's [`home_joint_inertias`].
fn inertia_scaled<P: Plant>(model: &P, scale: f64) -> PerJoint
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    PerJoint::each(
        home_joint_inertias(model)
            .iter()
            .map(|m| m * scale)
            .collect::<Vec<_>>(),
    )
}

impl PdGains {
    /// These gains, each one not given set to the fair tuning of
    /// docs/METRICS.md for `model`: kp_i = m_i omega_n^2 and
    /// kd_i = m_i 2 zeta omega_n with omega_n^2 = 1000 1/s^2,
    /// 2 zeta omega_n = 70 1/s and m = [`home_joint_inertias`] (for the
    /// paper arm kp = (653, 175) N m/rad, kd = (45.7, 12.2) N m s/rad).
    pub fn resolved<P: Plant>(&self, model: &P) -> Self
    where
        DefaultAllocator: JointStorage<P::Dof>,
    {
        Self {
            kp: Some(
                self.kp
                    .clone()
                    .unwrap_or_else(|| inertia_scaled(model, 1000.0)),
            ),
            kd: Some(
                self.kd
                    .clone()
                    .unwrap_or_else(|| inertia_scaled(model, 70.0)),
            ),
            velocity: self.velocity,
        }
    }
}

/// PD with gravity compensation on a nominal model:
/// tau = Kp (q_d - q) + Kd (v_d - v) + G0(q).
#[derive(Debug, Clone, PartialEq)]
pub struct PdLaw<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    kp: JointVector<D>,
    kd: JointVector<D>,
    velocity: VelocityChoice,
}

impl<D: JointDim> BaselineLaw<D> for PdLaw<D>
where
    DefaultAllocator: JointStorage<D>,
{
    const NAME: &'static str = "pd";
    fn velocity_choice(&self) -> VelocityChoice {
        self.velocity
    }
    fn torque<P: Plant<Dof = D>>(
        &mut self,
        model: &P,
        _period: f64,
        q: &JointVector<D>,
        v: &JointVector<D>,
        r: &ReferenceSample<D>,
        tau: &mut JointVector<D>,
    ) {
        // Kp (q_d - q) + Kd (v_d - v) + G(q), summed in that order.
        model.gravity_into(q, tau);
        for i in 0..tau.len() {
            tau[i] += self.kp[i] * (r.q[i] - q[i]) + self.kd[i] * (r.v[i] - v[i]);
        }
    }
}

/// PD with gravity compensation.
pub type PdController<P = TwoLinkArm> = Baseline<PdLaw<<P as JointSpace>::Dof>, P>;

impl<P: Plant> Baseline<PdLaw<P::Dof>, P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// The gains [`PdGains::resolved`] for `model`; validates them (one
    /// per joint, >= 0) and the period (> 0).
    pub fn new(g: PdGains, model: P, period: f64) -> Result<Self> {
        let g = g.resolved(&model);
        let n = model.dof();
        let law = PdLaw {
            kp: gains(g.kp.as_ref().expect("resolved"), n, "kp")?,
            kd: gains(g.kd.as_ref().expect("resolved"), n, "kd")?,
            velocity: g.velocity,
        };
        Self::build(law, model, period)
    }
}

/// PID with gravity compensation and conditional-integration anti-windup;
/// a gain not given takes the fair tuning for the controller's model (see
/// [`PidGains::resolved`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// N m/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kp: Option<PerJoint>,
    /// N m/(rad s).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ki: Option<PerJoint>,
    /// N m s/rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kd: Option<PerJoint>,
    /// The limit the anti-windup respects (N m; inf = none).
    pub torque_limit: PerJoint,
    /// Velocity source.
    pub velocity: VelocityChoice,
}

impl Default for PidGains {
    /// The fair gains for the model ([`PidGains::resolved`]), no limit, the
    /// velocity source chosen automatically.
    fn default() -> Self {
        Self {
            kp: None,
            ki: None,
            kd: None,
            torque_limit: PerJoint::all(f64::INFINITY),
            velocity: VelocityChoice::Auto,
        }
    }
}

impl PidGains {
    /// These gains, each one not given set for `model`: kp and kd as in
    /// [`PdGains::resolved`], m_i (omega_n^2, 2 zeta omega_n) with
    /// m = [`home_joint_inertias`], and ki_i = m_i omega_n^2 omega_n / 100
    /// (integral time 100/omega_n = 3.2 s: slow enough to keep the PD's
    /// phase margin; 10/omega_n made the loop oscillate with an RMS error
    /// ten times the PD's).
    pub fn resolved<P: Plant>(&self, model: &P) -> Self
    where
        DefaultAllocator: JointStorage<P::Dof>,
    {
        let wn = 1000f64.sqrt();
        let ki = PerJoint::each(
            home_joint_inertias(model)
                .iter()
                .map(|m| m * 1000.0 * wn / 100.0)
                .collect::<Vec<_>>(),
        );
        Self {
            kp: Some(
                self.kp
                    .clone()
                    .unwrap_or_else(|| inertia_scaled(model, 1000.0)),
            ),
            ki: Some(self.ki.clone().unwrap_or(ki)),
            kd: Some(
                self.kd
                    .clone()
                    .unwrap_or_else(|| inertia_scaled(model, 70.0)),
            ),
            ..self.clone()
        }
    }
}

/// tau = Kp e + Ki integral(e) + Kd (v_d - v) + G(q); the integral stops while
/// the torque is saturated and the error would push it further.
#[derive(Debug, Clone, PartialEq)]
pub struct PidLaw<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    kp: JointVector<D>,
    ki: JointVector<D>,
    kd: JointVector<D>,
    torque_limit: JointVector<D>,
    velocity: VelocityChoice,
    integral: JointVector<D>,
}

impl<D: JointDim> BaselineLaw<D> for PidLaw<D>
where
    DefaultAllocator: JointStorage<D>,
{
    const NAME: &'static str = "pid";
    fn velocity_choice(&self) -> VelocityChoice {
        self.velocity
    }
    fn torque<P: Plant<Dof = D>>(
        &mut self,
        model: &P,
        period: f64,
        q: &JointVector<D>,
        v: &JointVector<D>,
        r: &ReferenceSample<D>,
        tau: &mut JointVector<D>,
    ) {
        model.gravity_into(q, tau);
        for i in 0..tau.len() {
            let (e, de) = (r.q[i] - q[i], r.v[i] - v[i]);
            let unsaturated =
                tau[i] + (self.kp[i] * e + self.ki[i] * self.integral[i] + self.kd[i] * de);
            let sat = saturate(unsaturated, self.torque_limit[i]);
            // Conditional integration: not while saturated in the error's direction.
            let saturated = sat != unsaturated && e * unsaturated > 0.0;
            if !saturated && e.is_finite() {
                self.integral[i] += e * period;
            }
            tau[i] = sat;
        }
    }
}

/// PID with gravity compensation and anti-windup.
pub type PidController<P = TwoLinkArm> = Baseline<PidLaw<<P as JointSpace>::Dof>, P>;

impl<P: Plant> Baseline<PidLaw<P::Dof>, P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// The gains [`PidGains::resolved`] for `model`; validates them (one
    /// per joint, >= 0) and the limit.
    pub fn new(g: PidGains, model: P, period: f64) -> Result<Self> {
        let g = g.resolved(&model);
        let n = model.dof();
        let law = PidLaw {
            kp: gains(g.kp.as_ref().expect("resolved"), n, "kp")?,
            ki: gains(g.ki.as_ref().expect("resolved"), n, "ki")?,
            kd: gains(g.kd.as_ref().expect("resolved"), n, "kd")?,
            torque_limit: torque_limits(&g.torque_limit, n)?,
            velocity: g.velocity,
            integral: joint_zeros(n),
        };
        Self::build(law, model, period)
    }
}

/// Computed torque on the nominal model, no friction compensation.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CtcGains {
    /// omega_n^2 (1/s^2).
    pub kp: f64,
    /// 2 zeta omega_n (1/s).
    pub kd: f64,
    /// N m; inf = none.
    pub torque_limit: PerJoint,
    /// Velocity source.
    pub velocity: VelocityChoice,
}

impl Default for CtcGains {
    /// kp = alpha1 k2 = 1000, kd = alpha1 + k2 = 70: the paper's linear error dynamics.
    fn default() -> Self {
        Self {
            kp: 1000.0,
            kd: 70.0,
            torque_limit: PerJoint::all(f64::INFINITY),
            velocity: VelocityChoice::Auto,
        }
    }
}

/// tau = M(q) (a_d + kd (v_d - v) + kp e) + C(q, v) v + G(q).
#[derive(Debug, Clone, PartialEq)]
pub struct CtcLaw<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    kp: f64,
    kd: f64,
    torque_limit: JointVector<D>,
    velocity: VelocityChoice,
    /// Workspace: the commanded acceleration.
    acceleration: JointVector<D>,
}

impl<D: JointDim> BaselineLaw<D> for CtcLaw<D>
where
    DefaultAllocator: JointStorage<D>,
{
    const NAME: &'static str = "ctc";
    fn velocity_choice(&self) -> VelocityChoice {
        self.velocity
    }
    fn torque<P: Plant<Dof = D>>(
        &mut self,
        model: &P,
        _period: f64,
        q: &JointVector<D>,
        v: &JointVector<D>,
        r: &ReferenceSample<D>,
        tau: &mut JointVector<D>,
    ) {
        // a = a_d + kd (v_d - v) + kp (q_d - q), summed in that order.
        let a = &mut self.acceleration;
        for i in 0..a.len() {
            a[i] = r.a[i] + (r.v[i] - v[i]) * self.kd + (r.q[i] - q[i]) * self.kp;
        }
        model.inverse_dynamics_into(q, v, a, tau);
        clamp_in_place(tau, &self.torque_limit);
    }
}

/// Computed torque.
pub type ComputedTorque<P = TwoLinkArm> = Baseline<CtcLaw<<P as JointSpace>::Dof>, P>;

impl<P: Plant> Baseline<CtcLaw<P::Dof>, P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// Validates gains >= 0 and the limit.
    pub fn new(g: CtcGains, model: P, period: f64) -> Result<Self> {
        require_nonnegative("kp", g.kp)?;
        require_nonnegative("kd", g.kd)?;
        let law = CtcLaw {
            kp: g.kp,
            kd: g.kd,
            torque_limit: torque_limits(&g.torque_limit, model.dof())?,
            velocity: g.velocity,
            acceleration: joint_zeros(model.dof()),
        };
        Self::build(law, model, period)
    }
}

/// Classical sliding mode with a boundary layer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SmcGains {
    /// Surface slope lambda (1/s).
    pub lambda: f64,
    /// Linear reaching gain k (1/s).
    pub k: f64,
    /// Switching torque K (N m), above the friction bound.
    pub switching: f64,
    /// Boundary layer phi (rad/s).
    pub boundary: f64,
    /// N m; inf = none.
    pub torque_limit: PerJoint,
    /// Velocity source.
    pub velocity: VelocityChoice,
}

impl Default for SmcGains {
    /// lambda = 20, k = 50 (lambda k = 1000, lambda + k = 70: the paper's linear
    /// dynamics); K = 2 N m > fs + mu2 x 1 rad/s = 1.9 N m; phi = 0.05 rad/s.
    fn default() -> Self {
        Self {
            lambda: 20.0,
            k: 50.0,
            switching: 2.0,
            boundary: 0.05,
            torque_limit: PerJoint::all(f64::INFINITY),
            velocity: VelocityChoice::Auto,
        }
    }
}

/// s = (v_d - v) + lambda e;
/// tau = M(q) (a_d + lambda (v_d - v) + k s) + C v + G + K sat(s / phi).
#[derive(Debug, Clone, PartialEq)]
pub struct SmcLaw<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    lambda: f64,
    k: f64,
    switching: f64,
    boundary: f64,
    torque_limit: JointVector<D>,
    velocity: VelocityChoice,
    /// Workspace: the surface s and the commanded acceleration.
    surface: JointVector<D>,
    acceleration: JointVector<D>,
}

impl<D: JointDim> BaselineLaw<D> for SmcLaw<D>
where
    DefaultAllocator: JointStorage<D>,
{
    const NAME: &'static str = "smc";
    fn velocity_choice(&self) -> VelocityChoice {
        self.velocity
    }
    fn torque<P: Plant<Dof = D>>(
        &mut self,
        model: &P,
        _period: f64,
        q: &JointVector<D>,
        v: &JointVector<D>,
        r: &ReferenceSample<D>,
        tau: &mut JointVector<D>,
    ) {
        let (s, a) = (&mut self.surface, &mut self.acceleration);
        for i in 0..s.len() {
            let de = r.v[i] - v[i];
            s[i] = de + (r.q[i] - q[i]) * self.lambda;
            a[i] = r.a[i] + de * self.lambda + s[i] * self.k;
        }
        model.inverse_dynamics_into(q, v, a, tau);
        for i in 0..tau.len() {
            tau[i] += self.switching * saturate(s[i] / self.boundary, 1.0);
        }
        clamp_in_place(tau, &self.torque_limit);
    }
}

/// Classical sliding mode with a boundary layer.
pub type SlidingMode<P = TwoLinkArm> = Baseline<SmcLaw<<P as JointSpace>::Dof>, P>;

impl<P: Plant> Baseline<SmcLaw<P::Dof>, P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// Validates.
    pub fn new(g: SmcGains, model: P, period: f64) -> Result<Self> {
        require_nonnegative("lambda", g.lambda)?;
        require_nonnegative("k", g.k)?;
        require_nonnegative("switching", g.switching)?;
        require_positive("boundary", g.boundary)?;
        let law = SmcLaw {
            lambda: g.lambda,
            k: g.k,
            switching: g.switching,
            boundary: g.boundary,
            torque_limit: torque_limits(&g.torque_limit, model.dof())?,
            velocity: g.velocity,
            surface: joint_zeros(model.dof()),
            acceleration: joint_zeros(model.dof()),
        };
        Self::build(law, model, period)
    }
}

/// The textbook adaptive fuzzy sliding-mode controller (NOTES, "The
/// ancestor controller").
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AfsmcGains {
    /// Lambda (1/s): 10.
    pub lambda: f64,
    /// A (N m s/rad): 150.
    pub a: f64,
    /// Nominal model scale (M0 = scale M, C0 = scale C, G0 = scale G): 0.5.
    pub model_scale: f64,
    /// Initial fuzzy weights: 0.1.
    pub initial_weight: f64,
    /// Adaptation rate of theta' = rate s xi(s): 1.
    pub adaptation_rate: f64,
    /// N m; inf = none.
    pub torque_limit: PerJoint,
    /// Velocity source.
    pub velocity: VelocityChoice,
}

impl Default for AfsmcGains {
    /// The textbook's values.
    fn default() -> Self {
        Self {
            lambda: 10.0,
            a: 150.0,
            model_scale: 0.5,
            initial_weight: 0.1,
            adaptation_rate: 1.0,
            torque_limit: PerJoint::all(f64::INFINITY),
            velocity: VelocityChoice::Auto,
        }
    }
}

/// With e = q - q_d (the textbook's sign), s = e' + Lambda e,
/// qr' = v_d - Lambda e, qr'' = a_d - Lambda e';
/// tau = M0 qr'' + C0 qr' + G0 - A s - K, K_i = theta_i^T xi(s_i),
/// xi = mu / (sum mu + 0.001) over the five sets of Eq. 44, theta_i' = s_i xi(s_i).
#[derive(Debug, Clone, PartialEq)]
pub struct AfsmcLaw<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    lambda: f64,
    a: f64,
    model_scale: f64,
    adaptation_rate: f64,
    torque_limit: JointVector<D>,
    velocity: VelocityChoice,
    theta: OVector<[f64; 5], D>,
    /// Workspace: s, qr', qr'', the model terms and a product.
    surface: JointVector<D>,
    qr_v: JointVector<D>,
    qr_a: JointVector<D>,
    terms: TermsBuffer<D>,
    product: JointVector<D>,
}

/// The normalised memberships of s in the five sets of Eq. 44.
fn afsmc_xi(s: f64) -> [f64; 5] {
    use std::f64::consts::PI;
    let centres = [-PI / 6.0, -PI / 12.0, 0.0, PI / 12.0, PI / 6.0];
    let w = PI / 24.0;
    let mut mu = [0.0; 5];
    for (m, c) in mu.iter_mut().zip(centres) {
        *m = (-((s - c) / w).powi(2)).exp();
    }
    let sum: f64 = mu.iter().sum::<f64>() + 0.001;
    mu.map(|m| m / sum)
}

impl<D: JointDim> BaselineLaw<D> for AfsmcLaw<D>
where
    DefaultAllocator: JointStorage<D>,
{
    const NAME: &'static str = "afsmc";
    fn velocity_choice(&self) -> VelocityChoice {
        self.velocity
    }
    fn torque<P: Plant<Dof = D>>(
        &mut self,
        model: &P,
        period: f64,
        q: &JointVector<D>,
        v: &JointVector<D>,
        r: &ReferenceSample<D>,
        tau: &mut JointVector<D>,
    ) {
        let s = &mut self.surface;
        for i in 0..s.len() {
            let e = q[i] - r.q[i];
            let de = v[i] - r.v[i];
            s[i] = de + e * self.lambda;
            self.qr_v[i] = r.v[i] - e * self.lambda;
            self.qr_a[i] = r.a[i] - de * self.lambda;
        }
        // tau = (M qr'' + C qr' + G) scale - A s, summed in that order.
        model.terms_into(q, v, &mut self.terms);
        self.terms.m.mul_to(&self.qr_a, tau);
        self.terms.c.mul_to(&self.qr_v, &mut self.product);
        for i in 0..tau.len() {
            tau[i] =
                (tau[i] + self.product[i] + self.terms.g[i]) * self.model_scale - s[i] * self.a;
        }
        for i in 0..tau.len() {
            let xi = afsmc_xi(s[i]);
            tau[i] -= self.theta[i]
                .iter()
                .zip(&xi)
                .map(|(t, x)| t * x)
                .sum::<f64>();
            if s[i].is_finite() {
                for (t, x) in self.theta[i].iter_mut().zip(&xi) {
                    *t += period * self.adaptation_rate * s[i] * x;
                }
            }
        }
        clamp_in_place(tau, &self.torque_limit);
    }
}

/// The textbook adaptive fuzzy sliding-mode controller.
pub type Afsmc<P = TwoLinkArm> = Baseline<AfsmcLaw<<P as JointSpace>::Dof>, P>;

impl<P: Plant> Baseline<AfsmcLaw<P::Dof>, P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// Validates.
    pub fn new(g: AfsmcGains, model: P, period: f64) -> Result<Self> {
        require_nonnegative("lambda", g.lambda)?;
        require_nonnegative("a", g.a)?;
        require_nonnegative("model_scale", g.model_scale)?;
        require_nonnegative("adaptation_rate", g.adaptation_rate)?;
        crate::error::require_finite("initial_weight", g.initial_weight)?;
        let n = model.dof();
        let law = AfsmcLaw {
            lambda: g.lambda,
            a: g.a,
            model_scale: g.model_scale,
            adaptation_rate: g.adaptation_rate,
            torque_limit: torque_limits(&g.torque_limit, n)?,
            velocity: g.velocity,
            theta: OVector::from_element_generic(n, U1, [g.initial_weight; 5]),
            surface: joint_zeros(n),
            qr_v: joint_zeros(n),
            qr_a: joint_zeros(n),
            terms: TermsBuffer::new(n),
            product: joint_zeros(n),
        };
        Self::build(law, model, period)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::PhysicalParameters;
    use crate::Vector2;

    #[test]
    fn fair_gains_follow_the_model() {
        // The paper arm: M(0) = [12.7, 6.4; 6.4, 3.4], det 2.22 in decimal
        // arithmetic (the constant the gains once had typed in), within
        // 4e-15 of the floating-point evaluation used now.
        let paper = TwoLinkArm::paper();
        let h = home_joint_inertias(&paper);
        let (m1, m2) = (h[0], h[1]);
        assert!((m1 / (2.22 / 3.4) - 1.0).abs() < 5e-15, "{m1}");
        assert!((m2 / (2.22 / 12.7) - 1.0).abs() < 5e-15, "{m2}");
        let inv = paper.mass_matrix(&Vector2::zeros()).try_inverse().unwrap();
        assert!((m1 * inv[(0, 0)] - 1.0).abs() < 1e-14);
        assert!((m2 * inv[(1, 1)] - 1.0).abs() < 1e-14);
        let g = PdGains::default().resolved(&paper);
        assert_eq!(g.kp, Some(PerJoint::each([m1 * 1000.0, m2 * 1000.0])));
        assert_eq!(g.kd, Some(PerJoint::each([m1 * 70.0, m2 * 70.0])));
        // Another arm: its own M(0).
        let arm = TwoLinkArm::from_physical(&PhysicalParameters::default()).unwrap();
        let inv = arm.mass_matrix(&Vector2::zeros()).try_inverse().unwrap();
        let h = home_joint_inertias(&arm);
        let (a1, a2) = (h[0], h[1]);
        assert!((a1 * inv[(0, 0)] - 1.0).abs() < 1e-14);
        assert!((a2 * inv[(1, 1)] - 1.0).abs() < 1e-14);
        assert!(a1 != m1 && a2 != m2);
        let pid = PidGains::default().resolved(&arm);
        assert_eq!(pid.kp, Some(PerJoint::each([a1 * 1000.0, a2 * 1000.0])));
        let wn = 1000f64.sqrt();
        assert_eq!(
            pid.ki,
            Some(PerJoint::each([
                a1 * 1000.0 * wn / 100.0,
                a2 * 1000.0 * wn / 100.0
            ]))
        );
        // Gains given are kept.
        let given = PdGains {
            kp: Some(PerJoint::each([1.0, 2.0])),
            ..PdGains::default()
        };
        assert_eq!(given.resolved(&arm).kp, Some(PerJoint::each([1.0, 2.0])));
        assert_eq!(
            given.resolved(&arm).kd,
            Some(PerJoint::each([a1 * 70.0, a2 * 70.0]))
        );
    }
}
