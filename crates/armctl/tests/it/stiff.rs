//! The stiff-capable integrator (ROS34PW2, `[sim] method`) on the arms: the
//! Panda open loop against a tight reference, its work counters, and the
//! automatic choice.

use armctl::integrate::IntegrationMethod;
use armctl::scenario::Scenario;
use armctl::sim::ArmSimulation;
use std::path::{Path, PathBuf};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// The Panda open loop of bench/pinocchio/panda_open_loop.toml (1 s, LuGre
/// on every joint, zero torque) with `method` at rtol, atol.
fn panda(method: IntegrationMethod, rtol: f64, atol: f64) -> ArmSimulation {
    let scenario = Scenario::from_path(&repo("bench/pinocchio/panda_open_loop.toml")).unwrap();
    let sim = scenario.assemble().unwrap();
    let settings = armctl::sim::SimSettings {
        rtol,
        atol,
        method,
        ..*sim.settings()
    };
    sim.with_settings(settings)
}

/// q(1 s) from SciPy's DOP853 at rtol 1e-11 with Pinocchio's aba
/// (`bench/pinocchio/panda_open_loop.py --method DOP853 --rtol 1e-11`).
fn reference() -> Vec<f64> {
    let text = std::fs::read_to_string(repo(
        "crates/armctl/tests/data/pinocchio/panda-open-loop-dop853.json",
    ))
    .unwrap();
    let json: serde_json::Value = serde_json::from_str(&text).unwrap();
    json["q"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

fn final_q(sim: &mut ArmSimulation) -> (Vec<f64>, armctl::integrate::SolverStats) {
    let run = sim.run().unwrap();
    assert!(run.completed(), "{:?}", run.status);
    let last = run.trace.last().unwrap();
    ((0..7).map(|i| last.q(i)).collect(), run.solver)
}

fn worst(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn the_panda_open_loop_agrees_with_the_tight_reference() {
    let reference = reference();
    // At the peer's tolerances and one decade looser, within 1e-6 rad of
    // DOP853 at rtol 1e-11 (measured: 3.1e-8 and 1.7e-7 rad).
    for (rtol, atol, bound) in [(1e-8, 1e-10, 2e-7), (1e-7, 1e-9, 1e-6)] {
        let mut sim = panda(IntegrationMethod::Rosenbrock, rtol, atol);
        assert_eq!(sim.integration_method(), IntegrationMethod::Rosenbrock);
        let (q, stats) = final_q(&mut sim);
        let err = worst(&q, &reference);
        assert!(err < bound, "rtol {rtol}: {err:e} rad, {stats:?}");
        // Solver statistics: a deterministic speed check (one Jacobian a
        // starting point, four right-hand sides a step and one slope a
        // control interval, no derived slopes). Measured at rtol 1e-8:
        // 9527 steps, 228 rejected, 38793 right-hand sides; at 1e-7: 4699,
        // 134, 19199. Ten times fewer right-hand sides than Dormand-Prince
        // at rtol 1e-8 (118232, below) would be the floor of the goal.
        assert_eq!(
            stats.rhs_calls,
            stats.jacobians + 3 * (stats.accepted + stats.rejected) + 1
        );
        let budget = if rtol == 1e-8 { 40_000 } else { 20_000 };
        assert!(stats.rhs_calls < budget, "{stats:?}");
    }
}

#[test]
fn dormand_prince_agrees_and_needs_three_times_the_work() {
    let reference = reference();
    let mut sim = panda(IntegrationMethod::DormandPrince, 1e-8, 1e-10);
    let (q, stats) = final_q(&mut sim);
    assert!(worst(&q, &reference) < 1e-8, "{:e}", worst(&q, &reference));
    // 118232 right-hand sides (SciPy's RK45 needs 111536): held to its
    // stability limit by joint 7's bristle damping.
    assert!(stats.rhs_calls > 100_000, "{stats:?}");
    let mut ros = panda(IntegrationMethod::Rosenbrock, 1e-8, 1e-10);
    let (q_ros, ros_stats) = final_q(&mut ros);
    assert!(worst(&q, &q_ros) < 2e-7, "{:e}", worst(&q, &q_ros));
    assert!(
        3 * ros_stats.rhs_calls < stats.rhs_calls,
        "{ros_stats:?} {stats:?}"
    );
}

#[test]
fn auto_picks_rosenbrock_for_the_panda_and_dormand_prince_for_the_two_link_arm() {
    let sim = panda(IntegrationMethod::Auto, 1e-8, 1e-10);
    assert_eq!(sim.integration_method(), IntegrationMethod::Rosenbrock);
    if let ArmSimulation::Chain(s) = &sim {
        // Joint 7's bristle damping: lambda Ts near 45 at 1 ms.
        let lambda_ts = s.plant().stiffness(s.initial_state()) * s.settings().control_period;
        assert!((30.0..60.0).contains(&lambda_ts), "{lambda_ts}");
    } else {
        panic!("the Panda is a chain");
    }
    // Every shipped two-link scenario stays on Dormand-Prince (their
    // results must not move), with a wide margin on the estimate.
    let mut n = 0;
    for dir in ["basic", "paper", "repaired"] {
        for entry in std::fs::read_dir(repo("scenarios").join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().and_then(|e| e.to_str()) != Some("toml") {
                continue;
            }
            let scenario = Scenario::from_path(&path).unwrap();
            if scenario.spec.plant.urdf.is_some() {
                continue;
            }
            let sim = scenario.assemble().unwrap();
            assert_eq!(
                sim.integration_method(),
                IntegrationMethod::DormandPrince,
                "{}",
                path.display()
            );
            if let ArmSimulation::TwoLink(s) = &sim {
                let lambda = s.plant().stiffness(s.initial_state());
                let ts = s.settings().control_period;
                assert!(
                    lambda * ts < armctl::integrate::AUTO_STIFFNESS_THRESHOLD / 5.0,
                    "{}: {lambda} 1/s at {ts} s",
                    path.display()
                );
            }
            n += 1;
        }
    }
    assert!(n >= 12, "{n}");
}

#[test]
fn the_method_key_is_validated_and_named() {
    let base = "duration = 0.01\n[controller]\nkind = \"pd\"\n[sim]\n";
    for (name, method) in [
        ("auto", IntegrationMethod::Auto),
        ("dormand-prince", IntegrationMethod::DormandPrince),
        ("rosenbrock", IntegrationMethod::Rosenbrock),
    ] {
        let s = Scenario::from_toml_str(&format!("{base}method = \"{name}\"\n"), "m.toml").unwrap();
        assert_eq!(s.settings().method, method);
        assert_eq!(method.name(), name);
        // The resolved scenario keeps it.
        assert!(
            s.to_toml().contains(&format!("method = \"{name}\"")),
            "{}",
            s.to_toml()
        );
    }
    for bad in ["\"radau\"", "1", "\"Rosenbrock\""] {
        let e = Scenario::from_toml_str(&format!("{base}method = {bad}\n"), "m.toml")
            .unwrap_err()
            .to_string();
        assert!(e.contains("method"), "{bad}: {e}");
    }
    let e = Scenario::from_toml_str(&format!("{base}method = \"radau\"\n"), "m.toml")
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("dormand-prince") && e.contains("rosenbrock"),
        "{e}"
    );
}

#[test]
fn the_two_link_arm_runs_on_rosenbrock_too() {
    // The paper's open loop (LuGre on both joints) for 2 s on either
    // method: the same motion to the tolerances.
    let text = "duration = 2.0\n[plant]\nq0 = [0.5, 0.5]\n[controller]\nkind = \"none\"\n[sim]\nrtol = 1e-8\natol = 1e-10\n";
    let run = |method: &str| {
        let s =
            Scenario::from_toml_str(&format!("{text}method = \"{method}\"\n"), "o.toml").unwrap();
        let mut sim = s.assemble().unwrap();
        let r = sim.run().unwrap();
        assert!(r.completed());
        let last = r.trace.last().unwrap();
        ([last.q(0), last.q(1)], r.solver)
    };
    let (dp, _) = run("dormand-prince");
    let (ros, stats) = run("rosenbrock");
    assert!(worst(&dp, &ros) < 1e-5, "{dp:?} {ros:?}");
    assert!(stats.jacobians > 0 && stats.factorizations >= stats.accepted);
}
