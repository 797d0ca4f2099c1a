//! The paper's controller: fuzzy adaptive finite-time prescribed control
//! (FAFTPC), Eq. 21, 27-31, 37, 45-46, with the ASMO of Eq. 14-20.
//!
//! Per sample, with measured q, observer estimates (z1, z2), reference
//! (q_d, v_d, a_d) and bound sigma(t):
//!
//! ```text
//! e = q_d - q,  e' = v_d - z1,  X = g(e, t) by the error mode     (Eq. 24-26)
//! s = X' + alpha1 X + alpha2 sig^r(X)                              (Eq. 27)
//! Z_hat = (M(q) - P) z2 + C(q, z1) z1 + G(q) + w^T zeta(x)         (Eq. 31)
//! paper: tau = P (a_d + beta X') + Z_hat + P (k1 sw(s) + k2 s)     (Eq. 29-31, 45)
//! exact: tau = P (a_d + (h + beta X' + k1 sw(s) + k2 s) / g_e) + Z_hat
//! beta = alpha1 + alpha2 r |X|^(r-1) (regularised), X'' = g_e e'' + h
//! w' = gamma s P^-1 zeta(x) per joint (x g_e in the exact law)      (Eq. 37)
//! ```
//!
//! `docs/MODEL.md` derives the exact law and lists every default.

use super::braking::{
    acceleration_box_into, boxed_feedback_into, braking_surface, Braking, SurfaceShape,
};
use super::fuzzy::{FuzzyApproximator, FuzzyBasis, FuzzySets};
use super::{assign_some, ControlOutput, Controller, Measurement, ReferenceSample};
use crate::error::{require_nonnegative, require_positive, Error, Result};
use crate::estimation::{
    Asmo, AsmoParameters, Eso, EsoParameters, LuGreObserver, LuGreObserverParameters,
    MomentumObserver, ObserverForm,
};
use crate::friction::LuGreParameters;
use crate::joints::PerJoint;
use crate::performance::{ErrorMode, ErrorVariable, PerformanceFunction, PerformanceParameters};
use crate::plant::{solve_spd_into, Plant, TermsBuffer, TwoLinkArm};
use crate::shaping::{sign, Fal, Power};
use crate::{joint_zeros, JointDim, JointMatrix, JointStorage, JointVector};
use nalgebra::{DefaultAllocator, Dim};
use serde::{Deserialize, Serialize};

/// The extended-state observer's bandwidth w (1/s) in the presets
/// (docs/MODEL.md, section 9b, gives the reason).
pub const ESO_BANDWIDTH: f64 = 300.0;

/// Workman's acceleration discount in the repaired preset: the braking
/// curve uses this share of the acceleration the torque limit leaves
/// (docs/MODEL.md, section 11b, gives the reason).
pub const PTOS_DISCOUNT: f64 = 0.5;

/// The LuGre observer's adaptation rate gamma in the repaired preset (1/s):
/// a decade below the ESO residual's lag bandwidth w/3 (docs/MODEL.md 9c).
pub const LUGRE_ADAPTATION_RATE: f64 = ESO_BANDWIDTH / 30.0;

/// The nominal LuGre parameters the repaired preset's observer starts from:
/// Table 1 with every value 30 % off (fc, mu1, vs x 0.7; fs, mu0, mu2 x 1.3),
/// in the directions that under-estimate the Coulomb level and the
/// reversal impulse mu1 g / mu0 (x 0.38): the controller is not given the
/// plant's friction, and over-compensation is the unsafe side
/// (docs/MODEL.md 9c gives the numbers of both sides).
pub fn repaired_nominal_lugre() -> LuGreParameters {
    let t = LuGreParameters::default();
    LuGreParameters {
        fc: 0.7 * t.fc,
        fs: 1.3 * t.fs,
        mu0: 1.3 * t.mu0,
        mu1: 0.7 * t.mu1,
        mu2: 1.3 * t.mu2,
        vs: 0.7 * t.vs,
        kappa: t.kappa,
    }
}

/// The repaired preset's friction learning: the LuGre observer from
/// [`repaired_nominal_lugre`], adapted at [`LUGRE_ADAPTATION_RATE`], the
/// fuzzy weights not trained (rate 0: the two laws would fit the same
/// residual, docs/MODEL.md 9c).
pub fn repaired_friction_learning() -> FrictionLearning {
    FrictionLearning::LugreObserver {
        rate: 0.0,
        nominal: repaired_nominal_lugre(),
        adaptation_rate: LUGRE_ADAPTATION_RATE,
        scale_bound: 5.0,
    }
}

/// Which control law.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ControlLaw {
    /// As printed: ignores sigma(t) and its derivatives.
    Paper,
    /// Derived so that s' follows the reaching law exactly for the error mode.
    Exact,
}

/// The switching term of the reaching law, with its own parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Switching {
    /// sign(s) (Eq. 28, 31). (An empty struct variant, not a unit one, so
    /// that keys given to it are rejected rather than ignored.)
    Sign {},
    /// fal(s, gamma, delta) (Eq. 45-46 read as in NOTES).
    Fal {
        /// fal's exponent: 0.2 (Section 4's gamma).
        gamma: f64,
        /// fal's linear zone: 0.3 (Section 4's delta).
        delta: f64,
    },
}

/// Where the controller's velocity comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum VelocitySource {
    /// The ASMO's z1 (positions only: the paper's setting).
    Observer,
    /// The sensor's velocity (an ablation; needs `sensor.velocity = true`).
    Measured,
    /// The extended-state observer's (positions only, the model's
    /// acceleration as known input; parameters in `eso`).
    ExtendedState,
}

/// What P is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum InertiaGain {
    /// The constant diagonal P = diag(p) (Eq. 21).
    Diagonal {
        /// The diagonal (kg m^2), one per joint: Section 4's (5, 7).
        p: PerJoint,
    },
    /// The nominal inertia matrix M(q) (then Z_hat has no (M - P) z2 term).
    Model {},
}

/// The fuzzy system's inputs per joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FuzzyInputs {
    /// (q_i, v_i): 25 rules per joint (NOTES' default).
    PositionVelocity,
    /// v_i: 5 rules per joint.
    Velocity,
    /// s_i, as in the textbook controller the paper builds on.
    Sliding,
}

/// The fuzzy friction approximator of each joint (Eq. 12, 44).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FuzzyParameters {
    /// The inputs per joint.
    pub inputs: FuzzyInputs,
    /// Centres c_j of the Gaussian sets, the same on every input (Eq. 44).
    pub centres: Vec<f64>,
    /// Width of the Gaussian sets (units of the input).
    pub width: f64,
    /// Initial weights (must lie within `weight_bound`).
    pub initial_weight: f64,
    /// Projection bound |w| <= weight_bound (inf = none).
    pub weight_bound: f64,
}

impl FuzzyParameters {
    /// The paper's: inputs (q_i, v_i), Eq. 44's sets, weights from 0, no bound.
    pub fn paper() -> Self {
        let sets = FuzzySets::default();
        Self {
            inputs: FuzzyInputs::PositionVelocity,
            centres: sets.centres,
            width: sets.width,
            initial_weight: 0.0,
            weight_bound: f64::INFINITY,
        }
    }

    /// The membership functions.
    pub fn sets(&self) -> FuzzySets {
        FuzzySets {
            centres: self.centres.clone(),
            width: self.width,
        }
    }

    /// Inputs per joint.
    pub fn input_count(&self) -> usize {
        match self.inputs {
            FuzzyInputs::PositionVelocity => 2,
            FuzzyInputs::Velocity | FuzzyInputs::Sliding => 1,
        }
    }
}

/// How the fuzzy weights learn, with each law's own parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum FrictionLearning {
    /// Eq. 37: w' = gamma s P^-1 zeta.
    Sliding {
        /// gamma of Eq. 37: 0.2.
        rate: f64,
    },
    /// Gradient on the friction seen by a generalised-momentum observer:
    /// w' = rate (F_obs - w^T zeta) zeta; the estimate is w^T zeta.
    Residual {
        /// Rate of the gradient law (1/s per unit basis).
        rate: f64,
        /// Bandwidth of the momentum observer (1/s).
        momentum_gain: f64,
    },
    /// The momentum observer estimates what the fuzzy system misses,
    /// d = F - w^T zeta; the weights learn from it, w' = rate d zeta,
    /// and the estimate is w^T zeta + d.
    Composite {
        /// Rate of the gradient law (1/s per unit basis).
        rate: f64,
        /// Bandwidth of the momentum observer (1/s).
        momentum_gain: f64,
    },
    /// As `composite` with the extended-state observer (`eso`) in place of
    /// the momentum observer: the ESO's disturbance gives what the fuzzy
    /// system misses, F_d = -M(q) d_hat;
    /// w' = rate F_d zeta, and the estimate is w^T zeta + F_d.
    Disturbance {
        /// Rate of the gradient law (1/s per unit basis).
        rate: f64,
    },
    /// As `disturbance` with a LuGre-structured observer of the bristle
    /// state in the model (`estimation::LuGreObserver`, docs/MODEL.md 9c):
    /// F_L = theta^T phi from a bristle copy driven by v_hat, its scales
    /// theta adapted from the ESO's residual F_d = -M(q) d_hat, which is
    /// then what w^T zeta + F_L misses. The estimate is
    /// w^T zeta + F_L + F_d; w' = rate F_d zeta.
    LugreObserver {
        /// Rate of the fuzzy weights' gradient law (1/s per unit basis).
        rate: f64,
        /// The bristle copy's nominal LuGre parameters.
        nominal: LuGreParameters,
        /// gamma of the scales' normalised gradient (1/s).
        adaptation_rate: f64,
        /// Projection bound of each scale (>= 1).
        scale_bound: f64,
    },
}

impl FrictionLearning {
    /// The fuzzy weights' rate (every law has one).
    pub fn rate(&self) -> f64 {
        match *self {
            FrictionLearning::Sliding { rate }
            | FrictionLearning::Residual { rate, .. }
            | FrictionLearning::Composite { rate, .. }
            | FrictionLearning::Disturbance { rate }
            | FrictionLearning::LugreObserver { rate, .. } => rate,
        }
    }

    /// The momentum observer's bandwidth, where the law runs one (1/s).
    pub fn momentum_gain(&self) -> Option<f64> {
        match *self {
            FrictionLearning::Sliding { .. }
            | FrictionLearning::Disturbance { .. }
            | FrictionLearning::LugreObserver { .. } => None,
            FrictionLearning::Residual { momentum_gain, .. }
            | FrictionLearning::Composite { momentum_gain, .. } => Some(momentum_gain),
        }
    }

    /// The LuGre observer's parameters, where the law runs one.
    pub fn lugre_observer(&self) -> Option<LuGreObserverParameters> {
        match *self {
            FrictionLearning::LugreObserver {
                nominal,
                adaptation_rate,
                scale_bound,
                ..
            } => Some(LuGreObserverParameters {
                nominal,
                adaptation_rate,
                scale_bound,
            }),
            _ => None,
        }
    }
}

/// What the observer knows of the dynamics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ObserverInput {
    /// Nothing: a pure differentiator (Eq. 14-15).
    None,
    /// The model's acceleration under the held torque,
    /// M^-1 (tau_prev - C z1 z1 - G - F_hat): the observer estimates only the rest.
    Model,
}

/// How the controller keeps within a torque limit, and the limit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TorqueLimit {
    /// No limit in the controller (the actuator may still saturate).
    None {},
    /// Clamp each joint's torque (what a saturating actuator does anyway).
    Clamp {
        /// Per joint (N m, > 0).
        limit: PerJoint,
    },
    /// Scale the feedback acceleration P (u - a_d) by the largest factor in
    /// [0, 1] that keeps every joint within its limit, then clamp: the
    /// realised acceleration keeps the direction the law asks for.
    ScaleFeedback {
        /// Per joint (N m, > 0).
        limit: PerJoint,
    },
}

impl TorqueLimit {
    /// The limit per joint (N m; inf without one).
    pub fn limit(&self) -> PerJoint {
        match self {
            TorqueLimit::None {} => PerJoint::all(f64::INFINITY),
            TorqueLimit::Clamp { limit } | TorqueLimit::ScaleFeedback { limit } => limit.clone(),
        }
    }
}

/// Every parameter of the controller. Each mode carries the parameters that
/// only it uses. This one definition is also the `[controller]` section of a
/// scenario file (`kind = "faftpc"`): every field by its dotted key,
/// e.g. `controller.switching.gamma` (see `docs/SCENARIOS.md`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaftpcParameters {
    /// "paper" or "exact".
    pub law: ControlLaw,
    /// "none", "scaled" or "barrier".
    pub error_mode: ErrorMode,
    /// alpha1 of Eq. 27 (1/s): 50.
    pub alpha1: f64,
    /// alpha2 of Eq. 27: 5.
    pub alpha2: f64,
    /// r of Eq. 27, in (0, 1): not given; 0.6.
    pub r: f64,
    /// Below |X| = sig_eps, |X|^(r-1) is frozen (regularisation).
    pub sig_eps: f64,
    /// k1 of the reaching law: 5.
    pub k1: f64,
    /// k2 of the reaching law (1/s): 20.
    pub k2: f64,
    /// The switching term: fal(s, 0.2, 0.3).
    pub switching: Switching,
    /// P: diag(5, 7).
    pub inertia: InertiaGain,
    /// "observer" or "measured".
    pub velocity: VelocitySource,
    /// "none" or "model".
    pub observer_input: ObserverInput,
    /// How the fuzzy weights learn: Eq. 37 with gamma = 0.2.
    pub friction_learning: FrictionLearning,
    /// The controller's own torque limit (so that a momentum observer sees
    /// the torque actually applied): none.
    pub torque_limit: TorqueLimit,
    /// Whether the surface brakes within the acceleration the torque limit
    /// leaves (the proximate time-optimal surface): none.
    pub braking: Braking,
    /// sigma(t).
    pub performance: PerformanceParameters,
    /// The ASMO.
    pub observer: AsmoParameters,
    /// The extended-state observer (used with `velocity = "extended-state"`).
    pub eso: EsoParameters,
    /// The fuzzy approximators.
    pub fuzzy: FuzzyParameters,
}

impl Default for FaftpcParameters {
    fn default() -> Self {
        Self::paper()
    }
}

impl FaftpcParameters {
    /// The printed design with Section 4's gains.
    pub fn paper() -> Self {
        Self {
            law: ControlLaw::Paper,
            error_mode: ErrorMode::Scaled,
            alpha1: 50.0,
            alpha2: 5.0,
            r: 0.6,
            sig_eps: 1e-3,
            k1: 5.0,
            k2: 20.0,
            switching: Switching::Fal {
                gamma: 0.2,
                delta: 0.3,
            },
            inertia: InertiaGain::Diagonal {
                p: PerJoint::each([5.0, 7.0]),
            },
            velocity: VelocitySource::Observer,
            observer_input: ObserverInput::None,
            friction_learning: FrictionLearning::Sliding { rate: 0.2 },
            torque_limit: TorqueLimit::None {},
            braking: Braking::None {},
            performance: PerformanceParameters::default(),
            observer: AsmoParameters::default(),
            eso: EsoParameters {
                bandwidth: ESO_BANDWIDTH,
            },
            fuzzy: FuzzyParameters::paper(),
        }
    }

    /// The repaired design (docs/MODEL.md, "The repaired controller"):
    /// the paper's structure and gains, with the exact law, P = M(q), the
    /// velocity and the friction from an extended-state observer with the
    /// model's acceleration as input (the friction compensated as the fuzzy
    /// part plus the ESO's residual, the fuzzy weights trained on that
    /// residual), and a torque limit with direction-keeping feedback
    /// scaling. The ASMO (sgn form, gains 100 / 200: the previous repaired
    /// design's observer, still the baselines' common observer) is kept but
    /// not used.
    pub fn repaired() -> Self {
        let p = Self::paper();
        Self {
            law: ControlLaw::Exact,
            inertia: InertiaGain::Model {},
            velocity: VelocitySource::ExtendedState,
            friction_learning: repaired_friction_learning(),
            torque_limit: TorqueLimit::ScaleFeedback {
                limit: PerJoint::each([150.0, 75.0]),
            },
            braking: Braking::ProximateTimeOptimal {
                discount: PTOS_DISCOUNT,
            },
            observer: AsmoParameters {
                form: ObserverForm::Sign,
                gain_small: 100.0,
                gain_large: 200.0,
                ..p.observer
            },
            fuzzy: FuzzyParameters {
                inputs: FuzzyInputs::Velocity,
                weight_bound: 5.0,
                ..p.fuzzy
            },
            ..p
        }
    }

    /// Whether the extended-state observer runs: for the velocity, the
    /// friction estimate or both.
    pub fn uses_eso(&self) -> bool {
        self.velocity == VelocitySource::ExtendedState
            || matches!(
                self.friction_learning,
                FrictionLearning::Disturbance { .. } | FrictionLearning::LugreObserver { .. }
            )
    }

    /// Validates every value. Fields are named by their path in this
    /// struct (`switching.gamma`); a scenario prefixes its section.
    pub fn validate(&self) -> Result<()> {
        require_positive("alpha1", self.alpha1)?;
        require_nonnegative("alpha2", self.alpha2)?;
        if !(self.r > 0.0 && self.r < 1.0) {
            return Err(Error::invalid("r", self.r, "must be in (0, 1)"));
        }
        require_positive("sig_eps", self.sig_eps)?;
        require_nonnegative("k1", self.k1)?;
        require_nonnegative("k2", self.k2)?;
        if let Switching::Fal { gamma, delta } = self.switching {
            if !(0.0..=1.0).contains(&gamma) {
                return Err(Error::invalid(
                    "switching.gamma",
                    gamma,
                    "must be in [0, 1]",
                ));
            }
            require_positive("switching.delta", delta)?;
        }
        if let InertiaGain::Diagonal { p } = &self.inertia {
            for (i, x) in p.values().iter().enumerate() {
                require_positive(&p.key_of("inertia.p", i), *x)?;
            }
        }
        match self.friction_learning {
            FrictionLearning::Sliding { rate } => {
                require_nonnegative("friction_learning.rate", rate)?
            }
            FrictionLearning::Disturbance { rate } => {
                require_nonnegative("friction_learning.rate", rate)?
            }
            FrictionLearning::LugreObserver { rate, .. } => {
                require_nonnegative("friction_learning.rate", rate)?;
                if let Some(o) = self.friction_learning.lugre_observer() {
                    o.validate().map_err(|e| e.within("friction_learning"))?;
                }
            }
            FrictionLearning::Residual {
                rate,
                momentum_gain,
            }
            | FrictionLearning::Composite {
                rate,
                momentum_gain,
            } => {
                require_nonnegative("friction_learning.rate", rate)?;
                require_positive("friction_learning.momentum_gain", momentum_gain)?;
            }
        }
        if let TorqueLimit::Clamp { limit } | TorqueLimit::ScaleFeedback { limit } =
            &self.torque_limit
        {
            limit.require_torque_limits("torque_limit.limit")?;
        }
        if let Braking::ProximateTimeOptimal { discount } = self.braking {
            if !(discount > 0.0 && discount < 1.0) {
                return Err(Error::invalid(
                    "braking.discount",
                    discount,
                    "must be in (0, 1)",
                ));
            }
            // phi phi' of Eq. 27's surface must grow with the error for the
            // braking curve to join it at one point; for r < 1/2 it does not
            // (the terminal surface itself then needs unbounded acceleration
            // near zero).
            if self.r < 0.5 {
                return Err(Error::invalid(
                    "r",
                    self.r,
                    "must be >= 0.5 with braking = \"proximate-time-optimal\"",
                ));
            }
            let limits = self.torque_limit.limit();
            let finite = limits.values().iter().filter(|l| l.is_finite()).count();
            if finite != 0 && finite != limits.values().len() {
                return Err(Error::invalid(
                    "torque_limit.limit",
                    format!("{:?}", limits.values()),
                    "braking = \"proximate-time-optimal\" needs a finite limit on every joint, or none",
                ));
            }
        }
        PerformanceFunction::new(self.performance).map_err(|e| e.within("performance"))?;
        self.observer.validate().map_err(|e| e.within("observer"))?;
        self.eso.validate().map_err(|e| e.within("eso"))?;
        self.fuzzy_approximator().map(|_| ())
    }

    /// One joint's fuzzy approximator, as configured.
    fn fuzzy_approximator(&self) -> Result<FuzzyApproximator> {
        let f = &self.fuzzy;
        let basis = FuzzyBasis::new(f.sets(), f.input_count()).map_err(|e| e.within("fuzzy"))?;
        FuzzyApproximator::new(basis, f.initial_weight, f.weight_bound)
            .map_err(|e| e.within("fuzzy"))
    }
}

/// The controller, on the nominal model `P` of the arm (the two-link arm or
/// a chain): every joint's surface, reaching law and fuzzy system, and the
/// n x n model terms, as the equations say.
#[derive(Debug, Clone)]
pub struct Faftpc<P: Plant = TwoLinkArm>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    params: FaftpcParameters,
    model: P,
    period: f64,
    performance: PerformanceFunction,
    observer: Asmo<P::Dof>,
    eso: Eso<P::Dof>,
    fuzzy: Vec<FuzzyApproximator>,
    momentum: MomentumObserver<P::Dof>,
    /// The LuGre-structured friction observer (with `lugre-observer`).
    lugre: Option<LuGreObserver<P::Dof>>,
    /// The torque limit per joint (inf without one), read once.
    limit: JointVector<P::Dof>,
    /// P = diag(p) of the diagonal inertia gain, read once.
    diagonal: Option<JointMatrix<P::Dof>>,
    switching: Fal,
    /// Eq. 27's surface shape: sig^r with its fast form chosen once, and
    /// the braking surface's constants.
    shape: SurfaceShape,
    /// Whether the torque limit is finite (the braking surface then acts).
    limited: bool,
    /// Whether the fuzzy system is idle: its weights start at +0 and their
    /// rate is 0, so its output w^T zeta is +0 at every sample (zeta >= 0)
    /// and it is neither evaluated nor adapted (the repaired preset, whose
    /// friction estimate is the LuGre observer's).
    fuzzy_idle: bool,
    /// Whether the ASMO's estimates are used (every velocity source but
    /// the extended-state observer's); where they are not, it is not run.
    asmo_used: bool,
    last_tau: JointVector<P::Dof>,
    /// Whether the last update held `last_tau` in place of its law's
    /// torque (not finite) or of a non-finite measurement's update.
    torque_held: bool,
    last_fhat: JointVector<P::Dof>,
    last_fls: JointVector<P::Dof>,
    observed: JointVector<P::Dof>,
    /// The ESO's model acceleration over the period now ending (rad/s^2).
    last_model_acc: JointVector<P::Dof>,
    started: bool,
    /// sigma(t) at the last update (rad), None before the first.
    bound_in_force: Option<f64>,
    /// The update's vectors and matrices, sized at construction.
    work: Workspace<P::Dof>,
    /// The tests' switch back to forming P a_d, M - P, (M - P) acc and C v
    /// again after the fuzzy and LuGre parts (the form before session 11),
    /// to compare with.
    #[cfg(test)]
    recompute_box_terms: bool,
}

/// The vectors and matrices of one update (sized for the arm's joints at
/// construction; every one written in full before it is read), so that an
/// update allocates nothing: the names are those of the module's equations.
#[derive(Debug, Clone)]
struct Workspace<D: JointDim>
where
    DefaultAllocator: JointStorage<D>,
{
    /// M(q), C(q, v), G(q) and the momentum observer's terms.
    terms: TermsBuffer<D>,
    /// The observer's known input (rad/s^2).
    a_known: JointVector<D>,
    /// The ASMO's z1 before its update, and the model at (q, z1), for the
    /// known input.
    z1: JointVector<D>,
    model_c: JointMatrix<D>,
    model_m: JointMatrix<D>,
    model_g: JointVector<D>,
    /// The ASMO's and the ESO's estimates.
    v_obs: JointVector<D>,
    acc_obs: JointVector<D>,
    v_eso: JointVector<D>,
    d_eso: JointVector<D>,
    acc_eso: JointVector<D>,
    /// Surface, reaching-law acceleration u, and the error mode's gain.
    s: JointVector<D>,
    u: JointVector<D>,
    gain: JointVector<D>,
    /// Fuzzy and total friction estimates.
    fls: JointVector<D>,
    fhat: JointVector<D>,
    /// M - P, Z_hat, C v, the feedforward and feedback torques.
    m_minus_p: JointMatrix<D>,
    z_hat: JointVector<D>,
    c_v: JointVector<D>,
    feedforward: JointVector<D>,
    feedback: JointVector<D>,
    /// A right-hand side, and a solution of P x = b.
    scratch: JointVector<D>,
    solved: JointVector<D>,
    /// The Cholesky factor's storage of [`solve_spd_into`].
    cholesky: Option<JointMatrix<D>>,
    /// The braking surface's torque margins (N m), acceleration box
    /// (rad/s^2), and the feedback acceleration kept inside it and the rest
    /// (rad/s^2).
    box_margin: JointVector<D>,
    accel_box: JointVector<D>,
    kept: JointVector<D>,
    difference: JointVector<D>,
}

impl<D: JointDim> Workspace<D>
where
    DefaultAllocator: JointStorage<D>,
{
    fn new(n: D) -> Self {
        let vector = || joint_zeros(n);
        let matrix = || JointMatrix::<D>::zeros_generic(n, n);
        Self {
            terms: TermsBuffer::new(n),
            a_known: vector(),
            z1: vector(),
            model_c: matrix(),
            model_m: matrix(),
            model_g: vector(),
            v_obs: vector(),
            acc_obs: vector(),
            v_eso: vector(),
            d_eso: vector(),
            acc_eso: vector(),
            s: vector(),
            u: vector(),
            gain: vector(),
            fls: vector(),
            fhat: vector(),
            m_minus_p: matrix(),
            z_hat: vector(),
            c_v: vector(),
            feedforward: vector(),
            feedback: vector(),
            scratch: vector(),
            solved: vector(),
            // Two joints solve by Cramer's rule; more factor in place.
            cholesky: (n.value() != 2).then(matrix),
            box_margin: vector(),
            accel_box: vector(),
            kept: vector(),
            difference: vector(),
        }
    }
}

impl<P: Plant> Faftpc<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    /// Builds the controller on a nominal model, run every `period` s. Every
    /// per-joint parameter must have one value per joint of the model.
    pub fn new(params: FaftpcParameters, model: P, period: f64) -> Result<Self> {
        params.validate()?;
        require_positive("control_period", period)?;
        let n = model.dof();
        let approx = params.fuzzy_approximator()?;
        let limit = params
            .torque_limit
            .limit()
            .resolve(n, "torque_limit.limit")?;
        let diagonal = match &params.inertia {
            InertiaGain::Diagonal { p } => Some(JointMatrix::<P::Dof>::from_diagonal(
                &p.resolve(n, "inertia.p")?,
            )),
            InertiaGain::Model {} => None,
        };
        Ok(Self {
            performance: PerformanceFunction::new(params.performance)?,
            observer: Asmo::new(n, params.observer, period)?,
            eso: Eso::new(n, params.eso, period).map_err(|e| e.within("eso"))?,
            fuzzy: vec![approx; n.value()],
            // The momentum observer runs only with the laws that use it;
            // the bandwidth is unused otherwise.
            momentum: MomentumObserver::new(
                n,
                params.friction_learning.momentum_gain().unwrap_or(1.0),
                period,
            )
            .map_err(|e| e.within("friction_learning"))?,
            lugre: match params.friction_learning.lugre_observer() {
                Some(o) => Some(
                    LuGreObserver::new(n, o, params.eso.bandwidth, period)
                        .map_err(|e| e.within("friction_learning"))?,
                ),
                None => None,
            },
            switching: match params.switching {
                Switching::Fal { gamma, delta } => Fal::new(gamma, delta),
                // Unused: sign(s) needs no table.
                Switching::Sign {} => Fal::new(1.0, 1.0),
            },
            shape: SurfaceShape::new(
                params.alpha1,
                params.alpha2,
                Power::new(params.r),
                params.sig_eps,
            ),
            limited: limit.iter().all(|l| l.is_finite()),
            fuzzy_idle: params.friction_learning.rate() == 0.0
                && params.fuzzy.initial_weight == 0.0
                && params.fuzzy.initial_weight.is_sign_positive(),
            asmo_used: params.velocity != VelocitySource::ExtendedState,
            limit,
            diagonal,
            params,
            model,
            period,
            last_tau: joint_zeros(n),
            torque_held: false,
            last_fhat: joint_zeros(n),
            last_fls: joint_zeros(n),
            observed: joint_zeros(n),
            last_model_acc: joint_zeros(n),
            started: false,
            bound_in_force: None,
            work: Workspace::new(n),
            #[cfg(test)]
            recompute_box_terms: false,
        })
    }

    /// The parameters.
    pub fn parameters(&self) -> &FaftpcParameters {
        &self.params
    }

    /// The observer (the ASMO). It runs only where its estimates are used,
    /// so with `velocity = "extended-state"` its state stays at the start.
    pub fn observer(&self) -> &Asmo<P::Dof> {
        &self.observer
    }

    /// Checks that the initial error lies inside the funnel, which the
    /// barrier mode needs: |q_d(0) - q(0)| < sigma(0) per joint, for the
    /// initial positions `q0` and the reference's positions `qd0` at t = 0.
    pub fn check_initial_error(
        &self,
        q0: &JointVector<P::Dof>,
        qd0: &JointVector<P::Dof>,
    ) -> Result<()> {
        if self.params.error_mode != ErrorMode::Barrier {
            return Ok(());
        }
        let s0 = self.performance.at(0.0).value;
        for i in 0..q0.len() {
            let e0 = qd0[i] - q0[i];
            if e0.abs() >= s0 {
                return Err(Error::OutsideFunnel {
                    joint: i,
                    position: q0[i],
                    initial_error: e0,
                    sigma0: s0,
                });
            }
        }
        Ok(())
    }
}

/// The largest lambda in [0, 1] with |ff_i + lambda fb_i| <= limit_i for
/// every joint where that is possible (0 where the feedforward alone is over).
pub fn feedback_scale<D: JointDim>(
    ff: &JointVector<D>,
    fb: &JointVector<D>,
    limit: &JointVector<D>,
) -> f64
where
    DefaultAllocator: JointStorage<D>,
{
    let mut lambda = 1.0f64;
    for i in 0..ff.len() {
        let total = ff[i] + fb[i];
        if total.abs() <= limit[i] || fb[i] == 0.0 {
            continue;
        }
        let edge = if fb[i] > 0.0 {
            limit[i] - ff[i]
        } else {
            -limit[i] - ff[i]
        };
        lambda = lambda.min((edge / fb[i]).clamp(0.0, 1.0));
    }
    lambda
}

/// Eq. 27's s = X' + alpha1 X + alpha2 sig^r(X) and the law's beta, or,
/// with a feedback box, s = X' + f(X) and f'(X) of the braking surface for
/// the joint's bound `accel` (rad/s^2): b = discount g_e accel in units of X.
/// Without a box (or without braking) the sums are Eq. 27's as written.
#[inline]
fn sliding_surface(
    p: &FaftpcParameters,
    shape: &SurfaceShape,
    xv: &ErrorVariable,
    accel: Option<f64>,
) -> (f64, f64) {
    let (sg, dsg) = shape.sig_with_derivative(xv.x);
    let beta = p.alpha1 + p.alpha2 * dsg;
    match (p.braking, accel) {
        (Braking::ProximateTimeOptimal { discount }, Some(a)) => {
            let phi = (p.alpha1 * xv.x + p.alpha2 * sg).abs();
            let b = discount * xv.gain.abs() * a;
            let (f, slope) = braking_surface(shape, xv.x, phi, beta, b);
            (xv.rate + f, slope)
        }
        _ => (xv.rate + p.alpha1 * xv.x + p.alpha2 * sg, beta),
    }
}

impl<P: Plant> Controller<P::Dof> for Faftpc<P>
where
    DefaultAllocator: JointStorage<P::Dof>,
{
    fn name(&self) -> &'static str {
        "faftpc"
    }

    fn period(&self) -> f64 {
        self.period
    }

    fn update(
        &mut self,
        t: f64,
        meas: &Measurement<P::Dof>,
        r: &ReferenceSample<P::Dof>,
    ) -> ControlOutput<P::Dof> {
        let mut out = ControlOutput::zeros(self.model.dof());
        self.update_into(t, meas, r, &mut out);
        out
    }

    fn update_into(
        &mut self,
        t: f64,
        meas: &Measurement<P::Dof>,
        r: &ReferenceSample<P::Dof>,
        out: &mut ControlOutput<P::Dof>,
    ) {
        // The printed law needs no drift h, so neither sigma'' nor h is
        // computed for it (the other parts are the same operations).
        let exact = self.params.law == ControlLaw::Exact;
        let bound = self.performance.at_with(t, exact);
        self.bound_in_force = Some(bound.value);
        if !meas.q.iter().all(|x| x.is_finite()) {
            // Non-finite measurement: hold the last torque, change no state.
            out.set_torque_only(&self.last_tau);
            self.torque_held = true;
            return;
        }
        let Self {
            params: p,
            model,
            period,
            observer,
            eso,
            fuzzy,
            momentum,
            limit,
            diagonal,
            switching,
            shape,
            limited,
            fuzzy_idle,
            asmo_used,
            last_tau,
            torque_held,
            last_fhat,
            last_fls,
            observed,
            last_model_acc,
            started,
            lugre,
            work,
            #[cfg(test)]
            recompute_box_terms,
            ..
        } = self;
        let period = *period;
        // Every vector and matrix below is the workspace's (sized at
        // construction), each written in full before it is read; the sums
        // are those of the vector expressions of docs/MODEL.md, term by
        // term in the same order.
        let Workspace {
            terms,
            a_known,
            z1,
            model_c,
            model_m,
            model_g,
            v_obs,
            acc_obs,
            v_eso,
            d_eso,
            acc_eso,
            s,
            u,
            gain,
            fls,
            fhat,
            m_minus_p,
            z_hat,
            c_v,
            feedforward,
            feedback,
            scratch,
            solved,
            cholesky,
            box_margin,
            accel_box,
            kept,
            difference,
        } = work;
        let q = &meas.q;
        let n = model.dof();
        let joints = n.value();
        // The ASMO runs only where its estimates are used: with the
        // extended-state velocity they are not (its state stays at the
        // start, as the ESO's does where it is not used).
        let asmo_runs = *asmo_used;
        match p.observer_input {
            _ if !asmo_runs => a_known.fill(0.0),
            ObserverInput::None => a_known.fill(0.0),
            ObserverInput::Model => {
                // M^-1 (tau_prev - C(q, z1) z1 - G - F_hat_prev).
                observer.velocity_into(z1);
                model.coriolis_into(q, z1, model_c);
                model_c.mul_to(z1, scratch);
                model.gravity_into(q, model_g);
                for i in 0..joints {
                    scratch[i] = last_tau[i] - scratch[i] - model_g[i] - last_fhat[i];
                }
                model.mass_matrix_into(q, model_m);
                solve_spd_into(model_m, scratch, a_known, cholesky);
            }
        }
        if asmo_runs {
            observer.update_with_input_into(q, a_known, v_obs, acc_obs);
        } else {
            v_obs.fill(0.0);
            acc_obs.fill(0.0);
        }
        // The ESO runs only where it is used (its state stays at the start otherwise).
        let eso_runs = p.uses_eso();
        if eso_runs {
            eso.correct_into(q, v_eso, d_eso);
        } else {
            v_eso.fill(0.0);
            d_eso.fill(0.0);
        }
        let (v, acc): (&JointVector<P::Dof>, &JointVector<P::Dof>) = match (p.velocity, &meas.v) {
            (VelocitySource::Measured, Some(v)) if v.iter().all(|x| x.is_finite()) => (v, acc_obs),
            (VelocitySource::ExtendedState, _) => {
                for i in 0..joints {
                    acc_eso[i] = last_model_acc[i] + d_eso[i];
                }
                (v_eso, acc_eso)
            }
            _ => (v_obs, acc_obs),
        };
        // One evaluation of the arm's trigonometry for the model terms and,
        // when a momentum observer runs, its momentum and drift.
        match p.friction_learning {
            FrictionLearning::Sliding { .. }
            | FrictionLearning::Disturbance { .. }
            | FrictionLearning::LugreObserver { .. } => model.terms_into(q, v, terms),
            _ => model.terms_and_momentum_into(q, v, terms),
        }
        let m = &terms.m;
        let pm = diagonal.as_ref().unwrap_or(m);
        // With the braking surface and a finite limit: the box of feedback
        // accelerations this sample can have without a torque reaching its
        // limit ([`acceleration_box_into`]). The feedforward it leaves room
        // for is this sample's P a_d + (M - P) a_hat + C v + G with the last
        // sample's friction estimate (this sample's is computed after the
        // surface); the torque limit's own mode catches the difference. The
        // buffers used here are all written in full again below.
        // P a_d, M - P, (M - P) acc and C v are formed once, here, for the
        // box and for Z_hat and the feedforward below (before session 11
        // the box formed them a second time: the same products of the same
        // numbers; none of M, P, acc, v, a_d nor the four buffers changes
        // in between).
        pm.mul_to(&r.a, feedforward);
        m.sub_to(pm, m_minus_p);
        m_minus_p.mul_to(acc, z_hat);
        terms.c.mul_to(v, c_v);
        let boxed = *limited && !matches!(p.braking, Braking::None {});
        if boxed {
            for i in 0..joints {
                let known = feedforward[i] + z_hat[i] + c_v[i] + terms.g[i] + last_fhat[i];
                box_margin[i] = (limit[i] - known.abs()).max(0.0);
            }
            acceleration_box_into(pm, box_margin, accel_box);
        }
        for i in 0..joints {
            let (e, de) = (r.q[i] - q[i], r.v[i] - v[i]);
            let xv = p.error_mode.transform_with(e, de, &bound, exact);
            let accel = boxed.then_some(accel_box[i]);
            let (surface, beta) = sliding_surface(p, shape, &xv, accel);
            s[i] = surface;
            let sw = match p.switching {
                Switching::Sign {} => sign(s[i]),
                Switching::Fal { .. } => switching.eval(s[i]),
            };
            let reach = p.k1 * sw + p.k2 * s[i];
            u[i] = match p.law {
                ControlLaw::Paper => r.a[i] + beta * xv.rate + reach,
                ControlLaw::Exact => r.a[i] + (xv.drift + beta * xv.rate + reach) / xv.gain,
            };
            gain[i] = match p.law {
                ControlLaw::Paper => 1.0,
                ControlLaw::Exact => xv.gain,
            };
        }
        // Fuzzy friction estimate.
        for i in 0..joints {
            if *fuzzy_idle {
                fls[i] = 0.0;
                continue;
            }
            let x = [q[i], v[i]];
            let input: &[f64] = match p.fuzzy.inputs {
                FuzzyInputs::PositionVelocity => &x,
                FuzzyInputs::Velocity => &x[1..],
                FuzzyInputs::Sliding => std::slice::from_ref(&s[i]),
            };
            fls[i] = fuzzy[i].evaluate(input);
        }
        // The LuGre observer's part, in the ESO's model with the fuzzy part:
        // the ESO's disturbance is then what both miss.
        if let Some(lugre) = lugre {
            lugre.advance_to(v);
            for i in 0..joints {
                fls[i] += lugre.joint_estimate(i);
            }
        }
        // The momentum observer sees the friction the held torque met (all
        // of it, or, in the composite law, what the fuzzy part missed); the
        // ESO's disturbance is what the model's acceleration (which has the
        // fuzzy part in it) missed, as a torque: F - w^T zeta = -M d.
        match p.friction_learning {
            FrictionLearning::Sliding { .. } => observed.fill(0.0),
            FrictionLearning::Disturbance { .. } | FrictionLearning::LugreObserver { .. } => {
                m.mul_to(d_eso, observed);
                observed.neg_mut();
            }
            FrictionLearning::Residual { .. } => {
                momentum.update_with_terms_in_place(&terms.momentum, &terms.drift, last_tau);
                observed.copy_from(momentum.estimate());
            }
            FrictionLearning::Composite { .. } => {
                for i in 0..joints {
                    scratch[i] = last_tau[i] - last_fls[i];
                }
                momentum.update_with_terms_in_place(&terms.momentum, &terms.drift, scratch);
                observed.copy_from(momentum.estimate());
            }
        }
        match p.friction_learning {
            FrictionLearning::Composite { .. }
            | FrictionLearning::Disturbance { .. }
            | FrictionLearning::LugreObserver { .. } => {
                for i in 0..joints {
                    fhat[i] = fls[i] + observed[i];
                }
            }
            _ => fhat.copy_from(fls),
        }
        // Z_hat = (M - P) acc + C v + G + F_hat (the products formed above).
        #[cfg(test)]
        if *recompute_box_terms {
            // The former order, for the tests to compare with.
            m.sub_to(pm, m_minus_p);
            m_minus_p.mul_to(acc, z_hat);
            terms.c.mul_to(v, c_v);
        }
        for i in 0..joints {
            z_hat[i] = z_hat[i] + c_v[i] + terms.g[i] + fhat[i];
        }
        // Feedforward P a_d + Z_hat, feedback P (u - a_d).
        #[cfg(test)]
        if *recompute_box_terms {
            pm.mul_to(&r.a, feedforward);
        }
        for i in 0..joints {
            feedforward[i] += z_hat[i];
            scratch[i] = u[i] - r.a[i];
        }
        let scale = if boxed {
            // With the braking surface each joint keeps its feedback
            // acceleration up to its share of the box, and the rest is
            // scaled: the feedforward becomes P a_d + Z_hat + P w_c, the
            // feedback P (u - a_d - w_c) ([`boxed_feedback_into`]).
            boxed_feedback_into(
                feedforward,
                pm,
                scratch,
                accel_box,
                limit,
                matches!(p.torque_limit, TorqueLimit::ScaleFeedback { .. }),
                kept,
                difference,
                feedback,
            )
        } else {
            pm.mul_to(scratch, feedback);
            match p.torque_limit {
                TorqueLimit::None {} | TorqueLimit::Clamp { .. } => 1.0,
                TorqueLimit::ScaleFeedback { .. } => feedback_scale(feedforward, feedback, limit),
            }
        };
        if out.tau.len() != joints {
            out.tau = joint_zeros(n);
        }
        let tau = &mut out.tau;
        for i in 0..joints {
            tau[i] = (feedforward[i] + feedback[i] * scale).clamp(-limit[i], limit[i]);
        }
        // Adaptation (after the torque, so the estimate used is this sample's).
        // An idle fuzzy system keeps its weights at +0 (`fuzzy_idle`).
        if !*fuzzy_idle {
            match p.friction_learning {
                FrictionLearning::Sliding { rate } => {
                    // P^-1 (s gain).
                    for i in 0..joints {
                        scratch[i] = s[i] * gain[i];
                    }
                    solve_spd_into(pm, scratch, solved, cholesky);
                    for i in 0..joints {
                        fuzzy[i].adapt(rate, solved[i], period);
                    }
                }
                FrictionLearning::Residual { rate, .. } => {
                    if *started {
                        for i in 0..joints {
                            fuzzy[i].adapt(rate, observed[i] - fls[i], period);
                        }
                    }
                }
                FrictionLearning::Composite { rate, .. }
                | FrictionLearning::Disturbance { rate }
                | FrictionLearning::LugreObserver { rate, .. } => {
                    if *started {
                        for i in 0..joints {
                            fuzzy[i].adapt(rate, observed[i], period);
                        }
                    }
                }
            }
        }
        // The LuGre observer's scales (it runs with `lugre-observer` only).
        if *started {
            if let Some(lugre) = lugre {
                lugre.adapt(observed);
            }
        }
        let finite = tau.iter().all(|x| x.is_finite());
        if eso_runs {
            // The model's acceleration under the torque about to be held,
            // with the fuzzy part of the friction: the ESO's disturbance is
            // then what the fuzzy system misses.
            let applied: &JointVector<P::Dof> = if finite { &*tau } else { &*last_tau };
            for i in 0..joints {
                scratch[i] = applied[i] - c_v[i] - terms.g[i] - fls[i];
            }
            solve_spd_into(m, scratch, last_model_acc, cholesky);
            eso.predict(last_model_acc);
        }
        last_fhat.copy_from(fhat);
        last_fls.copy_from(fls);
        if finite {
            last_tau.copy_from(tau);
        } else {
            tau.copy_from(last_tau);
        }
        *torque_held = !finite;
        *started = true;
        assign_some(&mut out.velocity_estimate, v);
        assign_some(&mut out.friction_estimate, fhat);
    }

    fn performance_bound(&self) -> Option<f64> {
        self.bound_in_force
    }

    fn torque_held(&self) -> bool {
        self.torque_held
    }

    fn reset(&mut self) {
        self.torque_held = false;
        self.observer.reset();
        for f in &mut self.fuzzy {
            f.reset();
        }
        self.momentum.reset();
        if let Some(lugre) = &mut self.lugre {
            lugre.reset();
        }
        self.eso.reset();
        self.last_model_acc.fill(0.0);
        self.last_tau.fill(0.0);
        self.last_fhat.fill(0.0);
        self.last_fls.fill(0.0);
        self.observed.fill(0.0);
        self.started = false;
        self.bound_in_force = None;
    }

    fn clone_box(&self) -> Box<dyn Controller<P::Dof>> {
        Box::new(self.clone())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Vector2;

    /// Runs `c` for 3 s of a sine reference with measured positions that
    /// lag it, and returns every output's torque and friction estimate.
    fn outputs(c: &mut Faftpc<TwoLinkArm>) -> Vec<(Vector2, Option<Vector2>)> {
        let mut out = ControlOutput::torque(Vector2::zeros());
        (0..3000)
            .map(|k| {
                let t = k as f64 * 1e-3;
                let r = ReferenceSample {
                    q: Vector2::new(t.sin(), 0.5 * (2.0 * t).cos()),
                    v: Vector2::new(t.cos(), -(2.0 * t).sin()),
                    a: Vector2::new(-t.sin(), -2.0 * (2.0 * t).cos()),
                    jerk: Vector2::new(-t.cos(), 4.0 * (2.0 * t).sin()),
                };
                let m = Measurement {
                    q: Vector2::new((t - 0.01).sin(), 0.5 * (2.0 * (t - 0.01)).cos()),
                    v: None,
                };
                c.update_into(t, &m, &r, &mut out);
                (out.tau, out.friction_estimate)
            })
            .collect()
    }

    /// `a` finite, and `a` and `b` the same bits, sample by sample.
    fn assert_same_bits(a: &[(Vector2, Option<Vector2>)], b: &[(Vector2, Option<Vector2>)]) {
        assert_eq!(a.len(), b.len());
        assert!(a.iter().all(|(tau, _)| tau.iter().all(|x| x.is_finite())));
        let bits = |v: &Vector2| v.map(f64::to_bits);
        for (k, (x, y)) in a.iter().zip(b).enumerate() {
            assert_eq!(bits(&x.0), bits(&y.0), "sample {k}");
            assert_eq!(x.1.map(|v| bits(&v)), y.1.map(|v| bits(&v)), "sample {k}");
        }
    }

    #[test]
    fn an_idle_fuzzy_system_is_skipped_bit_for_bit() {
        let params = FaftpcParameters::repaired();
        assert_eq!(params.friction_learning.rate(), 0.0);
        let mut idle = Faftpc::new(params.clone(), TwoLinkArm::paper(), 1e-3).unwrap();
        assert!(idle.fuzzy_idle);
        let mut computed = idle.clone();
        computed.fuzzy_idle = false;
        let (a, b) = (outputs(&mut idle), outputs(&mut computed));
        assert_same_bits(&a, &b);
        // A rate or a starting weight makes the system work.
        for (rate, weight) in [(1.0, 0.0), (0.0, 0.5), (0.0, -0.0)] {
            let mut p = params.clone();
            if let FrictionLearning::LugreObserver { rate: r, .. } = &mut p.friction_learning {
                *r = rate;
            }
            p.fuzzy.initial_weight = weight;
            let c = Faftpc::new(p, TwoLinkArm::paper(), 1e-3).unwrap();
            assert!(!c.fuzzy_idle, "{rate} {weight}");
        }
    }

    #[test]
    fn the_feedforward_products_formed_once_are_the_former_bit_for_bit() {
        // The repaired preset (braking surface, finite limits: the box),
        // with limits low enough that the box and the scaling both act;
        // without a limit (no box); and the printed preset.
        let mut cases = Vec::new();
        for limit in [[150.0, 75.0], [20.0, 8.0], [3.0, 1.0]] {
            let mut params = FaftpcParameters::repaired();
            params.torque_limit = TorqueLimit::ScaleFeedback {
                limit: PerJoint::each(limit),
            };
            cases.push((params, limit[0]));
        }
        let mut unlimited = FaftpcParameters::repaired();
        unlimited.torque_limit = TorqueLimit::None {};
        cases.push((unlimited, f64::INFINITY));
        cases.push((FaftpcParameters::paper(), f64::INFINITY));
        for (params, limit) in cases {
            let mut once = Faftpc::new(params, TwoLinkArm::paper(), 1e-3).unwrap();
            assert!(!once.recompute_box_terms);
            let mut twice = once.clone();
            twice.recompute_box_terms = true;
            let (a, b) = (outputs(&mut once), outputs(&mut twice));
            assert_same_bits(&a, &b);
            if limit < 10.0 {
                assert!(
                    a.iter().any(|(tau, _)| tau[0].abs() >= 0.999 * limit),
                    "the limit was never reached: {limit}"
                );
            }
        }
    }

    #[test]
    fn an_unused_asmo_is_skipped_bit_for_bit() {
        // The repaired preset (extended-state velocity), with the model as
        // the ASMO's input too so that its whole path is skipped.
        let mut params = FaftpcParameters::repaired();
        params.observer_input = ObserverInput::Model;
        let mut skipped = Faftpc::new(params.clone(), TwoLinkArm::paper(), 1e-3).unwrap();
        assert!(!skipped.asmo_used);
        let mut run = skipped.clone();
        run.asmo_used = true;
        let (a, b) = (outputs(&mut skipped), outputs(&mut run));
        assert_same_bits(&a, &b);
        // The ASMO did run in the second and not in the first.
        assert_ne!(run.observer().velocity(), Vector2::zeros());
        assert_eq!(skipped.observer().velocity(), Vector2::zeros());
        // Every other velocity source uses it.
        for velocity in [VelocitySource::Observer, VelocitySource::Measured] {
            let p = FaftpcParameters {
                velocity,
                ..params.clone()
            };
            assert!(Faftpc::new(p, TwoLinkArm::paper(), 1e-3).unwrap().asmo_used);
        }
    }
}
