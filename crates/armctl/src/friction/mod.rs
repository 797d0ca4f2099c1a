//! Joint friction models: none, Coulomb + viscous, static Stribeck and
//! LuGre (paper Eq. 7-9).
//!
//! Every model is written per joint as a function of the joint velocity `v`
//! (rad/s) and, for LuGre, the bristle deflection `z` (rad), which is part of
//! the plant state. Torques are in N m.

use crate::elementary::gaussian;
use crate::error::{require_nonnegative, require_positive, Error, Result};
use serde::{Deserialize, Serialize};

/// One joint's friction law.
pub trait Friction {
    /// Whether the model has internal state (the bristle deflection).
    fn has_state(&self) -> bool;
    /// d(bristle_deflection)/dt (rad/s); 0 for static models.
    fn deflection_rate(&self, velocity: f64, bristle_deflection: f64) -> f64;
    /// Friction torque opposing the motion (N m).
    fn torque(&self, velocity: f64, bristle_deflection: f64) -> f64;
    /// The torque in steady sliding at constant velocity (N m).
    fn steady_state_torque(&self, velocity: f64) -> f64;
    /// (torque, deflection rate) together, sharing the Stribeck curve (the
    /// plant's right-hand side needs both).
    fn torque_and_rate(&self, velocity: f64, bristle_deflection: f64) -> (f64, f64) {
        (
            self.torque(velocity, bristle_deflection),
            self.deflection_rate(velocity, bristle_deflection),
        )
    }
    /// The bristle deflection in steady sliding at `velocity` (0 if stateless).
    fn steady_state_deflection(&self, velocity: f64) -> f64;
}

/// LuGre parameters (paper Table 1, read as in NOTES).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LuGreParameters {
    /// Coulomb torque tau_fc (N m).
    pub fc: f64,
    /// Stiction torque tau_fs (N m).
    pub fs: f64,
    /// Bristle stiffness mu0 (N m/rad).
    pub mu0: f64,
    /// Bristle damping mu1 (N m s/rad).
    pub mu1: f64,
    /// Viscous coefficient mu2 (N m s/rad).
    pub mu2: f64,
    /// Stribeck velocity v_s (rad/s).
    pub vs: f64,
    /// Friction factor kappa (dimensionless; not given in the paper: 1).
    pub kappa: f64,
}

impl Default for LuGreParameters {
    /// Table 1: fc = 1, fs = 1.5, mu0 = 1e3, mu1 = sqrt(1e5), mu2 = 0.4,
    /// vs = 0.001; kappa = 1.
    fn default() -> Self {
        Self {
            fc: 1.0,
            fs: 1.5,
            mu0: 1e3,
            mu1: 1e5f64.sqrt(),
            mu2: 0.4,
            vs: 1e-3,
            kappa: 1.0,
        }
    }
}

impl LuGreParameters {
    /// The classic set of Canudas de Wit et al. (1995): mu0 = 1e5.
    pub fn canudas_de_wit() -> Self {
        Self {
            mu0: 1e5,
            ..Self::default()
        }
    }

    /// Validates: fc, fs, mu0, vs, kappa > 0; mu1, mu2 >= 0; fs >= fc.
    pub fn validate(&self) -> Result<()> {
        let f = |name: &str| name.to_string();
        require_positive(&f("fc"), self.fc)?;
        require_positive(&f("fs"), self.fs)?;
        require_positive(&f("mu0"), self.mu0)?;
        require_nonnegative(&f("mu1"), self.mu1)?;
        require_nonnegative(&f("mu2"), self.mu2)?;
        require_positive(&f("vs"), self.vs)?;
        require_positive(&f("kappa"), self.kappa)?;
        if self.fs < self.fc {
            return Err(Error::invalid(
                f("fs"),
                self.fs,
                format!("must be >= fc = {}", crate::input::number(self.fc)),
            ));
        }
        Ok(())
    }

    /// mu0 h(v) = fc + (fs - fc) exp(-(v/vs)^2) (Eq. 8), the Stribeck curve (N m).
    #[inline]
    pub fn stribeck(&self, v: f64) -> f64 {
        // Beyond |v| = 27.32 vs, (v/vs)^2 > 746 and the exponential is exactly
        // 0 (see `gaussian`): the curve is fc, and the division is skipped.
        // Bit-identical to the formula (tested).
        if v.abs() > 27.32 * self.vs {
            return self.fc;
        }
        let r = v / self.vs;
        self.fc + (self.fs - self.fc) * gaussian(r)
    }
}

/// Coulomb + viscous friction, F = fc sat(v / v_reg) + viscous v.
///
/// The Coulomb term is regularised by a linear zone of half-width `v_reg`:
/// an exact sign function makes the right-hand side discontinuous at v = 0,
/// where an error-controlled integrator would collapse its step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CoulombViscousParameters {
    /// Coulomb torque (N m).
    pub fc: f64,
    /// Viscous coefficient (N m s/rad).
    pub viscous: f64,
    /// Half-width of the linear zone replacing sign(v) (rad/s).
    pub v_reg: f64,
}

impl Default for CoulombViscousParameters {
    /// fc and viscous as in Table 1 (1, 0.4); v_reg = 1e-3 rad/s (the
    /// Stribeck velocity).
    fn default() -> Self {
        Self {
            fc: 1.0,
            viscous: 0.4,
            v_reg: 1e-3,
        }
    }
}

/// Static Stribeck friction, F = sat(v / v_reg) (fc + (fs - fc) exp(-(v/vs)^2)) + viscous v.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StribeckParameters {
    /// Coulomb torque (N m).
    pub fc: f64,
    /// Stiction torque (N m).
    pub fs: f64,
    /// Stribeck velocity (rad/s).
    pub vs: f64,
    /// Viscous coefficient (N m s/rad).
    pub viscous: f64,
    /// Half-width of the linear zone replacing sign(v) (rad/s).
    pub v_reg: f64,
}

impl Default for StribeckParameters {
    /// Table 1's fc, fs, vs, mu2; v_reg = 1e-4 rad/s (below vs).
    fn default() -> Self {
        Self {
            fc: 1.0,
            fs: 1.5,
            vs: 1e-3,
            viscous: 0.4,
            v_reg: 1e-4,
        }
    }
}

/// The partial derivatives of one joint's friction at (v, z), for a stiff
/// integrator's Jacobian ([`FrictionModel::derivatives`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FrictionDerivatives {
    /// dF/dv (N m s/rad).
    pub torque_v: f64,
    /// dF/dz (N m/rad).
    pub torque_z: f64,
    /// d(dz/dt)/dv (dimensionless).
    pub rate_v: f64,
    /// d(dz/dt)/dz (1/s).
    pub rate_z: f64,
}

/// A joint's friction model, dispatched statically by `match`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FrictionModel {
    /// No friction.
    None,
    /// Coulomb + viscous.
    CoulombViscous(CoulombViscousParameters),
    /// Static Stribeck curve.
    Stribeck(StribeckParameters),
    /// LuGre (Eq. 7-9).
    LuGre(LuGreParameters),
}

impl FrictionModel {
    /// The partial derivatives of the torque F(v, z) and of the
    /// deflection rate g(v, z) = dz/dt, analytic:
    ///
    /// - LuGre, with h(v) the Stribeck curve ([`LuGreParameters::stribeck`])
    ///   and g = v - mu0 |v| z / h: dg/dz = -mu0 |v| / h, dg/dv = 1 - mu0 z
    ///   (sign(v) / h - |v| h' / h^2) with h' = -2 (v / vs^2) (fs - fc)
    ///   exp(-(v/vs)^2); dF/dv = kappa (mu1 dg/dv + mu2), dF/dz = kappa (mu0
    ///   + mu1 dg/dz). At v = 0 the kink of |v| is read as sign(0) = 0.
    /// - Coulomb + viscous and Stribeck: dF/dv of the regularised law (the
    ///   linear zone's slope fc / v_reg inside it), no state.
    pub fn derivatives(&self, v: f64, z: f64) -> FrictionDerivatives {
        match self {
            FrictionModel::None => FrictionDerivatives::default(),
            FrictionModel::CoulombViscous(p) => FrictionDerivatives {
                torque_v: sat_slope(v, p.v_reg) * p.fc + p.viscous,
                ..Default::default()
            },
            FrictionModel::Stribeck(p) => {
                let r = v / p.vs;
                let e = gaussian(r);
                let curve = p.fc + (p.fs - p.fc) * e;
                let curve_v = -2.0 * r / p.vs * (p.fs - p.fc) * e;
                FrictionDerivatives {
                    torque_v: sat_slope(v, p.v_reg) * curve
                        + sat(v / p.v_reg) * curve_v
                        + p.viscous,
                    ..Default::default()
                }
            }
            FrictionModel::LuGre(p) => {
                let h = p.stribeck(v);
                let r = v / p.vs;
                let h_v = -2.0 * r / p.vs * (p.fs - p.fc) * gaussian(r);
                let rate_z = -p.mu0 * v.abs() / h;
                let rate_v =
                    1.0 - p.mu0 * z * (crate::shaping::sign(v) / h - v.abs() * h_v / (h * h));
                FrictionDerivatives {
                    torque_v: p.kappa * (p.mu1 * rate_v + p.mu2),
                    torque_z: p.kappa * (p.mu0 + p.mu1 * rate_z),
                    rate_v,
                    rate_z,
                }
            }
        }
    }

    /// Validates the parameters (fields named as in the parameters, e.g.
    /// `mu0`; a scenario prefixes its section with [`crate::Error::within`]).
    pub fn validate(&self) -> Result<()> {
        let f = |name: &str| name.to_string();
        match self {
            FrictionModel::None => Ok(()),
            FrictionModel::CoulombViscous(p) => {
                require_nonnegative(&f("fc"), p.fc)?;
                require_nonnegative(&f("viscous"), p.viscous)?;
                require_positive(&f("v_reg"), p.v_reg)
            }
            FrictionModel::Stribeck(p) => {
                require_nonnegative(&f("fc"), p.fc)?;
                require_nonnegative(&f("fs"), p.fs)?;
                require_positive(&f("vs"), p.vs)?;
                require_nonnegative(&f("viscous"), p.viscous)?;
                require_positive(&f("v_reg"), p.v_reg)?;
                if p.fs < p.fc {
                    return Err(Error::invalid(
                        f("fs"),
                        p.fs,
                        format!("must be >= fc = {}", crate::input::number(p.fc)),
                    ));
                }
                Ok(())
            }
            FrictionModel::LuGre(p) => p.validate(),
        }
    }
}

#[inline]
fn sat(x: f64) -> f64 {
    x.clamp(-1.0, 1.0)
}

/// d sat(v / v_reg) / dv: 1 / v_reg inside the linear zone, 0 outside.
#[inline]
fn sat_slope(v: f64, v_reg: f64) -> f64 {
    if v.abs() < v_reg {
        1.0 / v_reg
    } else {
        0.0
    }
}

impl Friction for FrictionModel {
    #[inline]
    fn has_state(&self) -> bool {
        matches!(self, FrictionModel::LuGre(_))
    }

    /// LuGre: dz/dt = v - |v| z / h(v) = v - mu0 |v| z / (mu0 h(v))  (Eq. 7).
    #[inline]
    fn deflection_rate(&self, v: f64, z: f64) -> f64 {
        match self {
            FrictionModel::LuGre(p) => v - (p.mu0 / p.stribeck(v)) * v.abs() * z,
            _ => 0.0,
        }
    }

    /// LuGre: F = kappa (mu0 z + mu1 dz/dt + mu2 v)  (Eq. 9).
    #[inline]
    fn torque(&self, v: f64, z: f64) -> f64 {
        match self {
            FrictionModel::None => 0.0,
            FrictionModel::CoulombViscous(p) => p.fc * sat(v / p.v_reg) + p.viscous * v,
            FrictionModel::Stribeck(p) => {
                let r = v / p.vs;
                sat(v / p.v_reg) * (p.fc + (p.fs - p.fc) * gaussian(r)) + p.viscous * v
            }
            FrictionModel::LuGre(p) => {
                let dz = v - (p.mu0 / p.stribeck(v)) * v.abs() * z;
                p.kappa * (p.mu0 * z + p.mu1 * dz + p.mu2 * v)
            }
        }
    }

    #[inline]
    fn torque_and_rate(&self, v: f64, z: f64) -> (f64, f64) {
        match self {
            FrictionModel::LuGre(p) => {
                let dz = v - (p.mu0 / p.stribeck(v)) * v.abs() * z;
                (p.kappa * (p.mu0 * z + p.mu1 * dz + p.mu2 * v), dz)
            }
            other => (other.torque(v, z), 0.0),
        }
    }

    /// LuGre: kappa (sign(v) (fc + (fs - fc) exp(-(v/vs)^2)) + mu2 v).
    fn steady_state_torque(&self, v: f64) -> f64 {
        match self {
            FrictionModel::LuGre(p) => {
                p.kappa * (crate::shaping::sign(v) * p.stribeck(v) + p.mu2 * v)
            }
            other => other.torque(v, 0.0),
        }
    }

    fn steady_state_deflection(&self, v: f64) -> f64 {
        match self {
            FrictionModel::LuGre(p) => crate::shaping::sign(v) * p.stribeck(v) / p.mu0,
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn stribeck_curve_is_the_formula_bit_for_bit(
            v in -1.0f64..1.0,
            vs in 1e-4f64..1e-1,
            fc in 0.1f64..5.0,
            extra in 0.0f64..5.0,
        ) {
            let p = LuGreParameters { fc, fs: fc + extra, vs, ..LuGreParameters::default() };
            for v in [v, v * 1e-2, 27.32 * vs, -27.32 * vs, 27.33 * vs, 27.31 * vs] {
                let r = v / vs;
                let formula = fc + (fc + extra - fc) * (-r * r).exp();
                prop_assert_eq!(p.stribeck(v).to_bits(), formula.to_bits(), "v = {}", v);
            }
        }

        #[test]
        fn lugre_steady_state_is_the_stribeck_curve(v in -3.0f64..3.0) {
            prop_assume!(v.abs() > 1e-9);
            let f = FrictionModel::LuGre(LuGreParameters::default());
            let z = f.steady_state_deflection(v);
            prop_assert!(f.deflection_rate(v, z).abs() < 1e-12 * (1.0 + v.abs()));
            let expected = v.signum() * (1.0 + 0.5 * (-(v / 1e-3) * (v / 1e-3)).exp()) + 0.4 * v;
            prop_assert!((f.torque(v, z) - expected).abs() < 1e-9);
            prop_assert!((f.steady_state_torque(v) - expected).abs() < 1e-12);
        }

        #[test]
        fn torque_and_rate_equal_the_separate_calls(v in -3.0f64..3.0, z in -2e-3f64..2e-3) {
            for f in [
                FrictionModel::None,
                FrictionModel::CoulombViscous(CoulombViscousParameters::default()),
                FrictionModel::Stribeck(StribeckParameters::default()),
                FrictionModel::LuGre(LuGreParameters::default()),
            ] {
                let (t, r) = f.torque_and_rate(v, z);
                prop_assert_eq!(t, f.torque(v, z));
                prop_assert_eq!(r, f.deflection_rate(v, z));
            }
        }

        #[test]
        fn derivatives_are_the_finite_differences(v in -0.05f64..0.05, z in -1.5e-3f64..1.5e-3) {
            // Away from the kinks (v = 0 for |v|, v = +-v_reg for sat).
            prop_assume!(v.abs() > 2e-5 && (v.abs() - 1e-3).abs() > 2e-5 && (v.abs() - 1e-4).abs() > 2e-5);
            for f in [
                FrictionModel::None,
                FrictionModel::CoulombViscous(CoulombViscousParameters::default()),
                FrictionModel::Stribeck(StribeckParameters::default()),
                FrictionModel::LuGre(LuGreParameters::default()),
            ] {
                let d = f.derivatives(v, z);
                let (hv, hz) = (1e-7 * v.abs().max(1e-4), 1e-9);
                let fd = |a: f64, b: f64, h: f64| (a - b) / (2.0 * h);
                let (tp, rp) = f.torque_and_rate(v + hv, z);
                let (tm, rm) = f.torque_and_rate(v - hv, z);
                let close = |a: f64, b: f64| (a - b).abs() <= 1e-5 * (1.0 + b.abs());
                prop_assert!(close(d.torque_v, fd(tp, tm, hv)), "{:?} dF/dv {} vs {}", f, d.torque_v, fd(tp, tm, hv));
                prop_assert!(close(d.rate_v, fd(rp, rm, hv)), "{:?} dg/dv {} vs {}", f, d.rate_v, fd(rp, rm, hv));
                let (tp, rp) = f.torque_and_rate(v, z + hz);
                let (tm, rm) = f.torque_and_rate(v, z - hz);
                prop_assert!(close(d.torque_z, fd(tp, tm, hz)), "{:?} dF/dz {} vs {}", f, d.torque_z, fd(tp, tm, hz));
                prop_assert!(close(d.rate_z, fd(rp, rm, hz)), "{:?} dg/dz {} vs {}", f, d.rate_z, fd(rp, rm, hz));
            }
        }

        #[test]
        fn static_models_oppose_motion(v in -3.0f64..3.0) {
            for f in [
                FrictionModel::CoulombViscous(CoulombViscousParameters::default()),
                FrictionModel::Stribeck(StribeckParameters::default()),
            ] {
                prop_assert!(f.torque(v, 0.0) * v >= 0.0);
                prop_assert!((f.torque(v, 0.0) + f.torque(-v, 0.0)).abs() < 1e-12);
            }
        }

        #[test]
        fn lugre_deflection_stays_within_the_stribeck_bound(v in -3.0f64..3.0, z in -2e-3f64..2e-3) {
            // On the boundary |z| = fs/mu0 the flow points inwards (z stays bounded).
            let p = LuGreParameters::default();
            let f = FrictionModel::LuGre(p);
            let zmax = p.fs / p.mu0;
            prop_assert!(f.deflection_rate(v, zmax) <= 1e-12);
            prop_assert!(f.deflection_rate(v, -zmax) >= -1e-12);
            let _ = z;
        }
    }

    #[test]
    fn validation_names_the_field() {
        let bad = FrictionModel::LuGre(LuGreParameters {
            mu0: -1.0,
            ..Default::default()
        });
        let msg = bad.validate().unwrap_err().within("friction").to_string();
        assert!(msg.contains("friction.mu0"), "{msg}");
        let bad = FrictionModel::LuGre(LuGreParameters {
            fs: 0.5,
            ..Default::default()
        });
        assert!(bad.validate().unwrap_err().to_string().contains("fs"));
    }
}
