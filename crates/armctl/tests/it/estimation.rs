//! State estimation against the simulated arm.

use armctl::estimation::MomentumObserver;
use armctl::friction::{Friction, FrictionModel, LuGreParameters};
use armctl::integrate::{DormandPrince, Integrator};
use armctl::plant::{Plant, TwoLinkArm};
use armctl::sim::ArmWithFriction;
use nalgebra::Vector2;

#[test]
fn recovers_the_friction_of_the_simulated_arm() {
    // Open-loop arm with LuGre under a sinusoidal torque; the observer
    // sees exact q and v and must track F within its filter lag.
    let arm = TwoLinkArm::paper();
    let lugre = FrictionModel::LuGre(LuGreParameters::default());
    let mut sys = ArmWithFriction::new(arm, &[lugre; 2]).unwrap();
    let mut y = sys.initial_state(&[0.1, 0.2], &[0.0, 0.0]).unwrap();
    let mut solver = DormandPrince::new(1e-9, 1e-11).unwrap();
    let ts = 1e-3;
    let mut obs = MomentumObserver::new(armctl::U2, 100.0, ts).unwrap();
    let (mut err2, mut f2) = (0.0, 0.0);
    let mut tau = Vector2::zeros();
    for k in 0..5000 {
        let t = k as f64 * ts;
        let q = Vector2::new(y[0], y[1]);
        let v = Vector2::new(y[2], y[3]);
        let est = obs.update(&arm, &q, &v, &tau);
        let f = Vector2::new(lugre.torque(y[2], y[4]), lugre.torque(y[3], y[5]));
        if t > 1.0 {
            err2 += (est - f).norm_squared();
            f2 += f.norm_squared();
        }

        tau = arm.gravity(&q) + Vector2::new(8.0 * (2.0 * t).sin(), 3.0 * (3.0 * t).cos());
        sys.tau = tau;
        solver.integrate(&sys, t, t + ts, &mut y).unwrap();
    }
    // LuGre's damping term gives short spikes at velocity reversals
    // (about 10 N m here) that a 100 1/s filter smooths; in RMS the
    // estimate is close (measured 0.21).
    let ratio = (err2 / f2).sqrt();
    assert!(ratio < 0.25, "RMS error ratio {ratio}");
}
