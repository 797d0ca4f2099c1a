//! Accuracy of the open-loop arm: tolerance convergence and an independent
//! fixed-step solution.

use armctl::integrate::integrate_fixed;
use armctl::plant::TwoLinkArm;
use armctl::scenario::Scenario;
use armctl::sim::{ArmWithFriction, SimResult};

fn open_loop(rtol: f64, atol: f64) -> SimResult {
    let text = format!(
        "duration = 5.0\n[plant]\nq0 = [0.5, 0.5]\n[friction]\nmodel = \"lugre\"\n[controller]\nkind = \"none\"\n[sim]\nrtol = {rtol:e}\natol = {atol:e}\n"
    );
    let s = Scenario::from_toml_str(&text, "open-loop").unwrap();
    let r = s.simulate().unwrap();
    assert!(r.completed());
    r
}

fn max_q_diff(a: &SimResult, b: &SimResult) -> f64 {
    a.trace
        .rows()
        .zip(b.trace.rows())
        .map(|(x, y)| (x.q(0) - y.q(0)).abs().max((x.q(1) - y.q(1)).abs()))
        .fold(0.0, f64::max)
}

#[test]
fn open_loop_converges_as_tolerance_tightens() {
    let reference = open_loop(1e-13, 1e-15);
    let mut prev = f64::INFINITY;
    let mut errors = Vec::new();
    for (rtol, atol) in [(1e-5, 1e-7), (1e-6, 1e-8), (1e-8, 1e-10), (1e-10, 1e-12)] {
        let e = max_q_diff(&open_loop(rtol, atol), &reference);
        errors.push(e);
        assert!(e < prev, "error must shrink: {errors:?}");
        prev = e;
    }
    assert!(errors[1] < 1e-5, "default tolerances: {errors:?}");
    assert!(errors[3] < 1e-6, "rtol 1e-10: {errors:?}");
}

#[test]
fn adaptive_solution_matches_an_independent_fixed_step_solution() {
    // Fixed-step DP5 with h = 2 us (no error control, no step-size logic),
    // compared at every 1 ms sample with the adaptive run at rtol = 1e-10.
    let adaptive = open_loop(1e-10, 1e-12);
    let system = ArmWithFriction::new(
        TwoLinkArm::paper(),
        &[armctl::friction::FrictionModel::LuGre(Default::default()); 2],
    )
    .unwrap();
    let mut y = system.initial_state(&[0.5, 0.5], &[0.0, 0.0]).unwrap();
    let mut worst = 0.0f64;
    for (k, row) in adaptive.trace.rows().enumerate().skip(1) {
        integrate_fixed(&system, (k - 1) as f64 * 1e-3, k as f64 * 1e-3, 500, &mut y);
        worst = worst
            .max((row.q(0) - y[0]).abs())
            .max((row.q(1) - y[1]).abs());
    }
    assert!(worst < 1e-6, "max |q_adaptive - q_fixed| = {worst:e}");
}

#[test]
fn solver_work_snapshot() {
    // Deterministic speed check: the work at default tolerances for the
    // 5 s open-loop run. A change here means the integrator changed.
    let r = open_loop(1e-6, 1e-8);
    let s = r.solver;
    // One call for the initial step size, one for the first sample's first
    // slope (later ones follow from the last slope by the torque change),
    // six per attempted step.
    assert_eq!(s.rhs_calls, 1 + 1 + 6 * (s.accepted + s.rejected));
    // Recorded 2026-12-13: 6009 accepted, 437 rejected, 43677 calls (about
    // 8.7 per 1 ms sample) when every first slope was evaluated; 6009, 436
    // and 38672 (7.7 per sample) since. The band allows for libm
    // differences.
    assert!((5700..=6300).contains(&s.accepted), "{s:?}");
    assert!(s.rejected <= 600, "{s:?}");
}
