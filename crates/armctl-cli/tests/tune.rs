//! `armctl tune` and `armctl compare --tuned` end to end on a tiny budget.

use std::path::{Path, PathBuf};
use std::process::Command;

fn armctl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_armctl"))
}

#[path = "../../armctl-report/tests/it/tmp.rs"]
mod tmp;

/// `armctl-cli-tune-PID-NAME` in the temp directory, removed when dropped.
fn tmp(name: &str) -> tmp::TestDir {
    tmp::TestDir::new("cli-tune", name)
}

const TUNING: &str = r#"
seed = 2
budget = 6
controllers = ["ctc", "smc"]
[[train]]
name = "short"
scenario = "base.toml"
[[test]]
name = "noise"
scenario = "base.toml"
set = { "sensor.position_noise" = 1e-4 }
[objective]
terms = [{ metric = "rms", weight = 100.0 }]
constraints = { torque_limit = [150.0, 75.0] }
"#;

fn setup(d: &Path) -> PathBuf {
    std::fs::write(
        d.join("base.toml"),
        "duration = 2.5\n[plant]\nq0 = [0.2, 0.2]\n[sim]\ncontrol_period = 0.002\n",
    )
    .unwrap();
    let f = d.join("tune.toml");
    std::fs::write(&f, TUNING).unwrap();
    f
}

/// `armctl tune FILE EXTRA... --out OUT`.
fn run_tune(file: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    armctl()
        .arg("tune")
        .arg(file)
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap()
}

/// [`run_tune`], which must succeed; its stdout.
fn tune_ok(file: &Path, out: &Path, extra: &[&str]) -> String {
    let o = run_tune(file, out, extra);
    assert!(
        o.status.success(),
        "{}: {}",
        file.display(),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A tuning file of one training case on `scenario`, after `head`
/// (`budget = 1\ncontrollers = ...`).
fn one_case_tuning(head: &str, scenario: &str) -> String {
    format!(
        "{head}[[train]]\nname = \"a\"\nscenario = \"{scenario}\"\n[objective]\nterms = [{{ metric = \"rms\", weight = 1.0 }}]\n"
    )
}

/// `d/ur5.toml`: 0.05 s of PD on the UR5 (robots/ur5).
fn write_ur5(d: &Path) {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");
    std::fs::write(
        d.join("ur5.toml"),
        format!(
            "duration = 0.05\n[plant]\nurdf = \"{root}/robots/ur5/ur5.urdf\"\nq0 = [0.0, -1.2, 1.2, -1.57, -1.57, 0.0]\n[controller]\nkind = \"pd\"\n"
        ),
    )
    .unwrap();
}

#[test]
fn tune_writes_its_files_and_compare_takes_the_tuned_gains() {
    let d = tmp("e2e");
    let file = setup(&d);
    let out = d.join("out");
    let stdout = tune_ok(&file, &out, &["--threads", "2"]);
    assert!(stdout.contains("12 evaluations"), "{stdout}");
    for f in [
        "report.md",
        "tuning.csv",
        "tuned.json",
        "tuned/ctc.toml",
        "tuned/smc.toml",
        "convergence-ctc.png",
        "convergence-smc.svg",
        "manifest.json",
    ] {
        assert!(out.join(f).is_file(), "{f}");
    }
    let csv = std::fs::read_to_string(out.join("tuning.csv")).unwrap();
    assert_eq!(csv.lines().count(), 13);
    // The tuned files are scenarios run and check accept.
    let c = armctl()
        .args(["check", out.join("tuned/smc.toml").to_str().unwrap()])
        .output()
        .unwrap();
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    // compare --tuned runs smc with its tuned gains: the same metrics as the tuned file's run.
    let cmp = d.join("cmp");
    let c = armctl()
        .args([
            "compare",
            d.join("base.toml").to_str().unwrap(),
            "--controllers",
            "pd,smc",
            "--tuned",
        ])
        .arg(&out)
        .arg("--out")
        .arg(&cmp)
        .output()
        .unwrap();
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    let md = std::fs::read_to_string(cmp.join("comparison.md")).unwrap();
    assert!(
        md.contains("Tuned gains from") && md.contains("for: ctc, smc"),
        "{md}"
    );
    let run = d.join("run");
    let r = armctl()
        .args([
            "run",
            out.join("tuned/smc.toml").to_str().unwrap(),
            "--no-plots",
            "--out",
        ])
        .arg(&run)
        .output()
        .unwrap();
    assert!(r.status.success());
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(run.join("summary.json")).unwrap()).unwrap();
    let rms1 = summary["metrics"]["rms"][0].as_f64().unwrap();
    let table = std::fs::read_to_string(cmp.join("comparison.csv")).unwrap();
    let smc = table.lines().find(|l| l.starts_with("smc,")).unwrap();
    assert!(
        smc.contains(&format!(",{rms1:?},")),
        "{rms1:?} not in {smc}"
    );
    // A directory without tuned.json is refused (exit code 2).
    let c = armctl()
        .args(["compare", d.join("base.toml").to_str().unwrap(), "--tuned"])
        .arg(&d)
        .arg("--out")
        .arg(d.join("cmp2"))
        .output()
        .unwrap();
    assert_eq!(c.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&c.stderr).contains("tuned.json"));
    // So is a tuning whose manifest says it is incomplete.
    let m = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    std::fs::write(
        out.join("manifest.json"),
        m.replace("\"complete\": true", "\"complete\": false"),
    )
    .unwrap();
    let c = armctl()
        .args(["compare", d.join("base.toml").to_str().unwrap(), "--tuned"])
        .arg(&out)
        .arg("--out")
        .arg(d.join("cmp3"))
        .output()
        .unwrap();
    assert_eq!(c.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&c.stderr).contains("incomplete"),
        "{}",
        String::from_utf8_lossy(&c.stderr)
    );
}

#[test]
fn a_bad_tuning_file_exits_2_naming_the_file_and_the_key() {
    let d = tmp("bad");
    let file = setup(&d);
    let cases = [
        (TUNING.replace("seed = 2", "seed = 2\nsigma = 0.2"), "sigma"),
        (
            TUNING.replace("\"rms\"", "\"rms_error\""),
            "objective.terms[0].metric",
        ),
        (
            TUNING.replace("\"sensor.position_noise\"", "\"sensor.position_nois\""),
            "test[0].set.\"sensor.position_nois\"",
        ),
        (
            format!(
                "{TUNING}[[parameters.smc]]\nkey = \"controller.lambda\"\nlow = 0.0\nhigh = 5.0\n"
            ),
            "parameters.smc[0]",
        ),
        (
            format!(
                "{TUNING}[[parameters.smc]]\nkey = \"controller.lambdaa\"\nlow = 1.0\nhigh = 5.0\n"
            ),
            "parameters.smc[0].key",
        ),
        // Was accepted and ignored: a controller name that is none.
        (
            format!("{TUNING}[[parameters.zz]]\nkey = \"controller.kp\"\nlow = 1.0\nhigh = 5.0\n"),
            "parameters.zz",
        ),
        // Was checked, then discarded: the case's [controller] is replaced
        // by each tuned controller's.
        (
            TUNING.replace(
                "scenario = \"base.toml\"\n[[test]]",
                "scenario = \"base.toml\"\nset = { \"controller.k1\" = 1e5 }\n[[test]]",
            ),
            "train[0].set.\"controller.k1\"",
        ),
        (
            TUNING.replace(
                "set = { \"sensor.position_noise\" = 1e-4 }",
                "scale = { \"controller.kp\" = 2.0 }",
            ),
            "test[0].scale.\"controller.kp\"",
        ),
        // Was tuned: a parameter outside the controller's section moved
        // pd's start (and compare --tuned then ran the controllers on
        // different scenarios).
        (
            format!("{TUNING}[[parameters.pd]]\nkey = \"plant.q0[0]\"\nlow = 0.1\nhigh = 0.3\n"),
            "parameters.pd[0].key",
        ),
        (
            format!("{TUNING}[[parameters.ctc]]\nkey = \"seed\"\nlow = 1.0\nhigh = 100.0\n"),
            "parameters.ctc[0].key",
        ),
        // Was "one number, or one per joint" for a list of three.
        (
            TUNING.replace("[150.0, 75.0]", "[150.0, 75.0, 3.0]"),
            "objective.constraints.torque_limit",
        ),
        // A seed past 2^53 in a case's `set`: the range `set` takes, not
        // a scenario file's 2^64 - 1.
        (
            TUNING.replace(
                "\"sensor.position_noise\" = 1e-4",
                "\"seed\" = 18446744073709551615",
            ),
            "test[0].set.seed",
        ),
    ];
    for (text, key) in cases {
        std::fs::write(&file, text).unwrap();
        let o = run_tune(&file, &d.join("out"), &[]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(
            err.contains(key) && err.contains("tune.toml"),
            "{key}: {err}"
        );
        // `armctl check` refuses what tune refuses, with the same message
        // (it said ok on a bad parameter key and an unknown controller).
        let c = armctl().arg("check").arg(&file).output().unwrap();
        assert_eq!(c.status.code(), Some(2), "check, {key}");
        assert_eq!(String::from_utf8_lossy(&c.stderr), err, "check, {key}");
        if key.ends_with("[0].key") && !key.contains("smc") {
            assert!(
                err.contains("[controller] section, `controller.<name>`"),
                "{err}"
            );
        }
        if key == "objective.constraints.torque_limit" {
            assert!(err.contains("one per joint (2)"), "{err}");
        }
        if key == "test[0].set.seed" {
            assert!(
                err.contains("-9007199254740991 to 9007199254740991 (2^53 - 1)")
                    && !err.contains("taken only by"),
                "{err}"
            );
        }
        if key == "parameters.zz" {
            assert!(err.contains("pd, pid, ctc"), "{err}");
        }
        if key.contains("controller.") {
            assert!(err.contains("[[parameters.<controller>]]"), "{err}");
        }
        assert!(!d.join("out").exists(), "{key}");
    }
    // Command-line errors too.
    std::fs::write(&file, TUNING).unwrap();
    for (args, key) in [
        (vec!["--controllers", "ctc,lqr"], "lqr"),
        (vec!["--budget", "0"], "--budget"),
        (vec!["--threads", "0"], "--threads"),
    ] {
        let o = run_tune(&file, &d.join("out"), &args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{key}: {err}");
        assert!(err.contains(key), "{key}: {err}");
    }
}

#[test]
fn a_budget_past_the_limit_exits_2_naming_it_and_the_range() {
    // Was an abort (an allocation of 4.8 TB in the optimiser, exit 134) for
    // the file's budget and a capacity-overflow panic (exit 101) for the flag.
    let d = tmp("budget");
    let file = setup(&d);
    std::fs::write(&file, TUNING.replace("budget = 6", "budget = 100000000000")).unwrap();
    let o = run_tune(&file, &d.join("out"), &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("tune.toml")
            && err.contains("`budget`")
            && err.contains("100000000000")
            && err.contains("1 to 100000 evaluations"),
        "{err}"
    );
    assert!(!d.join("out").exists());
    std::fs::write(&file, TUNING).unwrap();
    for budget in ["100001", "18446744073709551615"] {
        let o = run_tune(&file, &d.join("out"), &["--budget", budget]);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{budget}: {err}");
        assert!(
            err.contains("`--budget`") && err.contains(budget) && err.contains("1 to 100000"),
            "{budget}: {err}"
        );
        assert!(!d.join("out").exists(), "{budget}");
    }
}

/// Every file under `dir` with its bytes, sorted by path.
fn snapshot(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else {
                let bytes = std::fs::read(&p).unwrap();
                out.push((p, bytes));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn compare_refuses_to_write_into_the_tuned_directory_it_reads() {
    // Was exit 0, with tuned.json, tuned/, tuning.csv and report.md removed.
    let d = tmp("tuned-out");
    let file = setup(&d);
    let out = d.join("out");
    tune_ok(&file, &out, &["--budget", "2"]);
    let before = snapshot(&out);
    assert!(before.len() >= 8, "{before:?}");
    let o = armctl()
        .args([
            "compare",
            d.join("base.toml").to_str().unwrap(),
            "--controllers",
            "ctc",
            "--tuned",
        ])
        .arg(&out)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("would overwrite this input file") && err.contains(out.to_str().unwrap()),
        "{err}"
    );
    assert!(snapshot(&out) == before, "the tuned directory changed");
    // Another directory is fine.
    let o = armctl()
        .args([
            "compare",
            d.join("base.toml").to_str().unwrap(),
            "--controllers",
            "ctc",
            "--tuned",
        ])
        .arg(&out)
        .arg("--out")
        .arg(out.join("cmp"))
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The parameter columns of a `tuning.csv` (those named `controller.*`).
fn parameter_columns(csv: &str) -> Vec<String> {
    csv.lines()
        .next()
        .unwrap()
        .split(',')
        .filter(|c| c.starts_with("controller."))
        .map(|c| c.to_string())
        .collect()
}

#[test]
fn the_default_pd_and_pid_parameters_follow_the_arms_joint_count() {
    // Were kp[0], kp[1], kd[0], kd[1] (and ki[0], ki[1]) on every arm: two
    // of the UR5's six joints tuned, a 1-joint arm refused.
    let d = tmp("joints");
    let one_link = r#"<?xml version="1.0"?>
<robot name="one_link">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.0833" iyz="0" izz="0.0833"/>
    </inertial>
  </link>
  <joint name="joint1" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="link1"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="10"/>
  </joint>
</robot>
"#;
    std::fs::write(d.join("one.urdf"), one_link).unwrap();
    std::fs::write(
        d.join("one.toml"),
        "duration = 0.05\n[plant]\nurdf = \"one.urdf\"\nq0 = [0.2]\n[controller]\nkind = \"pd\"\n",
    )
    .unwrap();
    write_ur5(&d);
    for (arm, joints) in [("one", 1), ("ur5", 6)] {
        let file = d.join(format!("tune-{arm}.toml"));
        std::fs::write(
            &file,
            one_case_tuning(
                "seed = 1\nbudget = 1\ncontrollers = [\"pd\", \"pid\"]\n",
                &format!("{arm}.toml"),
            ),
        )
        .unwrap();
        let out = d.join(format!("out-{arm}"));
        tune_ok(&file, &out, &[]);
        let mut want: Vec<String> = Vec::new();
        for gain in ["kp", "kd", "ki"] {
            want.extend((0..joints).map(|i| format!("controller.{gain}[{i}]")));
        }
        let csv = std::fs::read_to_string(out.join("tuning.csv")).unwrap();
        let mut got = parameter_columns(&csv);
        got.sort();
        want.sort();
        assert_eq!(got, want, "{arm}");
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("tuned.json")).unwrap())
                .unwrap();
        assert_eq!(
            json["controllers"]["pd"].as_array().unwrap().len(),
            2 * joints,
            "{arm}"
        );
        assert_eq!(
            json["controllers"]["pid"].as_array().unwrap().len(),
            3 * joints,
            "{arm}"
        );
    }
}

#[test]
fn compare_refuses_gains_tuned_on_an_arm_of_another_joint_count() {
    // Was exit 0, a 2-joint tuning's gains landing on the UR5's joints 1-2.
    let d = tmp("arm");
    setup(&d);
    write_ur5(&d);
    for (tuned_on, compared, want) in [
        ("base.toml", "ur5.toml", "an arm of 2 joints"),
        ("ur5.toml", "base.toml", "an arm of 6 joints"),
    ] {
        let file = d.join(format!("tune-{tuned_on}"));
        std::fs::write(
            &file,
            one_case_tuning("budget = 1\ncontrollers = [\"pd\"]\n", tuned_on),
        )
        .unwrap();
        let out = d.join(format!("out-{tuned_on}"));
        tune_ok(&file, &out, &[]);
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("tuned.json")).unwrap())
                .unwrap();
        let joints = if tuned_on == "ur5.toml" { 6 } else { 2 };
        assert_eq!(json["joints"], joints);
        let cmp = d.join(format!("cmp-{tuned_on}"));
        let o = armctl()
            .args([
                "compare",
                d.join(compared).to_str().unwrap(),
                "--controllers",
                "pd",
                "--tuned",
            ])
            .arg(&out)
            .arg("--out")
            .arg(&cmp)
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{tuned_on} on {compared}: {err}");
        let has = if compared == "ur5.toml" { 6 } else { 2 };
        assert!(
            err.contains("tuned.json") && err.contains(want) && err.contains(&format!("has {has}")),
            "{err}"
        );
        assert!(!cmp.exists());
    }
}

#[test]
fn the_start_is_the_rule_clamped_and_every_parameters_table_is_checked() {
    let d = tmp("clamp");
    setup(&d);
    // smc's rule gives lambda = 20, above the box [1, 10].
    let base = "seed = 1\nbudget = 3\ncontrollers = [\"smc\"]\n[[train]]\nname = \"a\"\nscenario = \"base.toml\"\n[objective]\nterms = [{ metric = \"rms\", weight = 1.0 }]\n[[parameters.smc]]\nkey = \"controller.lambda\"\nlow = 1\nhigh = 10\n";
    let file = d.join("clamp.toml");
    std::fs::write(&file, base).unwrap();
    let out = d.join("out");
    let o = armctl()
        .args(["tune", file.to_str().unwrap(), "--threads", "1", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let csv = std::fs::read_to_string(out.join("tuning.csv")).unwrap();
    let lambda: Vec<f64> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').nth(3).unwrap().parse().unwrap())
        .collect();
    // Evaluation 0 was the rule's 20.0, outside the box, and could win.
    assert_eq!(lambda[0], 10.0, "{csv}");
    assert!(lambda.iter().all(|x| (1.0..=10.0).contains(x)), "{csv}");
    let json = std::fs::read_to_string(out.join("tuned.json")).unwrap();
    let v: serde_json::Value = serde_json::from_str(&json).unwrap();
    let tuned = v["controllers"]["smc"][0]["value"].as_f64().unwrap();
    assert!((1.0..=10.0).contains(&tuned), "{json}");
    // A [[parameters.pd]] with a bad key, pd not tuned: refused all the same.
    let file = d.join("unchecked.toml");
    std::fs::write(
        &file,
        format!("{base}[[parameters.pd]]\nkey = \"controller.nokey\"\nlow = 1\nhigh = 10\n"),
    )
    .unwrap();
    let o = armctl()
        .args(["tune", file.to_str().unwrap(), "--threads", "1", "--out"])
        .arg(d.join("out2"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("parameters.pd[0].key") && err.contains("nokey"),
        "{err}"
    );
    // An empty controller name is refused, not skipped.
    let o = armctl()
        .args([
            "tune",
            d.join("clamp.toml").to_str().unwrap(),
            "--controllers",
            "smc,",
            "--out",
        ])
        .arg(d.join("out3"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("an empty name"), "{err}");
    assert!(!d.join("out3").exists());
}

#[test]
fn a_box_the_scenario_refuses_everywhere_exits_2_before_writing() {
    let d = tmp("invalid-box");
    setup(&d);
    let file = d.join("inv.toml");
    std::fs::write(&file, "seed = 1\nbudget = 3\ncontrollers = [\"smc\"]\n[[train]]\nname = \"a\"\nscenario = \"base.toml\"\n[objective]\nterms = [{ metric = \"rms\", weight = 1.0 }]\n[[parameters.smc]]\nkey = \"controller.lambda\"\nlow = -5\nhigh = -1\nscale = \"linear\"\n").unwrap();
    let o = armctl()
        .args(["tune", file.to_str().unwrap(), "--threads", "1", "--out"])
        .arg(d.join("out"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    // Was a "tuned" lambda of 20 (the rule's, outside the box), exit 0.
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("inv.toml")
            && err.contains("controller.lambda in [-5, -1]")
            && err.contains("smc"),
        "{err}"
    );
    assert!(
        err.contains("controller.lambda") && err.contains("-1"),
        "{err}"
    );
    assert!(!d.join("out").exists());
}

#[test]
#[cfg(unix)]
fn tune_through_a_linked_tuned_directory_is_refused_and_touches_nothing() {
    // Was followed: tune overwrote els/pd.toml, the user's notes.
    let d = tmp("linked-tuned");
    setup(&d);
    let file = d.join("one.toml");
    std::fs::write(
        &file,
        one_case_tuning("budget = 1\ncontrollers = [\"pd\"]\n", "base.toml"),
    )
    .unwrap();
    let out = d.join("out");
    let els = d.join("els");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::create_dir_all(&els).unwrap();
    std::fs::write(els.join("pd.toml"), "my notes").unwrap();
    std::os::unix::fs::symlink("../els", out.join("tuned")).unwrap();
    let o = run_tune(&file, &out, &[]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains(&format!(
            "{}: a symbolic link to ../els",
            out.join("tuned").display()
        )) && err.contains("remove the link"),
        "{err}"
    );
    assert_eq!(std::fs::read(els.join("pd.toml")).unwrap(), b"my notes");
    assert_eq!(std::fs::read_dir(&els).unwrap().count(), 1);
    let mut names: Vec<_> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    names.sort();
    assert_eq!(names, ["tuned"], "nothing written");
    // With the link gone, the same command writes a real tuned/.
    std::fs::remove_file(out.join("tuned")).unwrap();
    tune_ok(&file, &out, &[]);
    assert!(out.join("tuned/pd.toml").is_file());
    assert_eq!(std::fs::read(els.join("pd.toml")).unwrap(), b"my notes");
}

#[test]
fn a_single_torque_limit_holds_for_every_joint_and_tiny_costs_are_not_zero() {
    // Was refused "expected an array" though the message for a wrong
    // length said "one number, or one per joint".
    let d = tmp("tl1");
    let file = setup(&d);
    let text = TUNING
        .replace("torque_limit = [150.0, 75.0]", "torque_limit = 100000")
        .replace("weight = 100.0", "weight = 1e-6")
        .replace("budget = 6", "budget = 3");
    std::fs::write(&file, text).unwrap();
    let c = armctl().arg("check").arg(&file).output().unwrap();
    assert!(c.status.success(), "{}", String::from_utf8_lossy(&c.stderr));
    let out = d.join("out");
    let stdout = tune_ok(&file, &out, &["--controllers", "ctc"]);
    // A cost of about 1e-7 was "0.0000" on stdout and "0.000" in report.md.
    let line = stdout.lines().find(|l| l.starts_with("ctc")).unwrap();
    assert!(line.contains("e-"), "{line}");
    assert!(!line.contains(" 0.0000"), "{line}");
    let report = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(!report.contains("(0.000"), "{report}");
}

/// `dir/tuned.json` replaced by `f(text)`, its manifest's size fixed as a
/// hand edit would.
fn edit_tuned(dir: &Path, f: impl Fn(&str) -> String) {
    let p = dir.join("tuned.json");
    let old = std::fs::read_to_string(&p).unwrap();
    let new = f(&old);
    assert_ne!(old, new);
    std::fs::write(&p, &new).unwrap();
    let m = std::fs::read_to_string(dir.join("manifest.json")).unwrap();
    let mut v: serde_json::Value = serde_json::from_str(&m).unwrap();
    for file in v["files"].as_array_mut().unwrap() {
        if file["path"] == "tuned.json" {
            file["bytes"] = serde_json::json!(new.len());
        }
    }
    std::fs::write(
        dir.join("manifest.json"),
        serde_json::to_string_pretty(&v).unwrap(),
    )
    .unwrap();
}

#[test]
fn compare_tuned_labels_tuned_controllers_and_refuses_a_bad_tuned_json() {
    let d = tmp("labels");
    let file = setup(&d);
    let out = d.join("out");
    tune_ok(&file, &out, &["--budget", "3"]);
    let compare = |tuned: &Path, cmp: &str| {
        armctl()
            .args([
                "compare",
                d.join("base.toml").to_str().unwrap(),
                "--controllers",
                "pd,ctc,smc",
                "--tuned",
            ])
            .arg(tuned)
            .arg("--out")
            .arg(d.join(cmp))
            .output()
            .unwrap()
    };
    let o = compare(&out, "cmp");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let md = std::fs::read_to_string(d.join("cmp/comparison.md")).unwrap();
    let tuned: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("tuned.json")).unwrap()).unwrap();
    let smc_row = md.lines().find(|l| l.starts_with("| smc |")).unwrap();
    // Was "boundary layer 0.05 rad/s, K = 2 N m", the rule's.
    assert!(!smc_row.contains("0.05 rad/s"), "{smc_row}");
    for p in tuned["controllers"]["smc"].as_array().unwrap() {
        let shown = format!(
            "{} = {}",
            p["key"].as_str().unwrap(),
            p["value"].as_f64().unwrap()
        );
        assert!(smc_row.contains(&shown), "{shown}: {smc_row}");
    }
    assert!(smc_row.contains("tuned values"), "{smc_row}");
    // pd was not tuned: its rule's gains, as labelled.
    let pd_row = md.lines().find(|l| l.starts_with("| pd |")).unwrap();
    assert!(pd_row.contains("fair gains"), "{pd_row}");
    assert!(!md.contains("same linear gains"), "{md}");

    // A directory that does not exist is named as such (was "the output
    // was not finished").
    let o = compare(&d.join("nowhere"), "cmp2");
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("nowhere") && err.contains("does not exist"),
        "{err}"
    );

    // Hand-edited tuned.json files, each refused with exit code 2 before
    // anything is written: an unknown controller (was ignored), a key
    // outside the controller's section, a value the scenario refuses (was
    // a "rejected" row, exit 0).
    let pristine = std::fs::read_to_string(out.join("tuned.json")).unwrap();
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    let first_ctc_key = tuned["controllers"]["ctc"][0]["key"]
        .as_str()
        .unwrap()
        .to_string();
    let first_ctc_value = tuned["controllers"]["ctc"][0]["value"].as_f64().unwrap();
    type Edit = Box<dyn Fn(&str) -> String>;
    let edits: Vec<(Edit, &str)> = vec![
        (
            Box::new(|t: &str| t.replace("\"smc\": [", "\"smcc\": [")),
            "controllers.smcc",
        ),
        (
            Box::new(move |t: &str| {
                t.replacen(&format!("\"{first_ctc_key}\""), "\"plant.q0[0]\"", 1)
            }),
            "plant.q0[0]",
        ),
        (
            Box::new(move |t: &str| t.replacen(&format!("{first_ctc_value:?}"), "-5.0", 1)),
            "controllers.ctc",
        ),
    ];
    for (k, (edit, says)) in edits.iter().enumerate() {
        std::fs::write(out.join("tuned.json"), &pristine).unwrap();
        std::fs::write(out.join("manifest.json"), &manifest).unwrap();
        edit_tuned(&out, edit);
        let cmp = format!("bad{k}");
        let o = compare(&out, &cmp);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{says}: {err}");
        assert!(
            err.contains("tuned.json") && err.contains(says),
            "{says}: {err}"
        );
        assert!(!d.join(&cmp).exists(), "{says}");
    }
}
