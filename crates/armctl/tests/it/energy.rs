//! Conservation laws of the arm.

use armctl::friction::{FrictionModel, LuGreParameters};
use armctl::integrate::{DormandPrince, Integrator};
use armctl::plant::TwoLinkArm;
use armctl::sim::{ArmWithFriction, PlantState};

fn run(
    system: &ArmWithFriction,
    mut y: PlantState,
    duration: f64,
    rtol: f64,
    atol: f64,
) -> Vec<PlantState> {
    let mut solver = DormandPrince::new(rtol, atol).unwrap();
    let mut out = vec![y];
    let ts = 1e-2;
    for k in 0..(duration / ts).round() as usize {
        solver
            .integrate(system, k as f64 * ts, (k + 1) as f64 * ts, &mut y)
            .unwrap();
        out.push(y);
    }
    out
}

#[test]
fn frictionless_unforced_arm_conserves_energy() {
    let system = ArmWithFriction::new(TwoLinkArm::paper(), &[FrictionModel::None; 2]).unwrap();
    let y0 = system.initial_state(&[0.5, 0.5], &[1.0, -2.0]).unwrap();
    let e0 = system.mechanical_energy(&y0);
    let states = run(&system, y0, 10.0, 1e-12, 1e-14);
    let mut worst = 0.0f64;
    for y in &states {
        worst = worst.max(((system.mechanical_energy(y) - e0) / e0).abs());
    }
    assert!(worst <= 1e-8, "relative energy drift {worst:e}");
    // And the arm really moved (not a trivial pass).
    assert!((states.last().unwrap()[0] - 0.5).abs() > 0.1);
}

#[test]
fn energy_balance_with_lugre_friction() {
    // E(t) + W_friction(t) = E(0) + W_input(t) (here tau = 0).
    let system = ArmWithFriction::new(
        TwoLinkArm::paper(),
        &[FrictionModel::LuGre(LuGreParameters::default()); 2],
    )
    .unwrap();
    let y0 = system.initial_state(&[0.5, 0.5], &[0.0, 0.0]).unwrap();
    let e0 = system.mechanical_energy(&y0);
    let states = run(&system, y0, 5.0, 1e-10, 1e-12);
    let last = states.last().unwrap();
    assert!(
        last[6] > 1.0,
        "friction must have dissipated energy: {}",
        last[6]
    );
    for y in &states {
        let balance = system.mechanical_energy(y) + y[6] - y[7];
        assert!(
            (balance - e0).abs() < 1e-7 * e0.abs().max(1.0),
            "{balance} vs {e0}"
        );
    }
}

#[test]
fn dissipated_work_never_decreases_much() {
    // Friction work is not monotone for LuGre (the bristles store and return
    // energy mu0 z^2 / 2), but it is bounded below by minus that storage.
    let p = LuGreParameters::default();
    let system = ArmWithFriction::new(TwoLinkArm::paper(), &[FrictionModel::LuGre(p); 2]).unwrap();
    let y0 = system.initial_state(&[0.5, 0.5], &[0.0, 0.0]).unwrap();
    let states = run(&system, y0, 3.0, 1e-10, 1e-12);
    let zmax = p.fs / p.mu0;
    let stored_max = 2.0 * 0.5 * p.kappa * p.mu0 * zmax * zmax;
    let mut max_seen = 0.0f64;
    for y in &states {
        max_seen = max_seen.max(y[6]);
        assert!(y[6] >= max_seen - stored_max - 1e-9);
    }
}
