//! Bad input found by an outside tester (session 10): each is refused with a
//! message naming the file, the key, the value and what is allowed.

use armctl::scenario::Scenario;

/// The message of a scenario text that must be refused as bad input.
fn refused(text: &str) -> String {
    let e = Scenario::from_toml_str(text, "bad.toml").unwrap_err();
    assert!(e.is_bad_input(), "{e}");
    let m = e.to_string();
    assert!(m.starts_with("bad.toml: "), "{m}");
    m
}

#[test]
fn a_baseline_with_measured_velocity_needs_a_velocity_sensor() {
    for kind in ["pd", "pid", "ctc", "smc", "afsmc"] {
        let text = format!("duration = 0.5\n[controller]\nkind = \"{kind}\"\nvelocity = \"measured\"\n");
        let m = refused(&text);
        assert!(
            m.contains("`controller.velocity`") && m.contains("sensor.velocity = true"),
            "{kind}: {m}"
        );
        // With the sensor it loads, and without it the other sources do.
        Scenario::from_toml_str(&format!("{text}[sensor]\nvelocity = true\n"), "ok.toml").unwrap();
        for v in ["auto", "difference", "observer"] {
            let text = format!("duration = 0.5\n[controller]\nkind = \"{kind}\"\nvelocity = \"{v}\"\n");
            Scenario::from_toml_str(&text, "ok.toml").unwrap();
        }
    }
}
