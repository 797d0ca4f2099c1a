//! The paper's controller in closed loop, and the reproduction's runs.

use armctl::metrics::{
    best_static_map_ratio, first_breach, friction_error_ratio, max_error_over_bound,
};
use armctl::scenario::Scenario;

fn load(text: &str) -> Scenario {
    Scenario::from_toml_str(text, "controller-test").unwrap()
}

fn surface_run(alpha2: f64) -> armctl::sim::SimResult {
    // Frictionless arm, plain error, exact law, true velocity, fine period,
    // a slow linear part (alpha1 = 1) so that the terminal part shows.
    load(&format!(
        "duration = 2.0\n[friction]\nmodel = \"none\"\n[plant]\nq0 = [0.1, -0.1]\n\
         [controller]\nkind = \"faftpc\"\nlaw = \"exact\"\nerror_mode = \"none\"\nvelocity = \"measured\"\n\
         switching = \"sign\"\nfriction_learning = {{ kind = \"sliding\", rate = 0.0 }}\nalpha1 = 1.0\nalpha2 = {alpha2}\nr = 0.5\n\
         [sensor]\nvelocity = true\n[sim]\ncontrol_period = 1e-4\nlog_every = 10\n"
    ))
    .simulate()
    .unwrap()
}

fn worst_error_after(r: &armctl::sim::SimResult, t0: f64) -> f64 {
    r.trace
        .rows()
        .filter(|x| x.t() >= t0)
        .map(|x| x.error(0).abs().max(x.error(1).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn exact_model_and_true_velocity_converge_in_finite_time() {
    // On the surface X' = -alpha1 X - alpha2 sig^r(X): with alpha2 = 2, r = 1/2
    // and X(0) = 0.1, X reaches 0 at T = 2 ln(1 + sqrt(0.1)/2) / alpha1 = 0.29 s
    // (after the finite reaching phase); with alpha2 = 0 only exponentially,
    // X = 0.1 exp(-t). At 1.5 s the terminal design sits at the sampling
    // floor while the linear one is still about 0.1 exp(-1.5) ~ 0.02 away.
    let terminal = surface_run(2.0);
    let linear = surface_run(0.0);
    assert!(terminal.completed() && linear.completed());
    let (et, el) = (
        worst_error_after(&terminal, 1.5),
        worst_error_after(&linear, 1.5),
    );
    // Measured 2026-12-13: 4.8e-5 (the sampled sign switching's floor at
    // 0.1 ms) against 2.4e-2 (= 0.1 exp(-1.5) x the reaching delay).
    assert!(et < 2e-4, "terminal: {et}");
    assert!(el > 1e-2 && el > 100.0 * et, "linear: {el}, terminal {et}");
}

#[test]
fn barrier_mode_keeps_the_error_inside_the_funnel_with_an_exact_model() {
    let s = load(
        "duration = 4.0\n[friction]\nmodel = \"none\"\n[plant]\nq0 = [0.5, 0.5]\n\
         [controller]\nkind = \"faftpc\"\nlaw = \"exact\"\nerror_mode = \"barrier\"\nvelocity = \"measured\"\n\
         friction_learning = { kind = \"sliding\", rate = 0.0 }\n[sensor]\nvelocity = true\n[sim]\ncontrol_period = 1e-4\nlog_every = 10\n",
    );
    let r = s.simulate().unwrap();
    assert!(r.completed());
    let ratio = max_error_over_bound(&r.trace);
    assert!(ratio < 1.0, "{ratio}");
    assert!(first_breach(&r.trace).is_none());
}

#[test]
fn barrier_mode_rejects_an_initial_error_outside_the_funnel() {
    let err = Scenario::from_toml_str(
        "[plant]\nq0 = [0.8, 1.0]\n[controller]\nkind = \"faftpc\"\nerror_mode = \"barrier\"\n",
        "exp2.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("plant.q0[0]") && err.contains("sigma(0)"),
        "{err}"
    );
}

#[test]
fn the_rejection_outside_the_funnel_keeps_its_structure_and_its_text() {
    let err = Scenario::from_toml_str(
        "[plant]\nq0 = [0.8, 1.0]\n[controller]\nkind = \"faftpc\"\nerror_mode = \"barrier\"\n",
        "exp2.toml",
    )
    .unwrap_err();
    // The position named is q0's own, not q0 minus the reference: on
    // joint 2 the paper's reference starts at 0.004 rad.
    let joint2 = Scenario::from_toml_str(
        "[plant]\nq0 = [0.0, 0.8]\n[controller]\nkind = \"faftpc\"\nerror_mode = \"barrier\"\n",
        "b.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(
        joint2.contains("`plant.q0[1]`: 0.8 (initial error q_d(0) - q0 = -0.7960 rad)"),
        "{joint2}"
    );
    // The text the CLI prints for this file.
    assert_eq!(
        err.to_string(),
        "exp2.toml: invalid value for `plant.q0[0]`: 0.8 (initial error q_d(0) - q0 = -0.8000 rad) (controller.error_mode = \"barrier\" needs |q_d(0) - q0| < sigma(0) = 0.7167 rad on every joint; use error_mode = \"scaled\" or a larger performance.sigma0)"
    );
    assert!(err.is_bad_input());
    let armctl::Error::ScenarioValidation { cause, .. } = err else {
        panic!("{err:?}");
    };
    let armctl::Error::OutsideFunnel {
        joint,
        position,
        initial_error,
        sigma0,
    } = *cause
    else {
        panic!("{cause:?}");
    };
    assert_eq!(joint, 0);
    assert_eq!(position, 0.8);
    assert!((initial_error + 0.8).abs() < 1e-12, "{initial_error}");
    assert!((sigma0 - 0.7167).abs() < 1e-4, "{sigma0}");
    // Alone, it reads as the invalid parameter it is.
    assert_eq!(
        armctl::Error::OutsideFunnel { joint, position, initial_error, sigma0 }.to_string(),
        format!("invalid parameter `plant.q0[0]` = 0.8 (initial error q_d(0) - q0 = -0.8000 rad): controller.error_mode = \"barrier\" needs |q_d(0) - q0| < sigma(0) = {sigma0:.4} rad on every joint; use error_mode = \"scaled\" or a larger performance.sigma0")
    );
}

#[test]
fn measured_velocity_needs_a_velocity_sensor() {
    let err = Scenario::from_toml_str(
        "[controller]\nkind = \"faftpc\"\nvelocity = \"measured\"\n",
        "v.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(err.contains("sensor.velocity"), "{err}");
}

#[test]
fn repaired_design_tracks_inside_the_funnel_at_1_ms_from_positions() {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/repaired/exp1-q0.2.toml"
    );
    let s = Scenario::from_path(std::path::Path::new(path)).unwrap();
    assert!(!s.spec.sensor.velocity);
    assert_eq!(s.spec.sim.control_period, 1e-3);
    let r = s.simulate().unwrap();
    assert!(r.completed());
    assert_eq!(r.trace.len(), 20_001);
    for row in r.trace.rows() {
        assert!(
            row.error(0).abs() < row.sigma() && row.error(1).abs() < row.sigma(),
            "t = {}",
            row.t()
        );
        assert!(row.tau(0).abs() <= 150.0 && row.tau(1).abs() <= 75.0);
    }
    // The friction estimate (fuzzy part plus the ESO's residual) is
    // dynamic: it beats the best static map of the *true* velocity, which
    // no static fuzzy system can (issue 14; the goal of 0.3 is scored in
    // the paper crate's tests).
    for i in 0..2 {
        let estimate = friction_error_ratio(&r.trace, i, 10.0);
        let bound = best_static_map_ratio(&r.trace, i, 10.0, 400);
        assert!(
            estimate.is_finite() && estimate < bound,
            "joint {i}: {estimate} vs {bound}"
        );
    }
}

/// A planar arm of `n` revolute joints about y (gravity in its plane),
/// links of 0.4 m and 1 kg with their centres half way, built in code.
pub(crate) fn planar_chain(n: usize) -> armctl::plant::SerialChain {
    use armctl::plant::{BodyInertia, ChainJoint, JointKind, Pose, SerialChain};
    use nalgebra::{Matrix3, Vector3};
    let joints = (0..n)
        .map(|i| ChainJoint {
            name: format!("j{}", i + 1),
            kind: JointKind::Revolute,
            axis: Vector3::new(0.0, -1.0, 0.0),
            origin: Pose {
                rotation: Matrix3::identity(),
                translation: Vector3::new(if i == 0 { 0.0 } else { 0.4 }, 0.0, 0.0),
            },
            body: BodyInertia {
                mass: 4.0 - i as f64,
                com: Vector3::new(0.2, 0.0, 0.0),
                inertia: Matrix3::from_diagonal(&Vector3::new(0.01, 0.1, 0.1)),
            },
            effort_limit: f64::INFINITY,
            velocity_limit: f64::INFINITY,
            position_limits: (f64::NEG_INFINITY, f64::INFINITY),
            damping: 0.0,
            friction: 0.0,
        })
        .collect();
    SerialChain::new("planar", joints).unwrap()
}

/// Runs the repaired preset (with one torque limit per joint of the arm) on
/// any arm `P` under LuGre friction at 1 ms from positions alone, tracking
/// a sine on every joint; the same code for the two-link arm and a chain.
fn run_repaired<P: armctl::plant::Plant>(
    arm: P,
    limit: &[f64],
    duration: f64,
) -> armctl::sim::SimResult
where
    nalgebra::DefaultAllocator: armctl::JointStorage<P::Dof>,
{
    use armctl::control::faftpc::{TorqueLimit, VelocitySource};
    use armctl::control::{Faftpc, FaftpcParameters};
    use armctl::friction::{FrictionModel, LuGreParameters};
    use armctl::joints::PerJoint;
    use armctl::sim::{ArmWithFriction, Reference, SimSettings, Simulation, SineSum, SineTerm};
    let n = nalgebra::Dim::value(&arm.dof());
    let mut params = FaftpcParameters::repaired();
    assert_eq!(params.velocity, VelocitySource::ExtendedState);
    assert!(params.uses_eso());
    params.torque_limit = TorqueLimit::ScaleFeedback {
        limit: PerJoint::each(limit.to_vec()),
    };
    let controller = Faftpc::new(params, arm.clone(), 1e-3).unwrap();
    let plant = ArmWithFriction::new(
        arm,
        &vec![FrictionModel::LuGre(LuGreParameters::default()); n],
    )
    .unwrap();
    let q0: Vec<f64> = (0..n).map(|i| 0.1 * (i as f64 + 1.0)).collect();
    let x0 = plant.initial_state(&q0, &vec![0.0; n]).unwrap();
    let reference = Reference::Sines(
        (0..n)
            .map(|i| SineSum {
                offset: 0.0,
                terms: vec![SineTerm {
                    amplitude: 0.2,
                    frequency: 1.0 + 0.5 * i as f64,
                    phase: 0.3 * i as f64,
                }],
            })
            .collect(),
    );
    Simulation::new(plant, x0, Box::new(controller))
        .with_reference(reference)
        .with_settings(SimSettings {
            duration,
            ..SimSettings::default()
        })
        .run()
        .unwrap()
}

#[test]
fn repaired_design_with_the_eso_runs_on_a_three_joint_chain() {
    // The n-joint FAFTPC with the ESO on Dyn: the ESO per joint, the model
    // terms 3 x 3 (Cholesky), the torque limit per joint.
    let r = run_repaired(planar_chain(3), &[150.0, 75.0, 40.0], 2.0);
    assert!(r.completed(), "{:?}", r.status);
    assert_eq!(r.trace.joints(), 3);
    assert_eq!(r.trace.len(), 2001);
    for row in r.trace.rows() {
        for (i, (tau, limit)) in row.tau_all().iter().zip([150.0, 75.0, 40.0]).enumerate() {
            assert!(
                tau.is_finite() && tau.abs() <= limit,
                "t = {}, joint {i}: {tau}",
                row.t()
            );
        }
        assert!(
            row.v_est_all().iter().all(|v| v.is_finite()),
            "t = {}",
            row.t()
        );
        assert!(
            row.friction_est_all().iter().all(|f| f.is_finite()),
            "t = {}",
            row.t()
        );
        // Inside the funnel throughout.
        assert!(
            row.error_all().iter().all(|e| e.abs() < row.sigma()),
            "t = {}",
            row.t()
        );
    }
    // It tracks: after the first half second every joint is within 0.05 rad.
    let worst = r
        .trace
        .rows()
        .filter(|x| x.t() >= 0.5)
        .flat_map(|x| x.error_all().iter().map(|e| e.abs()).collect::<Vec<_>>())
        .fold(0.0, f64::max);
    assert!(worst < 0.05, "{worst}");
    // The same generic code on the two-link arm (stack vectors).
    let two = run_repaired(armctl::plant::TwoLinkArm::paper(), &[150.0, 75.0], 0.2);
    assert!(two.completed() && two.trace.joints() == 2);
}

/// The repaired preset (with `limit` per joint) on the arm `arm`, written
/// once for any joint count: a sampled loop of `samples` periods of 1 ms
/// against the arm's own dynamics with a smooth Coulomb and viscous
/// friction the model does not know (semi-implicit Euler, 10 steps a
/// period), holding q = 0 from q0 = 0.1 rad per joint. Returns the
/// largest abs(tau) and the last abs(e) on every joint.
fn repaired_loop<P: armctl::plant::Plant + Clone>(
    arm: P,
    limit: &[f64],
    samples: usize,
) -> (f64, f64)
where
    nalgebra::DefaultAllocator: armctl::JointStorage<P::Dof>,
{
    use armctl::control::faftpc::TorqueLimit;
    use armctl::control::{Controller, Faftpc, FaftpcParameters, Measurement, ReferenceSample};
    use armctl::joints::PerJoint;
    use armctl::{joint_zeros, JointVector};
    use nalgebra::U1;
    let n = arm.dof();
    let mut params = FaftpcParameters::repaired();
    params.torque_limit = TorqueLimit::ScaleFeedback {
        limit: PerJoint::each(limit.to_vec()),
    };
    assert!(params.uses_eso());
    let mut c = Faftpc::new(params, arm.clone(), 1e-3).unwrap();
    let mut q = JointVector::<P::Dof>::from_element_generic(n, U1, 0.1);
    let mut v = joint_zeros(n);
    let r = ReferenceSample::zeros(n);
    let mut peak = 0.0f64;
    for k in 0..samples {
        let meas = Measurement {
            q: q.clone(),
            v: None,
        };
        let out = c.update(k as f64 * 1e-3, &meas, &r);
        assert!(
            out.tau.iter().all(|x| x.is_finite()),
            "sample {k}: {}",
            out.tau
        );
        for (i, l) in limit.iter().enumerate() {
            assert!(
                out.tau[i].abs() <= *l,
                "sample {k}, joint {i}: {}",
                out.tau[i]
            );
        }
        let estimates = [out.velocity_estimate, out.friction_estimate];
        for x in estimates.iter().flatten() {
            assert!(x.iter().all(|x| x.is_finite()), "sample {k}: {x}");
        }
        peak = peak.max(out.tau.amax());
        for _ in 0..10 {
            let friction = v.map(|x| 0.5 * (x / 1e-2).tanh() + 0.2 * x);
            let a = arm.forward_dynamics(&q, &v, &(&out.tau - friction));
            v += a * 1e-4;
            q += &v * 1e-4;
        }
    }
    (peak, q.amax())
}

#[test]
fn the_repaired_preset_with_the_eso_runs_on_a_three_joint_chain() {
    // Dyn: the ESO on every joint, the 3 x 3 model terms by Cholesky.
    let (peak, error) = repaired_loop(planar_chain(3), &[150.0, 75.0, 40.0], 1000);
    assert!(peak > 0.0 && peak <= 150.0, "{peak}");
    assert!(error < 0.01, "{error}");
    // The same code on the two-link arm (U2, stack vectors).
    let (peak, error) = repaired_loop(armctl::plant::TwoLinkArm::paper(), &[150.0, 75.0], 1000);
    assert!(
        peak > 0.0 && peak <= 150.0 && error < 0.01,
        "{peak} {error}"
    );
}

#[test]
fn the_two_link_torque_limit_is_refused_on_three_joints() {
    // The preset's limit is the two-link arm's: on a chain of another
    // size it must be given per joint, and the message names the key.
    use armctl::control::{Faftpc, FaftpcParameters};
    let err = Faftpc::new(FaftpcParameters::repaired(), planar_chain(3), 1e-3)
        .unwrap_err()
        .to_string();
    assert!(err.contains("torque_limit.limit"), "{err}");
}
