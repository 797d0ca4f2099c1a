//! The parameters tuned for each controller when the tuning file does not
//! list any (docs/TUNING.md has the same table).

use armctl::scenario::tuning::{ParameterSpec, ScaleName};

fn p(key: &str, low: f64, high: f64, scale: ScaleName) -> ParameterSpec {
    ParameterSpec {
        key: key.to_string(),
        low,
        high,
        scale,
    }
}

/// The default parameters of controller `name` (`armctl compare`'s
/// names) on an arm of `joints` joints, with their bounds and scales; empty
/// for an unknown name. pd's and pid's gains are one per joint
/// (`controller.kp[0]` to `controller.kp[joints - 1]`, the same for kd and
/// ki); the others' are scalars.
pub fn default_parameters(name: &str, joints: usize) -> Vec<ParameterSpec> {
    use ScaleName::{Linear, Log};
    let per_joint = |gain: &str, low: f64, high: f64| -> Vec<ParameterSpec> {
        (0..joints)
            .map(|i| p(&format!("controller.{gain}[{i}]"), low, high, Log))
            .collect()
    };
    let pd = || {
        let mut v = per_joint("kp", 10.0, 1.0e4);
        v.extend(per_joint("kd", 0.5, 500.0));
        v
    };
    let surface = || {
        vec![
            p("controller.alpha1", 5.0, 500.0, Log),
            p("controller.k1", 0.5, 50.0, Log),
            p("controller.k2", 2.0, 200.0, Log),
        ]
    };
    match name {
        "pd" => pd(),
        "pid" => {
            let mut v = pd();
            v.extend(per_joint("ki", 1.0, 1.0e4));
            v
        }
        "ctc" => vec![
            p("controller.kp", 10.0, 1.0e5, Log),
            p("controller.kd", 1.0, 1000.0, Log),
        ],
        "smc" => vec![
            p("controller.lambda", 1.0, 200.0, Log),
            p("controller.k", 1.0, 500.0, Log),
            p("controller.switching", 0.0, 20.0, Linear),
            p("controller.boundary", 0.005, 1.0, Log),
        ],
        "afsmc" => vec![
            p("controller.lambda", 1.0, 100.0, Log),
            p("controller.a", 1.0, 1000.0, Log),
            p("controller.adaptation_rate", 0.01, 100.0, Log),
        ],
        "ftsm" => {
            let mut v = surface();
            v.push(p("controller.eso.bandwidth", 30.0, 3000.0, Log));
            v
        }
        "faftpc-repaired" => {
            let mut v = surface();
            v.push(p("controller.eso.bandwidth", 30.0, 3000.0, Log));
            // The LuGre observer's adaptation rate (its fuzzy weights are
            // untrained in the preset: docs/MODEL.md 9c).
            v.push(p(
                "controller.friction_learning.adaptation_rate",
                1.0,
                100.0,
                Log,
            ));
            v
        }
        "faftpc" | "faftpc-exact" | "faftpc-truevel" => surface(),
        _ => Vec::new(),
    }
}

/// Whether the design has a funnel (the FAFTPC variants and ftsm, the
/// repaired design without its friction estimate): the funnel penalty applies.
pub fn has_funnel(name: &str) -> bool {
    name == "ftsm" || name.starts_with("faftpc")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pd_and_pid_tune_every_joint_of_the_arm() {
        // Were kp[0], kp[1], kd[0], kd[1] (and ki[0], ki[1]) whatever the arm.
        for joints in [1, 2, 6] {
            let keys = |name| -> Vec<String> {
                default_parameters(name, joints)
                    .into_iter()
                    .map(|p| p.key)
                    .collect()
            };
            let mut want: Vec<String> = Vec::new();
            for gain in ["kp", "kd", "ki"] {
                want.extend((0..joints).map(|i| format!("controller.{gain}[{i}]")));
            }
            assert_eq!(keys("pid"), want);
            assert_eq!(keys("pd"), want[..2 * joints]);
            assert_eq!(keys("smc").len(), 4);
        }
    }
}
