//! The claims table and the report's statements, checked against the runs'
//! traces (the numbers of the CSVs), computed here independently.

use armctl::sim::Trace;
use armctl_paper::claims::{evaluate_claims, DesignColumn, CLAIMS, SETTLING_BAND};
use armctl_paper::diagnostics::{largest_limit_fraction, limit_bursts};
use armctl_paper::runs::{find, run_all, runaway_time, RUNAWAY_SPEED};
use armctl_paper::{Ablation, Design, PaperScenario, RunRecord, RunSpec};

fn spec(
    scenario: PaperScenario,
    design: Design,
    period: f64,
    true_velocity: bool,
    ablation: Option<Ablation>,
) -> RunSpec {
    RunSpec {
        scenario,
        design,
        period,
        true_velocity,
        ablation,
    }
}

/// The last sample with abs(e1) above the band (0 if none), from the rows.
fn settling_e1(t: &Trace) -> f64 {
    let mut last = 0.0;
    for x in t.rows() {
        if x.error(0).abs() > SETTLING_BAND {
            last = x.t();
        }
    }
    last
}

#[test]
fn claim_4_is_scored_on_e1_without_and_with_the_torque_limit() {
    let mut specs = Vec::new();
    for scenario in PaperScenario::EXPERIMENT_2 {
        specs.push(spec(scenario, Design::Repaired, 1e-3, false, None));
        specs.push(spec(
            scenario,
            Design::Repaired,
            1e-3,
            false,
            Some(Ablation::NoTorqueLimit),
        ));
    }
    let runs = run_all(&specs);
    let col = DesignColumn {
        title: "repaired, 1 ms".into(),
        design: Design::Repaired,
        period: 1e-3,
        true_velocity: false,
    };
    let v = evaluate_claims(&runs, &col);
    assert!(CLAIMS[3].starts_with("4a.") && CLAIMS[4].starts_with("4b."));
    let settle = |ablation: Option<Ablation>| -> Vec<f64> {
        PaperScenario::EXPERIMENT_2
            .iter()
            .map(|&s| {
                let r = runs
                    .iter()
                    .find(|r| r.spec.scenario == s && r.spec.ablation == ablation)
                    .unwrap();
                assert!(r.completed(), "{:?}", r.spec);
                settling_e1(r.trace().unwrap())
            })
            .collect()
    };
    for (k, ablation) in [(3, Some(Ablation::NoTorqueLimit)), (4, None)] {
        let s = settle(ablation);
        let falls = s[0] > s[1] && s[1] > s[2];
        assert_eq!(v[k].reproduced, Some(falls), "{:?}: {s:?}", v[k]);
        let numbers = format!("= {:.3}, {:.3}, {:.3} s for cases 1-3", s[0], s[1], s[2]);
        assert!(v[k].evidence.contains(&numbers), "{numbers} in {:?}", v[k]);
    }
    // The finding the report states: without the limit e1 settles faster
    // with larger gains; under the limit it does not.
    assert_eq!(v[3].reproduced, Some(true), "{:?}", v[3]);
    assert_eq!(v[4].reproduced, Some(false), "{:?}", v[4]);
    // A design without a torque limit has no 4b.
    let printed = DesignColumn {
        title: "printed".into(),
        design: Design::Printed,
        period: 1e-3,
        true_velocity: false,
    };
    assert_eq!(evaluate_claims(&runs, &printed)[4].reproduced, None);
}

#[test]
fn the_first_breach_and_the_divergence_are_reported_apart() {
    let runs = run_all(&[
        spec(PaperScenario::Exp1Q0, Design::Printed, 1e-3, false, None),
        spec(PaperScenario::Exp1Q0_2, Design::Printed, 1e-3, false, None),
    ]);
    for r in &runs {
        let t = r.trace().unwrap();
        let breach = t
            .rows()
            .find(|x| (0..2).any(|i| x.error(i).abs() > x.sigma()))
            .map(|x| x.t())
            .unwrap();
        let end = r
            .diverged_at()
            .expect("the printed design diverges at 1 ms");
        assert!(breach > 0.0 && breach < end, "{breach} {end}");
        assert_eq!(
            r.funnel_and_divergence(),
            format!("left the funnel at {breach:.3} s; diverged at {end:.3} s")
        );
    }
    let col = DesignColumn {
        title: "printed, 1 ms".into(),
        design: Design::Printed,
        period: 1e-3,
        true_velocity: false,
    };
    let c1 = &evaluate_claims(&runs, &col)[0];
    assert_eq!(c1.reproduced, Some(false));
    for r in &runs {
        assert!(c1.evidence.contains(&r.funnel_and_divergence()), "{c1:?}");
    }
}

#[test]
fn a_run_leaves_the_bounded_regime_long_before_the_divergence_rule_stops_it() {
    // The printed law with the true velocity at 1 ms (issue 14: "diverged at
    // 1.836 s" while a joint was at 801 rad/s at 6 ms).
    let r = RunRecord::run(&spec(
        PaperScenario::Exp1Q0_2,
        Design::Printed,
        1e-3,
        true,
        None,
    ));
    let t = r.trace().unwrap();
    let first_fast = t
        .rows()
        .find(|x| x.v(0).abs() > RUNAWAY_SPEED || x.v(1).abs() > RUNAWAY_SPEED)
        .map(|x| x.t());
    assert_eq!(runaway_time(t), first_fast);
    assert_eq!(r.runaway(), first_fast);
    let away = first_fast.unwrap();
    let end = r.diverged_at().unwrap();
    assert!(
        away < 0.01 && end > 1.0,
        "ran away at {away}, stopped at {end}"
    );
}

#[test]
fn with_eq_27s_surface_the_limit_is_never_reached_in_steady_state() {
    // With the braking surface the repaired design does reach the limit in
    // short bursts after 2.5 s (a finding, docs/MODEL.md 11b); with Eq. 27's
    // surface (the design before it) it does not. (With the braking
    // surface the sgn ASMO's runs no longer show the bursts of section 11
    // either; the test of their mechanism went with Eq. 27's surface.)
    let limit = [150.0, 75.0];
    let runs = run_all(&[
        spec(
            PaperScenario::Exp1Q0_5,
            Design::Repaired,
            1e-3,
            false,
            Some(Ablation::SurfacePaper),
        ),
        spec(
            PaperScenario::Exp2Case3,
            Design::Repaired,
            1e-3,
            false,
            Some(Ablation::SurfacePaper),
        ),
    ]);
    for r in &runs {
        let t = r.trace().unwrap();
        assert!(limit_bursts(t, &limit, 2.5).is_empty(), "{:?}", r.spec);
        let largest = t
            .rows()
            .filter(|x| x.t() >= 2.5)
            .map(|x| (x.tau(0).abs() / 150.0).max(x.tau(1).abs() / 75.0))
            .fold(0.0, f64::max);
        assert!(largest < 1.0);
        assert_eq!(largest_limit_fraction(t, &limit, 2.5), largest);
    }
    // The report's lookup of the repaired run at 1 ms takes no ablated run.
    assert!(find(
        &runs,
        Design::Repaired,
        1e-3,
        false,
        PaperScenario::Exp1Q0_5
    )
    .is_none());
}

#[test]
fn claim_3_is_not_tested_where_the_fls_is_not_trained_and_keeps_the_ratio_as_evidence() {
    use armctl_paper::claims::friction_ratios;
    let column = |design: Design| DesignColumn {
        title: "1 ms".into(),
        design,
        period: 1e-3,
        true_velocity: false,
    };
    let mut specs = Vec::new();
    for scenario in PaperScenario::EXPERIMENT_1 {
        specs.push(spec(scenario, Design::Repaired, 1e-3, false, None));
        specs.push(spec(scenario, Design::Printed, 1e-3, false, None));
    }
    let runs = run_all(&specs);
    // The repaired design's fuzzy weights have rate 0: claim 3 is not scored.
    for r in runs.iter().filter(|r| r.spec.design == Design::Repaired) {
        let p = armctl_paper::scenarios::faftpc_parameters(r.scenario().unwrap()).unwrap();
        assert_eq!(p.friction_learning.rate(), 0.0);
    }
    let v = evaluate_claims(&runs, &column(Design::Repaired));
    assert!(CLAIMS[2].starts_with("3. The FLS"));
    assert_eq!(v[2].reproduced, None, "{:?}", v[2]);
    assert!(!v[2].holds());
    assert_eq!(v[2].unscored, "not tested");
    assert!(
        v[2].evidence
            .starts_with("the FLS is not trained in this design (rate 0)"),
        "{}",
        v[2].evidence
    );
    // The observer's friction ratio is still shown, per scenario.
    for r in runs.iter().filter(|r| r.spec.design == Design::Repaired) {
        let (a, b) = friction_ratios(r.trace().unwrap());
        let shown = format!(
            "{}: RMS(F - F_hat)/RMS(F) over 10-20 s = ({a:.2}, {b:.2})",
            r.spec.scenario.id()
        );
        assert!(
            v[2].evidence.contains(&shown),
            "{shown} in {}",
            v[2].evidence
        );
    }
    // The printed design trains its FLS (rate > 0): claim 3 is scored there.
    for r in runs.iter().filter(|r| r.spec.design == Design::Printed) {
        let p = armctl_paper::scenarios::faftpc_parameters(r.scenario().unwrap()).unwrap();
        assert!(p.friction_learning.rate() > 0.0);
    }
    let printed = evaluate_claims(&runs, &column(Design::Printed));
    assert!(printed[2].reproduced.is_some(), "{:?}", printed[2]);
    assert!(!printed[2].evidence.contains("not trained"));
}
