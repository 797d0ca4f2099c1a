//! Per-joint values in parameter files: one number for every joint, or an
//! array of exactly one value per joint.
//!
//! serde would read a fixed-size array by taking its first N elements, so
//! `q0 = [0.1, 0.2, 0.3]` (or `[0.1, 0.2, "junk"]`) would silently lose its
//! tail. A [`PerJoint`] keeps what the file says and is checked against the
//! arm's joint count when the arm is known ([`PerJoint::resolve`]), with an
//! error naming the key, the length found and the number of joints.

use crate::error::{Error, Result};
use crate::{JointDim, JointStorage, JointVector};
use nalgebra::{DefaultAllocator, U1};
use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// A per-joint parameter as written: `x` (every joint) or `[x1, ..., xn]`.
#[derive(Debug, Clone, PartialEq)]
pub enum PerJoint {
    /// The same value on every joint.
    All(f64),
    /// One value per joint, root to tip.
    Each(Vec<f64>),
}

impl PerJoint {
    /// The same value on every joint.
    pub fn all(x: f64) -> Self {
        Self::All(x)
    }

    /// One value per joint.
    pub fn each(values: impl Into<Vec<f64>>) -> Self {
        Self::Each(values.into())
    }

    /// The values for an arm of `joints` joints; an array of another
    /// length is an error naming `key`, the length and the joint count.
    pub fn resolve<D: JointDim>(&self, joints: D, key: &str) -> Result<JointVector<D>>
    where
        DefaultAllocator: JointStorage<D>,
    {
        match self {
            Self::All(x) => Ok(JointVector::<D>::from_element_generic(joints, U1, *x)),
            Self::Each(values) => {
                let n = joints.value();
                if values.len() != n {
                    return Err(Error::invalid(
                        key,
                        format!("{values:?}"),
                        format!(
                            "must be one number for every joint or exactly {n} values (one per joint); found {}",
                            values.len()
                        ),
                    ));
                }
                Ok(JointVector::<D>::from_iterator_generic(
                    joints,
                    U1,
                    values.iter().copied(),
                ))
            }
        }
    }

    /// [`Self::resolve`] into a plain vector of `n` values.
    pub fn resolve_vec(&self, n: usize, key: &str) -> Result<Vec<f64>> {
        Ok(self.resolve(nalgebra::Dyn(n), key)?.as_slice().to_vec())
    }

    /// The dotted key of value `i` as written: `key` for one number,
    /// `key[i]` for an array (what an error about that value names).
    pub fn key_of(&self, key: &str, i: usize) -> String {
        match self {
            Self::All(_) => key.to_string(),
            Self::Each(_) => format!("{key}[{i}]"),
        }
    }

    /// Checks torque limits as written: every value > 0 (N m) or inf for
    /// no limit; an error names `key` (with the index for an array). The
    /// one check of the controllers' and the actuator's limits.
    pub fn require_torque_limits(&self, key: &str) -> Result<()> {
        for (i, l) in self.values().iter().enumerate() {
            if l.is_nan() || *l <= 0.0 {
                return Err(Error::invalid(
                    self.key_of(key, i),
                    l,
                    "must be > 0 (N m), or inf for no limit",
                ));
            }
        }
        Ok(())
    }

    /// The values as written (one for [`Self::All`]).
    pub fn values(&self) -> &[f64] {
        match self {
            Self::All(x) => std::slice::from_ref(x),
            Self::Each(v) => v,
        }
    }

    /// The values as written, to change in place (a sweep's axis).
    pub fn values_mut(&mut self) -> &mut [f64] {
        match self {
            Self::All(x) => std::slice::from_mut(x),
            Self::Each(v) => v,
        }
    }
}

impl From<f64> for PerJoint {
    fn from(x: f64) -> Self {
        Self::All(x)
    }
}

impl<const N: usize> From<[f64; N]> for PerJoint {
    fn from(values: [f64; N]) -> Self {
        Self::Each(values.to_vec())
    }
}

impl Serialize for PerJoint {
    fn serialize<S: Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        match self {
            Self::All(x) => s.serialize_f64(*x),
            Self::Each(v) => v.serialize(s),
        }
    }
}

impl<'de> Deserialize<'de> for PerJoint {
    fn deserialize<D: Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        struct PerJointVisitor;
        impl<'de> Visitor<'de> for PerJointVisitor {
            type Value = PerJoint;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number (every joint) or an array of numbers (one per joint)")
            }
            fn visit_f64<E: de::Error>(self, x: f64) -> std::result::Result<PerJoint, E> {
                Ok(PerJoint::All(x))
            }
            fn visit_i64<E: de::Error>(self, x: i64) -> std::result::Result<PerJoint, E> {
                Ok(PerJoint::All(x as f64))
            }
            fn visit_u64<E: de::Error>(self, x: u64) -> std::result::Result<PerJoint, E> {
                Ok(PerJoint::All(x as f64))
            }
            fn visit_seq<A: SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> std::result::Result<PerJoint, A::Error> {
                let mut values = Vec::new();
                while let Some(x) = seq.next_element::<f64>()? {
                    values.push(x);
                    if values.len() > MAX_JOINTS {
                        return Err(de::Error::custom(format!(
                            "more than {MAX_JOINTS} values (an arm has at most {MAX_JOINTS} joints)"
                        )));
                    }
                }
                Ok(PerJoint::Each(values))
            }
        }
        d.deserialize_any(PerJointVisitor)
    }
}

/// The most joints an arm may have (a URDF chain longer than this is
/// refused): far above any serial manipulator, and a bound on what a file
/// can make the program allocate.
pub const MAX_JOINTS: usize = 64;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::U2;

    #[derive(Debug, Deserialize, Serialize)]
    struct Joints {
        q: PerJoint,
        #[serde(default)]
        k: Option<PerJoint>,
    }

    #[test]
    fn one_number_or_one_value_per_joint() {
        let ok: Joints = toml::from_str("q = [1, 2.5]\nk = 3").unwrap();
        assert_eq!(ok.q, PerJoint::each([1.0, 2.5]));
        assert_eq!(ok.k, Some(PerJoint::all(3.0)));
        assert_eq!(ok.q.resolve(U2, "q").unwrap().as_slice(), &[1.0, 2.5]);
        assert_eq!(
            ok.k.as_ref().unwrap().resolve_vec(3, "k").unwrap(),
            vec![3.0; 3]
        );
        // Written back as read.
        let text = toml::to_string(&ok).unwrap();
        assert!(
            text.contains("q = [1.0, 2.5]") && text.contains("k = 3.0"),
            "{text}"
        );
        for (text, n, needle) in [
            (
                "q = [1.0, 2.0, 3.0]",
                2,
                "exactly 2 values (one per joint); found 3",
            ),
            ("q = [1.0]", 2, "found 1"),
            ("q = []", 7, "exactly 7 values (one per joint); found 0"),
        ] {
            let j: Joints = toml::from_str(text).unwrap();
            let e = j.q.resolve_vec(n, "plant.q0").unwrap_err().to_string();
            assert!(e.contains(needle) && e.contains("plant.q0"), "{text}: {e}");
        }
        for (text, needle) in [
            ("q = [1.0, 2.0, \"junk\"]", "invalid type"),
            ("q = \"one\"", "a number (every joint) or an array"),
            ("q = [[1.0]]", "invalid type"),
        ] {
            let e = toml::from_str::<Joints>(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
        let long = format!("q = [{}]", vec!["1.0"; MAX_JOINTS + 1].join(", "));
        let e = toml::from_str::<Joints>(&long).unwrap_err().to_string();
        assert!(e.contains("more than 64 values"), "{e}");
    }
}
