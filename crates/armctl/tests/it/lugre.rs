//! LuGre reference behaviours (Canudas de Wit et al. 1995), on a unit mass,
//! with the classic parameter set (mu0 = 1e5).

use armctl::friction::{Friction, FrictionModel, LuGreParameters};
use armctl::integrate::{DormandPrince, Integrator, OdeSystem};
use nalgebra::{SVector, Vector3};

/// Unit mass with LuGre friction, state (x, v, z), driven by force(t, x).
struct Mass<F: Fn(f64, f64) -> f64> {
    friction: FrictionModel,
    force: F,
}

impl<F: Fn(f64, f64) -> f64> OdeSystem<nalgebra::U3> for Mass<F> {
    fn rhs(&self, t: f64, y: &Vector3<f64>) -> Vector3<f64> {
        let f = self.friction.torque(y[1], y[2]);
        Vector3::new(
            y[1],
            (self.force)(t, y[0]) - f,
            self.friction.deflection_rate(y[1], y[2]),
        )
    }
}

fn simulate<F: Fn(f64, f64) -> f64>(
    m: &Mass<F>,
    duration: f64,
    ts: f64,
) -> Vec<(f64, Vector3<f64>)> {
    let mut solver = DormandPrince::new(1e-8, 1e-12).unwrap();
    let mut y = Vector3::zeros();
    let mut out = vec![(0.0, y)];
    for k in 0..(duration / ts).round() as usize {
        let t0 = k as f64 * ts;
        solver.integrate(m, t0, t0 + ts, &mut y).unwrap();
        out.push((t0 + ts, y));
    }
    out
}

fn classic() -> FrictionModel {
    FrictionModel::LuGre(LuGreParameters::canudas_de_wit())
}

#[test]
fn presliding_displacement_is_spring_like() {
    // A force ramped to 0.9 N (below fc = 1 and fs = 1.5), then held: the mass
    // creeps by about F / mu0 and stops, like a spring.
    // Quasi-statically (v -> 0, so mu0 h(v) = fs, and mu0 z = F), Eq. 7 gives
    // dx = dz / (1 - mu0 z / fs), so x = -(fs / mu0) ln(1 - F / fs): about
    // F / mu0 for small F, softening as F approaches fs.
    let mut xs = Vec::new();
    for target in [0.3, 0.6, 0.9] {
        let m = Mass {
            friction: classic(),
            force: move |t: f64, _x: f64| target * t.min(1.0),
        };
        let out = simulate(&m, 3.0, 1e-3);
        let (_, y) = out.last().unwrap();
        let analytic = -(1.5 / 1e5) * (1.0 - target / 1.5f64).ln();
        assert!(
            (y[0] - analytic).abs() < 0.02 * analytic,
            "F = {target}: x = {:e}, analytic {analytic:e}",
            y[0]
        );
        assert!(
            (y[0] - target / 1e5).abs() < 0.6 * target / 1e5,
            "about F/mu0"
        );
        assert!(y[1].abs() < 1e-6, "should stick: v = {:e}", y[1]);
        xs.push(y[0]);
    }
    assert!(xs[0] < xs[1] && xs[1] < xs[2], "{xs:?}");
}

#[test]
fn spring_pulled_mass_shows_stick_slip() {
    // Unit mass, spring k = 2 N/m whose end moves at 0.1 m/s.
    let m = Mass {
        friction: classic(),
        force: |t: f64, x: f64| 2.0 * (0.1 * t - x),
    };
    let out = simulate(&m, 30.0, 1e-3);
    let after: Vec<f64> = out
        .iter()
        .filter(|(t, _)| *t > 5.0)
        .map(|(_, y)| y[1])
        .collect();
    let stuck = after.iter().filter(|v| v.abs() < 1e-3).count() as f64 / after.len() as f64;
    let vmax = after.iter().cloned().fold(0.0f64, f64::max);
    // Count slips: upward crossings of v = 0.05.
    let slips = after
        .windows(2)
        .filter(|w| w[0] < 0.05 && w[1] >= 0.05)
        .count();
    assert!(stuck > 0.2, "fraction of time stuck: {stuck}");
    assert!(
        vmax > 0.1,
        "slip speed must overshoot the drive speed: {vmax}"
    );
    assert!(slips >= 3, "slips: {slips}");
}

#[test]
fn frictional_lag_widens_with_frequency() {
    // Velocity imposed as v = 1e-3 (cos(w t) + 1.5): the friction force
    // differs between accelerating and decelerating at the same velocity.
    let width = |w: f64| {
        let f = classic();
        let p = LuGreParameters::canudas_de_wit();
        struct Bristle {
            f: FrictionModel,
            w: f64,
        }
        impl OdeSystem<nalgebra::U1> for Bristle {
            fn rhs(&self, t: f64, z: &SVector<f64, 1>) -> SVector<f64, 1> {
                let v = 1e-3 * ((self.w * t).cos() + 1.5);
                SVector::<f64, 1>::new(self.f.deflection_rate(v, z[0]))
            }
        }
        let sys = Bristle { f, w };
        let mut solver = DormandPrince::new(1e-10, 1e-14).unwrap();
        let mut z = SVector::<f64, 1>::new(p.fs / p.mu0);
        let period = 2.0 * std::f64::consts::PI / w;
        // Settle for three periods, then sample the fourth at v = 1.5e-3
        // (cos = 0): once decelerating (w t = pi/2), once accelerating (3 pi/2).
        let mut t = 0.0;
        let mut forces = Vec::new();
        for phase in [
            3.0 * period + period / 4.0,
            3.0 * period + 3.0 * period / 4.0,
        ] {
            solver.integrate(&sys, t, phase, &mut z).unwrap();
            t = phase;
            let v = 1e-3 * ((w * t).cos() + 1.5);
            forces.push(f.torque(v, z[0]));
        }
        // Friction is larger while the velocity increases than while it
        // decreases (Canudas de Wit et al. 1995, Fig. 4).
        forces[1] - forces[0]
    };
    let (w1, w10, w25) = (width(1.0), width(10.0), width(25.0));
    assert!(w1 > 0.0 && w1 < w10 && w10 < w25, "{w1} {w10} {w25}");
}
