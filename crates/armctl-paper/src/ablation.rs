//! The ablations of the repaired design: each reverts one of its changes
//! alone, to show which mechanism that change answers.

use armctl::control::faftpc::{ControlLaw, FaftpcParameters, FuzzyInputs, TorqueLimit};
use armctl::scenario::FaftpcSection;

/// One change of the repaired design, reverted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Ablation {
    /// The paper's fal observer instead of the sgn-form one.
    ObserverFal,
    /// The sgn observer with the low gains (5, 10).
    ObserverLowGain,
    /// P = diag(5, 7) instead of M(q).
    InertiaDiagonal,
    /// The printed law instead of the exact one.
    LawPaper,
    /// Plain clamping at the torque limit instead of direction-keeping scaling.
    LimitClamp,
    /// Eq. 37's sliding-variable learning instead of the momentum observer.
    LearningSliding,
    /// FLS inputs (q_i, v_i) instead of v_i.
    FlsPositionVelocity,
}

impl Ablation {
    /// Every ablation, in the order of the report's table.
    pub const ALL: [Ablation; 7] = [
        Ablation::ObserverFal,
        Ablation::ObserverLowGain,
        Ablation::InertiaDiagonal,
        Ablation::LawPaper,
        Ablation::LimitClamp,
        Ablation::LearningSliding,
        Ablation::FlsPositionVelocity,
    ];

    /// The name in run ids (`repaired-without-<slug>-...`).
    pub fn slug(self) -> &'static str {
        match self {
            Ablation::ObserverFal => "observer-fal",
            Ablation::ObserverLowGain => "observer-low-gain",
            Ablation::InertiaDiagonal => "inertia-diagonal",
            Ablation::LawPaper => "law-paper",
            Ablation::LimitClamp => "limit-clamp",
            Ablation::LearningSliding => "learning-sliding",
            Ablation::FlsPositionVelocity => "fls-position-velocity",
        }
    }

    /// The ablation with this slug; `None` for any other text, so that a
    /// typo cannot run the un-ablated design.
    pub fn from_slug(slug: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|a| a.slug() == slug)
    }

    /// What is reverted (the report's first column).
    pub fn what(self) -> &'static str {
        match self {
            Ablation::ObserverFal => "the paper's fal observer (gains 1, 2)",
            Ablation::ObserverLowGain => {
                "the sgn observer with gains 5, 10 (q3 L = 10, above the reference's jerk only)"
            }
            Ablation::InertiaDiagonal => "P = diag(5, 7) instead of M(q)",
            Ablation::LawPaper => "the printed law (ignores sigma's derivatives)",
            Ablation::LimitClamp => "plain clamping at the torque limit",
            Ablation::LearningSliding => {
                "Eq. 37 (w' = gamma s P^-1 zeta) instead of the momentum observer"
            }
            Ablation::FlsPositionVelocity => "FLS inputs (q_i, v_i), 25 rules, instead of v_i",
        }
    }

    /// The mechanism the reverted change answers (numbered as the report's
    /// diagnostics).
    pub fn mechanism(self) -> &'static str {
        match self {
            Ablation::ObserverFal => "1: the fal observer is unstable in its linear zone and lags",
            Ablation::ObserverLowGain => {
                "1: the gain must bound the closed loop's jerk, not only the reference's"
            }
            Ablation::InertiaDiagonal => {
                "2: M^-1 P far from I makes the velocity-loop gain too large for 1 ms"
            }
            Ablation::LawPaper => {
                "3: the printed law does not make s follow the reaching law under the scaling"
            }
            Ablation::LimitClamp => {
                "torque limit: clamping per joint bends the acceleration the law asks for"
            }
            Ablation::LearningSliding => "claim 3: s stays near 0, so Eq. 37 barely learns",
            Ablation::FlsPositionVelocity => "friction depends on velocity, not position",
        }
    }

    /// Reverts the change in a FAFTPC section (of the repaired design).
    pub fn apply(self, section: &mut FaftpcSection) {
        let paper = FaftpcParameters::paper();
        let p = &mut section.parameters;
        match self {
            Ablation::ObserverFal => p.observer = paper.observer,
            Ablation::ObserverLowGain => {
                p.observer.gain_small = 5.0;
                p.observer.gain_large = 10.0;
            }
            Ablation::InertiaDiagonal => p.inertia = paper.inertia,
            Ablation::LawPaper => p.law = ControlLaw::Paper,
            Ablation::LimitClamp => {
                p.torque_limit = TorqueLimit::Clamp {
                    limit: p.torque_limit.limit(),
                }
            }
            Ablation::LearningSliding => p.friction_learning = paper.friction_learning,
            Ablation::FlsPositionVelocity => p.fuzzy.inputs = FuzzyInputs::PositionVelocity,
        }
    }
}

impl std::fmt::Display for Ablation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.slug())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use armctl::scenario::FaftpcPreset;

    #[test]
    fn slugs_are_distinct_and_directory_safe() {
        let slugs: std::collections::HashSet<_> = Ablation::ALL.iter().map(|a| a.slug()).collect();
        assert_eq!(slugs.len(), Ablation::ALL.len());
        for s in slugs {
            assert!(
                !s.is_empty() && s.chars().all(|c| c.is_ascii_lowercase() || c == '-'),
                "{s}"
            );
        }
    }

    #[test]
    fn low_gain_applies_without_an_observer_table() {
        let mut section = FaftpcSection::from_preset(FaftpcPreset::Repaired);
        Ablation::ObserverLowGain.apply(&mut section);
        let observer = section.parameters.observer;
        assert_eq!((observer.gain_small, observer.gain_large), (5.0, 10.0));
        // The rest of the observer is still the repaired one.
        let repaired = FaftpcParameters::repaired().observer;
        assert_eq!(observer.form, repaired.form);
        assert_eq!(observer.q3, repaired.q3);
    }
}
