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
        "ftsm" => "the repaired design without the fuzzy friction estimate (ablation)",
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
            // The repaired design with its fuzzy weights held at zero.
            let mut c = faftpc(FaftpcPreset::Repaired);
            if let FrictionLearning::Residual { rate, .. } = &mut c.parameters.friction_learning {
                *rate = 0.0;
            }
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
        "faftpc-repaired" | "ftsm" => "its own ASMO (sgn form, L = 100)".into(),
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
    // A name given twice would be two identical rows.
    for (i, n) in names.iter().enumerate() {
        if names[..i].contains(n) {
            return Err(Error::invalid(
                "--controllers",
                names.join(","),
                format!("lists `{n}` twice; name each controller once"),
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
    let settings = MetricSettings::default();
    let entries: Vec<Entry> = names
        .par_iter()
        .map(|name| {
            let velocity = velocity_label(name, base.spec.sensor.velocity);
            match scenario_for(base, name)
                .and_then(|s| crate::tune::with_tuned(tuned, name, s))
                .and_then(|s| Ok(s.simulate()?))
            {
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
    let markdown = crate::tune::note_tuned(render(base, &entries, &columns), tuned);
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

fn render(base: &Scenario, entries: &[Entry], columns: &[String]) -> String {
    let mut r = String::new();
    let _ = writeln!(r, "# Comparison on `{}`\n", base.source);
    let _ = writeln!(
        r,
        "Every controller runs the same scenario: the same plant and friction, the same sensor ({}), the same actuator (torque limit {:?} N m), the same reference and the same noise seed ({}), at a {} s control period. Metrics are defined in `docs/METRICS.md`; the transient window is the first 2 s. Best value per column in **bold** (among runs that completed). A diverged run's metrics cover the samples up to divergence and are not ranked.\n",
        if base.spec.sensor.velocity { "positions and velocities" } else { "positions only" },
        base.spec
            .actuator
            .torque_limit
            .as_ref()
            .map_or(&[f64::INFINITY][..], |l| l.values()),
        base.spec.seed,
        base.spec.sim.control_period
    );
    if base.joints() != 2 {
        let _ = writeln!(r, "{ARM_ADAPTATION}\n");
    }
    let _ = writeln!(r, "| controller | what | velocity | status |");
    let _ = writeln!(r, "|---|---|---|---|");
    for e in entries {
        let short = e.status.split(": ").next().unwrap_or(&e.status);
        let _ = writeln!(
            r,
            "| {} | {} | {} | {short} |",
            e.name,
            describe(&e.name),
            e.velocity
        );
    }
    let best: Vec<f64> = columns
        .iter()
        .enumerate()
        .map(|(k, c)| {
            let vals = entries
                .iter()
                .filter(|e| e.metrics.as_ref().map(|m| m.completed).unwrap_or(false))
                .map(|e| e.metrics.as_ref().unwrap().columns()[k].1)
                .filter(|v| v.is_finite());
            if lower_is_better(c) {
                vals.fold(f64::INFINITY, f64::min)
            } else {
                f64::NAN
            }
        })
        .collect();
    let _ = writeln!(r, "\n| controller | {} |", columns.join(" | "));
    let _ = writeln!(r, "|---|{}", "---|".repeat(columns.len()));
    for e in entries {
        let _ = write!(r, "| {} |", e.name);
        match &e.metrics {
            Some(m) => {
                for (k, (_, v)) in m.columns().into_iter().enumerate() {
                    let cell = if v.is_nan() {
                        "-".to_string()
                    } else {
                        format!("{v:.3e}")
                    };
                    if m.completed && v == best[k] {
                        let _ = write!(r, " **{cell}** |");
                    } else {
                        let _ = write!(r, " {cell} |");
                    }
                }
            }
            None => {
                let _ = write!(r, "{}", " - |".repeat(columns.len()));
            }
        }
        let _ = writeln!(r);
    }
    let _ = writeln!(r, "\n## Reading\n");
    let unlimited = base
        .spec
        .actuator
        .torque_limit
        .as_ref()
        .is_none_or(|l| l.values().iter().all(|l| l.is_infinite()));
    let _ = writeln!(r, "{}", reading(entries, columns, unlimited));
    r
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

fn reading(entries: &[Entry], columns: &[String], unlimited: bool) -> String {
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
                .map(|e| format!("{} ({})", e.name, e.status.split(": ").next().unwrap_or("")))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    let mean_rms = |e: &Entry| 0.5 * (value(e, "rms1") + value(e, "rms2"));
    let chatter = |e: &Entry| value(e, "torque_variation1") + value(e, "torque_variation2");
    if let Some(best) = done
        .iter()
        .min_by(|a, b| mean_rms(a).total_cmp(&mean_rms(b)))
    {
        out.push(format!(
            "Smallest RMS error (mean of the joints): {} ({:.2e} rad).",
            best.name,
            mean_rms(best)
        ));
    }
    if let Some(best) = done.iter().min_by(|a, b| chatter(a).total_cmp(&chatter(b))) {
        out.push(format!(
            "Least chattering (total variation of tau1 + tau2 per second): {} ({:.0} N m/s).",
            best.name,
            chatter(best)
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
            "Adding a switching term (smc against ctc, same linear gains): chattering {:.0} against {:.0} N m/s, RMS {:.2e} against {:.2e} rad.",
            chatter(smc),
            chatter(ctc),
            mean_rms(smc),
            mean_rms(ctc)
        ));
    }
    if let (Some(ftsm), Some(rep)) = (find("ftsm"), find("faftpc-repaired")) {
        out.push(format!(
            "What the fuzzy friction estimate buys in the repaired design (faftpc-repaired against ftsm): RMS {:.2e} against {:.2e} rad, chattering {:.0} against {:.0} N m/s.",
            mean_rms(rep),
            mean_rms(ftsm),
            chatter(rep),
            chatter(ftsm)
        ));
    }
    if let Some(rep) = find("faftpc-repaired") {
        let mut wins = Vec::new();
        let mut losses = Vec::new();
        for c in columns.iter().filter(|c| lower_is_better(c)) {
            let v = value(rep, c);
            if !v.is_finite() {
                continue;
            }
            let others: Vec<(&str, f64)> = done
                .iter()
                .filter(|e| e.name != rep.name)
                .map(|e| (e.name.as_str(), value(e, c)))
                .filter(|(_, x)| x.is_finite())
                .collect();
            if others.is_empty() {
                continue;
            }
            let (bn, bv) =
                others.iter().cloned().fold(
                    ("", f64::INFINITY),
                    |acc, x| if x.1 < acc.1 { x } else { acc },
                );
            if v <= bv {
                wins.push(c.clone());
            } else {
                losses.push(format!("{c} (best {bn})"));
            }
        }
        out.push(format!(
            "The paper's controller in its repaired form is best (or tied best) on: {}. It is beaten on: {}.",
            if wins.is_empty() { "nothing".into() } else { wins.join(", ") },
            if losses.is_empty() { "nothing".into() } else { losses.join(", ") }
        ));
    }
    let peaks: Vec<String> = done
        .iter()
        .map(|e| {
            format!(
                "{} ({:.0}, {:.0})",
                e.name,
                value(e, "peak_torque1"),
                value(e, "peak_torque2")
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

fn write_overlays(entries: &[Entry], out: &OutputDir) -> Result<()> {
    let runs: Vec<(&str, &SimResult)> = entries
        .iter()
        .filter_map(|e| e.result.as_ref().map(|r| (e.name.as_str(), r)))
        .collect();
    let mk = |title: &str, unit: &str, f: &dyn Fn(&armctl::sim::TraceRow, usize) -> f64| {
        let panels = (0..2)
            .map(|i| {
                let series = runs
                    .iter()
                    .enumerate()
                    .map(|(k, (n, r))| {
                        Series::line(
                            *n,
                            column(&r.trace, |x| f(x, i)),
                            PALETTE[k % PALETTE.len()],
                        )
                    })
                    .collect();
                let mut p = Panel::new(format!("joint {} {title}", i + 1), unit, series);
                // Diverged runs would swamp the scale: show the range of the completed ones.
                let mut lo = f64::INFINITY;
                let mut hi = f64::NEG_INFINITY;
                for (_, r) in runs.iter().filter(|(_, r)| r.completed()) {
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
            size: (1000, 800),
        }
    };
    super::plot::write_figure(
        &mk("tracking error e = qd - q", "rad", &|x, i| x.error(i)),
        out,
        "errors",
    )?;
    super::plot::write_figure(&mk("torque", "N m", &|x, i| x.tau(i)), out, "torques")
}

#[cfg(test)]
mod tests {
    use super::*;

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
