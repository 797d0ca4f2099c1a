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
pub mod plot;
pub mod slurm;
pub mod sweep;

pub use error::{Error, Result};

use armctl::metrics::{MetricSettings, Metrics};
use armctl::scenario::Scenario;
use armctl::sim::{RunStatus, SimResult, Trace};
use plot::{Figure, Panel, Series, PALETTE};
use serde::Serialize;
use std::path::Path;

/// Writes `bytes` to `path` atomically: a temporary name in the same
/// directory, then a rename.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    let io = |e: std::io::Error| Error::Io {
        path: path.display().to_string(),
        source: e,
    };
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).map_err(io)?;
    let name = path.file_name().and_then(|n| n.to_str()).unwrap_or("out");
    let tmp = dir.join(format!(".{name}.tmp{}", std::process::id()));
    std::fs::write(&tmp, bytes).map_err(io)?;
    std::fs::rename(&tmp, path).map_err(io)
}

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
        let (status, reason) = match &result.status {
            RunStatus::Completed => ("completed".to_string(), None),
            RunStatus::Diverged { reason, .. } => ("diverged".to_string(), Some(reason.clone())),
        };
        let controller = scenario
            .assemble()
            .map(|sim| sim.controller().name().to_string())
            .unwrap_or_default();
        Self {
            scenario: scenario.source.clone(),
            completed: result.completed(),
            status,
            reason,
            t_end: result.trace.last_time(),
            samples: result.trace.len(),
            plant: format!("{:?}", scenario.spec.plant.preset).to_lowercase(),
            controller,
            solver_steps: result.solver.accepted,
            solver_rejected: result.solver.rejected,
            solver_rhs_calls: result.solver.rhs_calls,
            metrics: Metrics::of(
                &result.trace,
                result.completed(),
                &MetricSettings::default(),
            ),
        }
    }
}

/// Column `f` of the trace against time.
pub fn column(trace: &Trace, f: impl Fn(&armctl::sim::TraceRow) -> f64) -> Vec<(f64, f64)> {
    trace.rows().iter().map(|r| (r.t, f(r))).collect()
}

/// The standard figure of one run: positions against the reference,
/// errors (with +-sigma where defined), torques and friction.
pub fn trajectory_figure(trace: &Trace, title: &str) -> Figure {
    let mut panels = Vec::new();
    for i in 0..2 {
        panels.push(Panel::new(
            format!("joint {} position", i + 1),
            "rad",
            vec![
                Series::line(format!("q{}", i + 1), column(trace, |r| r.q[i]), PALETTE[0]),
                Series::dashed(
                    format!("qd{}", i + 1),
                    column(trace, |r| r.qd[i]),
                    PALETTE[1],
                ),
            ],
        ));
    }
    for i in 0..2 {
        let mut s = vec![Series::line(
            format!("e{}", i + 1),
            column(trace, |r| r.error(i)),
            PALETTE[0],
        )];
        if trace.rows().iter().any(|r| r.sigma.is_finite()) {
            s.push(Series::dashed(
                "+sigma",
                column(trace, |r| r.sigma),
                PALETTE[3],
            ));
            s.push(Series::dashed(
                "-sigma",
                column(trace, |r| -r.sigma),
                PALETTE[3],
            ));
        }
        panels.push(Panel::new(format!("joint {} error", i + 1), "rad", s));
    }
    for i in 0..2 {
        panels.push(Panel::new(
            format!("joint {} torque", i + 1),
            "N m",
            vec![Series::line(
                format!("tau{}", i + 1),
                column(trace, |r| r.tau[i]),
                PALETTE[2],
            )],
        ));
    }
    for i in 0..2 {
        let mut s = vec![Series::line(
            format!("friction{}", i + 1),
            column(trace, |r| r.friction[i]),
            PALETTE[1],
        )];
        if trace.rows().iter().any(|r| r.friction_est[i].is_finite()) {
            s.push(Series::line(
                "estimate",
                column(trace, |r| r.friction_est[i]),
                PALETTE[0],
            ));
        }
        panels.push(Panel::new(format!("joint {} friction", i + 1), "N m", s));
    }
    Figure {
        title: title.into(),
        x_label: "t (s)".into(),
        panels,
        columns: 2,
        size: (1200, 1400),
    }
}

/// Writes a run's files into `dir`: `trajectory.csv`, `scenario.toml`,
/// `summary.json` and (unless `plots` is false) `trajectory.svg`/`.png`.
pub fn write_run(
    dir: &Path,
    scenario: &Scenario,
    result: &SimResult,
    plots: bool,
) -> Result<Summary> {
    let mut csv = Vec::with_capacity(result.trace.len() * 400);
    result.trace.write_csv(&mut csv).map_err(|e| Error::Io {
        path: dir.join("trajectory.csv").display().to_string(),
        source: e,
    })?;
    write_atomic(&dir.join("trajectory.csv"), &csv)?;
    let mut toml =
        String::from("# Fully resolved scenario written by armctl: every default spelled out.\n");
    toml.push_str(&format!("# Source: {}\n", scenario.source));
    toml.push_str(&scenario.to_toml());
    write_atomic(&dir.join("scenario.toml"), toml.as_bytes())?;
    let summary = Summary::of(scenario, result);
    let json = serde_json::to_string_pretty(&summary).expect("summary serialises");
    write_atomic(&dir.join("summary.json"), json.as_bytes())?;
    if plots {
        let mut title = scenario.source.clone();
        if !result.completed() {
            title.push_str(" (INCOMPLETE: diverged)");
        }
        plot::write_figure(&trajectory_figure(&result.trace, &title), dir, "trajectory")?;
    }
    Ok(summary)
}
