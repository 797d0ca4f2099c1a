//! `armctl tune`: the same bytes for any thread count, parameters within
//! their bounds, the tuned scenario accepted, the rule's values first.

use armctl::scenario::tuning::Tuning;
use armctl::scenario::Scenario;
use armctl_report::tune::{tune, TuneOptions};
use std::path::Path;

/// `armctl-tune-PID-NAME` in the temp directory, removed when dropped.
fn dir(name: &str) -> crate::tmp::TestDir {
    crate::tmp::TestDir::new("tune", name)
}

/// `d/base.toml` and `d/tune.toml` written, the tuning file read.
fn write_tuning(d: &Path, base: &str, tune: &str) -> Tuning {
    std::fs::write(d.join("base.toml"), base).unwrap();
    std::fs::write(d.join("tune.toml"), tune).unwrap();
    Tuning::from_path(&d.join("tune.toml")).unwrap()
}

fn no_progress(_: usize, _: usize) {}

/// The options of a tuning run of `controllers` with `budget` evaluations
/// each on `threads` threads (None: all cores), no progress shown.
fn options(controllers: &[&str], budget: usize, threads: Option<usize>) -> TuneOptions<'static> {
    TuneOptions {
        controllers: controllers.iter().map(|c| c.to_string()).collect(),
        budget,
        threads,
        progress: &no_progress,
    }
}

/// A small tuning file (3 s runs) with a training and a held-out case.
fn tuning(d: &Path) -> Tuning {
    write_tuning(
        d,
        "duration = 3.0\n[plant]\nq0 = [0.2, 0.2]\n[sim]\ncontrol_period = 0.002\n",
        r#"
seed = 5
[[train]]
name = "train"
scenario = "base.toml"
[[test]]
name = "friction"
scenario = "base.toml"
scale = { "friction.fs" = 1.5 }
[objective]
terms = [{ metric = "rms", weight = 100.0 }, { metric = "torque_variation", weight = 0.001 }]
constraints = { torque_limit = [150.0, 75.0] }
[[parameters.ctc]]
key = "controller.kp"
low = 100.0
high = 3000.0
[[parameters.ctc]]
key = "controller.kd"
low = 5.0
high = 200.0
scale = "linear"
"#,
    )
}

fn files(out: &Path) -> Vec<(String, Vec<u8>)> {
    let mut v = Vec::new();
    for name in [
        "tuning.csv",
        "report.md",
        "tuned.json",
        "tuned/ctc.toml",
        "tuned/pd.toml",
    ] {
        v.push((name.to_string(), std::fs::read(out.join(name)).unwrap()));
    }
    v
}

#[test]
fn the_outputs_are_the_same_bytes_for_any_thread_count() {
    let d = dir("threads");
    let t = tuning(&d);
    let run = |threads: usize| {
        let out = d.join(format!("out{threads}"));
        let o = tune(&t, &out, &options(&["ctc", "pd"], 13, Some(threads)), &[]).unwrap();
        (o, files(&out))
    };
    let (one, a) = run(1);
    let (_, b) = run(2);
    let (_, c) = run(3);
    assert_eq!(a, b);
    assert_eq!(a, c);
    // The same budget for every controller, the rule's values first.
    for t in &one.tuned {
        assert_eq!(t.records.len(), 13, "{}", t.name);
        assert_eq!(t.records[0].evaluation.generation, 0);
        let rule: Vec<f64> = t.parameters.iter().map(|p| p.rule).collect();
        assert_eq!(t.records[0].values, rule, "{}", t.name);
        // The best is never worse than the rule's values.
        let best = t
            .records
            .iter()
            .map(|r| r.cost.total)
            .fold(f64::INFINITY, f64::min);
        assert!(best <= t.records[0].cost.total);
        assert_eq!(best, armctl_report::tune::train_cost(t), "{}", t.name);
    }
    let csv = String::from_utf8(a[0].1.clone()).unwrap();
    assert_eq!(csv.lines().count(), 1 + 2 * 13);
    // The manifest lists what was written.
    let m = std::fs::read_to_string(d.join("out1/manifest.json")).unwrap();
    assert!(
        m.contains("\"complete\": true") && m.contains("tuned/ctc.toml"),
        "{m}"
    );
}

#[test]
fn parameters_stay_within_their_bounds_and_the_tuned_file_runs() {
    let d = dir("bounds");
    let t = tuning(&d);
    let out = d.join("out");
    let o = tune(&t, &out, &options(&["ctc"], 30, None), &[]).unwrap();
    let ctc = &o.tuned[0];
    assert_eq!(ctc.parameters[0].rule, 1000.0);
    assert_eq!(ctc.parameters[1].rule, 70.0);
    for r in &ctc.records {
        for (p, v) in ctc.parameters.iter().zip(&r.values) {
            assert!(p.bound.low <= *v && *v <= p.bound.high, "{} = {v}", p.key);
        }
    }
    // The tuned scenario is a complete scenario with the tuned values.
    let s = Scenario::from_path(&out.join("tuned/ctc.toml")).unwrap();
    let text = s.to_toml();
    assert!(
        text.contains(&format!("kp = {:?}", ctc.values[0])),
        "{text}"
    );
    let r = s.simulate().unwrap();
    assert!(r.completed());
    // The held-out case ran with the tuned values.
    assert_eq!(ctc.test.len(), 1);
    assert_eq!(ctc.test[0].case, "friction");
    assert!(o.report.contains("## Held-out cases"));
    // `compare --tuned` reads the same bits back from tuned.json (was one
    // ulp off at times: serde_json without `float_roundtrip`).
    let gains = armctl_report::tune::TunedGains::read(&out).unwrap();
    let (_, read) = gains.controllers.iter().find(|(n, _)| n == "ctc").unwrap();
    assert_eq!(read.len(), ctc.values.len());
    for ((key, x), y) in read.iter().zip(&ctc.values) {
        assert_eq!(x.to_bits(), y.to_bits(), "{key}: {x:?} read, {y:?} tuned");
    }
    // The case of the note: 97.73052880219721 read as 97.7305288021972.
    let x: f64 = serde_json::from_str("97.73052880219721").unwrap();
    assert_eq!(x, 97.73052880219721);
}

#[test]
fn a_key_the_controller_does_not_have_is_refused_before_any_run() {
    let d = dir("badkey");
    let mut t = tuning(&d);
    t.spec.parameters.get_mut("ctc").unwrap()[0].key = "controller.kpp".into();
    let opts = options(&["ctc"], 5, Some(1));
    let e = tune(&t, &d.join("out"), &opts, &[])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("parameters.ctc[0].key") && e.contains("controller.kpp"),
        "{e}"
    );
    assert!(!d.join("out").exists());
    let opts = TuneOptions {
        controllers: vec!["lqr".into()],
        ..opts
    };
    let e = tune(&t, &d.join("out"), &opts, &[])
        .unwrap_err()
        .to_string();
    assert!(e.contains("--controllers") && e.contains("lqr"), "{e}");
}

#[test]
fn every_controllers_default_parameters_exist_and_start_within_their_bounds() {
    let d = dir("defaults");
    let t = write_tuning(
        &d,
        "duration = 0.3\n[plant]\nq0 = [0.2, 0.2]\n",
        "[[train]]\nname = \"a\"\nscenario = \"base.toml\"\n[objective]\nterms = [{ metric = \"rms\", weight = 1.0 }]\n",
    );
    let all = armctl_report::compare::ALL_CONTROLLERS;
    let tuned = armctl_report::tune::tune_only(&t, &options(&all, 1, None)).unwrap();
    let joints = t.train[0].scenario.joints();
    for (name, t) in all.iter().zip(&tuned) {
        let defaults = armctl_report::tune::default_parameters(name, joints);
        assert!(!defaults.is_empty(), "{name}");
        assert_eq!(t.parameters.len(), defaults.len(), "{name}");
        for p in &t.parameters {
            assert!(
                p.bound.low <= p.rule && p.rule <= p.bound.high,
                "{name}: {} = {} outside [{}, {}]",
                p.key,
                p.rule,
                p.bound.low,
                p.bound.high
            );
        }
    }
}

#[test]
fn the_shipped_tuning_files_load() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tune");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        let text = std::fs::read_to_string(&p).unwrap();
        if text.contains("[objective]") {
            let t = Tuning::from_path(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert!(
                !t.test.is_empty() && t.spec.budget.is_some(),
                "{}",
                p.display()
            );
            n += 1;
        } else {
            Scenario::from_path(&p).unwrap();
        }
    }
    assert!(n >= 2, "{n} tuning files");
}
