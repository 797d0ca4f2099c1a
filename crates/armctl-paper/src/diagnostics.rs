//! The diagnostics that explain the sample-period study, computed from a
//! scenario (its arm, its controller's parameters, its reference), and the
//! offline momentum observer that shows what a dynamic friction estimate can do.

use crate::scenarios::faftpc_parameters;
use armctl::control::faftpc::InertiaGain;
use armctl::estimation::MomentumObserver;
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
