//! The ablations: named by their slugs, each changing exactly what it names.

use armctl::control::faftpc::{
    ControlLaw, FaftpcParameters, FrictionLearning, FuzzyInputs, InertiaGain, TorqueLimit,
};
use armctl::scenario::{ControllerSection, Scenario};
use armctl_paper::scenarios::faftpc_parameters;
use armctl_paper::{Ablation, Design, PaperScenario, RunSpec};

/// The slugs of the run ids and the report, as the baseline reproduction has them.
const SLUGS: [&str; 7] = [
    "observer-fal",
    "observer-low-gain",
    "inertia-diagonal",
    "law-paper",
    "limit-clamp",
    "learning-sliding",
    "fls-position-velocity",
];

fn repaired(ablation: Option<Ablation>) -> Scenario {
    RunSpec {
        scenario: PaperScenario::Exp1Q0_2,
        design: Design::Repaired,
        period: 1e-3,
        true_velocity: false,
        ablation,
    }
    .scenario()
    .unwrap()
}

#[test]
fn every_slug_round_trips() {
    let slugs: Vec<&str> = Ablation::ALL.iter().map(|a| a.slug()).collect();
    assert_eq!(slugs, SLUGS);
    for a in Ablation::ALL {
        assert_eq!(Ablation::from_slug(a.slug()), Some(a));
        assert_eq!(a.to_string(), a.slug());
    }
}

#[test]
fn an_unknown_slug_is_rejected() {
    for typo in [
        "",
        "observer",
        "observer-fall",
        "Observer-Fal",
        "observer_fal",
        " law-paper",
        "law-paper ",
    ] {
        assert_eq!(Ablation::from_slug(typo), None, "{typo:?}");
    }
}

/// Sets, in `ablated`, the field the ablation names back to its value in
/// `base`, after checking that it differs there as the ablation says.
fn restore_named_field(a: Ablation, ablated: &mut FaftpcParameters, base: &FaftpcParameters) {
    match a {
        Ablation::ObserverFal => {
            assert_eq!(ablated.observer, FaftpcParameters::paper().observer);
            assert_ne!(ablated.observer, base.observer);
            ablated.observer = base.observer;
        }
        Ablation::ObserverLowGain => {
            assert_eq!(
                (ablated.observer.gain_small, ablated.observer.gain_large),
                (5.0, 10.0)
            );
            assert_ne!(
                (base.observer.gain_small, base.observer.gain_large),
                (5.0, 10.0)
            );
            ablated.observer.gain_small = base.observer.gain_small;
            ablated.observer.gain_large = base.observer.gain_large;
        }
        Ablation::InertiaDiagonal => {
            assert_eq!(
                (base.inertia.clone(), ablated.inertia.clone()),
                (
                    InertiaGain::Model {},
                    InertiaGain::Diagonal {
                        p: [5.0, 7.0].into()
                    }
                )
            );
            ablated.inertia = base.inertia.clone();
        }
        Ablation::LawPaper => {
            assert_eq!(
                (base.law, ablated.law),
                (ControlLaw::Exact, ControlLaw::Paper)
            );
            ablated.law = base.law;
        }
        Ablation::LimitClamp => {
            assert_eq!(
                base.torque_limit,
                TorqueLimit::ScaleFeedback {
                    limit: [150.0, 75.0].into()
                }
            );
            assert_eq!(
                ablated.torque_limit,
                TorqueLimit::Clamp {
                    limit: [150.0, 75.0].into()
                }
            );
            ablated.torque_limit = base.torque_limit.clone();
        }
        Ablation::LearningSliding => {
            assert!(matches!(
                base.friction_learning,
                FrictionLearning::Residual { .. }
            ));
            assert_eq!(
                ablated.friction_learning,
                FrictionLearning::Sliding { rate: 0.2 }
            );
            ablated.friction_learning = base.friction_learning;
        }
        Ablation::FlsPositionVelocity => {
            assert_ne!(base.fuzzy.inputs, FuzzyInputs::PositionVelocity);
            assert_eq!(ablated.fuzzy.inputs, FuzzyInputs::PositionVelocity);
            ablated.fuzzy.inputs = base.fuzzy.inputs;
        }
    }
}

#[test]
fn each_ablation_changes_the_field_it_names_and_nothing_else() {
    let base = repaired(None);
    let base_parameters = faftpc_parameters(&base).unwrap();
    for a in Ablation::ALL {
        let ablated = repaired(Some(a));
        let mut parameters = faftpc_parameters(&ablated).unwrap();
        assert_ne!(parameters, base_parameters, "{a}");
        restore_named_field(a, &mut parameters, &base_parameters);
        assert_eq!(parameters, base_parameters, "{a}");
        // Outside the controller the scenario is the un-ablated one.
        let mut spec = ablated.spec.clone();
        spec.controller = ControllerSection::default();
        let mut base_spec = base.spec.clone();
        base_spec.controller = ControllerSection::default();
        assert_eq!(spec, base_spec, "{a}");
    }
}
