//! Baselines and the comparison.

use armctl::scenario::Scenario;
use armctl_report::compare::{compare, scenario_for, ALL_CONTROLLERS};

fn base(text: &str) -> Scenario {
    Scenario::from_toml_str(text, "compare-test").unwrap()
}

#[test]
fn every_baseline_tracks_on_the_frictionless_exact_model_arm() {
    // Start on the reference, no friction: each baseline must follow Eq. 43.
    // PD and PID have no acceleration feed-forward and lag by about
    // M a_d / Kp (0.05-0.1 rad here); the model-based ones are exact.
    let b = base("duration = 10.0\n[friction]\nmodel = \"none\"\n[plant]\nq0 = [0.0, 0.004]\n");
    for (name, tol) in [
        ("pd", 0.15),
        ("pid", 0.15),
        ("ctc", 1e-3),
        ("smc", 1e-3),
        ("afsmc", 0.05),
    ] {
        let r = scenario_for(&b, name).unwrap().simulate().unwrap();
        assert!(r.completed(), "{name}");
        let worst = r
            .trace
            .rows()
            .filter(|x| x.t() >= 2.0)
            .map(|x| x.error(0).abs().max(x.error(1).abs()))
            .fold(0.0, f64::max);
        assert!(worst < tol, "{name}: max error after 2 s {worst}");
    }
}

#[test]
fn every_controller_sees_the_same_sensor_noise() {
    let b = base(
        "duration = 1.0\nseed = 42\n[plant]\nq0 = [0.2, 0.2]\n[sensor]\nposition_noise = 1e-4\n",
    );
    let noise = |name: &str| -> Vec<f64> {
        let r = scenario_for(&b, name).unwrap().simulate().unwrap();
        r.trace
            .rows()
            .take(300)
            .map(|x| x.q_meas(0) - x.q(0))
            .collect()
    };
    let reference = noise("pd");
    for name in ["ctc", "faftpc-repaired", "afsmc"] {
        let other = noise(name);
        for (a, b) in reference.iter().zip(&other) {
            assert!((a - b).abs() < 1e-15, "{name}");
        }
    }
}

#[test]
fn comparison_writes_every_controller_with_every_metric() {
    let dir = crate::tmp::TestDir::absent("compare", "all");
    let b = base("duration = 4.0\n[plant]\nq0 = [0.2, 0.2]\n");
    let names: Vec<String> = ALL_CONTROLLERS.iter().map(|s| s.to_string()).collect();
    let c = compare(&b, &names, &dir, &[]).unwrap();
    assert_eq!(c.entries.len(), 10);
    let csv = std::fs::read_to_string(dir.join("comparison.csv")).unwrap();
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    assert_eq!(header[0], "controller");
    assert_eq!(lines.count(), 10);
    for e in &c.entries {
        let m = e.metrics.as_ref().expect("every controller runs");
        for (name, v) in m.columns() {
            // Every metric is a number except the estimates a controller does not make.
            if !name.starts_with("friction_estimate")
                && !name.starts_with("velocity_estimate")
                && m.completed
            {
                assert!(v.is_finite(), "{} {name}", e.name);
            }
        }
    }
    // Computed torque with an exact model beats PD in RMS error.
    let rms = |n: &str| {
        c.entries
            .iter()
            .find(|e| e.name == n)
            .unwrap()
            .metrics
            .as_ref()
            .unwrap()
            .rms
            .clone()
    };
    assert!(rms("ctc")[0] < rms("pd")[0] && rms("ctc")[1] < rms("pd")[1]);
    for f in [
        "comparison.md",
        "errors.svg",
        "errors.png",
        "torques.svg",
        "torques.png",
    ] {
        assert!(dir.join(f).exists(), "{f}");
    }
    assert!(c.markdown.contains("## Reading"));
}

#[test]
fn chattering_rises_with_the_switching_gain() {
    let mut tv = Vec::new();
    for k in [0.5, 2.0, 8.0] {
        let s = base(&format!(
            "duration = 4.0\n[plant]\nq0 = [0.2, 0.2]\n[controller]\nkind = \"smc\"\nvelocity = \"difference\"\nswitching = {k}\nboundary = 0.005\n"
        ));
        let r = s.simulate().unwrap();
        assert!(r.completed());
        tv.push(armctl::metrics::torque_variation_rate(&r.trace, 0, 2.0));
    }
    assert!(tv[0] < tv[1] && tv[1] < tv[2], "{tv:?}");
}

#[test]
fn unknown_controller_is_an_input_error() {
    let b = base("duration = 1.0\n");
    let err = compare(&b, &["pd".into(), "lqr".into()], &std::env::temp_dir(), &[]).unwrap_err();
    assert!(err.is_bad_input() && err.to_string().contains("lqr"));
    let err = compare(&b, &["pd".into(), "pd".into()], &std::env::temp_dir(), &[]).unwrap_err();
    assert!(
        err.is_bad_input() && err.to_string().contains("`pd` twice"),
        "{err}"
    );
}

#[test]
fn a_controller_whose_signals_blow_up_is_diverged_and_ties_are_no_wins() {
    // The torque-limited comparison of the reproduction, first 2 s: the
    // exact law with the barrier holds the plant below 1e3 rad/s behind the
    // limit while its own torque runs off (issue 14).
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../scenarios/repaired/exp1-q0.2.toml"
    ))
    .unwrap();
    let mut b = Scenario::from_toml_str(&text, "scenarios/repaired/exp1-q0.2.toml").unwrap();
    b.spec.duration = 2.0;
    let b = Scenario::from_spec(b.spec, "repaired exp1-q0.2, 2 s").unwrap();
    let dir = std::env::temp_dir().join(format!("armctl-compare-div-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let names: Vec<String> = ["smc", "ftsm", "faftpc-exact", "faftpc-repaired"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let c = compare(&b, &names, &dir, &[]).unwrap();
    let exact = c.entries.iter().find(|e| e.name == "faftpc-exact").unwrap();
    assert!(
        exact.status.starts_with("diverged at") && exact.status.contains("the controller's"),
        "{}",
        exact.status
    );
    assert!(!exact.metrics.as_ref().unwrap().completed);
    // Every controller starts at the same abs(e)/sigma: the worst bound
    // ratio of those that never exceed it is that value, a tie decided at
    // t = 0, which is no win (ftsm, without the friction estimate, now
    // rises above it under the braking surface: 0.40 against 0.28).
    assert!(
        c.markdown
            .contains("worst_bound_ratio (with smc; the value at t = 0)"),
        "{}",
        c.markdown
    );
    let summary_row = c
        .markdown
        .lines()
        .skip_while(|l| !l.starts_with("## Summary"))
        .find(|l| l.starts_with("| faftpc-repaired |"))
        .unwrap();
    let cells: Vec<&str> = summary_row.split('|').map(str::trim).collect();
    // worst_bound_ratio is the 11th metric of the summary: not bold.
    assert!(cells[12].starts_with("2.79"), "{summary_row}");
    assert!(!cells[12].contains("**"), "{summary_row}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn runs_within_the_transient_say_their_chattering_is_not_measured() {
    // Was "chattering NaN against NaN N m/s": a run that ends within the
    // 2 s transient has no samples for the torque variation.
    let dir = crate::tmp::TestDir::absent("compare", "short");
    let b = base("duration = 0.5\n[plant]\nq0 = [0.2, 0.2]\n");
    let names: Vec<String> = ["ctc", "smc", "ftsm", "faftpc-repaired"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    compare(&b, &names, &dir, &[]).unwrap();
    let md = std::fs::read_to_string(dir.join("comparison.md")).unwrap();
    assert!(
        !md.contains("NaN N m/s") && !md.contains("NaN against"),
        "{md}"
    );
    assert!(
        md.contains("smc against ctc, same linear gains): chattering not measured (the runs end within the 2 s transient), RMS"),
        "{md}"
    );
    assert!(!md.contains("Least chattering"), "{md}");
}
