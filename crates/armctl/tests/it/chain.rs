//! Serial chains from URDF: the shipped arms against Pinocchio, and the
//! properties every rigid-body model must have.

use armctl::plant::PhysicalParameters;
use armctl::plant::{JointSpace, Plant, SerialChain, TwoLinkArm, STANDARD_GRAVITY};
use nalgebra::{DMatrix, DVector, Vector2};
use std::path::{Path, PathBuf};

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(path)
}

/// The shipped arms and two test arms: (name, URDF, tip_link), as
/// bench/pinocchio/reference.py has them.
const ARMS: [(&str, &str, Option<&str>); 6] = [
    ("two-link", "robots/two-link/two-link.urdf", None),
    ("panda", "robots/panda/panda.urdf", Some("panda_hand")),
    ("ur5", "robots/ur5/ur5.urdf", None),
    // A prismatic joint (the left finger) at the chain's end.
    (
        "panda-finger",
        "robots/panda/panda.urdf",
        Some("panda_leftfinger"),
    ),
    // Rotated inertial frames, an oblique prismatic joint, a locked branch.
    (
        "edge-tool",
        "crates/armctl/tests/data/edge.urdf",
        Some("tool"),
    ),
    (
        "edge-side",
        "crates/armctl/tests/data/edge.urdf",
        Some("side2"),
    ),
];

fn arm(name: &str) -> SerialChain {
    let (_, path, tip) = ARMS.iter().find(|a| a.0 == name).unwrap();
    SerialChain::from_urdf_file(&repo(path), *tip).unwrap()
}

fn vector(v: &serde_json::Value) -> DVector<f64> {
    DVector::from_vec(
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect(),
    )
}

fn matrix(v: &serde_json::Value) -> DMatrix<f64> {
    let rows: Vec<DVector<f64>> = v.as_array().unwrap().iter().map(vector).collect();
    DMatrix::from_fn(rows.len(), rows.len(), |i, j| rows[i][j])
}

/// max |x - y| / max(|y|_inf, 1e-300): norm-wise relative difference.
fn relative(x: &DMatrix<f64>, y: &DMatrix<f64>) -> f64 {
    (x - y).amax() / y.amax().max(1e-300)
}

fn col(x: &DVector<f64>) -> DMatrix<f64> {
    DMatrix::from_column_slice(x.len(), 1, x.as_slice())
}

#[test]
fn arms_agree_with_pinocchio_to_1e9() {
    // Reference values written by bench/pinocchio/reference.py (Pinocchio
    // 4.1.0), 25 random states per arm.
    for (name, _, _) in ARMS {
        let chain = arm(name);
        let text = std::fs::read_to_string(repo(&format!(
            "crates/armctl/tests/data/pinocchio/{name}.json"
        )))
        .unwrap();
        let doc: serde_json::Value = serde_json::from_str(&text).unwrap();
        let names: Vec<&str> = doc["joint_names"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_str().unwrap())
            .collect();
        assert_eq!(chain.joint_names(), names, "{name}");
        assert_eq!(vector(&doc["gravity"])[2], -STANDARD_GRAVITY);
        let mut worst = [0.0f64; 5];
        for state in doc["states"].as_array().unwrap() {
            let (q, v, tau, a) = (
                vector(&state["q"]),
                vector(&state["v"]),
                vector(&state["tau"]),
                vector(&state["a"]),
            );
            let checks = [
                relative(&chain.mass_matrix(&q), &matrix(&state["mass_matrix"])),
                relative(
                    &col(&chain.nonlinear_effects(&q, &v)),
                    &col(&vector(&state["nonlinear"])),
                ),
                relative(&col(&chain.gravity(&q)), &col(&vector(&state["gravity"]))),
                relative(
                    &col(&chain.inverse_dynamics(&q, &v, &a)),
                    &col(&vector(&state["inverse_dynamics"])),
                ),
                relative(
                    &col(&chain.try_forward_dynamics(&q, &v, &tau).unwrap()),
                    &col(&vector(&state["forward_dynamics"])),
                ),
            ];
            for (w, c) in worst.iter_mut().zip(checks) {
                *w = w.max(c);
            }
        }
        assert!(
            worst.iter().all(|w| *w < 1e-9),
            "{name}: worst relative differences (M, C v + G, G, RNEA, forward) = {worst:?}"
        );
    }
}

fn random_state(n: usize, seed: u64) -> (DVector<f64>, DVector<f64>) {
    // A small deterministic generator: the properties hold everywhere.
    let mut x = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    let mut next = || {
        x = x
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    };
    let q = DVector::from_fn(n, |_, _| 3.0 * next());
    let v = DVector::from_fn(n, |_, _| 2.0 * next());
    (q, v)
}

#[test]
fn the_mass_matrix_is_the_rnea_of_unit_accelerations_and_positive_definite() {
    // The CRBA writes M symmetric by construction; column j of M is also the
    // RNEA without gravity at v = 0, a = e_j, which is not symmetric by
    // construction: the two must agree.
    for (name, _, _) in ARMS {
        let chain = arm(name);
        let n = chain.joint_count();
        for seed in 0..50 {
            let (q, _) = random_state(n, seed);
            let m = chain.mass_matrix(&q);
            let g = chain.gravity(&q);
            let by_columns = DMatrix::from_fn(n, n, |i, j| {
                let mut e = DVector::zeros(n);
                e[j] = 1.0;
                chain.inverse_dynamics(&q, &DVector::zeros(n), &e)[i] - g[i]
            });
            assert!(
                relative(&m, &by_columns) < 1e-12,
                "{name}: {m} vs {by_columns}"
            );
            let eig = m.clone().symmetric_eigen().eigenvalues;
            assert!(eig.min() > 0.0, "{name}: {eig}");
        }
    }
}

#[test]
fn mdot_minus_2c_is_skew_symmetric_and_c_v_is_the_coriolis_force() {
    for (name, _, _) in ARMS {
        let chain = arm(name);
        let n = chain.joint_count();
        for seed in 0..20 {
            let (q, v) = random_state(n, 100 + seed);
            let c = chain.coriolis_christoffel(&q, &v);
            let cv = chain.coriolis_times_velocity(&q, &v);
            assert!(relative(&col(&(&c * &v)), &col(&cv)) < 1e-12, "{name}");
            // Mdot along v, by central differences (error O(h^2) ~ 1e-10).
            let h = 1e-5;
            let mdot =
                (chain.mass_matrix(&(&q + &v * h)) - chain.mass_matrix(&(&q - &v * h))) / (2.0 * h);
            let s = &mdot - &c * 2.0;
            let skew = (&s + s.transpose()).amax() / (1.0 + mdot.amax());
            assert!(skew < 1e-8, "{name}: Mdot - 2C + (Mdot - 2C)^T = {skew:e}");
        }
    }
}

#[test]
fn forward_and_inverse_dynamics_are_inverses() {
    for (name, _, _) in ARMS {
        let chain = arm(name);
        for seed in 0..20 {
            let (q, v) = random_state(chain.joint_count(), 200 + seed);
            let (a, _) = random_state(chain.joint_count(), 300 + seed);
            let tau = chain.inverse_dynamics(&q, &v, &a);
            let back = chain.try_forward_dynamics(&q, &v, &tau).unwrap();
            assert!(relative(&col(&back), &col(&a)) < 1e-10, "{name}");
        }
    }
}

#[test]
fn gravity_is_the_gradient_of_the_potential_energy() {
    for (name, _, _) in ARMS {
        let chain = arm(name);
        let (q, _) = random_state(chain.joint_count(), 7);
        let g = chain.gravity(&q);
        let h = 1e-6;
        for i in 0..chain.joint_count() {
            let mut e = DVector::zeros(chain.joint_count());
            e[i] = h;
            let num = (chain.potential_energy(&(&q + &e)) - chain.potential_energy(&(&q - &e)))
                / (2.0 * h);
            assert!(
                (num - g[i]).abs() < 1e-6 * (1.0 + g.amax()),
                "{name} joint {i}: {num} vs {}",
                g[i]
            );
        }
    }
}

#[test]
fn energy_is_conserved_without_friction() {
    // The Panda and the UR5 falling freely for 0.5 s under gravity (RK4 at
    // 1e-4 s, local error O(h^5)): kinetic plus potential energy stays put.
    for name in ["panda", "ur5"] {
        let chain = arm(name);
        let n = chain.joint_count();
        let (mut q, mut v) = random_state(n, 11);
        v *= 0.5;
        let tau = DVector::zeros(n);
        let energy = |q: &DVector<f64>, v: &DVector<f64>| {
            chain.kinetic_energy(q, v) + chain.potential_energy(q)
        };
        let e0 = energy(&q, &v);
        let f =
            |q: &DVector<f64>, v: &DVector<f64>| chain.try_forward_dynamics(q, v, &tau).unwrap();
        let h = 1e-4;
        let mut scale = 0.0f64;
        for _ in 0..5000 {
            let k1a = f(&q, &v);
            let k1q = v.clone();
            let k2a = f(&(&q + &k1q * (h / 2.0)), &(&v + &k1a * (h / 2.0)));
            let k2q = &v + &k1a * (h / 2.0);
            let k3a = f(&(&q + &k2q * (h / 2.0)), &(&v + &k2a * (h / 2.0)));
            let k3q = &v + &k2a * (h / 2.0);
            let k4a = f(&(&q + &k3q * h), &(&v + &k3a * h));
            let k4q = &v + &k3a * h;
            q += (k1q + k2q * 2.0 + k3q * 2.0 + k4q) * (h / 6.0);
            v += (k1a + k2a * 2.0 + k3a * 2.0 + k4a) * (h / 6.0);
            scale = scale.max(chain.kinetic_energy(&q, &v));
        }
        let drift = (energy(&q, &v) - e0).abs();
        assert!(scale > 1.0, "{name}: the arm should move ({scale} J)");
        assert!(
            drift < 1e-7 * scale,
            "{name}: energy drift {drift:e} J of {scale} J"
        );
    }
}

#[test]
fn the_two_link_urdf_is_the_closed_form_arm() {
    let chain = arm("two-link");
    let closed = TwoLinkArm::from_physical(&PhysicalParameters {
        g: STANDARD_GRAVITY,
        ..PhysicalParameters::default()
    })
    .unwrap();
    for seed in 0..30 {
        let (q, v) = random_state(2, 400 + seed);
        let (q2, v2) = (Vector2::new(q[0], q[1]), Vector2::new(v[0], v[1]));
        let m = closed.mass_matrix(&q2);
        let mc = chain.mass_matrix(&q);
        let g = closed.gravity(&q2);
        let gc = chain.gravity(&q);
        let cv = closed.coriolis(&q2, &v2) * v2;
        let cvc = chain.coriolis_times_velocity(&q, &v);
        let cc = closed.coriolis_christoffel(&q2, &v2);
        let ccc = chain.coriolis_christoffel(&q, &v);
        for i in 0..2 {
            assert!((g[i] - gc[i]).abs() < 1e-12, "G: {g} vs {gc}");
            assert!((cv[i] - cvc[i]).abs() < 1e-12, "C v: {cv} vs {cvc}");
            for j in 0..2 {
                assert!((m[(i, j)] - mc[(i, j)]).abs() < 1e-12, "M: {m} vs {mc}");
                assert!((cc[(i, j)] - ccc[(i, j)]).abs() < 1e-12, "C: {cc} vs {ccc}");
            }
        }
    }
}

#[test]
fn the_chain_to_the_panda_hand_lumps_hand_and_fingers_on_the_flange() {
    let panda = arm("panda");
    assert_eq!(panda.joint_count(), 7);
    let flange = &panda.joints[6];
    // Link 7 (0.73 kg in this URDF) plus hand and fingers.
    assert!(flange.body.mass > 1.0, "{}", flange.body.mass);
    // The URDF's limits and joint dynamics, as written there.
    let j1 = &panda.joints[0];
    assert_eq!(j1.effort_limit, 87.0);
    assert_eq!(j1.velocity_limit, 2.175);
    assert_eq!(j1.position_limits, (-2.8973, 2.8973));
    assert_eq!((j1.damping, j1.friction), (0.003, 0.0));
    assert_eq!(panda.joints[3].position_limits, (-3.0718, -0.0698));
    assert_eq!(panda.joints[6].effort_limit, 12.0);
    // Without tip_link the Panda's fingers make two branches: an error that
    // names the link and asks for tip_link.
    let err = SerialChain::from_urdf_file(&repo("robots/panda/panda.urdf"), None)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("tip_link") && err.contains("panda_hand"),
        "{err}"
    );
    assert!(
        err.starts_with(&repo("robots/panda/panda.urdf").display().to_string()),
        "{err}"
    );
}

#[test]
fn bad_urdf_files_are_errors_naming_what_is_wrong() {
    for (text, tip, needle) in [
        ("not xml", None, "not a valid URDF"),
        ("<robot name=\"r\"><link name=\"a\"/></robot>", None, "no revolute"),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"c\"/><axis xyz=\"0 0 1\"/><limit effort=\"1\" velocity=\"1\" lower=\"-1\" upper=\"1\"/></joint></robot>",
            None,
            "`c`",
        ),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 0\"/><limit effort=\"1\" velocity=\"1\" lower=\"-1\" upper=\"1\"/></joint></robot>",
            None,
            "joint `j`: <axis xyz=\"0 0 0\">",
        ),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"floating\"><parent link=\"a\"/><child link=\"b\"/></joint></robot>",
            Some("b"),
            "floating",
        ),
        ("<robot name=\"r\"><link name=\"a\"/></robot>", Some("z"), "tip_link `z`"),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit effort=\"1\" velocity=\"1\" lower=\"1\" upper=\"-1\"/></joint></robot>",
            None,
            "lower is above upper",
        ),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit effort=\"-5\" velocity=\"1\" lower=\"-1\" upper=\"1\"/></joint></robot>",
            None,
            "effort",
        ),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"/><link name=\"c\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit effort=\"1\" velocity=\"1\" lower=\"-1\" upper=\"1\"/></joint><joint name=\"j\" type=\"fixed\"><parent link=\"b\"/><child link=\"c\"/></joint></robot>",
            None,
            "two joints are named `j`",
        ),
        (
            "<robot name=\"r\"><link name=\"a\"/><link name=\"b\"><inertial><origin xyz=\"nan 0 0\"/><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 1\"/><limit effort=\"1\" velocity=\"1\" lower=\"-1\" upper=\"1\"/></joint></robot>",
            None,
            "link `b`: <inertial> <origin xyz=\"NaN 0 0\">",
        ),
    ] {
        let err = SerialChain::from_urdf_str(text, tip, "bad.urdf").unwrap_err();
        let msg = err.to_string();
        assert!(err.is_bad_input() && msg.starts_with("bad.urdf: ") && msg.to_lowercase().contains(&needle.to_lowercase()), "{text}: {msg}");
    }
}
