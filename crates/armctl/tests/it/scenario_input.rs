//! The scenario loader never panics, whatever the input.

use armctl::scenario::Scenario;
use proptest::prelude::*;

const KEYS: &[&str] = &[
    "duration",
    "seed",
    "[plant]",
    "q0",
    "v0",
    "preset",
    "[friction]",
    "model",
    "mu0",
    "fs",
    "[controller]",
    "kind",
    "kp",
    "[sim]",
    "control_period",
    "rtol",
    "atol",
    "[sensor]",
    "[actuator]",
    "torque_limit",
    "[reference]",
    "\"lugre\"",
    "\"pd\"",
    "\"none\"",
    "=",
    "[",
    "]",
    ",",
    "1e-3",
    "-1",
    "nan",
    "inf",
    "0",
    "1e300",
    "\"\"",
    "\n",
];

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = Scenario::from_bytes(&bytes, "fuzz.toml");
    }

    #[test]
    fn token_soup_never_panics(tokens in proptest::collection::vec(0..KEYS.len(), 0..40)) {
        let text: String = tokens.iter().map(|&i| KEYS[i]).collect::<Vec<_>>().join(" ");
        if let Ok(s) = Scenario::from_toml_str(&text, "fuzz.toml") {
            // Whatever loads must assemble and serialise.
            prop_assert!(s.assemble().is_ok());
            let _ = s.to_toml();
        }
    }

    #[test]
    fn any_float_in_a_numeric_field_is_accepted_or_rejected_cleanly(
        field in prop::sample::select(vec!["duration", "sim.control_period", "sim.rtol", "sim.atol", "friction.mu0", "friction.vs", "plant.q0"]),
        value in prop::num::f64::ANY,
    ) {
        let v = if value.is_nan() { "nan".to_string() } else if value.is_infinite() { if value > 0.0 { "inf".into() } else { "-inf".into() } } else { format!("{value:e}") };
        let text = match field {
            "plant.q0" => format!("[plant]\nq0 = [{v}, 0.0]\n"),
            f if f.contains('.') => {
                let (table, key) = f.split_once('.').unwrap();
                format!("duration = 1.0\n[{table}]\n{key} = {v}\n")
            }
            f => format!("{f} = {v}\n"),
        };
        let _ = Scenario::from_toml_str(&text, "fuzz.toml");
    }
}

#[test]
fn every_shipped_scenario_and_sweep_loads() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    let mut n = 0;
    for dir in ["basic", "paper", "repaired", "sweeps", "panda", "ur5"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().and_then(|e| e.to_str()) != Some("toml") {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            if text.lines().any(|l| l.starts_with("base = ")) {
                armctl::scenario::sweep::Sweep::from_path(&path).unwrap_or_else(|e| panic!("{e}"));
            } else {
                Scenario::from_path(&path).unwrap_or_else(|e| panic!("{e}"));
            }
            n += 1;
        }
    }
    assert!(n >= 25, "{n}");
}

#[test]
fn friction_parameters_may_differ_per_joint() {
    // Viscous friction on joint 1 only: the trace's friction is 2 v1 on
    // joint 1 and zero on joint 2, while the arm swings under gravity.
    let s = Scenario::from_toml_str(
        "duration = 0.5\n[plant]\nq0 = [0.5, 0.5]\n[controller]\nkind = \"none\"\n\
         [friction]\nmodel = \"coulomb-viscous\"\nfc = 0.0\nviscous = [2.0, 0.0]\n",
        "per-joint.toml",
    )
    .unwrap();
    let run = s.simulate().unwrap();
    assert!(run.completed());
    let mut moved = 0.0f64;
    for row in run.trace.rows() {
        assert!((row.friction(0) - 2.0 * row.v(0)).abs() < 1e-12, "{row:?}");
        assert_eq!(row.friction(1), 0.0);
        moved = moved.max(row.v(1).abs());
    }
    assert!(moved > 0.1, "{moved}");
    // The resolved file keeps the array and reads back to the same section.
    let text = s.to_toml();
    assert!(text.contains("viscous = [2.0, 0.0]"), "{text}");
    assert_eq!(
        Scenario::from_toml_str(&text, "again").unwrap().spec,
        s.spec
    );
    // One value per joint, exactly.
    let e = Scenario::from_toml_str(
        "[friction]\nmodel = \"lugre\"\nfc = [1.0, 0.5, 0.2]\n",
        "bad.toml",
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("friction.fc") && e.contains("3 values"), "{e}");
}
