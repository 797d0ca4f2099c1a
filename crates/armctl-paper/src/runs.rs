//! The reproduction's runs: which designs on which scenarios at which
//! periods, how each is built, and what happened to it.

use crate::ablation::Ablation;
use crate::scenarios::{not_faftpc, PaperScenario, ScenarioSet};
use armctl::control::faftpc::{ControlLaw, VelocitySource};
use armctl::joints::PerJoint;
use armctl::metrics::{first_breach, max_error_over_bound};
use armctl::performance::ErrorMode;
use armctl::scenario::{ControllerSection, Scenario};
use armctl::sim::{RunStatus, SimResult, Trace};
use rayon::prelude::*;

/// Which design a run uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Design {
    /// The printed law, scaled error, the paper's gains.
    Printed,
    /// The exact law with the barrier error.
    ExactBarrier,
    /// The repaired design (`scenarios/repaired/`).
    Repaired,
}

impl Design {
    /// The name in run ids.
    pub fn slug(self) -> &'static str {
        match self {
            Design::Printed => "printed",
            Design::ExactBarrier => "exact-barrier",
            Design::Repaired => "repaired",
        }
    }

    /// The scenario files the design starts from: the exact law with the
    /// barrier is a change of the printed design's files.
    pub fn scenario_set(self) -> ScenarioSet {
        match self {
            Design::Printed | Design::ExactBarrier => ScenarioSet::Paper,
            Design::Repaired => ScenarioSet::Repaired,
        }
    }
}

/// The periods of the study (s), finest first.
pub const STUDY_PERIODS: [f64; 3] = [1e-5, 1e-4, 1e-3];

/// The scenarios each ablation runs on: both Experiment 1 cases that test
/// the funnel and one Experiment 2 case.
pub const ABLATION_SCENARIOS: [PaperScenario; 3] = [
    PaperScenario::Exp1Q0_2,
    PaperScenario::Exp1Q0_5,
    PaperScenario::Exp2Case1,
];

/// A run has left the bounded regime once a joint moves faster than this
/// (rad/s), a tenth of the divergence rule's 1e3 rad/s, which (like a
/// controller signal blowing up) can come much later. The reference peaks
/// at 0.94 rad/s; the fastest run that completes its 20 s peaks at about
/// 57 rad/s (the fal-observer ablation on exp2-case1, which leaves the
/// funnel but completes; the report states the measured value).
pub const RUNAWAY_SPEED: f64 = armctl_report::compare::RUNAWAY_SPEED;

/// The first sample at which a joint is faster than [`RUNAWAY_SPEED`].
pub fn runaway_time(t: &Trace) -> Option<f64> {
    let n = t.joints();
    t.rows()
        .find(|x| (0..n).any(|i| x.v(i).abs() > RUNAWAY_SPEED))
        .map(|x| x.t())
}

/// The largest joint speed of a trace (rad/s).
pub fn peak_speed(t: &Trace) -> f64 {
    let n = t.joints();
    t.rows()
        .flat_map(|x| (0..n).map(move |i| x.v(i).abs()))
        .fold(0.0, f64::max)
}

/// "10 us", "0.1 ms", "1 ms": a period as the report and run ids write it.
pub fn period_label(p: f64) -> String {
    if p >= 1e-3 - 1e-12 {
        format!("{} ms", p * 1e3)
    } else {
        format!("{} us", (p * 1e6).round())
    }
}

/// One run of the reproduction.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSpec {
    /// Which paper scenario.
    pub scenario: PaperScenario,
    /// Which design.
    pub design: Design,
    /// Control period (s).
    pub period: f64,
    /// Whether the controller gets the true velocity (ablation).
    pub true_velocity: bool,
    /// For the repaired design: the change reverted.
    pub ablation: Option<Ablation>,
}

impl RunSpec {
    /// A directory-safe identifier.
    pub fn id(&self) -> String {
        format!(
            "{}{}-{}-{}/{}",
            self.design.slug(),
            self.ablation
                .map(|a| format!("-without-{}", a.slug()))
                .unwrap_or_default(),
            period_label(self.period).replace(' ', ""),
            if self.true_velocity {
                "truevel"
            } else {
                "observer"
            },
            self.scenario.id()
        )
    }

    /// The scenario of this run: the design's file with this run's period,
    /// velocity source and ablation.
    pub fn scenario(&self) -> armctl::Result<Scenario> {
        let set = self.design.scenario_set();
        let label = self.scenario.path(set);
        let mut spec = self.scenario.load(set)?.spec;
        spec.sim.control_period = self.period;
        // Finer periods are logged every 1 ms, so every run's CSV has the same rows.
        spec.sim.log_every = ((1e-3 / self.period).round() as usize).max(1);
        let ControllerSection::Faftpc(c) = &mut spec.controller else {
            return Err(not_faftpc());
        };
        if self.design == Design::ExactBarrier {
            c.parameters.law = ControlLaw::Exact;
            c.parameters.error_mode = ErrorMode::Barrier;
        }
        if self.true_velocity {
            c.parameters.velocity = VelocitySource::Measured;
            spec.sensor.velocity = true;
        }
        if let Some(ablation) = self.ablation {
            ablation.apply(c);
            if ablation.unlimited_actuator() {
                spec.actuator.torque_limit = Some(PerJoint::all(f64::INFINITY));
            }
        }
        Scenario::from_spec(spec, &format!("{label} [{}]", self.id()))
    }
}

/// Why a run did not happen.
#[derive(Debug, Clone, PartialEq)]
pub enum Rejection {
    /// The barrier error mode cannot start from an initial error outside the
    /// funnel (Experiment 2 starts outside it).
    OutsideFunnel {
        /// The first joint outside (0-based).
        joint: usize,
        /// Its initial error (rad).
        initial_error: f64,
        /// sigma(0) (rad).
        sigma0: f64,
    },
    /// Anything else, as the library states it.
    Other(String),
}

impl Rejection {
    /// Classifies the error a run met, by its structure.
    pub fn of(error: &armctl::Error) -> Self {
        match error {
            armctl::Error::OutsideFunnel {
                joint,
                initial_error,
                sigma0,
                ..
            } => Rejection::OutsideFunnel {
                joint: *joint,
                initial_error: *initial_error,
                sigma0: *sigma0,
            },
            armctl::Error::ScenarioValidation { cause, .. } => match Rejection::of(cause) {
                outside @ Rejection::OutsideFunnel { .. } => outside,
                // The outer message names the scenario; the cause alone does not.
                Rejection::Other(_) => Rejection::Other(error.to_string()),
            },
            other => Rejection::Other(other.to_string()),
        }
    }

    /// The report's one-line account ("rejected: ...").
    pub fn summary(&self) -> String {
        match self {
            Rejection::OutsideFunnel { .. } => "rejected: the initial error is outside the funnel, which the barrier mode cannot start from".into(),
            Rejection::Other(message) => format!("rejected: {message}"),
        }
    }
}

/// What happened to one run.
#[derive(Debug, Clone)]
pub enum Outcome {
    /// The scenario was rejected (e.g. outside the funnel for barrier mode).
    Rejected(Rejection),
    /// The run happened.
    Ran {
        /// The scenario that ran, resolved (what `scenario.toml` holds).
        scenario: Box<Scenario>,
        /// Its result.
        result: SimResult,
    },
}

/// A run and its outcome.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// What was run.
    pub spec: RunSpec,
    /// What happened.
    pub outcome: Outcome,
}

impl RunRecord {
    /// Runs one spec.
    pub fn run(spec: &RunSpec) -> Self {
        let ran = spec.scenario().and_then(|scenario| {
            let result = scenario.simulate()?;
            Ok((scenario, result))
        });
        let outcome = match ran {
            Ok((scenario, result)) => Outcome::Ran {
                scenario: Box::new(scenario),
                result,
            },
            Err(e) => Outcome::Rejected(Rejection::of(&e)),
        };
        RunRecord {
            spec: spec.clone(),
            outcome,
        }
    }

    /// The scenario that ran, if it did.
    pub fn scenario(&self) -> Option<&Scenario> {
        match &self.outcome {
            Outcome::Ran { scenario, .. } => Some(scenario),
            Outcome::Rejected(_) => None,
        }
    }

    /// The logged trace, if the run happened (up to divergence if it diverged).
    pub fn trace(&self) -> Option<&Trace> {
        match &self.outcome {
            Outcome::Ran { result, .. } => Some(&result.trace),
            Outcome::Rejected(_) => None,
        }
    }

    /// Whether the run simulated its whole duration.
    pub fn completed(&self) -> bool {
        matches!(&self.outcome, Outcome::Ran { result, .. } if result.completed())
    }

    /// "bounded", "left the funnel at t", "diverged at t" or "rejected".
    pub fn status(&self) -> String {
        match &self.outcome {
            Outcome::Rejected(_) => "rejected".into(),
            Outcome::Ran { result: r, .. } => match &r.status {
                RunStatus::Diverged { t, .. } => format!("diverged at {t:.3} s"),
                RunStatus::Completed => funnel(&r.trace).unwrap_or_else(|| "bounded".into()),
            },
        }
    }

    /// When the run stopped early (s), if it did.
    pub fn diverged_at(&self) -> Option<f64> {
        match &self.outcome {
            Outcome::Ran {
                result:
                    SimResult {
                        status: RunStatus::Diverged { t, .. },
                        ..
                    },
                ..
            } => Some(*t),
            _ => None,
        }
    }

    /// The first sample outside the funnel, for a run that started inside
    /// it (None: never outside, or started outside, or did not run).
    pub fn first_breach(&self) -> Option<f64> {
        self.trace().and_then(first_breach).filter(|&t| t > 0.0)
    }

    /// The first sample at which a joint ran away ([`runaway_time`]).
    pub fn runaway(&self) -> Option<f64> {
        self.trace().and_then(runaway_time)
    }

    /// The funnel and the divergence, each on its own: "bounded" (20 s
    /// inside the funnel), "left the funnel at 1.840 s; diverged at
    /// 7.168 s", "inside the funnel until it stopped; diverged at 0.609 s",
    /// "left the funnel at 1.895 s; completed 20 s", or the rejection.
    pub fn funnel_and_divergence(&self) -> String {
        match &self.outcome {
            Outcome::Rejected(rejection) => rejection.summary(),
            Outcome::Ran { result, .. } => {
                let end = match &result.status {
                    RunStatus::Completed => "completed 20 s".to_string(),
                    RunStatus::Diverged { t, .. } => format!("diverged at {t:.3} s"),
                };
                match funnel(&result.trace) {
                    Some(f) => format!("{f}; {end}"),
                    None if result.completed() => "bounded".into(),
                    None => format!("inside the funnel until it stopped; {end}"),
                }
            }
        }
    }

    /// The status, or for a rejected run why it was rejected.
    pub fn status_or_rejection(&self) -> String {
        match &self.outcome {
            Outcome::Rejected(rejection) => rejection.summary(),
            Outcome::Ran { .. } => self.status(),
        }
    }

    /// max abs(e)/sigma over the samples simulated; NaN if the run did not happen.
    pub fn max_error_over_bound(&self) -> f64 {
        self.trace().map(max_error_over_bound).unwrap_or(f64::NAN)
    }
}

/// How a trace stands against the funnel, None if every sample is inside:
/// "left the funnel at t" (first sample outside), or for a run that starts
/// outside "started outside the funnel, entered at t1, left at t2",
/// "..., inside from t1" or "..., never inside".
pub fn funnel(trace: &Trace) -> Option<String> {
    let outside = |x: &armctl::sim::TraceRow| (0..x.joints()).any(|i| x.error(i).abs() > x.sigma());
    match first_breach(trace)? {
        0.0 => Some(match trace.rows().skip(1).find(|x| !outside(x)) {
            Some(x) => match trace.rows().find(|y| y.t() > x.t() && outside(y)) {
                Some(y) => format!(
                    "started outside the funnel, entered at {:.3} s, left at {:.3} s",
                    x.t(),
                    y.t()
                ),
                None => format!("started outside the funnel, inside from {:.3} s", x.t()),
            },
            None => "started outside the funnel, never inside".into(),
        }),
        t => Some(format!("left the funnel at {t:.3} s")),
    }
}

/// Runs all specs in parallel; the order of the result is the order of `specs`.
pub fn run_all(specs: &[RunSpec]) -> Vec<RunRecord> {
    specs.par_iter().map(RunRecord::run).collect()
}

/// Every run of the reproduction.
pub fn all_specs() -> Vec<RunSpec> {
    let mut v = Vec::new();
    for &period in STUDY_PERIODS.iter().rev() {
        for true_velocity in [false, true] {
            for scenario in PaperScenario::ALL {
                v.push(RunSpec {
                    scenario,
                    design: Design::Printed,
                    period,
                    true_velocity,
                    ablation: None,
                });
            }
        }
    }
    for (period, true_velocity) in [(1e-3, false), (1e-5, false), (1e-3, true), (1e-5, true)] {
        for scenario in PaperScenario::ALL {
            v.push(RunSpec {
                scenario,
                design: Design::ExactBarrier,
                period,
                true_velocity,
                ablation: None,
            });
        }
    }
    for scenario in PaperScenario::ALL {
        v.push(RunSpec {
            scenario,
            design: Design::Repaired,
            period: 1e-3,
            true_velocity: false,
            ablation: None,
        });
    }
    for ablation in Ablation::ALL {
        // Without the torque limit every scenario runs: issue 14's goal is
        // Exp. 1 inside the funnel for all three q(0) with no limit, and
        // claim 4 as the paper states it (no limit) needs every Exp. 2 case.
        // So do the Exp. 2 cases with Eq. 27's surface in place of the
        // braking one: Exp. 2 is what the braking surface answers.
        let extra: &[PaperScenario] = match ablation {
            Ablation::NoTorqueLimit => &[
                PaperScenario::Exp1Q0,
                PaperScenario::Exp2Case2,
                PaperScenario::Exp2Case3,
            ],
            Ablation::SurfacePaper => &[PaperScenario::Exp2Case2, PaperScenario::Exp2Case3],
            _ => &[],
        };
        for &scenario in ABLATION_SCENARIOS.iter().chain(extra) {
            v.push(RunSpec {
                scenario,
                design: Design::Repaired,
                period: 1e-3,
                true_velocity: false,
                ablation: Some(ablation),
            });
        }
    }
    v
}

/// The run with `ablation` (of the repaired design) on `scenario`, if it is in `runs`.
pub fn find_ablated(
    runs: &[RunRecord],
    ablation: Ablation,
    scenario: PaperScenario,
) -> Option<&RunRecord> {
    runs.iter()
        .find(|r| r.spec.ablation == Some(ablation) && r.spec.scenario == scenario)
}

/// The un-ablated run of `design` at `period` on `scenario`, if it is in `runs`.
pub fn find(
    runs: &[RunRecord],
    design: Design,
    period: f64,
    true_velocity: bool,
    scenario: PaperScenario,
) -> Option<&RunRecord> {
    runs.iter().find(|r| {
        r.spec.ablation.is_none()
            && r.spec.design == design
            && (r.spec.period - period).abs() < 1e-12
            && r.spec.true_velocity == true_velocity
            && r.spec.scenario == scenario
    })
}

/// The coarsest studied period at which every run of the printed design
/// (positions only) completes, and whether there is one; the finest period
/// if none does.
pub fn coarsest_bounded_period(runs: &[RunRecord]) -> (f64, bool) {
    for &p in STUDY_PERIODS.iter().rev() {
        if PaperScenario::ALL.iter().all(|&scenario| {
            find(runs, Design::Printed, p, false, scenario)
                .map(|r| r.completed())
                .unwrap_or(false)
        }) {
            return (p, true);
        }
    }
    (STUDY_PERIODS[0], false)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn period_labels() {
        assert_eq!(period_label(1e-3), "1 ms");
        assert_eq!(period_label(1e-4), "100 us");
        assert_eq!(period_label(1e-5), "10 us");
    }

    #[test]
    fn run_ids_name_design_ablation_period_velocity_and_scenario() {
        let spec = RunSpec {
            scenario: PaperScenario::Exp1Q0_5,
            design: Design::Repaired,
            period: 1e-3,
            true_velocity: false,
            ablation: Some(Ablation::LimitClamp),
        };
        assert_eq!(
            spec.id(),
            "repaired-without-limit-clamp-1ms-observer/exp1-q0.5"
        );
        let spec = RunSpec {
            design: Design::Printed,
            period: 1e-5,
            true_velocity: true,
            ablation: None,
            ..spec
        };
        assert_eq!(spec.id(), "printed-10us-truevel/exp1-q0.5");
    }

    #[test]
    fn every_run_is_distinct() {
        let specs = all_specs();
        let ids: std::collections::HashSet<_> = specs.iter().map(RunSpec::id).collect();
        assert_eq!(ids.len(), specs.len());
        // 98 before the braking-surface ablation (exp1-q0.2, exp1-q0.5 and the
        // three Exp. 2 cases) and the three LuGre-observer ablations; 113
        // with exp1-q0 without the torque limit.
        assert_eq!(specs.len(), 113);
    }

    #[test]
    fn another_error_keeps_its_message() {
        let e = armctl::Error::invalid("sim.rtol", 1.0, "must be in [1e-13, 0.1]");
        assert_eq!(Rejection::of(&e), Rejection::Other(e.to_string()));
        assert_eq!(Rejection::of(&e).summary(), format!("rejected: {e}"));
    }
}
