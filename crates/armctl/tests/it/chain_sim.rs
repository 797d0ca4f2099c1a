//! Simulations of arms read from URDF: the same loop, controllers and
//! scenario format as the two-link arm, for n joints.

use armctl::scenario::Scenario;
use std::path::Path;

/// A scenario given as text, as if it were a file in `scenarios/panda/`
/// (so that `plant.urdf` paths resolve as in the shipped files).
fn scenario(text: &str) -> armctl::Result<Scenario> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda/inline.toml");
    Scenario::from_toml_str(text, &dir.display().to_string())
}

const PANDA: &str =
    "[plant]\nurdf = \"../../robots/panda/panda.urdf\"\ntip_link = \"panda_hand\"\n";
const HOME: &str = "[0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]";

#[test]
fn the_two_link_urdf_simulates_as_the_closed_form_arm() {
    // robots/two-link is the physical preset with g = 9.81: the same
    // scenario (PD on a set point, LuGre, 2 s) on both arms agrees to the
    // integrator's tolerance, though one is the closed form of Eq. 40-42 and
    // the other CRBA/RNEA on the URDF.
    let body = "[actuator]\ntorque_limit = [150.0, 75.0]\n[controller]\nkind = \"ctc\"\n[reference]\nkind = \"hold\"\nq = [0.3, -0.2]\n[sim]\nrtol = 1e-10\natol = 1e-12\n";
    let closed = Scenario::from_toml_str(
        &format!("duration = 2.0\n[plant]\npreset = \"physical\"\nq0 = [0.1, 0.4]\n[plant.physical]\nm1 = 1.0\nl1 = 1.0\nlc1 = 0.5\ni1 = {}\nme = 3.0\nlce = 1.0\nie = 0.4\nde = 0.0\ng = 9.81\n{body}", 1.0 / 12.0),
        "closed.toml",
    )
    .unwrap();
    let chain = scenario(&format!(
        "duration = 2.0\n[plant]\nurdf = \"../../robots/two-link/two-link.urdf\"\nq0 = [0.1, 0.4]\n{body}"
    ))
    .unwrap();
    assert_eq!(chain.joints(), 2);
    let (a, b) = (closed.simulate().unwrap(), chain.simulate().unwrap());
    assert!(a.completed() && b.completed());
    assert_eq!(a.trace.len(), b.trace.len());
    let mut worst = 0.0f64;
    for (x, y) in a.trace.rows().zip(b.trace.rows()) {
        for i in 0..2 {
            worst = worst.max((x.q(i) - y.q(i)).abs());
            worst = worst.max((x.tau(i) - y.tau(i)).abs() / 100.0);
        }
    }
    assert!(worst < 1e-8, "{worst:e}");
    // It moved: the set point is 0.2 and 0.6 rad away (what is left is
    // the LuGre friction that computed torque does not compensate).
    let end = b.trace.last().unwrap();
    assert!(
        end.error(0).abs() < 0.02 && end.error(1).abs() < 0.02,
        "{} {}",
        end.error(0),
        end.error(1)
    );
}

#[test]
fn the_panda_without_friction_keeps_its_energy() {
    // Zero torque, no friction: E(t) = E(0) within the integrator's error,
    // the arm swinging under gravity through large angles.
    let s = scenario(&format!(
        "duration = 1.0\n{PANDA}q0 = {HOME}\n[friction]\nmodel = \"none\"\n[controller]\nkind = \"none\"\n[sim]\nrtol = 1e-9\natol = 1e-11\n"
    ))
    .unwrap();
    let r = s.simulate().unwrap();
    assert!(r.completed());
    let e0 = r.trace.row(0).energy();
    let end = r.trace.last().unwrap();
    let travel = (0..7)
        .map(|i| (end.q(i) - r.trace.row(0).q(i)).abs())
        .fold(0.0, f64::max);
    assert!(travel > 0.5, "the arm should fall: {travel}");
    let drift = r
        .trace
        .rows()
        .map(|row| (row.energy() - e0).abs())
        .fold(0.0, f64::max);
    assert!(
        drift < 1e-6 * (1.0 + e0.abs()),
        "drift {drift:e} J of {e0} J"
    );
}

#[test]
fn the_panda_with_lugre_dissipates_what_friction_takes() {
    // E(t) + W_friction(t) = E(0) + W_input(t), with LuGre on all 7 joints.
    let s = scenario(&format!(
        "duration = 0.5\n{PANDA}q0 = {HOME}\n[controller]\nkind = \"none\"\n[sim]\nrtol = 1e-9\natol = 1e-11\n"
    ))
    .unwrap();
    let r = s.simulate().unwrap();
    assert!(r.completed());
    let e0 = r.trace.row(0).energy();
    let mut worst = 0.0f64;
    for row in r.trace.rows() {
        let balance = row.energy() + row.friction_work() - row.input_work() - e0;
        worst = worst.max(balance.abs());
    }
    let end = r.trace.last().unwrap();
    assert!(end.friction_work() > 1e-3, "{}", end.friction_work());
    assert!(worst < 1e-5 * (1.0 + e0.abs()), "{worst:e}");
}

#[test]
fn every_controller_runs_on_the_panda() {
    // Each controller kind, on its own model of the arm (M, C, G of the
    // URDF chain), tracks a quintic move for 1 s within the URDF's effort
    // limits, its torques finite. PD, PID and computed torque, which do not
    // compensate friction, end 0.17-0.2 rad off on the wrist (fc = 1 N m
    // against gains scaled by its 0.01 kg m^2 inertia); the designs with a
    // switching or adaptive term hold the error to hundredths of a radian.
    let reference = format!(
        "[reference]\nkind = \"quintic\"\nfrom = {HOME}\nto = [0.3, -0.5, 0.2, -2.0, 0.1, 1.8, 0.5]\nstart = 0.1\nduration = 0.8\n"
    );
    for (kind, extra, bound) in [
        ("pd", "", f64::INFINITY),
        ("pid", "", f64::INFINITY),
        ("ctc", "", f64::INFINITY),
        ("smc", "", 0.05),
        ("afsmc", "", 0.05),
        ("faftpc", "preset = \"repaired\"\n[controller.torque_limit]\nkind = \"scale-feedback\"\nlimit = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]\n", 0.1),
    ] {
        let s = scenario(&format!(
            "duration = 1.0\n{PANDA}q0 = {HOME}\n{reference}[controller]\nkind = \"{kind}\"\n{extra}"
        ))
        .unwrap_or_else(|e| panic!("{kind}: {e}"));
        let r = s.simulate().unwrap();
        assert_eq!(r.trace.joints(), 7);
        let last = r.trace.last().unwrap();
        assert!(r.completed(), "{kind}: {:?}", r.status);
        for row in r.trace.rows() {
            for i in 0..7 {
                let limit = if i < 4 { 87.0 } else { 12.0 };
                assert!(row.tau(i).is_finite() && row.tau(i).abs() <= limit, "{kind}");
            }
        }
        let worst = (0..7).map(|i| last.error(i).abs()).fold(0.0, f64::max);
        assert!(worst < bound, "{kind}: final error {worst}");
    }
}

#[test]
fn per_joint_values_must_match_the_arm() {
    for (text, needle) in [
        (
            format!("{PANDA}q0 = [0.0, 0.1]\n"),
            "`plant.q0`: [0.0, 0.1] (must be one number for every joint or exactly 7 values (one per joint); found 2)",
        ),
        (
            format!("{PANDA}[actuator]\ntorque_limit = [1.0, 2.0]\n"),
            "actuator.torque_limit",
        ),
        (
            format!("{PANDA}q0 = {HOME}\n[controller]\nkind = \"pd\"\nkp = [1.0, 2.0]\n"),
            "controller.kp",
        ),
        (format!("{PANDA}[reference]\nkind = \"paper\"\n"), "two joints"),
        (
            format!("{PANDA}[friction]\nmodel = \"lugre\"\nfc = [1.0, 2.0]\n"),
            "friction.fc",
        ),
        (
            format!("{PANDA}[friction]\nmodel = \"urdf\"\nfc = 1.0\n"),
            "only v_reg may be given",
        ),
        (format!("{PANDA}nominal = \"paper\"\n"), "plant.nominal"),
        (format!("{PANDA}q0 = {HOME}\n"), "needs a [controller]"),
        (
            "[plant]\nurdf = \"../../robots/panda/panda.urdf\"\n".to_string(),
            "tip_link",
        ),
        (
            format!("{PANDA}preset = \"custom\"\n"),
            "a URDF arm takes no preset",
        ),
    ] {
        // Every case starts within the Panda's position limits (q = 0 is
        // outside joint 4's, tested below) but those on q0 itself.
        let text = if text.contains("q0") {
            text
        } else {
            text.replacen(
                "tip_link = \"panda_hand\"\n",
                &format!("tip_link = \"panda_hand\"\nq0 = {HOME}\n"),
                1,
            )
        };
        // Every case but the controller's own has a valid controller.
        let text = if text.contains("[controller]") || needle.contains("controller") {
            text
        } else {
            format!("{text}[controller]\nkind = \"none\"\n")
        };
        let e = scenario(&text).unwrap_err().to_string();
        assert!(e.contains(needle), "{text}\n{e}");
    }
    // The default q0 = 0 is outside joint 4's limits [-3.0718, -0.0698].
    let e = scenario(&format!("{PANDA}[controller]\nkind = \"pd\"\n"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains(
            "`plant.q0[3]`: 0 (outside joint `panda_joint4`'s position limits [-3.0718, -0.0698]"
        ),
        "{e}"
    );
}

#[test]
fn a_urdf_arm_takes_its_limits_and_joint_friction_from_the_file() {
    let s = scenario(&format!(
        "{PANDA}q0 = {HOME}\n[friction]\nmodel = \"urdf\"\n[controller]\nkind = \"none\"\n"
    ))
    .unwrap();
    let text = s.to_toml();
    // The Panda's <limit effort>: 87 N m on joints 1-4, 12 on 5-7; its
    // <dynamics damping = 0.003 friction = 0>, resolved as Coulomb + viscous.
    assert!(
        text.contains("torque_limit = [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]"),
        "{text}"
    );
    assert!(text.contains("model = \"coulomb-viscous\""), "{text}");
    assert!(
        text.contains("viscous = 0.003") && text.contains("fc = 0.0"),
        "{text}"
    );
    assert!(text.contains("preset = \"urdf\""), "{text}");
    // The resolved file names the URDF by its absolute path, reads back to
    // the same scenario, and one number applies to every joint.
    let again = Scenario::from_toml_str(&text, "elsewhere/resolved.toml").unwrap();
    assert_eq!(again.spec, s.spec);
    let all = scenario(&format!(
        "{PANDA}q0 = {HOME}\nv0 = 0.1\n[actuator]\ntorque_limit = 50.0\n[controller]\nkind = \"pd\"\n"
    ))
    .unwrap();
    assert!(all
        .to_toml()
        .contains("v0 = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]"));
    assert!(all.to_toml().contains("torque_limit = [50.0, 50.0"));
}

#[test]
fn the_shipped_arm_scenarios_hold_the_repaired_design_in_its_funnel() {
    // scenarios/{panda,ur5}/repaired.toml: a quintic move from positions
    // only at 1 kHz, inside the paper's prescribed bound at every sample,
    // and (but for the Panda's wrist, below) never at an effort limit.
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios");
    for arm in ["panda", "ur5"] {
        let s = Scenario::from_path(&root.join(arm).join("repaired.toml")).unwrap();
        let r = s.simulate().unwrap();
        assert!(r.completed(), "{arm}: {:?}", r.status);
        let m = armctl::metrics::Metrics::of(&r.trace, true, &Default::default());
        assert!(m.worst_bound_ratio < 1.0, "{arm}: {}", m.worst_bound_ratio);
        assert_eq!(m.time_outside_bound, 0.0, "{arm}");
        let limits = s
            .spec
            .actuator
            .torque_limit
            .as_ref()
            .unwrap()
            .values()
            .to_vec();
        // Strictly inside the limits, except the Panda's wrist (joint 7,
        // 0.007 kg m^2), which touches its 12 N m only at the breakaway as
        // the move starts (the velocity error there times mu1 = 316 N m
        // s/rad; docs/MODEL.md 9c): measured 4 samples in 1.33-1.37 s with
        // Eq. 27's surface, 6 in 1.335-1.381 s with the braking surface.
        // The test holds the mechanism: no sample at a limit outside that
        // breakaway, 1.3-1.4 s.
        for (i, (peak, limit)) in m.peak_torque.iter().zip(&limits).enumerate() {
            let breakaway = |t: f64| arm == "panda" && i == 6 && (1.3..=1.4).contains(&t);
            let outside: Vec<f64> = r
                .trace
                .rows()
                .filter(|x| x.tau(i).abs() >= limit - 1e-9)
                .map(|x| x.t())
                .filter(|t| !breakaway(*t))
                .collect();
            assert!(
                outside.is_empty(),
                "{arm} joint {}: {peak} of {limit} N m, at it at {outside:?} s",
                i + 1
            );
        }
    }
}

#[test]
fn the_esos_residual_alone_leaves_the_funnel_on_the_panda_and_so_do_most_over_estimates() {
    // Findings (docs/MODEL.md 9c): the previous friction learning (the ESO's
    // residual alone, compensated, the fuzzy weights trained on it) lets
    // the Panda's wrist (0.007 kg m^2 against fc = 1 N m of LuGre friction)
    // fall into a limit cycle once the move ends; so does the LuGre
    // observer started from nominal values too high on every parameter
    // (over-compensation), while starts too low stay well inside (the
    // preset's under-estimate, the test above). Whether one over-estimated
    // start leaves, and how far, turns on the last bits of the arithmetic
    // (a limit cycle on the edge of the funnel: 1.3 x stayed inside, at
    // 0.54, with a join point of the braking surface that differed in the
    // last bits; 1.5 x stays inside, at 0.65, with the articulated-body
    // stages of the integrator), so the finding is tested on ten starts,
    // 10-100 % high, of which at least seven must leave (measured with
    // three variants of the arithmetic: 10, 10 and 9 left).
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenarios/panda");
    let text = std::fs::read_to_string(root.join("repaired.toml")).unwrap();
    let t = armctl::friction::LuGreParameters::default();
    let observer_from = |k: f64| {
        format!(
            "friction_learning = {{ kind = \"lugre-observer\", rate = 0.0, adaptation_rate = 10.0, scale_bound = 5.0, nominal = {{ fc = {}, fs = {}, mu0 = {}, mu1 = {}, mu2 = {}, vs = {} }} }}",
            k * t.fc, k * t.fs, k * t.mu0, k * t.mu1, k * t.mu2, k * t.vs
        )
    };
    let run = |learning: &str| {
        let changed = text.replace(
            "preset = \"repaired\"\n",
            &format!("preset = \"repaired\"\n{learning}\n"),
        );
        assert_ne!(changed, text);
        let s = scenario(&changed).unwrap();
        let r = s.simulate().unwrap();
        armctl::metrics::Metrics::of(&r.trace, r.completed(), &Default::default())
    };
    let mut cases = vec!["friction_learning = { kind = \"disturbance\", rate = 20.0 }".to_string()];
    let over = [1.1, 1.15, 1.2, 1.25, 1.3, 1.35, 1.4, 1.5, 1.7, 2.0];
    let under = [0.6, 0.9];
    cases.extend(over.iter().chain(&under).map(|k| observer_from(*k)));
    let metrics: Vec<_> = std::thread::scope(|scope| {
        let handles: Vec<_> = cases
            .iter()
            .map(|learning| scope.spawn(|| run(learning)))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    let disturbance = &metrics[0];
    assert!(
        disturbance.worst_bound_ratio > 2.0,
        "{}",
        disturbance.worst_bound_ratio
    );
    assert!(
        disturbance.time_outside_bound > 1.0,
        "{}",
        disturbance.time_outside_bound
    );
    let left: Vec<f64> = metrics[1..=over.len()]
        .iter()
        .map(|m| m.worst_bound_ratio)
        .collect();
    assert!(
        left.iter().filter(|w| **w > 1.0).count() >= 7,
        "worst abs(e)/sigma from {over:?} x Table 1: {left:?}"
    );
    for (k, m) in under.iter().zip(&metrics[1 + over.len()..]) {
        assert!(
            m.worst_bound_ratio < 0.1,
            "{k} x Table 1: {}",
            m.worst_bound_ratio
        );
    }
}
