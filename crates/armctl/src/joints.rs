//! Per-joint arrays in parameter files: exactly one value per joint.
//!
//! serde reads a fixed-size array by taking its first N elements, so
//! `q0 = [0.1, 0.2, 0.3]` (or `[0.1, 0.2, "junk"]`) would silently lose its
//! tail on a two-joint arm. Every per-joint field of a file reads through
//! [`exact`] (or [`exact_option`]) instead, which rejects any other length.

use serde::de::Error as _;
use serde::{Deserialize, Deserializer};

/// Reads `[x1, ..., xN]`: exactly N numbers.
pub(crate) fn exact<'de, D: Deserializer<'de>, const N: usize>(
    deserializer: D,
) -> Result<[f64; N], D::Error> {
    let values = Vec::<f64>::deserialize(deserializer)?;
    let found = values.len();
    values.try_into().map_err(|_| {
        D::Error::custom(format!(
            "expected {N} values (one per joint), found {found}"
        ))
    })
}

/// [`exact`] for an optional field.
pub(crate) fn exact_option<'de, D: Deserializer<'de>, const N: usize>(
    deserializer: D,
) -> Result<Option<[f64; N]>, D::Error> {
    exact(deserializer).map(Some)
}

#[cfg(test)]
mod tests {
    use serde::Deserialize;

    #[derive(Debug, Deserialize)]
    struct Joints {
        #[serde(deserialize_with = "super::exact")]
        q: [f64; 2],
        #[serde(default, deserialize_with = "super::exact_option")]
        k: Option<[f64; 2]>,
    }

    #[test]
    fn exactly_one_value_per_joint() {
        let ok: Joints = toml::from_str("q = [1, 2.5]\nk = [3.0, 4.0]").unwrap();
        assert_eq!((ok.q, ok.k), ([1.0, 2.5], Some([3.0, 4.0])));
        let ok: Joints = toml::from_str("q = [1.0, 2.0]").unwrap();
        assert_eq!(ok.k, None);
        for (text, needle) in [
            (
                "q = [1.0, 2.0, 3.0]",
                "expected 2 values (one per joint), found 3",
            ),
            ("q = [1.0]", "found 1"),
            ("q = []", "found 0"),
            ("q = [1.0, 2.0]\nk = [1.0, 2.0, 3.0]", "found 3"),
            ("q = [1.0, 2.0, \"junk\"]", "invalid type"),
            ("q = 1.0", "invalid type"),
        ] {
            let e = toml::from_str::<Joints>(text).unwrap_err().to_string();
            assert!(e.contains(needle), "{text}: {e}");
        }
    }
}
