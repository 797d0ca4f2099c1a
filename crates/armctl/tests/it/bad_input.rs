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
        let text =
            format!("duration = 0.5\n[controller]\nkind = \"{kind}\"\nvelocity = \"measured\"\n");
        let m = refused(&text);
        assert!(
            m.contains("`controller.velocity`") && m.contains("sensor.velocity = true"),
            "{kind}: {m}"
        );
        // With the sensor it loads, and without it the other sources do.
        Scenario::from_toml_str(&format!("{text}[sensor]\nvelocity = true\n"), "ok.toml").unwrap();
        for v in ["auto", "difference", "observer"] {
            let text =
                format!("duration = 0.5\n[controller]\nkind = \"{kind}\"\nvelocity = \"{v}\"\n");
            Scenario::from_toml_str(&text, "ok.toml").unwrap();
        }
    }
}

#[test]
fn echo_keeps_80_characters_and_says_the_length() {
    use armctl::input::echo;
    assert_eq!(echo("short"), "short");
    let exact = "é".repeat(80);
    assert_eq!(echo(&exact), exact);
    let long = "y".repeat(50_000);
    assert_eq!(
        echo(&long),
        format!("{}…(50000 characters)", "y".repeat(80))
    );
}

#[test]
fn a_urdf_arm_takes_no_preset_but_urdf() {
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/two-link/two-link.urdf"
    );
    for preset in ["paper", "physical", "custom"] {
        let m = refused(&format!(
            "duration = 0.5\n[plant]\nurdf = \"{urdf}\"\npreset = \"{preset}\"\n[controller]\nkind = \"pd\"\n"
        ));
        assert!(
            m.contains("`plant.preset`") && m.contains(preset) && m.contains("takes no preset"),
            "{preset}: {m}"
        );
    }
    // "urdf" (as the resolved file writes it) and no preset load.
    for preset in ["preset = \"urdf\"\n", ""] {
        let text = format!(
            "duration = 0.5\n[plant]\nurdf = \"{urdf}\"\n{preset}[controller]\nkind = \"pd\"\n"
        );
        Scenario::from_toml_str(&text, "ok.toml").unwrap();
    }
}

#[test]
fn a_quintic_move_starts_at_or_after_zero_and_lasts_a_control_period() {
    let quintic = |start: &str, duration: &str| {
        format!("duration = 0.5\n[controller]\nkind = \"pd\"\n[reference]\nkind = \"quintic\"\nfrom = [0.0, 0.0]\nto = [1.0, 0.0]\nstart = {start}\nduration = {duration}\n")
    };
    let m = refused(&quintic("-1e-111", "0.1"));
    assert!(m.contains("`reference.start`") && m.contains(">= 0"), "{m}");
    let m = refused(&quintic("0.0", "1e-110"));
    assert!(
        m.contains("`reference.duration`") && m.contains("control period"),
        "{m}"
    );
    let m = refused(&quintic("0.0", "0.0009"));
    assert!(m.contains("`reference.duration`"), "{m}");
    Scenario::from_toml_str(&quintic("0.0", "0.001"), "ok.toml").unwrap();
    Scenario::from_toml_str(&quintic("0.2", "0.25"), "ok.toml").unwrap();
}

#[test]
fn atol_is_bounded_below_by_the_rounding_of_the_state_and_by_rtol() {
    let sim = |atol: &str, rtol: &str| {
        format!("duration = 0.05\n[plant]\nq0 = [0.5, 0.5]\n[controller]\nkind = \"none\"\n[sim]\natol = {atol}\nrtol = {rtol}\n")
    };
    // Each of these failed at t = 0 as a divergence ("step size collapsed").
    for (atol, rtol) in [
        ("1e-21", "1e-6"),
        ("1e-16", "1e-1"),
        ("1e-27", "1e-13"),
        ("1e-300", "1e-10"),
    ] {
        let m = refused(&sim(atol, rtol));
        assert!(
            m.contains("`sim.atol`") && m.contains("1e-18"),
            "{atol} {rtol}: {m}"
        );
    }
    // At the limits the run completes.
    for (atol, rtol) in [("1e-18", "1e-6"), ("1e-13", "1e-1"), ("1e-18", "1e-13")] {
        let r = Scenario::from_toml_str(&sim(atol, rtol), "ok.toml")
            .unwrap()
            .simulate()
            .unwrap();
        assert!(r.completed(), "{atol} {rtol}");
    }
}

#[test]
fn velocity_noise_needs_a_measured_velocity() {
    let m = refused("duration = 0.5\n[sensor]\nvelocity_noise = 0.01\n");
    assert!(
        m.contains("`sensor.velocity_noise`") && m.contains("sensor.velocity = true"),
        "{m}"
    );
    Scenario::from_toml_str(
        "duration = 0.5\n[sensor]\nvelocity = true\nvelocity_noise = 0.01\n",
        "ok.toml",
    )
    .unwrap();
}

#[test]
fn long_values_names_and_paths_are_echoed_shortened() {
    let long = "y".repeat(50_000);
    let urdf = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/two-link/two-link.urdf"
    );
    let deep_path = format!("{}/x.urdf", "d".repeat(3000));
    for text in [
        // A type error quoted the whole string after the key's echo.
        format!("[plant]\nq0 = \"{long}\"\n"),
        format!("[plant]\ntip_link = \"{long}\"\n"),
        format!("[plant]\nurdf = \"{urdf}\"\ntip_link = \"{long}\"\n[controller]\nkind = \"pd\"\n"),
        format!("[plant]\nurdf = \"{deep_path}\"\n[controller]\nkind = \"pd\"\n"),
        format!("[output]\ncolumns = [\"{long}\"]\n"),
        format!("description = \"{long}\"\nduration = \"{long}\"\n"),
    ] {
        let m = refused(&text);
        assert!(m.len() < 1000, "{} bytes: {}", m.len(), &m[..300]);
        assert!(m.contains('…'), "{m}");
    }
}

#[test]
fn devices_directories_and_huge_files_are_refused_before_reading() {
    use armctl::input::{read_bounded, MAX_FILE_BYTES};
    let dir = std::env::temp_dir().join(format!("armctl-bad-input-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let e = Scenario::from_path(&dir).unwrap_err();
    assert!(
        e.is_bad_input() && e.to_string().contains("a directory"),
        "{e}"
    );
    for path in ["/dev/zero", "/dev/null"] {
        if std::path::Path::new(path).exists() {
            let e = Scenario::from_path(std::path::Path::new(path)).unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
            let e = armctl::plant::SerialChain::from_urdf_file(std::path::Path::new(path), None)
                .unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
    }
    let big = dir.join("big.toml");
    std::fs::write(&big, vec![b'#'; MAX_FILE_BYTES as usize + 1]).unwrap();
    assert!(read_bounded(&big).unwrap_err().contains("16 MiB"));
    let e = Scenario::from_path(&big).unwrap_err().to_string();
    assert!(e.contains("16 MiB") && e.contains("big.toml"), "{e}");
    std::fs::write(&big, vec![b'#'; MAX_FILE_BYTES as usize]).unwrap();
    assert_eq!(read_bounded(&big).unwrap().len(), MAX_FILE_BYTES as usize);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_tuning_file_is_told_apart_from_a_scenario() {
    use armctl::scenario::{sweep_key, tuning_key};
    let top = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/tune");
    for name in ["exp1.toml", "exp1-noise.toml"] {
        let text = std::fs::read_to_string(top.join(name)).unwrap();
        assert!(tuning_key(&text).is_some(), "{name}");
        assert_eq!(sweep_key(&text), None, "{name}");
        let m = refused(&text);
        assert!(
            m.contains("this is a tuning file") && m.contains("armctl tune"),
            "{m}"
        );
    }
    // A value that does not parse does not hide it.
    let text = "seed = 18446744073709551616\n[[train]]\nname = \"a\"\n";
    assert_eq!(tuning_key(text), Some("train"));
    // A scenario (its own scenario file among the tuning cases) is not one.
    let text = std::fs::read_to_string(top.join("exp1-payload.toml")).unwrap();
    assert_eq!(tuning_key(&text), None);
}

#[test]
fn a_sweep_file_is_told_apart_even_where_a_value_does_not_parse() {
    use armctl::scenario::sweep_key;
    for text in [
        "base = \"base.toml\"\nseed = 18446744073709551616\n[[axis]]\nkey = \"controller.kp\"\nvalues = [1.0]\n",
        "base = \"base.toml\"\n[[axis]]\nkey = \"controller.kp\"\nvalues = [1e400]\n",
        "seed = 18446744073709551616\n[[ axis ]]\nkey = \"controller.kp\"\n",
    ] {
        assert!(sweep_key(text).is_some(), "{text}");
        let m = refused(text);
        assert!(m.contains("this is a sweep file") && m.contains("armctl sweep"), "{m}");
    }
    assert_eq!(sweep_key("duration = 1.0\n[plant]\nq0 = 0.1\n"), None);
    assert_eq!(
        sweep_key("seed = 18446744073709551616\n[plant]\nbase = 1\n"),
        None
    );
    // A seed past 2^64 - 1 says the range allowed.
    let m = refused("seed = 18446744073709551616\n");
    assert!(
        m.contains("18446744073709551615") && !m.contains("i128"),
        "{m}"
    );
}

/// The committed two-link URDF with `from` replaced by `to` (each once).
fn two_link_urdf(changes: &[(&str, &str)]) -> String {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../robots/two-link/two-link.urdf"
    );
    let mut text = std::fs::read_to_string(path).unwrap();
    for (from, to) in changes {
        assert_eq!(text.matches(from).count(), 1, "{from}");
        text = text.replacen(from, to, 1);
    }
    text
}

#[test]
fn bad_urdf_masses_inertias_origins_and_axes_are_refused_at_load() {
    use armctl::plant::SerialChain;
    let link2 = r#"<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.4"/>"#;
    let link1 = r#"<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.08333333333333333" iyz="0" izz="0.08333333333333333"/>"#;
    let zero = r#"<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/>"#;
    let negative = link2.replace("iyy=\"0.4\"", "iyy=\"-0.4\"");
    let coupled = link2.replace("ixy=\"0\"", "ixy=\"5\"");
    let unphysical = link2.replace("izz=\"0.4\"", "izz=\"0.5\"");
    // (the replacements in the file, the parts of the message expected)
    type Case<'a> = (Vec<(&'a str, &'a str)>, &'a [&'a str]);
    let cases: Vec<Case> = vec![
        (
            vec![(link2, negative.as_str())],
            &["link `link2`", "iyy=\"-0.4\"", "> 0"],
        ),
        (
            vec![
                (link1, zero),
                (link2, zero),
                (r#"<mass value="1.0"/>"#, r#"<mass value="0"/>"#),
                (r#"<mass value="3.0"/>"#, r#"<mass value="0"/>"#),
            ],
            &["joint `joint1`", "no mass or inertia"],
        ),
        (
            vec![(link2, coupled.as_str())],
            &["link `link2`", "ixy=\"5\"", "positive definite"],
        ),
        (
            vec![(link2, unphysical.as_str())],
            &["link `link2`", "izz=\"0.5\"", "triangle inequality"],
        ),
        (
            vec![(
                r#"<origin xyz="1.0 0 0" rpy="0 0 0"/>
    <parent link="link1"/>"#,
                r#"<origin xyz="1e200 0 0" rpy="0 0 0"/>
    <parent link="link1"/>"#,
            )],
            &["joint `joint2`", "xyz=\"1e200 0 0\"", "abs <= 1000 m"],
        ),
        (
            vec![(r#"<mass value="3.0"/>"#, r#"<mass value="1e308"/>"#)],
            &["link `link2`", "<mass value=\"1e308\">", "1e6"],
        ),
        (
            vec![(
                r#"<axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="75""#,
                r#"<axis xyz="nan 0 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="75""#,
            )],
            &["joint `joint2`", "<axis xyz=\"NaN 0 0\">", "finite"],
        ),
        (
            vec![(
                r#"<axis xyz="0 -1 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="75""#,
                r#"<axis xyz="0 -1e300 0"/>
    <limit lower="-3.14159" upper="3.14159" effort="75""#,
            )],
            &["joint `joint2`", "<axis xyz=\"0 -1e300 0\">"],
        ),
    ];
    for (changes, expected) in cases {
        let text = two_link_urdf(&changes);
        let e = SerialChain::from_urdf_str(&text, None, "arm.urdf").unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        let m = e.to_string();
        assert!(m.starts_with("arm.urdf: "), "{m}");
        for part in expected {
            assert!(m.contains(part), "{part} not in {m}");
        }
    }
    // Unchanged, it loads.
    SerialChain::from_urdf_str(&two_link_urdf(&[]), None, "arm.urdf").unwrap();
}

#[test]
fn a_bad_urdf_is_reported_with_its_file_through_the_scenario() {
    let dir = std::env::temp_dir().join(format!("armctl-bad-urdf-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let link2 = r#"<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.4" iyz="0" izz="0.4"/>"#;
    std::fs::write(
        dir.join("arm.urdf"),
        two_link_urdf(&[(link2, &link2.replace("iyy=\"0.4\"", "iyy=\"-0.4\""))]),
    )
    .unwrap();
    let scenario = dir.join("s.toml");
    std::fs::write(
        &scenario,
        "duration = 0.5\n[plant]\nurdf = \"arm.urdf\"\n[controller]\nkind = \"pd\"\n",
    )
    .unwrap();
    let e = Scenario::from_path(&scenario).unwrap_err();
    assert!(e.is_bad_input(), "{e}");
    let m = e.to_string();
    assert!(
        m.contains("arm.urdf") && m.contains("link `link2`") && m.contains("iyy"),
        "{m}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn scenarios_md_lists_every_key_of_every_controller_and_the_sensor() {
    let doc = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../docs/SCENARIOS.md"
    ))
    .unwrap();
    for kind in ["faftpc", "pd", "pid", "ctc", "smc", "afsmc"] {
        let s = Scenario::from_toml_str(
            &format!("duration = 0.5\n[controller]\nkind = \"{kind}\"\n"),
            "k.toml",
        )
        .unwrap();
        let tree: toml::Table = s.to_toml().parse().unwrap();
        for section in ["controller", "sensor"] {
            for key in tree[section].as_table().unwrap().keys() {
                if key == "kind" || key == "preset" {
                    continue;
                }
                let listed = doc.contains(&format!("`{key}`"))
                    || doc.contains(&format!("`[{section}.{key}]`"));
                assert!(listed, "{kind}: `{section}.{key}` is not in SCENARIOS.md");
            }
        }
    }
    for limit in [
        "`boundary` > 0",
        "`discount` in (0, 1)",
        "`gain_small`, `gain_large` finite and > 0",
        "0 unless `velocity = true`",
    ] {
        assert!(doc.contains(limit), "{limit}");
    }
}

/// `s.toml` with `plant` (its `[plant]` lines) beside the two-link URDF
/// `arm.urdf` (with `changes`), in a directory of its own; its result.
fn two_link_scenario(
    name: &str,
    changes: &[(&str, &str)],
    plant: &str,
) -> armctl::Result<Scenario> {
    let dir = std::env::temp_dir().join(format!("armctl-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("arm.urdf"), two_link_urdf(changes)).unwrap();
    let scenario = dir.join("s.toml");
    std::fs::write(
        &scenario,
        format!("duration = 0.5\n[plant]\n{plant}\n[controller]\nkind = \"pd\"\n"),
    )
    .unwrap();
    let result = Scenario::from_path(&scenario);
    std::fs::remove_dir_all(&dir).unwrap();
    result
}

#[test]
fn q0_outside_a_joints_urdf_position_limits_is_refused() {
    // armctl does not enforce position limits: a start outside them is
    // refused, naming plant.q0[i], the value and the limits (was: run from
    // q2 = 2 with limits +-0.1).
    let limit = r#"<limit lower="-3.14159" upper="3.14159" effort="75""#;
    let narrow = r#"<limit lower="-0.1" upper="0.1" effort="75""#;
    let e = two_link_scenario(
        "q0-limits",
        &[(limit, narrow)],
        "urdf = \"arm.urdf\"\nq0 = [1.0, 2.0]",
    )
    .unwrap_err();
    assert!(e.is_bad_input(), "{e}");
    let m = e.to_string();
    assert!(
        m.contains("plant.q0[1]")
            && m.contains("`: 2 ")
            && m.contains("[-0.1, 0.1]")
            && m.contains("joint `joint2`")
            && m.contains("does not enforce"),
        "{m}"
    );
    // At a limit it starts; lower = upper reads as no limit.
    two_link_scenario(
        "q0-at-limit",
        &[(limit, narrow)],
        "urdf = \"arm.urdf\"\nq0 = [1.0, 0.1]",
    )
    .unwrap()
    .assemble()
    .unwrap();
    let none = r#"<limit lower="0.5" upper="0.5" effort="75""#;
    two_link_scenario(
        "q0-no-limit",
        &[(limit, none)],
        "urdf = \"arm.urdf\"\nq0 = [1.0, 2.0]",
    )
    .unwrap()
    .assemble()
    .unwrap();
}

#[test]
fn an_empty_or_directory_plant_urdf_names_the_key() {
    // Was: "DIR: cannot read the file: it is a directory", no key.
    for (value, needle) in [("\"\"", "not empty"), ("\".\"", "is a directory")] {
        let e = two_link_scenario("urdf-empty", &[], &format!("urdf = {value}")).unwrap_err();
        assert!(e.is_bad_input(), "{e}");
        let m = e.to_string();
        assert!(
            m.contains("plant.urdf")
                && m.contains(value)
                && m.contains("URDF file")
                && m.contains(needle),
            "{m}"
        );
    }
}

#[test]
#[cfg(unix)]
fn a_urdf_beside_a_scenario_in_a_directory_whose_path_is_not_utf8_is_refused_saying_so() {
    // Was "cannot read nonutf\u{fffd}/arm.urdf: No such file or directory"
    // for a file that is there.
    use std::os::unix::ffi::OsStrExt as _;
    let root = std::env::temp_dir().join(format!("armctl-nonutf8-{}", std::process::id()));
    let odd = root.join(std::ffi::OsStr::from_bytes(b"nonutf\xff"));
    std::fs::create_dir_all(&odd).unwrap();
    let urdf = two_link_urdf(&[]);
    let body = "duration = 0.5\n[plant]\nurdf = \"arm.urdf\"\n[controller]\nkind = \"pd\"\n";
    std::fs::write(odd.join("arm.urdf"), &urdf).unwrap();
    std::fs::write(odd.join("s.toml"), body).unwrap();
    let e = Scenario::from_path(&odd.join("s.toml")).unwrap_err();
    assert!(e.is_bad_input(), "{e}");
    let m = e.to_string();
    assert!(
        m.contains("plant.urdf")
            && m.contains("whose path is not valid UTF-8 (")
            && m.contains("nonutf\u{fffd}")
            && m.contains("move the files to a directory whose path is UTF-8"),
        "{m}"
    );
    assert!(!m.contains("No such file"), "{m}");
    // A URDF reached through a link into that directory: refused too (its
    // absolute path is recorded as text).
    let plain = root.join("plain");
    std::fs::create_dir_all(&plain).unwrap();
    std::os::unix::fs::symlink(odd.join("arm.urdf"), plain.join("arm.urdf")).unwrap();
    std::fs::write(plain.join("s.toml"), body).unwrap();
    let m = Scenario::from_path(&plain.join("s.toml"))
        .unwrap_err()
        .to_string();
    assert!(
        m.contains("plant.urdf") && m.contains("whose path is not valid UTF-8"),
        "{m}"
    );
    // A directory whose name holds U+FFFD itself (valid UTF-8) is taken.
    let fffd = root.join("with\u{fffd}");
    std::fs::create_dir_all(&fffd).unwrap();
    std::fs::write(fffd.join("arm.urdf"), &urdf).unwrap();
    std::fs::write(fffd.join("s.toml"), body).unwrap();
    let s = Scenario::from_path(&fffd.join("s.toml")).unwrap();
    assert_eq!(s.joints(), 2);
    std::fs::remove_dir_all(&root).unwrap();
}
