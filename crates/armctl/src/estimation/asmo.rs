//! The adaptive sliding-mode observer (ASMO, paper Eq. 14-20): Levant's
//! second-order robust exact differentiator per joint, with Han's fal in
//! place of the fractional powers (Eq. 15-16) and a gain that adapts to the
//! position error (Eq. 19-20, read by their stated intent).
//!
//! Continuous form for one joint, measured position q, gain L(t):
//!
//! ```text
//! v0  = -q1 L^(1/3) fal(z0 - q, 2/3, delta) + z1
//! v1  = -q2 L^(1/2) fal(z1 - v0, 1/2, delta) + z2
//! z0' = v0,  z1' = v1,  z2' = -q3 L fal(z2 - v1, 0, delta)
//! ```
//!
//! (the `sign` form uses |x|^p sign(x) and sign(x), Eq. 14). z0 estimates q,
//! z1 the velocity, z2 the acceleration.
//!
//! Discretisation (at the control period tau): Euler with the Taylor terms
//! of Livne & Levant (2014), z0+ = z0 + tau v0 + tau^2/2 z2, z1+ = z1 + tau v1,
//! z2+ = z2 + tau z2'. Plain Euler leaves z1 with an error of order tau
//! (chattering from the discretisation alone); the extra term makes the
//! homogeneous discrete differentiator's accuracy L tau^3, L tau^2, L tau for
//! z0, z1, z2 when |q'''| <= L.

use crate::error::{require_nonnegative, require_positive, Result};
use crate::shaping::{sig_fast, sign, Fal, Power};
use crate::{joint_zeros, JointDim, JointStorage, JointVector, U2};
use nalgebra::{Complex, Matrix3};
use nalgebra::{DefaultAllocator, OVector, U1};
use serde::{Deserialize, Serialize};

/// fal-smoothed (Eq. 15) or pure sliding-mode (Eq. 14) form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverForm {
    /// Eq. 15 with fal (linear inside |x| <= delta).
    #[default]
    Fal,
    /// Eq. 14, Levant's differentiator.
    Sign,
}

/// ASMO parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct AsmoParameters {
    /// "fal" (Eq. 15) or "sign" (Eq. 14).
    pub form: ObserverForm,
    /// q1 (Section 4: 4).
    pub q1: f64,
    /// q2 (4).
    pub q2: f64,
    /// q3 (2).
    pub q3: f64,
    /// fal's delta (0.3, the paper's one delta).
    pub delta: f64,
    /// phi: the allowed position error (1 rad).
    pub phi: f64,
    /// The small gain L, used while |z0 - q| <= phi (paper: 1).
    pub gain_small: f64,
    /// The large gain, used (plus nu) while |z0 - q| > phi (paper: 2).
    pub gain_large: f64,
    /// nu1 of Eq. 20 (not given: 1).
    pub adaptation_rate: f64,
}

impl Default for AsmoParameters {
    /// Section 4: q = (4, 4, 2), phi = 1, gains 1 and 2; delta = 0.3;
    /// nu1 = 1 (not given in the paper).
    fn default() -> Self {
        Self {
            form: ObserverForm::Fal,
            q1: 4.0,
            q2: 4.0,
            q3: 2.0,
            delta: 0.3,
            phi: 1.0,
            gain_small: 1.0,
            gain_large: 2.0,
            adaptation_rate: 1.0,
        }
    }
}

impl AsmoParameters {
    /// Validates (gains > 0, delta > 0, phi >= 0, nu1 >= 0).
    pub fn validate(&self) -> Result<()> {
        require_positive("q1", self.q1)?;
        require_positive("q2", self.q2)?;
        require_positive("q3", self.q3)?;
        require_positive("delta", self.delta)?;
        require_nonnegative("phi", self.phi)?;
        require_positive("gain_small", self.gain_small)?;
        require_positive("gain_large", self.gain_large)?;
        require_nonnegative("adaptation_rate", self.adaptation_rate)
    }

    /// The coefficients of the linear zone of the fal form at gain L:
    /// inside |x| <= delta the error e = (z0 - q, z1 - q', z2 - q'') obeys
    /// e' = A e + (0, 0, -q''') with characteristic polynomial
    /// s^3 + a0 s^2 + a0 a1 s + a0 a1 a2, a0 = q1 L^(1/3) / delta^(1/3),
    /// a1 = q2 L^(1/2) / delta^(1/2), a2 = q3 L / delta.
    pub fn linear_zone_coefficients(&self, gain: f64) -> [f64; 3] {
        [
            self.q1 * gain.cbrt() / self.delta.cbrt(),
            self.q2 * gain.sqrt() / self.delta.sqrt(),
            self.q3 * gain / self.delta,
        ]
    }

    /// The linear-zone system matrix A (see [`Self::linear_zone_coefficients`]).
    pub fn linear_zone_matrix(&self, gain: f64) -> Matrix3<f64> {
        let [a0, a1, a2] = self.linear_zone_coefficients(gain);
        Matrix3::new(-a0, 1.0, 0.0, -a1 * a0, 0.0, 1.0, -a2 * a1 * a0, 0.0, 0.0)
    }

    /// Poles of the linear zone at gain L.
    pub fn linear_zone_poles(&self, gain: f64) -> Vec<Complex<f64>> {
        self.linear_zone_matrix(gain)
            .complex_eigenvalues()
            .iter()
            .copied()
            .collect()
    }

    /// Routh-Hurwitz: all coefficients positive and a0 > a2, i.e.
    /// delta > (q3/q1)^(3/2) L.
    pub fn linear_zone_stable(&self, gain: f64) -> bool {
        let [a0, _, a2] = self.linear_zone_coefficients(gain);
        a0 > a2
    }

    /// The smallest delta for which the linear zone is Hurwitz at gain L.
    pub fn critical_delta(&self, gain: f64) -> f64 {
        (self.q3 / self.q1).powf(1.5) * gain
    }

    /// Spectral radius of the discretised linear zone at period tau (stable if < 1).
    pub fn discrete_linear_zone_radius(&self, gain: f64, tau: f64) -> f64 {
        let a = self.linear_zone_matrix(gain);
        // z0+ = z0 + tau z0' + tau^2/2 z2 ; z1+ = z1 + tau z1' ; z2+ = z2 + tau z2'.
        let mut phi = Matrix3::identity() + a * tau;
        phi[(0, 2)] += 0.5 * tau * tau;
        phi.complex_eigenvalues()
            .iter()
            .map(|c| c.norm())
            .fold(0.0, f64::max)
    }
}

/// One joint's observer state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct JointObserver {
    /// Position estimate (rad).
    pub z0: f64,
    /// Velocity estimate (rad/s).
    pub z1: f64,
    /// Acceleration estimate (rad/s^2).
    pub z2: f64,
    /// Adaptive term nu of Eq. 19-20.
    pub nu: f64,
    /// Gain L used in the last update.
    pub gain: f64,
}

/// The ASMO, one observer per joint.
#[derive(Debug, Clone, PartialEq)]
pub struct Asmo<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    params: AsmoParameters,
    period: f64,
    joints: OVector<JointObserver, D>,
    last_input: JointVector<D>,
    started: bool,
    fal: [Fal; 3],
    /// |e|^(2/3) of the sgn form with its fast form chosen once.
    two_thirds: Power,
    coefficients: OVector<[f64; 3], D>,
}

impl<D: JointDim> Asmo<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// An observer of `joints` joints run every `period` seconds.
    pub fn new(joints: D, params: AsmoParameters, period: f64) -> Result<Self> {
        params.validate()?;
        require_positive("control_period", period)?;
        Ok(Self {
            params,
            period,
            joints: OVector::from_element_generic(joints, U1, JointObserver::default()),
            last_input: joint_zeros(joints),
            started: false,
            fal: [
                Fal::new(2.0 / 3.0, params.delta),
                Fal::new(0.5, params.delta),
                Fal::new(0.0, params.delta),
            ],
            two_thirds: Power::new(2.0 / 3.0),
            coefficients: OVector::from_element_generic(joints, U1, [0.0; 3]),
        })
    }

    /// The parameters.
    pub fn parameters(&self) -> &AsmoParameters {
        &self.params
    }

    /// The joint states.
    pub fn joints(&self) -> &[JointObserver] {
        self.joints.as_slice()
    }

    /// Forgets everything; the next update starts at z0 = q, z1 = z2 = 0.
    pub fn reset(&mut self) {
        self.joints.fill(JointObserver::default());
        self.last_input.fill(0.0);
        self.started = false;
    }

    /// Velocity estimate (rad/s).
    pub fn velocity(&self) -> JointVector<D> {
        self.joints.map(|j| j.z1)
    }

    /// [`Self::velocity`] into `v`, without allocation.
    #[inline]
    pub(crate) fn velocity_into(&self, v: &mut JointVector<D>) {
        for (x, j) in v.iter_mut().zip(self.joints.iter()) {
            *x = j.z1;
        }
    }

    /// Acceleration estimate (rad/s^2).
    pub fn acceleration(&self) -> JointVector<D> {
        self.joints.map(|j| j.z2)
    }

    /// Takes the position measured now; returns the estimates for now,
    /// (velocity, acceleration), and advances the state to the next sample.
    /// A non-finite measurement leaves the state unchanged.
    pub fn update(&mut self, q: &JointVector<D>) -> (JointVector<D>, JointVector<D>) {
        let zero = joint_zeros(q.shape_generic().0);
        self.update_with_input(q, &zero)
    }

    /// As [`Self::update`], for a system q'' = a_known + d with a known part
    /// `a_known` (rad/s^2, e.g. M^-1 (tau - C v - G) from the model and the
    /// held torque): the differentiator then estimates only d, whose rate,
    /// not the closed loop's jerk, must stay below q3 L (Davila, Fridman &
    /// Levant 2005). With a_known = 0 it is Eq. 14-15. The acceleration
    /// returned is a_known + z2.
    pub fn update_with_input(
        &mut self,
        q: &JointVector<D>,
        a_known: &JointVector<D>,
    ) -> (JointVector<D>, JointVector<D>) {
        let n = q.shape_generic().0;
        let (mut velocity, mut acceleration) = (joint_zeros(n), joint_zeros(n));
        self.update_with_input_into(q, a_known, &mut velocity, &mut acceleration);
        (velocity, acceleration)
    }

    /// [`Self::update_with_input`] into `velocity` and `acceleration`
    /// (one entry per joint): no allocation (the controllers' real-time
    /// path).
    #[inline]
    pub(crate) fn update_with_input_into(
        &mut self,
        q: &JointVector<D>,
        a_known: &JointVector<D>,
        velocity: &mut JointVector<D>,
        acceleration: &mut JointVector<D>,
    ) {
        if !self.started {
            if q.iter().all(|x| x.is_finite()) {
                for i in 0..q.len() {
                    self.joints[i].z0 = q[i];
                }
                self.started = true;
            }
            self.estimates_into(None, velocity, acceleration);
            return;
        }
        if !q.iter().all(|x| x.is_finite()) || !a_known.iter().all(|x| x.is_finite()) {
            self.estimates_into(Some(&self.last_input), velocity, acceleration);
            return;
        }
        self.last_input.copy_from(a_known);
        self.estimates_into(Some(a_known), velocity, acceleration);
        // By reference: only the fields used are read (a copy of the whole
        // struct was loaded and stored every update).
        let p = &self.params;
        let tau = self.period;
        for i in 0..q.len() {
            let j = &mut self.joints[i];
            let e0 = j.z0 - q[i];
            // Eq. 19-20 by intent: the large gain (growing through nu) while
            // the error exceeds phi, the small gain within phi; only the
            // position error is measurable.
            let gain = if e0.abs() > p.phi {
                p.gain_large + j.nu
            } else {
                p.gain_small
            };
            j.nu += tau * p.adaptation_rate * (e0.abs() - p.delta).max(0.0);
            if gain != j.gain {
                // The roots change only when the gain does.
                self.coefficients[i] = [p.q1 * gain.cbrt(), p.q2 * gain.sqrt(), p.q3 * gain];
            }
            let [k0, k1, k2] = self.coefficients[i];
            let (v0, v1, dz2) = match p.form {
                ObserverForm::Fal => {
                    let v0 = -k0 * self.fal[0].eval(e0) + j.z1;
                    let v1 = -k1 * self.fal[1].eval(j.z1 - v0) + j.z2;
                    (v0, v1, -k2 * self.fal[2].eval(j.z2 - v1))
                }
                ObserverForm::Sign => {
                    let v0 = -k0 * self.two_thirds.sig(e0) + j.z1;
                    let v1 = -k1 * sig_fast(j.z1 - v0, 0.5) + j.z2;
                    (v0, v1, -k2 * sign(j.z2 - v1))
                }
            };
            let a = a_known[i];
            j.z0 += tau * v0 + 0.5 * tau * tau * (j.z2 + a);
            j.z1 += tau * (v1 + a);
            j.z2 += tau * dz2;
            j.gain = gain;
        }
    }

    /// The velocity estimate and the acceleration estimate (plus `input`
    /// where given, as [`Self::acceleration`]` + input` adds it) into the
    /// two vectors.
    #[inline]
    fn estimates_into(
        &self,
        input: Option<&JointVector<D>>,
        velocity: &mut JointVector<D>,
        acceleration: &mut JointVector<D>,
    ) {
        for (i, j) in self.joints.iter().enumerate() {
            velocity[i] = j.z1;
            acceleration[i] = match input {
                Some(a) => j.z2 + a[i],
                None => j.z2,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Vector2, U2};

    fn fixed(form: ObserverForm, gain: f64, delta: f64) -> AsmoParameters {
        AsmoParameters {
            form,
            gain_small: gain,
            gain_large: gain,
            adaptation_rate: 0.0,
            delta,
            ..Default::default()
        }
    }

    /// Runs the observer on f(t) sampled at tau; returns the worst velocity
    /// and acceleration errors after `settle` seconds.
    fn track(
        p: AsmoParameters,
        tau: f64,
        duration: f64,
        settle: f64,
        f: impl Fn(f64) -> [f64; 3],
    ) -> (f64, f64) {
        let mut obs = Asmo::new(U2, p, tau).unwrap();
        let (mut ev, mut ea) = (0.0f64, 0.0f64);
        for k in 0..=(duration / tau).round() as usize {
            let t = k as f64 * tau;
            let x = f(t);
            let (v, a) = obs.update(&Vector2::new(x[0], x[0]));
            if t >= settle {
                ev = ev.max((v[0] - x[1]).abs());
                ea = ea.max((a[0] - x[2]).abs());
            }
        }
        (ev, ea)
    }

    #[test]
    fn sign_form_is_exact_on_a_parabola_up_to_discretisation() {
        // q''' = 0 <= L: after a finite time the error is the discretisation
        // error, of order L tau^2 in velocity; it shrinks as tau does.
        let f = |t: f64| [0.3 * t * t - 0.2 * t + 0.1, 0.6 * t - 0.2, 0.6];
        let p = fixed(ObserverForm::Sign, 10.0, 0.3);
        let (ev1, ea1) = track(p, 1e-3, 6.0, 4.0, f);
        let (ev2, ea2) = track(p, 5e-4, 6.0, 4.0, f);
        // Measured 2026-12-13: 1.69e-4, 4.23e-5 (order 2 = L tau^2 scaling)
        // and 0.04, 0.02 (order 1 = L tau).
        assert!(ev1 < 20.0 * 10.0 * 1e-6, "{ev1}");
        assert!(
            (3.5..4.5).contains(&(ev1 / ev2)),
            "velocity order: {ev1} / {ev2}"
        );
        assert!(
            (1.8..2.2).contains(&(ea1 / ea2)),
            "acceleration order: {ea1} / {ea2}"
        );
    }

    #[test]
    fn sign_form_tracks_a_sine_when_the_gain_bounds_the_jerk() {
        // |q'''| = 1 <= L = 10.
        let f = |t: f64| [t.sin(), t.cos(), -t.sin()];
        let (ev, ea) = track(fixed(ObserverForm::Sign, 10.0, 0.3), 1e-3, 10.0, 4.0, f);
        assert!(ev < 2e-3 && ea < 0.2, "{ev} {ea}");
    }

    #[test]
    fn paper_fal_observer_is_unstable_in_its_linear_zone() {
        // delta = 0.3 < (2/4)^(3/2) L = 0.354 at L = 1: Hurwitz fails.
        let p = AsmoParameters::default();
        assert!(!p.linear_zone_stable(1.0));
        assert!(p.linear_zone_poles(1.0).iter().any(|c| c.re > 0.0));
        assert!((p.critical_delta(1.0) - 0.5f64.powf(1.5)).abs() < 1e-12);
        let ok = AsmoParameters { delta: 0.5, ..p };
        assert!(ok.linear_zone_stable(1.0));
        assert!(ok.linear_zone_poles(1.0).iter().all(|c| c.re < 0.0));
        // Routh-Hurwitz agrees with the eigenvalues over a range of delta.
        for k in 1..40 {
            let d = AsmoParameters {
                delta: 0.02 * k as f64,
                ..p
            };
            let poles_ok = d.linear_zone_poles(1.0).iter().all(|c| c.re < 0.0);
            assert_eq!(poles_ok, d.linear_zone_stable(1.0), "delta {}", d.delta);
        }
    }

    #[test]
    fn fal_observer_oscillates_on_a_constant_when_unstable_and_converges_when_stable() {
        // A step at the first sample perturbs the equilibrium.
        let constant = |t: f64| [if t > 0.0 { 0.2 } else { 0.0 }, 0.0, 0.0];
        let (ev_bad, _) = track(
            fixed(ObserverForm::Fal, 1.0, 0.3),
            1e-3,
            30.0,
            20.0,
            constant,
        );
        let (ev_good, _) = track(
            fixed(ObserverForm::Fal, 1.0, 0.5),
            1e-3,
            30.0,
            20.0,
            constant,
        );
        // NOTES: about 0.08 rad/s of self-sustained oscillation.
        assert!(
            ev_bad > 0.05 && ev_bad < 0.12,
            "unstable observer should oscillate: {ev_bad}"
        );
        // The stable one decays (slowly: its poles are slow), the unstable one does not.
        let (ev_good_later, _) = track(
            fixed(ObserverForm::Fal, 1.0, 0.5),
            1e-3,
            60.0,
            50.0,
            constant,
        );
        let (ev_bad_later, _) = track(
            fixed(ObserverForm::Fal, 1.0, 0.3),
            1e-3,
            60.0,
            50.0,
            constant,
        );
        assert!(
            ev_good < 2e-3 && ev_good_later < 0.1 * ev_good,
            "{ev_good} {ev_good_later}"
        );
        assert!(ev_bad_later > 0.05, "{ev_bad_later}");
    }

    fn paper_reference(t: f64) -> [f64; 3] {
        use std::f64::consts::PI;
        let (w1, w2) = (PI / 2.0, PI);
        [
            0.2 * (w1 * t).sin() + 0.2 * (w2 * t).sin(),
            0.2 * w1 * (w1 * t).cos() + 0.2 * w2 * (w2 * t).cos(),
            -0.2 * w1 * w1 * (w1 * t).sin() - 0.2 * w2 * w2 * (w2 * t).sin(),
        ]
    }

    #[test]
    fn sign_form_follows_the_reference_only_when_q3_l_bounds_the_jerk() {
        // The reference's jerk peaks at about 7 rad/s^3 (joint 1).
        let (ev_ok, _) = track(
            fixed(ObserverForm::Sign, 5.0, 0.3),
            1e-3,
            20.0,
            10.0,
            paper_reference,
        );
        let (ev_low, _) = track(
            fixed(ObserverForm::Sign, 2.0, 0.3),
            1e-3,
            20.0,
            10.0,
            paper_reference,
        );
        assert!(ev_ok < 1e-3, "q3 L = 10 > 7: {ev_ok}");
        assert!(ev_low > 0.01, "q3 L = 4 < 7: {ev_low}");
    }

    #[test]
    fn paper_fal_observer_lags_the_reference_badly() {
        // The finding of NOTES: about 0.5 rad/s velocity error against a peak
        // velocity of 0.94 rad/s, and making the linear zone stable (delta =
        // 0.5) does not help, because Hurwitz caps its bandwidth.
        let (ev_paper, _) = track(AsmoParameters::default(), 1e-3, 20.0, 10.0, paper_reference);
        let (ev_stable, _) = track(
            fixed(ObserverForm::Fal, 1.0, 0.5),
            1e-3,
            20.0,
            10.0,
            paper_reference,
        );
        assert!(ev_paper > 0.3 && ev_paper < 0.94, "{ev_paper}");
        assert!(ev_stable > 0.3, "{ev_stable}");
    }

    #[test]
    fn gain_adapts_while_the_error_is_large() {
        let p = AsmoParameters::default();
        let mut obs = Asmo::new(U2, p, 1e-3).unwrap();
        obs.update(&Vector2::zeros());
        obs.update(&Vector2::new(3.0, 0.0));
        assert_eq!(obs.joints()[0].gain, 2.0);
        assert_eq!(obs.joints()[1].gain, 1.0);
        for _ in 0..100 {
            obs.update(&Vector2::new(3.0, 0.0));
        }
        assert!(obs.joints()[0].nu > 0.0);
    }

    #[test]
    fn non_finite_measurement_keeps_the_state() {
        let mut obs = Asmo::new(U2, AsmoParameters::default(), 1e-3).unwrap();
        obs.update(&Vector2::new(0.1, 0.2));
        obs.update(&Vector2::new(0.1, 0.2));
        let before = obs.clone();
        obs.update(&Vector2::new(f64::NAN, 0.2));
        assert_eq!(obs, before);
    }
}
