//! `armctl compare`: one scenario, several controllers, the same sensor,
//! actuator and noise seed; metrics side by side.

use crate::column;
use crate::output::{Manifest, OutputDir};
use crate::plot::{Figure, Panel, Series, PALETTE};
use crate::{Error, Result};
use armctl::control::baselines::home_joint_inertias;
use armctl::control::baselines::VelocityChoice;
use armctl::control::faftpc::{
    ControlLaw, FaftpcParameters, FrictionLearning, InertiaGain, TorqueLimit, VelocitySource,
};
use armctl::control::{AfsmcGains, CtcGains, PdGains, PidGains, SmcGains};
use armctl::input::fixed;
use armctl::joints::PerJoint;
use armctl::metrics::{MetricSettings, Metrics};
use armctl::performance::ErrorMode;
use armctl::plant::{JointSpace, SerialChain};
use armctl::scenario::{ControllerSection, FaftpcPreset, FaftpcSection, Scenario, ScenarioArm};
use armctl::sim::{RunStatus, SimResult};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// Every controller `compare` knows, in its default order.
pub const ALL_CONTROLLERS: [&str; 10] = [
    "pd",
    "pid",
    "ctc",
    "smc",
    "afsmc",
    "ftsm",
    "faftpc-truevel",
    "faftpc",
    "faftpc-exact",
    "faftpc-repaired",
];

/// What each controller is, for the output.
pub fn describe(name: &str) -> &'static str {
    match name {
        "pd" => "PD + gravity, fair gains (docs/METRICS.md)",
        "pid" => "PID + gravity, conditional-integration anti-windup",
        "ctc" => "computed torque on the nominal model, no friction compensation",
        "smc" => "classical sliding mode, boundary layer 0.05 rad/s, K = 2 N m",
        "afsmc" => "textbook adaptive fuzzy sliding mode (NOTES' ancestor controller)",
        "ftsm" => "the repaired design without its friction estimate (ablation; F_hat = 0)",
        "faftpc-truevel" => "printed design fed the true velocity (ablation)",
        "faftpc" => "printed design (paper law, scaled error, fal observer)",
        "faftpc-exact" => "exact law, barrier error, otherwise printed",
        "faftpc-repaired" => "the repaired design",
        _ => "",
    }
}

/// The scenario for one controller of the comparison: the base scenario
/// with its `[controller]` replaced. Baselines take the sensor's velocity if
/// it has one, else the backward difference of the measured position, all
/// the same way.
pub fn scenario_for(base: &Scenario, name: &str) -> Result<Scenario> {
    let mut spec = base.spec.clone();
    let vel = if spec.sensor.velocity {
        VelocityChoice::Measured
    } else {
        VelocityChoice::Difference
    };
    // Baselines know the actuator's limit (for anti-windup and honesty).
    let limit = spec
        .actuator
        .torque_limit
        .clone()
        .unwrap_or(PerJoint::all(f64::INFINITY));
    let faftpc = FaftpcSection::from_preset;
    spec.controller = match name {
        "pd" => ControllerSection::Pd(PdGains {
            velocity: vel,
            ..Default::default()
        }),
        "pid" => ControllerSection::Pid(PidGains {
            velocity: vel,
            torque_limit: limit.clone(),
            ..Default::default()
        }),
        "ctc" => ControllerSection::Ctc(CtcGains {
            velocity: vel,
            torque_limit: limit.clone(),
            ..Default::default()
        }),
        "smc" => ControllerSection::Smc(SmcGains {
            velocity: vel,
            torque_limit: limit.clone(),
            ..Default::default()
        }),
        "afsmc" => ControllerSection::Afsmc(AfsmcGains {
            velocity: vel,
            torque_limit: limit.clone(),
            ..Default::default()
        }),
        "ftsm" => {
            // The repaired design with no friction estimate at all (F_hat =
            // 0): its preset's estimate is the LuGre observer with the fuzzy
            // weights untrained, so holding the weights at zero alone would
            // leave ftsm the same controller as faftpc-repaired.
            let mut c = faftpc(FaftpcPreset::Repaired);
            c.parameters.friction_learning = FrictionLearning::Sliding { rate: 0.0 };
            ControllerSection::Faftpc(Box::new(c))
        }
        "faftpc-truevel" => {
            spec.sensor.velocity = true;
            let mut c = faftpc(FaftpcPreset::Paper);
            c.parameters.velocity = VelocitySource::Measured;
            ControllerSection::Faftpc(Box::new(c))
        }
        "faftpc" => ControllerSection::Faftpc(Box::new(faftpc(FaftpcPreset::Paper))),
        "faftpc-exact" => {
            let mut c = faftpc(FaftpcPreset::Paper);
            c.parameters.law = ControlLaw::Exact;
            c.parameters.error_mode = ErrorMode::Barrier;
            ControllerSection::Faftpc(Box::new(c))
        }
        "faftpc-repaired" => ControllerSection::Faftpc(Box::new(faftpc(FaftpcPreset::Repaired))),
        other => {
            return Err(Error::invalid(
                "--controllers",
                other,
                format!("known controllers: {}", ALL_CONTROLLERS.join(", ")),
            ))
        }
    };
    if let (ControllerSection::Faftpc(c), ScenarioArm::Chain(chain)) =
        (&mut spec.controller, base.arm()?)
    {
        if chain.joint_count() != 2 {
            adapt_to_arm(&mut c.parameters, &chain, &spec.actuator.torque_limit);
        }
    }
    Ok(Scenario::from_spec(
        spec,
        &format!("{} [{name}]", base.source),
    )?)
}

/// What [`scenario_for`] changes in a FAFTPC preset on an arm of other
/// than two joints: P = diag(5, 7) becomes diag(m_i), the home joint
/// inertias the PD gains use ([`home_joint_inertias`]), and the
/// controller's torque limit becomes the actuator's (the presets' (150, 75)
/// N m is the two-link arm's).
pub const ARM_ADAPTATION: &str = "On this arm the FAFTPC variants take P = diag(m_i), the home joint inertias the PD and PID gains are scaled by, where the printed design has the two-link arm's diag(5, 7), and their own torque limit is the actuator's.";

fn adapt_to_arm(p: &mut FaftpcParameters, chain: &SerialChain, actuator: &Option<PerJoint>) {
    if let InertiaGain::Diagonal { p: diagonal } = &mut p.inertia {
        *diagonal = PerJoint::each(home_joint_inertias(chain).as_slice().to_vec());
    }
    if let TorqueLimit::Clamp { limit } | TorqueLimit::ScaleFeedback { limit } = &mut p.torque_limit
    {
        *limit = actuator.clone().unwrap_or(PerJoint::all(f64::INFINITY));
    }
}

/// One row of the comparison.
#[derive(Debug, Clone)]
pub struct Entry {
    /// Controller name.
    pub name: String,
    /// Where its velocity came from.
    pub velocity: String,
    /// "completed", "diverged at t s: ..." or "rejected: ...".
    pub status: String,
    /// The run (None if rejected).
    pub result: Option<SimResult>,
    /// Its metrics (None if rejected).
    pub metrics: Option<Metrics>,
}

/// The comparison.
#[derive(Debug, Clone)]
pub struct Comparison {
    /// One entry per controller, in the order asked.
    pub entries: Vec<Entry>,
    /// The Markdown text.
    pub markdown: String,
    /// What was written (`manifest.json`).
    pub manifest: Manifest,
}

/// The files `armctl compare` writes into its directory (beside the
/// manifest), whichever controllers it is given.
pub fn compare_files() -> Vec<String> {
    let mut files: Vec<String> = [
        "comparison.csv",
        "comparison.md",
        "errors.svg",
        "errors.png",
        "torques.svg",
        "torques.png",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    files.extend(
        ALL_CONTROLLERS
            .iter()
            .map(|n| format!("runs/{n}/trajectory.csv")),
    );
    files
}

fn velocity_label(name: &str, sensor_velocity: bool) -> String {
    match name {
        "faftpc-truevel" => "true velocity (ablation)".into(),
        "faftpc" | "faftpc-exact" => "its own ASMO (fal form, Eq. 15)".into(),
        "faftpc-repaired" | "ftsm" => {
            "its own extended-state observer (docs/MODEL.md section 9b)".into()
        }
        _ if sensor_velocity => "measured velocity (sensor)".into(),
        _ => "backward difference of the measured position".into(),
    }
}

/// The runs of a comparison without writing anything: `names` checked as
/// [`compare`] checks them (at least one, each once, each one of
/// [`ALL_CONTROLLERS`]; else a bad-input error naming `--controllers`),
/// then one [`Entry`] per name, in that order, run in parallel; the
/// controllers `tuned` has values for take them (`armctl compare --tuned
/// DIR`, [`crate::tune::TunedGains`]). [`compare_with`] writes exactly these
/// entries; the Python package returns them.
pub fn run_entries(
    base: &Scenario,
    names: &[String],
    tuned: Option<&crate::tune::TunedGains>,
) -> Result<Vec<Entry>> {
    if names.is_empty() {
        return Err(Error::invalid(
            "--controllers",
            "",
            "needs at least one controller",
        ));
    }
    // `pd,` and `pd,,ctc` hold an empty name: a typo, not a controller.
    if names.iter().any(|n| n.trim().is_empty()) {
        return Err(Error::invalid(
            "--controllers",
            format!("{:?}", names.join(",")),
            format!(
                "an empty name in the list; give comma-separated names without empty ones (known controllers: {})",
                ALL_CONTROLLERS.join(", ")
            ),
        ));
    }
    // A name given twice would be two identical rows.
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(Error::invalid(
                "--controllers",
                names.join(","),
                format!(
                    "lists `{}` twice; name each controller once",
                    armctl::input::echo(n)
                ),
            ));
        }
    }
    // Unknown names are input errors, not rows.
    if let Some(bad) = names
        .iter()
        .find(|n| !ALL_CONTROLLERS.contains(&n.as_str()))
    {
        return Err(Error::invalid(
            "--controllers",
            bad,
            format!("known controllers: {}", ALL_CONTROLLERS.join(", ")),
        ));
    }
    // Tuned gains of another arm are an input error, not rejected rows.
    if let Some(t) = tuned {
        t.check_arm(base)?;
    }
    let settings = MetricSettings::default();
    // A tuned value the scenario refuses is an input error of the tuned
    // directory (armctl tune writes only values its runs accepted), not a
    // rejected row; a controller the compared scenario does not fit is one.
    let scenarios: Vec<Result<Scenario>> = names
        .iter()
        .map(|name| match scenario_for(base, name) {
            Ok(s) => crate::tune::with_tuned(tuned, name, s).map(Ok),
            Err(e) => Ok(Err(e)),
        })
        .collect::<Result<_>>()?;
    let entries: Vec<Entry> = names
        .par_iter()
        .zip(scenarios)
        .map(|(name, scenario)| {
            let velocity = velocity_label(name, base.spec.sensor.velocity);
            match scenario.and_then(|s| Ok(s.simulate()?)) {
                Ok(r) => {
                    let status = match &r.status {
                        RunStatus::Completed => "completed".to_string(),
                        RunStatus::Diverged { t, reason } => {
                            format!("diverged at {t:.3} s: {reason}")
                        }
                    };
                    let metrics = Metrics::of(&r.trace, r.completed(), &settings);
                    Entry {
                        name: name.clone(),
                        velocity,
                        status,
                        result: Some(r),
                        metrics: Some(metrics),
                    }
                }
                Err(e) => Entry {
                    name: name.clone(),
                    velocity,
                    status: format!("rejected: {e}"),
                    result: None,
                    metrics: None,
                },
            }
        })
        .collect();
    Ok(entries)
}

/// Runs the comparison and writes `comparison.csv`, `comparison.md`,
/// `errors.svg/png`, `torques.svg/png` and each run's trajectory into `out`,
/// then its manifest ([`OutputDir`]; `inputs`, the files the scenario came
/// from, are never overwritten).
pub fn compare(
    base: &Scenario,
    names: &[String],
    out: &Path,
    inputs: &[&Path],
) -> Result<Comparison> {
    compare_with(base, names, out, inputs, None)
}

/// [`compare`], the controllers `tuned` has values for taking them
/// (`armctl compare --tuned DIR`, [`crate::tune::TunedGains`]).
pub fn compare_with(
    base: &Scenario,
    names: &[String],
    out: &Path,
    inputs: &[&Path],
    tuned: Option<&crate::tune::TunedGains>,
) -> Result<Comparison> {
    let entries = run_entries(base, names, tuned)?;
    let columns: Vec<String> = Metrics::column_names(base.joints());
    // CSV.
    let mut csv = String::from("controller,velocity,status");
    for c in &columns {
        csv.push(',');
        csv.push_str(c);
    }
    csv.push('\n');
    for e in &entries {
        let _ = write!(
            csv,
            "{},\"{}\",\"{}\"",
            e.name,
            e.velocity,
            e.status.replace('"', "'")
        );
        match &e.metrics {
            Some(m) => {
                for (_, v) in m.columns() {
                    let _ = write!(csv, ",{v:?}");
                }
            }
            None => {
                for _ in &columns {
                    csv.push_str(",NaN");
                }
            }
        }
        csv.push('\n');
    }
    let dir = OutputDir::begin(out, "compare", &compare_files(), inputs)?;
    dir.write("comparison.csv", csv.as_bytes())?;
    for e in &entries {
        if let Some(r) = &e.result {
            let mut buf = Vec::new();
            r.trace.write_csv(&mut buf).map_err(|err| Error::Io {
                path: out.display().to_string(),
                source: err,
            })?;
            dir.write(&format!("runs/{}/trajectory.csv", e.name), &buf)?;
        }
    }
    let markdown = crate::tune::note_tuned(render(base, &entries, &columns, tuned), tuned);
    dir.write("comparison.md", markdown.as_bytes())?;
    write_overlays(&entries, &dir)?;
    let manifest = dir.finish()?;
    Ok(Comparison {
        entries,
        markdown,
        manifest,
    })
}

/// The metrics where smaller is better (all but t_end, which is reported).
fn lower_is_better(col: &str) -> bool {
    col != "t_end"
}

/// A column of the summary table: a metric over all joints.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Summary {
    /// max over joints of a per-joint metric.
    Worst(&'static str),
    /// sqrt(mean over joints of the square) of a per-joint metric.
    RmsOver(&'static str),
    /// sum over joints of a per-joint metric.
    Sum(&'static str),
    /// A metric of the whole arm.
    Whole(&'static str),
}

/// The summary table's columns, in order.
const SUMMARY: [Summary; 12] = [
    Summary::RmsOver("rms"),
    Summary::Worst("rms"),
    Summary::Worst("max_error_after_transient"),
    Summary::Worst("settling_time"),
    Summary::Worst("peak_torque"),
    Summary::Sum("control_energy"),
    Summary::Sum("torque_variation"),
    Summary::Worst("friction_estimate_rms"),
    Summary::Worst("velocity_estimate_rms"),
    Summary::Whole("time_outside_bound"),
    Summary::Whole("worst_bound_ratio"),
    Summary::Whole("t_end"),
];

/// The metrics with one value per joint, in the order of
/// [`Metrics::columns`] (each gets a per-joint table).
const PER_JOINT: [&str; 12] = [
    "rms",
    "iae",
    "ise",
    "itae",
    "max_error_after_transient",
    "settling_time",
    "control_energy",
    "peak_torque",
    "torque_variation",
    "torque_ripple",
    "friction_estimate_rms",
    "velocity_estimate_rms",
];

impl Summary {
    fn header(self) -> String {
        match self {
            Summary::Worst(m) => format!("{m} (worst joint)"),
            Summary::RmsOver(m) => format!("{m} (RMS over joints)"),
            Summary::Sum(m) => format!("{m} (sum over joints)"),
            Summary::Whole(m) => m.to_string(),
        }
    }

    fn metric(self) -> &'static str {
        match self {
            Summary::Worst(m) | Summary::RmsOver(m) | Summary::Sum(m) | Summary::Whole(m) => m,
        }
    }

    fn value(self, e: &Entry, joints: usize) -> f64 {
        let per = |m: &str| {
            (1..=joints)
                .map(|i| value(e, &format!("{m}{i}")))
                .collect::<Vec<_>>()
        };
        match self {
            // NaN (no such signal) on any joint makes the whole NaN.
            Summary::Worst(m) => per(m).into_iter().fold(f64::NEG_INFINITY, |a, v| {
                if v.is_nan() || a.is_nan() {
                    f64::NAN
                } else {
                    a.max(v)
                }
            }),
            Summary::RmsOver(m) => {
                let v = per(m);
                (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
            }
            Summary::Sum(m) => per(m).iter().sum(),
            Summary::Whole(m) => value(e, m),
        }
    }
}

/// Whether the controller's friction estimate of joint `i` (0-based) is
/// identically zero or absent over the run: such an estimator is no
/// competitor on the friction estimate (its score is RMS(F) itself).
fn no_friction_estimate(e: &Entry, i: usize) -> bool {
    e.result.as_ref().is_none_or(|r| {
        r.trace
            .rows()
            .all(|x| !x.friction_est(i).is_finite() || x.friction_est(i) == 0.0)
    })
}

/// Whether `e` competes on `metric` of the joints `joints` (0-based): it
/// completed its run (no divergence, of the plant or of a controller
/// signal), and for the friction estimate it has one that is not zero.
fn competes(e: &Entry, metric: &str, joints: &[usize]) -> bool {
    let completed = e.metrics.as_ref().is_some_and(|m| m.completed);
    completed
        && (metric != "friction_estimate_rms"
            || joints.iter().all(|&i| !no_friction_estimate(e, i)))
        && (metric != "velocity_estimate_rms"
            || joints.iter().all(|&i| !velocity_is_measured(e, i)))
}

/// Whether the velocity the controller reports for joint `i` is the true
/// one (velocity_estimate_rms exactly 0, as faftpc-truevel's): no
/// competitor on the velocity estimate.
fn velocity_is_measured(e: &Entry, i: usize) -> bool {
    value(e, &format!("velocity_estimate_rms{}", i + 1)) == 0.0
}

/// max_i abs(e_i(0))/sigma(0): the worst bound ratio at the first sample,
/// with the one funnel every controller is scored against (docs/METRICS.md:
/// "same sigma"), `sigma0` its value at t = 0.
fn initial_bound_ratio(e: &Entry, sigma0: f64) -> f64 {
    e.result
        .as_ref()
        .and_then(|r| r.trace.rows().next())
        .map(|x| {
            (0..x.joints())
                .map(|i| x.error(i).abs() / sigma0)
                .fold(f64::NAN, f64::max)
        })
        .unwrap_or(f64::NAN)
}

/// sigma(0) of the funnel the metrics score every controller against
/// ([`MetricSettings::bound`]).
fn initial_sigma() -> f64 {
    armctl::performance::PerformanceFunction::new(MetricSettings::default().bound)
        .map(|f| f.at(0.0).value)
        .unwrap_or(f64::NAN)
}

/// Two values tie when they agree to 1e-9 relative (or are both zero).
fn ties(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// The winner of one column: the entry whose value alone is the smallest
/// among the competitors. `Tie` lists those that share the smallest value
/// (no win), and whether that value is each one's value at t = 0.
#[derive(Debug, Clone, PartialEq)]
pub enum Best {
    /// One entry (index) is strictly best.
    Unique(usize),
    /// Several share the best value: no one wins.
    Tie {
        /// Their indices.
        entries: Vec<usize>,
        /// Whether the shared value is the one every tied entry had at t = 0.
        at_start: bool,
    },
    /// No competitor has a finite value.
    None,
}

/// The best entry of a column (see [`Best`]): `values[k]` is entry k's
/// value, `eligible[k]` whether it competes, `start[k]` its value at t = 0
/// where that decides the metric (NaN otherwise).
pub fn best_of(values: &[f64], eligible: &[bool], start: &[f64]) -> Best {
    let candidates: Vec<usize> = (0..values.len())
        .filter(|&k| eligible[k] && values[k].is_finite())
        .collect();
    let Some(min) = candidates.iter().map(|&k| values[k]).min_by(f64::total_cmp) else {
        return Best::None;
    };
    let tied: Vec<usize> = candidates
        .into_iter()
        .filter(|&k| ties(values[k], min))
        .collect();
    if tied.len() == 1 {
        return Best::Unique(tied[0]);
    }
    let at_start = tied.iter().all(|&k| ties(start[k], values[k]));
    Best::Tie {
        entries: tied,
        at_start,
    }
}

/// A column of a table: its header, each entry's value, whether each
/// entry competes on it, and each entry's value at t = 0 where that
/// decides the metric (NaN otherwise).
type Column = (String, Vec<f64>, Vec<bool>, Vec<f64>);

/// One table: a row per entry, a column per (header, values, eligible,
/// start value) with the unique best in bold.
fn table(r: &mut String, entries: &[Entry], cols: &[Column]) {
    let _ = writeln!(
        r,
        "| controller | {} |",
        cols.iter()
            .map(|c| c.0.as_str())
            .collect::<Vec<_>>()
            .join(" | ")
    );
    let _ = writeln!(r, "|---|{}", "---|".repeat(cols.len()));
    let bests: Vec<Best> = cols
        .iter()
        .map(|c| {
            if lower_is_better(&c.0) {
                best_of(&c.1, &c.2, &c.3)
            } else {
                Best::None
            }
        })
        .collect();
    for (k, e) in entries.iter().enumerate() {
        let _ = write!(r, "| {} |", e.name);
        for (c, best) in cols.iter().zip(&bests) {
            let v = c.1[k];
            let cell = if v.is_nan() || e.metrics.is_none() {
                "-".to_string()
            } else {
                format!("{v:.3e}")
            };
            if *best == Best::Unique(k) {
                let _ = write!(r, " **{cell}** |");
            } else {
                let _ = write!(r, " {cell} |");
            }
        }
        let _ = writeln!(r);
    }
}

/// The "what" of a controller in a comparison: [`describe`], or for one
/// with tuned values its design and those values (the rule's gains that
/// [`describe`] names are not the ones it runs).
fn what(name: &str, tuned: Option<&crate::tune::TunedGains>) -> String {
    let Some(kv) = tuned.and_then(|t| t.values(name)) else {
        return describe(name).to_string();
    };
    let design = match name {
        "pd" => "PD + gravity",
        "smc" => "classical sliding mode",
        other => describe(other),
    };
    format!(
        "{design}; tuned values (armctl tune): {}",
        kv.iter()
            .map(|(k, v)| format!("{} = {}", armctl::input::echo(k), armctl::input::number(*v)))
            .collect::<Vec<_>>()
            .join(", ")
    )
}

fn render(
    base: &Scenario,
    entries: &[Entry],
    _columns: &[String],
    tuned: Option<&crate::tune::TunedGains>,
) -> String {
    let joints = base.joints();
    let mut r = String::new();
    let _ = writeln!(r, "# Comparison on `{}`\n", base.source);
    let _ = writeln!(
        r,
        "Every controller runs the same scenario: the same plant and friction, the same sensor ({}), the same actuator (torque limit {:?} N m), the same reference and the same noise seed ({}), at a {} s control period. Metrics are defined in `docs/METRICS.md`; the transient window is the first 2 s. A run diverged when the plant did (a joint faster than sim.max_speed, the integrator failing) or a signal of the controller blew up (a torque or friction estimate beyond 1e6 N m, a velocity estimate beyond sim.max_speed, or any of them non-finite; docs/MODEL.md section 3); its metrics cover the samples up to divergence and it is not ranked. Best value per column in **bold**: only where one controller alone has it, among the runs that completed; on the friction estimate only controllers with an estimate that is not identically zero compete, on the velocity estimate only those whose velocity is not the true one. A tie is no win.\n",
        if base.spec.sensor.velocity { "positions and velocities" } else { "positions only" },
        base.spec
            .actuator
            .torque_limit
            .as_ref()
            .map_or(&[f64::INFINITY][..], |l| l.values()),
        base.spec.seed,
        base.spec.sim.control_period
    );
    if joints != 2 {
        let _ = writeln!(r, "{ARM_ADAPTATION}\n");
    }
    let limit = actuator_limit(base);
    let transient = MetricSettings::default().transient;
    let _ = writeln!(
        r,
        "| controller | what | velocity | status | samples at the torque limit after {transient} s |"
    );
    let _ = writeln!(r, "|---|---|---|---|---|");
    for e in entries {
        let short = e.status.split(": ").next().unwrap_or(&e.status);
        let at_limit = match (&limit, &e.result) {
            (Some(l), Some(res)) => match limit_fraction(&res.trace, l, transient) {
                f if f.is_nan() => "- (stopped before)".to_string(),
                f => format!("{:.1} %", 100.0 * f),
            },
            _ => "-".to_string(),
        };
        let _ = writeln!(
            r,
            "| {} | {} | {} | {short} | {at_limit} |",
            e.name,
            what(&e.name, tuned),
            e.velocity
        );
    }
    let all: Vec<usize> = (0..joints).collect();
    let nan = vec![f64::NAN; entries.len()];
    let sigma0 = initial_sigma();
    let start: Vec<f64> = entries
        .iter()
        .map(|e| initial_bound_ratio(e, sigma0))
        .collect();
    let summary: Vec<Column> = SUMMARY
        .iter()
        .map(|s| {
            (
                s.header(),
                entries.iter().map(|e| s.value(e, joints)).collect(),
                entries
                    .iter()
                    .map(|e| competes(e, s.metric(), &all))
                    .collect(),
                if s.metric() == "worst_bound_ratio" {
                    start.clone()
                } else {
                    nan.clone()
                },
            )
        })
        .collect();
    let _ = writeln!(r, "\n## Summary over the {joints} joints\n");
    table(&mut r, entries, &summary);
    let _ = writeln!(r, "\n## Per joint\n");
    for m in PER_JOINT {
        let cols: Vec<Column> = (0..joints)
            .map(|i| {
                (
                    format!("joint {}", i + 1),
                    entries
                        .iter()
                        .map(|e| value(e, &format!("{m}{}", i + 1)))
                        .collect(),
                    entries.iter().map(|e| competes(e, m, &[i])).collect(),
                    nan.clone(),
                )
            })
            .collect();
        let _ = writeln!(r, "`{m}`\n");
        table(&mut r, entries, &cols);
        let _ = writeln!(r);
    }
    let _ = writeln!(r, "## Reading\n");
    let unlimited = base
        .spec
        .actuator
        .torque_limit
        .as_ref()
        .is_none_or(|l| l.values().iter().all(|l| l.is_infinite()));
    let tuned_names: Vec<&str> = tuned.map(|t| t.names()).unwrap_or_default();
    let _ = writeln!(
        r,
        "{}",
        reading(entries, &summary, unlimited, joints, &tuned_names)
    );
    if let Some(l) = &limit {
        let bang: Vec<String> = entries
            .iter()
            .filter(|e| e.metrics.as_ref().is_some_and(|m| m.completed))
            .filter_map(|e| {
                let f = limit_fraction(&e.result.as_ref()?.trace, l, transient);
                (f >= BANG_BANG_FRACTION).then(|| format!("{} ({:.0} %)", e.name, 100.0 * f))
            })
            .collect();
        if !bang.is_empty() {
            let _ = writeln!(
                r,
                "\nCompleted, but at the torque limit in at least {:.0} % of the samples after the {transient} s transient (bang-bang: the limit, not the law, sets the torque; their error and energy columns measure a saturated loop): {}.",
                100.0 * BANG_BANG_FRACTION,
                bang.join(", ")
            );
        }
    }
    r
}

/// The sentence on the repaired design's ranking over the summary's
/// columns (`names[k]` is entry k's controller, `rep` the repaired one's
/// index): where it alone is best, tied, beaten, and where no competitor
/// is left (every other entry ineligible or without a finite value), which
/// is no win.
fn ranking_sentence(summary: &[Column], names: &[&str], rep: usize) -> String {
    let mut wins = Vec::new();
    let mut tied = Vec::new();
    let mut losses = Vec::new();
    let mut alone = Vec::new();
    for (header, values, eligible, start) in summary.iter().filter(|c| lower_is_better(&c.0)) {
        if !eligible[rep] || !values[rep].is_finite() {
            continue;
        }
        match best_of(values, eligible, start) {
            Best::Unique(k) if k == rep && is_alone(values, eligible, rep) => {
                alone.push(if header.starts_with("friction_estimate") {
                    format!("{header} (the only controller with a working friction estimate: the others' are identically zero or absent, or they diverged)")
                } else {
                    format!("{header} (the only controller with a value among the runs that completed)")
                })
            }
            Best::Unique(k) if k == rep => wins.push(header.clone()),
            Best::Unique(k) => losses.push(format!("{header} (best {})", names[k])),
            Best::Tie {
                entries: ks,
                at_start,
            } if ks.contains(&rep) => {
                let others: Vec<&str> = ks
                    .iter()
                    .filter(|&&k| k != rep)
                    .map(|&k| names[k])
                    .collect();
                tied.push(format!(
                    "{header} (with {}{})",
                    others.join(", "),
                    if at_start { "; the value at t = 0" } else { "" }
                ));
            }
            Best::Tie { entries: ks, .. } => losses.push(format!(
                "{header} (best {})",
                ks.iter()
                    .map(|&k| names[k])
                    .collect::<Vec<_>>()
                    .join(" and ")
            )),
            Best::None => {}
        }
    }
    let uncontested_sentence = if alone.is_empty() {
        String::new()
    } else {
        format!(
            " No competitor is left, so no ranking, on: {}.",
            alone.join(", ")
        )
    };
    format!(
        "The paper's controller in its repaired form, on the summary's columns, is alone best on: {}. Tied (no win) on: {}. Beaten on: {}.",
        if wins.is_empty() { "nothing".into() } else { wins.join(", ") },
        if tied.is_empty() { "nothing".into() } else { tied.join(", ") },
        if losses.is_empty() { "nothing".into() } else { losses.join(", ") }
    ) + &uncontested_sentence
}

/// Whether entry `k` is the only one competing on a column with a finite value.
fn is_alone(values: &[f64], eligible: &[bool], k: usize) -> bool {
    (0..values.len()).all(|j| j == k || !eligible[j] || !values[j].is_finite())
}

/// The actuator's torque limit per joint, None without a finite one.
pub fn actuator_limit(base: &Scenario) -> Option<Vec<f64>> {
    let limit = base.spec.actuator.torque_limit.as_ref()?;
    let values = limit
        .resolve_vec(base.joints(), "actuator.torque_limit")
        .ok()?;
    values.iter().any(|l| l.is_finite()).then_some(values)
}

/// A run at least this often at the torque limit after the transient is
/// called bang-bang in the reading, whatever its status.
pub const BANG_BANG_FRACTION: f64 = 0.1;

/// The fraction of the samples from `from` (s) on at which some joint's
/// torque is at its limit (abs(tau_i) >= limit_i (1 - 1e-9)); NaN if there
/// is no such sample.
pub fn limit_fraction(t: &armctl::sim::Trace, limit: &[f64], from: f64) -> f64 {
    let n = t.joints().min(limit.len());
    let (mut at, mut all) = (0usize, 0usize);
    for x in t.rows().filter(|x| x.t() >= from) {
        all += 1;
        if (0..n).any(|i| x.tau(i).abs() >= limit[i] * (1.0 - 1e-9)) {
            at += 1;
        }
    }
    if all == 0 {
        f64::NAN
    } else {
        at as f64 / all as f64
    }
}

fn value(e: &Entry, col: &str) -> f64 {
    e.metrics
        .as_ref()
        .and_then(|m| {
            m.columns()
                .into_iter()
                .find(|(n, _)| n == col)
                .map(|(_, v)| v)
        })
        .unwrap_or(f64::NAN)
}

/// `tuned`: the controllers running tuned values (`--tuned`), not their rule's.
fn reading(
    entries: &[Entry],
    summary: &[Column],
    unlimited: bool,
    joints: usize,
    tuned: &[&str],
) -> String {
    let done: Vec<&Entry> = entries
        .iter()
        .filter(|e| e.metrics.as_ref().map(|m| m.completed).unwrap_or(false))
        .collect();
    let failed: Vec<&Entry> = entries
        .iter()
        .filter(|e| !e.metrics.as_ref().map(|m| m.completed).unwrap_or(false))
        .collect();
    let mut out = Vec::new();
    if !failed.is_empty() {
        out.push(format!(
            "Did not complete: {}.",
            failed
                .iter()
                .map(|e| {
                    let away = e.result.as_ref().and_then(|r| {
                        r.trace
                            .rows()
                            .find(|x| (0..x.joints()).any(|i| x.v(i).abs() > RUNAWAY_SPEED))
                            .map(|x| x.t())
                    });
                    format!(
                        "{} ({}{})",
                        e.name,
                        e.status.split(": ").next().unwrap_or(""),
                        away.map_or(String::new(), |t| format!(
                            "; a joint faster than {RUNAWAY_SPEED} rad/s from {t:.3} s"
                        ))
                    )
                })
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    // The summary's "rms (RMS over joints)".
    let mean_rms = |e: &Entry| {
        ((1..=joints)
            .map(|i| value(e, &format!("rms{i}")).powi(2))
            .sum::<f64>()
            / joints as f64)
            .sqrt()
    };
    let chatter = |e: &Entry| {
        (1..=joints)
            .map(|i| value(e, &format!("torque_variation{i}")))
            .sum::<f64>()
    };
    // NaN where a run ends before the transient window (no samples after
    // it): said so, not written as "NaN N m/s".
    let transient = MetricSettings::default().transient;
    let unmeasured = format!("not measured (the runs end within the {transient} s transient)");
    let chatter_pair = |a: &Entry, b: &Entry| {
        if chatter(a).is_finite() && chatter(b).is_finite() {
            format!(
                "{} against {} N m/s",
                fixed(chatter(a), 0),
                fixed(chatter(b), 0)
            )
        } else {
            unmeasured.clone()
        }
    };
    if let Some(best) = done
        .iter()
        .min_by(|a, b| mean_rms(a).total_cmp(&mean_rms(b)))
    {
        out.push(format!(
            "Smallest RMS error (RMS over the joints): {} ({:.2e} rad).",
            best.name,
            mean_rms(best)
        ));
    }
    if let Some(best) = done
        .iter()
        .filter(|e| chatter(e).is_finite())
        .min_by(|a, b| chatter(a).total_cmp(&chatter(b)))
    {
        out.push(format!(
            "Least chattering (total variation of the torques per second, summed over the joints): {} ({} N m/s).",
            best.name,
            fixed(chatter(best), 0)
        ));
    }
    let find = |n: &str| done.iter().find(|e| e.name == n);
    if let (Some(ctc), Some(pd)) = (find("ctc"), find("pd")) {
        out.push(format!(
            "Computed torque (exact rigid-body model, no friction compensation) against PD: RMS {:.2e} against {:.2e} rad: {}.",
            mean_rms(ctc),
            mean_rms(pd),
            if mean_rms(ctc) < mean_rms(pd) { "the model pays" } else { "the model does not pay here" }
        ));
    }
    if let (Some(ctc), Some(smc)) = (find("ctc"), find("smc")) {
        out.push(format!(
            "Adding a switching term (smc against ctc, {}): chattering {}, RMS {:.2e} against {:.2e} rad.",
            if tuned.contains(&"ctc") || tuned.contains(&"smc") {
                "their gains tuned apart (--tuned), so the linear gains are not the same"
            } else {
                "same linear gains"
            },
            chatter_pair(smc, ctc),
            mean_rms(smc),
            mean_rms(ctc)
        ));
    }
    if let (Some(ftsm), Some(rep)) = (find("ftsm"), find("faftpc-repaired")) {
        out.push(format!(
            "What the friction estimate buys in the repaired design (faftpc-repaired against ftsm): RMS {:.2e} against {:.2e} rad, chattering {}.",
            mean_rms(rep),
            mean_rms(ftsm),
            chatter_pair(rep, ftsm)
        ));
    }
    if let Some(rep) = entries.iter().position(|e| {
        e.name == "faftpc-repaired" && e.metrics.as_ref().is_some_and(|m| m.completed)
    }) {
        let names: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
        out.push(ranking_sentence(summary, &names, rep));
    }
    let peaks: Vec<String> = done
        .iter()
        .map(|e| {
            format!(
                "{} ({})",
                e.name,
                (1..=joints)
                    .map(|i| fixed(value(e, &format!("peak_torque{i}")), 0))
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })
        .collect();
    out.push(format!(
        "Peak torques (N m): {}.{}",
        peaks.join(", "),
        if unlimited {
            " The actuator here has no limit, but the repaired design holds its own (150, 75) N m: the comparison favours the others; `scenarios/repaired/exp1-q0.2.toml` holds every controller to that limit."
        } else {
            ""
        }
    ));
    if let Some(p) = entries.iter().find(|e| e.name == "faftpc") {
        out.push(format!("The printed design (faftpc): {}.", p.status));
    }
    out.join("\n\n")
}

/// A run has left the bounded regime once a joint moves faster than this
/// (rad/s), a tenth of the divergence rule's default 1e3 rad/s, which (like
/// a controller signal blowing up) can come much later. `reproduce`'s
/// reference peaks at 0.94 rad/s and its fastest run that completes 20 s at
/// 32.5 rad/s.
pub const RUNAWAY_SPEED: f64 = 100.0;

/// In the overlays, a completed run whose peak exceeds this many times the
/// median peak of the completed runs is drawn off scale (clipped).
pub const OFF_SCALE: f64 = 5.0;

fn write_overlays(entries: &[Entry], out: &OutputDir) -> Result<()> {
    let runs: Vec<(&str, &SimResult)> = entries
        .iter()
        .filter_map(|e| e.result.as_ref().map(|r| (e.name.as_str(), r)))
        .collect();
    let joints = runs.first().map_or(2, |(_, r)| r.trace.joints());
    // The completed runs set the scale; if none did, every run's data does.
    let scale_from_completed = runs.iter().any(|(_, r)| r.completed());
    let mk = |title: &str,
              quantity: &str,
              unit: &str,
              f: &dyn Fn(&armctl::sim::TraceRow, usize) -> f64| {
        let panels = (0..joints)
            .map(|i| {
                let peak = |r: &SimResult| {
                    r.trace
                        .rows()
                        .map(|x| f(&x, i).abs())
                        .filter(|v| v.is_finite())
                        .fold(0.0, f64::max)
                };
                // A completed run whose peak is more than OFF_SCALE times the
                // median peak of the completed runs does not set the scale
                // either (it is drawn, clipped, and its peak is in the legend).
                let mut peaks: Vec<f64> = runs
                    .iter()
                    .filter(|(_, r)| r.completed())
                    .map(|(_, r)| peak(r))
                    .collect();
                peaks.sort_by(f64::total_cmp);
                let median = peaks.get(peaks.len() / 2).copied().unwrap_or(f64::INFINITY);
                let off_scale = |r: &SimResult| r.completed() && peak(r) > OFF_SCALE * median;
                let series = runs
                    .iter()
                    .enumerate()
                    .map(|(k, (n, r))| {
                        let s = Series::line(
                            *n,
                            column(&r.trace, |x| f(x, i)),
                            PALETTE[k % PALETTE.len()],
                        );
                        // A diverged run: drawn up to its divergence, marked.
                        if off_scale(r) {
                            let mut s = s;
                            s.label = format!("{n} (off scale: peak abs {:.3e} {unit})", peak(r));
                            s
                        } else if r.completed() {
                            s
                        } else {
                            // The time the tables give (the run's status).
                            let at = match &r.status {
                                armctl::sim::RunStatus::Diverged { t, .. } => *t,
                                armctl::sim::RunStatus::Completed => r.trace.last_time(),
                            };
                            s.stopped(
                                format!("diverged at {at:.3} s"),
                                scale_from_completed.then_some(f64::NEG_INFINITY),
                            )
                        }
                    })
                    .collect();
                let mut p = Panel::new(
                    format!("joint {} {title}", i + 1),
                    format!("{quantity}{} ({unit})", i + 1),
                    series,
                );
                // Diverged runs would swamp the scale: show the range of the completed ones.
                let mut lo = f64::INFINITY;
                let mut hi = f64::NEG_INFINITY;
                for (_, r) in runs.iter().filter(|(_, r)| r.completed() && !off_scale(r)) {
                    for x in r.trace.rows() {
                        let v = f(&x, i);
                        if v.is_finite() {
                            lo = lo.min(v);
                            hi = hi.max(v);
                        }
                    }
                }
                if lo.is_finite() && hi > lo {
                    p.y_range = Some((lo, hi));
                }
                p
            })
            .collect();
        Figure {
            title: title.to_string(),
            x_label: "t (s)".into(),
            panels,
            columns: 1,
            size: (1100, 120 + 340 * joints.max(2) as u32),
        }
    };
    super::plot::write_figure(
        &mk("tracking error e = q_d - q", "e", "rad", &|x, i| x.error(i)),
        out,
        "errors",
    )?;
    super::plot::write_figure(
        &mk("torque", "tau", "N m", &|x, i| x.tau(i)),
        out,
        "torques",
    )
}

#[cfg(test)]
mod winners_tests {
    use super::*;

    #[test]
    fn only_a_strictly_best_competitor_wins() {
        let nan = [f64::NAN; 4];
        // The smallest value wins only among the eligible.
        assert_eq!(
            best_of(&[1.0, 0.5, 2.0, 0.1], &[true, true, true, false], &nan),
            Best::Unique(1)
        );
        // A tie (to 1e-9 relative) is no win.
        assert_eq!(
            best_of(&[1.0, 0.5, 0.5 * (1.0 + 1e-12), 2.0], &[true; 4], &nan),
            Best::Tie {
                entries: vec![1, 2],
                at_start: false
            }
        );
        // A tie on the value every tied entry had at t = 0 says so.
        assert_eq!(
            best_of(
                &[0.279, 0.279, 0.5, 0.279],
                &[true, true, true, false],
                &[0.279, 0.279, 0.279, 0.279]
            ),
            Best::Tie {
                entries: vec![0, 1],
                at_start: true
            }
        );
        // Non-finite values and no competitor: no best.
        assert_eq!(
            best_of(&[f64::NAN, 1.0], &[true, false], &nan[..2]),
            Best::None
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_column_with_no_competitor_left_is_no_win_and_says_so() {
        let nan = vec![f64::NAN; 3];
        let names = ["pd", "ftsm", "faftpc-repaired"];
        let friction = "friction_estimate_rms (worst joint)".to_string();
        let rms = "rms (worst joint)".to_string();
        // pd has no friction estimate, ftsm diverged: only the repaired one competes.
        let alone: Column = (
            friction.clone(),
            vec![1.0, 0.5, 0.2],
            vec![false, false, true],
            nan.clone(),
        );
        // On rms the repaired design beats two competitors.
        let won: Column = (
            rms.clone(),
            vec![0.3, 0.4, 0.1],
            vec![true, true, true],
            nan.clone(),
        );
        let s = ranking_sentence(&[alone.clone(), won], &names, 2);
        assert!(s.contains("alone best on: rms (worst joint). "), "{s}");
        assert!(!s.contains("best on: friction_estimate_rms"), "{s}");
        assert!(s.contains("No competitor is left, so no ranking, on: friction_estimate_rms (worst joint) (the only controller with a working friction estimate"), "{s}");
        // A competitor with a finite value makes it a win again.
        let contested: Column = (friction, vec![1.0, 0.5, 0.2], vec![true, false, true], nan);
        let s = ranking_sentence(&[contested], &names, 2);
        assert!(
            s.contains("alone best on: friction_estimate_rms (worst joint). "),
            "{s}"
        );
        assert!(!s.contains("No competitor"), "{s}");
        assert!(is_alone(&alone.1, &alone.2, 2) && !is_alone(&alone.1, &[true, false, true], 2));
    }

    #[test]
    fn the_limit_fraction_counts_the_samples_at_the_limit_after_the_transient() {
        // A 3 s run under a (5, 5) N m limit: pd asks for more than that
        // from the start and sits at it; with no limit it never is.
        let text =
            "duration = 3.0\n[plant]\nq0 = [0.5, 0.5]\n[actuator]\ntorque_limit = [5.0, 5.0]\n";
        let base = Scenario::from_toml_str(text, "inline.toml").unwrap();
        let entries = run_entries(&base, &["pd".to_string()], None).unwrap();
        let trace = &entries[0].result.as_ref().unwrap().trace;
        let limit = actuator_limit(&base).unwrap();
        let f = limit_fraction(trace, &limit, 2.0);
        assert!(f > 0.9, "{f}");
        // By hand: the samples from 2 s with a joint at 5 N m.
        let rows: Vec<_> = trace.rows().filter(|x| x.t() >= 2.0).collect();
        let at = rows
            .iter()
            .filter(|x| {
                x.tau(0).abs() >= 5.0 * (1.0 - 1e-9) || x.tau(1).abs() >= 5.0 * (1.0 - 1e-9)
            })
            .count();
        assert_eq!(f, at as f64 / rows.len() as f64);
        assert_eq!(limit_fraction(trace, &[f64::INFINITY; 2], 2.0), 0.0);
        assert!(limit_fraction(trace, &limit, 10.0).is_nan());
        let unlimited = Scenario::from_toml_str("duration = 0.01\n", "inline.toml").unwrap();
        assert_eq!(actuator_limit(&unlimited), None);
    }

    #[test]
    fn run_entries_runs_the_names_in_order_and_checks_them_as_compare_does() {
        let base = Scenario::from_toml_str("duration = 0.05\n", "inline.toml").unwrap();
        let names = vec!["pid".to_string(), "pd".to_string()];
        let entries = run_entries(&base, &names, None).unwrap();
        let got: Vec<&str> = entries.iter().map(|e| e.name.as_str()).collect();
        assert_eq!(got, ["pid", "pd"]);
        for e in &entries {
            assert_eq!(e.status, "completed", "{}", e.name);
            let r = e.result.as_ref().unwrap();
            assert_eq!(r.trace.len(), 51);
            // The entry's metrics are those of its own trace.
            let m = Metrics::of(&r.trace, true, &MetricSettings::default());
            assert_eq!(
                format!("{:?}", e.metrics.as_ref().unwrap()),
                format!("{m:?}")
            );
        }
        for (bad, says) in [
            (vec![], "needs at least one controller"),
            (vec!["pd".to_string(), "pd".to_string()], "lists `pd` twice"),
            (vec!["lqr".to_string()], "known controllers: pd, pid"),
            (vec!["pd".to_string(), String::new()], "an empty name"),
            (vec![String::new(), String::new()], "\",\""),
            (vec!["z".repeat(100_000)], "zzz…(100000 characters)"),
        ] {
            let e = run_entries(&base, &bad, None).unwrap_err();
            assert!(e.is_bad_input(), "{e}");
            let text = e.to_string();
            assert!(
                text.contains("--controllers") && text.contains(says),
                "{text}"
            );
        }
    }
}
