//! Rejected runs are classified by the error's structure, not its text.

use armctl_paper::{Design, Outcome, PaperScenario, Rejection, RunRecord, RunSpec};

fn spec(scenario: PaperScenario, design: Design, period: f64) -> RunSpec {
    RunSpec {
        scenario,
        design,
        period,
        true_velocity: false,
        ablation: None,
    }
}

#[test]
fn barrier_mode_outside_the_funnel_is_recognised() {
    // Experiment 2 starts at q(0) = (0.8, 1.0), outside sigma(0) = 0.717.
    let spec = spec(PaperScenario::Exp2Case1, Design::ExactBarrier, 1e-3);
    let err = spec.scenario().unwrap_err();
    let Rejection::OutsideFunnel {
        joint,
        initial_error,
        sigma0,
    } = Rejection::of(&err)
    else {
        panic!("{err}");
    };
    assert_eq!(joint, 0);
    assert!((initial_error + 0.8).abs() < 1e-12, "{initial_error}");
    assert!(
        initial_error.abs() >= sigma0 && (sigma0 - 0.7167).abs() < 1e-4,
        "{sigma0}"
    );
    let record = RunRecord::run(&spec);
    assert!(matches!(
        record.outcome,
        Outcome::Rejected(Rejection::OutsideFunnel { joint: 0, .. })
    ));
    assert_eq!(record.status(), "rejected");
    assert_eq!(
        record.status_or_rejection(),
        "rejected: the initial error is outside the funnel, which the barrier mode cannot start from"
    );
}

#[test]
fn the_same_start_is_accepted_where_the_funnel_does_not_bind() {
    // The printed design's scaled error can start outside the funnel, and
    // the barrier can start inside it.
    spec(PaperScenario::Exp2Case1, Design::Printed, 1e-3)
        .scenario()
        .unwrap();
    spec(PaperScenario::Exp1Q0_2, Design::ExactBarrier, 1e-3)
        .scenario()
        .unwrap();
}

#[test]
fn another_rejection_keeps_the_message_that_names_the_scenario() {
    // 0.5 s is not an allowed control period.
    let spec = spec(PaperScenario::Exp1Q0, Design::Printed, 0.5);
    let err = spec.scenario().unwrap_err();
    let Rejection::Other(message) = Rejection::of(&err) else {
        panic!("{err}");
    };
    assert_eq!(message, err.to_string());
    assert!(
        message.starts_with("scenarios/paper/exp1-q0.toml [printed-500ms-observer/exp1-q0]: ")
            && message.contains("sim.control_period"),
        "{message}"
    );
    assert_eq!(
        RunRecord::run(&spec).status_or_rejection(),
        format!("rejected: {message}")
    );
}
