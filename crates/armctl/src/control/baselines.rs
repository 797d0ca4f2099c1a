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

use super::{ControlOutput, Controller, HoldLast, Measurement, ReferenceSample};
use crate::error::{require_nonnegative, require_positive, Result};
use crate::estimation::{Asmo, AsmoParameters};
use crate::plant::{Plant, TwoLinkArm};
use crate::shaping::saturate;
use crate::Vector2;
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
pub struct VelocityEstimator {
    choice: VelocityChoice,
    observer: Asmo,
    last_q: Option<Vector2>,
    period: f64,
}

impl VelocityEstimator {
    /// For a control period (s).
    pub fn new(choice: VelocityChoice, period: f64) -> Result<Self> {
        Ok(Self {
            choice,
            observer: Asmo::new(common_observer(), period)?,
            last_q: None,
            period,
        })
    }

    /// The velocity used at this sample (rad/s).
    pub fn velocity(&mut self, m: &Measurement) -> Vector2 {
        let diff = self
            .last_q
            .map(|p| (m.q - p) / self.period)
            .unwrap_or_else(Vector2::zeros);
        self.last_q = Some(m.q);
        match (self.choice, m.v) {
            (VelocityChoice::Auto | VelocityChoice::Measured, Some(v)) => v,
            (VelocityChoice::Difference | VelocityChoice::Auto, _) => diff,
            // The observer runs only when its estimate is used.
            (VelocityChoice::Observer | VelocityChoice::Measured, _) => {
                self.observer.update(&m.q).0
            }
        }
    }

    /// Forgets everything.
    pub fn reset(&mut self) {
        self.observer.reset();
        self.last_q = None;
    }
}

/// The inertia each joint sees at the home configuration q = 0 with the
/// other joint free, m_i = 1 / (M(0)^-1)_ii = det M(0) / M_jj(0) (kg m^2;
/// j the other joint), of the controller's model: the scale of the PD and
/// PID fair gains (docs/METRICS.md). The smaller of the two sets the
/// stability limit of independent joint gains.
pub fn home_joint_inertias(model: &TwoLinkArm) -> [f64; 2] {
    let m = model.mass_matrix(&Vector2::zeros());
    let det = m[(0, 0)] * m[(1, 1)] - m[(0, 1)] * m[(1, 0)];
    [det / m[(1, 1)], det / m[(0, 0)]]
}

fn clamp2(tau: Vector2, limit: &[f64; 2]) -> Vector2 {
    Vector2::new(saturate(tau[0], limit[0]), saturate(tau[1], limit[1]))
}

fn check_limit(limit: &[f64; 2]) -> Result<()> {
    for (i, l) in limit.iter().enumerate() {
        if l.is_nan() || *l <= 0.0 {
            return Err(crate::Error::invalid(
                format!("torque_limit[{i}]"),
                l,
                "must be > 0 (or inf)",
            ));
        }
    }
    Ok(())
}

/// What differs between the baseline controllers: the law and its state.
/// Everything else (the velocity source, the hold on non-finite input,
/// `reset`, the trait) is [`Baseline`]'s, written once.
pub trait BaselineLaw: Clone + std::fmt::Debug + Send + 'static {
    /// The controller kind's name.
    const NAME: &'static str;
    /// Where the velocity comes from.
    fn velocity_choice(&self) -> VelocityChoice;
    /// The torque (N m) for measured q, velocity v and reference r, within
    /// the law's own torque limit.
    fn torque(
        &mut self,
        model: &TwoLinkArm,
        period: f64,
        q: &Vector2,
        v: &Vector2,
        r: &ReferenceSample,
    ) -> Vector2;
}

/// A baseline controller: a [`BaselineLaw`] with its velocity source.
#[derive(Debug, Clone)]
pub struct Baseline<L: BaselineLaw> {
    law: L,
    initial: L,
    model: TwoLinkArm,
    period: f64,
    velocity: VelocityEstimator,
    hold: HoldLast,
}

impl<L: BaselineLaw> Baseline<L> {
    fn build(law: L, model: TwoLinkArm, period: f64) -> Result<Self> {
        require_positive("control_period", period)?;
        Ok(Self {
            velocity: VelocityEstimator::new(law.velocity_choice(), period)?,
            initial: law.clone(),
            law,
            model,
            period,
            hold: HoldLast::default(),
        })
    }
}

impl<L: BaselineLaw> Controller for Baseline<L> {
    fn name(&self) -> &'static str {
        L::NAME
    }
    fn period(&self) -> f64 {
        self.period
    }
    fn update(&mut self, _t: f64, m: &Measurement, r: &ReferenceSample) -> ControlOutput {
        if !HoldLast::usable(m) {
            return ControlOutput::torque(self.hold.last());
        }
        let v = self.velocity.velocity(m);
        let tau = self.law.torque(&self.model, self.period, &m.q, &v, r);
        ControlOutput {
            velocity_estimate: Some(v),
            ..ControlOutput::torque(self.hold.pass(tau))
        }
    }
    fn reset(&mut self) {
        self.law = self.initial.clone();
        self.velocity.reset();
        self.hold.reset();
    }
    fn clone_box(&self) -> Box<dyn Controller> {
        Box::new(self.clone())
    }
}

/// PD gains per joint; a gain not given takes the fair tuning for the
/// controller's model (see [`PdGains::resolved`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
pub struct PdGains {
    /// Proportional gains (N m/rad).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::joints::exact_option"
    )]
    pub kp: Option<[f64; 2]>,
    /// Derivative gains (N m s/rad).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::joints::exact_option"
    )]
    pub kd: Option<[f64; 2]>,
    /// Velocity source.
    pub velocity: VelocityChoice,
}

impl PdGains {
    /// These gains, each one not given set to the fair tuning of
    /// docs/METRICS.md for `model`: kp_i = m_i omega_n^2 and
    /// kd_i = m_i 2 zeta omega_n with omega_n^2 = 1000 1/s^2,
    /// 2 zeta omega_n = 70 1/s and m = [`home_joint_inertias`] (for the
    /// paper arm kp = (653, 175) N m/rad, kd = (45.7, 12.2) N m s/rad).
    pub fn resolved(&self, model: &TwoLinkArm) -> Self {
        let [m1, m2] = home_joint_inertias(model);
        Self {
            kp: Some(self.kp.unwrap_or([m1 * 1000.0, m2 * 1000.0])),
            kd: Some(self.kd.unwrap_or([m1 * 70.0, m2 * 70.0])),
            velocity: self.velocity,
        }
    }
}

/// PD with gravity compensation on a nominal model:
/// tau = Kp (q_d - q) + Kd (v_d - v) + G0(q).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PdLaw {
    kp: [f64; 2],
    kd: [f64; 2],
    velocity: VelocityChoice,
}

impl BaselineLaw for PdLaw {
    const NAME: &'static str = "pd";
    fn velocity_choice(&self) -> VelocityChoice {
        self.velocity
    }
    fn torque(
        &mut self,
        model: &TwoLinkArm,
        _period: f64,
        q: &Vector2,
        v: &Vector2,
        r: &ReferenceSample,
    ) -> Vector2 {
        let (kp, kd) = (Vector2::from(self.kp), Vector2::from(self.kd));
        kp.component_mul(&(r.q - q)) + kd.component_mul(&(r.v - v)) + model.gravity(q)
    }
}

/// PD with gravity compensation.
pub type PdController = Baseline<PdLaw>;

impl PdController {
    /// The gains [`PdGains::resolved`] for `model`; validates them (>= 0)
    /// and the period (> 0).
    pub fn new(g: PdGains, model: TwoLinkArm, period: f64) -> Result<Self> {
        let g = g.resolved(&model);
        let (kp, kd) = (g.kp.unwrap_or_default(), g.kd.unwrap_or_default());
        for i in 0..2 {
            require_nonnegative(&format!("kp[{i}]"), kp[i])?;
            require_nonnegative(&format!("kd[{i}]"), kd[i])?;
        }
        let law = PdLaw {
            kp,
            kd,
            velocity: g.velocity,
        };
        Self::build(law, model, period)
    }
}

/// PID with gravity compensation and conditional-integration anti-windup;
/// a gain not given takes the fair tuning for the controller's model (see
/// [`PidGains::resolved`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidGains {
    /// N m/rad.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::joints::exact_option"
    )]
    pub kp: Option<[f64; 2]>,
    /// N m/(rad s).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::joints::exact_option"
    )]
    pub ki: Option<[f64; 2]>,
    /// N m s/rad.
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::joints::exact_option"
    )]
    pub kd: Option<[f64; 2]>,
    /// The limit the anti-windup respects (N m; inf = none).
    #[serde(deserialize_with = "crate::joints::exact")]
    pub torque_limit: [f64; 2],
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
            torque_limit: [f64::INFINITY; 2],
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
    pub fn resolved(&self, model: &TwoLinkArm) -> Self {
        let [m1, m2] = home_joint_inertias(model);
        let wn = 1000f64.sqrt();
        Self {
            kp: Some(self.kp.unwrap_or([m1 * 1000.0, m2 * 1000.0])),
            ki: Some(
                self.ki
                    .unwrap_or([m1 * 1000.0 * wn / 100.0, m2 * 1000.0 * wn / 100.0]),
            ),
            kd: Some(self.kd.unwrap_or([m1 * 70.0, m2 * 70.0])),
            ..*self
        }
    }
}

/// tau = Kp e + Ki integral(e) + Kd (v_d - v) + G(q); the integral stops while
/// the torque is saturated and the error would push it further.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PidLaw {
    kp: [f64; 2],
    ki: [f64; 2],
    kd: [f64; 2],
    torque_limit: [f64; 2],
    velocity: VelocityChoice,
    integral: Vector2,
}

impl BaselineLaw for PidLaw {
    const NAME: &'static str = "pid";
    fn velocity_choice(&self) -> VelocityChoice {
        self.velocity
    }
    fn torque(
        &mut self,
        model: &TwoLinkArm,
        period: f64,
        q: &Vector2,
        v: &Vector2,
        r: &ReferenceSample,
    ) -> Vector2 {
        let e = r.q - q;
        let de = r.v - v;
        let mut tau = model.gravity(q);
        for i in 0..2 {
            tau[i] += self.kp[i] * e[i] + self.ki[i] * self.integral[i] + self.kd[i] * de[i];
        }
        let sat = clamp2(tau, &self.torque_limit);
        for i in 0..2 {
            // Conditional integration: not while saturated in the error's direction.
            let saturated = sat[i] != tau[i] && e[i] * tau[i] > 0.0;
            if !saturated && e[i].is_finite() {
                self.integral[i] += e[i] * period;
            }
        }
        sat
    }
}

/// PID with gravity compensation and anti-windup.
pub type PidController = Baseline<PidLaw>;

impl PidController {
    /// The gains [`PidGains::resolved`] for `model`; validates them (>= 0)
    /// and the limit.
    pub fn new(g: PidGains, model: TwoLinkArm, period: f64) -> Result<Self> {
        let g = g.resolved(&model);
        let (kp, ki, kd) = (
            g.kp.unwrap_or_default(),
            g.ki.unwrap_or_default(),
            g.kd.unwrap_or_default(),
        );
        for i in 0..2 {
            require_nonnegative(&format!("kp[{i}]"), kp[i])?;
            require_nonnegative(&format!("ki[{i}]"), ki[i])?;
            require_nonnegative(&format!("kd[{i}]"), kd[i])?;
        }
        check_limit(&g.torque_limit)?;
        let law = PidLaw {
            kp,
            ki,
            kd,
            torque_limit: g.torque_limit,
            velocity: g.velocity,
            integral: Vector2::zeros(),
        };
        Self::build(law, model, period)
    }
}

/// Computed torque on the nominal model, no friction compensation.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CtcGains {
    /// omega_n^2 (1/s^2).
    pub kp: f64,
    /// 2 zeta omega_n (1/s).
    pub kd: f64,
    /// N m; inf = none.
    #[serde(deserialize_with = "crate::joints::exact")]
    pub torque_limit: [f64; 2],
    /// Velocity source.
    pub velocity: VelocityChoice,
}

impl Default for CtcGains {
    /// kp = alpha1 k2 = 1000, kd = alpha1 + k2 = 70: the paper's linear error dynamics.
    fn default() -> Self {
        Self {
            kp: 1000.0,
            kd: 70.0,
            torque_limit: [f64::INFINITY; 2],
            velocity: VelocityChoice::Auto,
        }
    }
}

/// tau = M(q) (a_d + kd (v_d - v) + kp e) + C(q, v) v + G(q).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CtcLaw {
    g: CtcGains,
}

impl BaselineLaw for CtcLaw {
    const NAME: &'static str = "ctc";
    fn velocity_choice(&self) -> VelocityChoice {
        self.g.velocity
    }
    fn torque(
        &mut self,
        model: &TwoLinkArm,
        _period: f64,
        q: &Vector2,
        v: &Vector2,
        r: &ReferenceSample,
    ) -> Vector2 {
        let a = r.a + (r.v - v) * self.g.kd + (r.q - q) * self.g.kp;
        clamp2(model.inverse_dynamics(q, v, &a), &self.g.torque_limit)
    }
}

/// Computed torque.
pub type ComputedTorque = Baseline<CtcLaw>;

impl ComputedTorque {
    /// Validates gains >= 0 and the limit.
    pub fn new(g: CtcGains, model: TwoLinkArm, period: f64) -> Result<Self> {
        require_nonnegative("kp", g.kp)?;
        require_nonnegative("kd", g.kd)?;
        check_limit(&g.torque_limit)?;
        Self::build(CtcLaw { g }, model, period)
    }
}

/// Classical sliding mode with a boundary layer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
    #[serde(deserialize_with = "crate::joints::exact")]
    pub torque_limit: [f64; 2],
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
            torque_limit: [f64::INFINITY; 2],
            velocity: VelocityChoice::Auto,
        }
    }
}

/// s = (v_d - v) + lambda e;
/// tau = M(q) (a_d + lambda (v_d - v) + k s) + C v + G + K sat(s / phi).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SmcLaw {
    g: SmcGains,
}

impl BaselineLaw for SmcLaw {
    const NAME: &'static str = "smc";
    fn velocity_choice(&self) -> VelocityChoice {
        self.g.velocity
    }
    fn torque(
        &mut self,
        model: &TwoLinkArm,
        _period: f64,
        q: &Vector2,
        v: &Vector2,
        r: &ReferenceSample,
    ) -> Vector2 {
        let de = r.v - v;
        let s = de + (r.q - q) * self.g.lambda;
        let a = r.a + de * self.g.lambda + s * self.g.k;
        let mut tau = model.inverse_dynamics(q, v, &a);
        for i in 0..2 {
            tau[i] += self.g.switching * saturate(s[i] / self.g.boundary, 1.0);
        }
        clamp2(tau, &self.g.torque_limit)
    }
}

/// Classical sliding mode with a boundary layer.
pub type SlidingMode = Baseline<SmcLaw>;

impl SlidingMode {
    /// Validates.
    pub fn new(g: SmcGains, model: TwoLinkArm, period: f64) -> Result<Self> {
        require_nonnegative("lambda", g.lambda)?;
        require_nonnegative("k", g.k)?;
        require_nonnegative("switching", g.switching)?;
        require_positive("boundary", g.boundary)?;
        check_limit(&g.torque_limit)?;
        Self::build(SmcLaw { g }, model, period)
    }
}

/// The textbook adaptive fuzzy sliding-mode controller (NOTES, "The
/// ancestor controller").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
    #[serde(deserialize_with = "crate::joints::exact")]
    pub torque_limit: [f64; 2],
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
            torque_limit: [f64::INFINITY; 2],
            velocity: VelocityChoice::Auto,
        }
    }
}

/// With e = q - q_d (the textbook's sign), s = e' + Lambda e,
/// qr' = v_d - Lambda e, qr'' = a_d - Lambda e';
/// tau = M0 qr'' + C0 qr' + G0 - A s - K, K_i = theta_i^T xi(s_i),
/// xi = mu / (sum mu + 0.001) over the five sets of Eq. 44, theta_i' = s_i xi(s_i).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AfsmcLaw {
    g: AfsmcGains,
    theta: [[f64; 5]; 2],
}

impl AfsmcLaw {
    fn xi(s: f64) -> [f64; 5] {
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
}

impl BaselineLaw for AfsmcLaw {
    const NAME: &'static str = "afsmc";
    fn velocity_choice(&self) -> VelocityChoice {
        self.g.velocity
    }
    fn torque(
        &mut self,
        model: &TwoLinkArm,
        period: f64,
        q: &Vector2,
        v: &Vector2,
        r: &ReferenceSample,
    ) -> Vector2 {
        let e = q - r.q;
        let de = v - r.v;
        let s = de + e * self.g.lambda;
        let qr_v = r.v - e * self.g.lambda;
        let qr_a = r.a - de * self.g.lambda;
        let (m, c, g) = model.terms(q, v);
        let mut tau = (m * qr_a + c * qr_v + g) * self.g.model_scale - s * self.g.a;
        for i in 0..2 {
            let xi = Self::xi(s[i]);
            tau[i] -= self.theta[i]
                .iter()
                .zip(&xi)
                .map(|(t, x)| t * x)
                .sum::<f64>();
            if s[i].is_finite() {
                for (t, x) in self.theta[i].iter_mut().zip(&xi) {
                    *t += period * self.g.adaptation_rate * s[i] * x;
                }
            }
        }
        clamp2(tau, &self.g.torque_limit)
    }
}

/// The textbook adaptive fuzzy sliding-mode controller.
pub type Afsmc = Baseline<AfsmcLaw>;

impl Afsmc {
    /// Validates.
    pub fn new(g: AfsmcGains, model: TwoLinkArm, period: f64) -> Result<Self> {
        require_nonnegative("lambda", g.lambda)?;
        require_nonnegative("a", g.a)?;
        require_nonnegative("model_scale", g.model_scale)?;
        require_nonnegative("adaptation_rate", g.adaptation_rate)?;
        crate::error::require_finite("initial_weight", g.initial_weight)?;
        check_limit(&g.torque_limit)?;
        Self::build(
            AfsmcLaw {
                g,
                theta: [[g.initial_weight; 5]; 2],
            },
            model,
            period,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::PhysicalParameters;

    #[test]
    fn fair_gains_follow_the_model() {
        // The paper arm: M(0) = [12.7, 6.4; 6.4, 3.4], det 2.22 in decimal
        // arithmetic (the constant the gains once had typed in), within
        // 4e-15 of the floating-point evaluation used now.
        let paper = TwoLinkArm::paper();
        let [m1, m2] = home_joint_inertias(&paper);
        assert!((m1 / (2.22 / 3.4) - 1.0).abs() < 5e-15, "{m1}");
        assert!((m2 / (2.22 / 12.7) - 1.0).abs() < 5e-15, "{m2}");
        let inv = paper.mass_matrix(&Vector2::zeros()).try_inverse().unwrap();
        assert!((m1 * inv[(0, 0)] - 1.0).abs() < 1e-14);
        assert!((m2 * inv[(1, 1)] - 1.0).abs() < 1e-14);
        let g = PdGains::default().resolved(&paper);
        assert_eq!(g.kp, Some([m1 * 1000.0, m2 * 1000.0]));
        assert_eq!(g.kd, Some([m1 * 70.0, m2 * 70.0]));
        // Another arm: its own M(0).
        let arm = TwoLinkArm::from_physical(&PhysicalParameters::default()).unwrap();
        let inv = arm.mass_matrix(&Vector2::zeros()).try_inverse().unwrap();
        let [a1, a2] = home_joint_inertias(&arm);
        assert!((a1 * inv[(0, 0)] - 1.0).abs() < 1e-14);
        assert!((a2 * inv[(1, 1)] - 1.0).abs() < 1e-14);
        assert!(a1 != m1 && a2 != m2);
        let pid = PidGains::default().resolved(&arm);
        assert_eq!(pid.kp, Some([a1 * 1000.0, a2 * 1000.0]));
        let wn = 1000f64.sqrt();
        assert_eq!(
            pid.ki,
            Some([a1 * 1000.0 * wn / 100.0, a2 * 1000.0 * wn / 100.0])
        );
        // Gains given are kept.
        let given = PdGains {
            kp: Some([1.0, 2.0]),
            ..PdGains::default()
        };
        assert_eq!(given.resolved(&arm).kp, Some([1.0, 2.0]));
        assert_eq!(given.resolved(&arm).kd, Some([a1 * 70.0, a2 * 70.0]));
    }
}
