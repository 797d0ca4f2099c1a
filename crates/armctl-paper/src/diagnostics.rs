//! The diagnostics that explain the sample-period study, computed from a
//! scenario (its arm, its controller's parameters, its reference), and the
//! offline momentum observer that shows what a dynamic friction estimate can do.

use crate::scenarios::faftpc_parameters;
use armctl::control::faftpc::{FaftpcParameters, InertiaGain, Switching};
use armctl::estimation::{current_estimator_gain, joint_model, AsmoParameters, MomentumObserver};
use armctl::performance::PerformanceFunction;
use armctl::plant::{Plant, TwoLinkArm};
use armctl::scenario::Scenario;
use armctl::sim::Trace;
use armctl::{Matrix2, Vector2};

/// The grid on which the reference is scanned for the inertia ratio and
/// the jerk (s): the 1 ms of the logged rows, fine enough for a 20 s reference.
pub const REFERENCE_SCAN_STEP: f64 = 1e-3;

/// The diagnostics of a FAFTPC design on a scenario, computed.
#[derive(Debug, Clone)]
pub struct Diagnostics {
    /// (gain L, poles, Hurwitz?) of the fal observer's linear zone.
    pub observer_poles: Vec<(f64, Vec<nalgebra::Complex<f64>>, bool)>,
    /// delta needed at the small gain.
    pub critical_delta: f64,
    /// delta in use.
    pub delta: f64,
    /// (min, max) over the reference of the eigenvalues of M(q)^-1 P.
    pub inertia_ratio: (f64, f64),
    /// Effective velocity-loop gain (1/s) before tf and after tf (scaled by 1/sigma_inf).
    pub loop_gain: (f64, f64),
    /// 1/sigma_inf: the factor by which the printed law's scaling multiplies
    /// the loop gain after tf.
    pub scaling_after_tf: f64,
    /// The reference's peak jerk (rad/s^3) and q3 L at the two gains.
    pub jerk: (f64, f64, f64),
}

/// Computes the diagnostics of the scenario's FAFTPC controller on the
/// scenario's own arm and reference, over its duration.
pub fn diagnostics(scenario: &Scenario) -> armctl::Result<Diagnostics> {
    let p = faftpc_parameters(scenario)?;
    let obs = p.observer;
    let arm = scenario.two_link_arm()?;
    let simulation = scenario.assemble()?;
    let reference = simulation.reference();
    let samples = (scenario.spec.duration / REFERENCE_SCAN_STEP).round() as usize;
    let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
    let mut jerk = 0.0f64;
    for k in 0..=samples {
        let r = reference.sample(k as f64 * REFERENCE_SCAN_STEP);
        jerk = jerk.max(r.jerk.amax());
        let m = arm.mass_matrix(&r.q);
        let pm = match &p.inertia {
            InertiaGain::Diagonal { p } => {
                let p = p.resolve_vec(2, "controller.inertia.p")?;
                Matrix2::new(p[0], 0.0, 0.0, p[1])
            }
            InertiaGain::Model {} => m,
        };
        let a = m.try_inverse().map(|mi| mi * pm).unwrap_or(pm);
        // Real eigenvalues: M^-1 P is similar to P^1/2 M^-1 P^1/2 (symmetric, PD).
        let tr = a.trace();
        let det = a.determinant();
        let disc = (tr * tr - 4.0 * det).max(0.0).sqrt();
        lo = lo.min(0.5 * (tr - disc));
        hi = hi.max(0.5 * (tr + disc));
    }
    let perf = PerformanceFunction::new(p.performance)?;
    let sigma_inf = perf.parameters().sigma_inf();
    let base = hi * (p.alpha1 + p.k2);
    Ok(Diagnostics {
        observer_poles: [obs.gain_small, obs.gain_large]
            .iter()
            .map(|&g| (g, obs.linear_zone_poles(g), obs.linear_zone_stable(g)))
            .collect(),
        critical_delta: obs.critical_delta(obs.gain_small),
        delta: obs.delta,
        inertia_ratio: (lo, hi),
        loop_gain: (base, base / sigma_inf),
        scaling_after_tf: 1.0 / p.performance.sigma_inf(),
        jerk: (jerk, obs.q3 * obs.gain_small, obs.q3 * obs.gain_large),
    })
}

/// Bandwidth of the offline momentum observer of the report (1/s).
pub const MOMENTUM_DIAGNOSTIC_GAIN: f64 = 200.0;

/// RMS(F - F_obs)/RMS(F) of a momentum observer (bandwidth
/// [`MOMENTUM_DIAGNOSTIC_GAIN`]) on `arm`, run on the logged true q, v and
/// applied torque, over t >= from, per joint: what a dynamic friction
/// estimate can do where a static map cannot. `arm` is the plant the trace
/// comes from ([`Scenario::arm`]).
pub fn momentum_observer_ratio(arm: &TwoLinkArm, trace: &Trace, from: f64) -> [f64; 2] {
    if trace.len() < 2 || trace.joints() != 2 {
        return [f64::NAN; 2];
    }
    let ts = trace.row(1).t() - trace.row(0).t();
    let Ok(mut obs) = MomentumObserver::new(armctl::U2, MOMENTUM_DIAGNOSTIC_GAIN, ts) else {
        return [f64::NAN; 2];
    };
    let mut tau = Vector2::zeros();
    let (mut e2, mut f2) = ([0.0; 2], [0.0; 2]);
    for r in trace.rows() {
        let q = Vector2::new(r.q(0), r.q(1));
        let v = Vector2::new(r.v(0), r.v(1));
        let est = obs.update(arm, &q, &v, &tau);
        // Each step integrates up to this row under the torque held since the previous one.
        tau = Vector2::new(r.tau(0), r.tau(1));
        if r.t() >= from {
            for i in 0..2 {
                e2[i] += (r.friction(i) - est[i]).powi(2);
                f2[i] += r.friction(i).powi(2);
            }
        }
    }
    [(e2[0] / f2[0]).sqrt(), (e2[1] / f2[1]).sqrt()]
}

/// The repaired loop linearised and sampled, per joint (mechanism 4).
///
/// With P = M(q), the exact law and an exact rigid-body model, every joint
/// is the double integrator q'' = u - d_hat + d. Linearised about the
/// reference (after tf, sigma constant; the exact law's sigma cancels), the
/// law is u = -k_v v_hat - k_p q with c1 = alpha1 + alpha2 r sig_eps^(r-1)
/// (the surface's largest slope), k_s = k2 + k1 delta^(gamma - 1) (the
/// reaching law's slope, fal's linear zone), k_v = c1 + k_s, k_p = c1 k_s.
/// The ZOH plant (q, v) and the ESO's prediction (3 states) make a
/// 5-state linear discrete system; with the true velocity, 2 states.
#[derive(Debug, Clone)]
pub struct SampledLoop {
    /// Control period (s).
    pub period: f64,
    /// ESO bandwidth (1/s).
    pub bandwidth: f64,
    /// Position gain k_p (1/s^2).
    pub kp: f64,
    /// Velocity gain k_v (1/s).
    pub kv: f64,
    /// Eigenvalues of the sampled loop with the ESO.
    pub eigenvalues: Vec<nalgebra::Complex<f64>>,
    /// Spectral radius with the ESO (< 1: stable).
    pub radius: f64,
    /// Spectral radius with the true velocity.
    pub radius_true_velocity: f64,
    /// Spectral radius with the same observer *without* the model's
    /// acceleration as input (a pure differentiator: it must infer the
    /// loop's acceleration from the positions, as the ASMO does).
    pub radius_without_model_input: f64,
}

/// The linear gains (k_p, k_v) of the exact law about the reference, at
/// abs(X) = sig_eps: beta = c1 is frozen below it, while sig^r's own slope
/// in s grows without bound towards X = 0, so the nonlinear loop has no
/// linearisation at the origin; below sig_eps its gain is higher, above it
/// lower (docs/MODEL.md 9b).
pub fn linear_gains(p: &FaftpcParameters) -> (f64, f64) {
    let c1 = p.alpha1 + p.alpha2 * p.r * p.sig_eps.powf(p.r - 1.0);
    let slope = match p.switching {
        Switching::Fal { gamma, delta } => delta.powf(gamma - 1.0),
        // sign(s) has no slope; its discrete effect is a chattering of
        // k1 T per sample, not a gain.
        Switching::Sign {} => 0.0,
    };
    let ks = p.k2 + p.k1 * slope;
    (c1 * ks, c1 + ks)
}

/// The sampled loop of `p` at `period` with an ESO of `bandwidth`.
pub fn sampled_loop(p: &FaftpcParameters, period: f64, bandwidth: f64) -> SampledLoop {
    let (kp, kv) = linear_gains(p);
    let (eigenvalues, radius) = loop_eigenvalues(kp, kv, period, bandwidth, true);
    let (_, radius_without_model_input) = loop_eigenvalues(kp, kv, period, bandwidth, false);
    let t = period;
    let true_velocity = nalgebra::Matrix2::new(
        1.0 - 0.5 * t * t * kp,
        t - 0.5 * t * t * kv,
        -t * kp,
        1.0 - t * kv,
    );
    let radius_true_velocity = true_velocity
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max);
    SampledLoop {
        period,
        bandwidth,
        kp,
        kv,
        eigenvalues,
        radius,
        radius_true_velocity,
        radius_without_model_input,
    }
}

/// The smallest observer bandwidth (1/s, to 1 %) for which the sampled loop
/// without the model input is stable (spectral radius < 1), searched in
/// [1, 1e5]; None if there is none.
pub fn minimum_bandwidth_without_model_input(p: &FaftpcParameters, period: f64) -> Option<f64> {
    let (kp, kv) = linear_gains(p);
    minimum_stable_bandwidth(|w| loop_eigenvalues(kp, kv, period, w, false).1 < 1.0)
}

/// As [`minimum_bandwidth_without_model_input`] with the law acting on the
/// observer's prediction xbar_k (made at t_(k-1), before q(t_k) is seen)
/// instead of the corrected estimate: one sample more of delay, the form of
/// a prediction estimator. Not what the controller does; it tells which
/// assumption gives which threshold.
pub fn minimum_bandwidth_with_predicted_estimate(p: &FaftpcParameters, period: f64) -> Option<f64> {
    let (kp, kv) = linear_gains(p);
    minimum_stable_bandwidth(|w| predicted_estimate_radius(kp, kv, period, w) < 1.0)
}

/// The spectral radius of the sampled loop without model input with the law
/// on the prediction: u = -kv xbar2 - kp q.
fn predicted_estimate_radius(kp: f64, kv: f64, period: f64, bandwidth: f64) -> f64 {
    let (phi, _) = joint_model(period);
    let s = correction_map(bandwidth, period);
    // a_k = -kp q - kv xbar2.
    let mut c = nalgebra::SMatrix::<f64, 1, 5>::zeros();
    c[(0, 0)] = -kp;
    c[(0, 3)] = -kv;
    // xbar+ = Phi (xbar + K (q - xbar1)).
    loop_matrix(&c, &(phi * s), period)
        .complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// The 3 x 5 map S of the ESO's correction, xhat = S y for the sampled
/// loop's state y = (q, v, xbar1, xbar2, xbar3): xhat = xbar + K (q -
/// xbar1), K the current-estimator gain for `bandwidth`.
fn correction_map(bandwidth: f64, period: f64) -> nalgebra::SMatrix<f64, 3, 5> {
    let k = current_estimator_gain(bandwidth, period);
    let mut s = nalgebra::SMatrix::<f64, 3, 5>::zeros();
    for i in 0..3 {
        s[(i, 0)] = k[i];
        s[(i, 2 + i)] += 1.0;
        s[(i, 2)] -= k[i];
    }
    s
}

/// The sampled loop's 5 x 5 matrix on y = (q, v, xbar1, xbar2, xbar3): the
/// joint as a double integrator under the acceleration a = c y held over
/// the period `t` (zero-order hold), and the ESO's next prediction
/// xbar+ = `prediction` y.
fn loop_matrix(
    c: &nalgebra::SMatrix<f64, 1, 5>,
    prediction: &nalgebra::SMatrix<f64, 3, 5>,
    t: f64,
) -> nalgebra::SMatrix<f64, 5, 5> {
    let mut a = nalgebra::SMatrix::<f64, 5, 5>::zeros();
    a[(0, 0)] = 1.0;
    a[(0, 1)] = t;
    a[(1, 1)] = 1.0;
    for j in 0..5 {
        a[(0, j)] += 0.5 * t * t * c[(0, j)];
        a[(1, j)] += t * c[(0, j)];
    }
    for i in 0..3 {
        for j in 0..5 {
            a[(2 + i, j)] = prediction[(i, j)];
        }
    }
    a
}

/// The smallest w in [1, 1e5] (to 1 %) with `stable(w)`, stability assumed
/// to hold from some w on.
fn minimum_stable_bandwidth(stable: impl Fn(f64) -> bool) -> Option<f64> {
    let (mut lo, mut hi) = (1.0f64, 1e5f64);
    if !stable(hi) {
        return None;
    }
    if stable(lo) {
        return Some(lo);
    }
    while hi / lo > 1.01 {
        let mid = (lo * hi).sqrt();
        if stable(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Eigenvalues and spectral radius of the 5-state sampled loop; with
/// `model_input` the ESO is predicted with the model's acceleration and the
/// law compensates -d_hat, without it the observer is predicted with no
/// input and nothing is compensated.
fn loop_eigenvalues(
    kp: f64,
    kv: f64,
    period: f64,
    bandwidth: f64,
    model_input: bool,
) -> (Vec<nalgebra::Complex<f64>>, f64) {
    let (phi, gamma) = joint_model(period);
    // State y = (q, v, xbar1, xbar2, xbar3). At a sample: xhat = xbar +
    // K (q - xbar1); u = -kv xhat2 - kp q; a = u - xhat3 (the model's
    // acceleration with the compensation); q'' = a (d = 0: the disturbance
    // is an input, not a state).
    // xhat = S y with S the 3 x 5 map.
    let s = correction_map(bandwidth, period);
    // a = c y.
    let compensation = if model_input { 1.0 } else { 0.0 };
    let mut c = nalgebra::SMatrix::<f64, 1, 5>::zeros();
    c[(0, 0)] = -kp;
    for j in 0..5 {
        c[(0, j)] += -kv * s[(1, j)] - compensation * s[(2, j)];
    }
    // ESO prediction: xbar+ = Phi xhat + Gamma a.
    let a = loop_matrix(&c, &(phi * s + gamma * c * compensation), period);
    let eigenvalues: Vec<_> = a.complex_eigenvalues().iter().copied().collect();
    let radius = eigenvalues.iter().map(|z| z.norm()).fold(0.0, f64::max);
    (eigenvalues, radius)
}

/// What the previous repaired design's sgn-form ASMO could follow, against
/// what its closed loop asked for, from a run of it (mechanism 4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObserverSlew {
    /// q3 L at the small gain (rad/s^3): the fastest the acceleration
    /// state z2 can move (its rate is q3 L sgn(.)).
    pub slew: f64,
    /// The largest abs(acceleration) of the first sample over every joint,
    /// from the logged true velocity (rad/s^2).
    pub first_acceleration: f64,
    /// first_acceleration / slew (s): how long z2 needs to reach it.
    pub catch_up: f64,
    /// The worse joint's abs(v - v_hat) at 10 ms (rad/s) and abs(v) there.
    pub velocity_error_10ms: (f64, f64),
}

/// [`ObserverSlew`] of an ASMO with parameters `obs` on a logged run (of
/// any number of joints).
pub fn observer_slew(obs: &AsmoParameters, trace: &Trace) -> Option<ObserverSlew> {
    if trace.len() < 12 {
        return None;
    }
    let (r0, r1) = (trace.row(0), trace.row(1));
    let ts = r1.t() - r0.t();
    let joints = trace.joints();
    let first_acceleration = (0..joints)
        .map(|i| ((r1.v(i) - r0.v(i)) / ts).abs())
        .fold(0.0, f64::max);
    let slew = obs.q3 * obs.gain_small;
    let r10 = trace.rows().find(|r| r.t() >= 0.01 - 1e-12)?;
    let (mut ev, mut v) = (0.0f64, 0.0f64);
    for i in 0..joints {
        let e = (r10.v(i) - r10.v_est(i)).abs();
        if e > ev {
            ev = e;
            v = r10.v(i).abs();
        }
    }
    Some(ObserverSlew {
        slew,
        first_acceleration,
        catch_up: first_acceleration / slew,
        velocity_error_10ms: (ev, v),
    })
}
/// Samples closer than this (s) belong to one burst at the torque limit.
pub const BURST_GAP: f64 = 0.01;

/// A stretch of samples with some joint at its torque limit.
#[derive(Debug, Clone, PartialEq)]
pub struct LimitBurst {
    /// First sample at the limit (s).
    pub start: f64,
    /// Last sample at the limit (s).
    pub end: f64,
    /// The last velocity reversal (joint, 0-based, and time) at or before
    /// `start`, if any.
    pub reversal: Option<(usize, f64)>,
    /// The largest abs(v_hat - v) of either joint over the 100 ms before `start` (rad/s).
    pub velocity_error: f64,
}

/// The bursts at the torque limit (abs(tau_i) >= limit_i (1 - 1e-9)) from
/// `after` on, samples within [`BURST_GAP`] merged.
pub fn limit_bursts(t: &Trace, limit: &[f64], after: f64) -> Vec<LimitBurst> {
    let n = t.joints().min(limit.len());
    let rows: Vec<_> = t.rows().collect();
    let at_limit: Vec<usize> = rows
        .iter()
        .enumerate()
        .filter(|(_, x)| {
            x.t() >= after && (0..n).any(|i| x.tau(i).abs() >= limit[i] * (1.0 - 1e-9))
        })
        .map(|(k, _)| k)
        .collect();
    let mut spans: Vec<(usize, usize)> = Vec::new();
    for k in at_limit {
        match spans.last_mut() {
            Some(last) if rows[k].t() - rows[last.1].t() <= BURST_GAP + 1e-12 => last.1 = k,
            _ => spans.push((k, k)),
        }
    }
    spans
        .into_iter()
        .map(|(a, b)| {
            let start = rows[a].t();
            let reversal = (1..=a).rev().find_map(|k| {
                (0..n)
                    .find(|&i| rows[k - 1].v(i) * rows[k].v(i) < 0.0)
                    .map(|i| (i, rows[k].t()))
            });
            let velocity_error = rows
                .iter()
                .filter(|x| x.t() >= start - 0.1 && x.t() <= start)
                .flat_map(|x| (0..n).map(move |i| (x.v_est(i) - x.v(i)).abs()))
                .filter(|v| v.is_finite())
                .fold(0.0, f64::max);
            LimitBurst {
                start,
                end: rows[b].t(),
                reversal,
                velocity_error,
            }
        })
        .collect()
}

/// The largest abs(tau_i)/limit_i over the samples from `after` on.
pub fn largest_limit_fraction(t: &Trace, limit: &[f64], after: f64) -> f64 {
    let n = t.joints().min(limit.len());
    t.rows()
        .filter(|x| x.t() >= after)
        .flat_map(|x| (0..n).map(move |i| x.tau(i).abs() / limit[i]))
        .fold(0.0, f64::max)
}
