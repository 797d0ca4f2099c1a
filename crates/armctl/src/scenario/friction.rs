//! `[friction]`: one friction model on every joint, chosen by `model`, each
//! of its parameters a number (the same on every joint) or an array of one
//! value per joint.
//!
//! One definition: a joint's parameters are the library's parameter structs
//! ([`JointFriction`]); joint i's table is the section with every array
//! replaced by its i-th element, read with those structs. The resolved
//! section spells every parameter out, as a number where all joints agree
//! and as an array where they differ.

use crate::error::{Error, Result};
use crate::friction::{
    CoulombViscousParameters, FrictionModel, LuGreParameters, StribeckParameters,
};
use crate::plant::SerialChain;
use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// One joint's friction, selected by `model`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "kebab-case", deny_unknown_fields)]
pub enum JointFriction {
    /// No friction.
    None {},
    /// Coulomb + viscous.
    CoulombViscous(CoulombViscousParameters),
    /// Static Stribeck.
    Stribeck(StribeckParameters),
    /// LuGre (Eq. 7-9), Table 1 by default.
    Lugre(LuGreParameters),
}

impl Default for JointFriction {
    fn default() -> Self {
        JointFriction::Lugre(LuGreParameters::default())
    }
}

impl JointFriction {
    /// The library model.
    pub fn model(&self) -> FrictionModel {
        match self {
            JointFriction::None {} => FrictionModel::None,
            JointFriction::CoulombViscous(p) => FrictionModel::CoulombViscous(*p),
            JointFriction::Stribeck(p) => FrictionModel::Stribeck(*p),
            JointFriction::Lugre(p) => FrictionModel::LuGre(*p),
        }
    }
}

/// `[friction]`: the section as written (numbers or per-joint arrays), every
/// default spelled out once resolved.
#[derive(Debug, Clone, PartialEq)]
pub struct FrictionSection {
    table: toml::Table,
}

impl Default for FrictionSection {
    /// LuGre with Table 1's parameters on every joint.
    fn default() -> Self {
        Self::uniform(JointFriction::default())
    }
}

fn table_of(joint: &JointFriction) -> toml::Table {
    match toml::Value::try_from(joint) {
        Ok(toml::Value::Table(t)) => t,
        _ => unreachable!("friction parameters serialise to a table"),
    }
}

impl FrictionSection {
    /// The same friction on every joint.
    pub fn uniform(joint: JointFriction) -> Self {
        Self {
            table: table_of(&joint),
        }
    }

    /// One friction per joint (the same `model` on all of them).
    pub fn per_joint(joints: &[JointFriction]) -> Result<Self> {
        let tables: Vec<toml::Table> = joints.iter().map(table_of).collect();
        let Some(first) = tables.first() else {
            return Err(Error::invalid(
                "friction",
                "[]",
                "needs one entry per joint",
            ));
        };
        let mut table = toml::Table::new();
        for (key, value) in first {
            let column: Vec<&toml::Value> = tables.iter().filter_map(|t| t.get(key)).collect();
            if column.len() != tables.len() {
                return Err(Error::invalid(
                    "friction.model",
                    "mixed",
                    "every joint must have the same friction model",
                ));
            }
            let same = column.iter().all(|v| *v == value);
            table.insert(
                key.clone(),
                if same {
                    value.clone()
                } else {
                    toml::Value::Array(column.into_iter().cloned().collect())
                },
            );
        }
        Ok(Self { table })
    }

    /// The section with every array replaced by the value `pick` chooses
    /// from it (given the key and the array).
    fn table_at<E>(
        &self,
        mut pick: impl FnMut(&str, &[toml::Value]) -> std::result::Result<toml::Value, E>,
    ) -> std::result::Result<toml::Table, E> {
        let mut table = toml::Table::new();
        for (key, value) in &self.table {
            let value = match value {
                toml::Value::Array(values) => pick(key, values)?,
                other => other.clone(),
            };
            table.insert(key.clone(), value);
        }
        Ok(table)
    }

    /// Joint i's friction on an arm of n joints: every array must have n
    /// values (errors name `friction.<key>`).
    pub fn joint(&self, i: usize, n: usize) -> Result<JointFriction> {
        let table = self.table_at(|key, values| {
            if key == "model" {
                return Err(Error::invalid(
                    "friction.model",
                    "an array",
                    "one model for every joint (its parameters may differ per joint)",
                ));
            }
            if values.len() != n {
                return Err(Error::invalid(
                    format!("friction.{key}"),
                    format!("an array of {} values", values.len()),
                    format!("a number for every joint, or an array of one value per joint ({n})"),
                ));
            }
            Ok(values[i].clone())
        })?;
        super::read_tree(table, "friction")
            .map_err(|(key, message)| Error::invalid(key, "as written", message))
    }

    /// Every joint's friction model, validated (fields named `friction.<key>`).
    pub fn models(&self, n: usize) -> Result<Vec<FrictionModel>> {
        (0..n)
            .map(|i| {
                let model = self.joint(i, n)?.model();
                model.validate().map_err(|e| e.within("friction"))?;
                Ok(model)
            })
            .collect()
    }

    /// The section with every parameter spelled out for an arm of n joints;
    /// `model = "urdf"` becomes Coulomb + viscous with each joint's
    /// `<dynamics friction damping>` from `urdf` (the scenario's chain).
    pub fn resolved(&self, n: usize, urdf: Option<&SerialChain>) -> Result<Self> {
        let section = if self.table.get("model").and_then(|v| v.as_str()) == Some("urdf") {
            self.urdf_friction(urdf)?
        } else {
            self.clone()
        };
        let joints = (0..n)
            .map(|i| section.joint(i, n))
            .collect::<Result<Vec<_>>>()?;
        Self::per_joint(&joints)
    }

    /// `model = "urdf"` as the Coulomb + viscous section it stands for.
    fn urdf_friction(&self, urdf: Option<&SerialChain>) -> Result<Self> {
        let chain = urdf.ok_or_else(|| {
            Error::invalid(
                "friction.model",
                "\"urdf\"",
                "takes each joint's <dynamics friction damping> from the URDF: needs plant.urdf",
            )
        })?;
        let mut table = toml::Table::new();
        for (key, value) in &self.table {
            match key.as_str() {
                "model" => {}
                "v_reg" => {
                    table.insert(key.clone(), value.clone());
                }
                other => {
                    return Err(Error::invalid(
                        format!("friction.{other}"),
                        value.to_string(),
                        "with model = \"urdf\" only v_reg may be given: fc and viscous are the URDF's <dynamics friction> and <dynamics damping>",
                    ))
                }
            }
        }
        let column = |f: fn(&crate::plant::ChainJoint) -> f64| {
            toml::Value::Array(
                chain
                    .joints
                    .iter()
                    .map(|j| toml::Value::Float(f(j)))
                    .collect(),
            )
        };
        table.insert("model".into(), "coulomb-viscous".into());
        table.insert("fc".into(), column(|j| j.friction));
        table.insert("viscous".into(), column(|j| j.damping));
        table.entry("v_reg").or_insert(toml::Value::Float(
            CoulombViscousParameters::default().v_reg,
        ));
        Ok(Self { table })
    }
}

impl Serialize for FrictionSection {
    fn serialize<S: Serializer>(&self, serializer: S) -> std::result::Result<S::Ok, S::Error> {
        self.table.serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for FrictionSection {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        let mut table = toml::Table::deserialize(deserializer)?;
        // Every key is optional: the model too (LuGre, Table 1).
        table
            .entry("model")
            .or_insert_with(|| toml::Value::String("lugre".into()));
        let section = Self { table };
        // `model = "urdf"` is checked when the arm is known (its keys by
        // `urdf_friction`).
        if section.table.get("model").and_then(|v| v.as_str()) == Some("urdf") {
            return Ok(section);
        }
        // Everything but the arrays' lengths (which need the arm's joint
        // count) is checked here, where the error can point at the table.
        let longest = section
            .table
            .values()
            .filter_map(|v| v.as_array().map(Vec::len))
            .max()
            .unwrap_or(1)
            .max(1);
        for i in 0..longest {
            let table = section.table_at(|key, values| {
                values.get(i).or(values.last()).cloned().ok_or_else(|| {
                    D::Error::custom(format!(
                        "`friction.{key}`: an empty array; give a number or one value per joint"
                    ))
                })
            })?;
            super::read_tree::<JointFriction>(table, "friction")
                .map_err(|(key, message)| D::Error::custom(format!("`{key}`: {message}")))?;
        }
        Ok(section)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn section(text: &str) -> std::result::Result<FrictionSection, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn a_number_is_every_joint_and_an_array_one_per_joint() {
        let s = section("model = \"lugre\"\nfc = [1.0, 0.5]\nmu0 = 2000.0").unwrap();
        let models = s.models(2).unwrap();
        let FrictionModel::LuGre(a) = models[0] else {
            panic!()
        };
        let FrictionModel::LuGre(b) = models[1] else {
            panic!()
        };
        assert_eq!((a.fc, b.fc), (1.0, 0.5));
        assert_eq!((a.mu0, b.mu0), (2000.0, 2000.0));
        assert_eq!(a.fs, LuGreParameters::default().fs);
        // Resolved: defaults spelled out, numbers where the joints agree.
        let r = s.resolved(2, None).unwrap();
        let text = toml::to_string(&r).unwrap();
        assert!(
            text.contains("fc = [1.0, 0.5]")
                && text.contains("mu0 = 2000.0")
                && text.contains("kappa = 1.0"),
            "{text}"
        );
        assert_eq!(r.models(2).unwrap(), models);
        assert_eq!(
            FrictionSection::default().models(2).unwrap(),
            vec![FrictionModel::LuGre(LuGreParameters::default()); 2]
        );
    }

    #[test]
    fn wrong_lengths_keys_and_values_are_errors_naming_the_key() {
        let e = section("model = \"lugre\"\nfc = [1.0, 0.5, 0.2]")
            .unwrap()
            .models(2)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("friction.fc") && e.contains("3 values") && e.contains("(2)"),
            "{e}"
        );
        let e = section("model = \"lugre\"\nmu0 = [1.0, -5.0]")
            .unwrap()
            .models(2)
            .unwrap_err()
            .to_string();
        assert!(e.contains("friction.mu0") && e.contains("-5"), "{e}");
        for (text, needle) in [
            ("model = \"lugre\"\nmu9 = 1.0", "mu9"),
            ("model = \"lugre\"\nfc = [1.0, \"x\"]", "`friction"),
            ("model = \"dahl\"", "dahl"),
            ("model = \"lugre\"\nfc = []", "empty array"),
            ("model = \"none\"\nfc = 1.0", "fc"),
        ] {
            let e = section(text).unwrap_err();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }
}
