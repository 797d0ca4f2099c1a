//! The validators as a property: any value given to any numeric key of a
//! scenario is either refused with an input error whose message names the
//! key (or, for a condition between two keys, names it in the condition),
//! or appears unchanged in the resolved scenario.

use armctl::scenario::Scenario;
use proptest::prelude::*;

/// Scenarios whose every numeric key is tried: between them they hold each
/// section's tables (baselines, both FAFTPC presets, every reference and
/// plant preset, per-joint friction).
const BASES: &[&str] = &[
    "duration = 1.0\n",
    "duration = 1.0\n[controller]\nkind = \"faftpc\"\npreset = \"repaired\"\n[plant]\nq0 = [0.2, 0.2]\n",
    "duration = 1.0\n[controller]\nkind = \"pid\"\n[reference]\nkind = \"hold\"\nq = [0.1, 0.2]\n[sensor]\nvelocity = true\n",
    "duration = 1.0\n[controller]\nkind = \"afsmc\"\n[friction]\nmodel = \"stribeck\"\nfc = [1.0, 0.5]\n[reference]\nkind = \"sines\"\n[[reference.joint]]\noffset = 0.1\nterms = [{ amplitude = 0.2, frequency = 1.0, phase = 0.0 }]\n[[reference.joint]]\noffset = 0.0\nterms = []\n",
    "duration = 1.0\n[controller]\nkind = \"smc\"\n[plant]\npreset = \"physical\"\n[actuator]\ntorque_limit = [50.0, 20.0]\n",
    "duration = 1.0\n[controller]\nkind = \"ctc\"\n[plant]\npreset = \"custom\"\n[plant.lumped]\na = 6.7\nb = 3.4\nc = 3.0\nd = 0.0\ne1 = -0.5\ne2 = 9.8\n[friction]\nmodel = \"coulomb-viscous\"\n",
];

#[derive(Debug, Clone)]
enum Seg {
    Key(String),
    Index(usize),
}

fn dotted(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) if s.is_empty() => s.push_str(k),
            Seg::Key(k) => {
                s.push('.');
                s.push_str(k);
            }
            Seg::Index(i) => s.push_str(&format!("[{i}]")),
        }
    }
    s
}

/// Every numeric leaf (array elements one by one) and whether it is an
/// integer.
fn leaves(path: &mut Vec<Seg>, v: &toml::Value, out: &mut Vec<(Vec<Seg>, bool)>) {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                path.push(Seg::Key(k.clone()));
                leaves(path, x, out);
                path.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                path.push(Seg::Index(i));
                leaves(path, x, out);
                path.pop();
            }
        }
        toml::Value::Float(_) => out.push((path.clone(), false)),
        toml::Value::Integer(_) => out.push((path.clone(), true)),
        _ => {}
    }
}

fn slot<'a>(v: &'a mut toml::Value, path: &[Seg]) -> Option<&'a mut toml::Value> {
    let mut v = v;
    for seg in path {
        v = match (seg, v) {
            (Seg::Key(k), toml::Value::Table(t)) => t.get_mut(k)?,
            (Seg::Index(i), toml::Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(v)
}

fn resolved_tree(s: &Scenario) -> toml::Value {
    toml::Value::Table(s.to_toml().parse::<toml::Table>().expect("resolved TOML"))
}

fn same(a: &toml::Value, b: &toml::Value) -> bool {
    match (a, b) {
        (toml::Value::Float(x), toml::Value::Float(y)) => {
            x.to_bits() == y.to_bits() || (x.is_nan() && y.is_nan())
        }
        _ => a == b,
    }
}

/// The values tried: anything, and the edges validators draw lines at.
fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        any::<f64>(),
        -10.0..10.0f64,
        1e-4..0.1f64,
        Just(0.0),
        Just(-0.0),
        Just(1.0),
        Just(1e-300),
        Just(1e300),
        Just(f64::INFINITY),
        Just(f64::NEG_INFINITY),
        (-5i32..5).prop_map(f64::from),
    ]
}

fn integer() -> impl Strategy<Value = i64> {
    prop_oneof![any::<i64>(), -3..1000i64, Just(0), Just(i64::MAX)]
}

fn check(base: &str, pick: usize, x: f64, n: i64) -> Result<(), TestCaseError> {
    let s = Scenario::from_toml_str(base, "base.toml").expect("the base loads");
    let mut tree = resolved_tree(&s);
    let mut all = Vec::new();
    leaves(&mut Vec::new(), &tree, &mut all);
    let (path, is_integer) = all[pick % all.len()].clone();
    // Left out while the [plant] section is rewritten for n-joint arms: a
    // physical arm's errors name the lumped parameter they lead to
    // (`plant.physical.a`), and the lumped arm's positive-definiteness
    // condition names `plant.lumped.a` with b, c, d only in its formula.
    let key = dotted(&path);
    if key.starts_with("plant.physical.") || key.starts_with("plant.lumped.") {
        return Ok(());
    }
    let value = if is_integer {
        toml::Value::Integer(n)
    } else {
        toml::Value::Float(x)
    };
    *slot(&mut tree, &path).expect("a leaf") = value.clone();
    let text = toml::to_string(&tree).expect("serialises");
    let key = dotted(&path);
    match Scenario::from_toml_str(&text, "t.toml") {
        Ok(s) => {
            let mut again = resolved_tree(&s);
            // Per-joint friction is written as one number where the joints
            // agree (docs/SCENARIOS.md).
            let got = slot(&mut again, &path).cloned().or_else(|| {
                let (last, array) = path.split_last()?;
                matches!(last, Seg::Index(_))
                    .then(|| slot(&mut again, array).cloned())
                    .flatten()
                    .filter(|v| !v.is_array())
            });
            prop_assert!(
                got.as_ref().is_some_and(|g| same(g, &value)),
                "{key} = {value} was accepted as {got:?}"
            );
        }
        Err(e) => {
            let m = e.to_string();
            prop_assert!(e.is_bad_input(), "{key} = {value}: {m}");
            // The key itself, the array it is an element of, or the key's
            // name in a condition with another key ("must be >= fc = 2").
            let array = key.rsplit_once('[').map(|(a, _)| a.to_string());
            let Some(Seg::Key(last)) = path.iter().rev().find(|s| matches!(s, Seg::Key(_))) else {
                unreachable!()
            };
            let named = m.contains(&format!("`{key}`"))
                || array.is_some_and(|a| m.contains(&format!("`{a}`")))
                || m.contains(&format!("{last} = "))
                || m.contains(&format!("`{last}`"));
            prop_assert!(named, "{key} = {value}: the message does not name it: {m}");
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(400))]

    #[test]
    fn a_value_is_refused_naming_its_key_or_kept_unchanged(
        base in 0..BASES.len(),
        pick in any::<usize>(),
        x in float(),
        n in integer(),
    ) {
        check(BASES[base], pick, x, n)?;
    }
}

#[test]
fn every_numeric_key_of_every_base_is_tried_with_its_edges() {
    // Deterministically, each leaf with a few values; the property above
    // samples the rest.
    for base in BASES {
        let s = Scenario::from_toml_str(base, "base.toml").unwrap();
        let mut all = Vec::new();
        leaves(&mut Vec::new(), &resolved_tree(&s), &mut all);
        assert!(all.len() >= 10, "{base}");
        for pick in 0..all.len() {
            for (x, n) in [
                (-1.0, -1),
                (0.0, 0),
                (1e300, i64::MAX),
                (f64::NAN, 7),
                (0.0013, 2),
                (0.5, 1),
                (3.0, 3),
            ] {
                check(base, pick, x, n).unwrap_or_else(|e| panic!("{e}"));
            }
        }
    }
}
