//! # armctl-report
//!
//! What armctl writes: a run's directory (`trajectory.csv`, the resolved
//! `scenario.toml`, `summary.json`, figures), controller comparisons, and
//! parallel sweeps with their `runs.csv` and report. Plots are drawn with
//! plotters and an embedded font, so no system library is needed. The
//! simulation itself is the [`armctl`] crate's; this crate only runs it and
//! writes what it returns.

pub mod compare;
mod error;
pub mod output;
pub mod plot;
pub mod record;
pub mod slurm;
pub mod sweep;
pub mod tune;

/// Scratch directories of the unit tests, removed when dropped.
#[cfg(test)]
#[path = "../tests/it/tmp.rs"]
mod test_dir;

pub use error::{Error, Result};
pub use output::OutputDir;

use armctl::integrate::SolverStats;
use armctl::metrics::{MetricSettings, Metrics};
use armctl::scenario::Scenario;
use armctl::sim::{RunStatus, SimResult, Trace};
use plot::{Figure, Panel, Series, PALETTE};
use record::{RecordedCsv, Recording};
use serde::Serialize;
use std::path::Path;

/// `summary.json`.
#[derive(Debug, Serialize)]
pub struct Summary {
    /// Where the scenario came from.
    pub scenario: String,
    /// Whether the whole duration was simulated.
    pub completed: bool,
    /// "completed" or "diverged".
    pub status: String,
    /// Why the run stopped early.
    pub reason: Option<String>,
    /// Last simulated sample (s).
    pub t_end: f64,
    /// Rows in trajectory.csv.
    pub samples: usize,
    /// Plant parameters used ("paper preset", "physical", "custom").
    pub plant: String,
    /// Controller kind.
    pub controller: String,
    /// Integrator: the method used ("dormand-prince" or "rosenbrock";
    /// `[sim] method = "auto"` resolved, see docs/SCENARIOS.md).
    pub solver_method: String,
    /// Integrator: accepted steps.
    pub solver_steps: u64,
    /// Integrator: rejected steps.
    pub solver_rejected: u64,
    /// Integrator: right-hand-side calls.
    pub solver_rhs_calls: u64,
    /// Every metric of docs/METRICS.md.
    pub metrics: Metrics,
}

impl Summary {
    /// Builds the summary of a run.
    pub fn of(scenario: &Scenario, result: &SimResult) -> Self {
        let metrics = Metrics::of(
            &result.trace,
            result.completed(),
            &MetricSettings::default(),
        );
        Self::from_parts(
            scenario,
            &result.status,
            &result.solver,
            (result.trace.len(), result.trace.last_time()),
            metrics,
        )
    }

    /// The summary of a run recorded as it ran ([`record::record`]): the
    /// same as [`Self::of`] its trace.
    pub fn of_recorded(
        scenario: &Scenario,
        status: &RunStatus,
        solver: &SolverStats,
        recording: &Recording,
    ) -> Self {
        let completed = *status == RunStatus::Completed;
        Self::from_parts(
            scenario,
            status,
            solver,
            (recording.rows, recording.last_time),
            recording.metrics(completed),
        )
    }

    /// `(samples, t_end)`: the number of rows and the time of the last.
    fn from_parts(
        scenario: &Scenario,
        status: &RunStatus,
        solver: &SolverStats,
        (samples, t_end): (usize, f64),
        metrics: Metrics,
    ) -> Self {
        let completed = *status == RunStatus::Completed;
        let (status, reason) = match status {
            RunStatus::Completed => ("completed".to_string(), None),
            RunStatus::Diverged { reason, .. } => ("diverged".to_string(), Some(reason.clone())),
        };
        let (controller, solver_method) = scenario
            .assemble()
            .map(|sim| {
                (
                    sim.controller_name().to_string(),
                    sim.integration_method().name().to_string(),
                )
            })
            .unwrap_or_default();
        Self {
            scenario: scenario.source.clone(),
            completed,
            status,
            reason,
            t_end,
            samples,
            plant: format!("{:?}", scenario.spec.plant.preset).to_lowercase(),
            controller,
            solver_method,
            solver_steps: solver.accepted,
            solver_rejected: solver.rejected,
            solver_rhs_calls: solver.rhs_calls,
            metrics,
        }
    }
}

/// Column `f` of the trace against time.
pub fn column(trace: &Trace, f: impl Fn(&armctl::sim::TraceRow) -> f64) -> Vec<(f64, f64)> {
    trace.rows().map(|r| (r.t(), f(&r))).collect()
}

/// The standard figure of one run: positions against the reference,
/// errors (with +-sigma where defined), torques and friction, per joint.
/// Two joints side by side (each signal a row); more joints one row each
/// (each signal a column).
pub fn trajectory_figure(trace: &Trace, title: &str) -> Figure {
    let n = trace.joints();
    let with_sigma = trace.rows().any(|r| r.sigma().is_finite());
    let joint = |i: usize| -> [Panel; 4] {
        let position = Panel::new(
            format!("joint {} position", i + 1),
            format!("q{} (rad)", i + 1),
            vec![
                Series::line(format!("q{}", i + 1), column(trace, |r| r.q(i)), PALETTE[0]),
                Series::dashed(
                    format!("qd{}", i + 1),
                    column(trace, |r| r.qd(i)),
                    PALETTE[1],
                ),
            ],
        );
        let mut s = vec![Series::line(
            format!("e{}", i + 1),
            column(trace, |r| r.error(i)),
            PALETTE[0],
        )];
        if with_sigma {
            s.push(Series::dashed(
                "+sigma",
                column(trace, |r| r.sigma()),
                PALETTE[3],
            ));
            s.push(Series::dashed(
                "-sigma",
                column(trace, |r| -r.sigma()),
                PALETTE[3],
            ));
        }
        let error = Panel::new(
            format!("joint {} error", i + 1),
            format!("e{} (rad)", i + 1),
            s,
        );
        let torque = Panel::new(
            format!("joint {} torque", i + 1),
            format!("tau{} (N m)", i + 1),
            vec![Series::line(
                format!("tau{}", i + 1),
                column(trace, |r| r.tau(i)),
                PALETTE[2],
            )],
        );
        let mut s = vec![Series::line(
            format!("friction{}", i + 1),
            column(trace, |r| r.friction(i)),
            PALETTE[1],
        )];
        if trace.rows().any(|r| r.friction_est(i).is_finite()) {
            s.push(Series::line(
                "estimate",
                column(trace, |r| r.friction_est(i)),
                PALETTE[0],
            ));
        }
        let friction = Panel::new(
            format!("joint {} friction", i + 1),
            format!("F{} (N m)", i + 1),
            s,
        );
        [position, error, torque, friction]
    };
    let per_joint: Vec<[Panel; 4]> = (0..n).map(joint).collect();
    if n == 2 {
        // Each signal a row, the two joints side by side.
        let mut panels = Vec::new();
        for k in 0..4 {
            for p in &per_joint {
                panels.push(p[k].clone());
            }
        }
        return Figure {
            title: title.into(),
            x_label: "t (s)".into(),
            panels,
            columns: 2,
            size: (1200, 1400),
        };
    }
    Figure {
        title: title.into(),
        x_label: "t (s)".into(),
        panels: per_joint.into_iter().flatten().collect(),
        columns: 4,
        size: (1800, 320 * n.max(1) as u32 + 60),
    }
}

/// The files `armctl run` writes into its directory (beside
/// [`output::MANIFEST`]).
pub const RUN_FILES: [&str; 6] = [
    "trajectory.csv",
    "trajectory.npy",
    "scenario.toml",
    "summary.json",
    "trajectory.svg",
    "trajectory.png",
];

/// Writes a run's files into `dir`: `trajectory.csv` (or what the
/// scenario's `[output]` asks for: [`record::TrajectoryLayout`]), `scenario.toml`,
/// `summary.json`, (unless `plots` is false) `trajectory.svg`/`.png`, and
/// last `manifest.json` ([`OutputDir`]: every earlier output's files are
/// removed first, and a directory where one of `inputs` would be replaced is
/// refused).
pub fn write_run(
    dir: &Path,
    scenario: &Scenario,
    result: &SimResult,
    plots: bool,
    inputs: &[&Path],
) -> Result<Summary> {
    let summary = Summary::of(scenario, result);
    let csv = RunCsv::Trace(&result.trace);
    write_run_files(
        dir,
        scenario,
        summary,
        csv,
        plots.then_some(&result.trace),
        inputs,
    )
}

/// [`write_run`] for a run recorded as it ran ([`record::record`]): the
/// same files, byte for byte, from the recording's CSV (already written
/// into `dir` if it was recorded there, else written now) and metrics;
/// the plots are drawn if the recording kept its trace.
pub fn write_recorded_run(
    dir: &Path,
    scenario: &Scenario,
    (status, solver): (&RunStatus, &SolverStats),
    recording: Recording,
    inputs: &[&Path],
) -> Result<Summary> {
    let summary = Summary::of_recorded(scenario, status, solver, &recording);
    // Text recorded in another layout than the scenario's `[output]` asks
    // for (in memory, `record` encodes the default CSV) is encoded again
    // from the kept trace; without one it cannot be, and is refused
    // rather than written under the wrong name or with the wrong columns.
    let recorded_in_layout = recording.layout() == &record::TrajectoryLayout::of(scenario)?;
    let csv = match (recording.csv, recording.trace.as_ref()) {
        (RecordedCsv::Text(text), _) if recorded_in_layout => RunCsv::Text(text),
        (RecordedCsv::Text(_), Some(trace)) => RunCsv::Trace(trace),
        (RecordedCsv::Text(_), None) => {
            return Err(Error::Input {
                file: scenario.source.clone(),
                message: "output: the run was recorded in memory as the default CSV, and without \
                          its trace it cannot be written as this scenario's [output] asks \
                          (record it with CsvTarget::Run and the scenario's layout, or keep its trace)"
                    .to_string(),
            })
        }
        (RecordedCsv::Written(out), _) => RunCsv::Written(out?),
    };
    write_run_files(
        dir,
        scenario,
        summary,
        csv,
        recording.trace.as_ref(),
        inputs,
    )
}

/// A run's `trajectory.csv`: to be formatted from its trace, formatted, or
/// written already into its begun output directory.
enum RunCsv<'a> {
    Trace(&'a Trace),
    Text(Vec<u8>),
    Written(OutputDir),
}

fn write_run_files(
    dir: &Path,
    scenario: &Scenario,
    summary: Summary,
    csv: RunCsv,
    plots: Option<&Trace>,
    inputs: &[&Path],
) -> Result<Summary> {
    let owned: Vec<String> = RUN_FILES.iter().map(|s| s.to_string()).collect();
    let begin = || OutputDir::begin(dir, "run", &owned, inputs);
    let layout = record::TrajectoryLayout::of(scenario)?;
    let csv = match csv {
        RunCsv::Trace(trace) if layout != record::TrajectoryLayout::csv(scenario.joints()) => {
            RunCsv::Text(record::encode_trace(&layout, trace))
        }
        other => other,
    };
    let out = match csv {
        // Straight into the file, in blocks of text (no copy of the whole
        // CSV in memory); removed if writing fails.
        RunCsv::Trace(trace) => {
            let out = begin()?;
            let csv_path = dir.join("trajectory.csv");
            let written = out.create("trajectory.csv").and_then(|file| {
                trace.write_csv(file).map_err(|e| Error::Io {
                    path: csv_path.display().to_string(),
                    source: e,
                })
            });
            if written.is_err() {
                let _ = std::fs::remove_file(&csv_path);
            }
            written?;
            out
        }
        RunCsv::Text(text) => {
            let out = begin()?;
            out.write(layout.file_name(), &text)?;
            out
        }
        RunCsv::Written(out) => out,
    };
    let mut toml =
        String::from("# Fully resolved scenario written by armctl: every default spelled out.\n");
    toml.push_str(&format!("# Source: {}\n", scenario.source));
    toml.push_str(&scenario.to_toml());
    out.write("scenario.toml", toml.as_bytes())?;
    let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    out.write("summary.json", json.as_bytes())?;
    if let Some(trace) = plots {
        let mut title = scenario.source.clone();
        if !summary.completed {
            title.push_str(" (INCOMPLETE: diverged)");
        }
        plot::write_figure(&trajectory_figure(trace, &title), &out, "trajectory")?;
    }
    out.finish()?;
    Ok(summary)
}
