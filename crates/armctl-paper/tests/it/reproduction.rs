//! The reproduction's runs: the paper scenarios as the paper application builds them.

use armctl::metrics::max_error_over_bound;
use armctl::scenario::Scenario;
use armctl::sim::RunStatus;
use armctl_paper::diagnostics::diagnostics;
use armctl_paper::{Design, PaperScenario, RunSpec, ScenarioSet};

#[test]
fn printed_design_diverges_within_a_second_at_1_ms() {
    // The finding of NOTES' last section, verified: every run of Experiment 1
    // at 1 ms leaves the funnel and diverges within a second.
    for scenario in PaperScenario::EXPERIMENT_1 {
        let id = scenario.id();
        let spec = RunSpec {
            scenario,
            design: Design::Printed,
            period: 1e-3,
            true_velocity: false,
            ablation: None,
        };
        let r = spec.scenario().unwrap().simulate().unwrap();
        match r.status {
            RunStatus::Diverged { t, .. } => assert!(t < 1.0, "{id}: {t}"),
            RunStatus::Completed => panic!("{id} should diverge"),
        }
        assert!(max_error_over_bound(&r.trace) > 1.0);
    }
}

#[test]
fn paper_scenario_files_are_what_the_reproduction_runs() {
    for scenario in PaperScenario::ALL {
        for (design, dir) in [(Design::Printed, "paper"), (Design::Repaired, "repaired")] {
            let id = scenario.id();
            let path = format!(
                "{}/../../scenarios/{dir}/{id}.toml",
                env!("CARGO_MANIFEST_DIR")
            );
            let file = Scenario::from_path(std::path::Path::new(&path)).unwrap();
            let spec = RunSpec {
                scenario,
                design,
                period: 1e-3,
                true_velocity: false,
                ablation: None,
            };
            assert_eq!(file.spec, spec.scenario().unwrap().spec, "{dir}/{id}");
        }
    }
}

#[test]
fn diagnostics_of_the_printed_design() {
    let printed = PaperScenario::Exp1Q0_2.load(ScenarioSet::Paper).unwrap();
    let d = diagnostics(&printed).unwrap();
    // The fal observer's linear zone: unstable at both gains, delta below 0.354.
    assert!(d
        .observer_poles
        .iter()
        .all(|(_, poles, ok)| !ok && poles.iter().any(|p| p.re > 0.0)));
    assert!((d.critical_delta - 0.3536).abs() < 1e-3 && d.delta < d.critical_delta);
    // M^-1 P reaches about 47 along the reference.
    assert!(
        (40.0..50.0).contains(&d.inertia_ratio.1),
        "{:?}",
        d.inertia_ratio
    );
    // Loop gain x 1 ms above 2, x 10 us below.
    assert!(d.loop_gain.0 * 1e-3 > 2.0 && d.loop_gain.1 * 1e-5 < 2.0);
    assert!(d.jerk.0 > d.jerk.2);
}
