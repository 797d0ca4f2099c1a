//! Partial parameter sets: a scenario names a preset and overrides some of
//! its fields; every field left out keeps the preset's value, and the
//! resolved scenario spells out all of them.

use crate::control::faftpc::{
    ControlLaw, FaftpcParameters, FrictionLearning, FuzzyInputs, InertiaGain, LimitMode,
    ObserverInput, Switching, VelocitySource,
};
use crate::control::fuzzy::FuzzySets;
use crate::estimation::{AsmoParameters, ObserverForm};
use crate::performance::{ErrorMode, PerformanceKind, PerformanceParameters};
use serde::{Deserialize, Serialize};

macro_rules! patch {
    ($(#[$m:meta])* $patch:ident for $full:ty { $($field:ident : $ty:ty),* $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $patch {
            $(
                #[allow(missing_docs)]
                #[serde(default, skip_serializing_if = "Option::is_none")]
                pub $field: Option<$ty>,
            )*
        }
        impl $patch {
            /// Overrides the fields that are set.
            pub fn apply_to(&self, base: &mut $full) {
                $( if let Some(v) = &self.$field { base.$field = v.clone(); } )*
            }
            /// Every field set from `base`.
            pub fn full(base: &$full) -> Self {
                Self { $( $field: Some(base.$field.clone()), )* }
            }
        }
    };
}

patch!(
    /// `[controller.performance]`.
    PerformancePatch for PerformanceParameters {
        kind: PerformanceKind, sigma0: f64, sigma_inf: f64, omega: f64, tf: f64,
    }
);

patch!(
    /// `[controller.observer]`.
    ObserverPatch for AsmoParameters {
        form: ObserverForm, q1: f64, q2: f64, q3: f64, delta: f64, phi: f64,
        gain_small: f64, gain_large: f64, adaptation_rate: f64,
    }
);

patch!(
    /// `[controller.fuzzy]`.
    FuzzyPatch for FuzzySets { centres: Vec<f64>, width: f64 }
);

/// Named starting points of the FAFTPC parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "kebab-case")]
pub enum FaftpcPreset {
    /// The printed design, Section 4's values.
    #[default]
    Paper,
    /// The design repaired for a 1 kHz loop (docs/MODEL.md).
    Repaired,
}

impl FaftpcPreset {
    /// The preset's parameters.
    pub fn parameters(self) -> FaftpcParameters {
        match self {
            FaftpcPreset::Paper => FaftpcParameters::paper(),
            FaftpcPreset::Repaired => FaftpcParameters::repaired(),
        }
    }
}

/// `[controller]` with `kind = "faftpc"`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaftpcSection {
    /// "paper" (default) or "repaired".
    #[serde(default)]
    pub preset: FaftpcPreset,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub law: Option<ControlLaw>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error_mode: Option<ErrorMode>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switching: Option<Switching>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha1: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub alpha2: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub r: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sig_eps: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub p: Option<[f64; 2]>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia: Option<InertiaGain>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k1: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub k2: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fal_gamma: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fal_delta: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub adaptation_rate: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub friction_learning: Option<FrictionLearning>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_rate: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub momentum_gain: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<VelocitySource>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fuzzy_inputs: Option<FuzzyInputs>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_limit: Option<[f64; 2]>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limit_mode: Option<LimitMode>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub initial_weight: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight_bound: Option<f64>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub performance: Option<PerformancePatch>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observer: Option<ObserverPatch>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub observer_input: Option<ObserverInput>,
    #[allow(missing_docs)]
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fuzzy: Option<FuzzyPatch>,
}

macro_rules! overlay {
    ($src:expr, $dst:expr, $($field:ident),*) => {
        $( if let Some(v) = &$src.$field { $dst.$field = v.clone(); } )*
    };
}

impl FaftpcSection {
    /// The preset with the overrides applied.
    pub fn resolve(&self) -> FaftpcParameters {
        let mut p = self.preset.parameters();
        overlay!(
            self,
            p,
            law,
            error_mode,
            switching,
            alpha1,
            alpha2,
            r,
            sig_eps,
            p,
            inertia,
            k1,
            k2,
            fal_gamma,
            fal_delta,
            adaptation_rate,
            friction_learning,
            residual_rate,
            momentum_gain,
            velocity,
            fuzzy_inputs,
            torque_limit,
            limit_mode,
            initial_weight,
            weight_bound,
            observer_input
        );
        if let Some(x) = &self.performance {
            x.apply_to(&mut p.performance);
        }
        if let Some(x) = &self.observer {
            x.apply_to(&mut p.observer);
        }
        if let Some(x) = &self.fuzzy {
            x.apply_to(&mut p.fuzzy);
        }
        p
    }

    /// The same parameters with every field spelled out.
    pub fn spelled_out(&self) -> Self {
        let p = self.resolve();
        Self {
            preset: self.preset,
            law: Some(p.law),
            error_mode: Some(p.error_mode),
            switching: Some(p.switching),
            alpha1: Some(p.alpha1),
            alpha2: Some(p.alpha2),
            r: Some(p.r),
            sig_eps: Some(p.sig_eps),
            p: Some(p.p),
            inertia: Some(p.inertia),
            k1: Some(p.k1),
            k2: Some(p.k2),
            fal_gamma: Some(p.fal_gamma),
            fal_delta: Some(p.fal_delta),
            adaptation_rate: Some(p.adaptation_rate),
            friction_learning: Some(p.friction_learning),
            residual_rate: Some(p.residual_rate),
            momentum_gain: Some(p.momentum_gain),
            velocity: Some(p.velocity),
            fuzzy_inputs: Some(p.fuzzy_inputs),
            torque_limit: Some(p.torque_limit),
            limit_mode: Some(p.limit_mode),
            initial_weight: Some(p.initial_weight),
            weight_bound: Some(p.weight_bound),
            performance: Some(PerformancePatch::full(&p.performance)),
            observer: Some(ObserverPatch::full(&p.observer)),
            observer_input: Some(p.observer_input),
            fuzzy: Some(FuzzyPatch::full(&p.fuzzy)),
        }
    }
}
