//! The paper's scenario files, embedded so that `reproduce` runs exactly
//! what `armctl run scenarios/<set>/<id>.toml` runs.

use armctl::control::faftpc::FaftpcParameters;
use armctl::scenario::{ControllerSection, Scenario};

/// The directory of `scenarios/` a file comes from: the printed design or
/// the repaired one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScenarioSet {
    /// `scenarios/paper/`: the printed design with Section 4's gains.
    Paper,
    /// `scenarios/repaired/`: the repaired design (`preset = "repaired"`,
    /// torque-limited).
    Repaired,
}

impl ScenarioSet {
    /// The directory's name under `scenarios/`.
    pub fn dir(self) -> &'static str {
        match self {
            ScenarioSet::Paper => "paper",
            ScenarioSet::Repaired => "repaired",
        }
    }
}

/// One of the six scenarios of Section 4; each exists in both sets.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PaperScenario {
    /// Experiment 1, q(0) = (0, 0).
    Exp1Q0,
    /// Experiment 1, q(0) = (0.2, 0.2).
    Exp1Q0_2,
    /// Experiment 1, q(0) = (0.5, 0.5).
    Exp1Q0_5,
    /// Experiment 2, case 1: q(0) = (0.8, 1.0), (k1, k2) = (5, 20).
    Exp2Case1,
    /// Experiment 2, case 2: (k1, k2) = (10, 25).
    Exp2Case2,
    /// Experiment 2, case 3: (k1, k2) = (15, 30).
    Exp2Case3,
}

impl PaperScenario {
    /// Every scenario, in the order of the report's tables.
    pub const ALL: [PaperScenario; 6] = [
        PaperScenario::Exp1Q0,
        PaperScenario::Exp1Q0_2,
        PaperScenario::Exp1Q0_5,
        PaperScenario::Exp2Case1,
        PaperScenario::Exp2Case2,
        PaperScenario::Exp2Case3,
    ];

    /// Experiment 1 (Figs. 3-8): three initial positions.
    pub const EXPERIMENT_1: [PaperScenario; 3] = [
        PaperScenario::Exp1Q0,
        PaperScenario::Exp1Q0_2,
        PaperScenario::Exp1Q0_5,
    ];

    /// Experiment 2 (Figs. 9-10): three gain pairs.
    pub const EXPERIMENT_2: [PaperScenario; 3] = [
        PaperScenario::Exp2Case1,
        PaperScenario::Exp2Case2,
        PaperScenario::Exp2Case3,
    ];

    /// The file's stem (`exp1-q0.2`), used in run ids and the report.
    pub fn id(self) -> &'static str {
        match self {
            PaperScenario::Exp1Q0 => "exp1-q0",
            PaperScenario::Exp1Q0_2 => "exp1-q0.2",
            PaperScenario::Exp1Q0_5 => "exp1-q0.5",
            PaperScenario::Exp2Case1 => "exp2-case1",
            PaperScenario::Exp2Case2 => "exp2-case2",
            PaperScenario::Exp2Case3 => "exp2-case3",
        }
    }

    /// The scenario with this id, if there is one.
    pub fn from_id(id: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.id() == id)
    }

    /// The legend of its curve in the figures.
    pub fn label(self) -> &'static str {
        match self {
            PaperScenario::Exp1Q0 => "q(0) = 0",
            PaperScenario::Exp1Q0_2 => "q(0) = 0.2",
            PaperScenario::Exp1Q0_5 => "q(0) = 0.5",
            PaperScenario::Exp2Case1 => "case 1 (5, 20)",
            PaperScenario::Exp2Case2 => "case 2 (10, 25)",
            PaperScenario::Exp2Case3 => "case 3 (15, 30)",
        }
    }

    /// The file's path in the repository (`scenarios/paper/exp1-q0.2.toml`),
    /// the label of its messages.
    pub fn path(self, set: ScenarioSet) -> String {
        format!("scenarios/{}/{}.toml", set.dir(), self.id())
    }

    /// The file's text, embedded at build time.
    pub fn toml(self, set: ScenarioSet) -> &'static str {
        use PaperScenario::*;
        use ScenarioSet::*;
        match (set, self) {
            (Paper, Exp1Q0) => include_str!("../../../scenarios/paper/exp1-q0.toml"),
            (Paper, Exp1Q0_2) => include_str!("../../../scenarios/paper/exp1-q0.2.toml"),
            (Paper, Exp1Q0_5) => include_str!("../../../scenarios/paper/exp1-q0.5.toml"),
            (Paper, Exp2Case1) => include_str!("../../../scenarios/paper/exp2-case1.toml"),
            (Paper, Exp2Case2) => include_str!("../../../scenarios/paper/exp2-case2.toml"),
            (Paper, Exp2Case3) => include_str!("../../../scenarios/paper/exp2-case3.toml"),
            (Repaired, Exp1Q0) => include_str!("../../../scenarios/repaired/exp1-q0.toml"),
            (Repaired, Exp1Q0_2) => include_str!("../../../scenarios/repaired/exp1-q0.2.toml"),
            (Repaired, Exp1Q0_5) => include_str!("../../../scenarios/repaired/exp1-q0.5.toml"),
            (Repaired, Exp2Case1) => include_str!("../../../scenarios/repaired/exp2-case1.toml"),
            (Repaired, Exp2Case2) => include_str!("../../../scenarios/repaired/exp2-case2.toml"),
            (Repaired, Exp2Case3) => include_str!("../../../scenarios/repaired/exp2-case3.toml"),
        }
    }

    /// The file, parsed and validated as `armctl run` would.
    pub fn load(self, set: ScenarioSet) -> armctl::Result<Scenario> {
        Scenario::from_toml_str(self.toml(set), &self.path(set))
    }
}

/// The resolved parameters of a scenario's FAFTPC controller; an error if
/// its controller is another kind (every scenario of the paper uses FAFTPC).
pub fn faftpc_parameters(scenario: &Scenario) -> armctl::Result<FaftpcParameters> {
    match &scenario.spec.controller {
        ControllerSection::Faftpc(section) => Ok(section.parameters.clone()),
        _ => Err(not_faftpc()),
    }
}

/// The error for a scenario whose controller is not FAFTPC where the paper's
/// design is asked for.
pub(crate) fn not_faftpc() -> armctl::Error {
    armctl::Error::invalid(
        "controller.kind",
        "not \"faftpc\"",
        "the paper's designs need kind = \"faftpc\"",
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_are_distinct_and_round_trip() {
        for s in PaperScenario::ALL {
            assert_eq!(PaperScenario::from_id(s.id()), Some(s));
        }
        assert_eq!(PaperScenario::from_id("exp1-q0.3"), None);
        let ids: std::collections::HashSet<_> = PaperScenario::ALL.iter().map(|s| s.id()).collect();
        assert_eq!(ids.len(), PaperScenario::ALL.len());
    }

    #[test]
    fn the_experiments_partition_all_scenarios() {
        let joined: Vec<_> = PaperScenario::EXPERIMENT_1
            .iter()
            .chain(&PaperScenario::EXPERIMENT_2)
            .copied()
            .collect();
        assert_eq!(joined, PaperScenario::ALL);
    }

    #[test]
    fn every_embedded_file_is_its_own_and_loads() {
        for set in [ScenarioSet::Paper, ScenarioSet::Repaired] {
            for s in PaperScenario::ALL {
                let scenario = s.load(set).unwrap();
                let design = if set == ScenarioSet::Paper {
                    "printed design"
                } else {
                    "repaired design"
                };
                let description = &scenario.spec.description;
                assert!(
                    description.ends_with(design),
                    "{}: {description}",
                    s.path(set)
                );
                faftpc_parameters(&scenario).unwrap();
            }
        }
    }
}
