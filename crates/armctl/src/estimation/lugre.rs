//! A LuGre-structured friction observer with adapted parameters: per joint,
//! a copy of the LuGre bristle model driven by the estimated velocity, whose
//! output scales are adapted from the residual the extended-state observer
//! (ESO, [`super::Eso`]) sees.
//!
//! After Canudas de Wit, Olsson, Astrom & Lischinsky, "A new model for
//! control of systems with friction", IEEE TAC 40(3), 1995, Sec. IV (the
//! observer of the bristle state, z_hat' = v - sigma0 |v| z_hat / g(v) - k e,
//! and the adaptation of the friction's scale). Per joint, with the
//! nominal parameters (fc, fs, vs, sigma0 = mu0, sigma1 = mu1, sigma2 = mu2,
//! kappa) and v_hat the controller's velocity estimate:
//!
//! ```text
//! z_hat' = v_hat - rho a(v_hat) z_hat,  a(v) = mu0 |v| / g(v),  g(v) = fc + (fs - fc) exp(-(v/vs)^2)
//! phi    = kappa (mu0 z_hat, mu1 z_hat', mu2 v_hat)             (regressor, N m)
//! F_hat  = theta_0 phi_0 + theta_1 phi_1 + theta_2 phi_2        (theta = 1, rho = 1: the nominal LuGre)
//! psi    = dF_hat/d rho = kappa (theta_0 mu0 s + theta_1 mu1 (-a z_hat - rho a s)),  s = dz_hat/d rho
//! (theta, rho)' = gamma (phi_f, psi_f) e / (1 + |phi_f|^2 + psi_f^2)
//! 0 <= theta_j <= b,  1/b <= rho <= b
//! ```
//!
//! e (N m) is the residual the ESO sees when F_hat is in its model
//! acceleration, e = F_d = -M(q) d_hat ~ H (F - F_hat), H the ESO's response
//! from a disturbance to its estimate; phi_f = H phi and psi_f = H psi are
//! the regressor and the sensitivity through the same H, so that e ~
//! (theta* - theta)^T phi_f for slow theta (the filtered-regressor
//! gradient; Ioannou & Sun, *Robust Adaptive Control*, 1996, Sec. 4.3,
//! normalised). theta enters linearly; rho, the scale of the bristle rate
//! mu0 / g (the one parameter the bristle state depends on, and so not a
//! scale of the output), is adapted by the gradient of the same squared
//! residual through the sensitivity s (an MIT-rule step: local, not covered
//! by a Lyapunov argument). No correction term k e enters z_hat' (the
//! bristle copy is contracting wherever v_hat != 0, at the rate rho a(v));
//! `docs/MODEL.md` (section 9c) gives the reasons, the discretisation and
//! what the observer is told.
//!
//! The bristle copy is advanced exactly for a velocity held over each of
//! [`BRISTLE_SUBSTEPS`] sub-steps of the period, the velocity interpolated
//! linearly between the two samples: z+ = z_ss + (z - z_ss) E, E =
//! exp(-rho a h), z_ss = v / (rho a) (z+ = z + v h at v = 0), and s by the
//! exact derivative of that map, s+ = -(z_ss / rho)(1 - E) + s E - (z -
//! z_ss) a h E. Explicit Euler would need rho a h < 2, and a reaches
//! 2000 1/s at 2 rad/s.

use super::eso::current_estimator_gain;
use crate::error::{require_nonnegative, require_positive, Error, Result};
use crate::friction::LuGreParameters;
use crate::{JointDim, JointStorage, JointVector, U2};
use nalgebra::{DefaultAllocator, OVector, Vector3, U1};
use serde::{Deserialize, Serialize};

/// Sub-steps of the bristle copy per control period.
pub const BRISTLE_SUBSTEPS: usize = 4;

/// The observer's parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LuGreObserverParameters {
    /// The nominal LuGre parameters of the bristle copy (what the designer
    /// believes; the scales theta multiply mu0 z, mu1 z' and mu2 v).
    pub nominal: LuGreParameters,
    /// gamma (1/s): the normalised gradient's rate; 0 keeps theta = rho = 1.
    pub adaptation_rate: f64,
    /// b: the projection bound of the scales, 0 <= theta_j <= b and
    /// 1/b <= rho <= b (dimensionless, >= 1).
    pub scale_bound: f64,
}

impl LuGreObserverParameters {
    /// Validates; fields named by their path (`nominal.mu0`).
    pub fn validate(&self) -> Result<()> {
        self.nominal.validate().map_err(|e| e.within("nominal"))?;
        require_nonnegative("adaptation_rate", self.adaptation_rate)?;
        if !(self.scale_bound >= 1.0 && self.scale_bound.is_finite()) {
            return Err(Error::invalid(
                "scale_bound",
                self.scale_bound,
                "must be finite and >= 1 (theta starts at 1)",
            ));
        }
        Ok(())
    }
}

/// The ESO's response from a held disturbance to its estimate, H, as a
/// recursion on (position error, velocity error, estimate) of an ESO with
/// no known input watching a double integrator driven by the signal: the
/// same gain K, the same sample timing, no drift of absolute positions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EsoResponse {
    position_error: f64,
    velocity_error: f64,
    estimate: f64,
}

impl EsoResponse {
    /// Advances one period under `input` held over it; returns H input now.
    /// With K = (k1, k2, k3): predict the errors with the input minus the
    /// estimate as the unmodelled acceleration, then correct by the
    /// innovation (the predicted position error).
    #[inline]
    pub fn step(&mut self, input: f64, gain: &Vector3<f64>, period: f64) -> f64 {
        let t = period;
        let miss = input - self.estimate;
        let ep = self.position_error + t * self.velocity_error + 0.5 * t * t * miss;
        let ev = self.velocity_error + t * miss;
        self.position_error = ep - gain[0] * ep;
        self.velocity_error = ev - gain[1] * ep;
        self.estimate += gain[2] * ep;
        self.estimate
    }

    /// The filtered value now.
    pub fn value(&self) -> f64 {
        self.estimate
    }
}

/// Adapted parameters per joint: theta (scales of mu0 z, mu1 z', mu2 v)
/// and rho (scale of the bristle rate mu0 / g).
pub const ADAPTED: usize = 4;

/// One joint's observer state.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LuGreJointState {
    /// z_hat (rad).
    pub bristle: f64,
    /// s = d z_hat / d rho (rad).
    pub sensitivity: f64,
    /// The velocity of the last update (rad/s).
    pub velocity: f64,
    /// (theta_0, theta_1, theta_2, rho).
    pub scale: [f64; ADAPTED],
    /// (phi, psi) at the last update (N m).
    pub regressor: [f64; ADAPTED],
    /// (phi, psi) held over the period before the last update (N m).
    held_regressor: [f64; ADAPTED],
    /// H (phi, psi), per component.
    filtered: [EsoResponse; ADAPTED],
    /// F_hat at the last update (N m).
    pub estimate: f64,
}

impl LuGreJointState {
    fn initial() -> Self {
        Self {
            scale: [1.0; ADAPTED],
            ..Self::default()
        }
    }

    /// (phi, psi) and F_hat at velocity v from the state and the scales.
    fn evaluate(&mut self, p: &LuGreParameters, v: f64) {
        let [t0, t1, t2, rho] = self.scale;
        let a = p.mu0 * v.abs() / p.stribeck(v);
        let z = self.bristle;
        let dz = v - rho * a * z;
        let ddz = -a * z - rho * a * self.sensitivity;
        self.regressor = [
            p.kappa * p.mu0 * z,
            p.kappa * p.mu1 * dz,
            p.kappa * p.mu2 * v,
            p.kappa * (t0 * p.mu0 * self.sensitivity + t1 * p.mu1 * ddz),
        ];
        self.estimate = t0 * self.regressor[0] + t1 * self.regressor[1] + t2 * self.regressor[2];
    }

    /// Advances (z_hat, s) over h at a held velocity v, exactly.
    fn advance(&mut self, p: &LuGreParameters, v: f64, h: f64) {
        let rho = self.scale[3];
        let a = p.mu0 * v.abs() / p.stribeck(v);
        if a == 0.0 {
            self.bristle += v * h;
            return;
        }
        let z_ss = v / (rho * a);
        let e = (-rho * a * h).exp();
        let z = self.bristle;
        self.sensitivity =
            -(z_ss / rho) * (1.0 - e) + self.sensitivity * e - (z - z_ss) * a * h * e;
        self.bristle = z_ss + (z - z_ss) * e;
    }
}

/// `x.clamp(low, high)` for `low <= high` (not checked): the same result,
/// NaN passed through, without `clamp`'s assertion.
#[inline]
fn project(x: f64, low: f64, high: f64) -> f64 {
    let x = if x < low { low } else { x };
    if x > high {
        high
    } else {
        x
    }
}

/// The LuGre-structured friction observer for every joint of an arm: `D`
/// joints ([`U2`](type@crate::U2) for the two-link arm,
/// [`Dyn`](crate::Dyn) for a chain), the same observer on each.
#[derive(Debug, Clone, PartialEq)]
pub struct LuGreObserver<D: JointDim = U2>
where
    DefaultAllocator: JointStorage<D>,
{
    params: LuGreObserverParameters,
    period: f64,
    /// The ESO's gain, for the filtered regressor.
    gain: Vector3<f64>,
    joints: OVector<LuGreJointState, D>,
    started: bool,
}

impl<D: JointDim> LuGreObserver<D>
where
    DefaultAllocator: JointStorage<D>,
{
    /// An observer of `joints` joints run every `period` s beside an ESO of
    /// bandwidth `eso_bandwidth` (1/s), whose residual drives the adaptation.
    pub fn new(
        joints: D,
        params: LuGreObserverParameters,
        eso_bandwidth: f64,
        period: f64,
    ) -> Result<Self> {
        params.validate()?;
        require_positive("eso.bandwidth", eso_bandwidth)?;
        require_positive("control_period", period)?;
        Ok(Self {
            params,
            period,
            gain: current_estimator_gain(eso_bandwidth, period),
            joints: OVector::from_element_generic(joints, U1, LuGreJointState::initial()),
            started: false,
        })
    }

    /// The parameters.
    pub fn parameters(&self) -> &LuGreObserverParameters {
        &self.params
    }

    /// Every joint's state.
    pub fn states(&self) -> &[LuGreJointState] {
        self.joints.as_slice()
    }

    /// Forgets everything: z_hat = 0, theta = rho = 1.
    pub fn reset(&mut self) {
        self.joints.fill(LuGreJointState::initial());
        self.started = false;
    }

    /// Sets one joint's bristle state and velocity (as if the last update
    /// had seen them), for tests and for a start from a known rest.
    pub fn set_state(&mut self, joint: usize, bristle: f64, velocity: f64) {
        let p = self.params.nominal;
        let j = &mut self.joints[joint];
        j.bristle = bristle;
        j.sensitivity = 0.0;
        j.velocity = velocity;
        j.evaluate(&p, velocity);
        j.held_regressor = j.regressor;
        self.started = true;
    }

    /// The friction estimate of the last update (N m).
    pub fn estimate(&self) -> JointVector<D> {
        self.joints.map(|j| j.estimate)
    }

    /// Takes the velocity estimate now (rad/s) and returns F_hat now (N m):
    /// the bristle copy is advanced from the last sample's velocity to this
    /// one (z_hat = 0 at the first call). A non-finite velocity leaves the
    /// state alone and returns the last estimate.
    pub fn update(&mut self, v: &JointVector<D>) -> JointVector<D> {
        self.advance_to(v);
        self.estimate()
    }

    /// Joint `i`'s friction estimate of the last update (N m): what
    /// [`Self::estimate`] holds, without a vector (the controller's
    /// allocation-free path).
    #[inline]
    pub(crate) fn joint_estimate(&self, i: usize) -> f64 {
        self.joints[i].estimate
    }

    /// [`Self::update`] without its returned vector.
    pub(crate) fn advance_to(&mut self, v: &JointVector<D>) {
        if !v.iter().all(|x| x.is_finite()) {
            return;
        }
        let p = self.params.nominal;
        let h = self.period / BRISTLE_SUBSTEPS as f64;
        // Over slices: nalgebra's matrix iterators cost about 50
        // instructions an update here in index bookkeeping (session 11).
        let started = self.started;
        for (j, &vk) in self.joints.as_mut_slice().iter_mut().zip(v.as_slice()) {
            if started {
                let v0 = j.velocity;
                for s in 0..BRISTLE_SUBSTEPS {
                    let u = (s as f64 + 0.5) / BRISTLE_SUBSTEPS as f64;
                    j.advance(&p, v0 + u * (vk - v0), h);
                }
            }
            j.velocity = vk;
            j.held_regressor = j.regressor;
            j.evaluate(&p, vk);
        }
        if !self.started {
            for j in self.joints.iter_mut() {
                j.held_regressor = j.regressor;
            }
        }
        self.started = true;
    }

    /// Adapts theta from the residual `e` (N m, one per joint) seen now:
    /// e ~ H (F - F_hat), H the ESO's response. The regressor held over the
    /// period just ended goes through H first. A non-finite residual skips
    /// the joint's adaptation (its filter still advances).
    pub fn adapt(&mut self, e: &JointVector<D>) {
        let gamma = self.params.adaptation_rate;
        let bound = self.params.scale_bound;
        let (gain, period) = (&self.gain, self.period);
        // Over slices (as `advance_to`), and the projection written out:
        // `f64::clamp` asserts low <= bound at every call, which
        // `LuGreObserverParameters::validate` has made sure of (b >= 1).
        for (j, &ek) in self.joints.as_mut_slice().iter_mut().zip(e.as_slice()) {
            let held = j.held_regressor;
            let pf: [f64; ADAPTED] =
                std::array::from_fn(|c| j.filtered[c].step(held[c], gain, period));
            if !ek.is_finite() || gamma == 0.0 {
                continue;
            }
            let norm = 1.0 + pf.iter().map(|x| x * x).sum::<f64>();
            for (c, (scale, phi)) in j.scale.iter_mut().zip(pf).enumerate() {
                let step = period * gamma * phi * ek / norm;
                let low = if c == 3 { 1.0 / bound } else { 0.0 };
                *scale = project(*scale + step, low, bound);
            }
        }
    }

    /// (theta_0, theta_1, theta_2, rho) per joint.
    pub fn scales(&self) -> Vec<[f64; ADAPTED]> {
        self.joints.iter().map(|j| j.scale).collect()
    }

    /// The bristle states z_hat (rad).
    pub fn bristles(&self) -> JointVector<D> {
        self.joints.map(|j| j.bristle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::estimation::{Eso, EsoParameters};
    use crate::friction::{Friction, FrictionModel};
    use crate::{Dyn, Vector2};

    const T: f64 = 1e-3;
    /// Length of the adaptation runs (s).
    const SECONDS: f64 = 30.0;
    /// The repaired preset's adaptation rate (1/s).
    const RATE: f64 = 10.0;

    fn params(nominal: LuGreParameters, rate: f64) -> LuGreObserverParameters {
        LuGreObserverParameters {
            nominal,
            adaptation_rate: rate,
            scale_bound: 5.0,
        }
    }

    /// The plant's bristle ODE by classic RK4 at 10 us (a h <= 0.02), v(t) continuous.
    fn plant_bristle(p: &LuGreParameters, z: f64, t0: f64, v: &impl Fn(f64) -> f64) -> f64 {
        let m = FrictionModel::LuGre(*p);
        let h = 1e-5;
        let mut z = z;
        for k in 0..((T / h).round() as usize) {
            let t = t0 + k as f64 * h;
            let k1 = m.deflection_rate(v(t), z);
            let k2 = m.deflection_rate(v(t + 0.5 * h), z + 0.5 * h * k1);
            let k3 = m.deflection_rate(v(t + 0.5 * h), z + 0.5 * h * k2);
            let k4 = m.deflection_rate(v(t + h), z + h * k3);
            z += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
        }
        z
    }

    #[test]
    fn with_the_plants_parameters_and_state_it_is_the_plants_friction() {
        let p = LuGreParameters::default();
        let model = FrictionModel::LuGre(p);
        let mut obs = LuGreObserver::new(U2, params(p, 0.0), 300.0, T).unwrap();
        for (v, z) in [
            (0.3, 1e-3),
            (-0.02, -4e-4),
            (1e-4, 1.4e-3),
            (0.0, -1e-3),
            (-2.0, 1e-3),
        ] {
            obs.set_state(1, z, v);
            let f = obs.estimate()[1];
            let want = model.torque(v, z);
            assert!(
                (f - want).abs() <= 1e-12 * want.abs().max(1.0),
                "{v} {z}: {f} vs {want}"
            );
        }
    }

    #[test]
    fn the_bristle_step_is_exact_at_a_held_velocity_and_its_sensitivity_too() {
        let p = LuGreParameters::default();
        let mut obs = LuGreObserver::new(U2, params(p, 0.0), 300.0, T).unwrap();
        for (v, z) in [(0.5, -1e-3), (-0.01, 1.2e-3), (2e-4, 0.0), (0.0, 3e-4)] {
            obs.set_state(0, z, v);
            let got = obs.update(&Vector2::new(v, v));
            let want = plant_bristle(&p, z, 0.0, &|_| v);
            assert!(
                (obs.bristles()[0] - want).abs() < 1e-12,
                "{v} {z}: {} vs {want}",
                obs.bristles()[0]
            );
            assert!((got[0] - FrictionModel::LuGre(p).torque(v, want)).abs() < 1e-9);
        }
        // s = dz/d rho against a central difference over 50 samples of a
        // reversal, and psi = dF_hat/d rho likewise.
        let run = |rho: f64| {
            let mut o = LuGreObserver::new(U2, params(p, 0.0), 300.0, T).unwrap();
            o.joints[0].scale[3] = rho;
            o.set_state(0, -1e-3, -0.02);
            for k in 1..=50 {
                let v = -0.02 + 1e-3 * k as f64;
                o.update(&Vector2::new(v, v));
            }
            o.joints[0]
        };
        let (lo, mid, hi) = (run(1.0 - 1e-6), run(1.0), run(1.0 + 1e-6));
        let ds = (hi.bristle - lo.bristle) / 2e-6;
        let df = (hi.estimate - lo.estimate) / 2e-6;
        assert!(
            (mid.sensitivity - ds).abs() < 1e-6 * ds.abs().max(1e-6),
            "{} vs {ds}",
            mid.sensitivity
        );
        assert!(
            (mid.regressor[3] - df).abs() < 1e-5 * df.abs().max(1e-3),
            "{} vs {df}",
            mid.regressor[3]
        );
        assert!(ds.abs() > 1e-5, "a reversal is sensitive to the rate: {ds}");
    }

    #[test]
    fn on_exact_velocity_samples_it_converges_to_the_plants_friction() {
        // v = 0.6 sin(pi t) + 0.2 sin(2.3 t): reversals of both speeds. The
        // observer starts with the opposite deflection; its error after 1 s
        // is below 2 % of the friction's RMS (the plant integrated by RK4).
        let p = LuGreParameters::default();
        let model = FrictionModel::LuGre(p);
        let v = |t: f64| 0.6 * (std::f64::consts::PI * t).sin() + 0.2 * (2.3 * t).sin();
        let mut obs = LuGreObserver::new(U2, params(p, 0.0), 300.0, T).unwrap();
        obs.set_state(0, -p.fs / p.mu0, v(0.0));
        obs.set_state(1, -p.fs / p.mu0, v(0.0));
        let mut z = p.fs / p.mu0;
        let (mut err0, mut err, mut norm) = (0.0f64, 0.0, 0.0);
        for k in 1..=6000 {
            let t = k as f64 * T;
            z = plant_bristle(&p, z, t - T, &v);
            let f = model.torque(v(t), z);
            let fhat = obs.update(&Vector2::new(v(t), v(t)))[0];
            if k == 1 {
                err0 = (fhat - f).abs();
            }
            if t >= 1.0 {
                err += (fhat - f).powi(2);
                norm += f * f;
            }
        }
        let ratio = (err / norm).sqrt();
        assert!(err0 > 0.5, "the start is wrong: {err0}");
        assert!(ratio < 0.02, "{ratio}");
    }

    #[test]
    fn its_eso_response_is_the_esos() {
        // An ESO watching a double integrator driven by a held signal d_k
        // (no known input) estimates H d; the recursion gives the same.
        let w = 300.0;
        let mut eso = Eso::new(U2, EsoParameters { bandwidth: w }, T).unwrap();
        let gain = current_estimator_gain(w, T);
        let mut h = EsoResponse::default();
        let (mut q, mut v) = (0.0f64, 0.0f64);
        let d = |k: usize| (0.01 * k as f64).sin() + if k > 300 { 2.0 } else { 0.0 };
        eso.correct(&Vector2::new(q, q));
        for k in 0..1000 {
            eso.predict(&Vector2::zeros());
            q += T * v + 0.5 * T * T * d(k);
            v += T * d(k);
            let (_, dhat) = eso.correct(&Vector2::new(q, q));
            let hd = h.step(d(k), &gain, T);
            assert!((dhat[0] - hd).abs() < 1e-6, "{k}: {} vs {hd}", dhat[0]);
        }
        // Unit gain at 0 frequency.
        let mut h = EsoResponse::default();
        for _ in 0..200 {
            h.step(1.5, &gain, T);
        }
        assert!((h.value() - 1.5).abs() < 1e-9);
    }

    /// Runs the plant's friction (parameters `truth`) under v(t) and the
    /// observer (nominal `nominal`, rate `rate`) on exact velocity samples,
    /// adapted from H (F - F_hat) as the ESO would see it; returns the
    /// observer and the RMS error ratio over the last 2 s of [`SECONDS`].
    fn adapt_run(
        truth: LuGreParameters,
        nominal: LuGreParameters,
        rate: f64,
    ) -> (LuGreObserver<U2>, f64) {
        let model = FrictionModel::LuGre(truth);
        let v = |t: f64| 0.6 * (std::f64::consts::PI * t).sin() + 0.2 * (2.3 * t).sin();
        let mut obs = LuGreObserver::new(U2, params(nominal, rate), 300.0, T).unwrap();
        let gain = current_estimator_gain(300.0, T);
        let mut residual = EsoResponse::default();
        let mut z = 0.0;
        let mut fhat_held = obs.update(&Vector2::new(v(0.0), v(0.0)))[0];
        let mut f_held = model.torque(v(0.0), z);
        let (mut err, mut norm) = (0.0, 0.0);
        for k in 1..=(SECONDS / T) as usize {
            let t = k as f64 * T;
            // What the ESO sees over the period just ended.
            let e = residual.step(f_held - fhat_held, &gain, T);
            z = plant_bristle(&truth, z, t - T, &v);
            let f = model.torque(v(t), z);
            let fhat = obs.update(&Vector2::new(v(t), v(t)))[0];
            obs.adapt(&Vector2::new(e, e));
            if t >= SECONDS - 2.0 {
                err += (fhat - f).powi(2);
                norm += f * f;
            }
            (f_held, fhat_held) = (f, fhat);
        }
        (obs, (err / norm).sqrt())
    }

    /// Asserts that the scales `got` are at most half as far from `want`
    /// as the start (1) was, for the components `which`.
    fn halfway(got: [f64; ADAPTED], want: [f64; ADAPTED], which: &[usize]) {
        for &c in which {
            let (start, now) = ((1.0 - want[c]).abs(), (got[c] - want[c]).abs());
            assert!(now < 0.5 * start, "{c}: {got:?} toward {want:?}");
        }
    }

    #[test]
    fn adaptation_moves_wrong_scales_toward_the_true_ones() {
        // Every nominal value off: fc, fs, mu0 x 0.7, mu1 x 0.6, mu2 x 1.5.
        // The bristle ODE depends on mu0 / g(v) only, so z_hat = z and
        // theta* = (1/0.7, 1/0.6, 1/1.5), rho* = 1 (docs/MODEL.md 9c). The
        // viscous scale is not asserted: 0.4 v is a tenth of the friction
        // here, and on this signal it trades against theta_0.
        let truth = LuGreParameters::default();
        let nominal = LuGreParameters {
            mu1: 0.6 * truth.mu1,
            mu2: 1.5 * truth.mu2,
            fc: 0.7 * truth.fc,
            fs: 0.7 * truth.fs,
            mu0: 0.7 * truth.mu0,
            ..truth
        };
        let (_, fixed) = adapt_run(truth, nominal, 0.0);
        let (obs, adapted) = adapt_run(truth, nominal, RATE);
        let got = obs.scales()[0];
        halfway(got, [1.0 / 0.7, 1.0 / 0.6, 1.0 / 1.5, 1.0], &[0, 1]);
        assert!((got[3] - 1.0).abs() < 0.1, "{got:?}");
        assert!(fixed > 0.2 && adapted < 0.2 * fixed, "{fixed} -> {adapted}");
    }

    #[test]
    fn adaptation_finds_a_wrong_bristle_rate() {
        // Nominal mu0 x 0.6: the bristle rate and the output are both off
        // by 0.6, so theta_0 and rho must go toward 1/0.6, theta_1 stay.
        let truth = LuGreParameters::default();
        let nominal = LuGreParameters {
            mu0: 0.6 * truth.mu0,
            ..truth
        };
        let (_, fixed) = adapt_run(truth, nominal, 0.0);
        let (obs, adapted) = adapt_run(truth, nominal, RATE);
        let got = obs.scales()[0];
        halfway(got, [1.0 / 0.6, 1.0, 1.0, 1.0 / 0.6], &[0, 3]);
        assert!((got[1] - 1.0).abs() < 0.15, "{got:?}");
        assert!(adapted < 0.2 * fixed, "{fixed} -> {adapted}");
    }

    #[test]
    fn adaptation_reduces_the_error_of_a_wrong_stribeck_shape() {
        // fs and vs wrong: not a pure scaling, so theta cannot be exact,
        // but the error must fall.
        let truth = LuGreParameters::default();
        let nominal = LuGreParameters {
            fs: 1.3 * truth.fs,
            vs: 0.7 * truth.vs,
            mu1: 1.3 * truth.mu1,
            ..truth
        };
        let (_, fixed) = adapt_run(truth, nominal, 0.0);
        let (_, adapted) = adapt_run(truth, nominal, RATE);
        assert!(adapted < 0.5 * fixed, "{fixed} -> {adapted}");
    }

    /// The update and the adaptation as they were before session 11 (over
    /// nalgebra's iterators, `f64::clamp`): the oracle of the slice forms.
    fn advance_to_former<D: JointDim>(o: &mut LuGreObserver<D>, v: &JointVector<D>)
    where
        DefaultAllocator: JointStorage<D>,
    {
        if !v.iter().all(|x| x.is_finite()) {
            return;
        }
        let p = o.params.nominal;
        let h = o.period / BRISTLE_SUBSTEPS as f64;
        for (j, &vk) in o.joints.iter_mut().zip(v.iter()) {
            if o.started {
                let v0 = j.velocity;
                for s in 0..BRISTLE_SUBSTEPS {
                    let u = (s as f64 + 0.5) / BRISTLE_SUBSTEPS as f64;
                    j.advance(&p, v0 + u * (vk - v0), h);
                }
            }
            j.velocity = vk;
            j.held_regressor = j.regressor;
            j.evaluate(&p, vk);
        }
        if !o.started {
            for j in o.joints.iter_mut() {
                j.held_regressor = j.regressor;
            }
        }
        o.started = true;
    }

    fn adapt_former<D: JointDim>(o: &mut LuGreObserver<D>, e: &JointVector<D>)
    where
        DefaultAllocator: JointStorage<D>,
    {
        let gamma = o.params.adaptation_rate;
        let bound = o.params.scale_bound;
        for (j, &ek) in o.joints.iter_mut().zip(e.iter()) {
            let (gain, period) = (&o.gain, o.period);
            let held = j.held_regressor;
            let pf: [f64; ADAPTED] =
                std::array::from_fn(|c| j.filtered[c].step(held[c], gain, period));
            if !ek.is_finite() || gamma == 0.0 {
                continue;
            }
            let norm = 1.0 + pf.iter().map(|x| x * x).sum::<f64>();
            for (c, (scale, phi)) in j.scale.iter_mut().zip(pf).enumerate() {
                let step = o.period * gamma * phi * ek / norm;
                let low = if c == 3 { 1.0 / bound } else { 0.0 };
                *scale = (*scale + step).clamp(low, bound);
            }
        }
    }

    /// Every number of the state, as bits.
    fn state_bits<D: JointDim>(o: &LuGreObserver<D>) -> Vec<u64>
    where
        DefaultAllocator: JointStorage<D>,
    {
        let mut out = vec![o.started as u64];
        for j in o.states() {
            out.extend([j.bristle, j.sensitivity, j.velocity, j.estimate].map(f64::to_bits));
            out.extend(j.scale.map(f64::to_bits));
            out.extend(j.regressor.map(f64::to_bits));
            out.extend(j.held_regressor.map(f64::to_bits));
            for f in &j.filtered {
                out.extend([f.position_error, f.velocity_error, f.estimate].map(f64::to_bits));
            }
        }
        out
    }

    #[test]
    fn the_slice_loops_are_the_former_iterators_bit_for_bit() {
        // Reversals, rests (a = 0), speeds far beyond the Stribeck region,
        // residuals that drive the scales into both projection bounds, a
        // non-finite velocity and residual, a huge finite speed; two and
        // three joints; with and without adaptation.
        for rate in [0.0, 10.0, 1e4] {
            let p = params(LuGreParameters::default(), rate);
            let mut new = LuGreObserver::new(Dyn(3), p, 300.0, T).unwrap();
            let mut old = new.clone();
            let mut new2 = LuGreObserver::new(U2, p, 300.0, T).unwrap();
            let mut old2 = new2.clone();
            for k in 0..6000 {
                let t = k as f64 * T;
                let mut v = JointVector::<Dyn>::from_fn(3, |i, _| {
                    0.6 * ((i + 1) as f64 * 2.1 * t).sin() + 1e-3 * (37.0 * t).cos()
                });
                let mut e = JointVector::<Dyn>::from_fn(3, |i, _| {
                    (if k % 1000 < 500 { 50.0 } else { -50.0 }) * (i as f64 + t).cos()
                });
                match k % 997 {
                    0 => v[1] = 0.0,
                    1 => v[0] = -0.0,
                    2 => v[2] = f64::NAN,
                    3 => e[1] = f64::INFINITY,
                    4 => e[0] = f64::NAN,
                    5 => v[1] = 1e200,
                    6 => v[2] = 3.0,
                    _ => {}
                }
                new.advance_to(&v);
                advance_to_former(&mut old, &v);
                new.adapt(&e);
                adapt_former(&mut old, &e);
                assert_eq!(state_bits(&new), state_bits(&old), "{rate} {k}");
                let (v2, e2) = (Vector2::new(v[0], v[1]), Vector2::new(e[0], e[1]));
                new2.advance_to(&v2);
                advance_to_former(&mut old2, &v2);
                new2.adapt(&e2);
                adapt_former(&mut old2, &e2);
                assert_eq!(state_bits(&new2), state_bits(&old2), "{rate} {k}");
            }
            if rate > 0.0 {
                let hit = |o: &LuGreObserver<Dyn>| {
                    o.scales()
                        .iter()
                        .flatten()
                        .any(|&x| x == 5.0 || x == 0.0 || x == 0.2)
                };
                assert!(hit(&new), "no projection bound was reached at rate {rate}");
            }
        }
        for (x, low, high) in [
            (-0.0, 0.0, 5.0),
            (0.0, 0.0, 5.0),
            (f64::NAN, 0.2, 5.0),
            (f64::INFINITY, 0.0, 5.0),
            (f64::NEG_INFINITY, 0.2, 5.0),
            (5.0, 0.2, 5.0),
            (0.1, 0.2, 5.0),
            (3.0, 0.2, 5.0),
        ] {
            assert_eq!(
                project(x, low, high).to_bits(),
                x.clamp(low, high).to_bits(),
                "{x}"
            );
        }
    }

    #[test]
    fn n_joints_estimate_as_two_do_and_reset_restarts() {
        let p = params(LuGreParameters::default(), 20.0);
        let mut three = LuGreObserver::new(Dyn(3), p, 300.0, T).unwrap();
        let mut two = LuGreObserver::new(U2, p, 300.0, T).unwrap();
        let fresh = three.clone();
        for k in 0..2000 {
            let t = k as f64 * T;
            let v = JointVector::<Dyn>::from_fn(3, |i, _| ((i + 1) as f64 * t).sin());
            let e = JointVector::<Dyn>::from_fn(3, |i, _| 0.1 * (i as f64 + t).cos());
            let f3 = three.update(&v);
            let f2 = two.update(&Vector2::new(v[0], v[1]));
            three.adapt(&e);
            two.adapt(&Vector2::new(e[0], e[1]));
            for i in 0..2 {
                assert_eq!(f3[i], f2[i], "{k} {i}");
            }
        }
        assert_eq!(&three.scales()[..2], &two.scales()[..]);
        assert_ne!(three.scales()[2], [1.0; ADAPTED]);
        three.reset();
        assert_eq!(three, fresh);
    }

    #[test]
    fn a_non_finite_velocity_changes_nothing_and_bad_parameters_are_rejected() {
        let p = params(LuGreParameters::default(), 20.0);
        let mut obs = LuGreObserver::new(U2, p, 300.0, T).unwrap();
        obs.update(&Vector2::new(0.1, 0.2));
        let before = obs.clone();
        let f = obs.update(&Vector2::new(f64::NAN, 0.2));
        assert_eq!(obs, before);
        assert_eq!(f, before.estimate());
        for bad in [
            LuGreObserverParameters {
                adaptation_rate: -1.0,
                ..p
            },
            LuGreObserverParameters {
                scale_bound: 0.5,
                ..p
            },
            LuGreObserverParameters {
                scale_bound: f64::INFINITY,
                ..p
            },
            LuGreObserverParameters {
                nominal: LuGreParameters {
                    mu0: 0.0,
                    ..p.nominal
                },
                ..p
            },
        ] {
            assert!(LuGreObserver::new(U2, bad, 300.0, T).is_err(), "{bad:?}");
        }
        let err = p_err(LuGreObserverParameters {
            nominal: LuGreParameters {
                fs: 0.5,
                ..p.nominal
            },
            ..p
        });
        assert!(err.contains("nominal.fs"), "{err}");
    }

    fn p_err(p: LuGreObserverParameters) -> String {
        p.validate().unwrap_err().to_string()
    }
}
